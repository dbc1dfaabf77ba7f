//! Two copies of a workspace behind locks, so that two threads evaluate one model at once (the
//! planner's line-search workers, `explore.threads`) instead of queuing on a single lock.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, TryLockError};

/// Threads that have used a pool so far (their preferred copies alternate).
static THREADS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// This thread's preferred copy: 0 and 1 alternate in the order threads first use a pool.
    static PREFERRED: usize = THREADS.fetch_add(1, Ordering::Relaxed) % 2;
}

/// A workspace `T` twice; [`Self::lock`] hands out a free copy. Every user of the workspace
/// writes what it reads within one lock, so which copy it gets does not change any result.
#[derive(Debug)]
pub(crate) struct WorkspacePool<T> {
    slots: [Mutex<T>; 2],
}

impl<T: Clone> WorkspacePool<T> {
    /// Two copies of `t`.
    pub fn new(t: T) -> Self {
        Self {
            slots: [Mutex::new(t.clone()), Mutex::new(t)],
        }
    }
}

impl<T> WorkspacePool<T> {
    /// This thread's preferred copy if free, else the other if free, else the preferred one once
    /// it is free. A copy whose
    /// holder panicked is taken as it is: the next user overwrites what it reads.
    pub fn lock(&self) -> MutexGuard<'_, T> {
        // Each thread tries its own copy first, so that two threads evaluating the model at
        // once do not contend on one lock word (a failed try_lock still moves its cache line).
        let first = PREFERRED.with(|p| *p);
        for i in [first, 1 - first] {
            match self.slots[i].try_lock() {
                Ok(g) => return g,
                Err(TryLockError::Poisoned(e)) => return e.into_inner(),
                Err(TryLockError::WouldBlock) => {}
            }
        }
        self.slots[first].lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_gets_the_other_copy_without_waiting() {
        let pool = WorkspacePool::new(vec![0.0f64; 4]);
        let mut a = pool.lock();
        // try_lock on the held copy fails, so this returns at once with the other copy.
        let mut b = pool.lock();
        a[0] = 1.0;
        b[0] = 2.0;
        assert!(!std::ptr::eq(&*a, &*b));
        assert_eq!((a[0], b[0]), (1.0, 2.0));
        drop(a);
        // This thread's own copy is free again: handed out first.
        let c = pool.lock();
        assert_eq!(c[0], 1.0);
    }
}

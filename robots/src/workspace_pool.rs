//! Two copies of a workspace behind locks, so that two threads evaluate one model at once (the
//! planner's line-search workers, `explore.threads`) instead of queuing on a single lock.

use std::sync::{Mutex, MutexGuard, TryLockError};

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
    /// A copy no other thread holds, or (both held) the first once it is free. A copy whose
    /// holder panicked is taken as it is: the next user overwrites what it reads.
    pub fn lock(&self) -> MutexGuard<'_, T> {
        for s in &self.slots {
            match s.try_lock() {
                Ok(g) => return g,
                Err(TryLockError::Poisoned(e)) => return e.into_inner(),
                Err(TryLockError::WouldBlock) => {}
            }
        }
        self.slots[0].lock().unwrap_or_else(|e| e.into_inner())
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
        // The first is free again: handed out first.
        let c = pool.lock();
        assert_eq!(c[0], 1.0);
    }
}

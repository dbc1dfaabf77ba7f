//! Two copies of a workspace behind locks, so that two threads evaluate one model at once (the
//! planner's line-search workers, `explore.threads`) instead of queuing on a single lock.

use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, TryLockError};

/// Threads that have used a pool so far (their first preferred copies alternate).
static THREADS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// This thread's preferred copy: 0 and 1 alternate in the order threads first use a pool;
    /// a thread that finds its preferred copy taken and gets the other prefers that one from
    /// then on, so two threads that started with the same preference part at their first
    /// collision (which copy a thread holds never changes a result).
    static PREFERRED: Cell<usize> = Cell::new(THREADS.fetch_add(1, Ordering::Relaxed) % 2);
}

/// A workspace `T` twice; [`Self::lock`] hands out a free copy. Every user of the workspace
/// writes what it reads within one lock, so which copy it gets does not change any result.
#[derive(Debug)]
pub(crate) struct WorkspacePool<T> {
    slots: [Padded<T>; 2],
}

/// One copy on cache lines of its own: two threads each holding one copy would otherwise
/// write the lock word (and read the inline fields) of a line the other writes — measured on
/// the URDF cart's Jacobians, two threads on one plant took 2.0–2.2 µs per Jacobian each
/// against 1.2 µs alone and on two plants (`robots/examples/pool_contention.rs`).
#[derive(Debug)]
#[repr(align(128))]
struct Padded<T>(Mutex<T>);

impl<T: Clone> WorkspacePool<T> {
    /// Two copies of `t`.
    pub fn new(t: T) -> Self {
        Self {
            slots: [Padded(Mutex::new(t.clone())), Padded(Mutex::new(t))],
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
        let first = PREFERRED.with(|p| p.get());
        for i in [first, 1 - first] {
            match self.slots[i].0.try_lock() {
                Ok(g) => {
                    if i != first {
                        PREFERRED.with(|p| p.set(i));
                    }
                    return g;
                }
                Err(TryLockError::Poisoned(e)) => return e.into_inner(),
                Err(TryLockError::WouldBlock) => {}
            }
        }
        self.slots[first]
            .0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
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
        // The preferred copy was taken: this thread now prefers the other (b's), but b holds
        // it, so the free one comes.
        let c = pool.lock();
        assert_eq!(c[0], 1.0);
        drop((b, c));
    }

    #[test]
    fn a_thread_that_found_its_copy_taken_prefers_the_other_from_then_on() {
        let pool = WorkspacePool::new(vec![0.0f64; 1]);
        let mut a = pool.lock();
        a[0] = 1.0;
        let mut b = pool.lock();
        b[0] = 2.0;
        drop((a, b));
        // Both free: the copy of the last successful fallback (b's) is handed out first, and
        // keeps being (two threads that collided once part for good).
        for _ in 0..3 {
            assert_eq!(pool.lock()[0], 2.0);
        }
    }
}

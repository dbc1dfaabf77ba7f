// A global allocator that counts allocations made on the thread that asked for counting (the
// test harness's own threads may allocate at any time: once seen as one stray allocation under
// load). Shared by the no-allocation tests of kle3-core and kle3-robots through `include!`, so
// that the `unsafe` allocator code exists once.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Starts counting this thread's allocations.
fn start_counting() {
    COUNTING.with(|c| c.set(true));
}

/// Stops counting and returns (and resets) the number of allocations counted.
fn stop_counting() -> usize {
    COUNTING.with(|c| c.set(false));
    ALLOCS.swap(0, Ordering::SeqCst)
}

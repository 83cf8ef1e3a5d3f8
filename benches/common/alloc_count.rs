//! A counting global allocator for the benchmarks, so each benchmark prints how many heap
//! allocations one iteration of its routine makes beside criterion's time (issue 12: the
//! per-cycle paths must make none). Counting is per thread; it costs one thread-local add per
//! allocation, nothing for the routines that do not allocate.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

pub struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded to the system allocator unchanged; the counter is a
// thread-local cell that never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `routine` 100 times after one warm-up call and prints the allocations per call as
/// `alloc: <name>: <n> allocations per iteration`.
pub fn report(name: &str, mut routine: impl FnMut()) {
    routine();
    let before = ALLOCATIONS.with(Cell::get);
    for _ in 0..100 {
        routine();
    }
    let n = ALLOCATIONS.with(Cell::get) - before;
    println!(
        "alloc: {name}: {} allocations per iteration",
        n as f64 / 100.0
    );
}

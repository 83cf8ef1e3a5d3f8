//! A counting global allocator, shared by `tests/no_alloc.rs` (the per-cycle paths make no
//! allocation) and the benchmarks (each prints its allocations per iteration beside
//! criterion's time, issue 12). Counting is per thread, so the harness's other threads do not
//! interfere; it costs one thread-local add per allocation, nothing for the routines that do
//! not allocate. Each user installs it with `#[global_allocator]`.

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

/// Allocations (and reallocations) this thread makes while `f` runs.
pub fn allocations_during(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

/// Runs `routine` 100 times after one warm-up call and prints the allocations per call as
/// `alloc: <name>: <n> allocations per iteration`.
#[allow(dead_code)] // the benchmarks use it, the tests do not
pub fn report(name: &str, mut routine: impl FnMut()) {
    routine();
    let n = allocations_during(|| {
        for _ in 0..100 {
            routine();
        }
    });
    println!(
        "alloc: {name}: {} allocations per iteration",
        n as f64 / 100.0
    );
}

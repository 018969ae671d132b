//! Counting heap allocations of one thread, to verify that hot paths (NLP
//! callbacks, the MPC step) allocate nothing after set-up.
//!
//! Install [`CountingAllocator`] as the global allocator of a test binary,
//! then measure with [`allocations_during`]:
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOCATOR: recede_testkit::alloc::CountingAllocator =
//!     recede_testkit::alloc::CountingAllocator;
//! assert_eq!(recede_testkit::alloc::allocations_during(|| { /* hot path */ }), 0);
//! ```
//!
//! Only allocations of the measuring thread are counted: a test harness's
//! own threads allocate concurrently.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static TRACKING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting the allocations of threads that are
/// inside [`allocations_during`].
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

// SAFETY: every call is forwarded unchanged to the system allocator; the
// bookkeeping touches only const-initialised thread-locals (no allocation).
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if TRACKING.try_with(Cell::get).unwrap_or(false) {
            let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        }
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// The number of allocations this thread made while `f` ran (always 0
/// unless [`CountingAllocator`] is the global allocator).
pub fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    TRACKING.with(|t| t.set(true));
    f();
    TRACKING.with(|t| t.set(false));
    ALLOCATIONS.with(Cell::get) - before
}

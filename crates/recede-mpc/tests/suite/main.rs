//! The integration tests of `recede-mpc` in one binary, so that the stack is
//! compiled and linked once for all of them; a module per subject.

mod closed_loop;
mod closed_loop_sqp;
mod concurrency;
mod controller;
mod faults;
mod instrumented;
mod steady_state;

// Counts only the allocations of a thread inside `allocations_during`: the
// other tests of the binary are not affected.
#[global_allocator]
static ALLOCATOR: recede_testkit::alloc::CountingAllocator =
    recede_testkit::alloc::CountingAllocator;

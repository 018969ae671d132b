//! The integration tests of `recede-clarabel` in one binary, so that the stack is
//! compiled and linked once for all of them; a module per subject. The
//! binary counts its heap allocations (`no_allocation`).

mod lq_riccati;
mod no_allocation;
mod paper_ocps;
mod problems;
mod real_time;
mod riccati_sqp;

#[global_allocator]
static ALLOCATOR: recede_testkit::alloc::CountingAllocator =
    recede_testkit::alloc::CountingAllocator;

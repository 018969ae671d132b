//! The integration tests of `recede-argmin` in one binary, so that the stack is
//! compiled and linked once for all of them; a module per subject.

mod lq_riccati;
mod paper_ocps;
mod problems;
mod warm_memory;

//! The integration tests of `recede-ipopt` in one binary, so that the stack is
//! compiled and linked once for all of them; a module per subject.

mod basics;
mod lq_riccati;
mod option_file;
mod paper_ocps;

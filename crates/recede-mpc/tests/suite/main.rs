//! The integration tests of `recede-mpc` in one binary, so that the stack is
//! compiled and linked once for all of them; a module per subject.

mod closed_loop;
mod closed_loop_sqp;
mod concurrency;
mod controller;
mod faults;
mod instrumented;

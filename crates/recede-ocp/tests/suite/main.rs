//! The integration tests of `recede-ocp` in one binary, so that the stack is
//! compiled and linked once for all of them; a module per subject.

mod derivatives;
mod solve;
mod transcriptions;

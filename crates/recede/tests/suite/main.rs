//! The integration tests of `recede` in one binary, so that the stack is
//! compiled and linked once for all of them; a module per subject.

mod bad_inputs;
mod cli;
mod guide_examples;

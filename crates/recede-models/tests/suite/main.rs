//! The integration tests of `recede-models` in one binary, so that the stack is
//! compiled and linked once for all of them; a module per subject.

mod auxiliary;
mod bad_input;
mod checker;
mod derivatives;
mod terminal_cost;

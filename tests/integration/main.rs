//! Integration tests: one binary, so the heavy dependencies link once.

#[macro_use]
mod common;

mod physics;
mod validation;

//! Integration tests: one binary, so the heavy dependencies link once.
mod gpu;

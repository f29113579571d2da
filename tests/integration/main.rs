//! Integration tests: one binary, so the heavy dependencies link once.

mod cli;
mod closed_loop;
mod common;
mod controller;
mod tune;

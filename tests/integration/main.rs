//! Integration tests: one binary, so the heavy dependencies link once.

#[macro_use]
mod common;

mod cli;
mod closed_loop;
mod controller;
mod lanes;
mod physics;
mod plots;
mod tune;
mod validation;

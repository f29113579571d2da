//! The model layer: the ship ([`ship`], MMG forces), the sea ([`env`]: wind, waves, current),
//! the reference path and its errors ([`path`]), the controller ([`control`]) and the cost J
//! ([`cost`]). Pure functions and plain data: no file I/O, no flags, no knowledge of the
//! optimiser or of any backend.

pub mod control;
pub mod cost;
pub mod env;
pub mod path;
pub mod ship;

//! The experiment layer: what a user asks detune to do, as library functions that take
//! validated inputs and return result values (tune, robust tune, compare, adapt, bench). The
//! app layer parses flags into these inputs and writes the results; other front ends (Python,
//! a cluster driver) call the same functions.

pub mod adapt;
pub mod bench;

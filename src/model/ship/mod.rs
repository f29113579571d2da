//! The ship: data ([`ShipParams`], presets, ship files) and the MMG force model ([`mmg`]).

pub mod mmg;
mod params;
pub mod presets;

pub use mmg::{
    accelerations, mmg_forces, self_propulsion_rps, MassProperties, MmgConsts, MmgForces,
};
pub use params::ShipParams;

//! Path-tracking controllers. One today: the iterative sliding-mode controller ([`ismc`]).

pub mod ismc;

pub use ismc::{
    ismc_rudder_rate, steering_gear, GainVector, Gains, IsmcOutput, SteeringConsts, GAIN_NAMES,
    MAX_GAIN,
};

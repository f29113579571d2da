//! Buffer layouts shared with the WGSL shader (`shaders/layout.wgsl`) and the functions that
//! pack a scenario into them.
//!
//! Every struct here has a WGSL twin of the same name with the same members in the same order.
//! They hold only 4-byte scalars (`f32`, `u32`), so WGSL's storage layout equals `#[repr(C)]`
//! member for member, with no implicit padding; each struct is padded explicitly to a multiple
//! of 16 bytes so it could also sit in a uniform array or be loaded as whole `vec4`s. The sizes
//! are asserted at compile time next to the structs, and the integration test
//! `gpu::layout::layout_matches_wgsl` parses the shader with naga and compares every member's
//! name, offset and size and the shared constants with [`struct_layouts`] and the constants
//! here.
//!
//! Units are those of the CPU twins ([`crate::model::ship::MmgConsts`], [`crate::model::env::EnvConsts`],
//! [`crate::model::cost::CostConsts`], [`crate::sim::SimParams`]): SI, radians, degrees only where a
//! name says `_deg`.
//!
//! The structs (`buffers`) and the functions that fill them from the CPU's parameters and runs
//! (`pack`) live in two files, so that a layout change is read against its WGSL twin without
//! the packing code in between; both are re-exported here as one namespace, as the shader has.

mod buffers;
mod pack;

pub use buffers::{
    struct_layouts, CostParams, DispatchInfo, EnvParams, Genome, LaneResult, Leg, MemberLayout,
    MmgParams, Params, StartState, SteeringParams, StructLayout, TraceRecord, LEG_ARC, LEG_LINE,
    MAX_CHATTER_WINDOW, MAX_LEGS, NO_SEGMENT_END, WORKGROUP_SIZE,
};
pub use pack::{pack_horizon, pack_params, pack_params_from, pack_start, pack_voyage, totals_of};

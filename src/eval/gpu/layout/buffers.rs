//! The `#[repr(C)]` twins of the WGSL buffer structs and the constants the shader shares, with
//! the compile-time size and offset checks beside them: everything whose bytes must match
//! `shaders/layout.wgsl`, in one file, so a layout change and its checks are read together.

use std::mem::{offset_of, size_of};

use bytemuck::{Pod, Zeroable};

use crate::model::path;

/// Most legs of one scenario's path; the legs table holds this many rows per scenario.
pub const MAX_LEGS: usize = path::MAX_LEGS;
/// Largest chattering window [steps]; the shader keeps the window in a private array this long.
pub const MAX_CHATTER_WINDOW: usize = crate::model::cost::MAX_CHATTER_WINDOW;
/// Invocations per workgroup (WGSL `WORKGROUP_SIZE`).
///
/// 64 until measured on real hardware: a multiple of both the NVIDIA warp (32) and the AMD
/// wavefront (64) and of lavapipe's 8-wide SIMD, and small, because each lane carries a large
/// private state (the 128-entry chattering window, the RK4 stages) that limits occupancy, and
/// because a DE generation is only 60–1000 lanes: smaller groups spread them over more cores.
pub const WORKGROUP_SIZE: u32 = 64;
/// `Params::segment_end` of a sea that lasts to the end of the run (no step index reaches it).
pub const NO_SEGMENT_END: u32 = u32::MAX;
/// `Leg::kind` of a straight leg.
pub const LEG_LINE: u32 = 0;
/// `Leg::kind` of a circular arc.
pub const LEG_ARC: u32 = 1;

/// One member of a buffer struct as the Rust compiler laid it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemberLayout {
    /// Field name (the WGSL member name).
    pub name: &'static str,
    /// Byte offset in the struct.
    pub offset: usize,
    /// Byte size.
    pub size: usize,
}

/// A buffer struct as the Rust compiler laid it out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StructLayout {
    /// Struct name (the WGSL struct name).
    pub name: &'static str,
    /// `size_of` the struct.
    pub size: usize,
    /// Its members in declaration order.
    pub members: Vec<MemberLayout>,
}

/// Declares a buffer struct: `#[repr(C)]`, Pod, and a `layout()` read back from the compiler
/// (`offset_of!`, `size_of`), so the layout test compares the real thing, not a copy.
macro_rules! gpu_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        // All zeros, written by hand because `Default` is not derived for arrays longer than
        // 32 (the chattering window of `StartState`).
        impl Default for $name {
            fn default() -> Self {
                Zeroable::zeroed()
            }
        }

        impl $name {
            /// This struct's layout as compiled (compared with the WGSL twin by a test).
            pub fn layout() -> StructLayout {
                StructLayout {
                    name: stringify!($name),
                    size: size_of::<$name>(),
                    members: vec![$(MemberLayout {
                        name: stringify!($field),
                        offset: offset_of!($name, $field),
                        size: size_of::<$ty>(),
                    }),*],
                }
            }
        }

        const _: () = assert!(size_of::<$name>() % 16 == 0, "buffer structs are padded to 16 bytes");
    };
}

gpu_struct! {
    /// The MMG model constants ([`crate::model::ship::MmgConsts`]) plus the two numerical guards of
    /// `mmg_forces`. Hull derivatives carry the names of their [`crate::model::ship::ShipParams`] fields.
    pub struct MmgParams {
        /// L_pp [m].
        pub lpp: f32,
        /// ½ρ L d [kg/m].
        pub half_rho_l_d: f32,
        /// R_0' (`hull_x[0]`).
        pub r0_nd: f32,
        /// X'_vv.
        pub x_vv: f32,
        /// X'_vr.
        pub x_vr: f32,
        /// X'_rr.
        pub x_rr: f32,
        /// X'_vvvv.
        pub x_vvvv: f32,
        /// Y'_v.
        pub y_v: f32,
        /// Y'_R.
        pub y_r: f32,
        /// Y'_vvv.
        pub y_vvv: f32,
        /// Y'_vvr.
        pub y_vvr: f32,
        /// Y'_vrr.
        pub y_vrr: f32,
        /// Y'_rrr.
        pub y_rrr: f32,
        /// N'_v.
        pub n_v: f32,
        /// N'_R.
        pub n_r: f32,
        /// N'_vvv.
        pub n_vvv: f32,
        /// N'_vvr.
        pub n_vvr: f32,
        /// N'_vrr.
        pub n_vrr: f32,
        /// N'_rrr.
        pub n_rrr: f32,
        /// 1 − w_P0.
        pub one_minus_wp0: f32,
        /// C_1.
        pub c1: f32,
        /// C_2 − 1 for β_P > 0.
        pub c2_plus_minus_one: f32,
        /// C_2 − 1 for β_P ≤ 0.
        pub c2_minus_minus_one: f32,
        /// x'_P.
        pub x_p_nd: f32,
        /// 1/(n D_P) [s/m].
        pub inv_n_dp: f32,
        /// K_T constant term.
        pub kt0: f32,
        /// K_T linear term.
        pub kt1: f32,
        /// K_T quadratic term.
        pub kt2: f32,
        /// (1 − t_P) ρ n² D_P⁴ [N].
        pub thrust_factor: f32,
        /// l'_R.
        pub l_r_nd: f32,
        /// γ_R for β_R > 0.
        pub gamma_r_plus: f32,
        /// γ_R for β_R ≤ 0.
        pub gamma_r_minus: f32,
        /// ε (rudder/propeller wake ratio).
        pub epsilon_r: f32,
        /// κ (propeller-race factor).
        pub kappa_r: f32,
        /// η = D_P/H_R.
        pub eta: f32,
        /// ½ρ A_R f_α [kg/m].
        pub rudder_factor: f32,
        /// 1 − t_R.
        pub one_minus_tr: f32,
        /// 1 + a_H.
        pub one_plus_ah: f32,
        /// x_R + a_H x_H [m].
        pub rudder_yaw_arm: f32,
        /// m + m_x [kg].
        pub m_plus_mx: f32,
        /// m + m_y [kg].
        pub m_plus_my: f32,
        /// x_G m [kg m].
        pub xg_m: f32,
        /// Inverse sway–yaw mass block, entry (1,1).
        pub inv_sway_yaw_11: f32,
        /// Inverse sway–yaw mass block, entries (1,2) = (2,1).
        pub inv_sway_yaw_12: f32,
        /// Inverse sway–yaw mass block, entry (2,2).
        pub inv_sway_yaw_22: f32,
        /// Smallest speed used to form v', r' [m/s] ([`crate::model::ship::mmg::MIN_SPEED`]).
        pub min_speed: f32,
        /// Smallest advance ratio in the race formula ([`crate::model::ship::mmg::MIN_ADVANCE_RATIO`]).
        pub min_advance_ratio: f32,
        /// Padding.
        pub pad0: f32,
    }
}

gpu_struct! {
    /// The disturbance constants ([`crate::model::env::EnvConsts`]).
    pub struct EnvParams {
        /// Current over ground, north [m/s].
        pub current_n: f32,
        /// Current over ground, east [m/s].
        pub current_e: f32,
        /// Wind over ground (blowing towards), north [m/s].
        pub wind_n: f32,
        /// Wind over ground (blowing towards), east [m/s].
        pub wind_e: f32,
        /// Wind surge factor: X = this · V u_rw [kg/m].
        pub wind_fx: f32,
        /// Wind sway factor: Y = this · V v_rw [kg/m].
        pub wind_fy: f32,
        /// Wind yaw factor: N = this · u_rw v_rw [kg].
        pub wind_fn: f32,
        /// Wave angular frequency ω [rad/s].
        pub wave_omega: f32,
        /// Wave-number vector, north [1/m].
        pub wave_k_n: f32,
        /// Wave-number vector, east [1/m].
        pub wave_k_e: f32,
        /// cos μ (direction of wave travel).
        pub wave_dir_c: f32,
        /// sin μ.
        pub wave_dir_s: f32,
        /// k L/2 [-].
        pub wave_half_kl: f32,
        /// k B/2 [-].
        pub wave_half_kb: f32,
        /// First-order surge factor f₀ [N].
        pub wave_first_x: f32,
        /// First-order sway factor f₁ [N].
        pub wave_first_y: f32,
        /// First-order yaw factor f₂ (the sin b · g(c) term) [N m].
        pub wave_first_n_b: f32,
        /// First-order yaw factor f₃ (the sin c · g(b) term) [N m].
        pub wave_first_n_c: f32,
        /// Mean drift surge [N].
        pub drift_x: f32,
        /// Mean drift sway [N].
        pub drift_y: f32,
        /// Mean drift yaw [N m].
        pub drift_n: f32,
        /// |z| below which sin z/z and (z cos z − sin z)/z² use their series
        /// ([`crate::model::env::TAYLOR_LIMIT`]).
        pub taylor_limit: f32,
        /// Padding.
        pub pad0: f32,
        /// Padding.
        pub pad1: f32,
    }
}

gpu_struct! {
    /// Steering-gear limits ([`crate::model::control::SteeringConsts`]) and the reaching-law ε.
    pub struct SteeringParams {
        /// δ_max [rad].
        pub max_angle: f32,
        /// δ̇_max [rad/s].
        pub max_rate: f32,
        /// ε of δ̇_c = −k5 σ4 − ε tanh σ4 [rad/s].
        pub epsilon: f32,
        /// Padding.
        pub pad0: f32,
    }
}

gpu_struct! {
    /// Cost constants ([`crate::model::cost::CostConsts`]); booleans and counts as `u32`.
    pub struct CostParams {
        /// λ1 [1/m²].
        pub w_track: f32,
        /// λ2 [1/rad²].
        pub w_heading: f32,
        /// λ3 [-].
        pub w_chatter: f32,
        /// λ4 [s²/rad²].
        pub w_yaw_rate: f32,
        /// λ5 [-].
        pub w_rudder: f32,
        /// Chattering window n [steps], 1..=`MAX_CHATTER_WINDOW`.
        pub window: u32,
        /// M̄ [deg].
        pub chatter_target_deg: f32,
        /// 1: two-sided chattering penalty; 0: excess only.
        pub two_sided: u32,
        /// δ_max [rad], the scale of the λ5 term.
        pub max_rudder: f32,
        /// D [m].
        pub track_bound: f32,
        /// First step k with t_k ≥ t_D.
        pub bound_from_step: u32,
        /// D_runaway [m].
        pub runaway_track: f32,
        /// Runaway when u < this [m/s].
        pub surge_lo: f32,
        /// Runaway when u > this [m/s].
        pub surge_hi: f32,
        /// Runaway when |v| > this [m/s].
        pub max_sway: f32,
        /// Runaway when |r| > this [rad/s].
        pub max_yaw_rate: f32,
        /// Runaway when 1 − κ y_e < this.
        pub min_path_scale: f32,
        /// Runaway when |σ1|..|σ4| or |δ̇_c| > this.
        pub controller_limit: f32,
        /// Settling threshold on |y_e| [m].
        pub settle_threshold: f32,
        /// N, the samples of the cost (a horizon's length for a restarted one).
        pub steps: u32,
        /// ⌊2N/3⌋: the last third is the samples k with k − origin step > this.
        pub last_third_after: u32,
        /// Padding to 16 bytes.
        pub pad0: f32,
        /// Padding.
        pub pad1: f32,
        /// Padding.
        pub pad2: f32,
    }
}

gpu_struct! {
    /// Where a lane starts: the whole state of a [`crate::sim::Run`] whose cost starts there —
    /// the fresh run of [`crate::sim::Run::start`] (step 0), or a snapshot along the voyage with
    /// its cost restarted ([`crate::sim::Run::horizon`]). The kernel has one code path for
    /// both. Only what a restarted cost carries over is here (the rudder history and the
    /// runaway flag); its sums and metrics start at zero.
    pub struct StartState {
        /// North [m].
        pub x: f32,
        /// East [m].
        pub y: f32,
        /// Heading ψ [rad].
        pub psi: f32,
        /// Surge through the water [m/s].
        pub u: f32,
        /// Sway through the water [m/s].
        pub v: f32,
        /// Yaw rate [rad/s].
        pub r: f32,
        /// Rudder angle [rad].
        pub delta: f32,
        /// ISMC integrator I [s].
        pub integ: f32,
        /// Steps done: the first step of the lane starts at t = step·dt.
        pub step: u32,
        /// Active path leg.
        pub leg: u32,
        /// Step the metrics count from (sample k is the (k − origin_step)-th of the cost).
        pub origin_step: u32,
        /// 1 unless the run had already run away (then the lane does no step).
        pub alive: u32,
        /// δ of the last sample [deg] (δ_0 for a fresh run).
        pub prev_delta_deg: f32,
        /// The last rudder increment Δ [deg] (0 for a fresh run).
        pub prev_increment: f32,
        /// Chattering measure M after the last sample [deg].
        pub chatter_now: f32,
        /// The k2 the integrator was accumulated under, for a bumpless switch: a lane starts
        /// from integ·(bumpless_k2 / its k2) ([`crate::sim::Run::bumpless_k2`]); 0: as it is.
        pub bumpless_k2: f32,
        /// Chattering window: sample k's ρ_k |Δ_k| [deg] in slot (k − 1) mod n; the slots from n
        /// on stay 0.
        pub window: [f32; MAX_CHATTER_WINDOW],
    }
}

gpu_struct! {
    /// Everything one scenario needs except its legs: element of the `params` storage array,
    /// indexed by [`Genome::scenario`].
    pub struct Params {
        /// Ship model.
        pub ship: MmgParams,
        /// Disturbances.
        pub env: EnvParams,
        /// Steering gear and ε.
        pub steering: SteeringParams,
        /// Cost.
        pub cost: CostParams,
        /// Where every lane of this scenario starts.
        pub start: StartState,
        /// dt [s].
        pub dt: f32,
        /// The step index a lane stops at: it runs steps `start.step + 1 ..= steps`.
        pub steps: u32,
        /// Number of legs of this scenario's path (its rows in the legs table).
        pub leg_count: u32,
        /// Smallest distance from a circle's centre in the projection [m]
        /// ([`crate::model::path::MIN_RADIUS`]).
        pub min_radius: f32,
        /// Always 1.0. The Kahan sums multiply by it so that the driver, which cannot know its
        /// value, cannot simplify their compensation away (see `shaders/cost.wgsl`).
        pub opaque_one: f32,
        /// The step this block's sea ends at (`NO_SEGMENT_END`: it never does); from that step
        /// on a lane reads block `next_segment` (a voyage whose sea changes, docs/model.md §8).
        pub segment_end: u32,
        /// The block of the voyage's next stretch.
        pub next_segment: u32,
        /// Padding.
        pub pad0: f32,
    }
}

gpu_struct! {
    /// One path leg ([`crate::model::path::Leg`]): `kind` says which fields apply.
    pub struct Leg {
        /// [`LEG_LINE`] or [`LEG_ARC`].
        pub kind: u32,
        /// Line origin or arc centre, north [m].
        pub px: f32,
        /// Line origin or arc centre, east [m].
        pub py: f32,
        /// Line direction (cos φ_r).
        pub tx: f32,
        /// Line direction (sin φ_r).
        pub ty: f32,
        /// Line length after which a polyline switches legs [m] (1e30 for the last).
        pub length: f32,
        /// Arc radius [m].
        pub radius: f32,
        /// Arc direction: +1 clockwise, −1 counter-clockwise.
        pub turn_sign: f32,
        /// Signed curvature κ [1/m] (0 on a line).
        pub curvature: f32,
        /// Padding.
        pub pad0: f32,
        /// Padding.
        pub pad1: f32,
        /// Padding.
        pub pad2: f32,
    }
}

gpu_struct! {
    /// One lane's input: the ISMC gains k0..k5 (units in [`crate::model::control::ismc`]) and the
    /// scenario they run in.
    pub struct Genome {
        /// k0 [1/m].
        pub k0: f32,
        /// k1 [m/s].
        pub k1: f32,
        /// k2 [rad/s].
        pub k2: f32,
        /// k3 [1/s].
        pub k3: f32,
        /// k4 [1/s²].
        pub k4: f32,
        /// k5 [s].
        pub k5: f32,
        /// Index into the `params` array (and row block of the legs table).
        pub scenario: u32,
        /// Padding.
        pub pad0: u32,
    }
}

gpu_struct! {
    /// One lane's output: the raw totals of [`crate::model::cost::CostTotals`] in `f32`/`u32`.
    pub struct LaneResult {
        /// Σ λ1 y_e².
        pub track_sum: f32,
        /// Σ λ2 φ_e².
        pub heading_sum: f32,
        /// Σ λ3 δ̃².
        pub chatter_sum: f32,
        /// Σ λ4 r².
        pub yaw_rate_sum: f32,
        /// Σ λ5 (δ/δ_max)².
        pub rudder_sum: f32,
        /// Σ max(0, |y_e| − D_k) [m].
        pub violation_sum: f32,
        /// 1 if the run ran away.
        pub runaway: u32,
        /// 1 if |y_e| > D after t_D.
        pub bound_broken: u32,
        /// Steps run.
        pub steps_run: u32,
        /// Rudder reversals.
        pub reversals: u32,
        /// Σ ρ_k |Δ_k| [deg].
        pub chatter_total_deg: f32,
        /// max |δ| [deg].
        pub max_abs_delta_deg: f32,
        /// k*, the last sample with |y_e| ≥ the settling threshold.
        pub last_exceed_step: u32,
        /// Σ y_e² after k* [m²].
        pub after_sum_y2: f32,
        /// max |y_e| after k* [m].
        pub after_max_y: f32,
        /// Σ |φ_e| after k* [rad].
        pub after_sum_abs_phi: f32,
        /// Σ y_e² over the last third [m²].
        pub last_third_sum_y2: f32,
        /// max |y_e| over the last third [m].
        pub last_third_max_y: f32,
        /// Padding.
        pub pad0: u32,
        /// Padding.
        pub pad1: u32,
    }
}

gpu_struct! {
    /// The per-dispatch uniform: which slice of the batch this dispatch runs, and what to record.
    pub struct DispatchInfo {
        /// Batch index of this dispatch's lane 0 (so recorded lanes keep their batch index).
        pub lane_offset: u32,
        /// Lanes in this dispatch.
        pub lane_count: u32,
        /// Batch lanes `< record_lanes` write a [`TraceRecord`] per step (0: recording off).
        pub record_lanes: u32,
        /// Steps recorded per lane (records k = 0..=record_steps).
        pub record_steps: u32,
        /// Lanes stop once they have run this many steps from their start (a run split in time
        /// over several dispatches; `u32::MAX`: run to the end).
        pub steps_end: u32,
        /// 1: continue the lane state a previous dispatch stored; 0: start from the params.
        pub resume: u32,
        /// 1: store the lane state for the next dispatch.
        pub store: u32,
        /// Padding to 16 bytes.
        pub pad0: u32,
    }
}

gpu_struct! {
    /// One recorded sample (state after step k, k = 0 the initial state), for comparing a
    /// trajectory step by step with the CPU's [`crate::sim::Trajectory`].
    pub struct TraceRecord {
        /// North [m].
        pub x: f32,
        /// East [m].
        pub y: f32,
        /// ψ [rad].
        pub psi: f32,
        /// u [m/s].
        pub u: f32,
        /// v [m/s].
        pub v: f32,
        /// r [rad/s].
        pub r: f32,
        /// δ [rad].
        pub delta: f32,
        /// I [s].
        pub integ: f32,
        /// y_e [m].
        pub y_e: f32,
        /// φ_e [rad].
        pub phi_e: f32,
        /// σ1 [m/s].
        pub sigma1: f32,
        /// σ2 [rad].
        pub sigma2: f32,
        /// σ3 [rad/s].
        pub sigma3: f32,
        /// σ4 [rad/s²].
        pub sigma4: f32,
        /// Chattering measure M [deg].
        pub chatter: f32,
        /// 1 if this sample was written (the lane was alive).
        pub valid: u32,
    }
}

const _: () = {
    assert!(size_of::<MmgParams>() == 48 * 4);
    assert!(size_of::<EnvParams>() == 24 * 4);
    assert!(size_of::<SteeringParams>() == 16);
    assert!(size_of::<CostParams>() == 24 * 4);
    assert!(size_of::<StartState>() == 16 * 4 + MAX_CHATTER_WINDOW * 4);
    assert!(offset_of!(StartState, window) == 16 * 4);
    assert!(offset_of!(Params, env) == size_of::<MmgParams>());
    assert!(offset_of!(Params, dt) == 48 * 4 + 24 * 4 + 16 + 24 * 4 + size_of::<StartState>());
    assert!(size_of::<Params>() == 48 * 4 + 24 * 4 + 16 + 24 * 4 + size_of::<StartState>() + 32);
    assert!(size_of::<Leg>() == 48);
    assert!(size_of::<Genome>() == 32);
    assert!(size_of::<LaneResult>() == 80);
    assert!(size_of::<DispatchInfo>() == 32);
    assert!(size_of::<TraceRecord>() == 64);
};

/// The layouts of every buffer struct, for the naga comparison test.
pub fn struct_layouts() -> Vec<StructLayout> {
    vec![
        MmgParams::layout(),
        EnvParams::layout(),
        SteeringParams::layout(),
        CostParams::layout(),
        StartState::layout(),
        Params::layout(),
        Leg::layout(),
        Genome::layout(),
        LaneResult::layout(),
        DispatchInfo::layout(),
        TraceRecord::layout(),
    ]
}

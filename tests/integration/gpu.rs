//! The GPU backend against the CPU reference.
//!
//! `layout_matches_wgsl` needs no GPU. Every other test needs an adapter: without one it prints
//! a visible `SKIPPED` line on stderr and passes, unless `DETUNE_REQUIRE_GPU=1`, where it fails.
//! On a machine without a GPU, Mesa's lavapipe is one:
//! `WGPU_BACKEND=vulkan NODEVICE_SELECT=1 DETUNE_REQUIRE_GPU=1 cargo test --test integration gpu`.
//!
//! The GPU tests share one evaluator for the paper circle shortened to 600 s (t_D = 400 s stays
//! inside it), so the kernel is compiled once and lavapipe's CPU-emulated run stays short.

use std::io::Write;
use std::sync::{Mutex, MutexGuard, OnceLock, PoisonError};

use detune::eval::gpu::kernel::{self, Kernel};
use detune::eval::gpu::layout::{
    self, struct_layouts, MAX_CHATTER_WINDOW, MAX_LEGS, WORKGROUP_SIZE,
};
use detune::eval::gpu::ParamsMemory;
use detune::eval::gpu::{GpuDevice, GpuError, GpuEvaluator};
use detune::eval::{CpuEvaluator, Evaluator};
use detune::model::cost::CostSummary;
use detune::scenario::{ControllerSpec, Scenario, ScenarioSpec};

use crate::common::builtin;
use detune::sim::{simulate, NoSink, Run, SimParams, Trajectory};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Duration of the shared test scenario [s]: long enough to contain t_D = 400 s and 200 s of
/// tracking after it, short enough for lavapipe.
const TEST_DURATION_S: f64 = 600.0;

/// Writes past the test harness's capture, so skips and measured spreads show in every log.
fn note(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

fn scenario() -> Scenario {
    let mut spec = ScenarioSpec::builtin("paper-circle").expect("built-in scenario");
    spec.simulation.duration_s = TEST_DURATION_S;
    Scenario::resolve(spec, None, None).expect("paper circle resolves")
}

fn require_gpu() -> bool {
    std::env::var("DETUNE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// The shared evaluator, or `None` (after a visible skip line) when there is no adapter.
fn shared_gpu(test: &str) -> Option<MutexGuard<'static, GpuEvaluator>> {
    static SHARED: OnceLock<Result<Mutex<GpuEvaluator>, String>> = OnceLock::new();
    let shared = SHARED.get_or_init(|| {
        let gpu = GpuDevice::request().map_err(|e| e.to_string())?;
        note(&format!("gpu tests run on {}", gpu.summary().describe()));
        GpuEvaluator::with_device(gpu, &scenario())
            .map(Mutex::new)
            .map_err(|e| e.to_string())
    });
    match shared {
        Ok(m) => Some(m.lock().unwrap_or_else(PoisonError::into_inner)),
        Err(e) if require_gpu() => panic!("DETUNE_REQUIRE_GPU=1 but the GPU backend failed: {e}"),
        Err(e) => {
            note(&format!("SKIPPED {test}: no usable GPU adapter ({e})"));
            None
        }
    }
}

/// `count` gain vectors uniform in the default DE box, k3 ≤ k4 repaired by swapping.
fn random_gains(seed: u64, count: usize) -> Vec<f64> {
    let c = ControllerSpec::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count * 6);
    for _ in 0..count {
        let mut k: [f64; 6] = std::array::from_fn(|i| rng.random_range(c.lower[i]..c.upper[i]));
        if k[3] > k[4] {
            k.swap(3, 4);
        }
        out.extend_from_slice(&k);
    }
    out
}

fn cpu_eval<T: detune::eval::cpu::CpuPrecision>(
    sc: &Scenario,
    genomes: &[f64],
) -> Vec<CostSummary> {
    // The scalar path: the GPU mirrors the scalar model and its libm-accurate functions.
    let mut cpu = CpuEvaluator::<T>::scalar(sc, 0).expect("cpu backend");
    let mut out = vec![CostSummary::default(); genomes.len() / 6];
    cpu.evaluate(genomes, &mut out).expect("cpu evaluation");
    out
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

fn quantiles(mut v: Vec<f64>) -> String {
    if v.is_empty() {
        return "(none)".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |percent: usize| v[(v.len() - 1) * percent / 100];
    format!(
        "median {:.2e}, p90 {:.2e}, p99 {:.2e}, max {:.2e} (n = {})",
        q(50),
        q(90),
        q(99),
        q(100),
        v.len()
    )
}

// ---------------------------------------------------------------------------------------------
// CPU only.

fn naga_module(src: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("WGSL does not parse:\n{}", e.emit_to_string(src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("WGSL does not validate:\n{}", e.emit_to_string(src)));
    module
}

/// Every file of the kernel parses and validates together with the files before it, with the
/// params binding of `memory`.
fn every_prefix_validates(memory: ParamsMemory) {
    let mut prefix = String::new();
    for (name, text) in kernel::shader_files(memory) {
        prefix.push_str(&text);
        prefix.push('\n');
        let module = naga::front::wgsl::parse_str(&prefix).unwrap_or_else(|e| {
            panic!(
                "{name} (with the files before it, params {memory:?}) does not parse:\n{}",
                e.emit_to_string(&prefix)
            )
        });
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .unwrap_or_else(|e| {
            panic!(
                "{name} (with the files before it, params {memory:?}) does not validate:\n{}",
                e.emit_to_string(&prefix)
            )
        });
    }
}

fn constant(module: &naga::Module, name: &str) -> naga::Literal {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("WGSL has no constant {name}"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(l) => l,
        ref e => panic!("constant {name} is not a literal: {e:?}"),
    }
}

/// Every prefix of the shader files (layout, layout + real, ...) parses and validates, so a
/// broken file is named; every buffer struct has the Rust member names, offsets and sizes; the
/// shared constants, the workgroup size and the bindings agree with the Rust side.
#[test]
fn layout_matches_wgsl() {
    for memory in [ParamsMemory::Storage, ParamsMemory::Uniform(64)] {
        every_prefix_validates(memory);
    }
    naga_module(kernel::FMA_PROBE_SOURCE);
    let src = kernel::shader_source(ParamsMemory::Storage);
    let module = naga_module(&src);
    let ctx = module.to_ctx();

    for rust in struct_layouts() {
        let (_, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(rust.name))
            .unwrap_or_else(|| panic!("WGSL has no struct {}", rust.name));
        let naga::TypeInner::Struct { ref members, span } = ty.inner else {
            panic!("WGSL {} is not a struct", rust.name);
        };
        let wgsl: Vec<(String, usize, usize)> = members
            .iter()
            .map(|m| {
                (
                    m.name.clone().unwrap_or_default(),
                    m.offset as usize,
                    module.types[m.ty].inner.size(ctx) as usize,
                )
            })
            .collect();
        let rust_members: Vec<(String, usize, usize)> = rust
            .members
            .iter()
            .map(|m| (m.name.to_string(), m.offset, m.size))
            .collect();
        assert_eq!(wgsl, rust_members, "members of {}", rust.name);
        assert_eq!(span as usize, rust.size, "size of {}", rust.name);
        // An array member matches a Rust `[f32; N]` / `[u32; N]` only with no padding between
        // elements: 4-byte scalars at stride 4, or `vec4`s of them at stride 16 (the form a
        // uniform buffer can hold).
        for m in members {
            if let naga::TypeInner::Array { base, size, stride } = module.types[m.ty].inner {
                let name = m.name.as_deref().unwrap_or_default();
                let naga::ArraySize::Constant(n) = size else {
                    panic!("{}.{name} is a runtime-sized array", rust.name);
                };
                let scalar = |inner: &naga::TypeInner| {
                    matches!(
                        inner,
                        naga::TypeInner::Scalar(naga::Scalar {
                            kind: naga::ScalarKind::Float | naga::ScalarKind::Uint,
                            width: 4
                        })
                    )
                };
                let per_element = match &module.types[base].inner {
                    inner if scalar(inner) => 1,
                    naga::TypeInner::Vector {
                        size: naga::VectorSize::Quad,
                        scalar: s,
                    } if scalar(&naga::TypeInner::Scalar(*s)) => 4,
                    _ => panic!(
                        "{}.{name} is not an array of 4-byte scalars or vec4s",
                        rust.name
                    ),
                };
                assert_eq!(stride, 4 * per_element, "stride of {}.{name}", rust.name);
                if (rust.name, name) == ("StartState", "window") {
                    assert_eq!(
                        n.get() as usize * per_element as usize,
                        MAX_CHATTER_WINDOW,
                        "StartState.window"
                    );
                }
            }
        }
    }

    let u32_const = |name: &str| match constant(&module, name) {
        naga::Literal::U32(v) => v,
        l => panic!("{name} is {l:?}, expected u32"),
    };
    assert_eq!(u32_const("MAX_LEGS") as usize, MAX_LEGS);
    assert_eq!(u32_const("MAX_CHATTER_WINDOW") as usize, MAX_CHATTER_WINDOW);
    // The workgroup size is pipeline-overridable; its default is the Rust one.
    let (_, size) = module
        .overrides
        .iter()
        .find(|(_, o)| o.name.as_deref() == Some("WORKGROUP_SIZE"))
        .expect("WGSL has no override WORKGROUP_SIZE");
    let default = size.init.map(|e| &module.global_expressions[e]);
    assert!(
        matches!(default, Some(naga::Expression::Literal(naga::Literal::U32(n))) if *n == WORKGROUP_SIZE),
        "WORKGROUP_SIZE defaults to {default:?}"
    );
    assert_eq!(u32_const("LEG_LINE"), layout::LEG_LINE);
    assert_eq!(u32_const("LEG_ARC"), layout::LEG_ARC);

    use std::f64::consts::PI;
    for (name, want) in [
        ("PI", PI),
        ("TAU", std::f64::consts::TAU),
        ("RAD_TO_DEG", 180.0 / PI),
        ("EIGHT_OVER_PI", 8.0 / PI),
        ("ONE_SIXTH", 1.0 / 6.0),
        ("ONE_120TH", 1.0 / 120.0),
        ("ONE_THIRD", 1.0 / 3.0),
        ("ONE_30TH", 1.0 / 30.0),
        ("ONE_840TH", 1.0 / 840.0),
    ] {
        let want = <f32 as detune::numerics::real::Real>::from_f64(want);
        match constant(&module, name) {
            naga::Literal::F32(got) => {
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "{name}: WGSL {got}, Rust {want}"
                )
            }
            l => panic!("{name} is {l:?}, expected f32"),
        }
    }
    // The tanh clamp changes nothing for a correct f32 tanh.
    let sat = match constant(&module, "TANH_SATURATION") {
        naga::Literal::F32(v) => v,
        l => panic!("TANH_SATURATION is {l:?}"),
    };
    assert_eq!(sat.tanh(), 1.0);
    assert_eq!((-sat).tanh(), -1.0);

    let entry = module
        .entry_points
        .iter()
        .find(|e| e.name == kernel::ENTRY_POINT)
        .expect("entry point");
    let overrides = entry
        .workgroup_size_overrides
        .expect("an overridable workgroup size");
    assert!(overrides[0].is_some() && overrides[1].is_none() && overrides[2].is_none());
    assert_eq!(entry.workgroup_size[1..], [1, 1]);

    let expect_binding = [
        (kernel::binding::PARAMS, "params", "Params"),
        (kernel::binding::LEGS, "legs", "Leg"),
        (kernel::binding::GENOMES, "genomes", "Genome"),
        (kernel::binding::RESULTS, "results", "LaneResult"),
        (kernel::binding::INFO, "info", "DispatchInfo"),
        (kernel::binding::TRACE, "trace", "TraceRecord"),
    ];
    for (binding, var, element) in expect_binding {
        let (_, g) = module
            .global_variables
            .iter()
            .find(|(_, g)| g.name.as_deref() == Some(var))
            .unwrap_or_else(|| panic!("WGSL has no global {var}"));
        let rb = g.binding.as_ref().expect("bound global");
        assert_eq!((rb.group, rb.binding), (0, binding), "binding of {var}");
        let ty = &module.types[g.ty];
        let inner_name = match ty.inner {
            naga::TypeInner::Array { base, .. } => module.types[base].name.clone(),
            _ => ty.name.clone(),
        };
        assert_eq!(
            inner_name.as_deref(),
            Some(element),
            "element type of {var}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// GPU against the CPU reference.

/// Feasibility may differ between precisions only for a lane whose largest |y_e| after t_D is
/// within this distance of D [m]. The y_e differences between GPU, CPU f32 and f64 measured over
/// the first 300 s stay below 2 mm (`gpu_trajectories_follow_cpu_step_by_step`); 1 m leaves room
/// for their growth up to 600 s.
const BOUND_MARGIN_M: f64 = 1.0;

/// Largest relative J difference allowed between any two of GPU, CPU f32 and CPU f64 for a
/// lane feasible in all three. Measured on 257 seeded lanes (docs/gpu.md): CPU f32 vs f64
/// differ by 5e-7 (median) to 8e-5 (max), the GPU vs CPU f32 by 2e-7 to 1e-5. J is a mean over
/// 6000 steps of a closed loop that amplifies rounding, so the tolerance is ten times the
/// largest f32/f64 spread, rounded up: far below what a modelling slip moves J by (dropping the
/// wave drift or one x_G term changes J by percent).
const J_REL_TOL: f64 = 1e-3;

/// The largest |y_e| at t ≥ t_D of `gains` in the f64 model [m].
fn max_ye_after_bound(sc: &Scenario, gains: &[f64]) -> f64 {
    let p = SimParams::<f64>::new(sc).expect("params");
    let mut traj = Trajectory::default();
    simulate(&p, &std::array::from_fn(|i| gains[i]), &mut traj);
    let t_d = sc.spec.cost.track_bound_after_s;
    traj.rows
        .iter()
        .filter(|r| r.t >= t_d - 1e-9)
        .map(|r| r.y_e.abs())
        .fold(0.0, f64::max)
}

/// On 256 fresh seeded gain vectors in the DE box plus the baseline gains: feasibility agrees
/// (up to lanes within `BOUND_MARGIN_M` of the bound), J agrees within `J_REL_TOL` for feasible
/// lanes, and the GPU is closer to the CPU f32 path than the CPU f32 path is to f64 — what
/// tells a modelling difference (it would not shrink) from rounding (it does). Closer in the
/// median and the 90th percentile always; in the largest difference too where the device fuses
/// `fma` as the CPU does (a driver that multiplies and adds, as llvmpipe does, rounds differently
/// wherever the model fuses, and one chaotic lane then sets the maximum).
#[test]
fn gpu_agrees_with_cpu_f32_and_f64() {
    let Some(mut gpu) = shared_gpu("gpu_agrees_with_cpu_f32_and_f64") else {
        return;
    };
    let sc = scenario();
    let mut genomes = ControllerSpec::default().baseline_gains.to_vec();
    genomes.extend(random_gains(0x5eed_0001, 256));
    let rows = genomes.len() / 6;
    let f64r = cpu_eval::<f64>(&sc, &genomes);
    let f32r = cpu_eval::<f32>(&sc, &genomes);
    let mut gpur = vec![CostSummary::default(); rows];
    gpu.evaluate(&genomes, &mut gpur).expect("gpu evaluation");
    let fused = gpu.context_mut().device().fuses_fma().expect("fma probe");

    let d = sc.spec.cost.track_bound_m;
    let mut mismatches = Vec::new();
    let (mut f32_f64, mut gpu_f32, mut gpu_f64) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..rows {
        let (a, b, c) = (&f64r[i], &f32r[i], &gpur[i]);
        for r in [a, b, c] {
            assert!(
                r.j.is_finite() && r.violation.is_finite(),
                "lane {i}: non-finite result {r:?}"
            );
        }
        if a.feasible != b.feasible || b.feasible != c.feasible || a.runaway != c.runaway {
            let max_ye = max_ye_after_bound(&sc, &genomes[6 * i..6 * i + 6]);
            mismatches.push((i, a.feasible, b.feasible, c.feasible, max_ye));
            continue;
        }
        if a.feasible {
            f32_f64.push(rel(b.j, a.j));
            gpu_f32.push(rel(c.j, b.j));
            gpu_f64.push(rel(c.j, a.j));
        }
    }
    let feasible = f32_f64.len();
    note(&format!(
        "gpu agreement on {rows} lanes ({feasible} feasible in all, {} feasibility mismatches; \
         the device {} fma):\n  \
         J rel. diff CPU f32 vs f64: {}\n  J rel. diff GPU vs CPU f32: {}\n  \
         J rel. diff GPU vs CPU f64: {}",
        mismatches.len(),
        if fused { "fuses" } else { "does not fuse" },
        quantiles(f32_f64.clone()),
        quantiles(gpu_f32.clone()),
        quantiles(gpu_f64.clone())
    ));
    for &(i, f64_ok, f32_ok, gpu_ok, max_ye) in &mismatches {
        note(&format!(
            "  lane {i}: feasible f64 {f64_ok} f32 {f32_ok} gpu {gpu_ok}, max |y_e| after t_D = {max_ye:.3} m"
        ));
        assert!(
            (max_ye - d).abs() <= BOUND_MARGIN_M,
            "lane {i}: feasibility differs (f64 {f64_ok}, f32 {f32_ok}, gpu {gpu_ok}) although its \
             max |y_e| after t_D, {max_ye:.3} m, is not within {BOUND_MARGIN_M} m of D = {d} m"
        );
    }
    assert!(
        gpur[0].feasible,
        "the baseline gains are feasible on the GPU"
    );
    assert!(
        feasible >= 20,
        "too few feasible lanes ({feasible}) to compare J"
    );
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let quantile = |v: &[f64], percent: usize| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[(v.len() - 1) * percent / 100]
    };
    for (what, v) in [
        ("CPU f32 vs f64", &f32_f64),
        ("GPU vs CPU f32", &gpu_f32),
        ("GPU vs CPU f64", &gpu_f64),
    ] {
        assert!(
            worst(v) <= J_REL_TOL,
            "{what}: J differs by {:.3e} > {J_REL_TOL:e}",
            worst(v)
        );
    }
    let closer = |percent| quantile(&gpu_f32, percent) < quantile(&f32_f64, percent);
    assert!(
        closer(50) && closer(90) && (!fused || worst(&gpu_f32) < worst(&f32_f64)),
        "the GPU is not closer to CPU f32 than f32 is to f64 (median {:.2e} vs {:.2e}, p90 {:.2e} \
         vs {:.2e}, max {:.2e} vs {:.2e}, fused fma: {fused}): the GPU computes something else \
         than the f32 model",
        quantile(&gpu_f32, 50),
        quantile(&f32_f64, 50),
        quantile(&gpu_f32, 90),
        quantile(&f32_f64, 90),
        worst(&gpu_f32),
        worst(&f32_f64)
    );
}

/// Largest absolute differences over a recorded stretch: x, y [m], ψ [rad], u, v [m/s],
/// r [rad/s], δ [rad], I [s], y_e [m], φ_e [rad], σ1..σ4, M [deg].
const TRACE_FIELDS: [&str; 15] = [
    "x", "y", "psi", "u", "v", "r", "delta", "integ", "y_e", "phi_e", "sigma1", "sigma2", "sigma3",
    "sigma4", "chatter",
];

fn trace_row_gpu(r: &detune::eval::gpu::TraceRecord) -> [f64; 15] {
    [
        r.x, r.y, r.psi, r.u, r.v, r.r, r.delta, r.integ, r.y_e, r.phi_e, r.sigma1, r.sigma2,
        r.sigma3, r.sigma4, r.chatter,
    ]
    .map(f64::from)
}

/// Records the same quantities from the CPU run, at the working precision, converted to f64.
#[derive(Default)]
struct CpuTrace(Vec<[f64; 15]>);

impl<T: detune::numerics::real::Scalar> detune::sim::Sink<T> for CpuTrace {
    const RECORDS: bool = true;
    fn record(&mut self, rec: &detune::sim::StepRecord<T>) {
        let s = &rec.state;
        let (e, c) = (&rec.errors, &rec.control);
        self.0.push(
            [
                s.x,
                s.y,
                s.psi,
                s.u,
                s.v,
                s.r,
                s.delta,
                s.integ,
                e.y_e,
                e.phi_e,
                c.sigma[0],
                c.sigma[1],
                c.sigma[2],
                c.sigma[3],
                rec.chatter,
            ]
            .map(|x| x.to_f64()),
        );
    }
}

fn cpu_trace<T: detune::numerics::real::Scalar>(sc: &Scenario, gains: &[f64]) -> Vec<[f64; 15]> {
    let p = SimParams::<T>::new(sc).expect("params");
    let mut sink = CpuTrace::default();
    simulate(
        &p,
        &std::array::from_fn(|i| T::from_f64(gains[i])),
        &mut sink,
    );
    sink.0
}

/// Largest |a − b| per quantity over the first `steps` + 1 samples.
fn max_diffs(a: &[[f64; 15]], b: &[[f64; 15]], steps: usize) -> [f64; 15] {
    let mut out = [0.0; 15];
    for (ra, rb) in a.iter().zip(b).take(steps + 1) {
        for q in 0..15 {
            out[q] = f64::max(out[q], (ra[q] - rb[q]).abs());
        }
    }
    out
}

/// Allowed |GPU − CPU f32| per quantity over the first 300 s, in the units of `TRACE_FIELDS`:
/// about ten times the largest difference measured on lavapipe (docs/gpu.md), which is itself
/// below the CPU f32 − f64 difference of the same quantity.
const TRACE_TOL: [f64; 15] = [
    2e-2, 2e-2, 2e-5, 2e-4, 2e-4, 4e-6, 1e-4, 2e-3, 1e-2, 2e-5, 2e-4, 2e-5, 4e-6, 4e-6, 5e-3,
];

/// Three lanes (the baseline and two seeded random gain vectors) recorded every step for the
/// first 300 s follow the CPU f32 trajectory within `TRACE_TOL`, sample by sample, and stay as
/// close to the f64 trajectory as the CPU f32 run does (up to a factor 2 and the tolerance).
#[test]
fn gpu_trajectories_follow_cpu_step_by_step() {
    let Some(mut gpu) = shared_gpu("gpu_trajectories_follow_cpu_step_by_step") else {
        return;
    };
    let sc = scenario();
    let steps = 3000; // 300 s
    assert!((steps as f64 * sc.spec.simulation.dt_s - 300.0).abs() < 1e-9);
    let mut genomes = ControllerSpec::default().baseline_gains.to_vec();
    genomes.extend(random_gains(0x5eed_0002, 2));
    let (_, traces) = gpu
        .evaluate_traced(&genomes, 3, steps)
        .expect("traced gpu evaluation");
    assert_eq!(traces.len(), 3);
    for (lane, trace) in traces.iter().enumerate() {
        let gains = &genomes[6 * lane..6 * lane + 6];
        assert_eq!(trace.len(), steps + 1);
        assert!(
            trace.iter().all(|r| r.valid == 1),
            "lane {lane}: the GPU trace has gaps"
        );
        let gpu_rows: Vec<[f64; 15]> = trace.iter().map(trace_row_gpu).collect();
        let f32_rows = cpu_trace::<f32>(&sc, gains);
        let f64_rows = cpu_trace::<f64>(&sc, gains);
        assert!(
            f32_rows.len() > steps && f64_rows.len() > steps,
            "lane {lane} ran away"
        );
        assert_eq!(
            gpu_rows[0][..10],
            f32_rows[0][..10],
            "lane {lane}: initial states differ"
        );
        let gpu_f32 = max_diffs(&gpu_rows, &f32_rows, steps);
        let f32_f64 = max_diffs(&f32_rows, &f64_rows, steps);
        let gpu_f64 = max_diffs(&gpu_rows, &f64_rows, steps);
        let mut table = format!("trajectory lane {lane}, max |difference| over 300 s:");
        for q in 0..15 {
            table.push_str(&format!(
                "\n  {:8} gpu-f32 {:.2e}  f32-f64 {:.2e}  gpu-f64 {:.2e}  (tol {:.0e})",
                TRACE_FIELDS[q], gpu_f32[q], f32_f64[q], gpu_f64[q], TRACE_TOL[q]
            ));
        }
        note(&table);
        for q in 0..15 {
            assert!(
                gpu_f32[q] <= TRACE_TOL[q],
                "lane {lane}: {} differs from CPU f32 by {:.3e} > {:.0e}",
                TRACE_FIELDS[q],
                gpu_f32[q],
                TRACE_TOL[q]
            );
            assert!(
                gpu_f64[q] <= 2.0 * f32_f64[q] + TRACE_TOL[q],
                "lane {lane}: {} is {:.3e} from f64, CPU f32 only {:.3e}",
                TRACE_FIELDS[q],
                gpu_f64[q],
                f32_f64[q]
            );
        }
    }
}

/// Gains far outside the DE box — of order one (the rudder sticks at ±35°), huge, tiny, and a
/// k2 above the loop-sign limit k2* — make runs that diverge or lose the path. Every one is
/// reported infeasible with a finite J and violation, never NaN, as on the CPU.
#[test]
fn divergent_lanes_are_infeasible_and_finite() {
    let Some(mut gpu) = shared_gpu("divergent_lanes_are_infeasible_and_finite") else {
        return;
    };
    let sc = scenario();
    #[rustfmt::skip]
    let genomes: Vec<f64> = [
        [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        [0.05, 50.0, 0.1, 0.5, 5.0, 1000.0],
        [10.0, 1000.0, 10.0, 100.0, 1000.0, 1e6],
        [1e-7, 1e-6, 1e-7, 1e-7, 1e-7, 1e-6],
        [5e-3, 15.0, 0.08, 0.02, 1.0, 200.0],
        [1e3, 1e4, 1e2, 1e3, 1e4, 1e7],
    ]
    .concat();
    let rows = genomes.len() / 6;
    let cpu = cpu_eval::<f32>(&sc, &genomes);
    let mut out = vec![CostSummary::default(); rows];
    gpu.evaluate(&genomes, &mut out).expect("gpu evaluation");
    for (i, (g, c)) in out.iter().zip(&cpu).enumerate() {
        note(&format!(
            "divergent lane {i}: gpu feasible {} runaway {} steps {} J {:.4e} violation {:.1} | \
             cpu f32 feasible {} runaway {} steps {}",
            g.feasible,
            g.runaway,
            g.steps_run,
            g.j,
            g.violation,
            c.feasible,
            c.runaway,
            c.steps_run
        ));
        assert!(!c.feasible, "test fixture: lane {i} is feasible on the CPU");
        assert!(!g.feasible, "lane {i} is feasible on the GPU");
        assert!(
            g.j.is_finite() && g.violation.is_finite() && g.violation > 0.0,
            "lane {i}: J {} violation {}",
            g.j,
            g.violation
        );
        for v in g.terms.as_array() {
            assert!(v.is_finite(), "lane {i}: a term is {v}");
        }
        assert_eq!(
            g.runaway, c.runaway,
            "lane {i}: runaway differs from the CPU"
        );
    }
    assert!(
        out.iter().any(|g| g.runaway),
        "no lane ran away: the fixture is too tame"
    );
}

/// A lane's result depends only on its genome: evaluating a shuffled batch gives the shuffled
/// results, bit for bit, whichever workgroup and neighbours a genome lands with.
#[test]
fn permuting_a_batch_permutes_its_results() {
    let Some(mut gpu) = shared_gpu("permuting_a_batch_permutes_its_results") else {
        return;
    };
    let rows = 80; // one full workgroup of 64 and a partial one
    let genomes = random_gains(0x5eed_0003, rows);
    let mut order: Vec<usize> = (0..rows).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0004);
    for i in (1..rows).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let shuffled: Vec<f64> = order
        .iter()
        .flat_map(|&i| genomes[6 * i..6 * i + 6].iter().copied())
        .collect();
    let base = gpu.evaluate_totals(&genomes).expect("gpu evaluation");
    let perm = gpu.evaluate_totals(&shuffled).expect("gpu evaluation");
    for (slot, &i) in order.iter().enumerate() {
        assert_eq!(
            perm[slot], base[i],
            "genome {i} moved to lane {slot} changed its result"
        );
    }
    let again = gpu.evaluate_totals(&genomes).expect("gpu evaluation");
    assert_eq!(again, base, "the same batch twice gave different results");
}

/// A batch split into many dispatches (forced limit of 7 lanes, so partial workgroups and
/// several submissions) gives the results of one dispatch bit for bit, and recorded lanes keep
/// their batch index across the split.
#[test]
fn split_dispatches_match_one_dispatch() {
    let Some(mut gpu) = shared_gpu("split_dispatches_match_one_dispatch") else {
        return;
    };
    let genomes = random_gains(0x5eed_0005, 40);
    let whole = gpu.evaluate_totals(&genomes).expect("one dispatch");
    let (_, whole_trace) = gpu.evaluate_traced(&genomes, 10, 50).expect("traced");
    gpu.context_mut().set_dispatch_limit(Some(7));
    let limit = gpu.context_mut().lanes_per_dispatch();
    let split = gpu.evaluate_totals(&genomes);
    let split_trace = gpu.evaluate_traced(&genomes, 10, 50);
    gpu.context_mut().set_dispatch_limit(None);
    assert_eq!(limit, 7);
    assert_eq!(split.expect("split dispatches"), whole);
    let (_, split_trace) = split_trace.expect("split traced");
    assert_eq!(split_trace, whole_trace);
    assert!(gpu.context_mut().lanes_per_dispatch() >= 40);
}

/// Bad input and impossible requests are `Err`s, never panics: malformed and non-finite genes,
/// a result slice of the wrong length, an unknown scenario index, an invalid WGSL module, a
/// trace larger than the device binds. An empty batch is fine.
#[test]
fn bad_input_is_an_error_not_a_panic() {
    let Some(mut gpu) = shared_gpu("bad_input_is_an_error_not_a_panic") else {
        return;
    };
    let base = ControllerSpec::default().baseline_gains.to_vec();
    let mut out = vec![CostSummary::default(); 1];
    let mut nan = base.clone();
    nan[2] = f64::NAN;
    let mut huge = base.clone();
    huge[5] = 1e39; // finite in f64, infinite in f32
    for (what, genes) in [("NaN", &nan), ("1e39", &huge)] {
        let r = gpu.evaluate(genes, &mut out);
        assert!(
            matches!(r, Err(ref e) if matches!(e.backend::<GpuError>(), Some(GpuError::Input(_)))),
            "{what}: {r:?}"
        );
    }
    let r = gpu.evaluate(&base[..5], &mut out);
    assert!(
        matches!(r, Err(ref e) if matches!(e.backend::<GpuError>(), Some(GpuError::Input(_)))),
        "{r:?}"
    );
    let r = gpu.evaluate(&base, &mut []);
    assert!(
        matches!(r, Err(ref e) if matches!(e.backend::<GpuError>(), Some(GpuError::Input(_)))),
        "{r:?}"
    );
    assert!(gpu.evaluate(&[], &mut []).is_ok(), "an empty batch");

    let mut genome = detune::eval::gpu::pack_genomes(&base).expect("pack")[0];
    genome.scenario = 3;
    let r = gpu.context_mut().run(&[genome], None);
    assert!(matches!(r, Err(GpuError::Input(_))), "{r:?}");

    let device = gpu.context_mut().device().device().clone();
    let r = Kernel::new(&device, "fn broken( {");
    assert!(matches!(r, Err(GpuError::Shader(_))), "{r:?}");
    let r = Kernel::new(&device, "@compute @workgroup_size(1) fn other() {}");
    assert!(
        matches!(r, Err(GpuError::Pipeline(_))),
        "no `evaluate` entry point: {r:?}"
    );

    let limit = device.limits().max_storage_buffer_binding_size;
    let steps = gpu.params().steps;
    let row = std::mem::size_of::<detune::eval::gpu::TraceRecord>() as u64;
    let lanes = usize::try_from(limit / (row * (steps as u64 + 1)) + 1).expect("lanes");
    let many = base.repeat(lanes);
    let r = gpu.evaluate_traced(&many, lanes, steps);
    assert!(
        matches!(r, Err(ref e) if matches!(e.backend::<GpuError>(), Some(GpuError::BufferTooLarge { .. }))),
        "a trace of {lanes} lanes: {r:?}"
    );

    // The device is still usable after all of that.
    gpu.evaluate(&base, &mut out)
        .expect("evaluation after errors");
    assert!(out[0].feasible);
}

/// `probe` finds the adapter the tests run on, and the description names it.
#[test]
fn probe_and_describe_name_the_adapter() {
    let Some(gpu) = shared_gpu("probe_and_describe_name_the_adapter") else {
        return;
    };
    let found = detune::eval::gpu::probe().expect("probe finds the adapter the tests use");
    assert_eq!(&found, gpu.adapter());
    assert_eq!(
        gpu.describe(),
        format!("gpu ({}, {})", found.name, found.backend)
    );
}

/// With no usable backend (`WGPU_BACKEND=metal` on a machine without Metal, run in a child
/// process so the environment of the other tests is untouched), `probe` says `None` and the
/// constructor returns `GpuError::NoAdapter` instead of panicking.
#[test]
fn no_adapter_is_an_error() {
    const CHILD: &str = "DETUNE_NO_ADAPTER_CHILD";
    if std::env::var_os(CHILD).is_some() {
        assert_eq!(detune::eval::gpu::probe(), None);
        let r = GpuEvaluator::new(&scenario());
        assert!(
            matches!(r, Err(ref e) if matches!(e.backend::<GpuError>(), Some(GpuError::NoAdapter(_)))),
            "{r:?}"
        );
        return;
    }
    if cfg!(target_os = "macos") || cfg!(target_os = "ios") {
        note("SKIPPED no_adapter_is_an_error: Metal exists here");
        return;
    }
    let exe = std::env::current_exe().expect("test binary");
    let status = std::process::Command::new(exe)
        .args([
            "--exact",
            "gpu::no_adapter_is_an_error",
            "--test-threads",
            "1",
        ])
        .env(CHILD, "1")
        .env("WGPU_BACKEND", "metal")
        .stdout(std::process::Stdio::null())
        .status()
        .expect("run the child test");
    assert!(status.success(), "the child test failed: {status}");
}

/// Throughput in instance-steps per second (one RK4 step of one ship with its controller and
/// cost update) of the CPU backends and the GPU on the full 1500 s paper circle, best of two
/// runs per population. On lavapipe the "GPU" is the CPU: its figure is CPU-emulated.
/// `WGPU_BACKEND=vulkan NODEVICE_SELECT=1 cargo test --test integration gpu_throughput -- --ignored --nocapture`
#[test]
#[ignore = "a measurement, not a check: run it explicitly"]
fn gpu_throughput() {
    let Some(mut shared) = shared_gpu("gpu_throughput") else {
        return;
    };
    let spec = ScenarioSpec::builtin("paper-circle").expect("built-in scenario");
    let sc = Scenario::resolve(spec, None, None).expect("paper circle resolves");
    let gpu_device = shared.context_mut().device().clone();
    // `shared` stays held: no other GPU test runs on the device meanwhile.
    let mut gpu = GpuEvaluator::with_device(gpu_device, &sc).expect("gpu backend");
    let adapter = gpu.adapter().clone();
    let label = if adapter.is_software() {
        "CPU-emulated GPU"
    } else {
        "GPU"
    };
    let steps = sc.steps() as f64;
    let mut cpu32 = CpuEvaluator::<f32>::new(&sc, 0).expect("cpu backend");
    let mut cpu64 = CpuEvaluator::<f64>::new(&sc, 0).expect("cpu backend");
    note(&format!(
        "throughput on the paper circle, {} steps per run; {} = {}; CPU = {} / {}",
        sc.steps(),
        label,
        adapter.describe(),
        cpu32.describe(),
        cpu64.describe()
    ));
    let time = |e: &mut dyn Evaluator, genomes: &[f64]| {
        let mut out = vec![CostSummary::default(); genomes.len() / 6];
        let mut best = f64::INFINITY;
        for _ in 0..2 {
            let t = std::time::Instant::now();
            e.evaluate(genomes, &mut out).expect("evaluation");
            best = best.min(t.elapsed().as_secs_f64());
        }
        best
    };
    time(&mut gpu, &random_gains(1, 1)); // compile and warm up
    for population in [60, 256, 1024] {
        let genomes = random_gains(0x5eed_0006, population);
        let work = steps * population as f64;
        let g = time(&mut gpu, &genomes);
        let c32 = time(&mut cpu32, &genomes);
        let c64 = time(&mut cpu64, &genomes);
        note(&format!(
            "  population {population:5}: {label} {:.3e} instance-steps/s ({g:.2} s), \
             CPU f32 {:.3e} ({c32:.2} s), CPU f64 {:.3e} ({c64:.2} s)",
            work / g,
            work / c32,
            work / c64
        ));
    }
}

/// The paper scenario on a straight line and on a polyline (whose legs switch during the run),
/// and the paper circle, as three scenarios of one context: each genome names its scenario.
fn path_scenarios() -> Vec<Scenario> {
    use detune::model::path::PathSpec;
    let paths = [
        PathSpec::paper_circle(),
        PathSpec::Line {
            point_m: [0.0, 300.0],
            heading_deg: 10.0,
        },
        PathSpec::Polyline {
            waypoints_m: vec![
                [0.0, 200.0],
                [700.0, 450.0],
                [1400.0, 200.0],
                [2100.0, 450.0],
                [2800.0, 200.0],
                [6000.0, 300.0],
            ],
        },
    ];
    paths
        .into_iter()
        .map(|path| {
            let mut spec = ScenarioSpec::builtin("paper-circle").expect("built-in scenario");
            spec.path = path;
            spec.simulation.duration_s = TEST_DURATION_S;
            Scenario::resolve(spec, None, None).expect("scenario resolves")
        })
        .collect()
}

/// Lines and polylines (leg switching between steps) run as the CPU runs them, with several
/// scenarios in one dispatch, each lane reading its own params and legs: per scenario, the GPU
/// trace of the baseline over the first 300 s follows CPU f32 within `TRACE_TOL` (two leg
/// switches on the polyline), feasibility agrees as on the circle, and J and the violation
/// agree for every lane that ran to the end.
#[test]
fn several_scenarios_and_path_kinds_in_one_dispatch() {
    let Some(mut shared) = shared_gpu("several_scenarios_and_path_kinds_in_one_dispatch") else {
        return;
    };
    let scenarios = path_scenarios();
    let mut params = Vec::new();
    let mut legs = Vec::new();
    for sc in &scenarios {
        let (p, l) =
            layout::pack_params(&SimParams::<f32>::new(sc).expect("params")).expect("pack");
        params.push(p);
        legs.extend(l);
    }
    let device = shared.context_mut().device().clone();
    let mut ctx = detune::eval::gpu::GpuContext::new(device, &params, &legs).expect("context");
    let per_scenario = 16;
    let mut gains = Vec::new();
    for s in 0..scenarios.len() {
        gains.push(ControllerSpec::default().baseline_gains.to_vec());
        gains.push(random_gains(0x5eed_0007 + s as u64, per_scenario - 1));
    }
    // Lanes 0..3 are the baseline in each scenario (recorded), then the random ones.
    let mut lanes: Vec<(usize, Vec<f64>)> = (0..scenarios.len())
        .map(|s| (s, gains[2 * s].clone()))
        .collect();
    for s in 0..scenarios.len() {
        for g in gains[2 * s + 1].chunks(6) {
            lanes.push((s, g.to_vec()));
        }
    }
    let genomes: Vec<detune::eval::gpu::Genome> = lanes
        .iter()
        .map(|(s, g)| {
            let mut genome = detune::eval::gpu::pack_genomes(g).expect("pack")[0];
            genome.scenario = u32::try_from(*s).expect("index");
            genome
        })
        .collect();
    let steps = 3000;
    let (results, rows) = ctx
        .run(
            &genomes,
            Some(detune::eval::gpu::RecordRequest {
                lanes: scenarios.len(),
                steps,
            }),
        )
        .expect("gpu run");

    for (lane, trace) in rows.chunks(steps + 1).enumerate() {
        let sc = &scenarios[lane];
        let gpu_rows: Vec<[f64; 15]> = trace.iter().map(trace_row_gpu).collect();
        let f32_rows = cpu_trace::<f32>(sc, &lanes[lane].1);
        assert!(
            f32_rows.len() > steps,
            "scenario {lane}: the baseline ran away"
        );
        if lane == 2 {
            let north = f32_rows[steps][0];
            assert!(
                north > 1500.0,
                "the polyline run passes two waypoints (x = {north:.0} m)"
            );
        }
        let diff = max_diffs(&gpu_rows, &f32_rows, steps);
        for q in 0..15 {
            assert!(
                diff[q] <= TRACE_TOL[q],
                "scenario {lane} ({:?}): {} differs from CPU f32 by {:.3e} > {:.0e}",
                sc.spec.path,
                TRACE_FIELDS[q],
                diff[q],
                TRACE_TOL[q]
            );
        }
    }

    let mut compared_in = [0; 3];
    for (s, sc) in scenarios.iter().enumerate() {
        let idx: Vec<usize> = (0..lanes.len()).filter(|&i| lanes[i].0 == s).collect();
        let flat: Vec<f64> = idx.iter().flat_map(|&i| lanes[i].1.clone()).collect();
        let f32r = cpu_eval::<f32>(sc, &flat);
        let f64r = cpu_eval::<f64>(sc, &flat);
        let p = SimParams::<f32>::new(sc).expect("params");
        for (k, &i) in idx.iter().enumerate() {
            let g = layout::totals_of(&results[i]).summary(
                p.cost.steps,
                f64::from(p.cost.runaway_track),
                p.cost.dt,
            );
            let (a, b) = (&f64r[k], &f32r[k]);
            assert!(g.j.is_finite() && g.violation.is_finite());
            if a.feasible != g.feasible || b.feasible != g.feasible || a.runaway != g.runaway {
                let max_ye = max_ye_after_bound(sc, &lanes[i].1);
                assert!(
                    (max_ye - sc.spec.cost.track_bound_m).abs() <= BOUND_MARGIN_M,
                    "scenario {s} lane {i}: feasibility differs, max |y_e| after t_D {max_ye:.3} m"
                );
                continue;
            }
            // J is a smooth function of the gains for any run that is not cut short, feasible
            // or not (the polyline's corners make most runs exceed D after t_D).
            if !g.runaway && !a.runaway && !b.runaway {
                compared_in[s] += 1;
                assert!(
                    rel(g.j, b.j) <= J_REL_TOL && rel(b.j, a.j) <= J_REL_TOL,
                    "scenario {s} lane {i}: J gpu {} f32 {} f64 {}",
                    g.j,
                    b.j,
                    a.j
                );
                assert!(
                    (g.violation - b.violation).abs() <= 1e-3 * (1.0 + b.violation),
                    "scenario {s} lane {i}: violation gpu {} f32 {}",
                    g.violation,
                    b.violation
                );
            }
        }
    }
    note(&format!(
        "several scenarios: {} lanes in 3 scenarios, lanes that ran to the end compared per \
         scenario (circle, line, polyline): {compared_in:?}",
        lanes.len()
    ));
    assert!(
        compared_in.iter().all(|&n| n >= 3),
        "too few lanes ran to the end to compare J: {compared_in:?}"
    );
}

/// A DE run evaluated on the GPU reaches the J of the same run on the CPU f64 reference (same
/// seed) to f32 precision: the optimiser's choices are the same unless two candidates lie
/// within f32 rounding of each other, so the best J agrees to well under 1e-3.
#[test]
fn de_on_the_gpu_matches_de_on_the_cpu() {
    let Some(mut gpu) = shared_gpu("de_on_the_gpu_matches_de_on_the_cpu") else {
        return;
    };
    let sc = scenario();
    let settings = detune::de::DeSettings {
        pop: 12,
        generations: 4,
        seed: 5,
        ..Default::default()
    };
    let bounds = detune::experiment::ismc_bounds(&sc.spec.controller).unwrap();
    let baseline = sc.spec.controller.baseline_gains;
    let run = |eval: &mut dyn Evaluator| {
        let mut opt =
            detune::de::Optimizer::new(settings.clone(), bounds.clone(), Some(&baseline)).unwrap();
        let mut counted = detune::eval::Counted::new(eval);
        opt.run(&mut counted, &mut detune::de::NoObserver, None)
            .unwrap()
    };
    let on_gpu = run(&mut *gpu);
    let mut cpu = CpuEvaluator::<f64>::new(&sc, 2).unwrap();
    let on_cpu = run(&mut cpu);
    let rel = (on_gpu.best.j - on_cpu.best.j).abs() / on_cpu.best.j;
    note(&format!(
        "DE best J: gpu {} cpu-f64 {} (relative {rel:.2e})",
        on_gpu.best.j, on_cpu.best.j
    ));
    assert!(rel < 1e-3, "gpu {} vs cpu {}", on_gpu.best.j, on_cpu.best.j);
    assert_eq!(on_gpu.best.feasible, on_cpu.best.feasible);
}

// ---------------------------------------------------------------------------------------------
// Lanes that start from a snapshot (receding-horizon re-tuning, docs/model.md §8).

/// Steps done before the snapshot: 301.7 s into the 600 s test run, after the approach, with
/// the window pointer in the middle of the 50-step chattering window.
const SNAPSHOT_STEP: usize = 3017;

/// Steps of the horizons compared with the CPU (200 s: past t_D = 400 s, so the track bound D
/// applies to the later part of each horizon).
const HORIZON_STEPS: usize = 2000;

/// The largest |y_e| at t ≥ t_D of `gains` continuing `run` over `h` steps, f64 model [m].
fn horizon_max_ye_after_bound(
    sc: &Scenario,
    p: &SimParams<f64>,
    run: &Run<f64>,
    h: usize,
    gains: &[f64],
) -> f64 {
    let (hp, mut r) = run.horizon(p, h);
    let mut traj = Trajectory::default();
    r.advance(&hp, &std::array::from_fn(|i| gains[i]), h, &mut traj);
    let t_d = sc.spec.cost.track_bound_after_s;
    traj.rows
        .iter()
        .filter(|row| row.t >= t_d - 1e-9)
        .map(|row| row.y_e.abs())
        .fold(0.0, f64::max)
}

/// A horizon from t = 0 over the whole run is the fresh scenario: it packs to the same bytes as
/// `pack_params`, whose start record is that of `Run::start`. A run whose cost has already
/// accumulated samples cannot be a lane's start (the kernel would silently drop them): an
/// error, not a panic. No GPU needed.
#[test]
fn fresh_runs_and_horizons_pack_alike() {
    let sc = scenario();
    let p = SimParams::<f32>::new(&sc).expect("params");
    let fresh = layout::pack_params(&p).expect("pack");
    let whole = layout::pack_horizon(&p, &Run::start(&p), p.steps).expect("pack horizon");
    assert_eq!(
        bytemuck::bytes_of(&fresh.0),
        bytemuck::bytes_of(&whole.0),
        "params"
    );
    assert_eq!(fresh.1, whole.1, "legs");
    assert_eq!(fresh.0.start.step, 0);
    assert_eq!(fresh.0.start.alive, 1);
    assert_eq!(
        fresh.0.start.prev_delta_deg,
        p.initial.delta
            * <f32 as detune::numerics::real::Real>::from_f64(180.0 / std::f64::consts::PI)
    );

    let gains = ControllerSpec::default()
        .baseline_gains
        .map(<f32 as detune::numerics::real::Real>::from_f64);
    let mut run = Run::start(&p);
    run.advance(&p, &gains, 100, &mut NoSink);
    let r = layout::pack_start(&run);
    assert!(
        matches!(&r, Err(GpuError::Input(m)) if m.contains("restart")),
        "{r:?}"
    );
    let (hp, start) = run.horizon(&p, 500);
    let (packed, _) = layout::pack_params_from(&hp, &start).expect("a restarted snapshot packs");
    assert_eq!(
        (
            packed.start.step,
            packed.start.origin_step,
            packed.steps,
            packed.cost.steps
        ),
        (100, 100, 600, 500)
    );
    assert_eq!(packed.cost.last_third_after, 2 * 500 / 3);
}

/// Horizons from a mid-run snapshot of the paper circle (window partly filled) and of the
/// polyline (a later leg active): on fresh seeded gains the GPU horizon evaluator agrees with
/// the CPU horizon evaluators in f32 and f64 within the tolerances of the fresh-start tests —
/// feasibility (up to lanes within `BOUND_MARGIN_M` of D), J within `J_REL_TOL` and the
/// violation for every lane that ran to the end — and on the circle the GPU is closer to CPU
/// f32 than f32 is to f64. One kernel serves both snapshots (`retarget` rewrites the
/// parameters in place).
#[test]
fn gpu_horizons_agree_with_cpu_horizons() {
    use detune::eval::Horizon;
    use detune::eval::HorizonEvaluator;
    let Some(mut shared) = shared_gpu("gpu_horizons_agree_with_cpu_horizons") else {
        return;
    };
    let device = shared.context_mut().device().clone();
    let circle = scenario();
    let polyline = path_scenarios().swap_remove(2);
    let mut gpu =
        detune::eval::gpu::GpuHorizonEvaluator::with_device(device, &circle).expect("gpu horizon");
    let baseline = ControllerSpec::default().baseline_gains;
    for (name, sc, lanes, seed) in [
        ("circle", &circle, 96, 0x5eed_0101),
        ("polyline", &polyline, 32, 0x5eed_0102),
    ] {
        let p = SimParams::<f64>::new(sc).expect("params");
        let mut run = Run::start(&p);
        run.advance(&p, &baseline, SNAPSHOT_STEP, &mut NoSink);
        assert_eq!(run.step, SNAPSHOT_STEP, "{name}: the snapshot run ran away");
        if name == "circle" {
            assert!(
                run.cost.chatter_measure() > 0.0,
                "test fixture: the chattering window is empty at the circle's snapshot"
            );
        } else {
            assert!(
                run.leg > 0,
                "the polyline snapshot is still on its first leg"
            );
        }
        let mut genomes = baseline.to_vec();
        genomes.extend(random_gains(seed, lanes));
        let rows = genomes.len() / 6;
        let eval = |e: &mut dyn Evaluator| {
            let mut out = vec![CostSummary::default(); rows];
            e.evaluate(&genomes, &mut out).expect("evaluation");
            out
        };
        let f64r = eval(
            &mut HorizonEvaluator::<f64>::new(p.clone(), &run, HORIZON_STEPS, 0).expect("cpu"),
        );
        let f32r = eval(
            &mut HorizonEvaluator::<f32>::new(p.clone(), &run, HORIZON_STEPS, 0).expect("cpu"),
        );
        gpu.retarget(&p, &run, HORIZON_STEPS).expect("retarget");
        assert_eq!(gpu.params().cost.steps, HORIZON_STEPS);
        let gpur = eval(&mut gpu);

        let d = sc.spec.cost.track_bound_m;
        let (mut f32_f64, mut gpu_f32, mut gpu_f64) = (Vec::new(), Vec::new(), Vec::new());
        let mut mismatches = 0;
        for i in 0..rows {
            let (a, b, c) = (&f64r[i], &f32r[i], &gpur[i]);
            assert!(
                c.j.is_finite() && c.violation.is_finite(),
                "{name} lane {i}: {c:?}"
            );
            let gains = &genomes[6 * i..6 * i + 6];
            if a.feasible != b.feasible || b.feasible != c.feasible || a.runaway != c.runaway {
                mismatches += 1;
                let max_ye = horizon_max_ye_after_bound(sc, &p, &run, HORIZON_STEPS, gains);
                assert!(
                    (max_ye - d).abs() <= BOUND_MARGIN_M,
                    "{name} lane {i}: feasibility differs (f64 {}, f32 {}, gpu {}) although its \
                     max |y_e| after t_D, {max_ye:.3} m, is not within {BOUND_MARGIN_M} m of D",
                    a.feasible,
                    b.feasible,
                    c.feasible
                );
                continue;
            }
            if a.runaway || b.runaway || c.runaway {
                continue;
            }
            assert_eq!(c.steps_run, HORIZON_STEPS, "{name} lane {i}");
            f32_f64.push(rel(b.j, a.j));
            gpu_f32.push(rel(c.j, b.j));
            gpu_f64.push(rel(c.j, a.j));
            assert!(
                rel(c.j, b.j) <= J_REL_TOL,
                "{name} lane {i}: horizon J gpu {} cpu f32 {}",
                c.j,
                b.j
            );
            // Against f64, J without its chattering term: that term counts rudder reversals, a
            // discontinuous function of the trajectory, and over a 2000-step horizon one
            // reversal more or less in f32 moves it by percent (seen: 0.470 in f64, 0.507 in
            // both f32 and on the GPU) while every smooth term agrees to 2e-4.
            let smooth = |r: &CostSummary| r.j - r.terms.chatter;
            assert!(
                rel(smooth(c), smooth(a)) <= J_REL_TOL && rel(smooth(b), smooth(a)) <= J_REL_TOL,
                "{name} lane {i}: horizon J without the chattering term gpu {} f32 {} f64 {}",
                smooth(c),
                smooth(b),
                smooth(a)
            );
            assert!(
                (c.violation - b.violation).abs() <= 1e-3 * (1.0 + b.violation),
                "{name} lane {i}: violation gpu {} f32 {}",
                c.violation,
                b.violation
            );
        }
        note(&format!(
            "gpu horizons, {name}, {rows} lanes from step {SNAPSHOT_STEP} over {HORIZON_STEPS} \
             steps ({} compared, {mismatches} feasibility mismatches):\n  \
             J rel. diff CPU f32 vs f64: {}\n  J rel. diff GPU vs CPU f32: {}\n  \
             J rel. diff GPU vs CPU f64: {}",
            gpu_f32.len(),
            quantiles(f32_f64.clone()),
            quantiles(gpu_f32.clone()),
            quantiles(gpu_f64.clone())
        ));
        assert!(
            gpur[0].feasible == f64r[0].feasible && !gpur[0].runaway,
            "{name}: the baseline"
        );
        assert!(
            gpu_f32.len() >= rows / 4,
            "{name}: too few lanes ran to the end to compare J ({})",
            gpu_f32.len()
        );
        if name == "circle" {
            let median = |v: &[f64]| {
                let mut v = v.to_vec();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            assert!(
                median(&gpu_f32) < median(&f32_f64),
                "the GPU horizon is not closer to CPU f32 than f32 is to f64 (median {:.2e} vs \
                 {:.2e})",
                median(&gpu_f32),
                median(&f32_f64)
            );
        }
    }
}

/// Snapshot and restore are exact, on the GPU within tolerance. On the CPU (f32, the GPU's
/// precision) a run cloned at step k and continued ends bit-identical to the uninterrupted run.
/// A GPU lane started from that f32 snapshot starts from exactly its numbers (state, rudder
/// history, M), follows the CPU run to the end within `TRACE_TOL`, stays as close to the
/// uninterrupted GPU lane as the CPU run does, and scores the CPU f32 horizon cost from the
/// snapshot within `J_REL_TOL`.
#[test]
fn gpu_lanes_resume_a_cpu_snapshot() {
    let Some(mut shared) = shared_gpu("gpu_lanes_resume_a_cpu_snapshot") else {
        return;
    };
    let sc = scenario();
    let p = SimParams::<f32>::new(&sc).expect("params");
    let n = p.steps;
    let k = SNAPSHOT_STEP;
    let mut gains = ControllerSpec::default().baseline_gains.to_vec();
    gains.extend(random_gains(0x5eed_0103, 1));
    let lanes = gains.len() / 6;

    let mut params = vec![layout::pack_params(&p).expect("pack").0];
    let mut legs = layout::pack_params(&p).expect("pack").1;
    let mut snapshots = Vec::new();
    for g in gains.chunks(6) {
        let g32: [f32; 6] =
            std::array::from_fn(|i| <f32 as detune::numerics::real::Real>::from_f64(g[i]));
        let mut run = Run::start(&p);
        run.advance(&p, &g32, k, &mut NoSink);
        let mut resumed = run.clone();
        resumed.advance(&p, &g32, usize::MAX, &mut NoSink);
        let whole = simulate(&p, &g32, &mut NoSink);
        assert_eq!(resumed.summary(&p), whole, "CPU f32 snapshot and restore");
        let (hp, mut horizon) = run.horizon(&p, n - k);
        horizon.advance(&hp, &g32, n - k, &mut NoSink);
        let (packed, l) = layout::pack_horizon(&p, &run, n - k).expect("pack horizon");
        params.push(packed);
        legs.extend(l);
        snapshots.push((run, horizon.summary(&hp), hp));
    }
    let device = shared.context_mut().device().clone();
    let mut ctx = detune::eval::gpu::GpuContext::new(device, &params, &legs).expect("context");
    // Lanes 0..lanes: fresh (scenario 0); then lane i's snapshot (scenario 1 + i).
    let mut genomes = detune::eval::gpu::pack_genomes(&gains).expect("pack");
    for (i, mut g) in detune::eval::gpu::pack_genomes(&gains)
        .expect("pack")
        .into_iter()
        .enumerate()
    {
        g.scenario = u32::try_from(1 + i).expect("index");
        genomes.push(g);
    }
    let (results, rows) = ctx
        .run(
            &genomes,
            Some(detune::eval::gpu::RecordRequest {
                lanes: 2 * lanes,
                steps: n,
            }),
        )
        .expect("gpu run");
    let traces: Vec<&[detune::eval::gpu::TraceRecord]> = rows.chunks(n + 1).collect();
    for (i, (run, cpu_horizon, hp)) in snapshots.iter().enumerate() {
        let (whole, resumed) = (traces[i], traces[lanes + i]);
        let cpu_rows = cpu_trace::<f32>(&sc, &gains[6 * i..6 * i + 6]);
        assert!(cpu_rows.len() > n, "lane {i} ran away on the CPU");
        let s = &run.state;
        let r0 = &resumed[0];
        assert_eq!(
            [r0.x, r0.y, r0.psi, r0.u, r0.v, r0.r, r0.delta, r0.integ],
            [s.x, s.y, s.psi, s.u, s.v, s.r, s.delta, s.integ],
            "lane {i}: the resumed lane does not start at the snapshot"
        );
        assert_eq!(r0.chatter, run.cost.chatter_measure(), "lane {i}: M");
        assert!(
            resumed[..=n - k].iter().all(|r| r.valid == 1)
                && resumed[n - k + 1..].iter().all(|r| r.valid == 0),
            "lane {i}: the resumed trace covers steps {k}..={n} exactly"
        );
        let whole: Vec<[f64; 15]> = whole[k..].iter().map(trace_row_gpu).collect();
        let resumed: Vec<[f64; 15]> = resumed[..=n - k].iter().map(trace_row_gpu).collect();
        let cpu = &cpu_rows[k..];
        // The resumed lane and the CPU f32 run leave step k from the same numbers: the GPU
        // follows the CPU as from t = 0 (`gpu_trajectories_follow_cpu_step_by_step`), so within
        // `TRACE_TOL` over the 298 s to the end.
        let resumed_cpu = max_diffs(&resumed, cpu, n - k);
        // The uninterrupted lane is the GPU's own rounding of steps 0..k away from both: the
        // resumed lane stays as close to it as the CPU run does (factor 2 and the tolerance,
        // the rule `gpu_trajectories_follow_cpu_step_by_step` applies to f64).
        let resumed_whole = max_diffs(&resumed, &whole, n - k);
        let cpu_whole = max_diffs(cpu, &whole, n - k);
        let mut table = format!(
            "lane {i} resumed on the GPU from CPU f32 at step {k}, max |difference| over steps \
             {k}..={n}:"
        );
        for q in 0..15 {
            table.push_str(&format!(
                "\n  {:8} resumed-cpu {:.2e}  resumed-uninterrupted {:.2e}  \
                 cpu-uninterrupted {:.2e}  (tol {:.0e})",
                TRACE_FIELDS[q], resumed_cpu[q], resumed_whole[q], cpu_whole[q], TRACE_TOL[q]
            ));
        }
        note(&table);
        for q in 0..15 {
            assert!(
                resumed_cpu[q] <= TRACE_TOL[q],
                "lane {i}: {} of the resumed lane differs from CPU f32 by {:.3e} > {:.0e}",
                TRACE_FIELDS[q],
                resumed_cpu[q],
                TRACE_TOL[q]
            );
            assert!(
                resumed_whole[q] <= 2.0 * cpu_whole[q] + TRACE_TOL[q],
                "lane {i}: {} of the resumed lane is {:.3e} from the uninterrupted GPU lane, the \
                 CPU f32 run only {:.3e}",
                TRACE_FIELDS[q],
                resumed_whole[q],
                cpu_whole[q]
            );
        }
        let g = layout::totals_of(&results[lanes + i]).summary(
            hp.cost.steps,
            f64::from(hp.cost.runaway_track),
            hp.cost.dt,
        );
        assert_eq!(
            (g.steps_run, g.feasible, g.runaway),
            (
                cpu_horizon.steps_run,
                cpu_horizon.feasible,
                cpu_horizon.runaway
            ),
            "lane {i}"
        );
        assert!(
            rel(g.j, cpu_horizon.j) <= J_REL_TOL,
            "lane {i}: horizon J gpu {} cpu f32 {}",
            g.j,
            cpu_horizon.j
        );
        note(&format!(
            "resumed lane {i}: horizon J gpu {} cpu f32 {} (rel {:.2e})",
            g.j,
            cpu_horizon.j,
            rel(g.j, cpu_horizon.j)
        ));
    }
}

/// `detune adapt --backend gpu` runs a short voyage end to end with its horizons on the GPU and
/// names that backend in the summary.
#[test]
fn adapt_cli_runs_its_horizons_on_the_gpu() {
    let Some(shared) = shared_gpu("adapt_cli_runs_its_horizons_on_the_gpu") else {
        return;
    };
    // Held while the child runs, so no other GPU test shares the device with it.
    let _held = shared;
    let (out, dir) = crate::adapt::short_adapt("gpu");
    let v = crate::common::json_stdout(&out);
    let backend = v["backend"].as_str().expect("backend named");
    assert!(backend.starts_with("gpu horizon ("), "{backend}");
    let retunes = v["retunes"].as_array().expect("retunes");
    assert_eq!(retunes.len(), 2);
    for r in retunes {
        assert!(r["real_time_factor"].as_f64().is_some_and(|x| x > 0.0));
        assert!(r["horizon_J"].as_f64().is_some_and(f64::is_finite));
    }
    assert!(dir.join("summary.json").exists() && dir.join("gains.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A voyage whose sea changes (paper-circle-changing, cut to 1000 s: the change is at 800 s)
/// runs on the GPU as a chain of params blocks: its lanes give the CPU f32 voyage's J (within
/// the GPU tolerance), and not the J of the same voyage without the change. The baseline must
/// not run away.
#[test]
fn gpu_follows_sea_changes_along_the_voyage() {
    let Some(mut shared) = shared_gpu("gpu_follows_sea_changes_along_the_voyage") else {
        return;
    };
    let device = shared.context_mut().device().clone();
    // `shared` stays held: no other GPU test runs on the device meanwhile.
    let sc = builtin("paper-circle-changing", Some(1000.0));
    assert!(!sc.spec.changes.is_empty());
    let mut still = sc.clone();
    still.spec.changes.clear();
    let mut genomes = ControllerSpec::default().baseline_gains.to_vec();
    genomes.extend(random_gains(0x5eed_00c4, 23));
    let rows = genomes.len() / 6;
    let mut gpu = GpuEvaluator::with_device(device.clone(), &sc).expect("voyage on the gpu");
    let mut got = vec![CostSummary::default(); rows];
    gpu.evaluate(&genomes, &mut got).expect("gpu evaluation");
    let want = cpu_eval::<f32>(&sc, &genomes);
    let mut unchanged = vec![CostSummary::default(); rows];
    GpuEvaluator::with_device(device, &still)
        .expect("still sea on the gpu")
        .evaluate(&genomes, &mut unchanged)
        .expect("gpu evaluation");
    assert!(
        !got[0].runaway && !want[0].runaway,
        "the baseline runs the whole voyage"
    );
    let mut compared = 0;
    let mut differ = 0;
    for i in 0..rows {
        assert!(got[i].j.is_finite(), "lane {i}");
        // After the change most lanes break the track bound (infeasible, but run to the end):
        // J is compared for every lane that ran its whole voyage on both sides.
        if !got[i].runaway && !want[i].runaway {
            assert!(
                rel(got[i].j, want[i].j) <= J_REL_TOL,
                "lane {i}: J {} on the gpu, {} on the cpu",
                got[i].j,
                want[i].j
            );
            compared += 1;
        }
        if rel(got[i].j, unchanged[i].j) > 1e-3 {
            differ += 1;
        }
    }
    note(&format!(
        "sea change on the gpu: {compared} lanes compared, {differ} of {rows} differ from the still sea"
    ));
    assert!(compared >= 10, "{compared} lanes compared");
    assert!(differ >= rows / 2, "only {differ} lanes feel the change");
}

/// The workgroup size (pipeline-overridable, `DETUNE_GPU_WORKGROUP_SIZE`) changes no result:
/// 70 lanes (no multiple of any size, so the last group is partial) give the same totals bit for
/// bit with 16, 32 and 128 invocations per workgroup as with the default.
#[test]
fn workgroup_size_changes_no_result() {
    let Some(mut shared) = shared_gpu("workgroup_size_changes_no_result") else {
        return;
    };
    let device = shared.context_mut().device().clone();
    let genomes = random_gains(0x5eed_0900, 70);
    let want = shared.evaluate_totals(&genomes).expect("default size");
    // `shared` stays held: no other GPU test runs on the device meanwhile.
    let p = SimParams::<f32>::new(&scenario()).expect("params");
    let (params, legs) = layout::pack_params(&p).expect("pack");
    let packed = detune::eval::gpu::pack_genomes(&genomes).expect("genomes");
    for size in [16, 32, 128] {
        let mut ctx = detune::eval::gpu::GpuContext::with_workgroup_size(
            device.clone(),
            &[params],
            &legs,
            size,
        )
        .expect("context");
        assert_eq!(ctx.workgroup_size(), size);
        let (lanes, _) = ctx.run(&packed, None).expect("run");
        let got: Vec<_> = lanes.iter().map(layout::totals_of).collect();
        assert_eq!(got, want, "workgroup size {size}");
    }
}

/// Where the params live (a uniform array, the default for few scenarios, or a storage array)
/// changes no result: the same 70 lanes give the same totals bit for bit, and a uniform too
/// small for the scenarios is an error.
#[test]
fn params_memory_changes_no_result() {
    let Some(mut shared) = shared_gpu("params_memory_changes_no_result") else {
        return;
    };
    let device = shared.context_mut().device().clone();
    assert!(
        matches!(
            shared.context_mut().params_memory(),
            ParamsMemory::Uniform(_)
        ),
        "one scenario goes to a uniform by default"
    );
    let genomes = random_gains(0x5eed_0a00, 70);
    let want = shared.evaluate_totals(&genomes).expect("default memory");
    // `shared` stays held: no other GPU test runs on the device meanwhile.
    let p = SimParams::<f32>::new(&scenario()).expect("params");
    let (params, legs) = layout::pack_params(&p).expect("pack");
    let packed = detune::eval::gpu::pack_genomes(&genomes).expect("genomes");
    for memory in [ParamsMemory::Storage, ParamsMemory::Uniform(1)] {
        let mut ctx = detune::eval::gpu::GpuContext::with_options(
            device.clone(),
            &[params],
            &legs,
            WORKGROUP_SIZE,
            memory,
        )
        .expect("context");
        assert_eq!(ctx.params_memory(), memory);
        let (lanes, _) = ctx.run(&packed, None).expect("run");
        let got: Vec<_> = lanes.iter().map(layout::totals_of).collect();
        assert_eq!(got, want, "params in {memory:?}");
    }
    let two_legs: Vec<_> = legs.iter().chain(&legs).copied().collect();
    let e = detune::eval::gpu::GpuContext::with_options(
        device,
        &[params, params],
        &two_legs,
        WORKGROUP_SIZE,
        ParamsMemory::Uniform(1),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("uniform") && e.contains("2 scenarios"), "{e}");
}

/// `detune bench --backend gpu` names the adapter and the workgroup size it measured with, has
/// a GPU row per population and a robust-tuning row; `DETUNE_GPU_WORKGROUP_SIZE` picks the size,
/// and a size that is not a power of two is an error naming the variable.
#[test]
fn gpu_bench_reports_its_adapter_and_workgroup_size() {
    let Some(shared) = shared_gpu("gpu_bench_reports_its_adapter_and_workgroup_size") else {
        return;
    };
    // Held while the children run, so no other GPU test shares the device with them.
    let _held = shared;
    let bench = |size: Option<&str>| {
        let mut cmd = std::process::Command::new(crate::common::detune_bin());
        cmd.args([
            "bench",
            "--backend",
            "gpu",
            "--pop",
            "8",
            "--duration",
            "10",
            "--reps",
            "1",
            "--ensemble",
            "2",
            "--ensemble-pop",
            "4",
            "--json",
        ]);
        if let Some(size) = size {
            cmd.env("DETUNE_GPU_WORKGROUP_SIZE", size);
        }
        cmd.output().expect("run detune")
    };
    for (size, want) in [(None, 64), (Some("32"), 32)] {
        let out = bench(size);
        let v = crate::common::json_stdout(&out);
        assert!(
            v["gpu"]["adapter"].as_str().is_some_and(|a| !a.is_empty()),
            "{v}"
        );
        assert_eq!(v["gpu"]["workgroup_size"], want);
        assert!(v["gpu"]["fused_fma"].is_boolean(), "{v}");
        assert_eq!(v["gpu"]["params_memory"], "uniform", "{v}");
        let rows = v["rows"].as_array().expect("rows");
        assert!(rows
            .iter()
            .any(|r| r["backend"] == "gpu" && r["members"] == 1));
        assert!(rows
            .iter()
            .any(|r| r["backend"] == "gpu" && r["members"] == 2 && r["pop"] == 4));
    }
    let out = bench(Some("48"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("DETUNE_GPU_WORKGROUP_SIZE") && stderr.contains("power of two"),
        "{stderr}"
    );
}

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

use detune::cost::CostSummary;
use detune::eval::{CpuEvaluator, Evaluator};
use detune::gpu::kernel::{self, Kernel};
use detune::gpu::layout::{self, struct_layouts, MAX_CHATTER_WINDOW, MAX_LEGS, WORKGROUP_SIZE};
use detune::gpu::{GpuDevice, GpuError, GpuEvaluator};
use detune::scenario::{ControllerSpec, Scenario, ScenarioSpec};
use detune::sim::{simulate, SimParams, Trajectory};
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

fn cpu_eval<T: detune::real::Scalar>(sc: &Scenario, genomes: &[f64]) -> Vec<CostSummary> {
    let mut cpu = CpuEvaluator::<T>::new(sc, 0).expect("cpu backend");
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
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "median {:.2e}, p90 {:.2e}, p99 {:.2e}, max {:.2e} (n = {})",
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0),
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
    let mut prefix = String::new();
    for (name, text) in kernel::SHADER_FILES {
        prefix.push_str(text);
        prefix.push('\n');
        let module = naga::front::wgsl::parse_str(&prefix).unwrap_or_else(|e| {
            panic!(
                "{name} (with the files before it) does not parse:\n{}",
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
                "{name} (with the files before it) does not validate:\n{}",
                e.emit_to_string(&prefix)
            )
        });
    }
    let src = kernel::shader_source();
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
    }

    let u32_const = |name: &str| match constant(&module, name) {
        naga::Literal::U32(v) => v,
        l => panic!("{name} is {l:?}, expected u32"),
    };
    assert_eq!(u32_const("MAX_LEGS") as usize, MAX_LEGS);
    assert_eq!(u32_const("MAX_CHATTER_WINDOW") as usize, MAX_CHATTER_WINDOW);
    assert_eq!(u32_const("WORKGROUP_SIZE"), WORKGROUP_SIZE);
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
        let want = <f32 as detune::real::Real>::from_f64(want);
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
    assert_eq!(entry.workgroup_size, [WORKGROUP_SIZE, 1, 1]);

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

#[test]
fn diag_tmp_off() {
    let Some(mut gpu) = shared_gpu("diag") else {
        return;
    };
    let sc = scenario();
    let g = ControllerSpec::default().baseline_gains.to_vec();
    let (_r, tr) = gpu.evaluate_traced(&g, 1, 3000).unwrap();
    let p = SimParams::<f32>::new(&sc).unwrap();
    let gains = std::array::from_fn(|i| g[i] as f32);
    let mut traj = Trajectory::default();
    simulate(&p, &gains, &mut traj);
    let p64 = SimParams::<f64>::new(&sc).unwrap();
    let mut t64 = Trajectory::default();
    simulate(&p64, &std::array::from_fn(|i| g[i]), &mut t64);
    for k in [0usize, 1, 2, 5, 10, 50, 100, 300, 1000, 2000, 3000] {
        let a = &tr[0][k];
        let b = &traj.rows[k];
        let c = &t64.rows[k];
        note(&format!("{k}: s1 {:.9e} {:.9e} {:.9e} | s2 {:.9e} {:.9e} {:.9e} | s3 {:.9e} {:.9e} {:.9e} | s4 {:.9e} {:.9e} {:.9e}", a.sigma1, b.sigma[0], c.sigma[0], a.sigma2, b.sigma[1], c.sigma[1], a.sigma3, b.sigma[2], c.sigma[2], a.sigma4, b.sigma[3], c.sigma[3]));
        note(&format!("    x {:.9e} {:.9e} {:.9e} u {:.9e} {:.9e} {:.9e} r {:.9e} {:.9e} {:.9e} d {:.9e} {:.9e} {:.9e}", a.x, b.x, c.x, a.u, b.u, c.u, a.r, b.r_degs.to_radians(), c.r_degs.to_radians(), a.delta, b.delta_deg.to_radians(), c.delta_deg.to_radians()));
    }
}

#[test]
fn calib_tmp() {
    let Some(mut gpu) = shared_gpu("calib") else {
        return;
    };
    let sc = scenario();
    let mut g = ControllerSpec::default().baseline_gains.to_vec();
    g.extend(random_gains(7, 256));
    let f64r = cpu_eval::<f64>(&sc, &g);
    let f32r = cpu_eval::<f32>(&sc, &g);
    let _ = gpu.evaluate_totals(&g[..6]).unwrap();
    let t = std::time::Instant::now();
    let mut gr = vec![CostSummary::default(); 257];
    gpu.evaluate(&g, &mut gr).unwrap();
    note(&format!("gpu {:?}", t.elapsed()));
    let mut a = vec![];
    let mut b = vec![];
    let mut c = vec![];
    let mut mism = 0;
    for i in 0..257 {
        if f64r[i].feasible != f32r[i].feasible
            || f32r[i].feasible != gr[i].feasible
            || f64r[i].runaway != gr[i].runaway
        {
            mism += 1;
        }
        if f64r[i].feasible && f32r[i].feasible && gr[i].feasible {
            a.push(rel(f32r[i].j, f64r[i].j));
            b.push(rel(gr[i].j, f32r[i].j));
            c.push(rel(gr[i].j, f64r[i].j));
        }
    }
    note(&format!(
        "feasible {} mism {mism}\nf32-f64 {}\ngpu-f32 {}\ngpu-f64 {}",
        a.len(),
        quantiles(a),
        quantiles(b),
        quantiles(c)
    ));
}

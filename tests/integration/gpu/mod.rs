//! The GPU backend against the CPU reference.
//!
//! `layout_matches_wgsl` and `fresh_runs_and_horizons_pack_alike` need no GPU. Every other test
//! needs an adapter: without one it prints a visible `SKIPPED` line on stderr and passes, unless
//! `DETUNE_REQUIRE_GPU=1`, where it fails. On a machine without a GPU, Mesa's lavapipe is one:
//! `WGPU_BACKEND=vulkan NODEVICE_SELECT=1 DETUNE_REQUIRE_GPU=1 cargo test --test integration gpu`.
//!
//! The GPU tests share one evaluator for the paper circle shortened to 600 s (t_D = 400 s stays
//! inside it), so the kernel is compiled once and lavapipe's CPU-emulated run stays short. That
//! evaluator and the other fixtures live here; the tests are grouped by what they check:
//! `layout` (the buffer structs and the shader, no GPU), `agreement` (results and trajectories
//! against the CPU, with the tolerances the other groups reuse), `robustness` (divergent lanes
//! and bad input), `dispatch` (batch order, splitting, workgroup size and params memory change
//! no result), `horizon` (lanes that start from a snapshot, seas that change), `cli` (the
//! commands on the GPU), `device_check` (the rule that picks kernel defaults from a device
//! check, and the per-vendor table it feeds; no GPU), `portability` (the kernel translated for
//! every wgpu backend, no GPU),
//! `window` and `registers` (kernel variants that the device check compares), `statistics`
//! (the Vulkan driver's own statistics of the kernel), `voyages` and `throughput` (a
//! measurement, ignored by default). The adapter tests stay in this file.

mod agreement;
mod cli;
mod device_check;
mod dispatch;
mod horizon;
mod layout;
mod portability;
mod registers;
mod robustness;
mod statistics;
mod throughput;
mod voyages;
mod window;

use std::sync::{Mutex, MutexGuard, OnceLock, PoisonError};

use detune::eval::gpu::layout as buffers;
use detune::eval::gpu::{
    GpuContext, GpuDevice, GpuError, GpuEvaluator, KernelOptions, ParamsMemory,
};
use detune::eval::{CpuEvaluator, Evaluator};
use detune::model::cost::CostSummary;
use detune::scenario::{ControllerSpec, Scenario, ScenarioSpec};
use detune::sim::SimParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Duration of the shared test scenario [s]: long enough to contain t_D = 400 s and 200 s of
/// tracking after it, short enough for lavapipe.
const TEST_DURATION_S: f64 = 600.0;

pub(crate) use crate::common::note;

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

/// The shared evaluator's device, for a test that builds its own evaluator on it; `None`
/// (after a visible skip line) when there is no adapter.
pub(crate) fn shared_device(test: &str) -> Option<detune::eval::gpu::GpuDevice> {
    shared_gpu(test).map(|mut g| g.context_mut().device().clone())
}

/// A context of its own for `sc` on `device`, its kernel built with the default settings (params
/// in a uniform, as for any single scenario) changed by `set`, and the f32 params it packs.
fn variant_context(
    device: &GpuDevice,
    sc: &Scenario,
    set: impl FnOnce(&mut KernelOptions),
) -> (GpuContext, SimParams<f32>) {
    let p = SimParams::<f32>::new(sc).expect("params");
    let (params, legs) = buffers::pack_params(&p).expect("pack");
    let mut options = KernelOptions::new(buffers::WORKGROUP_SIZE, ParamsMemory::Uniform(1));
    set(&mut options);
    let ctx = GpuContext::with_options(device.clone(), &[params], &legs, options).expect("context");
    assert_eq!(ctx.kernel_options(), options);
    (ctx, p)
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

// The child process filters on this test's path, `gpu::no_adapter_is_an_error`: it stays in
// this file.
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
    let out = std::process::Command::new(exe)
        .args([
            "--exact",
            "gpu::no_adapter_is_an_error",
            "--test-threads",
            "1",
        ])
        .env(CHILD, "1")
        .env("WGPU_BACKEND", "metal")
        .output()
        .expect("run the child test");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "the child test failed: {stdout}");
    // A filter that matched nothing would pass too: the child must have run this one test.
    assert!(
        stdout.contains("1 passed"),
        "the child ran no test: {stdout}"
    );
}

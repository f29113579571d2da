//! A measurement, not a check (ignored unless asked for): GPU and CPU throughput side by side on
//! the full paper circle, for the numbers quoted in the docs.

use detune::eval::gpu::GpuEvaluator;
use detune::eval::{CpuEvaluator, Evaluator};
use detune::model::cost::CostSummary;
use detune::scenario::{Scenario, ScenarioSpec};

use super::{note, random_gains, shared_gpu};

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

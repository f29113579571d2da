//! Runs that go wrong and input that is wrong: divergent lanes stay finite and infeasible, and
//! bad genes, unknown scenarios, broken shaders and oversized traces are errors, never panics —
//! the backend must survive what a DE population throws at it.

use detune::eval::gpu::kernel::Kernel;
use detune::eval::gpu::GpuError;
use detune::eval::Evaluator;
use detune::model::cost::CostSummary;
use detune::scenario::ControllerSpec;

use super::{cpu_eval, note, scenario, shared_gpu};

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

/// A controller whose surfaces pass the controller limit (σ4 about 1e8 with k2 = k3 = k4 =
/// 1e4, from the first step) runs away at the same step on
/// the GPU as on the CPU f32 and f64 paths: the bound is by magnitude, identical in WGSL. A
/// large k5 alone, and the baseline, stay within it on every path.
#[test]
fn the_controller_limit_trips_at_the_cpu_step() {
    let Some(mut gpu) = shared_gpu("the_controller_limit_trips_at_the_cpu_step") else {
        return;
    };
    let sc = scenario();
    #[rustfmt::skip]
    let genomes: Vec<f64> = [
        [0.0015, 8.0, 1e4, 1e4, 1e4, 20.0],
        [0.0015, 8.0, 0.005, 0.002, 0.4, 1e4],
        [0.0015, 8.0, 0.005, 0.002, 0.4, 20.0],
    ]
    .concat();
    let f32_rows = cpu_eval::<f32>(&sc, &genomes);
    let f64_rows = cpu_eval::<f64>(&sc, &genomes);
    let mut out = vec![CostSummary::default(); f32_rows.len()];
    gpu.evaluate(&genomes, &mut out).expect("gpu evaluation");
    for (i, ((g, c), r)) in out.iter().zip(&f32_rows).zip(&f64_rows).enumerate() {
        note(&format!(
            "controller limit row {i}: gpu runaway {} steps {} | cpu f32 {} {} | cpu f64 {} {}",
            g.runaway, g.steps_run, c.runaway, c.steps_run, r.runaway, r.steps_run
        ));
        assert_eq!(
            (g.runaway, g.steps_run),
            (c.runaway, c.steps_run),
            "row {i}: gpu vs cpu f32"
        );
        assert_eq!(
            (c.runaway, c.steps_run),
            (r.runaway, r.steps_run),
            "row {i}: f32 vs f64"
        );
    }
    assert!(
        out[0].runaway && out[0].steps_run == 0,
        "row 0 trips in its first step"
    );
    assert!(
        !out[2].runaway,
        "the baseline gains stay within every bound"
    );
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

/// A device lost mid-run (here destroyed, as a driver reset would take it) makes the next batch
/// an error that says the device was lost and what usually causes it — never a hang or a
/// panic — and the evaluator keeps refusing rather than returning stale results.
#[test]
fn a_lost_device_is_an_error_not_a_hang() {
    use detune::eval::gpu::{GpuDevice, GpuEvaluator};
    let Some(_held) = shared_gpu("a_lost_device_is_an_error_not_a_hang") else {
        return;
    };
    let genomes = super::random_gains(0x5eed_1057, 8);
    let mut gpu = GpuEvaluator::with_device(GpuDevice::request().expect("a device"), &scenario())
        .expect("evaluator");
    let mut out = vec![CostSummary::default(); 8];
    gpu.evaluate(&genomes, &mut out).expect("before the loss");
    gpu.context_mut().device().device().destroy();
    let (send, receive) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut out = vec![CostSummary::default(); 8];
        let first = gpu.evaluate(&genomes, &mut out).map_err(|e| e.to_string());
        let second = gpu.evaluate(&genomes, &mut out).map_err(|e| e.to_string());
        let _ = send.send((first, second));
    });
    let (first, second) = receive
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("evaluating on a lost device hung");
    for (which, result) in [("first", first), ("second", second)] {
        let text = result.expect_err("a lost device gave results");
        note(&format!("lost device, {which} batch after: {text}"));
        assert!(text.contains("lost"), "{which}: {text}");
        assert!(
            text.contains("watchdog"),
            "{which}: no likely cause named: {text}"
        );
        assert!(
            text.contains("DETUNE_GPU_STEPS_PER_DISPATCH"),
            "{which}: the setting that shortens a dispatch is not named: {text}"
        );
    }
}

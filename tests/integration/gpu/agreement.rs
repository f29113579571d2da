//! GPU results and trajectories against the CPU f32 and f64 paths, on the circle, lines,
//! polylines and a DE run: what says the kernel computes the f32 model. The tolerances and the
//! trace helpers are defined here, with the measurements that justify them, and reused by the
//! horizon tests.

use detune::eval::gpu::layout;
use detune::eval::{CpuEvaluator, Evaluator};
use detune::model::cost::CostSummary;
use detune::scenario::{ControllerSpec, Scenario, ScenarioSpec};
use detune::sim::{simulate, SimParams, Trajectory};

use super::{cpu_eval, note, quantiles, random_gains, rel, scenario, shared_gpu, TEST_DURATION_S};

/// Feasibility may differ between precisions only for a lane whose largest |y_e| after t_D is
/// within this distance of D [m]. The y_e differences between GPU, CPU f32 and f64 measured over
/// the first 300 s stay below 2 mm (`gpu_trajectories_follow_cpu_step_by_step`); 1 m leaves room
/// for their growth up to 600 s.
pub(super) const BOUND_MARGIN_M: f64 = 1.0;

/// Largest relative J difference allowed between any two of GPU, CPU f32 and CPU f64 for a
/// lane feasible in all three. Measured on 257 seeded lanes (docs/gpu.md): CPU f32 vs f64
/// differ by 5e-7 (median) to 8e-5 (max), the GPU vs CPU f32 by 2e-7 to 1e-5. J is a mean over
/// 6000 steps of a closed loop that amplifies rounding, so the tolerance is ten times the
/// largest f32/f64 spread, rounded up: far below what a modelling slip moves J by (dropping the
/// wave drift or one x_G term changes J by percent).
pub(super) const J_REL_TOL: f64 = 1e-3;

/// The largest |y_e| at t ≥ t_D of `gains` in the f64 model [m].
pub(super) fn max_ye_after_bound(sc: &Scenario, gains: &[f64]) -> f64 {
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
pub(super) const TRACE_FIELDS: [&str; 15] = [
    "x", "y", "psi", "u", "v", "r", "delta", "integ", "y_e", "phi_e", "sigma1", "sigma2", "sigma3",
    "sigma4", "chatter",
];

pub(super) fn trace_row_gpu(r: &detune::eval::gpu::TraceRecord) -> [f64; 15] {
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

pub(super) fn cpu_trace<T: detune::numerics::real::Scalar>(
    sc: &Scenario,
    gains: &[f64],
) -> Vec<[f64; 15]> {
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
pub(super) fn max_diffs(a: &[[f64; 15]], b: &[[f64; 15]], steps: usize) -> [f64; 15] {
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
pub(super) const TRACE_TOL: [f64; 15] = [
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

/// The paper scenario on a straight line and on a polyline (whose legs switch during the run),
/// the same polyline switching 250 m before each waypoint, and the paper circle, as four
/// scenarios of one context: each genome names its scenario.
pub(super) fn path_scenarios() -> Vec<Scenario> {
    use detune::model::path::PathSpec;
    let polyline = |switch_ahead_m| PathSpec::Polyline {
        waypoints_m: vec![
            [0.0, 200.0],
            [700.0, 450.0],
            [1400.0, 200.0],
            [2100.0, 450.0],
            [2800.0, 200.0],
            [6000.0, 300.0],
        ],
        switch_ahead_m,
    };
    let paths = [
        PathSpec::paper_circle(),
        PathSpec::Line {
            point_m: [0.0, 300.0],
            heading_deg: 10.0,
        },
        polyline(0.0),
        polyline(250.0),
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
        if lane >= 2 {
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

    let mut compared_in = vec![0; scenarios.len()];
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
        "several scenarios: {} lanes in {} scenarios, lanes that ran to the end compared per \
         scenario (circle, line, polyline, polyline switching ahead): {compared_in:?}",
        lanes.len(),
        scenarios.len()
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
        let mut opt = detune::de::Optimizer::new(
            settings.clone(),
            bounds.clone(),
            Some(baseline.as_genome()),
        )
        .unwrap();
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

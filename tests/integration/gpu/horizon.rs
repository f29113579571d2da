//! Lanes that start from a snapshot (receding-horizon re-tuning, docs/model.md §8) and voyages
//! whose sea changes: the kernel's start records and chained params blocks, against the CPU's
//! horizons and voyages, with the tolerances of the fresh-start tests.

use detune::eval::gpu::layout;
use detune::eval::gpu::{GpuError, GpuEvaluator};
use detune::eval::Evaluator;
use detune::model::cost::CostSummary;
use detune::scenario::{ControllerSpec, Scenario};
use detune::sim::{simulate, NoSink, Run, SimParams, Trajectory};

use super::agreement::{
    cpu_trace, max_diffs, path_scenarios, trace_row_gpu, BOUND_MARGIN_M, J_REL_TOL, TRACE_FIELDS,
    TRACE_TOL,
};
use super::{cpu_eval, note, quantiles, random_gains, rel, scenario, shared_gpu};
use crate::common::builtin;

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

/// A bumpless snapshot on the GPU: every lane starts from the integrator rescaled to its own
/// k2, as the CPU f32 horizon does, within the horizon tolerance; without the mark the lanes
/// start from the integrator as it is, and their J differ.
#[test]
fn gpu_bumpless_horizons_agree_with_cpu_bumpless_horizons() {
    use detune::eval::Horizon;
    use detune::eval::HorizonEvaluator;
    let Some(mut shared) = shared_gpu("gpu_bumpless_horizons_agree_with_cpu_bumpless_horizons")
    else {
        return;
    };
    let device = shared.context_mut().device().clone();
    let sc = scenario();
    let mut gpu = detune::eval::gpu::GpuHorizonEvaluator::with_device(device, &sc).expect("gpu");
    let baseline = ControllerSpec::default().baseline_gains;
    let p = SimParams::<f64>::new(&sc).expect("params");
    let mut run = Run::start(&p);
    run.advance(&p, &baseline, SNAPSHOT_STEP, &mut NoSink);
    let genomes = random_gains(0x5eed_0b0b, 32);
    let rows = genomes.len() / 6;
    let eval = |e: &mut dyn Evaluator| {
        let mut out = vec![CostSummary::default(); rows];
        e.evaluate(&genomes, &mut out).expect("evaluation");
        out
    };
    gpu.retarget(&p, &run, HORIZON_STEPS).expect("retarget");
    let kicked = eval(&mut gpu);
    let mut marked = run.clone();
    marked.bumpless_k2 = Some(baseline[2]);
    gpu.retarget(&p, &marked, HORIZON_STEPS).expect("retarget");
    let smooth = eval(&mut gpu);
    let cpu =
        eval(&mut HorizonEvaluator::<f32>::new(p.clone(), &marked, HORIZON_STEPS, 0).expect("cpu"));
    let (mut compared, mut differ) = (0, 0);
    for i in 0..rows {
        let (g, c) = (&smooth[i], &cpu[i]);
        differ += usize::from(kicked[i].j != g.j);
        if g.feasible != c.feasible || g.runaway || c.runaway {
            continue;
        }
        // J without its chattering term, which counts rudder reversals (a discontinuous
        // function of the trajectory: one reversal more or less in f32 moves it by percent, as
        // in `gpu_horizons_agree_with_cpu_horizons`).
        let smooth = |r: &CostSummary| r.j - r.terms.chatter;
        assert!(
            rel(smooth(g), smooth(c)) <= J_REL_TOL,
            "lane {i}: bumpless horizon J gpu {:?} cpu f32 {:?}",
            g.terms,
            c.terms
        );
        compared += 1;
    }
    assert!(compared >= 16, "only {compared} lanes compared");
    assert!(
        differ >= 24,
        "the rescale changed only {differ} of {rows} lanes"
    );
}

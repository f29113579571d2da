//! The three ways the kernel forms the chattering measure M (`DETUNE_GPU_WINDOW`,
//! docs/gpu.md §The chattering window): summing only the blocks that hold the window gives the
//! whole window's sum bit for bit at every window length, and the running sum agrees with the
//! CPU reference within the GPU's stated tolerances, whole or split in time.

use detune::eval::gpu::layout;
use detune::eval::gpu::{pack_genomes, ChatterSum, GpuContext, GpuDevice, RecordRequest};
use detune::model::cost::{CostSummary, CostTotals};
use detune::scenario::{ControllerSpec, Scenario};
use detune::sim::SimParams;

use super::agreement::{max_ye_after_bound, BOUND_MARGIN_M, J_REL_TOL};
use super::{
    cpu_eval, note, quantiles, random_gains, rel, scenario, shared_device, variant_context,
};

/// A context for `sc` whose kernel forms M as `sum`.
fn context(device: &GpuDevice, sc: &Scenario, sum: ChatterSum) -> (GpuContext, SimParams<f32>) {
    variant_context(device, sc, |o| o.chatter_sum = sum)
}

fn totals(ctx: &mut GpuContext, genomes: &[f64]) -> Vec<CostTotals> {
    let packed = pack_genomes(genomes).expect("genomes");
    let (lanes, _) = ctx.run(&packed, None).expect("run");
    lanes.iter().map(layout::totals_of).collect()
}

/// Blocks equal full bit for bit on windows at and around the 8-entry block edges (1, 8, 9, 50,
/// 127, 128 steps), and on each the chattering term is non-zero for some lane, so a block left
/// out would show (`scripts/kernel-mutants.sh` leaves one out).
#[test]
fn blocks_window_sum_changes_no_result() {
    let Some(device) = shared_device("blocks_window_sum_changes_no_result") else {
        return;
    };
    let genomes = random_gains(0x5eed_0b00, 24);
    for window in [1, 8, 9, 50, 127, 128] {
        let mut sc = scenario();
        sc.spec.cost.chatter_window_steps = window;
        let (mut full, _) = context(&device, &sc, ChatterSum::Full);
        let (mut blocks, _) = context(&device, &sc, ChatterSum::Blocks);
        let want = totals(&mut full, &genomes);
        assert_eq!(
            totals(&mut blocks, &genomes),
            want,
            "window of {window} steps"
        );
        assert!(
            want.iter().any(|t| t.term_sums[2] > 0.0),
            "window of {window} steps: no lane chatters, the sum goes untested"
        );
    }
}

/// The running sum on 128 fresh seeded gain vectors plus the baseline: J within `J_REL_TOL` of
/// the CPU f64 and f32 paths for every lane feasible in all three, feasibility different only
/// for lanes within `BOUND_MARGIN_M` of the bound; and a run split in time (997 steps a
/// dispatch) gives the whole run's results bit for bit.
#[test]
fn running_window_sum_agrees_with_the_cpu() {
    let Some(device) = shared_device("running_window_sum_agrees_with_the_cpu") else {
        return;
    };
    let sc = scenario();
    let mut genomes = ControllerSpec::default().baseline_gains.to_vec();
    genomes.extend(random_gains(0x5eed_0b01, 128));
    let (mut running, p) = context(&device, &sc, ChatterSum::Running);
    let packed = pack_genomes(&genomes).expect("genomes");
    let (lanes, _) = running.run(&packed, None).expect("whole");
    running.set_steps_per_dispatch(Some(997));
    let before = running.dispatches();
    let (split, _) = running.run(&packed, None).expect("split in time");
    assert!(running.dispatches() - before > 1, "the run was not split");
    assert_eq!(split, lanes, "split in time");
    let whole: Vec<CostTotals> = lanes.iter().map(layout::totals_of).collect();

    let c = &p.cost;
    let gpu: Vec<CostSummary> = whole
        .iter()
        .map(|t| t.summary(c.steps, f64::from(c.runaway_track), c.dt))
        .collect();
    let f64r = cpu_eval::<f64>(&sc, &genomes);
    let f32r = cpu_eval::<f32>(&sc, &genomes);
    let d = sc.spec.cost.track_bound_m;
    let (mut vs_f64, mut vs_f32) = (Vec::new(), Vec::new());
    for i in 0..gpu.len() {
        let (a, b, g) = (&f64r[i], &f32r[i], &gpu[i]);
        assert!(
            g.j.is_finite() && g.violation.is_finite(),
            "lane {i}: {g:?}"
        );
        if a.feasible != g.feasible || b.feasible != g.feasible {
            let max_ye = max_ye_after_bound(&sc, &genomes[6 * i..6 * i + 6]);
            assert!(
                (max_ye - d).abs() <= BOUND_MARGIN_M,
                "lane {i}: feasibility differs (f64 {}, f32 {}, running {}) with max |y_e| after \
                 t_D {max_ye:.3} m, not within {BOUND_MARGIN_M} m of D = {d} m",
                a.feasible,
                b.feasible,
                g.feasible
            );
        } else if g.feasible {
            vs_f64.push(rel(g.j, a.j));
            vs_f32.push(rel(g.j, b.j));
        }
    }
    note(&format!(
        "running window sum on {} lanes:\n  J rel. diff vs CPU f64: {}\n  J rel. diff vs CPU \
         f32: {}",
        gpu.len(),
        quantiles(vs_f64.clone()),
        quantiles(vs_f32.clone())
    ));
    assert!(gpu[0].feasible, "the baseline gains are feasible");
    assert!(
        vs_f64.len() >= 10,
        "too few feasible lanes ({})",
        vs_f64.len()
    );
    for (what, v) in [("CPU f64", &vs_f64), ("CPU f32", &vs_f32)] {
        let worst = v.iter().copied().fold(0.0, f64::max);
        assert!(
            worst <= J_REL_TOL,
            "running sum vs {what}: J differs by {worst:.3e} > {J_REL_TOL:e}"
        );
    }
}

/// The running sum's Kahan compensation survives the lane state: M recorded step by step, split
/// in time at every 7th step, equals the whole run's bit for bit, on a 128-step window where
/// chattering steps overlap (below its target M moves no J, so the totals alone would not
/// show a lost compensation; dropping it at every split changes 36 of these rows, as
/// `scripts/kernel-mutants.sh` shows).
#[test]
fn running_window_sum_survives_runs_split_in_time() {
    let Some(device) = shared_device("running_window_sum_survives_runs_split_in_time") else {
        return;
    };
    let mut sc = scenario();
    sc.spec.cost.chatter_window_steps = 128;
    let genomes = random_gains(0x5eed_0b02, 64);
    let (mut running, p) = context(&device, &sc, ChatterSum::Running);
    let record = Some(RecordRequest {
        lanes: 64,
        steps: p.cost.steps,
    });
    let packed = pack_genomes(&genomes).expect("genomes");
    let (lanes, whole) = running.run(&packed, record).expect("whole");
    running.set_steps_per_dispatch(Some(7));
    let (split_lanes, split) = running.run(&packed, record).expect("split in time");
    assert_eq!(split_lanes, lanes, "split in time");
    let differ = whole.iter().zip(&split).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 0, "split in time: {differ} trace rows differ");
}

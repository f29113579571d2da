//! Lockstep SIMD lanes against the scalar reference: the lane transcendentals against the
//! platform's libm over the ranges the model uses, the SIMD f64 and f32 evaluators against
//! scalar f64 runs on random gains in the DE box, lane independence, polylines whose lanes are
//! on different legs, the operation count of one instance-step, and `detune bench`.

use crate::common::detune;

use detune::eval::lanes::{evaluate_chunks, lane_gains, LanePath, LaneRun};
use detune::eval::{Counted, CpuEvaluator, Evaluator};
use detune::experiment::bench::count_instance_step;
use detune::model::cost::CostSummary;
use detune::numerics::real::{Interleave, Lanes, Mask, Real};
use detune::scenario::Scenario;
use detune::sim::{simulate, NoSink, SimParams, Trajectory};
use wide::{f32x8, f64x4};

use crate::common::{builtin, TestRng};

/// Largest error of `simd` against `reference` over `xs`, as |Δ| / max(|reference|, floor):
/// relative error where the value is not small, absolute error (in units of `floor`) near zero.
fn max_error<V: Lanes>(
    xs: &[V::Elem],
    simd: impl Fn(V) -> V,
    reference: impl Fn(V::Elem) -> V::Elem,
    floor: f64,
) -> (f64, f64) {
    let mut worst = (0.0, 0.0);
    for chunk in xs.chunks(V::LANES) {
        let v = V::from_fn(|l| chunk[l.min(chunk.len() - 1)]);
        let got = simd(v);
        for (l, &x) in chunk.iter().enumerate() {
            let want = reference(x).to_f64();
            let err = (got.lane(l).to_f64() - want).abs() / want.abs().max(floor);
            if err > worst.0 || err.is_nan() {
                worst = (err, x.to_f64());
            }
        }
    }
    worst
}

use detune::numerics::real::Scalar;

fn grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect()
}

fn to_f32(xs: &[f64]) -> Vec<f32> {
    xs.iter().map(|&x| <f32 as Real>::from_f64(x)).collect()
}

/// `wide`'s sin_cos, atan2, exp and sqrt agree with the platform's over the model's ranges:
/// sin_cos on heading and phase arguments |x| ≤ 100 rad (ψ is not wrapped; |r| ≤ 0.05 rad/s
/// bounds it over a run), atan2 in all four quadrants, exp on the wake (−10..0) and tanh
/// (0..40) arguments. Errors are relative, or absolute below 1e-3 (sin/cos zeros, where the
/// absolute error is what enters the forces). sqrt is correctly rounded on both sides.
#[test]
fn simd_transcendentals_match_std() {
    let angles = grid(-100.0, 100.0, 400_003);
    let exps = grid(-10.0, 40.0, 200_001);
    let roots = grid(0.0, 1e4, 100_001);
    // atan2 on a polar grid: every quadrant and both axes.
    let mut ys = Vec::new();
    let mut xs = Vec::new();
    for i in 0..=2000 {
        let a = -std::f64::consts::PI + std::f64::consts::TAU * i as f64 / 2000.0;
        for r in [1e-3, 1.0, 30.0] {
            ys.push(r * a.sin());
            xs.push(r * a.cos());
        }
    }
    let atan2_err = |xs32: bool| -> f64 {
        let mut worst: f64 = 0.0;
        for i in 0..ys.len() {
            let (y, x) = (ys[i], xs[i]);
            let (got, want) = if xs32 {
                let (y, x) = (<f32 as Real>::from_f64(y), <f32 as Real>::from_f64(x));
                let g = f32x8::splat(y).atan2(f32x8::splat(x)).lane(0);
                (f64::from(g), f64::from(y.atan2(x)))
            } else {
                (f64x4::splat(y).atan2(f64x4::splat(x)).lane(0), y.atan2(x))
            };
            worst = worst.max((got - want).abs() / want.abs().max(1e-3));
        }
        worst
    };

    let a32 = to_f32(&angles);
    let e32 = to_f32(&exps);
    let r32 = to_f32(&roots);
    let sin64 = max_error::<f64x4>(&angles, |v| Real::sin_cos(v).0, f64::sin, 1e-3);
    let cos64 = max_error::<f64x4>(&angles, |v| Real::sin_cos(v).1, f64::cos, 1e-3);
    let exp64 = max_error::<f64x4>(&exps, Real::exp, f64::exp, 0.0);
    let sqrt64 = max_error::<f64x4>(&roots, Real::sqrt, f64::sqrt, 1e-300);
    let sin32 = max_error::<f32x8>(&a32, |v| Real::sin_cos(v).0, f32::sin, 1e-3);
    let cos32 = max_error::<f32x8>(&a32, |v| Real::sin_cos(v).1, f32::cos, 1e-3);
    let exp32 = max_error::<f32x8>(&e32, Real::exp, f32::exp, 0.0);
    let sqrt32 = max_error::<f32x8>(&r32, Real::sqrt, f32::sqrt, 1e-30);
    let (atan64, atan32) = (atan2_err(false), atan2_err(true));
    println!(
        "f64: sin {:.2e} (x {}), cos {:.2e} (x {}), atan2 {atan64:.2e}, exp {:.2e} (x {}), sqrt {:.1e}",
        sin64.0, sin64.1, cos64.0, cos64.1, exp64.0, exp64.1, sqrt64.0
    );
    println!(
        "f32: sin {:.2e} (x {}), cos {:.2e} (x {}), atan2 {atan32:.2e}, exp {:.2e} (x {}), sqrt {:.1e}",
        sin32.0, sin32.1, cos32.0, cos32.1, exp32.0, exp32.1, sqrt32.0
    );
    // Bounds: a few ulp (f64 ε = 2.2e-16, f32 ε = 1.2e-7).
    for (name, e) in [
        ("sin", sin64.0),
        ("cos", cos64.0),
        ("atan2", atan64),
        ("exp", exp64.0),
    ] {
        assert!(e < 1e-15, "f64 {name}: {e:e}");
    }
    for (name, e) in [
        ("sin", sin32.0),
        ("cos", cos32.0),
        ("atan2", atan32),
        ("exp", exp32.0),
    ] {
        assert!(e < 6e-7, "f32 {name}: {e:e}");
    }
    assert_eq!(sqrt64.0, 0.0);
    assert_eq!(sqrt32.0, 0.0);
}

/// The lane tanh: relative error against the platform tanh over [−30, 30], including tiny
/// arguments (no cancellation: tanh x ≈ x) and both sides of the 0.625 branch switch; odd and
/// exactly ±1 far out.
#[test]
fn simd_tanh_matches_std() {
    let mut xs = grid(-30.0, 30.0, 600_001);
    xs.extend(grid(-0.7, 0.7, 140_001));
    for e in -300..0 {
        let x = 10f64.powi(e);
        xs.extend([x, -x, 1.7 * x]);
    }
    let x32: Vec<f32> = to_f32(&xs)
        .into_iter()
        .filter(|x| x.abs() > 1e-37)
        .collect();
    let t64 = max_error::<f64x4>(&xs, Real::tanh, f64::tanh, 0.0);
    let t32 = max_error::<f32x8>(&x32, Real::tanh, f32::tanh, 0.0);
    println!(
        "tanh: f64 max rel {:.2e} at x = {}, f32 max rel {:.2e} at x = {}",
        t64.0, t64.1, t32.0, t32.1
    );
    assert!(t64.0 < 6e-16, "f64 tanh {t64:?}");
    assert!(t32.0 < 4e-7, "f32 tanh {t32:?}");
    assert_eq!(f64x4::splat(0.0).tanh().lane(0), 0.0);
    assert_eq!(f64x4::splat(25.0).tanh().lane(0), 1.0);
    assert_eq!(f32x8::splat(-25.0).tanh().lane(0), -1.0);
    let v = f64x4::new([0.3, -0.3, 2.0, -2.0]).tanh();
    assert_eq!(v.lane(0), -v.lane(1));
    assert_eq!(v.lane(2), -v.lane(3));
}

/// Lane bookkeeping: lanes and masks round-trip, and a mask equals itself although its set
/// lanes are NaN bit patterns.
#[test]
fn lanes_and_masks_round_trip() {
    let v = f32x8::from_fn(|i| i as f32 * 0.5);
    for i in 0..8 {
        assert_eq!(v.lane(i), i as f32 * 0.5);
    }
    let m = <f64x4 as Lanes>::mask_from_fn(|i| i % 2 == 1);
    assert_eq!(
        (0..4).map(|i| f64x4::mask_lane(m, i)).collect::<Vec<_>>(),
        [false, true, false, true]
    );
    assert_eq!(m, m);
    let gt = f64x4::new([1.0, 2.0, 3.0, f64::NAN]).gt(f64x4::splat(1.5));
    assert_eq!(gt, <f64x4 as Lanes>::mask_from_fn(|i| i == 1 || i == 2));
    // Interleaved vectors: lane i lives in vector i / 4.
    type Two = Interleave<f64x4, 2>;
    let w = Two::from_fn(|i| i as f64);
    assert_eq!(
        (0..8).map(|i| w.lane(i)).collect::<Vec<_>>(),
        [0., 1., 2., 3., 4., 5., 6., 7.]
    );
    let m = <Two as Lanes>::mask_from_fn(|i| i == 6);
    assert!(Two::mask_lane(m, 6) && !Two::mask_lane(m, 2) && m.any());
    assert!(!m.and(m.not()).any());
    let picked = Two::select(m, Two::from_f64(1.0), Two::from_f64(0.0));
    assert_eq!(picked.lane(6), 1.0);
    assert_eq!(picked.lane(2), 0.0);
}

/// The scalar run's largest |y_e| at samples k ≥ k_D (where the bound D applies).
fn max_track_error_after_t_d(sc: &Scenario, gains: &[f64; 6]) -> f64 {
    let p = SimParams::<f64>::new(sc).unwrap();
    let mut t = Trajectory::default();
    simulate(&p, gains, &mut t);
    let from = p.cost.bound_from_step;
    t.rows
        .iter()
        .enumerate()
        .filter(|(k, _)| *k >= from)
        .map(|(_, r)| r.y_e.abs())
        .fold(0.0, f64::max)
}

fn evaluate(eval: &mut dyn Evaluator, genomes: &[f64]) -> Vec<CostSummary> {
    Counted::new(eval).evaluate(genomes).unwrap()
}

/// SIMD f64 (f64x4) and SIMD f32 (f32x8) against the scalar f64 reference on 64 random gain
/// vectors in the DE box, full 1500 s paper circle.
///
/// Tolerances, from the measured spread: the f64 lanes differ from libm by ≤ 1 ulp per
/// transcendental, and the closed loop amplifies that to a largest relative J difference of
/// ≈ 1e-12 over these 64 runs, so 1e-9 is tight yet far from any real error. The f32 lanes
/// differ from f64 mainly by f32 rounding: the same gains give a spread of ≈ 1e-5 (median) to
/// 2e-3 (largest) in J, as scalar f32 does (`f32_and_f64_models_agree_over_1500_s` allows 1e-3
/// on the baseline), so 1e-2. Feasibility must match, except for a run whose scalar max |y_e|
/// after t_D lies within 1 m (f64) or 5 m (f32) of D; runaway flags must match and a runaway
/// must happen within 0 (f64) or 5 (f32) steps of the scalar one.
#[test]
fn simd_lanes_agree_with_the_scalar_reference() {
    let sc = builtin("paper-circle", None);
    let c = &sc.spec.controller;
    let mut rng = TestRng(0x5EED_1A4E);
    let rows: Vec<[f64; 6]> = (0..64).map(|_| rng.gains_in(&c.lower, &c.upper)).collect();
    let genomes: Vec<f64> = rows.iter().flatten().copied().collect();
    let mut scalar = CpuEvaluator::<f64>::scalar(&sc, 0).unwrap();
    let mut f64s = CpuEvaluator::<f64>::new(&sc, 0).unwrap();
    let mut f32s = CpuEvaluator::<f32>::new(&sc, 0).unwrap();
    assert!(f64s.is_lockstep() && f32s.is_lockstep() && !scalar.is_lockstep());
    assert_eq!((f64s.lanes(), f32s.lanes()), (8, 16));
    let want = evaluate(&mut scalar, &genomes);
    // The scalar evaluator is `simulate`, row by row.
    let p = SimParams::<f64>::new(&sc).unwrap();
    assert_eq!(want[5], simulate(&p, &rows[5], &mut NoSink));
    let d = sc.spec.cost.track_bound_m;
    for (name, got, rel, rel_violation, near_d, step_slack) in [
        ("f64x4", evaluate(&mut f64s, &genomes), 1e-9, 1e-9, 1.0, 0),
        ("f32x8", evaluate(&mut f32s, &genomes), 1e-2, 0.1, 5.0, 5),
    ] {
        let mut worst: f64 = 0.0;
        let mut worst_violation: f64 = 0.0;
        let mut rels = Vec::new();
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            let what = format!("{name} row {i} {:?}", rows[i]);
            assert_eq!(g.runaway, w.runaway, "{what}");
            assert!(g.steps_run.abs_diff(w.steps_run) <= step_slack, "{what}");
            if g.feasible != w.feasible {
                let m = max_track_error_after_t_d(&sc, &rows[i]);
                assert!(
                    (m - d).abs() < near_d,
                    "{what}: max |y_e| {m} m is not near D"
                );
            }
            let r = (g.j - w.j).abs() / w.j;
            worst = worst.max(r);
            rels.push(r);
            assert_close!(g.j, w.j, rel, 0.0, "{what} J");
            if w.violation > 0.0 {
                worst_violation =
                    worst_violation.max((g.violation - w.violation).abs() / w.violation);
            }
            assert_close!(
                g.violation,
                w.violation,
                rel_violation,
                1e-6,
                "{what} violation"
            );
        }
        rels.sort_by(f64::total_cmp);
        println!(
            "{name}: J relative difference median {:.1e}, max {worst:.1e}; violation max {worst_violation:.1e}; feasible {} vs {}",
            rels[rels.len() / 2],
            got.iter().filter(|s| s.feasible).count(),
            want.iter().filter(|s| s.feasible).count()
        );
    }
}

/// A row's SIMD result depends on its own genes alone: a batch of 13 rows (not a whole number of
/// chunks, so the last chunk is padded) gives, row for row, exactly what each row gives alone.
#[test]
fn a_lane_result_does_not_depend_on_its_neighbours() {
    let sc = builtin("paper-circle", Some(300.0));
    let c = &sc.spec.controller;
    let mut rng = TestRng(13);
    let rows: Vec<[f64; 6]> = (0..13).map(|_| rng.gains_in(&c.lower, &c.upper)).collect();
    let genomes: Vec<f64> = rows.iter().flatten().copied().collect();
    let mut f64s = CpuEvaluator::<f64>::new(&sc, 2).unwrap();
    let mut f32s = CpuEvaluator::<f32>::new(&sc, 1).unwrap();
    let batch64 = evaluate(&mut f64s, &genomes);
    let batch32 = evaluate(&mut f32s, &genomes);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(evaluate(&mut f64s, row)[0], batch64[i], "f64 row {i}");
        assert_eq!(evaluate(&mut f32s, row)[0], batch32[i], "f32 row {i}");
    }
    // Interleaving vectors changes the instruction order only, never a lane's result.
    let single = SimParams::<f64x4>::new(&sc).unwrap();
    let scalar = SimParams::<f64>::new(&sc).unwrap();
    let path = LanePath::new(&scalar.legs).unwrap();
    let mut plain = vec![CostSummary::default(); rows.len()];
    evaluate_chunks(&single, &path, &genomes, &mut plain).expect("no stop requested");
    assert_eq!(plain, batch64);
}

/// Polylines: lanes switch legs at their own step (the per-lane gather) and every lane ends as
/// its scalar run does (f64x4 within 1e-9 relative in J, as on the circle).
#[test]
fn polyline_lanes_switch_legs_on_their_own() {
    let sc = crate::common::polyline_scenario(1200.0);
    let c = &sc.spec.controller;
    let mut rng = TestRng(4);
    let mut rows: Vec<[f64; 6]> = vec![c.baseline_gains.0];
    rows.extend((0..3).map(|_| rng.gains_in(&c.lower, &c.upper)));
    let p = SimParams::<f64x4>::new(&sc).unwrap();
    let scalar = SimParams::<f64>::new(&sc).unwrap();
    let path = LanePath::new(&scalar.legs).unwrap();
    let gains = lane_gains::<f64x4>(|l| rows[l]);
    let mut run = LaneRun::start(&p);
    let mut apart = 0;
    while run.going(&p) {
        run.advance(&p, &path, &gains, 1);
        if run.legs[..4].iter().any(|&l| l != run.legs[0]) {
            apart += 1;
        }
    }
    println!(
        "lanes on different legs for {apart} steps; final legs {:?}",
        &run.legs[..4]
    );
    assert!(apart > 0, "no step had lanes on different legs");
    for (l, row) in rows.iter().enumerate() {
        let want = simulate(&scalar, row, &mut NoSink);
        let got = run.cost.lane_totals(l).summary(
            scalar.steps,
            scalar.cost.runaway_track,
            scalar.cost.dt,
        );
        assert_eq!(got.feasible, want.feasible, "lane {l}");
        assert_eq!(got.steps_run, want.steps_run, "lane {l}");
        assert_close!(got.j, want.j, 1e-9, 0.0, "lane {l} J");
    }
    // Through the evaluator, both precisions.
    let genomes: Vec<f64> = rows.iter().flatten().copied().collect();
    let mut reference = CpuEvaluator::<f64>::scalar(&sc, 1).unwrap();
    let want = evaluate(&mut reference, &genomes);
    for (rel, mut eval) in [
        (
            1e-9,
            Box::new(CpuEvaluator::<f64>::new(&sc, 1).unwrap()) as Box<dyn Evaluator>,
        ),
        (1e-2, Box::new(CpuEvaluator::<f32>::new(&sc, 1).unwrap())),
    ] {
        for (g, w) in evaluate(eval.as_mut(), &genomes).iter().zip(&want) {
            assert_eq!(g.feasible, w.feasible);
            assert_close!(g.j, w.j, rel, 0.0, "{} J", eval.describe());
        }
    }
}

/// The operation count of one paper-circle instance-step, from a counting `Real` run through
/// the model's own code (`docs/performance.md` quotes these numbers: update both together).
#[test]
fn one_instance_step_has_the_documented_operation_count() {
    let sc = builtin("paper-circle", None);
    let c = count_instance_step(&sc).unwrap();
    println!(
        "{c:#?}\nflops f64 {:.0}, f32 {:.0}",
        c.flops(false),
        c.flops(true)
    );
    assert_eq!(
        [c.sqrt, c.sin_cos, c.atan2, c.exp, c.tanh],
        [DOC_SQRT, DOC_SIN_COS, DOC_ATAN2, DOC_EXP, DOC_TANH]
    );
    assert_close!(c.arithmetic(), DOC_ARITHMETIC, 0.0, 0.5);
    assert_close!(c.div, DOC_DIV, 0.0, 0.5);
    assert_close!(c.fma, DOC_FMA, 0.0, 0.5);
}

const DOC_SQRT: f64 = 25.0;
const DOC_SIN_COS: f64 = 21.0;
const DOC_ATAN2: f64 = 9.0;
const DOC_EXP: f64 = 4.0;
const DOC_TANH: f64 = 20.0;
const DOC_ARITHMETIC: f64 = 1465.3;
const DOC_DIV: f64 = 36.0;
const DOC_FMA: f64 = 383.0;

/// `detune bench --json` reports the machine, the build and one row per backend × population
/// with the fields of the issue; bad flags and the GPU backend of a build without one are
/// usage errors that name the flag. The commit is the binary's checkout's, named from outside
/// any checkout too (the run here starts in the temporary folder).
#[test]
fn bench_reports_rows_and_rejects_bad_flags() {
    let bench = |args: &[&str]| {
        std::process::Command::new(crate::common::detune_bin())
            .args(args)
            .current_dir(std::env::temp_dir())
            .output()
            .expect("run detune")
    };
    let out = bench(&[
        "bench",
        "--backend",
        "cpu",
        "--pop",
        "8,16",
        "--duration",
        "20",
        "--threads",
        "2",
        "--reps",
        "1",
        "--ensemble",
        "3",
        "--ensemble-pop",
        "8",
        "--json",
    ]);
    let v = crate::common::json_stdout(&out);
    for key in [
        "device",
        "commit",
        "profile",
        "date",
        "rows",
        "ceiling",
        "op_counts",
    ] {
        assert!(!v[key].is_null(), "missing {key}");
    }
    assert!(v["device"]["cores"].as_u64().unwrap() >= 1);
    // A figure names its machine: whether the CPU runs AVX-512, and on x86 Linux its family.
    assert!(v["device"]["avx512"].is_boolean(), "{}", v["device"]);
    if cfg!(all(target_arch = "x86_64", target_os = "linux")) {
        assert!(v["device"]["family"].as_u64().is_some(), "{}", v["device"]);
    }
    let commit = v["commit"].as_str().unwrap();
    if std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(".git")
        .is_dir()
    {
        assert!(
            commit.len() == 40 && commit.bytes().all(|b| b.is_ascii_hexdigit()),
            "{commit}"
        );
    }
    let rows = v["rows"].as_array().unwrap();
    // 2 backends × 2 populations, a one-thread row per backend at NP 16, and one robust-tuning
    // row (NP 8 × 3 seas) per backend.
    assert_eq!(rows.len(), 8);
    for r in rows {
        for key in [
            "backend",
            "pop",
            "members",
            "threads",
            "instance_steps_per_s",
            "generation_s",
            "de_overhead_us",
        ] {
            assert!(!r[key].is_null(), "row misses {key}: {r}");
        }
        assert!(r["instance_steps_per_s"].as_f64().unwrap() > 0.0);
        // The ceiling is measured before and after the rows and the higher kept: every row's
        // fraction is against the reported one, of its precision and thread count.
        let precision = if r["backend"] == "cpu-f32" {
            "f32"
        } else {
            "f64"
        };
        let one = if r["threads"] == 1 { "_1_thread" } else { "" };
        let peak = v["ceiling"][format!("{precision}_gflops{one}")]
            .as_f64()
            .unwrap();
        let fraction = r["gflops"].as_f64().unwrap() / peak;
        assert!(
            (r["ceiling_fraction"].as_f64().unwrap() - fraction).abs() <= 1e-12 * fraction,
            "{r} against {}",
            v["ceiling"]
        );
    }
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(said.contains("FMA peak after the rows"), "{said}");
    let kernel = v["ceiling"]["kernel"].as_str().unwrap();
    assert!(kernel.contains("before and after the rows"), "{kernel}");
    assert!(rows
        .iter()
        .any(|r| r["threads"] == 1 && r["backend"] == "cpu-f32" && r["pop"] == 16));
    let ensemble: Vec<_> = rows.iter().filter(|r| r["members"] == 3).collect();
    assert_eq!(ensemble.len(), 2);
    assert!(ensemble.iter().all(|r| r["pop"] == 8));

    for (args, needle) in [
        (vec!["bench", "--pop", "64,0"], "--pop"),
        (vec!["bench", "--pop", "x"], "--pop"),
        (vec!["bench", "--duration", "-5"], "--duration"),
        (vec!["bench", "--threads", "0"], "--threads"),
        (vec!["bench", "--backend", "tpu"], "--backend"),
        (vec!["bench", "--ensemble", "0"], "--ensemble"),
        (vec!["bench", "--ensemble", "8,x"], "--ensemble"),
        (vec!["bench", "--ensemble-pop", "2"], "--ensemble-pop"),
        // Rows x members beyond what a batch holds (each run's result is kept until its row
        // is combined): refused before anything runs, not grown until the system kills it.
        (
            vec!["bench", "--ensemble", "4096", "--ensemble-pop", "8193"],
            "--ensemble-pop = 8193 is out of range: allowed at most 8192 with 4096",
        ),
    ] {
        let out = detune(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// A voyage whose sea changes runs in SIMD lanes too: every chunk switches stretch at the
/// change step, so the f64 lanes give the scalar voyage's J (to the 1e-9 of the lane test
/// above), and that J is not the one of the same voyage without its changes.
#[test]
fn simd_lanes_follow_sea_changes() {
    let sc = builtin("paper-circle-changing", None);
    assert!(!sc.spec.changes.is_empty());
    let mut still = sc.clone();
    still.spec.changes.clear();
    let c = &sc.spec.controller;
    let mut rng = TestRng(0x0C4A_96E5);
    let mut genomes = c.baseline_gains.to_vec();
    genomes.extend((0..19).flat_map(|_| rng.gains_in(&c.lower, &c.upper)));
    let mut lanes = CpuEvaluator::<f64>::new(&sc, 0).unwrap();
    assert!(lanes.is_lockstep());
    let got = evaluate(&mut lanes, &genomes);
    let want = evaluate(&mut CpuEvaluator::<f64>::scalar(&sc, 0).unwrap(), &genomes);
    let unchanged = evaluate(&mut CpuEvaluator::<f64>::new(&still, 0).unwrap(), &genomes);
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!((g.runaway, g.feasible), (w.runaway, w.feasible), "row {i}");
        assert_close!(g.j, w.j, 1e-9, 0.0, "row {i} J");
    }
    let differ = got
        .iter()
        .zip(&unchanged)
        .filter(|(g, u)| (g.j - u.j).abs() > 1e-3 * u.j)
        .count();
    assert!(
        differ >= got.len() / 2,
        "only {differ} rows feel the sea change"
    );
    // f32 lanes follow the change as well (to the f32 tolerance).
    let f32s = evaluate(&mut CpuEvaluator::<f32>::new(&sc, 0).unwrap(), &genomes);
    assert_close!(f32s[0].j, want[0].j, 1e-2, 0.0, "baseline J in f32 lanes");
}

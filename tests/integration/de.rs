//! The DE optimiser on analytic problems and on the simulator: convergence, bounds and the
//! ordered pair, reproducibility, checkpoints, the baseline, settings errors.

use std::path::PathBuf;

use detune::de::{
    Bounds, DeSettings, GenerationStats, Init, NoObserver, Observer, StopReason, Strategy,
};
use detune::de::{Fitness, Objective};
use detune::{Error, Result};

// DE on its own: analytic objectives that report the plainest score, no ship anywhere.
type DeResult = detune::de::DeResult<Fitness>;
type DeState = detune::de::DeState<Fitness>;
type Optimizer = detune::de::Optimizer<Fitness>;

/// J and violation (> 0 means infeasible) of a genome.
type Problem = fn(&[f64]) -> (f64, f64);

/// Scores an analytic problem and checks every genome it is given against `bounds`.
struct Analytic {
    genes: usize,
    problem: Problem,
    bounds: Option<Bounds>,
    outside: Vec<Vec<f64>>,
    batches: Vec<usize>,
}

impl Analytic {
    fn new(genes: usize, problem: Problem, bounds: Option<&Bounds>) -> Self {
        Analytic {
            genes,
            problem,
            bounds: bounds.cloned(),
            outside: Vec::new(),
            batches: Vec::new(),
        }
    }
}

impl Objective for Analytic {
    type Score = Fitness;

    fn describe(&self) -> String {
        "analytic".into()
    }

    fn evaluate(&mut self, genomes: &[f64]) -> Result<Vec<Fitness>> {
        let out: Vec<Fitness> = genomes
            .chunks_exact(self.genes)
            .map(|g| {
                if let Some(b) = &self.bounds {
                    if !b.contains(g) {
                        self.outside.push(g.to_vec());
                    }
                }
                let (j, v) = (self.problem)(g);
                Fitness {
                    j,
                    feasible: v <= 0.0,
                    violation: v.max(0.0),
                }
            })
            .collect();
        self.batches.push(out.len());
        Ok(out)
    }
}

/// Σ x², minimum 0 at the origin.
fn sphere(x: &[f64]) -> (f64, f64) {
    (x.iter().map(|v| v * v).sum(), 0.0)
}

/// Σ 100 (x_{i+1} − x_i²)² + (1 − x_i)², minimum 0 at (1, …, 1), a curved narrow valley.
fn rosenbrock(x: &[f64]) -> (f64, f64) {
    let j = x
        .windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum();
    (j, 0.0)
}

/// (x0 − 2)² + (x1 − 1)² subject to g = x0 + x1 − 2 ≤ 0, violation max(0, g). The
/// unconstrained minimum (2, 1) is infeasible; the constrained one is its projection on the
/// line, (1.5, 0.5), with J = 0.5.
fn constrained(x: &[f64]) -> (f64, f64) {
    (
        (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2),
        x[0] + x[1] - 2.0,
    )
}

/// Pulls gene 1 up and gene 3 down against the ordered pair x1 ≤ x3, and the others out of the
/// box, so mutants leave the box and violate the pair often.
fn edges(x: &[f64]) -> (f64, f64) {
    let c = [10.0, 10.0, -10.0, -10.0, 10.0];
    (x.iter().zip(c).map(|(v, c)| (v - c).powi(2)).sum(), 0.0)
}

fn cube(d: usize, lo: f64, hi: f64) -> Bounds {
    Bounds::new(vec![lo; d], vec![hi; d], None).unwrap()
}

fn settings(pop: usize, generations: usize, strategy: Strategy, seed: u64) -> DeSettings {
    DeSettings {
        pop,
        generations,
        strategy,
        seed,
        include_baseline: false,
        ..DeSettings::default()
    }
}

fn run(s: DeSettings, bounds: &Bounds, baseline: Option<&[f64]>, eval: &mut Analytic) -> DeResult {
    let mut counted = eval;
    let mut opt = Optimizer::new(s, bounds.clone(), baseline).unwrap();
    opt.run(&mut counted, &mut NoObserver, None).unwrap()
}

pub(crate) fn timeless(h: &[GenerationStats]) -> Vec<GenerationStats> {
    h.iter().map(GenerationStats::without_timing).collect()
}

pub(crate) fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("de");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{name}-{}.json", std::process::id()))
}

/// Every strategy reaches J < 1e-12 on the 6-D sphere in [−5, 5]⁶ within NP 60 × 300
/// generations (18 060 evaluations) with F = 0.5, CR = 0.9. (With the paper's F = 0.35 the
/// greedy best/1 and current-to-best/1 collapse early at small NP, as DE is known to.)
#[test]
fn de_sphere_converges_with_every_strategy() {
    let b = cube(6, -5.0, 5.0);
    for st in Strategy::ALL {
        let s = DeSettings {
            f: 0.5,
            cr: 0.9,
            ..settings(60, 300, st, 1)
        };
        let mut eval = Analytic::new(6, sphere, None);
        let r = run(s, &b, None, &mut eval);
        assert!(r.best.j < 1e-12, "{st}: J = {:e}", r.best.j);
        assert_eq!(r.stop, StopReason::Generations);
        assert_eq!(r.evaluations, 60 * 301);
    }
}

/// Rosenbrock in 2 and 4 dimensions, [−2.048, 2.048]^d: J < 1e-10 and every gene within 1e-4
/// of 1 within NP 40 × 600 generations, for rand/1 with F = 0.8, CR = 0.9 and for jDE (from
/// F = 0.5). rand/1 with F = 0.5 stalls in the 4-D valley at this NP (a plain reference
/// implementation does too), which is what jDE's adaptation is for.
#[test]
fn de_rosenbrock_converges() {
    for d in [2, 4] {
        let b = cube(d, -2.048, 2.048);
        for (st, f) in [(Strategy::Rand1Bin, 0.8), (Strategy::Jde, 0.5)] {
            let s = DeSettings {
                f,
                cr: 0.9,
                ..settings(40, 600, st, 2)
            };
            let mut eval = Analytic::new(d, rosenbrock, None);
            let r = run(s, &b, None, &mut eval);
            assert!(r.best.j < 1e-10, "{st} d={d}: J = {:e}", r.best.j);
            assert!(
                r.best_genome.iter().all(|x| (x - 1.0).abs() < 1e-4),
                "{st} d={d}: {:?}",
                r.best_genome
            );
        }
    }
}

/// With Deb's rules DE finds the constrained minimum (1.5, 0.5), J = 0.5, to 1e-6 in J and
/// 1e-3 in x, from a start in [−5, 5]² where most of the box is infeasible.
#[test]
fn de_constrained_problem_converges_to_the_boundary() {
    let b = cube(2, -5.0, 5.0);
    for st in Strategy::ALL {
        let mut eval = Analytic::new(2, constrained, None);
        let r = run(settings(30, 300, st, 3), &b, None, &mut eval);
        assert!(
            r.history[0].feasible < 30,
            "the start has infeasible members"
        );
        assert!(r.best.feasible, "{st}");
        assert!((r.best.j - 0.5).abs() < 1e-6, "{st}: J = {}", r.best.j);
        assert!(
            (r.best_genome[0] - 1.5).abs() < 1e-3 && (r.best_genome[1] - 0.5).abs() < 1e-3,
            "{st}: {:?}",
            r.best_genome
        );
    }
}

/// Deb's rules on a box with no feasible point: the best violation never rises and comes
/// within 0.01 of the least one (4, at the corner (3, 3)) in 60 generations, and the mean J is
/// over feasible members only (None when there are none).
#[test]
fn de_infeasible_members_are_ranked_by_violation() {
    let b = Bounds::new(vec![3.0, 3.0], vec![6.0, 6.0], None).unwrap();
    let mut eval = Analytic::new(2, constrained, None);
    let r = run(settings(12, 60, Strategy::Rand1Bin, 4), &b, None, &mut eval);
    assert!(r
        .history
        .iter()
        .all(|h| !h.best_feasible && h.mean_feasible_j.is_none()));
    let v: Vec<f64> = r.history.iter().map(|h| h.best_violation).collect();
    assert!(v.windows(2).all(|w| w[1] <= w[0]), "{v:?}");
    // The least violation in the box is at its corner (3, 3): g = 4.
    assert!(v[v.len() - 1] - 4.0 < 0.01, "{v:?}");
}

/// Property over seeds, strategies and initialisations: every genome the evaluator receives
/// lies in the box with x1 ≤ x3, on a problem that pushes mutants out of the box and against
/// the pair; populations at the strategy's minimum size exercise the donor rejection hardest.
#[test]
fn de_every_trial_is_inside_the_bounds_and_ordered() {
    let b = Bounds::new(
        vec![0.0, -1.0, 0.0, -1.0, 2.0],
        vec![1.0, 1.0, 3.0, 2.0, 4.0],
        Some((1, 3)),
    )
    .unwrap();
    let mut genomes = 0;
    for seed in 0..12 {
        for st in Strategy::ALL {
            for init in Init::ALL {
                for pop in [st.min_pop(), 9] {
                    let s = DeSettings {
                        init,
                        f: if st == Strategy::Jde { 1.0 } else { 1.9 },
                        ..settings(pop, 15, st, seed)
                    };
                    let mut eval = Analytic::new(5, edges, Some(&b));
                    let r = run(s, &b, None, &mut eval);
                    assert!(
                        eval.outside.is_empty(),
                        "seed {seed} {st} {init} pop {pop}: {:?}",
                        &eval.outside[..1]
                    );
                    assert!(b.contains(&r.best_genome));
                    genomes += eval.batches.iter().sum::<usize>();
                }
            }
        }
    }
    assert!(genomes > 10_000, "{genomes} genomes checked");
}

/// One batch per generation, NP rows each: initial population, then one per generation.
#[test]
fn de_evaluates_one_batch_per_generation() {
    let b = cube(3, -1.0, 1.0);
    let mut eval = Analytic::new(3, sphere, None);
    let r = run(settings(17, 6, Strategy::Best1Bin, 0), &b, None, &mut eval);
    assert_eq!(eval.batches, vec![17; 7]);
    assert_eq!(r.history.len(), 7);
    let gens: Vec<usize> = r.history.iter().map(|h| h.generation).collect();
    assert_eq!(gens, (0..7).collect::<Vec<_>>());
    let evals: Vec<u64> = r.history.iter().map(|h| h.evaluations).collect();
    assert_eq!(evals, (1..8).map(|g| g * 17).collect::<Vec<u64>>());
}

/// Same seed ⇒ the same run bit for bit, for every strategy; another seed ⇒ another run.
#[test]
fn de_same_seed_same_outcome() {
    let b = Bounds::new(vec![-2.0; 4], vec![2.0; 4], Some((0, 2))).unwrap();
    for st in Strategy::ALL {
        let once = |seed| {
            let mut eval = Analytic::new(4, rosenbrock, None);
            run(settings(12, 25, st, seed), &b, None, &mut eval)
        };
        let (a, a2, other) = (once(9), once(9), once(10));
        assert_eq!(bits(&a.best_genome), bits(&a2.best_genome), "{st}");
        assert_eq!(timeless(&a.history), timeless(&a2.history), "{st}");
        assert_ne!(timeless(&a.history), timeless(&other.history), "{st}");
    }
}

/// Checks that a resumed run equals the uninterrupted one: same history (wall times aside),
/// population, costs, jDE parameters and generator position.
fn assert_same_run(a: &DeState, b: &DeState, what: &str) {
    assert_eq!(timeless(&a.history), timeless(&b.history), "{what}");
    assert_eq!(a.population, b.population, "{what}");
    assert_eq!(a.costs, b.costs, "{what}");
    assert_eq!(a.control, b.control, "{what}");
    assert_eq!(a.rng, b.rng, "{what}");
    assert_eq!(a.stagnation, b.stagnation, "{what}");
    assert_eq!(
        (a.generation, a.evaluations),
        (b.generation, b.evaluations),
        "{what}"
    );
}

/// Save after generation g, load, resume: the run ends bit-identical to the uninterrupted one,
/// for every strategy (jDE carries its per-member F and CR) and for a constrained problem.
#[test]
fn de_checkpoint_resume_is_bit_identical() {
    let cases: [(Problem, usize); 2] = [(rosenbrock, 4), (constrained, 2)];
    for (problem, d) in cases {
        let b = Bounds::new(vec![-3.0; d], vec![3.0; d], Some((0, 1))).unwrap();
        for st in Strategy::ALL {
            let s = DeSettings {
                stagnation_generations: Some(100),
                ..settings(10, 12, st, 21)
            };
            let mut full_eval = Analytic::new(d, problem, None);
            let mut counted = &mut full_eval;
            let mut full = Optimizer::new(s.clone(), b.clone(), None)
                .unwrap()
                .with_digest("abc");
            full.run(&mut counted, &mut NoObserver, None).unwrap();
            let want = full.state().unwrap();

            for g in [0, 5] {
                let path = scratch(&format!("resume-{st}-{d}-{g}"));
                let mut eval = Analytic::new(d, problem, None);
                let mut counted = &mut eval;
                let mut first = Optimizer::new(s.clone(), b.clone(), None)
                    .unwrap()
                    .with_digest("abc");
                first.initialize(&mut counted).unwrap();
                for _ in 0..g {
                    first.step(&mut counted).unwrap();
                }
                first.state().unwrap().save_atomic(&path).unwrap();
                drop(first);

                let loaded = DeState::load(&path).unwrap();
                let mut second = Optimizer::resume(s.clone(), b.clone(), "abc", loaded).unwrap();
                let mut eval = Analytic::new(d, problem, None);
                let mut counted = &mut eval;
                let r = second.run(&mut counted, &mut NoObserver, None).unwrap();
                assert_eq!(
                    eval.batches.len(),
                    12 - g,
                    "only the missing generations run"
                );
                assert_eq!(r.generations, 12);
                assert_same_run(
                    &second.state().unwrap(),
                    &want,
                    &format!("{st} d={d} g={g}"),
                );
                std::fs::remove_file(&path).unwrap();
            }
        }
    }
}

/// `run` with a checkpoint path leaves the final state on disk, equal to the optimiser's (wall
/// times included), and a finished run resumed with more generations continues exactly as a
/// longer run would have.
#[test]
fn de_run_checkpoints_every_generation_and_can_be_extended() {
    let b = cube(3, -2.0, 2.0);
    let path = scratch("run-checkpoint");
    let s = settings(8, 4, Strategy::Jde, 33);
    let mut seen = Vec::new();
    let mut observer = |st: &GenerationStats| {
        seen.push(st.generation);
        let saved = DeState::load(&path).unwrap();
        assert_eq!(
            saved.generation, st.generation,
            "saved before it is reported"
        );
    };
    let mut eval = Analytic::new(3, rosenbrock, None);
    let mut counted = &mut eval;
    let mut opt = Optimizer::new(s.clone(), b.clone(), None)
        .unwrap()
        .with_digest("d");
    opt.run(&mut counted, &mut observer, Some(&path)).unwrap();
    assert_eq!(seen, vec![0, 1, 2, 3, 4]);
    let on_disk = DeState::load(&path).unwrap();
    assert!(on_disk.is_verified(), "a checkpoint carries its checksum");
    let mut unsealed = on_disk.clone();
    unsealed.checksum = None;
    assert_eq!(unsealed, opt.state().unwrap());

    let longer = DeSettings {
        generations: 9,
        ..s.clone()
    };
    let mut eval = Analytic::new(3, rosenbrock, None);
    let mut counted = &mut eval;
    let mut resumed = Optimizer::resume(longer.clone(), b.clone(), "d", on_disk).unwrap();
    let r = resumed.run(&mut counted, &mut NoObserver, None).unwrap();
    assert_eq!(r.generations, 9);

    let mut eval = Analytic::new(3, rosenbrock, None);
    let mut counted = &mut eval;
    let mut straight = Optimizer::new(longer, b, None).unwrap().with_digest("d");
    straight.run(&mut counted, &mut NoObserver, None).unwrap();
    assert_same_run(
        &resumed.state().unwrap(),
        &straight.state().unwrap(),
        "extended",
    );
    std::fs::remove_file(&path).unwrap();
}

/// Resuming is refused for another digest, other bounds or settings that change the
/// trajectory, each with a message naming what differs; a corrupt file is a parse error.
#[test]
fn de_resume_refuses_other_inputs() {
    let b = cube(2, -1.0, 1.0);
    let s = settings(6, 3, Strategy::Rand1Bin, 1);
    let mut eval = Analytic::new(2, sphere, None);
    let mut counted = &mut eval;
    let mut opt = Optimizer::new(s.clone(), b.clone(), None)
        .unwrap()
        .with_digest("ship-A");
    opt.run(&mut counted, &mut NoObserver, None).unwrap();
    let state = opt.state().unwrap();

    let refused = |s: DeSettings, b: Bounds, digest: &str, needle: &str| {
        let e = Optimizer::resume(s, b, digest, state.clone()).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, Error::Invalid(_)), "{msg}");
        assert!(msg.contains(needle), "`{needle}` not in: {msg}");
    };
    refused(s.clone(), b.clone(), "ship-B", "digest");
    refused(
        DeSettings {
            f: 0.5,
            ..s.clone()
        },
        b.clone(),
        "ship-A",
        "--f",
    );
    refused(
        DeSettings {
            seed: 2,
            ..s.clone()
        },
        b.clone(),
        "ship-A",
        "--seed",
    );
    refused(
        DeSettings {
            pop: 7,
            ..s.clone()
        },
        b.clone(),
        "ship-A",
        "--pop",
    );
    refused(
        DeSettings {
            strategy: Strategy::Jde,
            ..s.clone()
        },
        b.clone(),
        "ship-A",
        "--strategy",
    );
    refused(s.clone(), cube(2, -1.0, 2.0), "ship-A", "bounds");
    let mut tampered = state.clone();
    tampered.best = 5 - tampered.best.min(5);
    if tampered.best != state.best {
        let e = Optimizer::resume(s.clone(), b.clone(), "ship-A", tampered).unwrap_err();
        assert!(e.to_string().contains("inconsistent"), "{e}");
    }
    // Stopping rules may change.
    let more = DeSettings {
        generations: 10,
        target_j: Some(0.0),
        stagnation_generations: Some(3),
        ..s.clone()
    };
    Optimizer::resume(more, b.clone(), "ship-A", state.clone()).unwrap();

    let path = scratch("corrupt");
    std::fs::write(&path, "{\"format\": 1").unwrap();
    assert!(matches!(DeState::load(&path), Err(Error::Parse { .. })));
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(DeState::load(&path), Err(Error::Io { .. })));
}

/// With include_baseline the baseline is member 0, so the best J never exceeds the baseline's
/// in any generation, even when the baseline is the optimum; without it row 0 is random.
#[test]
fn de_baseline_is_member_zero_and_never_beaten_by_worse() {
    let b = cube(4, -3.0, 3.0);
    let baseline = [1.0, 1.0, 1.0, 1.0];
    let j_base = rosenbrock(&baseline).0;
    for st in Strategy::ALL {
        let s = DeSettings {
            include_baseline: true,
            ..settings(10, 20, st, 8)
        };
        let mut eval = Analytic::new(4, rosenbrock, None);
        let mut counted = &mut eval;
        let mut opt = Optimizer::new(s.clone(), b.clone(), Some(&baseline)).unwrap();
        opt.initialize(&mut counted).unwrap();
        assert_eq!(&opt.population()[..4], &baseline);
        let r = opt.run(&mut counted, &mut NoObserver, None).unwrap();
        assert!(r.history.iter().all(|h| h.best_j <= j_base), "{st}");
        assert_eq!(r.best.j, 0.0);

        let mut eval = Analytic::new(4, rosenbrock, None);
        let mut counted = &mut eval;
        let s = DeSettings {
            include_baseline: false,
            ..s
        };
        let mut opt = Optimizer::new(s, b.clone(), Some(&baseline)).unwrap();
        opt.initialize(&mut counted).unwrap();
        assert_ne!(&opt.population()[..4], &baseline);
    }
    // A baseline outside the bounds is refused rather than clamped.
    let s = DeSettings {
        include_baseline: true,
        ..settings(10, 2, Strategy::Rand1Bin, 0)
    };
    let e = Optimizer::new(s, b, Some(&[9.0, 0.0, 0.0, 0.0])).unwrap_err();
    assert!(e.to_string().contains("include_baseline"), "{e}");
}

/// A warm start fills the rows after the baseline; the rest is sampled. Too many, short or
/// out-of-bounds genomes are refused naming the row.
#[test]
fn de_warm_start_fills_the_first_rows() {
    let b = Bounds::new(vec![0.0; 3], vec![1.0; 3], Some((0, 2))).unwrap();
    let warm = vec![vec![0.1, 0.2, 0.3], vec![0.4, 0.5, 0.6]];
    let base = [0.5, 0.5, 0.5];
    let s = DeSettings {
        include_baseline: true,
        initial_population: warm.clone(),
        ..settings(5, 3, Strategy::Rand1Bin, 0)
    };
    let mut eval = Analytic::new(3, sphere, Some(&b));
    let mut counted = &mut eval;
    let mut opt = Optimizer::new(s.clone(), b.clone(), Some(&base)).unwrap();
    opt.initialize(&mut counted).unwrap();
    assert_eq!(
        opt.population()[..9],
        [0.5, 0.5, 0.5, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    );

    let field_of = |s: DeSettings| match Optimizer::new(s, b.clone(), Some(&base)) {
        Err(Error::Field { field, .. }) => field,
        other => panic!("expected a field error, got {other:?}"),
    };
    let too_many = DeSettings {
        initial_population: vec![vec![0.1, 0.2, 0.3]; 5],
        ..s.clone()
    };
    assert_eq!(field_of(too_many), "de.initial_population");
    let short = DeSettings {
        initial_population: vec![vec![0.1, 0.2]],
        ..s.clone()
    };
    assert_eq!(field_of(short), "de.initial_population[0]");
    let outside = DeSettings {
        initial_population: vec![vec![0.1, 0.2, 0.3], vec![0.1, 1.5, 0.3]],
        ..s.clone()
    };
    assert_eq!(field_of(outside), "de.initial_population[1][1]");
    let unordered = DeSettings {
        initial_population: vec![vec![0.9, 0.2, 0.3]],
        ..s
    };
    assert_eq!(field_of(unordered), "de.initial_population[0][0]");
}

/// Bad settings are `Error::Field` naming the flag or field.
#[test]
fn de_bad_settings_name_the_field() {
    let b = cube(6, 0.0, 1.0);
    let cases: Vec<(DeSettings, &str)> = vec![
        (settings(3, 5, Strategy::Rand1Bin, 0), "--pop"),
        (settings(3, 5, Strategy::Jde, 0), "--pop"),
        (settings(2, 5, Strategy::Best1Bin, 0), "--pop"),
        (settings(10, 0, Strategy::Rand1Bin, 0), "--generations"),
        (
            DeSettings {
                f: 0.0,
                ..DeSettings::default()
            },
            "--f",
        ),
        (
            DeSettings {
                f: 2.5,
                ..DeSettings::default()
            },
            "--f",
        ),
        (
            DeSettings {
                f: f64::NAN,
                ..DeSettings::default()
            },
            "--f",
        ),
        (
            DeSettings {
                f: 1.5,
                strategy: Strategy::Jde,
                ..DeSettings::default()
            },
            "--f",
        ),
        (
            DeSettings {
                cr: 1.01,
                ..DeSettings::default()
            },
            "--cr",
        ),
        (
            DeSettings {
                cr: -0.1,
                ..DeSettings::default()
            },
            "--cr",
        ),
        (
            DeSettings {
                stagnation_generations: Some(0),
                ..DeSettings::default()
            },
            "--stagnation",
        ),
        (
            DeSettings {
                stagnation_tol: -1.0,
                ..DeSettings::default()
            },
            "--stagnation-tol",
        ),
        (
            DeSettings {
                target_j: Some(f64::INFINITY),
                ..DeSettings::default()
            },
            "--target-j",
        ),
    ];
    for (s, want) in cases {
        match Optimizer::new(s.clone(), b.clone(), None) {
            Err(e @ Error::Field { .. }) => {
                assert!(e.is_usage());
                let Error::Field { field, .. } = &e else {
                    unreachable!()
                };
                assert_eq!(field, want, "{e}");
            }
            other => panic!("{s:?}: expected a field error, got {other:?}"),
        }
    }
    let msg = settings(3, 5, Strategy::Rand1Bin, 0)
        .validate()
        .unwrap_err()
        .to_string();
    assert!(msg.contains("--pop = 3") && msg.contains("4 to"), "{msg}");

    let big = cube(SOBOL_GENES_PLUS_ONE, 0.0, 1.0);
    let s = DeSettings {
        init: Init::Sobol,
        ..DeSettings::default()
    };
    match Optimizer::new(s, big, None) {
        Err(Error::Field { field, .. }) => assert_eq!(field, "de.init"),
        other => panic!("{other:?}"),
    }
}

const SOBOL_GENES_PLUS_ONE: usize = detune::de::SOBOL_MAX_GENES + 1;

/// A `[de]` table parses with defaults for what it leaves out, and rejects unknown fields and
/// unknown strategy names; the CLI names parse too.
#[test]
fn de_settings_from_a_toml_table() {
    #[derive(serde::Deserialize)]
    struct File {
        de: DeSettings,
    }
    let f: File = toml::from_str(
        "[de]\npop = 24\nstrategy = \"current-to-best1bin\"\ninit = \"lhs\"\ntarget_j = 0.1\n",
    )
    .unwrap();
    assert_eq!(f.de.pop, 24);
    assert_eq!(f.de.strategy, Strategy::CurrentToBest1Bin);
    assert_eq!(f.de.init, Init::Lhs);
    assert_eq!(f.de.target_j, Some(0.1));
    assert_eq!((f.de.f, f.de.cr, f.de.generations), (0.35, 0.85, 50));
    assert!(f.de.include_baseline);
    assert!(toml::from_str::<File>("[de]\npopulation = 3\n").is_err());
    assert!(toml::from_str::<File>("[de]\nstrategy = \"rand2bin\"\n").is_err());
    assert_eq!(
        "rand/1/bin".parse::<Strategy>().unwrap(),
        Strategy::Rand1Bin
    );
    assert_eq!("JDE".parse::<Strategy>().unwrap(), Strategy::Jde);
    assert!(matches!(
        "sade".parse::<Strategy>(),
        Err(Error::Unknown { .. })
    ));
    assert_eq!("sobol".parse::<Init>().unwrap(), Init::Sobol);
    let back: DeSettings =
        toml::from_str(&toml::to_string(&DeSettings::default()).unwrap()).unwrap();
    assert_eq!(back, DeSettings::default());
}

/// The target J and stagnation stop a run early and say so.
#[test]
fn de_stops_on_target_and_on_stagnation() {
    let b = cube(3, -5.0, 5.0);
    let s = DeSettings {
        target_j: Some(1e-3),
        ..settings(20, 500, Strategy::Rand1Bin, 1)
    };
    let mut eval = Analytic::new(3, sphere, None);
    let r = run(s, &b, None, &mut eval);
    assert_eq!(r.stop, StopReason::Target);
    assert!(r.generations < 500 && r.best.j <= 1e-3);
    assert!(
        r.history[r.history.len() - 2].best_j > 1e-3,
        "stopped at the first hit"
    );

    fn flat(_: &[f64]) -> (f64, f64) {
        (1.0, 0.0)
    }
    let s = DeSettings {
        stagnation_generations: Some(5),
        ..settings(10, 500, Strategy::Rand1Bin, 1)
    };
    let mut eval = Analytic::new(3, flat, None);
    let r = run(s, &b, None, &mut eval);
    assert_eq!((r.stop, r.generations), (StopReason::Stagnation, 5));
}

/// The observer sees generation 0 and every later one, with the optimiser's time apart from the
/// evaluator's, and can stop the run.
#[test]
fn de_observer_sees_every_generation_and_can_stop() {
    struct StopAfter {
        seen: Vec<GenerationStats>,
        after: usize,
    }
    impl Observer for StopAfter {
        fn generation(&mut self, stats: &GenerationStats) {
            self.seen.push(stats.clone());
        }
        fn stop_requested(&mut self) -> bool {
            self.seen.len() > self.after
        }
    }
    let b = cube(2, -1.0, 1.0);
    let mut eval = Analytic::new(2, sphere, None);
    let mut counted = &mut eval;
    let mut opt = Optimizer::new(settings(6, 50, Strategy::Rand1Bin, 0), b, None).unwrap();
    let mut obs = StopAfter {
        seen: Vec::new(),
        after: 3,
    };
    let r = opt.run(&mut counted, &mut obs, None).unwrap();
    assert_eq!(r.stop, StopReason::Requested);
    assert_eq!(obs.seen.len(), 4);
    assert_eq!(timeless(&obs.seen), timeless(&r.history));
    for s in &obs.seen {
        let t = s.timing;
        assert!(t.trials_s >= 0.0 && t.evaluate_s >= 0.0 && t.select_s >= 0.0);
        assert_eq!(s.population, 6);
        assert_eq!(s.feasible, 6);
        assert!(s.mean_feasible_j.unwrap() >= s.best_j);
    }
}

/// An evaluator whose genes differ from the bounds' is an error, not a silent mismatch; step
/// before initialise is an error; a failed evaluation leaves the optimiser retryable.
#[test]
fn de_misuse_is_an_error() {
    let b = cube(3, -1.0, 1.0);
    let mut eval = Analytic::new(6, sphere, None);
    let mut counted = &mut eval;
    let mut opt = Optimizer::new(settings(8, 2, Strategy::Rand1Bin, 0), b.clone(), None).unwrap();
    assert!(opt.step(&mut counted).is_err());
    let e = opt.initialize(&mut counted).unwrap_err();
    assert!(e.to_string().contains("genes"), "{e}");
    assert!(!opt.is_initialized());

    // A failing batch, then a working one: the run equals one that never failed.
    struct FailOnce(Analytic, bool);
    impl Objective for FailOnce {
        type Score = Fitness;
        fn describe(&self) -> String {
            "flaky".into()
        }
        fn evaluate(&mut self, g: &[f64]) -> Result<Vec<Fitness>> {
            if std::mem::take(&mut self.1) {
                return Err(Error::Runtime("device lost".into()));
            }
            self.0.evaluate(g)
        }
    }
    let s = settings(8, 3, Strategy::Jde, 4);
    let mut flaky = FailOnce(Analytic::new(3, sphere, None), false);
    let mut a = Optimizer::new(s.clone(), b.clone(), None).unwrap();
    a.initialize(&mut flaky).unwrap();
    flaky.1 = true;
    let mut counted = &mut flaky;
    assert!(a.step(&mut counted).is_err());
    a.run(&mut counted, &mut NoObserver, None).unwrap();

    let mut eval = Analytic::new(3, sphere, None);
    let mut counted = &mut eval;
    let mut plain = Optimizer::new(s, b, None).unwrap();
    plain.run(&mut counted, &mut NoObserver, None).unwrap();
    assert_same_run(
        &a.state().unwrap(),
        &plain.state().unwrap(),
        "after a failed batch",
    );
}

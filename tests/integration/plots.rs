//! Report figures: every figure is written as a decodable, non-blank PNG of report size plus
//! an SVG, from a real closed-loop run; bad data gives an error or a plot, never a panic.
//!
//! Set `DETUNE_PLOTS_DIR=/some/dir` to keep the figures for a look; otherwise they go to a
//! temporary folder that is removed afterwards.

use std::path::{Path, PathBuf};

use detune::model::control::Gains;
use detune::model::path::{PathSpec, TurnDirection};
use detune::report::plot::{
    self, FitnessPoint, FitnessSeries, GainAxis, GainPoint, GainSeries, PairedAbout, PairedRuns,
    Series,
};
use detune::scenario::{Scenario, ScenarioSpec};
use detune::sim::{simulate, SimParams, Trajectory, TrajectoryRow};
use detune::Error;

/// A second gain set, with a lower J than the baseline's over the shortened run (from a short
/// random search); the figures only need two different runs.
const TUNED: [f64; 6] = [0.0017, 8.7, 0.0061, 0.0037, 0.65, 80.0];

/// A folder for one test's figures, removed on drop unless `DETUNE_PLOTS_DIR` is set.
struct OutDir {
    path: PathBuf,
    keep: bool,
}

impl OutDir {
    fn new(test: &str) -> Self {
        match std::env::var_os("DETUNE_PLOTS_DIR") {
            Some(dir) => OutDir {
                path: PathBuf::from(dir).join(test),
                keep: true,
            },
            None => OutDir {
                path: std::env::temp_dir()
                    .join(format!("detune-plots-{}-{test}", std::process::id())),
                keep: false,
            },
        }
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

fn run(spec: &ScenarioSpec, gains: &[f64; 6]) -> Trajectory {
    let sc = Scenario::resolve(spec.clone(), None, None).expect("scenario resolves");
    let p = SimParams::<f64>::new(&sc).expect("simulation parameters");
    let mut traj = Trajectory::default();
    simulate(&p, gains, &mut traj);
    traj
}

fn short_circle() -> ScenarioSpec {
    let mut spec = ScenarioSpec::builtin("paper-circle").expect("built-in scenario");
    // Long enough to show the approach and the settled tracking, short enough for a test.
    spec.simulation.duration_s = 600.0;
    spec
}

/// A DE-like history: J falls over three decades, the mean above the best.
fn fitness_history() -> Vec<FitnessPoint> {
    (0..40u32)
        .map(|g| {
            let best = 0.05 + 40.0 * (-f64::from(g) / 5.0).exp();
            FitnessPoint {
                generation: g as usize,
                best_j: best,
                mean_j: best * (3.0 + 20.0 * (-f64::from(g) / 8.0).exp()),
            }
        })
        .collect()
}

/// Best gains per generation, converging from the baseline towards `TUNED`.
fn gain_history(baseline: &[f64; 6]) -> Vec<GainPoint> {
    (0..40u32)
        .map(|g| {
            let w = 1.0 - (-f64::from(g) / 6.0).exp();
            let wobble = 1.0 + 0.15 * (f64::from(g) * 1.3).sin() * (1.0 - w);
            GainPoint {
                x: f64::from(g),
                gains: Gains(std::array::from_fn(|k| {
                    (baseline[k] + w * (TUNED[k] - baseline[k])) * wobble
                })),
            }
        })
        .collect()
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.len() > 33, "{}: too short for a PNG", path.display());
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{}: no PNG signature",
        path.display()
    );
    assert_eq!(
        &bytes[12..16],
        b"IHDR",
        "{}: first chunk is not IHDR",
        path.display()
    );
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

/// Size of a plain white PNG of the report size, from the same encoder: a figure with axes,
/// text and curves compresses to several times this.
fn blank_png_len(dir: &Path) -> u64 {
    use plotters::prelude::*;
    std::fs::create_dir_all(dir).expect("output folder");
    let path = dir.join("blank.png");
    {
        let root = BitMapBackend::new(&path, (1200, 800)).into_drawing_area();
        root.fill(&WHITE).expect("fill");
        root.present().expect("save blank png");
    }
    std::fs::metadata(&path).expect("blank png").len()
}

/// Checks `<dir>/<name>.png` and `.svg`; returns the SVG text.
fn check_figure(dir: &Path, name: &str, blank: u64) -> String {
    let png = dir.join(format!("{name}.png"));
    assert_eq!(png_size(&png), (1200, 800), "{name}.png size");
    let len = std::fs::metadata(&png).expect("png").len();
    assert!(
        len > 3 * blank,
        "{name}.png looks blank: {len} bytes vs {blank} for a white image"
    );
    let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).expect("svg");
    assert!(svg.starts_with("<svg"), "{name}.svg is not an SVG");
    assert!(
        svg.trim_end().ends_with("</svg>"),
        "{name}.svg is truncated"
    );
    svg
}

fn polylines(svg: &str) -> usize {
    svg.matches("<polyline").count()
}

#[test]
fn every_figure_is_a_nonblank_png_and_svg() {
    let out = OutDir::new("paper-circle");
    let dir = &out.path;
    let spec = short_circle();
    let baseline_gains = spec.controller.baseline_gains;
    let baseline = run(&spec, &baseline_gains);
    let tuned = run(&spec, &TUNED);
    assert!(baseline.rows.len() > 1000 && tuned.rows.len() > 1000);
    let series = [
        Series {
            label: "ISMC (baseline)",
            traj: &baseline,
        },
        Series {
            label: "DE-ISMC",
            traj: &tuned,
        },
    ];

    plot::write_run_figures(
        dir,
        &spec.name,
        &spec.path,
        &series,
        spec.steering.max_angle_deg,
    )
    .expect("run figures");
    let history = fitness_history();
    plot::write_fitness(
        dir,
        &spec.name,
        &[FitnessSeries {
            label: "",
            points: &history,
        }],
    )
    .expect("fitness figure");
    let gains = gain_history(&baseline_gains);
    plot::write_gains(
        dir,
        &spec.name,
        GainAxis::Generation,
        &[GainSeries {
            label: "best individual",
            points: &gains,
        }],
    )
    .expect("gains figure");

    let blank = blank_png_len(dir);
    for name in [plot::TRAJECTORY, plot::ERRORS, plot::RUDDER] {
        let svg = check_figure(dir, name, blank);
        assert!(
            svg.contains("ISMC (baseline)") && svg.contains("DE-ISMC"),
            "{name}: legend"
        );
        assert!(
            svg.contains("paper-circle"),
            "{name}: the title names the scenario"
        );
    }
    let svg = check_figure(dir, plot::FITNESS, blank);
    assert!(svg.contains("best J") && svg.contains("mean J"));
    let svg = check_figure(dir, plot::GAINS, blank);
    for unit in [
        "k₀ [1/m]",
        "k₁ [m/s]",
        "k₂ [rad/s]",
        "k₃ [1/s]",
        "k₄ [1/s²]",
        "k₅ [s]",
    ] {
        assert!(svg.contains(unit), "gains figure lacks the axis `{unit}`");
    }
    // The solid baseline is one polyline per panel; the dashed tuned run many short ones.
    let errors = std::fs::read_to_string(dir.join("errors.svg")).expect("svg");
    assert!(polylines(&errors) > 20, "errors.svg has too few curves");
}

#[test]
fn online_gains_line_and_polyline_paths_are_drawn() {
    let out = OutDir::new("paths");
    let dir = &out.path;
    let blank = blank_png_len(dir);

    let mut spec = short_circle();
    spec.simulation.duration_s = 400.0;
    spec.path = PathSpec::Line {
        point_m: [0.0, 200.0],
        heading_deg: 30.0,
    };
    let line = run(&spec, &spec.controller.baseline_gains);
    let series = [Series {
        label: "ISMC",
        traj: &line,
    }];
    plot::write_trajectory(&dir.join("line"), "line", &spec.path, &series).expect("line path");
    check_figure(&dir.join("line"), plot::TRAJECTORY, blank);

    // A polyline switching at its waypoints, then 250 m ahead of them: where the next leg takes
    // over is marked and named only when it is ahead.
    let polyline = |switch_ahead_m| PathSpec::Polyline {
        waypoints_m: vec![[0.0, 0.0], [1500.0, 300.0], [2500.0, 1500.0]],
        switch_ahead_m,
    };
    let mut polylines = Vec::new();
    for (name, ahead, switches) in [
        ("polyline", 0.0, None),
        ("ahead", 250.0, Some("Leg switches (250 m ahead)")),
    ] {
        spec.path = polyline(ahead);
        let traj = run(&spec, &spec.controller.baseline_gains);
        let series = [Series {
            label: "ISMC",
            traj: &traj,
        }];
        plot::write_trajectory(&dir.join(name), name, &spec.path, &series).expect(name);
        let svg = check_figure(&dir.join(name), plot::TRAJECTORY, blank);
        assert!(svg.contains("Waypoints"));
        match switches {
            Some(label) => assert!(svg.contains(label), "{name}: {svg}"),
            None => assert!(
                !svg.contains("Leg switches"),
                "{name}: no switches ahead to mark"
            ),
        }
        polylines.push(traj);
    }
    let poly = polylines.swap_remove(0);

    let online = GainPoint::from_trajectory(&poly);
    plot::write_gains(
        dir,
        "polyline",
        GainAxis::Time,
        &[GainSeries {
            label: "fixed gains",
            points: &online,
        }],
    )
    .expect("constant gains vs time");
    let svg = check_figure(dir, plot::GAINS, blank);
    assert!(svg.contains("Time t [s]"));
}

fn runtime_message(r: detune::Result<()>) -> String {
    match r {
        Err(Error::Runtime(m)) => m,
        other => panic!("expected a runtime error, got {other:?}"),
    }
}

#[test]
fn empty_and_nan_data_give_an_error_or_a_plot_never_a_panic() {
    let out = OutDir::new("bad-data");
    let dir = &out.path;
    let circle = PathSpec::Circle {
        center_m: [0.0, 0.0],
        radius_m: 100.0,
        direction: TurnDirection::Clockwise,
    };

    // No series at all, and series with nothing finite: clear errors naming the figure.
    let msg = runtime_message(plot::write_run_figures(dir, "s", &circle, &[], 35.0));
    assert!(
        msg.contains("trajectory") && msg.contains("no series"),
        "{msg}"
    );
    let empty = Trajectory::default();
    let nan_row = TrajectoryRow {
        t: f64::NAN,
        x: f64::NAN,
        y: f64::NAN,
        psi_deg: f64::NAN,
        u: f64::NAN,
        v: f64::NAN,
        r_degs: f64::NAN,
        delta_deg: f64::NAN,
        y_e: f64::NAN,
        phi_e_deg: f64::NAN,
        sigma: [f64::NAN; 4],
        chatter_deg: f64::NAN,
        gains: Gains([f64::NAN; 6]),
    };
    let all_nan = Trajectory {
        rows: vec![nan_row; 50],
    };
    let useless = [
        Series {
            label: "empty",
            traj: &empty,
        },
        Series {
            label: "nan",
            traj: &all_nan,
        },
    ];
    for r in [
        plot::write_trajectory(dir, "s", &circle, &useless),
        plot::write_errors(dir, "s", &useless),
        plot::write_rudder(dir, "s", &useless, 35.0),
    ] {
        let msg = runtime_message(r);
        assert!(msg.contains("nothing to draw"), "{msg}");
    }
    let nan_gains = GainPoint::from_trajectory(&all_nan);
    let msg = runtime_message(plot::write_gains(
        dir,
        "s",
        GainAxis::Time,
        &[GainSeries {
            label: "nan",
            points: &nan_gains,
        }],
    ));
    assert!(msg.contains("gains"), "{msg}");
    assert!(runtime_message(plot::write_fitness(dir, "s", &[])).contains("fitness"));

    // A run with gaps and infinities beside an empty one: drawn, the empty one flagged.
    let gappy = Trajectory {
        rows: (0..400)
            .map(|i| {
                let t = f64::from(i);
                let bad = i % 37 == 5;
                let v = |x: f64| if bad { f64::NAN } else { x };
                TrajectoryRow {
                    t,
                    x: v(100.0 * (t / 60.0).cos()),
                    y: v(100.0 * (t / 60.0).sin()),
                    delta_deg: if i == 200 {
                        f64::INFINITY
                    } else {
                        10.0 * (t / 9.0).sin()
                    },
                    y_e: v(5.0 * (-t / 80.0).exp()),
                    phi_e_deg: f64::NAN,
                    gains: Gains([v(0.001), 5.0, 0.003, 0.001, 0.2, v(t)]),
                    ..nan_row
                }
            })
            .collect(),
    };
    let mixed = [
        Series {
            label: "gappy",
            traj: &gappy,
        },
        Series {
            label: "empty",
            traj: &empty,
        },
    ];
    plot::write_run_figures(dir, "gaps", &circle, &mixed, 35.0).expect("gappy run figures");
    let svg = std::fs::read_to_string(dir.join("errors.svg")).expect("svg");
    assert!(svg.contains("empty (no data)"));
    let gains = GainPoint::from_trajectory(&gappy);
    plot::write_gains(
        dir,
        "gaps",
        GainAxis::Time,
        &[GainSeries {
            label: "gappy",
            points: &gains,
        }],
    )
    .expect("gappy gains");

    // Fitness with a zero best J (no log axis possible), NaN means and a single generation.
    let zero = [
        FitnessPoint {
            generation: 0,
            best_j: 3.0,
            mean_j: f64::NAN,
        },
        FitnessPoint {
            generation: 1,
            best_j: 0.0,
            mean_j: f64::INFINITY,
        },
    ];
    let single = [FitnessPoint {
        generation: 7,
        best_j: 2.0,
        mean_j: 2.5,
    }];
    plot::write_fitness(
        dir,
        "s",
        &[
            FitnessSeries {
                label: "a",
                points: &zero,
            },
            FitnessSeries {
                label: "b",
                points: &single,
            },
        ],
    )
    .expect("fitness with a zero and a single generation");

    // Bad δ_max, an invalid path and an output "folder" that is a file.
    let ok = [Series {
        label: "gappy",
        traj: &gappy,
    }];
    for bad in [f64::NAN, 0.0, -35.0, 500.0] {
        assert!(runtime_message(plot::write_rudder(dir, "s", &ok, bad)).contains("max_rudder_deg"));
    }
    let bad_circle = PathSpec::Circle {
        center_m: [0.0, 0.0],
        radius_m: f64::NAN,
        direction: TurnDirection::Clockwise,
    };
    assert!(plot::write_trajectory(dir, "s", &bad_circle, &ok).is_err());
    let file = dir.join("not-a-folder");
    std::fs::write(&file, "x").expect("write a file");
    match plot::write_errors(&file, "s", &ok) {
        Err(Error::Io { path, .. }) => assert_eq!(path, file),
        other => panic!("expected an I/O error, got {other:?}"),
    }
}

#[test]
fn the_paired_figure_draws_every_run_and_leaves_out_what_is_not_finite() {
    let out = OutDir::new("paired");
    let dir = &out.path;
    let blank = blank_png_len(dir);
    let departure = [230.0, 310.0, 819.0, 205.0, 260.0];
    let oracle = [228.0, 305.0, 300.0, 861.0, f64::NAN];
    let adaptive = [226.0, 300.0, 254.0, 222.0, 270.0];
    let pair = |versus, versus_j| PairedRuns {
        versus,
        versus_j,
        subject_j: &adaptive,
        mean: -24.2,
        ci95: [-44.0, -10.7],
        wins: 4,
    };
    let pairs = [pair("departure-tuned", &departure), pair("oracle", &oracle)];
    let about = PairedAbout {
        stem: plot::VOYAGES,
        scenario: "voyages",
        subject: "adaptive",
        others: "fixed",
        runs: "voyages",
    };
    plot::write_paired(dir, &about, &pairs).expect("voyages figure");
    let svg = check_figure(dir, plot::VOYAGES, blank);
    assert!(
        svg.contains(
            "vs departure-tuned: mean -24.2, 95 % CI [-44.0, -10.7], adaptive lower on 4 of 5"
        ),
        "{svg}"
    );
    assert!(
        svg.contains("Adaptive against fixed gains over 5 voyages"),
        "{svg}"
    );
    assert!(svg.contains("J adaptive − J fixed"), "{svg}");
    // The oracle's NaN voyage is neither drawn nor counted.
    assert!(svg.contains("adaptive lower on 4 of 4"), "{svg}");
    // Two circles (fill, rim) per dot: nine voyages drawn, and the two legend dots.
    assert_eq!(svg.matches("<circle").count(), 2 * (9 + 2), "{svg}");

    let none: [f64; 2] = [f64::NAN, f64::INFINITY];
    let empty = [PairedRuns {
        versus: "departure-tuned",
        versus_j: &none,
        subject_j: &none,
        mean: f64::NAN,
        ci95: [f64::NAN; 2],
        wins: 0,
    }];
    let robust = PairedAbout {
        stem: plot::ROBUST,
        ..about
    };
    let msg = runtime_message(plot::write_paired(dir, &robust, &empty));
    assert!(
        msg.contains("robust") && msg.contains("nothing to draw"),
        "{msg}"
    );
    let msg = runtime_message(plot::write_paired(dir, &robust, &[]));
    assert!(msg.contains("robust") && msg.contains("no series"), "{msg}");
}

/// The polylines of one colour in an SVG (`#RRGGBB`), each as its points in pixels.
fn series_polylines(svg: &str, colour: &str) -> Vec<Vec<(f64, f64)>> {
    svg.split("<polyline")
        .skip(1)
        .filter(|p| p.contains(&format!("stroke=\"{colour}\"")))
        .filter_map(|p| {
            let points = p.split("points=\"").nth(1)?.split('"').next()?;
            Some(
                points
                    .split_whitespace()
                    .filter_map(|xy| {
                        let (x, y) = xy.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect(),
            )
        })
        .collect()
}

fn x_extent(lines: &[Vec<(f64, f64)>]) -> (f64, f64) {
    lines
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.0), hi.max(p.0))
        })
}

/// The figures the commands write carry their data: `simulate`'s trajectory, errors and rudder
/// figures hold the run as one solid curve of exactly one point per recorded step; `tune`'s
/// hold the baseline the same way and the tuned run as a dashed curve over the same time span,
/// its convergence figure one point per generation and its gains figure six such curves.
/// (Colours: the palette's first two, Okabe–Ito blue and vermilion.)
#[test]
fn command_figures_carry_their_data_series() {
    const FIRST: &str = "#0072B2";
    const SECOND: &str = "#D55E00";
    let dir = crate::common::temp_dir("command-figures");
    let sim = dir.join("simulate");
    let out = crate::common::detune(&[
        "simulate",
        "--duration",
        "60",
        "--out",
        sim.to_str().unwrap(),
    ]);
    crate::common::assert_exit(&out, 0);
    let rows = std::fs::read_to_string(sim.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(rows, 601);
    for (figure, curves) in [("trajectory", 1), ("errors", 2), ("rudder", 1)] {
        let svg = std::fs::read_to_string(sim.join(format!("{figure}.svg"))).unwrap();
        let full: Vec<_> = series_polylines(&svg, FIRST)
            .into_iter()
            .filter(|l| l.len() == rows)
            .collect();
        assert_eq!(
            full.len(),
            curves,
            "simulate {figure}.svg: curves of {rows} points"
        );
    }

    let run = dir.join("tune");
    let generations = 3;
    let out = crate::common::detune(&[
        "tune",
        "--duration",
        "30",
        "--pop",
        "6",
        "--generations",
        "3",
        "--backend",
        "cpu",
        "--out",
        run.to_str().unwrap(),
    ]);
    crate::common::assert_exit(&out, 0);
    let rows = std::fs::read_to_string(run.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    for (figure, curves) in [("errors", 2), ("rudder", 1)] {
        let svg = std::fs::read_to_string(run.join(format!("{figure}.svg"))).unwrap();
        let baseline: Vec<_> = series_polylines(&svg, FIRST)
            .into_iter()
            .filter(|l| l.len() == rows)
            .collect();
        assert_eq!(
            baseline.len(),
            curves,
            "tune {figure}.svg: baseline curves of {rows} points"
        );
        let tuned = series_polylines(&svg, SECOND);
        let (lo, hi) = x_extent(&baseline);
        let (tlo, thi) = x_extent(&tuned);
        assert!(
            (tlo - lo).abs() <= 12.0 && (thi - hi).abs() <= 12.0,
            "tune {figure}.svg: the tuned curve spans x {tlo}..{thi}, the baseline {lo}..{hi}"
        );
    }
    let svg = std::fs::read_to_string(run.join("trajectory.svg")).unwrap();
    assert_eq!(
        series_polylines(&svg, FIRST)
            .iter()
            .filter(|l| l.len() == rows)
            .count(),
        1,
        "tune trajectory.svg: the baseline's {rows} points"
    );
    assert!(
        !series_polylines(&svg, SECOND).is_empty(),
        "tune trajectory.svg: the tuned run"
    );
    let fitness = std::fs::read_to_string(run.join("fitness.svg")).unwrap();
    assert!(
        series_polylines(&fitness, FIRST)
            .iter()
            .any(|l| l.len() == generations + 1),
        "fitness.svg: one point per generation (0..={generations})"
    );
    let gains = std::fs::read_to_string(run.join("gains.svg")).unwrap();
    assert_eq!(
        series_polylines(&gains, FIRST)
            .iter()
            .filter(|l| l.len() == generations + 1)
            .count(),
        6,
        "gains.svg: k0..k5, one point per generation"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

//! `detune adapt`: online re-tuning along a voyage, against fixed baseline and offline gains.

use serde::Serialize;

use super::{ensure_dir, print_stdout};
use crate::app::cli::{AdaptArgs, BackendChoice};
use crate::app::config::{parse_gains_flag, scenario_or};
use crate::de::{Bounds, DeSettings, NoObserver, Optimizer};
use crate::eval::gpu::GpuHorizonEvaluator;
use crate::eval::HorizonEvaluator;
use crate::eval::{Counted, CpuEvaluator, Horizon};
use crate::experiment::adapt::{adapt_on, after_change, AdaptSettings, RetuneRecord};
use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};
use crate::report::plot::{write_gains, GainAxis, GainPoint, GainSeries, Series};
use crate::report::summary::write_atomic;
use crate::scenario::Scenario;
use crate::sim::voyage::Voyage;
use crate::sim::Trajectory;

/// One controller's showing on the voyage.
#[derive(Debug, Serialize)]
struct Showing {
    label: &'static str,
    #[serde(flatten)]
    cost: CostSummary,
    settling_after_change_s: Option<f64>,
    rms_ye_after_change_m: Option<f64>,
}

#[derive(Debug, Serialize)]
struct AdaptSummary<'a> {
    scenario: &'a str,
    /// The evaluator of the horizons (`cpu-f64 horizon (2 threads)`, `gpu horizon (...)`).
    backend: &'a str,
    first_change_s: Option<f64>,
    settings: &'a AdaptSettings,
    offline_gains: [f64; 6],
    baseline_gains: [f64; 6],
    runs: Vec<Showing>,
    retunes: &'a [RetuneRecord],
    mean_real_time_factor: f64,
    min_real_time_factor: f64,
}

/// The evaluator of the horizons for a `--backend` choice. `auto` takes a GPU only when it is
/// not CPU-emulated (lavapipe runs on the cores the CPU backend uses) and says so on stderr
/// when it falls back.
fn make_horizon(choice: BackendChoice, sc: &Scenario, threads: usize) -> Result<Box<dyn Horizon>> {
    match choice {
        BackendChoice::Cpu => Ok(Box::new(HorizonEvaluator::<f64>::for_scenario(
            sc, threads,
        )?)),
        BackendChoice::CpuF32 => Ok(Box::new(HorizonEvaluator::<f32>::for_scenario(
            sc, threads,
        )?)),
        BackendChoice::Gpu => Ok(Box::new(GpuHorizonEvaluator::new(sc)?)),
        BackendChoice::Auto => super::auto_backend(
            || Ok(Box::new(GpuHorizonEvaluator::new(sc)?) as Box<dyn Horizon>),
            || make_horizon(BackendChoice::Cpu, sc, threads),
        ),
    }
}

/// Runs `detune adapt`.
pub fn adapt_command(args: &AdaptArgs) -> Result<()> {
    let sc = scenario_or(&args.scenario, "paper-circle-changing")?;
    let mut settings = AdaptSettings::default();
    if let Some(v) = args.retune_every {
        settings.retune_every_s = v;
    }
    if let Some(v) = args.horizon {
        settings.horizon_s = v;
    }
    if let Some(v) = args.pop {
        settings.de.pop = v;
    }
    if let Some(v) = args.generations {
        settings.de.generations = v;
    }
    if let Some(v) = args.seed {
        settings.de.seed = v;
    }
    if let Some(v) = args.model_mismatch {
        settings.model_mismatch = v;
    }
    if let Some(t) = args.threads {
        if t == 0 || t > 1024 {
            return Err(Error::field("--threads", t, "1 to 1024"));
        }
        settings.threads = t;
    }
    settings.validate(&sc)?;
    let offline_given = args
        .offline_gains
        .as_deref()
        .map(|t| parse_gains_flag("--offline-gains", t))
        .transpose()?;
    let mut offline_de = DeSettings {
        seed: settings.de.seed,
        ..DeSettings::default()
    };
    if let Some(g) = args.offline_generations {
        offline_de.generations = g;
    }
    offline_de.validate()?;
    // Before the run folder and the offline tune, so a missing GPU is reported at once.
    let mut horizon = make_horizon(args.backend, &sc, settings.threads)?;

    let dir = args.out.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        std::path::PathBuf::from("runs").join(format!(
            "adapt-{}-seed{}-{secs}",
            sc.spec.name, settings.de.seed
        ))
    });
    ensure_dir(&dir)?;

    let voyage = Voyage::<f64>::new(&sc)?;
    let baseline = sc.spec.controller.baseline_gains;
    let offline = match offline_given {
        Some(g) => g,
        None => {
            eprintln!(
                "adapt: offline tune on the whole voyage (NP {} x G {})",
                offline_de.pop, offline_de.generations
            );
            let mut cpu = CpuEvaluator::<f64>::new(&sc, settings.threads)?;
            let mut counted = Counted::new(&mut cpu);
            let mut opt = Optimizer::new(
                offline_de,
                Bounds::ismc(&sc.spec.controller)?,
                Some(&baseline),
            )?;
            let r = opt.run(&mut counted, &mut NoObserver, None)?;
            std::array::from_fn(|i| r.best_genome[i])
        }
    };
    eprintln!(
        "adapt: re-tune every {} s over {} s, NP {} x G {}, model mismatch {}, horizons on {}",
        settings.retune_every_s,
        settings.horizon_s,
        settings.de.pop,
        settings.de.generations,
        settings.model_mismatch,
        horizon.describe()
    );
    let result = adapt_on(&sc, &settings, &mut *horizon, |r| {
        eprintln!(
            "  t {:7.1} s: horizon J {:10.4}{} in {:.2} s (real-time factor {:.0}) gains {}",
            r.t_s,
            r.horizon_j,
            if r.horizon_feasible {
                ""
            } else {
                " (infeasible)"
            },
            r.wall_s,
            r.real_time_factor,
            r.gains
                .iter()
                .map(|k| format!("{k:.3e}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    })?;

    let mut base_traj = Trajectory::default();
    let base = voyage.simulate(&baseline, &mut base_traj);
    let mut off_traj = Trajectory::default();
    let off = voyage.simulate(&offline, &mut off_traj);
    let change = sc.spec.changes.first().map(|c| c.at_s);
    let threshold = sc.spec.cost.settle_threshold_m;
    let showing = |label, cost: CostSummary, traj: &Trajectory| {
        let (settle, rms) = change.map_or((None, None), |c| after_change(traj, c, threshold));
        Showing {
            label,
            cost,
            settling_after_change_s: settle,
            rms_ye_after_change_m: rms,
        }
    };
    let runs = vec![
        showing("fixed baseline", base, &base_traj),
        showing("fixed offline-tuned", off, &off_traj),
        showing(
            "adaptive (receding horizon)",
            result.summary,
            &result.trajectory,
        ),
    ];
    let rtf: Vec<f64> = result.retunes.iter().map(|r| r.real_time_factor).collect();
    let summary = AdaptSummary {
        scenario: &sc.spec.name,
        backend: &result.backend,
        first_change_s: change,
        settings: &settings,
        offline_gains: offline,
        baseline_gains: baseline,
        runs,
        retunes: &result.retunes,
        mean_real_time_factor: rtf.iter().sum::<f64>() / rtf.len().max(1) as f64,
        min_real_time_factor: rtf.iter().copied().fold(f64::INFINITY, f64::min),
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| Error::Runtime(e.to_string()))?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    let mut gains_csv =
        String::from("t_s,k0,k1,k2,k3,k4,k5,horizon_J,horizon_feasible,wall_s,real_time_factor\n");
    for r in &result.retunes {
        let g = r.gains;
        gains_csv.push_str(&format!(
            "{:.2},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.9e},{},{:.4},{:.2}\n",
            r.t_s,
            g[0],
            g[1],
            g[2],
            g[3],
            g[4],
            g[5],
            r.horizon_j,
            r.horizon_feasible,
            r.wall_s,
            r.real_time_factor
        ));
    }
    write_atomic(&dir.join("gains.csv"), gains_csv.as_bytes())?;
    for (t, name) in [
        (&result.trajectory, "trajectory.csv"),
        (&base_traj, "baseline_trajectory.csv"),
        (&off_traj, "offline_trajectory.csv"),
    ] {
        let mut buf = Vec::new();
        t.write_csv(&mut buf)
            .map_err(|e| Error::io(&dir.join(name), e))?;
        write_atomic(&dir.join(name), &buf)?;
    }
    if !args.no_plots {
        super::figures::write_runs(
            &dir,
            &sc,
            &[
                Series {
                    label: "fixed baseline",
                    traj: &base_traj,
                },
                Series {
                    label: "fixed offline-tuned",
                    traj: &off_traj,
                },
                Series {
                    label: "adaptive",
                    traj: &result.trajectory,
                },
            ],
        )?;
        let end = sc.steps() as f64 * sc.spec.simulation.dt_s;
        // The gains hold from one re-tune to the next: draw them as steps.
        let adaptive: Vec<GainPoint> = result
            .retunes
            .iter()
            .enumerate()
            .flat_map(|(i, r)| {
                let until = result.retunes.get(i + 1).map_or(end, |next| next.t_s);
                [
                    GainPoint {
                        x: r.t_s,
                        gains: r.gains,
                    },
                    GainPoint {
                        x: until,
                        gains: r.gains,
                    },
                ]
            })
            .collect();
        let constant = |g: [f64; 6]| {
            vec![
                GainPoint { x: 0.0, gains: g },
                GainPoint { x: end, gains: g },
            ]
        };
        let (off_pts, base_pts) = (constant(offline), constant(baseline));
        write_gains(
            &dir,
            &sc.spec.name,
            GainAxis::Time,
            &[
                GainSeries {
                    label: "adaptive (at each re-tune)",
                    points: &adaptive,
                },
                GainSeries {
                    label: "offline-tuned",
                    points: &off_pts,
                },
                GainSeries {
                    label: "baseline",
                    points: &base_pts,
                },
            ],
        )?;
    }
    if args.json {
        return print_stdout(&(json + "\n"));
    }
    let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
    let mut text = format!(
        "{} ({} s, dt {} s; sea change at {})\n{:<32}",
        sc.spec.name,
        end_s(&sc),
        sc.spec.simulation.dt_s,
        change.map_or("none".into(), |c| format!("{c} s")),
        ""
    );
    for r in &summary.runs {
        text.push_str(&format!(" {:>22}", r.label));
    }
    text.push('\n');
    type Cell = Box<dyn Fn(&Showing) -> String>;
    let rows: [(&str, Cell); 9] = [
        ("J", Box::new(|r: &Showing| format!("{:.4}", r.cost.j))),
        (
            "feasible",
            Box::new(|r: &Showing| r.cost.feasible.to_string()),
        ),
        (
            "RMS |y_e| last third [m]",
            Box::new(move |r: &Showing| opt(r.cost.rms_ye_last_third_m)),
        ),
        (
            "max |y_e| last third [m]",
            Box::new(move |r: &Showing| opt(r.cost.max_ye_last_third_m)),
        ),
        (
            "settling after change [s]",
            Box::new(move |r: &Showing| opt(r.settling_after_change_s)),
        ),
        (
            "RMS |y_e| after change [m]",
            Box::new(move |r: &Showing| opt(r.rms_ye_after_change_m)),
        ),
        (
            "max |rudder| [deg]",
            Box::new(|r: &Showing| format!("{:.2}", r.cost.max_rudder_deg)),
        ),
        (
            "rudder reversals [1/min]",
            Box::new(|r: &Showing| format!("{:.2}", r.cost.reversals_per_min)),
        ),
        (
            "chattering sum M [deg]",
            Box::new(|r: &Showing| format!("{:.3}", r.cost.chatter_total_deg)),
        ),
    ];
    for (name, f) in rows.iter() {
        text.push_str(&format!("{name:<32}"));
        for r in &summary.runs {
            text.push_str(&format!(" {:>22}", f(r)));
        }
        text.push('\n');
    }
    text.push_str(&format!(
        "{} re-tunes, real-time factor mean {:.0}, worst {:.0} (horizons on {})\nrun folder: {}\n",
        result.retunes.len(),
        summary.mean_real_time_factor,
        summary.min_real_time_factor,
        result.backend,
        dir.display()
    ));
    print_stdout(&text)
}

fn end_s(sc: &crate::scenario::Scenario) -> f64 {
    sc.steps() as f64 * sc.spec.simulation.dt_s
}

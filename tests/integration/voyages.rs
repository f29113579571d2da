//! `adapt --voyages`: voyages drawn from their seed, run as one parallel loop with the same
//! results as one by one, and the CLI's refusals.

use std::ops::ControlFlow;
use std::sync::Mutex;

use detune::de::DeSettings;
use detune::eval::Backend;
use detune::experiment::adapt::{compare_adaptive, AdaptSettings, FixedGains, Watch};
use detune::experiment::voyages::{run_voyages, summarise, Fleet, Sailed, VoyageOutcome};
use detune::scenario::ensemble::EnsembleSpec;
use detune::scenario::voyages::VoyagesSpec;

use crate::common::{assert_refused_naming, builtin, detune};

fn spec(count: usize, seed: u64) -> VoyagesSpec {
    VoyagesSpec {
        count,
        seed,
        ..VoyagesSpec::default()
    }
}

/// The same seed draws the same voyages, another seed others; the first voyages do not depend
/// on how many are drawn; every change falls inside the run, after the previous one, and
/// moves the sea by the table's ranges.
#[test]
fn voyages_reproduce_from_their_seed() {
    let base = builtin("paper-circle", Some(1500.0));
    let departure = EnsembleSpec::default();
    let a = spec(8, 3).draw(&base, &departure).unwrap();
    assert_eq!(a, spec(8, 3).draw(&base, &departure).unwrap());
    assert_ne!(a, spec(8, 4).draw(&base, &departure).unwrap());
    assert_eq!(spec(3, 3).draw(&base, &departure).unwrap()[..], a[..3]);
    let d = VoyagesSpec::default();
    for v in &a {
        let n = v.spec.changes.len();
        assert!((d.changes[0]..=d.changes[1]).contains(&n), "{n} changes");
        let mut previous = 0.0;
        let mut sea = v.spec.disturbances();
        for c in &v.spec.changes {
            assert!(c.at_s > previous && c.at_s >= 300.0 - 0.1 && c.at_s <= 1200.0 + 0.1);
            previous = c.at_s;
            let wind = c.wind.as_ref().unwrap();
            let factor = wind.speed_ms / sea.wind.speed_ms;
            assert!((0.6 - 1e-9..=1.6 + 1e-9).contains(&factor), "{factor}");
            let veer = (wind.from_deg - sea.wind.from_deg + 540.0).rem_euclid(360.0) - 180.0;
            assert!(veer.abs() <= 90.0 + 1e-9, "{veer}");
            sea.wind = wind.clone();
        }
    }
    assert!(a.iter().any(|v| v.spec.changes.len() == 2));
}

/// The short re-tuning of the library's voyage tests: a re-tune every 100 s of NP 6 × 2
/// generations over 60 s, on `threads` threads, and fixed tunes of NP 8 × 2 generations.
pub(crate) fn short_retuning(threads: usize) -> (AdaptSettings, DeSettings) {
    let mut settings = AdaptSettings {
        retune_every_s: 100.0,
        horizon_s: 60.0,
        threads,
        ..AdaptSettings::default()
    };
    settings.de.pop = 6;
    settings.de.generations = 2;
    let offline = DeSettings {
        pop: 8,
        generations: 2,
        ..DeSettings::default()
    };
    (settings, offline)
}

/// Three short voyages (seed 9) around a 200 s circle with [`short_retuning`] on `threads`
/// threads, drawn, with their CPU f64 horizons: what the library's voyage tests sail.
struct ThreeVoyages {
    base: detune::scenario::Scenario,
    voyages: VoyagesSpec,
    departure: EnsembleSpec,
    settings: AdaptSettings,
    offline: DeSettings,
    drawn: Vec<detune::scenario::Scenario>,
    horizons: detune::eval::VoyageHorizons,
}

impl ThreeVoyages {
    fn new(threads: usize) -> ThreeVoyages {
        let base = builtin("paper-circle", Some(200.0));
        let voyages = spec(3, 9);
        let departure = EnsembleSpec::default();
        let (settings, offline) = short_retuning(threads);
        let drawn = voyages.draw(&base, &departure).unwrap();
        let horizons = Backend::CpuF64.voyages(&drawn, settings.de.pop).unwrap();
        ThreeVoyages {
            base,
            voyages,
            departure,
            settings,
            offline,
            drawn,
            horizons,
        }
    }

    /// `run_voyages` over them with `settings`, `on_outcome` hearing each voyage.
    fn run(
        &self,
        settings: &AdaptSettings,
        on_outcome: &(dyn Fn(&VoyageOutcome) -> ControlFlow<()> + Sync),
    ) -> detune::experiment::voyages::VoyagesReport {
        run_voyages(
            &self.base,
            &self.voyages,
            &self.departure,
            settings,
            &self.offline,
            &self.horizons,
            &[],
            on_outcome,
        )
        .unwrap()
    }
}

/// The voyages of one parallel loop equal the same voyages run one by one, bit for bit, and
/// the thread count changes nothing.
#[test]
fn a_batch_of_voyages_equals_the_voyages_one_by_one() {
    let three = ThreeVoyages::new(2);
    let ThreeVoyages {
        settings,
        offline,
        drawn,
        ..
    } = &three;
    assert!(!three.horizons.batched());
    let run = |threads| {
        let s = AdaptSettings {
            threads,
            ..settings.clone()
        };
        three.run(&s, &|_| ControlFlow::Continue(()))
    };
    let batch = run(2);
    assert_eq!(batch.record.outcomes.len(), 3);
    for (i, (outcome, voyage)) in batch.record.outcomes.iter().zip(drawn).enumerate() {
        let mut own = settings.clone();
        own.de.seed += i as u64;
        own.threads = 1;
        let de = DeSettings {
            seed: own.de.seed,
            ..offline.clone()
        };
        let mut horizon = Backend::CpuF64.horizon(voyage, 1).unwrap();
        let alone = compare_adaptive(
            voyage,
            &own,
            &mut *horizon,
            FixedGains::default(),
            &de,
            Watch::QUIET,
            |_| ControlFlow::Continue(()),
        )
        .unwrap();
        assert_eq!(outcome.departure_gains, alone.departure_gains, "voyage {i}");
        assert_eq!(outcome.oracle_gains, alone.oracle_gains, "voyage {i}");
        for (a, b) in outcome.runs.iter().zip(&alone.runs) {
            assert_eq!(a.cost, b.cost, "voyage {i}: {}", a.label);
        }
    }
    let one_thread = run(1);
    let costs = |r: &detune::experiment::voyages::VoyagesReport| -> Vec<_> {
        r.record
            .outcomes
            .iter()
            .flat_map(|o| o.runs.iter().map(|s| s.cost))
            .collect()
    };
    assert_eq!(costs(&batch), costs(&one_thread));
    // The paired statistics come from those costs: adaptive less departure, voyage by voyage.
    let d: Vec<f64> = batch
        .record
        .outcomes
        .iter()
        .map(|o| o.runs[3].cost.j - o.runs[1].cost.j)
        .collect();
    let p = &batch.paired[0];
    assert!((p.mean - d.iter().sum::<f64>() / 3.0).abs() < 1e-12);
    assert!(p.ci95[0] <= p.mean && p.mean <= p.ci95[1]);
    assert_eq!(p.wins + p.losses, d.iter().filter(|x| **x != 0.0).count());
}

/// Bad voyage settings are refused naming the flag or field and its range.
#[test]
fn adapt_voyages_refuses_bad_settings() {
    assert_refused_naming(
        &detune(&["adapt", "--voyages", "0"]),
        "no voyages",
        &["--voyages", "1 to 1024"],
    );
    // Refused before the run folder is made.
    let refused = crate::common::temp_dir("voyages-refused");
    let refused_out = refused.join("run");
    let refused_text = refused_out.to_str().unwrap();
    let missing = refused.join("missing");
    assert_refused_naming(
        &detune(&[
            "adapt",
            "--voyages",
            "2",
            "--fixed-from",
            missing.to_str().unwrap(),
            "--out",
            refused_text,
        ]),
        "missing --fixed-from",
        &["--fixed-from", "voyages.json"],
    );
    assert!(
        !refused_out.exists(),
        "the refused --fixed-from run left its folder"
    );
    let _ = std::fs::remove_dir_all(&refused);
    let out = detune(&["adapt", "--voyage-seed", "3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--voyages"));
    let dir = crate::common::temp_dir("voyages-bad-table");
    let file = dir.join("v.toml");
    std::fs::create_dir_all(&dir).unwrap();
    let text = detune::scenario::ScenarioSpec::builtin("paper-circle")
        .unwrap()
        .to_toml()
        .unwrap()
        + "\n[voyages]\nwind_speed_factor = [2.0, 1.0]\n";
    std::fs::write(&file, text).unwrap();
    assert_refused_naming(
        &detune(&[
            "adapt",
            "--voyages",
            "2",
            "--scenario",
            file.to_str().unwrap(),
        ]),
        "reversed range",
        &["voyages.wind_speed_factor", "lo <= hi"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `adapt --voyages 2` on a short voyage writes its files and prints the paired table.
#[test]
fn adapt_voyages_writes_its_report() {
    let dir = crate::common::temp_dir("voyages-cli");
    let mut short = vec!["adapt", "--voyages", "2", "--offline-generations", "2"];
    short.extend(crate::adapt::SHORT_VOYAGE);
    let mut first = short.to_vec();
    first.extend(["--out", dir.to_str().unwrap()]);
    let out = detune(&first);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("adaptive (receding horizon) - departure-tuned"),
        "{stdout}"
    );
    assert!(
        stdout.contains("re-tunes' horizons on cpu-f64 horizons, each voyage on its own thread"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("voyages.json")).unwrap()).unwrap();
    assert_eq!(v["outcomes"].as_array().unwrap().len(), 2);
    // Each voyage's whole wall time holds its re-tunes (and here its fixed tunes).
    for o in v["outcomes"].as_array().unwrap() {
        let sail = o["sail_s"].as_f64().unwrap();
        let retunes = o["mean_retune_s"].as_f64().unwrap() * 2.0;
        assert!(sail > 0.0 && sail >= retunes, "{o}");
    }
    assert_eq!(v["controllers"].as_array().unwrap().len(), 4);
    let csv = std::fs::read_to_string(dir.join("voyages.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 4);
    // The figure of the paired differences, which --no-plots leaves out.
    let svg = std::fs::read_to_string(dir.join("voyages.svg")).unwrap();
    assert!(svg.contains("vs departure-tuned: mean"), "{svg}");
    assert!(std::fs::metadata(dir.join("voyages.png")).unwrap().len() > 0);

    // Another horizon over the same voyages reuses their departure and oracle gains; a run of
    // other voyages (another model error) is refused.
    let again = crate::common::temp_dir("voyages-cli-again");
    let mut args: Vec<&str> = short.to_vec();
    let at = args.iter().position(|a| *a == "--horizon").unwrap();
    args[at + 1] = "80";
    let dir_text = dir.to_str().unwrap();
    let again_text = again.to_str().unwrap();
    args.extend(["--fixed-from", dir_text, "--out", again_text]);
    let out = detune(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let w: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("voyages.json")).unwrap())
            .unwrap();
    for (a, b) in v["outcomes"]
        .as_array()
        .unwrap()
        .iter()
        .zip(w["outcomes"].as_array().unwrap())
    {
        assert_eq!(a["departure_gains"], b["departure_gains"]);
        assert_eq!(a["oracle_gains"], b["oracle_gains"]);
    }
    let mut other = short.to_vec();
    let other_out = again.join("other");
    other.extend(["--model-mismatch", "0", "--fixed-from", dir_text]);
    other.extend(["--out", other_out.to_str().unwrap()]);
    assert_refused_naming(
        &detune(&other),
        "other voyages",
        &["--fixed-from", "model_mismatch"],
    );
    assert!(!other_out.exists(), "the refused run left its folder");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&again);
}

/// Ctrl-C before any voyage of `adapt --voyages` finishes exits 130 with a line saying nothing
/// was written, and takes its empty run folder away with it.
#[test]
fn adapt_voyages_stopped_before_any_voyage_leaves_no_folder() {
    // Two departure tunes of 1 500 s runs on one thread each: minutes, far past the signal.
    let args = ["adapt", "--voyages", "2", "--backend", "cpu"];
    crate::common::assert_stopped_in_port("voyages-stopped", &args, "before any voyage finished");
}

/// An outcome hook hears every voyage once, as it finishes, and its `Break` stops this run
/// alone: one voyage at a time, the first voyage is reported as in the whole run, the rest stay
/// in port, the report says it was interrupted, and no process-wide stop is left behind.
#[test]
fn an_outcome_hook_hears_each_voyage_and_can_stop_the_run() {
    let three = ThreeVoyages::new(1);
    let heard = Mutex::new(Vec::new());
    let run = |stop_after: usize| {
        heard.lock().unwrap().clear();
        three.run(&three.settings, &|o: &VoyageOutcome| {
            let mut heard = heard.lock().unwrap();
            heard.push(o.index);
            if heard.len() == stop_after {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
    };
    let whole = run(0);
    assert!(!whole.interrupted);
    assert_eq!(*heard.lock().unwrap(), [0, 1, 2]);
    let stopped = run(1);
    assert!(!detune::numerics::cancel::requested());
    assert_eq!(*heard.lock().unwrap(), [0]);
    assert!(stopped.interrupted);
    assert_eq!(
        untimed(&stopped.record.outcomes),
        untimed(&whole.record.outcomes[..1])
    );
    // Stopping at the last voyage stops nothing.
    assert!(!run(3).interrupted);
}

/// A report as JSON without the re-tunes' wall times.
fn untimed(report: &(impl serde::Serialize + ?Sized)) -> serde_json::Value {
    let mut v = serde_json::to_value(report).unwrap();
    let outcomes = match v.get_mut("outcomes") {
        Some(outcomes) => outcomes,
        None => &mut v,
    };
    for o in outcomes.as_array_mut().unwrap() {
        let o = o.as_object_mut().unwrap();
        o.remove("mean_retune_s");
        o.remove("max_retune_s");
        o.remove("sail_s");
    }
    v
}

/// Shares of the voyages (as the ranks of `adapt --voyages --mpi` sail them) give each voyage
/// the outcome it has in the whole run, read back from JSON as written, and summarise to the
/// whole run's report; an outcome naming no known controller is refused, naming it.
#[test]
fn shares_of_the_voyages_sail_and_summarise_as_the_whole_run() {
    let three = ThreeVoyages::new(2);
    let ThreeVoyages {
        voyages,
        departure,
        settings,
        offline,
        drawn,
        ..
    } = &three;
    let quiet = |_: &VoyageOutcome| ControlFlow::Continue(());
    let whole = three.run(settings, &quiet);
    let fleet = Fleet {
        settings,
        offline_de: offline,
        fixed: &[],
    };
    let sail = |chosen: &[usize]| {
        let ours: Vec<_> = chosen.iter().map(|&i| drawn[i].clone()).collect();
        let horizons = Backend::CpuF64.voyages(&ours, settings.de.pop).unwrap();
        fleet.sail(drawn, chosen, &horizons, &quiet).unwrap()
    };
    let share = sail(&[2, 0]);
    assert!(!share.interrupted);
    let indices: Vec<usize> = share.outcomes.iter().map(|o| o.index).collect();
    assert_eq!(indices, [2, 0]);
    let text = serde_json::to_string(&share).unwrap();
    let back: Sailed = serde_json::from_str(&text).unwrap();
    assert_eq!(serde_json::to_string(&back).unwrap(), text);
    let bad = text.replacen("\"fixed baseline\"", "\"fixed fancy\"", 1);
    let refused = serde_json::from_str::<Sailed>(&bad)
        .unwrap_err()
        .to_string();
    assert!(refused.contains("fixed fancy"), "{refused}");
    let report = summarise(
        voyages,
        departure,
        &fleet,
        whole.record.backend.clone(),
        vec![back, sail(&[1])],
    )
    .unwrap();
    assert_eq!(untimed(&report), untimed(&whole));
    assert!(matches!(
        summarise(
            voyages,
            departure,
            &fleet,
            String::new(),
            vec![Sailed::default()]
        ),
        Err(detune::Error::Cancelled)
    ));
}

/// `adapt --mpi` asks for --voyages, and a build without the `mpi` feature says how to get it.
#[test]
fn adapt_mpi_needs_voyages_and_the_mpi_feature() {
    let out = detune(&["adapt", "--mpi"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--voyages"));
    #[cfg(not(feature = "mpi"))]
    assert_refused_naming(
        &detune(&["adapt", "--voyages", "2", "--mpi"]),
        "adapt --mpi without the feature",
        &["--mpi", "--features mpi"],
    );
}

/// An `adapt --voyages` folder holds its experiment as `config.toml`: the scenario as run (here
/// shortened by a flag, with a ship from a file, copied beside it) and the voyages' tables (here
/// another seed), so `--scenario DIR/config.toml` with the same re-tuning flags and no
/// `--duration`, `--ship` or `--voyage-seed` sails the same voyages to the same results.
#[test]
fn a_voyages_folder_sails_again_from_its_config() {
    let dir = crate::common::temp_dir("voyages-config");
    let (first, again) = (dir.join("first"), dir.join("again"));
    let ship = crate::common::repo_root().join("examples/kvlcc2.toml");
    let retuning = &crate::adapt::SHORT_VOYAGE[4..];
    let mut args = vec!["adapt", "--voyages", "2", "--offline-generations", "1"];
    args.extend(retuning);
    let mut original = args.clone();
    original.extend(["--scenario", "paper-circle", "--duration", "200"]);
    original.extend(["--ship", ship.to_str().unwrap(), "--voyage-seed", "5"]);
    original.extend(["--out", first.to_str().unwrap()]);
    crate::common::assert_exit(&detune(&original), 0);
    let config = first.join("config.toml");
    args.extend(["--scenario", config.to_str().unwrap()]);
    args.extend(["--out", again.to_str().unwrap()]);
    crate::common::assert_exit(&detune(&args), 0);
    let report = |d: &std::path::Path| -> serde_json::Value {
        let text = std::fs::read_to_string(d.join("voyages.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        untimed(&v)
    };
    let (a, b) = (report(&first), report(&again));
    assert_eq!(a["voyages"]["seed"], 5);
    assert_eq!(a, b, "the voyages sailed again from {}", config.display());

    // scripts/rerun-adapt.py builds that command line from the folder and finds the same
    // results; one J changed in the folder's report, it says which voyage differs.
    let Some(same) = crate::adapt::rerun_adapt(&first, &dir.join("rerun")) else {
        return;
    };
    let said = String::from_utf8_lossy(&same.stdout);
    assert!(
        same.status.success() && said.contains("same:"),
        "{said}{}",
        String::from_utf8_lossy(&same.stderr)
    );
    let edited = dir.join("edited");
    std::fs::create_dir_all(&edited).unwrap();
    std::fs::copy(first.join("config.toml"), edited.join("config.toml")).unwrap();
    std::fs::copy(first.join("ship.toml"), edited.join("ship.toml")).unwrap();
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(first.join("voyages.json")).unwrap())
            .unwrap();
    let j = v["outcomes"][1]["runs"][3]["J"].as_f64().unwrap();
    v["outcomes"][1]["runs"][3]["J"] = serde_json::json!(j + 1e-9);
    std::fs::write(edited.join("voyages.json"), v.to_string()).unwrap();
    let different = crate::adapt::rerun_adapt(&edited, &dir.join("rerun-edited")).unwrap();
    let said = String::from_utf8_lossy(&different.stdout);
    assert_eq!(different.status.code(), Some(1), "{said}");
    assert!(
        said.contains("DIFFERENT") && said.contains("voyage 1:"),
        "{said}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

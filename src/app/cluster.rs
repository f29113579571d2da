//! `tune --mpi`, `compare --mpi`, `adapt --voyages N --mpi` and `bench --mpi`: the command on
//! every rank of an MPI job (docs/cluster.md). Rank 0 runs the command as in one process, with
//! its evaluator (or its voyages) handed to the cluster once the inputs are checked and the run
//! folder is locked; every other rank serves its blocks of the generations (or sails its share
//! of the voyages) and ends when rank 0 says the job is over.

use crate::app::cli::{AdaptArgs, BenchArgs, TuneArgs};
use crate::numerics::error::{Error, Result};

/// Runs `tune --mpi` (or `compare --mpi`) on this rank.
#[cfg(feature = "mpi")]
pub fn tune(args: &TuneArgs, compare: bool) -> Result<()> {
    use std::path::PathBuf;
    use std::sync::{Arc, Mutex};

    use crate::app::commands::tune::tune_with;
    use crate::eval::cluster::{lead, serve, Job, Mpi, RankStats, LEADER};
    use crate::eval::shares::Weights;

    let mpi = Mpi::init()?;
    #[cfg(feature = "gpu")]
    if args.backend != crate::app::cli::BackendChoice::Cpu {
        crate::eval::cluster::assign_local_adapter(&mpi);
    }
    if mpi.rank() != LEADER {
        // mpirun and srun forward SIGINT and SIGTERM to every rank: a worker must outlive them
        // until rank 0, which decides, ends the job (its batch in flight may give up first and
        // say so in the next exchange).
        crate::app::signals::install()?;
        return match serve(&mpi) {
            Ok(Some(scored)) => {
                crate::app::say_whole(&format!("rank {}: scored {scored} runs", mpi.rank()));
                Ok(())
            }
            // The leader refused the inputs and said why; this rank has nothing to add.
            Ok(None) => Ok(()),
            Err(e) => Err(Error::Runtime(format!("rank {}: {e}", mpi.rank()))),
        };
    }
    // Refused on the leader alone, which then releases the workers.
    let weights = args.mpi_weights.parse::<Weights>();
    let mut jobs: Vec<Arc<Mutex<RankStats>>> = Vec::new();
    let mut run_dir: Option<PathBuf> = None;
    let result = weights.and_then(|weights| {
        tune_with(args, compare, &mut |label, inputs, dir, parts| {
            let job = Job::new(
                &inputs.scenario,
                inputs.ensemble.as_ref(),
                inputs.backend,
                inputs.threads,
            )?;
            let (spread, stats) = lead(&mpi, label, &job, parts, weights)?;
            let backends = stats.lock().map(|s| s.backends.clone()).unwrap_or_default();
            if jobs.is_empty() {
                for (rank, backend) in backends.iter().enumerate() {
                    crate::numerics::say!("rank {rank}: {backend}");
                }
                if backends.iter().any(|b| *b != backends[0]) {
                    crate::numerics::say!(
                        "note: the ranks run different backends, adapters or thread counts; f32 \
                     results may then differ in the last bits between runs with other placements"
                    );
                }
            }
            jobs.push(stats);
            run_dir = Some(dir.to_path_buf());
            Ok(spread)
        })
    });
    mpi.release_workers();
    // What each rank did goes beside the run's files even when the run failed part-way.
    let Some(dir) = run_dir else {
        return result;
    };
    let jobs: Vec<RankStats> = jobs
        .iter()
        .map(|s| s.lock().map(|s| s.clone()).unwrap_or_default())
        .collect();
    let scored: u64 = jobs.iter().map(|j| j.evaluations[LEADER]).sum();
    crate::app::say_whole(&format!("rank 0: scored {scored} runs"));
    // The run's own error, if any, is the one to report.
    result.and(write_cluster_json(
        &dir,
        serde_json::json!({ "jobs": jobs }),
        args.resume.is_some(),
    ))
}

/// Runs `adapt --voyages N --mpi` on this rank: every rank sails its share of the voyages, and
/// the leader writes the run folder with `cluster.json` beside it (what each rank sailed).
#[cfg(feature = "mpi")]
pub fn adapt(args: &AdaptArgs) -> Result<()> {
    use crate::app::commands::adapt::adapt_with;
    use crate::eval::cluster::{Mpi, LEADER};
    use crate::experiment::voyages::cluster::{lead_voyages, serve_voyages, too_few_voyages};

    let mpi = Mpi::init()?;
    // A resumed run's backend is in its folder: any but the CPU's may need the adapter.
    #[cfg(feature = "gpu")]
    if args.backend.map_or(args.resume.is_some(), |b| {
        b != crate::app::cli::BackendChoice::Cpu
    }) {
        crate::eval::cluster::assign_local_adapter(&mpi);
    }
    let log = |line: &str| crate::app::say_whole(&format!("  {line}"));
    if mpi.rank() != LEADER {
        // Every rank hears the stop request mpirun forwards and ends its voyages in flight.
        crate::app::signals::install()?;
        return match serve_voyages(&mpi, &log) {
            Ok(Some(sailed)) => {
                crate::app::say_whole(&format!("rank {}: {}", mpi.rank(), sailed));
                Ok(())
            }
            // The leader refused the inputs, or another rank could not start, and says so.
            Ok(None) => Ok(()),
            Err(e) => Err(Error::Runtime(format!("rank {}: {e}", mpi.rank()))),
        };
    }
    // Refused before the run folder exists; the workers are released without a job.
    if let Some(count) = args.voyages.filter(|&n| n >= 1 && n < mpi.size()) {
        mpi.release_workers();
        return Err(too_few_voyages(count, mpi.size()));
    }
    let mut ranks = None;
    let mut run_dir = None;
    let result = adapt_with(
        args,
        Some(&mut |sc, inputs, dir| {
            run_dir = Some(dir.to_path_buf());
            let (report, did) = lead_voyages(&mpi, sc, inputs, &log)?;
            crate::app::say_whole(&format!("rank {LEADER}: {}", did.summary(LEADER)));
            ranks = Some(did);
            Ok(report)
        }),
    );
    mpi.release_workers();
    let (Some(dir), Some(ranks)) = (run_dir, ranks) else {
        return result;
    };
    // The folder is gone when no voyage finished; otherwise cluster.json goes beside it.
    if !dir.exists() {
        return result;
    }
    result.and(write_cluster_json(
        &dir,
        serde_json::json!({ "voyages": ranks }),
        args.resume.is_some(),
    ))
}

/// What each rank did, as `cluster.json` in the run folder `dir`. A resumed run keeps what the
/// jobs before it wrote under `earlier`, oldest first: the voyages or generations they finished
/// are in the report, and so must be the ranks that did them.
#[cfg(feature = "mpi")]
fn write_cluster_json(
    dir: &std::path::Path,
    mut what: serde_json::Value,
    resumed: bool,
) -> Result<()> {
    let path = dir.join("cluster.json");
    if resumed {
        if let Some(earlier) = earlier_jobs(&path) {
            what["earlier"] = serde_json::Value::Array(earlier);
        }
    }
    let json = serde_json::to_string_pretty(&what)
        .map_err(|e| Error::Runtime(format!("cannot encode JSON: {e}")))?;
    crate::numerics::fs::write_atomic(&path, (json + "\n").as_bytes())
}

/// The jobs an existing `cluster.json` records, its own `earlier` ones first; `None` where
/// there is none (a run stopped before it wrote one, or resumed in one process), and a note
/// where it cannot be read, since the run's own output matters more than that record.
#[cfg(feature = "mpi")]
fn earlier_jobs(path: &std::path::Path) -> Option<Vec<serde_json::Value>> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return None,
        Err(e) => {
            crate::numerics::say!(
                "note: {} cannot be read ({e}); the earlier jobs' ranks are not kept",
                path.display()
            );
            return None;
        }
    };
    match serde_json::from_str::<serde_json::Value>(&text) {
        Ok(serde_json::Value::Object(mut job)) => {
            let mut earlier = match job.remove("earlier") {
                Some(serde_json::Value::Array(jobs)) => jobs,
                _ => Vec::new(),
            };
            earlier.push(serde_json::Value::Object(job));
            Some(earlier)
        }
        _ => {
            crate::numerics::say!(
                "note: {} is not a cluster.json detune wrote; the earlier jobs' ranks are not kept",
                path.display()
            );
            None
        }
    }
}

/// Runs `bench --mpi` on this rank: the leader measures, the others serve.
#[cfg(feature = "mpi")]
pub fn bench(args: &BenchArgs) -> Result<()> {
    use crate::eval::cluster::{serve, Mpi, LEADER};
    use crate::experiment::bench::cluster::{run_cluster, ClusterBench};
    use crate::experiment::bench::FULL_DURATION_S;

    let mpi = Mpi::init()?;
    if mpi.rank() != LEADER {
        crate::app::signals::install()?;
        return serve(&mpi)
            .map(drop)
            .map_err(|e| Error::Runtime(format!("rank {}: {e}", mpi.rank())));
    }
    // Ctrl-C (mpirun passes it to every rank) ends the measuring after the row in flight.
    crate::app::signals::install()?;
    let measured = (|| {
        let cfg = crate::app::commands::bench::config(args)?
            .with_ensembles(&args.ensemble, args.ensemble_pop)?;
        let [backend] = cfg.backends[..] else {
            return Err(Error::field(
                "--backend",
                &args.backend,
                "one backend with --mpi (cpu-f64, cpu-f32 or gpu)",
            ));
        };
        let bench = ClusterBench {
            backend,
            threads: cfg.threads,
            weights: args.mpi_weights.parse()?,
            pops: cfg.pops.clone(),
            // cpu-scalar has no ensemble path: its robust rows are left out, as `bench` does.
            ensembles: if backend == crate::eval::Backend::CpuScalar {
                Vec::new()
            } else {
                cfg.ensembles.clone()
            },
            ensemble_pop: cfg.ensemble_pop,
            duration_s: cfg.duration_s.unwrap_or(FULL_DURATION_S),
            reps: cfg.reps.unwrap_or(5),
        };
        run_cluster(&mpi, &bench, &mut |line| crate::numerics::say!("{line}"))
    })();
    mpi.release_workers();
    let report = measured?;
    if args.json {
        crate::app::commands::print_stdout(&(report.to_json()? + "\n"))?;
    } else {
        crate::app::commands::print_stdout(&report.table())?;
    }
    crate::app::commands::bench::stopped_after(report.interrupted, report.rows.len())
}

/// Without the `mpi` feature, `--mpi` says how to get it.
#[cfg(not(feature = "mpi"))]
pub fn tune(_args: &TuneArgs, _compare: bool) -> Result<()> {
    Err(without_mpi())
}

/// Without the `mpi` feature, `--mpi` says how to get it.
#[cfg(not(feature = "mpi"))]
pub fn adapt(_args: &AdaptArgs) -> Result<()> {
    Err(without_mpi())
}

/// Without the `mpi` feature, `--mpi` says how to get it.
#[cfg(not(feature = "mpi"))]
pub fn bench(_args: &BenchArgs) -> Result<()> {
    Err(without_mpi())
}

#[cfg(not(feature = "mpi"))]
fn without_mpi() -> Error {
    Error::Invalid(
        "--mpi: this detune was built without the `mpi` feature (rebuild with `cargo build \
         --release --features mpi` against the site's MPI)"
            .into(),
    )
}

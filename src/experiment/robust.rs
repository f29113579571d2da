//! The out-of-sample comparison of a robust tune (docs/model.md §5): the robust-tuned gains,
//! the gains a single-scenario tune with the same DE settings finds, and the baseline, scored
//! on the f64 reference over a fresh, larger ensemble that shares no member with the tuning
//! draws.

use serde::Serialize;

use crate::de::DeSettings;
use crate::eval::{Backend, CpuEnsemble, MemberEvaluator};
use crate::model::control::Gains;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::{EnsembleSpec, Spread};
use crate::scenario::Scenario;

use super::tune::gains_of;

/// How one gain vector fares over the out-of-sample ensemble.
#[derive(Debug, Clone, Serialize)]
pub struct OutOfSample {
    /// `robust-tuned`, `single-scenario-tuned` or `baseline`.
    pub label: &'static str,
    /// The gains.
    pub gains: Gains,
    /// Spread of J over the members.
    #[serde(rename = "J")]
    pub j: Spread,
    /// Fraction of members where the run is feasible.
    pub feasible_fraction: f64,
    /// Spread of the last-third RMS |y_e| [m]; a run that never reaches its last third counts
    /// as infinite, so it lands in the tail instead of vanishing.
    pub rms_ye_last_third_m: Spread,
}

/// The comparison, as `robust.json` holds it.
#[derive(Debug, Clone, Serialize)]
pub struct RobustComparison {
    /// The tuning ensemble.
    pub ensemble: EnsembleSpec,
    /// Members of the fresh ensemble.
    pub out_of_sample_members: usize,
    /// Its seed.
    pub out_of_sample_seed: u64,
    /// One entry per gain vector.
    pub results: Vec<OutOfSample>,
    /// Members of the tuning ensemble.
    pub tuning_members: usize,
    /// Its seed.
    pub tuning_seed: u64,
}

/// The default size of the fresh ensemble: max(4 N, 32).
pub fn default_members(tuning: &EnsembleSpec) -> usize {
    (4 * tuning.members).max(32)
}

/// Tunes `sc` alone with `settings` on `backend`, then scores the robust-tuned genome, that
/// single-scenario genome and the baseline over `members` fresh seas.
pub fn compare_out_of_sample(
    sc: &Scenario,
    ensemble: &EnsembleSpec,
    settings: &DeSettings,
    robust_genome: &[f64],
    backend: Backend,
    threads: usize,
    members: usize,
) -> Result<RobustComparison> {
    if !(1..=4096).contains(&members) {
        return Err(Error::field(
            "--out-of-sample",
            members,
            "1 to 4096 members",
        ));
    }
    eprintln!("robust: single-scenario tune with the same DE settings, for comparison");
    let single = super::tune_gains(sc, settings, backend.batch(sc, threads)?.as_mut())?;
    // A seed the tuning draws never use: the fresh ensemble shares no member with them.
    let fresh_seed = ensemble.seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    eprintln!("robust: scoring three gain vectors over {members} fresh seas (seed {fresh_seed})");
    let seas = ensemble.draw(sc, members, fresh_seed)?;
    let candidates: [(&'static str, Gains); 3] = [
        ("robust-tuned", gains_of(robust_genome)?),
        ("single-scenario-tuned", single),
        ("baseline", sc.spec.controller.baseline_gains),
    ];
    let genomes: Vec<f64> = candidates.iter().flat_map(|(_, g)| g.0).collect();
    // Scored on the f64 reference whatever backend tuned.
    let per_member = CpuEnsemble::<f64>::new(&seas, threads)?.evaluate_members(&genomes)?;
    let results = candidates
        .iter()
        .enumerate()
        .map(|(c, (label, gains))| {
            let js: Vec<f64> = per_member.iter().map(|r| r[c].j).collect();
            let rms: Vec<f64> = per_member
                .iter()
                .map(|r| r[c].rms_ye_last_third_m.unwrap_or(f64::INFINITY))
                .collect();
            OutOfSample {
                label,
                gains: *gains,
                j: Spread::of(&js),
                feasible_fraction: per_member.iter().filter(|r| r[c].feasible).count() as f64
                    / members as f64,
                rms_ye_last_third_m: Spread::of(&rms),
            }
        })
        .collect();
    Ok(RobustComparison {
        ensemble: ensemble.clone(),
        out_of_sample_members: members,
        out_of_sample_seed: fresh_seed,
        results,
        tuning_members: ensemble.members,
        tuning_seed: ensemble.seed,
    })
}

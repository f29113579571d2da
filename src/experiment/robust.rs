//! The out-of-sample comparison of a robust tune (docs/model.md §5): the robust-tuned gains,
//! the gains a single-scenario tune with the same DE settings finds, and the baseline, scored
//! on the f64 reference over a fresh, larger ensemble that shares no member with the tuning
//! draws.

use serde::Serialize;

use crate::de::DeSettings;
use crate::eval::{Backend, TuneEvaluator};
use crate::model::control::Gains;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::{EnsembleSpec, Spread};
use crate::scenario::Scenario;

use super::paired::{paired, Paired};
use super::tune::{gains_of, TuneInputs};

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
    /// J on each fresh sea, in member order (the same seas for every gain vector).
    pub member_j: Vec<f64>,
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
    /// Sea by sea: the robust-tuned gains against the single-scenario-tuned and the baseline,
    /// and the single-scenario-tuned against the baseline (bootstrap seeded by the fresh
    /// ensemble's seed).
    pub paired: Vec<Paired>,
    /// Members of the tuning ensemble.
    pub tuning_members: usize,
    /// Its seed.
    pub tuning_seed: u64,
}

/// The default size of the fresh ensemble: max(4 N, 32), at most 4096 (the largest fresh
/// ensemble: a tuning ensemble of more than 1024 seas would otherwise tune to the end and then
/// be refused its verdict).
pub fn default_members(tuning: &EnsembleSpec) -> usize {
    (4 * tuning.members).clamp(32, 4096)
}

/// Where an experiment's evaluators run: `place(job, inputs, parts)` returns the evaluator to
/// score `inputs` on, given the one this process built. In one process it is `parts` itself;
/// the cluster's leader spreads it over the ranks. `job` names the step for reports.
pub type Place<'a> =
    &'a mut dyn FnMut(&'static str, &TuneInputs, TuneEvaluator) -> Result<TuneEvaluator>;

/// Tunes `sc` alone with `settings` on `backend`, then scores the robust-tuned genome, that
/// single-scenario genome and the baseline over `members` fresh seas, each evaluator placed by
/// `place`; `log` hears each step as it starts.
#[allow(
    clippy::too_many_arguments,
    reason = "the tune's own inputs, spelt out"
)]
pub fn compare_out_of_sample(
    sc: &Scenario,
    ensemble: &EnsembleSpec,
    settings: &DeSettings,
    robust_genome: &[f64],
    backend: Backend,
    threads: usize,
    members: usize,
    place: Place<'_>,
    log: &dyn Fn(&str),
) -> Result<RobustComparison> {
    if !(1..=4096).contains(&members) {
        return Err(Error::field(
            "--out-of-sample",
            members,
            "1 to 4096 members",
        ));
    }
    log("robust: single-scenario tune with the same DE settings, for comparison");
    let single_inputs = TuneInputs {
        scenario: sc.clone(),
        de: settings.clone(),
        ensemble: None,
        backend,
        threads,
    };
    let single = {
        let parts = place(
            "single-scenario tune",
            &single_inputs,
            single_inputs.parts()?,
        )?;
        super::tune_gains(sc, settings, parts.into_evaluator()?.as_mut())?
    };
    // A seed the tuning draws never use: the fresh ensemble shares no member with them.
    let fresh_seed = ensemble.seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    log(&format!(
        "robust: scoring three gain vectors over {members} fresh seas (seed {fresh_seed})"
    ));
    let candidates: [(&'static str, Gains); 3] = [
        ("robust-tuned", gains_of(robust_genome)?),
        ("single-scenario-tuned", single),
        ("baseline", sc.spec.controller.baseline_gains),
    ];
    let genomes: Vec<f64> = candidates.iter().flat_map(|(_, g)| g.0).collect();
    // Scored on the f64 reference whatever backend tuned.
    let fresh_inputs = TuneInputs {
        ensemble: Some(EnsembleSpec {
            members,
            seed: fresh_seed,
            ..ensemble.clone()
        }),
        backend: Backend::CpuF64,
        ..single_inputs
    };
    let per_member = match place(
        "out-of-sample scoring",
        &fresh_inputs,
        fresh_inputs.parts()?,
    )? {
        TuneEvaluator::Ensemble(mut seas, _) => seas.evaluate_members(&genomes)?,
        TuneEvaluator::Scenario(_) => {
            return Err(Error::Runtime(
                "the out-of-sample seas were placed as a single scenario".into(),
            ))
        }
    };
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
                member_j: js,
            }
        })
        .collect::<Vec<_>>();
    let pair = |a: usize, b: usize| {
        let (x, y): (&OutOfSample, &OutOfSample) = (&results[a], &results[b]);
        let d: Vec<f64> = x
            .member_j
            .iter()
            .zip(&y.member_j)
            .map(|(p, q)| p - q)
            .collect();
        paired(x.label, y.label, &d, fresh_seed)
    };
    let paired = vec![pair(0, 1), pair(0, 2), pair(1, 2)];
    Ok(RobustComparison {
        ensemble: ensemble.clone(),
        out_of_sample_members: members,
        out_of_sample_seed: fresh_seed,
        results,
        paired,
        tuning_members: ensemble.members,
        tuning_seed: ensemble.seed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_fresh_ensemble_is_four_times_the_tuning_one_within_its_range() {
        let with = |members| EnsembleSpec {
            members,
            ..EnsembleSpec::default()
        };
        assert_eq!(default_members(&with(1)), 32);
        assert_eq!(default_members(&with(16)), 64);
        assert_eq!(default_members(&with(1024)), 4096);
        // Beyond 1024 tuning seas the verdict would otherwise be refused after the whole tune.
        assert_eq!(default_members(&with(4096)), 4096);
        let fresh = with(default_members(&with(4096)));
        assert!(fresh.validate().is_ok());
    }
}

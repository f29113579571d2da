//! The whole optimiser state, serialisable, for checkpoint and resume.
//!
//! A checkpoint is JSON. Floats survive the round trip bit for bit (`serde_json`'s
//! `float_roundtrip` parser), so a run resumed from the state after generation g ends exactly
//! where the uninterrupted run does.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::bounds::Bounds;
use super::observer::GenerationStats;
use super::rng::RngState;
use super::score::Score;
use super::settings::DeSettings;
use crate::numerics::error::{Error, Result};
use crate::numerics::fs::write_atomic;
use crate::numerics::hash::fnv1a;

/// Version of the checkpoint layout; a file with another version is refused.
pub const STATE_FORMAT: u32 = 1;

/// The best member at the last improvement that counted for the stagnation rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stagnation {
    /// Generations since that improvement.
    pub generations: usize,
    /// Its feasibility.
    pub feasible: bool,
    /// Its J.
    #[serde(rename = "J")]
    pub j: f64,
    /// Its violation.
    pub violation: f64,
}

impl Stagnation {
    /// A fresh counter at `best`.
    pub(super) fn at<S: Score>(best: &S) -> Self {
        Stagnation {
            generations: 0,
            feasible: best.feasible(),
            j: best.j(),
            violation: best.violation(),
        }
    }

    /// Counts one generation ending with `best`: an improvement by more than `tol` relative
    /// (J for feasible, violation for infeasible, or becoming feasible) resets the counter.
    pub(super) fn update<S: Score>(&mut self, best: &S, tol: f64) {
        let improved = match (best.feasible(), self.feasible) {
            (true, false) => true,
            (false, true) => false,
            (true, true) => self.j - best.j() > tol * self.j.abs(),
            (false, false) => self.violation - best.violation() > tol * self.violation.abs(),
        };
        if improved {
            *self = Stagnation::at(best);
        } else {
            self.generations += 1;
        }
    }
}

/// Everything a run needs to continue exactly where it was.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeState<S> {
    /// [`STATE_FORMAT`].
    pub format: u32,
    /// The caller's digest of what is being optimised (scenario, ship); resume refuses another.
    pub digest: String,
    /// The settings the run was started with.
    pub settings: DeSettings,
    /// The search box.
    pub bounds: Bounds,
    /// Generations completed (0: only the initial population).
    pub generation: usize,
    /// Evaluations so far.
    pub evaluations: u64,
    /// Members, one row of genes each.
    pub population: Vec<Vec<f64>>,
    /// Score of each member.
    pub costs: Vec<S>,
    /// jDE's [F, CR] of each member; empty for the other strategies.
    pub control: Vec<[f64; 2]>,
    /// Index of the best member (Deb's rules, first of equals).
    pub best: usize,
    /// The stagnation counter.
    pub stagnation: Stagnation,
    /// The optimiser's generator.
    pub rng: RngState,
    /// One entry per generation so far, from generation 0.
    pub history: Vec<GenerationStats>,
    /// FNV-1a of the state's JSON without this field, written by [`DeState::save_atomic`]:
    /// an edited checkpoint is refused. Absent in checkpoints written before it existed,
    /// which still load, unverified.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checksum: Option<String>,
}

impl<S: Score> DeState<S> {
    /// Writes the state to `path` atomically ([`write_atomic`]): a crash at any moment
    /// leaves either the old checkpoint or the new one.
    pub fn save_atomic(&self, path: &Path) -> Result<()> {
        let mut sealed = self.clone();
        sealed.checksum = Some(self.content_checksum()?);
        write_atomic(path, &encode(&sealed)?)
    }

    /// The checksum of everything but the checksum itself.
    fn content_checksum(&self) -> Result<String> {
        let mut bare = self.clone();
        bare.checksum = None;
        Ok(fnv1a(&encode(&bare)?))
    }

    /// True when the state carries a checksum, i.e. was verified when it was loaded.
    pub fn is_verified(&self) -> bool {
        self.checksum.is_some()
    }

    /// Reads a state written by [`DeState::save_atomic`].
    pub fn load(path: &Path) -> Result<Self> {
        let text = fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let state: DeState<S> = serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: path.to_path_buf(),
            message: format!("not a DE checkpoint: {e}"),
        })?;
        if let Some(saved) = &state.checksum {
            if *saved != state.content_checksum()? {
                return Err(Error::Invalid(format!(
                    "{}: the checkpoint was changed after detune wrote it (its checksum does not \
                     match its content), so a run resumed from it would not be the run it \
                     continues; restore the file or start a new run",
                    path.display()
                )));
            }
        }
        if state.format != STATE_FORMAT {
            return Err(Error::Parse {
                path: path.to_path_buf(),
                message: format!(
                    "DE checkpoint format {} is not the supported format {STATE_FORMAT}",
                    state.format
                ),
            });
        }
        Ok(state)
    }
}

fn encode<T: Serialize>(state: &T) -> Result<Vec<u8>> {
    serde_json::to_vec(state)
        .map_err(|e| Error::Runtime(format!("cannot encode the DE state: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cost(j: f64, feasible: bool, violation: f64) -> crate::de::Fitness {
        crate::de::Fitness {
            j,
            feasible,
            violation,
        }
    }

    #[test]
    fn stagnation_counts_only_relative_improvements_above_tol() {
        let mut s = Stagnation::at(&cost(1.0, true, 0.0));
        s.update(&cost(0.9999, true, 0.0), 1e-3);
        assert_eq!(s.generations, 1, "1e-4 relative is below tol");
        s.update(&cost(0.9995, true, 0.0), 1e-3);
        assert_eq!(s.generations, 2);
        s.update(&cost(0.9989, true, 0.0), 1e-3);
        assert_eq!(
            s.generations, 0,
            "creeping gains add up against the reference"
        );
        assert_eq!(s.j, 0.9989);
    }

    #[test]
    fn becoming_feasible_counts_and_infeasible_compares_violation() {
        let mut s = Stagnation::at(&cost(0.0, false, 10.0));
        s.update(&cost(0.0, false, 9.0), 0.01);
        assert_eq!(s.generations, 0);
        s.update(&cost(0.0, false, 8.999), 0.01);
        assert_eq!(s.generations, 1);
        s.update(&cost(50.0, true, 0.0), 0.01);
        assert_eq!((s.generations, s.feasible), (0, true));
    }
}

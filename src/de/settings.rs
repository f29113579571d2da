//! The optimiser's settings: the `[de]` table of a config file and the `--pop --generations
//! --f --cr --strategy --seed` flags.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::numerics::error::{Error, Result};

/// Largest population accepted. A guard against a typo allocating gigabytes, far above what
/// any backend evaluates in one batch today (65 536 on a GPU).
pub const MAX_POP: usize = 1 << 24;

/// Largest number of generations accepted (a typo guard, like [`MAX_POP`]).
pub const MAX_GENERATIONS: usize = 1_000_000;

/// Mutation strategy; every one uses binomial crossover with a guaranteed gene `j_rand` from
/// the mutant. `x_r1, x_r2, x_r3` are distinct members other than the target `x_i`; `x_best` is
/// the best member of the old population under Deb's rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Strategy {
    /// DE/rand/1/bin, `v = x_r1 + F (x_r2 − x_r3)` (Storn & Price 1997; the paper's).
    #[default]
    #[serde(rename = "rand1bin", alias = "rand/1/bin")]
    Rand1Bin,
    /// DE/best/1/bin, `v = x_best + F (x_r1 − x_r2)`: faster, greedier.
    #[serde(rename = "best1bin", alias = "best/1/bin")]
    Best1Bin,
    /// DE/current-to-best/1/bin, `v = x_i + F (x_best − x_i) + F (x_r1 − x_r2)`.
    #[serde(rename = "current-to-best1bin", alias = "current-to-best/1/bin")]
    CurrentToBest1Bin,
    /// jDE (Brest et al. 2006): rand/1/bin with a per-member F and CR that are redrawn with
    /// probability τ1 = τ2 = 0.1 (F ∈ [0.1, 1.0), CR ∈ [0, 1)) and survive with their trial.
    #[serde(rename = "jde")]
    Jde,
}

impl Strategy {
    /// Every strategy, in the order they are listed to users.
    pub const ALL: [Strategy; 4] = [
        Strategy::Rand1Bin,
        Strategy::Best1Bin,
        Strategy::CurrentToBest1Bin,
        Strategy::Jde,
    ];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Rand1Bin => "rand1bin",
            Strategy::Best1Bin => "best1bin",
            Strategy::CurrentToBest1Bin => "current-to-best1bin",
            Strategy::Jde => "jde",
        }
    }

    /// Random donors other than the target that one mutation draws.
    pub fn donors(self) -> usize {
        match self {
            Strategy::Rand1Bin | Strategy::Jde => 3,
            Strategy::Best1Bin | Strategy::CurrentToBest1Bin => 2,
        }
    }

    /// Smallest population: the target plus its distinct donors.
    pub fn min_pop(self) -> usize {
        self.donors() + 1
    }
}

impl fmt::Display for Strategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Strategy {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let aliases = [
            ("rand/1/bin", Strategy::Rand1Bin),
            ("best/1/bin", Strategy::Best1Bin),
            ("current-to-best/1/bin", Strategy::CurrentToBest1Bin),
        ];
        Strategy::ALL
            .into_iter()
            .map(|st| (st.name(), st))
            .chain(aliases)
            .find(|(name, _)| name.eq_ignore_ascii_case(s))
            .map(|(_, st)| st)
            .ok_or_else(|| Error::unknown("strategy", s, &Strategy::ALL.map(Strategy::name)))
    }
}

/// How the initial population is drawn inside the bounds (rows not filled by the baseline or a
/// warm start).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// Independent uniform genes (the paper's step 1).
    #[default]
    Random,
    /// Latin hypercube: each gene's range cut into as many strata as rows, one row per stratum,
    /// strata paired at random across genes.
    Lhs,
    /// Sobol points (Joe & Kuo 2008 direction numbers, up to [`super::SOBOL_MAX_GENES`] genes)
    /// with a random digital shift, so the seed still matters and the net structure is kept.
    Sobol,
}

impl Init {
    /// Every method, in the order they are listed to users.
    pub const ALL: [Init; 3] = [Init::Random, Init::Lhs, Init::Sobol];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Init::Random => "random",
            Init::Lhs => "lhs",
            Init::Sobol => "sobol",
        }
    }
}

impl fmt::Display for Init {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Init {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Init::ALL
            .into_iter()
            .find(|i| i.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| Error::unknown("initialisation", s, &Init::ALL.map(Init::name)))
    }
}

/// Settings of one DE run (docs/model.md §7). Field names are those of the `[de]` table; the six with a
/// command-line flag are named by the flag in error messages, the others as `de.<field>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeSettings {
    /// Population size NP (`--pop`). Default 60 = 10 × 6 genes, the usual rule of thumb
    /// (the paper does not give NP). At least [`Strategy::min_pop`], at most [`MAX_POP`].
    pub pop: usize,
    /// Generations G after the initial population (`--generations`). Default 50 (paper);
    /// 1 to [`MAX_GENERATIONS`].
    pub generations: usize,
    /// Differential weight F (`--f`). Default 0.35 (paper); 0 < F ≤ 2, and for jDE the start
    /// value of every member's F, within jDE's range [0.1, 1.0] (Brest et al. start at 0.5).
    pub f: f64,
    /// Crossover rate CR (`--cr`). Default 0.85 (paper); 0 ≤ CR ≤ 1, and for jDE the start
    /// value of every member's CR (Brest et al. start at 0.9).
    pub cr: f64,
    /// Mutation strategy (`--strategy`). Default `rand1bin` (paper).
    pub strategy: Strategy,
    /// Seed of the optimiser's ChaCha8 generator (`--seed`). Default 0: runs are reproducible
    /// unless a seed is chosen.
    pub seed: u64,
    /// Initial population sampling. Default `random` (paper).
    pub init: Init,
    /// Put the baseline gains in row 0 of the initial population. Default true: DE's greedy
    /// selection never loses its best member, so the tune then never returns worse than the
    /// baseline. False gives the paper's purely random start.
    pub include_baseline: bool,
    /// Warm start: genomes placed in the first rows (after the baseline when it is included);
    /// the rest of the population is sampled by `init`. Each must have one value per gene,
    /// lie inside the bounds and satisfy the ordered pair. Default empty.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub initial_population: Vec<Vec<f64>>,
    /// Stop when the best member has not improved significantly (see `stagnation_tol`) for this
    /// many generations. Default: off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stagnation_generations: Option<usize>,
    /// Relative improvement that counts for `stagnation_generations`: the best improves when
    /// J_ref − J_best > tol · |J_ref|, J_ref being the best J at the last counted improvement
    /// (so slow creeping gains add up). With both infeasible the violation is compared the same
    /// way; becoming feasible always counts. Default 1e-6; ≥ 0.
    pub stagnation_tol: f64,
    /// Stop as soon as the best member is feasible with J ≤ this value. Default: off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_j: Option<f64>,
}

impl Default for DeSettings {
    fn default() -> Self {
        DeSettings {
            pop: 60,
            generations: 50,
            f: 0.35,
            cr: 0.85,
            strategy: Strategy::Rand1Bin,
            seed: 0,
            init: Init::Random,
            include_baseline: true,
            initial_population: Vec::new(),
            stagnation_generations: None,
            stagnation_tol: 1e-6,
            target_j: None,
        }
    }
}

impl DeSettings {
    /// Checks every field on its own (the warm-start genomes are checked against the bounds by
    /// [`super::Optimizer::new`]).
    pub fn validate(&self) -> Result<()> {
        let st = self.strategy;
        if self.pop < st.min_pop() || self.pop > MAX_POP {
            return Err(Error::field(
                "--pop",
                self.pop,
                format!(
                    "{} to {MAX_POP} ({st} needs the target and {} distinct donors)",
                    st.min_pop(),
                    st.donors()
                ),
            ));
        }
        if self.generations == 0 || self.generations > MAX_GENERATIONS {
            return Err(Error::field(
                "--generations",
                self.generations,
                format!("1 to {MAX_GENERATIONS}"),
            ));
        }
        if st == Strategy::Jde {
            if !(self.f >= super::strategy::JDE_F_MIN && self.f <= super::strategy::JDE_F_MAX) {
                return Err(Error::field(
                    "--f",
                    self.f,
                    format!(
                        "[{}, {}] for jde (the start value of every member's F)",
                        super::strategy::JDE_F_MIN,
                        super::strategy::JDE_F_MAX
                    ),
                ));
            }
        } else if !(self.f > 0.0 && self.f <= 2.0) {
            return Err(Error::field("--f", self.f, "0 < F <= 2"));
        }
        if !(self.cr >= 0.0 && self.cr <= 1.0) {
            return Err(Error::field("--cr", self.cr, "0 <= CR <= 1"));
        }
        if self.stagnation_generations == Some(0) {
            return Err(Error::field(
                "--stagnation",
                0,
                "at least 1 (or leave it out to never stop on stagnation)",
            ));
        }
        if !(self.stagnation_tol.is_finite() && self.stagnation_tol >= 0.0) {
            return Err(Error::field(
                "--stagnation-tol",
                self.stagnation_tol,
                "a finite relative tolerance >= 0",
            ));
        }
        if let Some(t) = self.target_j {
            if !t.is_finite() {
                return Err(Error::field("--target-j", t, "a finite J"));
            }
        }
        Ok(())
    }

    /// The first setting that shapes the trajectory of a run and differs between `self` and
    /// `other`, as (field, this value, other value). The stopping rules (`generations`,
    /// stagnation, target) are not compared: a resumed run may be extended or cut short.
    pub fn trajectory_difference(
        &self,
        other: &DeSettings,
    ) -> Option<(&'static str, String, String)> {
        let pair = |a: &dyn fmt::Debug, b: &dyn fmt::Debug| (format!("{a:?}"), format!("{b:?}"));
        let checks: [(&'static str, bool, (String, String)); 8] = [
            ("--pop", self.pop == other.pop, pair(&self.pop, &other.pop)),
            (
                "--f",
                self.f.to_bits() == other.f.to_bits(),
                pair(&self.f, &other.f),
            ),
            (
                "--cr",
                self.cr.to_bits() == other.cr.to_bits(),
                pair(&self.cr, &other.cr),
            ),
            (
                "--strategy",
                self.strategy == other.strategy,
                (self.strategy.to_string(), other.strategy.to_string()),
            ),
            (
                "--seed",
                self.seed == other.seed,
                pair(&self.seed, &other.seed),
            ),
            (
                "de.init",
                self.init == other.init,
                (self.init.to_string(), other.init.to_string()),
            ),
            (
                "de.include_baseline",
                self.include_baseline == other.include_baseline,
                pair(&self.include_baseline, &other.include_baseline),
            ),
            (
                "de.initial_population",
                self.initial_population == other.initial_population,
                (
                    format!("{} genomes", self.initial_population.len()),
                    format!(
                        "{} genomes (or other values)",
                        other.initial_population.len()
                    ),
                ),
            ),
        ];
        checks
            .into_iter()
            .find(|(_, same, _)| !same)
            .map(|(field, _, (a, b))| (field, a, b))
    }
}

//! The backend registry: one enum of backends and one factory for each kind of evaluator
//! (a batch over one scenario, a batch over the members of an ensemble, a receding horizon), so
//! every experiment and front end chooses a backend the same way and `auto` means the same
//! thing everywhere.
//!
//! `auto` takes the GPU only when a real adapter exists and the backend starts: a software
//! rasteriser (lavapipe, device type Cpu) emulates a GPU on the cores the native CPU backend
//! already uses, so it would only be slower. Otherwise `auto` is the f64 CPU reference, with the
//! reason on stderr. A build without the `gpu` feature has no GPU backend: `gpu` is refused with
//! a message that says so, and `auto` is the CPU.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::{
    CpuEnsemble, CpuEvaluator, EnsembleEvaluator, Evaluator, Horizon, HorizonEvaluator,
    MemberEvaluator, TuneEvaluator,
};
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::EnsembleSpec;
use crate::scenario::Scenario;

/// Which evaluator runs the batches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Backend {
    /// The GPU when a real (not CPU-emulated) adapter exists and starts, else the CPU (f64).
    #[serde(rename = "auto")]
    Auto,
    /// The CPU in f64 SIMD lanes: the reference.
    #[serde(rename = "cpu-f64")]
    CpuF64,
    /// The CPU in f32 SIMD lanes, rounded as the GPU rounds.
    #[serde(rename = "cpu-f32")]
    CpuF32,
    /// The CPU f64 reference one scalar run per row, with the platform's libm.
    #[serde(rename = "cpu-scalar")]
    CpuScalar,
    /// The WGSL compute shader.
    #[serde(rename = "gpu")]
    Gpu,
}

impl Backend {
    /// Every backend, in the order reports list them.
    pub const ALL: [Backend; 5] = [
        Backend::Auto,
        Backend::CpuF64,
        Backend::CpuF32,
        Backend::CpuScalar,
        Backend::Gpu,
    ];

    /// Its name in flags, tables and JSON (`cpu` is accepted for `cpu-f64`).
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::CpuF64 => "cpu-f64",
            Backend::CpuF32 => "cpu-f32",
            Backend::CpuScalar => "cpu-scalar",
            Backend::Gpu => "gpu",
        }
    }

    /// True when this build has the backend (the GPU needs the `gpu` feature).
    pub fn available(self) -> bool {
        self != Backend::Gpu || cfg!(feature = "gpu")
    }

    /// True for the backends that compute in f32.
    pub fn is_f32(self) -> bool {
        matches!(self, Backend::CpuF32 | Backend::Gpu)
    }

    /// The evaluator of a batch of candidates over the whole of `sc`, on `threads` CPU
    /// threads (0: all cores; the GPU ignores it).
    pub fn batch(self, sc: &Scenario, threads: usize) -> Result<Box<dyn Evaluator>> {
        match self {
            Backend::CpuF64 => Ok(Box::new(CpuEvaluator::<f64>::new(sc, threads)?)),
            Backend::CpuF32 => Ok(Box::new(CpuEvaluator::<f32>::new(sc, threads)?)),
            Backend::CpuScalar => Ok(Box::new(CpuEvaluator::<f64>::scalar(sc, threads)?)),
            Backend::Gpu => gpu::batch(sc),
            Backend::Auto => auto(|| gpu::batch(sc), || Backend::CpuF64.batch(sc, threads)),
        }
    }

    /// The evaluator of a batch of candidates in every one of `members` at once (population ×
    /// members as one batch: one parallel loop on the CPU, one dispatch on the GPU).
    pub fn members(self, members: &[Scenario], threads: usize) -> Result<Box<dyn MemberEvaluator>> {
        match self {
            Backend::CpuF64 => Ok(Box::new(CpuEnsemble::<f64>::new(members, threads)?)),
            Backend::CpuF32 => Ok(Box::new(CpuEnsemble::<f32>::new(members, threads)?)),
            Backend::CpuScalar => Err(Error::Invalid(
                "the cpu-scalar backend has no ensemble path: use cpu-f64 (the same f64 model in \
                 SIMD lanes)"
                    .into(),
            )),
            Backend::Gpu => gpu::members(members),
            Backend::Auto => auto(
                || gpu::members(members),
                || Backend::CpuF64.members(members, threads),
            ),
        }
    }

    /// The evaluator of a tune: `sc` alone, or the members of `ensemble` drawn around it and
    /// scored as one batch, their costs aggregated on the host (docs/model.md §5).
    pub fn tune(
        self,
        sc: &Scenario,
        ensemble: Option<&EnsembleSpec>,
        threads: usize,
    ) -> Result<TuneEvaluator> {
        match ensemble {
            Some(e) => {
                e.aggregate.validate()?;
                let members = e.draw(sc, e.members, e.seed)?;
                Ok(TuneEvaluator::Ensemble(
                    self.members(&members, threads)?,
                    e.aggregate,
                ))
            }
            None => Ok(TuneEvaluator::Scenario(self.batch(sc, threads)?)),
        }
    }

    /// The members of `ensemble` drawn around `sc`, scored as one batch and aggregated: the
    /// evaluator of a robust tune, as its own type for callers that read the members' results
    /// beside the aggregate ([`EnsembleEvaluator::evaluate_with_members`]).
    pub fn ensemble(
        self,
        sc: &Scenario,
        ensemble: &EnsembleSpec,
        threads: usize,
    ) -> Result<EnsembleEvaluator> {
        let members = ensemble.draw(sc, ensemble.members, ensemble.seed)?;
        let backend = self.members(&members, threads)?;
        EnsembleEvaluator::new(backend, ensemble.aggregate)
    }

    /// The evaluator of receding horizons (docs/model.md §8): until its first
    /// [`Horizon::retarget`] candidates run `sc` from t = 0 over its whole length.
    pub fn horizon(self, sc: &Scenario, threads: usize) -> Result<Box<dyn Horizon>> {
        match self {
            Backend::CpuF64 => Ok(Box::new(HorizonEvaluator::<f64>::for_scenario(
                sc, threads,
            )?)),
            Backend::CpuF32 => Ok(Box::new(HorizonEvaluator::<f32>::for_scenario(
                sc, threads,
            )?)),
            Backend::CpuScalar => {
                let p = crate::sim::SimParams::<f64>::new(sc)?;
                let run = crate::sim::Run::start(&p);
                let steps = p.steps;
                Ok(Box::new(HorizonEvaluator::<f64>::scalar(
                    p, &run, steps, threads,
                )?))
            }
            Backend::Gpu => gpu::horizon(sc),
            Backend::Auto => auto(|| gpu::horizon(sc), || Backend::CpuF64.horizon(sc, threads)),
        }
    }
}

/// Where each voyage of an `adapt --voyages` run gets its horizon evaluator (docs/model.md
/// §8.8): on the CPU every voyage its own, one thread each; on a GPU one kernel shared by every
/// voyage, a generation of all of them in one dispatch.
pub enum VoyageHorizons {
    /// Each voyage its own CPU horizon evaluator on one thread.
    PerVoyage(Backend),
    /// Every voyage's horizons batched on one GPU.
    #[cfg(feature = "gpu")]
    Batched(std::sync::Arc<super::gpu::GpuVoyageHorizons>),
}

impl VoyageHorizons {
    /// Voyage `index` (the scenario `voyage`)'s horizon evaluator.
    #[cfg_attr(
        not(feature = "gpu"),
        allow(
            unused_variables,
            reason = "only the GPU batch tells voyages apart by index"
        )
    )]
    pub fn voyage(&self, index: usize, voyage: &Scenario) -> Result<Box<dyn Horizon>> {
        match self {
            VoyageHorizons::PerVoyage(backend) => backend.horizon(voyage, 1),
            #[cfg(feature = "gpu")]
            VoyageHorizons::Batched(shared) => Ok(Box::new(shared.voyage(index)?)),
        }
    }

    /// Where the horizons run, for reports.
    pub fn describe(&self) -> String {
        match self {
            VoyageHorizons::PerVoyage(backend) => {
                format!("{backend} horizons, each voyage on its own thread")
            }
            #[cfg(feature = "gpu")]
            VoyageHorizons::Batched(shared) => shared.describe(),
        }
    }

    /// Whether the voyages must all sail at once: a batch is as wide as the voyages sailing.
    pub fn batched(&self) -> bool {
        !matches!(self, VoyageHorizons::PerVoyage(_))
    }
}

impl Backend {
    /// The horizon evaluators of `voyages`, each voyage re-tuning on its own thread with `pop`
    /// candidates a generation: CPU backends give each voyage its own; the GPU (or `auto`
    /// finding one) batches them all, so `voyages.len() × pop` lanes are checked against
    /// [`super::MAX_BATCH_RUNS`] before the device opens (`auto` then falls back to the CPU).
    pub fn voyages(self, voyages: &[Scenario], pop: usize) -> Result<VoyageHorizons> {
        let batched = || {
            super::check_batch_runs(
                "--pop",
                pop,
                voyages.len(),
                "voyages",
                &format!(
                    "voyages x NP at most {} lanes a batch: a generation of every voyage is \
                     one GPU batch, each lane's result held on the host until it returns; a \
                     CPU backend re-tunes each voyage on its own",
                    super::MAX_BATCH_RUNS
                ),
            )?;
            gpu::voyages(voyages)
        };
        match self {
            Backend::Gpu => batched(),
            Backend::Auto => auto(batched, || Ok(VoyageHorizons::PerVoyage(Backend::CpuF64))),
            cpu => Ok(VoyageHorizons::PerVoyage(cpu)),
        }
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Backend {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        if s == "cpu" {
            return Ok(Backend::CpuF64);
        }
        Backend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| {
                Error::unknown(
                    "backend",
                    s,
                    &["auto", "cpu", "cpu-f64", "cpu-f32", "cpu-scalar", "gpu"],
                )
            })
    }
}

/// The backend kind of an evaluator's description (`cpu-f64`, `cpu-f32`, `cpu-scalar`,
/// `gpu`): the first word of [`Evaluator::describe`] that names one, so an ensemble ("ensemble
/// of 16 on cpu-f32 …") gives its members' kind; what checkpoint digests record. A description
/// that names none gives its first word.
pub fn kind_of(describe: &str) -> &str {
    let names_a_kind = |w: &&str| {
        Backend::ALL
            .iter()
            .any(|b| *b != Backend::Auto && b.name() == *w)
    };
    let mut words = describe.split_whitespace();
    words
        .clone()
        .find(names_a_kind)
        .or_else(|| words.next())
        .unwrap_or(describe)
}

/// One validation for every backend: an evaluator described as `describe` that computes in
/// f32 (cpu-f32, the GPU, or an ensemble on either) must be able to hold every one of
/// `values` — magnitudes within f32's normal range or zero — or the run would turn them into
/// infinities or zeros mid-way. Refused up front naming `field[i]` and the range.
pub fn check_values(describe: &str, field: &str, values: &[f64]) -> Result<()> {
    let Some(kind) = describe
        .split_whitespace()
        .find(|w| *w == "cpu-f32" || *w == "gpu")
    else {
        return Ok(());
    };
    let (lo, hi) = (f64::from(f32::MIN_POSITIVE), f64::from(f32::MAX));
    for (i, &v) in values.iter().enumerate() {
        let a = v.abs();
        if a > hi || (a != 0.0 && a < lo) {
            return Err(Error::field(
                format!("{field}[{i}]"),
                v,
                format!(
                    "0 or a magnitude from {lo:e} to {hi:e}: the {kind} backend computes in \
                     f32 (--backend cpu keeps f64)"
                ),
            ));
        }
    }
    Ok(())
}

/// The `auto` rule (module doc).
fn auto<T>(gpu: impl FnOnce() -> Result<T>, cpu: impl FnOnce() -> Result<T>) -> Result<T> {
    match gpu::real_adapter() {
        Ok(()) => match gpu() {
            Ok(backend) => return Ok(backend),
            Err(e) => crate::numerics::say!("note: {e}; using the CPU backend (f64)"),
        },
        Err(Some(reason)) => crate::numerics::say!("note: {reason}; using the CPU backend (f64)"),
        Err(None) => {}
    }
    cpu()
}

#[cfg(feature = "gpu")]
mod gpu {
    use super::super::gpu::{
        probe, GpuEnsemble, GpuEvaluator, GpuHorizonEvaluator, GpuVoyageHorizons,
    };
    use super::{Evaluator, Horizon, MemberEvaluator, Result, Scenario};

    pub(super) fn batch(sc: &Scenario) -> Result<Box<dyn Evaluator>> {
        Ok(Box::new(GpuEvaluator::new(sc)?))
    }

    pub(super) fn members(members: &[Scenario]) -> Result<Box<dyn MemberEvaluator>> {
        Ok(Box::new(GpuEnsemble::new(members)?))
    }

    pub(super) fn horizon(sc: &Scenario) -> Result<Box<dyn Horizon>> {
        Ok(Box::new(GpuHorizonEvaluator::new(sc)?))
    }

    pub(super) fn voyages(voyages: &[Scenario]) -> Result<super::VoyageHorizons> {
        Ok(super::VoyageHorizons::Batched(std::sync::Arc::new(
            GpuVoyageHorizons::new(voyages)?,
        )))
    }

    /// `Ok` when a real GPU adapter exists, else why not.
    pub(super) fn real_adapter() -> std::result::Result<(), Option<String>> {
        match probe() {
            Some(a) if !a.is_software() => Ok(()),
            Some(a) => Err(Some(format!(
                "{} is a CPU-emulated adapter; --backend gpu uses it",
                a.describe()
            ))),
            None => Err(Some("no GPU adapter found".into())),
        }
    }
}

#[cfg(not(feature = "gpu"))]
mod gpu {
    use super::{Error, Evaluator, Horizon, MemberEvaluator, Result, Scenario};

    fn missing<T>() -> Result<T> {
        Err(Error::Invalid(
            "--backend gpu: this detune was built without the `gpu` feature (rebuild with \
             `cargo build --release --features gpu`, or use --backend cpu)"
                .into(),
        ))
    }

    pub(super) fn batch(_: &Scenario) -> Result<Box<dyn Evaluator>> {
        missing()
    }

    pub(super) fn members(_: &[Scenario]) -> Result<Box<dyn MemberEvaluator>> {
        missing()
    }

    pub(super) fn horizon(_: &Scenario) -> Result<Box<dyn Horizon>> {
        missing()
    }

    pub(super) fn voyages(_: &[Scenario]) -> Result<super::VoyageHorizons> {
        missing()
    }

    /// A build without the GPU backend has no adapter to report.
    pub(super) fn real_adapter() -> std::result::Result<(), Option<String>> {
        Err(None)
    }
}

#[cfg(test)]
mod tests {
    use super::kind_of;

    #[test]
    fn an_ensembles_kind_is_its_members() {
        assert_eq!(kind_of("cpu-f32 lanes (2 threads)"), "cpu-f32");
        assert_eq!(kind_of("ensemble of 16 on gpu (llvmpipe, Vulkan)"), "gpu");
        assert_eq!(
            kind_of("ensemble of 3 on cpu-f64 (1 threads) on 3 MPI ranks"),
            "cpu-f64"
        );
        assert_eq!(kind_of("something else"), "something");
    }
}

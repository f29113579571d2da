//! Many voyages' receding horizons in one dispatch (docs/model.md §8.8): each voyage re-tunes
//! on its own thread with its own optimiser, but a generation's candidates of every voyage go
//! to the GPU together, as lanes of one batch whose scenarios are the voyages' horizons.
//!
//! Voyages of one `adapt --voyages` run share the settings, so they make the same calls in the
//! same order (retarget, then one evaluation per generation): a batch waits until every voyage
//! still sailing has submitted its generation and is then dispatched by the thread that
//! completed it. A lane's result depends on its own genome and scenario alone, so a voyage's
//! outcome is the one it gets alone on a [`super::GpuHorizonEvaluator`], bit for bit, whatever
//! else shares the batch.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use super::context::{GpuContext, GpuDevice};
use super::layout::{self, Leg, Params, MAX_LEGS};
use super::{pack_genomes, AdapterSummary, GpuError};
use crate::eval::{Evaluator, Horizon};
use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sim::{Run, SimParams};

/// The horizons of many voyages on one GPU, handed out one per voyage ([`Self::voyage`]).
#[derive(Debug)]
pub struct GpuVoyageHorizons {
    state: Mutex<Batch>,
    done: Condvar,
    adapter: AdapterSummary,
}

#[derive(Debug)]
struct Batch {
    context: GpuContext,
    /// One params block per voyage and its legs, as the context holds them once uploaded.
    blocks: Vec<Params>,
    legs: Vec<Leg>,
    /// Whether `blocks` or `legs` changed since the last upload.
    stale: bool,
    /// Each voyage's horizon constants (its cost's step count and length).
    params: Vec<SimParams<f32>>,
    /// Voyages holding a handle.
    sailing: usize,
    /// Each voyage's submitted generation, waiting for the batch.
    waiting: Vec<Option<Vec<f64>>>,
    /// Each voyage's results, or the error its batch met (`None`: a stop request), until it
    /// collects them.
    results: Vec<Option<std::result::Result<Vec<CostSummary>, Option<String>>>>,
    /// Batches dispatched so far.
    batches: u64,
}

impl GpuVoyageHorizons {
    /// Opens the preferred adapter and compiles the kernel once for every voyage of
    /// `voyages`; until its first retarget, voyage i's candidates run it from t = 0.
    pub fn new(voyages: &[Scenario]) -> Result<Self> {
        Self::with_device(GpuDevice::request()?, voyages)
    }

    /// As [`GpuVoyageHorizons::new`], on a device the caller opened.
    pub fn with_device(gpu: GpuDevice, voyages: &[Scenario]) -> Result<Self> {
        if voyages.is_empty() {
            return Err(Error::field("--voyages", 0, "at least 1 voyage"));
        }
        let mut blocks = Vec::with_capacity(voyages.len());
        let mut legs = Vec::with_capacity(voyages.len() * MAX_LEGS);
        let mut params = Vec::with_capacity(voyages.len());
        for voyage in voyages {
            let p = SimParams::<f32>::new(voyage)?;
            let (block, block_legs) = layout::pack_params(&p)?;
            blocks.push(block);
            legs.extend(block_legs);
            params.push(p);
        }
        let adapter = gpu.summary().clone();
        let context = GpuContext::new(gpu, &blocks, &legs)?;
        let n = voyages.len();
        Ok(GpuVoyageHorizons {
            state: Mutex::new(Batch {
                context,
                blocks,
                legs,
                stale: false,
                params,
                sailing: 0,
                waiting: vec![None; n],
                results: vec![None; n],
                batches: 0,
            }),
            done: Condvar::new(),
            adapter,
        })
    }

    /// Voyage `index`'s horizon evaluator. Batches wait for every handle alive, so a voyage
    /// takes its handle when it starts re-tuning and drops it when it stops.
    pub fn voyage(self: &Arc<Self>, index: usize) -> Result<VoyageHorizon> {
        let mut batch = self.lock();
        if index >= batch.params.len() {
            return Err(Error::field(
                "voyage",
                index,
                format!("0 to {}", batch.params.len() - 1),
            ));
        }
        batch.sailing += 1;
        Ok(VoyageHorizon {
            shared: Arc::clone(self),
            index,
        })
    }

    /// Where the horizons run, for reports.
    pub fn describe(&self) -> String {
        format!(
            "gpu horizons of every voyage in one batch ({})",
            self.adapter
        )
    }

    /// Batches dispatched so far (each one submission, split only where a dispatch's limits
    /// require).
    pub fn batches(&self) -> u64 {
        self.lock().batches
    }

    fn lock(&self) -> MutexGuard<'_, Batch> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Dispatches the batch if every voyage still sailing has submitted, and wakes them.
    fn dispatch_if_complete(&self, batch: &mut Batch) {
        let submitted = batch.waiting.iter().filter(|w| w.is_some()).count();
        if submitted == 0 || submitted < batch.sailing {
            return;
        }
        // A panic in the dispatch would leave the other voyages waiting on a poisoned batch, or
        // abort the process when the unwinding handle's drop dispatched again: it is an error
        // for every voyage of the batch instead.
        let outcome = super::error::panic_as_error(
            || batch.run(),
            |why| Error::Runtime(format!("the voyages' GPU batch panicked: {why}")),
        );
        let voyages: Vec<usize> = (0..batch.waiting.len())
            .filter(|&i| batch.waiting[i].take().is_some())
            .collect();
        match outcome {
            Ok(mut per_voyage) => {
                for (i, summaries) in voyages.into_iter().zip(per_voyage.drain(..)) {
                    batch.results[i] = Some(Ok(summaries));
                }
            }
            Err(e) => {
                let error = (!matches!(e, Error::Cancelled)).then(|| e.to_string());
                for i in voyages {
                    batch.results[i] = Some(Err(error.clone()));
                }
            }
        }
        batch.batches += 1;
        self.done.notify_all();
    }
}

impl Batch {
    /// One dispatch of every submitted generation, each voyage's lanes in its own scenario;
    /// the summaries per submitting voyage, in voyage order.
    fn run(&mut self) -> Result<Vec<Vec<CostSummary>>> {
        if self.stale {
            self.context.set_scenarios(&self.blocks, &self.legs)?;
            self.stale = false;
        }
        let mut lanes = Vec::new();
        let mut counts = Vec::new();
        for (i, genomes) in self.waiting.iter().enumerate() {
            let Some(genomes) = genomes else { continue };
            let scenario =
                u32::try_from(i).map_err(|_| GpuError::Input(format!("voyage {i} exceeds u32")))?;
            let rows = pack_genomes(genomes)?;
            counts.push((i, rows.len()));
            lanes.extend(rows.into_iter().map(|g| layout::Genome { scenario, ..g }));
        }
        let (results, _) = self.context.run(&lanes, None)?;
        let mut results = results.iter();
        Ok(counts
            .into_iter()
            .map(|(i, rows)| {
                let c = &self.params[i].cost;
                results
                    .by_ref()
                    .take(rows)
                    .map(|r| {
                        layout::totals_of(r).summary(c.steps, f64::from(c.runaway_track), c.dt)
                    })
                    .collect()
            })
            .collect())
    }
}

/// One voyage's view of [`GpuVoyageHorizons`]: a [`Horizon`] whose evaluations wait for the
/// other voyages' and go to the GPU with them.
#[derive(Debug)]
pub struct VoyageHorizon {
    shared: Arc<GpuVoyageHorizons>,
    index: usize,
}

impl Evaluator for VoyageHorizon {
    fn describe(&self) -> String {
        self.shared.describe()
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        super::check_batch(genomes, out)?;
        let shared = &self.shared;
        let mut batch = shared.lock();
        batch.waiting[self.index] = Some(genomes.to_vec());
        shared.dispatch_if_complete(&mut batch);
        loop {
            if let Some(result) = batch.results[self.index].take() {
                let summaries = result.map_err(|e| e.map_or(Error::Cancelled, Error::Runtime))?;
                out.copy_from_slice(&summaries);
                return Ok(());
            }
            batch = shared.done.wait(batch).unwrap_or_else(|p| p.into_inner());
        }
    }

    fn device_counters(&self) -> Option<crate::eval::DeviceCounters> {
        let batch = self.shared.lock();
        Some(crate::eval::DeviceCounters {
            dispatches: batch.context.dispatches(),
            kernel_seconds: batch.context.kernel_seconds(),
        })
    }
}

impl Horizon for VoyageHorizon {
    fn retarget(
        &mut self,
        model: &SimParams<f64>,
        run: &Run<f64>,
        horizon_steps: usize,
    ) -> Result<()> {
        let (params, block, legs) =
            super::horizon::pack_horizon_block(&model.cast(), &run.cast(), horizon_steps)?;
        let mut batch = self.shared.lock();
        batch.blocks[self.index] = block;
        batch.legs[self.index * MAX_LEGS..(self.index + 1) * MAX_LEGS].copy_from_slice(&legs);
        batch.params[self.index] = params;
        batch.stale = true;
        Ok(())
    }
}

impl Drop for VoyageHorizon {
    /// A voyage that stops re-tuning no longer holds up the others' batch.
    fn drop(&mut self) {
        let shared = &self.shared;
        let mut batch = shared.lock();
        batch.sailing -= 1;
        batch.waiting[self.index] = None;
        shared.dispatch_if_complete(&mut batch);
    }
}

//! The GPU backend: one WGSL compute pass evaluates a whole DE generation.
//!
//! Each invocation of the kernel (`shaders/*.wgsl`, assembled by [`kernel`]) integrates one
//! ship with its ISMC over the whole run — the same MMG model with wind, waves and current, the
//! same path projection, controller, steering gear, RK4 step and cost update as the CPU's `f32`
//! path, function for function — and writes its lane's raw cost totals. The host turns those
//! into [`CostSummary`]s with the same [`crate::model::cost::CostTotals::summary`] as every backend, so
//! J, feasibility, violation and the metrics are defined once.
//!
//! [`GpuEvaluator`] implements [`Evaluator`], the seam the optimiser sees. Its constructor never
//! panics: with no adapter it returns an error, and [`probe`] answers cheaply whether an
//! adapter exists, so `--backend auto` can fall back to the CPU. Design, layout, the divergence
//! rule and the measured agreement with the CPU are in `docs/gpu.md`.

pub mod context;
mod ensemble;
mod error;
pub mod horizon;
pub mod kernel;
pub mod layout;
pub mod vendor;
mod voyages;

pub use context::{
    adapter_list, choose_adapter, GpuContext, GpuDevice, RecordRequest, ADAPTER_ENV,
};
pub use ensemble::GpuEnsemble;
pub use error::GpuError;
pub use horizon::GpuHorizonEvaluator;
pub use kernel::{ChatterSum, KernelOptions, KernelVariant, LegLoads, ParamsMemory, Rk4Sums};
pub use layout::{Genome, LaneResult, TraceRecord};
pub use voyages::{GpuVoyageHorizons, VoyageHorizon};

use crate::eval::{Evaluator, GENES};
use crate::model::cost::{CostSummary, CostTotals};
use crate::numerics::error::Result;
use crate::numerics::real::Real;
use crate::scenario::Scenario;
use crate::sim::SimParams;

/// What an adapter is, for logs and reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    /// Adapter name (`llvmpipe (LLVM 15.0.6, 256 bits)`, `NVIDIA H100 80GB HBM3`).
    pub name: String,
    /// Backend (`Vulkan`, `Metal`, `Dx12`, `Gl`).
    pub backend: String,
    /// Device type (`DiscreteGpu`, `IntegratedGpu`, `Cpu` for software rasterisers, ...).
    pub device_type: String,
    /// Driver name and version, where the backend reports them.
    pub driver: String,
    /// PCI vendor id (0x10de NVIDIA, 0x1002 AMD, 0x8086 Intel, 0x10005 Mesa's software
    /// drivers), which picks the measured workgroup size ([`vendor`]).
    pub vendor: u32,
}

impl AdapterSummary {
    /// The summary of wgpu's adapter info.
    pub fn of(info: &wgpu::AdapterInfo) -> Self {
        let driver = [info.driver.as_str(), info.driver_info.as_str()]
            .iter()
            .filter(|s| !s.is_empty())
            .copied()
            .collect::<Vec<_>>()
            .join(" ");
        AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver,
            vendor: info.vendor,
        }
    }

    /// Name, backend and device type, e.g. `llvmpipe (LLVM 15.0.6, 256 bits), Vulkan, Cpu`.
    pub fn describe(&self) -> String {
        format!("{}, {}, {}", self.name, self.backend, self.device_type)
    }

    /// True for a CPU-emulated adapter (lavapipe, WARP, SwiftShader): timings on it say nothing
    /// about a GPU.
    pub fn is_software(&self) -> bool {
        self.device_type == format!("{:?}", wgpu::DeviceType::Cpu)
    }
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}, {}", self.name, self.backend)
    }
}

/// The adapter the GPU backend would use, or `None` when there is none. Opens no device and
/// compiles nothing; never panics.
pub fn probe() -> Option<AdapterSummary> {
    context::probe_adapter()
}

/// Converts a flat row-major batch of 6-gene genomes to the GPU layout, all in scenario 0.
/// Genes are rounded to `f32` exactly as the CPU `f32` backend rounds them
/// ([`Real::from_f64`]); a gene that is not finite in `f32` is an error, since the kernel may
/// assume finite arithmetic.
pub fn pack_genomes(genomes: &[f64]) -> std::result::Result<Vec<Genome>, GpuError> {
    if !genomes.len().is_multiple_of(GENES) {
        return Err(GpuError::Input(format!(
            "a batch of {} numbers is not a whole number of {GENES}-gene genomes",
            genomes.len()
        )));
    }
    genomes
        .chunks_exact(GENES)
        .enumerate()
        .map(|(row, g)| {
            let k: [f32; GENES] = std::array::from_fn(|i| f32::from_f64(g[i]));
            if let Some(i) = k.iter().position(|x| !x.is_finite()) {
                return Err(GpuError::Input(format!(
                    "genome {row} gene k{i} = {} is not a finite f32",
                    g[i]
                )));
            }
            Ok(Genome {
                k0: k[0],
                k1: k[1],
                k2: k[2],
                k3: k[3],
                k4: k[4],
                k5: k[5],
                scenario: 0,
                pad0: 0,
            })
        })
        .collect()
}

/// Refuses a batch whose genes do not make one genome per result slot.
fn check_batch(genomes: &[f64], out: &[CostSummary]) -> std::result::Result<(), GpuError> {
    if genomes.len() == out.len() * GENES {
        return Ok(());
    }
    Err(GpuError::Input(format!(
        "{} genes for {} results: expected {GENES} genes per result",
        genomes.len(),
        out.len()
    )))
}

/// Evaluates ISMC genomes on a GPU, one lane per genome, one dispatch per batch (split only
/// when the batch exceeds what one dispatch can hold).
#[derive(Debug)]
pub struct GpuEvaluator {
    context: GpuContext,
    params: SimParams<f32>,
}

impl GpuEvaluator {
    /// Opens the preferred adapter and prepares `scenario` on it.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        let gpu = GpuDevice::request()?;
        Self::with_device(gpu, scenario)
    }

    /// Prepares `scenario` on a device the caller opened (tests inject theirs).
    pub fn with_device(gpu: GpuDevice, scenario: &Scenario) -> Result<Self> {
        let voyage = crate::sim::voyage::Voyage::<f32>::new(scenario)?;
        let (blocks, legs) = layout::pack_voyage(&voyage, 0)?;
        let context = GpuContext::new(gpu, &blocks, &legs)?;
        let params = voyage.first().clone();
        Ok(GpuEvaluator { context, params })
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterSummary {
        self.context.device().summary()
    }

    /// The `f32` parameters the kernel was given (those of the CPU `f32` backend).
    pub fn params(&self) -> &SimParams<f32> {
        &self.params
    }

    /// The kernel context (dispatch limits, device).
    pub fn context_mut(&mut self) -> &mut GpuContext {
        &mut self.context
    }

    fn summary_of(&self, totals: &CostTotals) -> CostSummary {
        let c = &self.params.cost;
        totals.summary(c.steps, f64::from(c.runaway_track), c.dt)
    }

    /// The raw cost totals of every genome (row-major, 6 genes each).
    pub fn evaluate_totals(&mut self, genomes: &[f64]) -> Result<Vec<CostTotals>> {
        let packed = pack_genomes(genomes)?;
        let (lanes, _) = self.context.run(&packed, None)?;
        Ok(lanes.iter().map(layout::totals_of).collect())
    }

    /// Evaluates `genomes` and records the first `lanes` lanes for `steps` steps: one
    /// [`TraceRecord`] per sample k = 0..=steps (rows whose `valid` is 0 were not reached).
    pub fn evaluate_traced(
        &mut self,
        genomes: &[f64],
        lanes: usize,
        steps: usize,
    ) -> Result<(Vec<CostSummary>, Vec<Vec<TraceRecord>>)> {
        let packed = pack_genomes(genomes)?;
        // The run's own length: for a horizon (`GpuHorizonEvaluator`) the horizon's, not the
        // absolute last step.
        let steps = steps.min(self.params.cost.steps);
        let (results, rows) = self
            .context
            .run(&packed, Some(RecordRequest { lanes, steps }))?;
        let summaries = results
            .iter()
            .map(|r| self.summary_of(&layout::totals_of(r)))
            .collect();
        let traces = if rows.is_empty() {
            Vec::new()
        } else {
            rows.chunks(steps + 1)
                .map(<[TraceRecord]>::to_vec)
                .collect()
        };
        Ok((summaries, traces))
    }
}

impl Evaluator for GpuEvaluator {
    fn describe(&self) -> String {
        format!("gpu ({})", self.adapter())
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        check_batch(genomes, out)?;
        let totals = self.evaluate_totals(genomes)?;
        for (slot, t) in out.iter_mut().zip(&totals) {
            *slot = self.summary_of(t);
        }
        Ok(())
    }

    fn device_counters(&self) -> Option<crate::eval::DeviceCounters> {
        Some(crate::eval::DeviceCounters {
            dispatches: self.context.dispatches(),
            kernel_seconds: self.context.kernel_seconds(),
        })
    }
}

//! The serialisable report of one `detune bench` run and its JSON and text forms, apart from
//! the measuring that fills it.

use serde::Serialize;

use super::opcount::OpCounts;
use crate::numerics::error::{Error, Result};

/// The table's line under the rows of a bench a stop request ended (plain and cluster).
pub(super) const INTERRUPTED_LINE: &str =
    "interrupted: a stop request ended the bench after these rows; the rest were not measured\n";

/// One measured backend × population × thread count.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// Backend name.
    pub backend: &'static str,
    /// Population NP (candidates per batch).
    pub pop: usize,
    /// Ensemble members each candidate runs in (1: the single paper scenario); a batch is
    /// NP × members runs.
    pub members: usize,
    /// Threads the evaluator ran on.
    pub threads: usize,
    /// Simulated duration per run [s].
    pub duration_s: f64,
    /// Steps per run N.
    pub steps: usize,
    /// NP × members × N / median generation time.
    pub instance_steps_per_s: f64,
    /// Median wall time of one generation (one batch evaluation) [s].
    pub generation_s: f64,
    /// Fastest timed generation [s].
    pub generation_min_s: f64,
    /// Slowest timed generation [s].
    pub generation_max_s: f64,
    /// (max − min) / median of the timed generations [%].
    pub spread_pct: f64,
    /// Timed generations.
    pub reps: usize,
    /// The optimiser's own time per candidate [µs] (median no-op generation / NP).
    pub de_overhead_us: f64,
    /// Process peak resident memory after this row [MiB] (VmHWM; grows monotonically).
    pub peak_rss_mib: Option<f64>,
    /// Model flops per second (instance-steps/s × flops per instance-step).
    pub gflops: f64,
    /// `gflops` over the measured FMA peak of this precision on the same threads.
    pub ceiling_fraction: f64,
    /// Instance-steps/s over the scalar f64 reference's (all threads).
    pub speedup_vs_scalar: Option<f64>,
    /// Instance-steps/s over the same backend's one-thread row at this population.
    pub speedup_vs_1_thread: Option<f64>,
    /// Median time of the kernel alone per generation [s], from GPU timestamp queries (absent
    /// on the CPU and on adapters without timestamps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kernel_generation_s: Option<f64>,
    /// NP × members × N / `kernel_generation_s`: the kernel's own rate, without uploads,
    /// read-back and host work.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kernel_instance_steps_per_s: Option<f64>,
    /// Kernel dispatches per generation on a GPU (one, unless the batch is split by the
    /// device's limits or in time, `DETUNE_GPU_STEPS_PER_DISPATCH`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dispatches_per_generation: Option<f64>,
}

/// The FMA peak of this CPU [GFLOP/s] (an FMA counts 2 flops).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Ceiling {
    /// `f64x4` FMA chains on all bench threads.
    pub f64_gflops: f64,
    /// `f32x8` FMA chains on all bench threads.
    pub f32_gflops: f64,
    /// `f64x4` on one thread.
    pub f64_gflops_1_thread: f64,
    /// `f32x8` on one thread.
    pub f32_gflops_1_thread: f64,
    /// What was run.
    pub kernel: &'static str,
}

impl Ceiling {
    /// Each peak the higher of the two measurements.
    pub fn max(&self, other: &Ceiling) -> Ceiling {
        Ceiling {
            f64_gflops: self.f64_gflops.max(other.f64_gflops),
            f32_gflops: self.f32_gflops.max(other.f32_gflops),
            f64_gflops_1_thread: self.f64_gflops_1_thread.max(other.f64_gflops_1_thread),
            f32_gflops_1_thread: self.f32_gflops_1_thread.max(other.f32_gflops_1_thread),
            kernel: self.kernel,
        }
    }

    /// The peak a row of that precision and thread count is measured against.
    pub fn peak(&self, f32: bool, one_thread: bool) -> f64 {
        match (f32, one_thread) {
            (false, false) => self.f64_gflops,
            (false, true) => self.f64_gflops_1_thread,
            (true, false) => self.f32_gflops,
            (true, true) => self.f32_gflops_1_thread,
        }
    }
}

/// Everything one `detune bench` run measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// CPU model and core count.
    pub device: Device,
    /// The GPU the `gpu` rows ran on, when they ran.
    pub gpu: Option<GpuInfo>,
    /// The commit of the binary (`host::commit`), or "unknown".
    pub commit: String,
    /// Cargo profile: `debug` (debug assertions on) or `release`.
    pub profile: &'static str,
    /// SIMD features the binary was compiled for (x86-64-v3 by `.cargo/config.toml`).
    pub target_features: String,
    /// UTC start time, ISO 8601.
    pub date: String,
    /// Scenario measured.
    pub scenario: String,
    /// How the default duration was chosen.
    pub duration_rule: String,
    /// The measured rows.
    pub rows: Vec<BenchRow>,
    /// The scalar f64 reference: instance-steps/s on all threads.
    pub scalar_reference: Option<ScalarReference>,
    /// The FMA peak.
    pub ceiling: Ceiling,
    /// Operation count of one instance-step.
    pub op_counts: OpCounts,
    /// Flops of one instance-step in f64 and f32 (the lanes' transcendental implementations).
    pub flops_per_step: [f64; 2],
    /// Backends skipped, and why.
    pub notes: Vec<String>,
    /// True when a stop request (Ctrl-C, SIGTERM) ended the measuring: `rows` are those
    /// finished before it, and the rows after them were not measured.
    pub interrupted: bool,
}

/// The adapter of the `gpu` rows.
#[derive(Debug, Clone, Serialize)]
pub struct GpuInfo {
    /// Name, backend and device type (`NVIDIA H100 80GB HBM3, Vulkan, DiscreteGpu`).
    pub adapter: String,
    /// The adapter's PCI vendor id (4318 = 0x10de NVIDIA), the key of the measured workgroup
    /// sizes (`eval::gpu::vendor`).
    pub vendor: u32,
    /// Invocations per workgroup (`DETUNE_GPU_WORKGROUP_SIZE`, else the vendor's measured
    /// default, else 64).
    pub workgroup_size: u32,
    /// Where `workgroup_size` came from (`generic default: nothing measured for NVIDIA,
    /// vendor 0x10de`).
    pub workgroup_origin: String,
    /// Where the single-scenario rows read their params, `uniform` or `storage`
    /// (`DETUNE_GPU_PARAMS` forces one; ensembles of more members than a uniform holds use
    /// storage).
    pub params_memory: &'static str,
    /// How the kernel forms the chattering measure, `full`, `blocks` or `running`
    /// (`DETUNE_GPU_WINDOW`; docs/gpu.md §The chattering window).
    pub chatter_sum: &'static str,
    /// When the RK4 step adds k2 + k3, `end` or `early` (`DETUNE_GPU_RK4`; docs/gpu.md §Live
    /// registers).
    pub rk4_sums: &'static str,
    /// Where each use of the active leg gets it, `held` or `at-use` (`DETUNE_GPU_LEG`;
    /// docs/gpu.md §Live registers).
    pub leg_loads: &'static str,
    /// Whether the device rounds WGSL `fma` once, as the CPU paths do
    /// ([`crate::eval::gpu::GpuDevice::fuses_fma`]; llvmpipe does not).
    pub fused_fma: bool,
    /// Whether the device has timestamp queries, so the `gpu` rows time the kernel alone
    /// (`kernel_generation_s`).
    pub timestamps: bool,
}

/// The scalar reference measurement.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ScalarReference {
    /// Rows per batch.
    pub pop: usize,
    /// Threads.
    pub threads: usize,
    /// Simulated duration [s].
    pub duration_s: f64,
    /// Instance-steps per second (median generation).
    pub instance_steps_per_s: f64,
}

/// The machine.
#[derive(Debug, Clone, Serialize)]
pub struct Device {
    /// CPU model (`/proc/cpuinfo`).
    pub cpu: String,
    /// Logical cores available to this process.
    pub cores: usize,
    /// CPU family and model (`/proc/cpuinfo`), where given.
    pub family: Option<u32>,
    /// See `family`.
    pub model: Option<u32>,
    /// The core these name, where known (AMD: "Zen 3", "Zen 4", …).
    pub core: Option<&'static str>,
    /// Whether the CPU runs AVX-512 (this build may not use it: `target_features` says).
    pub avx512: bool,
}

impl Device {
    /// The CPU as a report names it: model name, core or family/model, AVX-512, cores.
    pub fn describe(&self) -> String {
        let id = match (self.core, self.family, self.model) {
            (Some(core), Some(f), Some(m)) => format!("{core}, family {f} model {m}, "),
            (None, Some(f), Some(m)) => format!("family {f} model {m}, "),
            _ => String::new(),
        };
        let avx512 = if self.avx512 { "with" } else { "no" };
        format!("{} ({id}{avx512} AVX-512, {} cores)", self.cpu, self.cores)
    }
}

impl BenchReport {
    /// The report as pretty JSON.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| Error::Runtime(format!("cannot write the bench JSON: {e}")))
    }

    /// The report as a text table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let d = &self.device;
        s += &format!(
            "detune bench — {}, {} build, {}, commit {}, {}\n",
            d.describe(),
            self.profile,
            self.target_features,
            self.commit,
            self.date
        );
        if let Some(g) = &self.gpu {
            s += &format!(
                "gpu: {}, workgroup size {} ({}), params in {}, chattering window sum {}, rk4 \
                 sums {}, leg {}, fma {}, kernel timestamps {}\n",
                g.adapter,
                g.workgroup_size,
                g.workgroup_origin,
                g.params_memory,
                g.chatter_sum,
                g.rk4_sums,
                g.leg_loads,
                if g.fused_fma { "fused" } else { "not fused" },
                if g.timestamps { "yes" } else { "no" }
            );
        }
        s += &format!("scenario: {}\n", self.scenario);
        s += &format!("duration: {}\n", self.duration_rule);
        if self.profile == "debug" {
            s += "note: a debug build; measure with `cargo run --release -- bench`\n";
        }
        s += "\n";
        s += &format!(
            "{:<11} {:>6} {:>5} {:>3} {:>6} {:>11} {:>9} {:>7} {:>8} {:>7} {:>7} {:>7} {:>7} {:>8} {:>11}\n",
            "backend",
            "NP",
            "seas",
            "thr",
            "dur s",
            "inst-step/s",
            "s/gen",
            "spread",
            "DE us/c",
            "GFLOP/s",
            "ceil %",
            "x scal",
            "x 1thr",
            "RSS MiB",
            "kernel is/s"
        );
        for r in &self.rows {
            let opt = |x: Option<f64>, w: usize| match x {
                Some(v) => format!("{v:>w$.1}"),
                None => format!("{:>w$}", "-"),
            };
            s += &format!(
                "{:<11} {:>6} {:>5} {:>3} {:>6} {:>11.3e} {:>9.4} {:>6.1}% {:>8.3} {:>7.2} {:>6.1}% {} {} {} {}\n",
                r.backend,
                r.pop,
                r.members,
                r.threads,
                r.duration_s,
                r.instance_steps_per_s,
                r.generation_s,
                r.spread_pct,
                r.de_overhead_us,
                r.gflops,
                100.0 * r.ceiling_fraction,
                opt(r.speedup_vs_scalar, 7),
                opt(r.speedup_vs_1_thread, 7),
                opt(r.peak_rss_mib, 8),
                r.kernel_instance_steps_per_s
                    .map_or(format!("{:>11}", "-"), |k| format!("{k:>11.3e}")),
            );
        }
        if self.interrupted {
            s += INTERRUPTED_LINE;
        }
        s += "\n";
        if let Some(r) = &self.scalar_reference {
            s += &format!(
                "scalar f64 reference (libm, one run per row): {:.3e} instance-steps/s (NP {}, {} threads, {} s)\n",
                r.instance_steps_per_s, r.pop, r.threads, r.duration_s
            );
        }
        let c = &self.ceiling;
        s += &format!(
            "FMA ceiling: f64 {:.1} GFLOP/s, f32 {:.1} GFLOP/s ({:.1} / {:.1} on 1 thread); {}\n",
            c.f64_gflops, c.f32_gflops, c.f64_gflops_1_thread, c.f32_gflops_1_thread, c.kernel
        );
        let o = &self.op_counts;
        s += &format!(
            "one instance-step: {:.0} add, {:.0} sub, {:.0} mul, {:.0} fma, {:.0} div, {:.0} sqrt, \
             {:.0} sin_cos, {:.0} atan2, {:.0} exp, {:.0} tanh; {:.0} abs/floor/min/max, \
             {:.0} compares, {:.0} selects\n",
            o.add,
            o.sub,
            o.mul,
            o.fma,
            o.div,
            o.sqrt,
            o.sin_cos,
            o.atan2,
            o.exp,
            o.tanh,
            o.abs_floor_min_max,
            o.compare,
            o.select
        );
        s += &format!(
            "flops per instance-step (transcendentals expanded): f64 {:.0}, f32 {:.0}\n",
            self.flops_per_step[0], self.flops_per_step[1]
        );
        s += "columns: seas = ensemble members per candidate (a generation is NP x seas runs); \
              DE us/c = optimiser time per candidate with a no-op evaluator; ceil % = \
              model GFLOP/s over the FMA ceiling of the same precision and threads; x scal = over \
              the scalar f64 reference; x 1thr = over the one-thread row\n";
        for n in &self.notes {
            s += &format!("note: {n}\n");
        }
        s
    }
}

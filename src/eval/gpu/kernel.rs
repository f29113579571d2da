//! The WGSL kernel: the shader files concatenated into one module, and its compute pipeline.
//!
//! WGSL has no include mechanism, so the files of `shaders/` are joined in a fixed order (the
//! structs and constants first, then each physics file, the entry point last). Shader and
//! pipeline creation run inside validation error scopes: wgpu's default handler would panic on
//! an invalid module, and the constructor must return an error instead.

use super::GpuError;

/// Name of the compute entry point.
pub const ENTRY_POINT: &str = "evaluate";

/// The shader files in concatenation order, with their names (for error messages and tests).
/// The lane-state binding (or its stand-in) follows `lane_state.wgsl` ([`shader_files`]).
pub const SHADER_FILES: [(&str, &str); 10] = [
    ("layout.wgsl", include_str!("../../../shaders/layout.wgsl")),
    ("real.wgsl", include_str!("../../../shaders/real.wgsl")),
    ("mmg.wgsl", include_str!("../../../shaders/mmg.wgsl")),
    ("env.wgsl", include_str!("../../../shaders/env.wgsl")),
    ("path.wgsl", include_str!("../../../shaders/path.wgsl")),
    ("ismc.wgsl", include_str!("../../../shaders/ismc.wgsl")),
    ("cost.wgsl", include_str!("../../../shaders/cost.wgsl")),
    ("sim.wgsl", include_str!("../../../shaders/sim.wgsl")),
    (
        "lane_state.wgsl",
        include_str!("../../../shaders/lane_state.wgsl"),
    ),
    (
        "evaluate.wgsl",
        include_str!("../../../shaders/evaluate.wgsl"),
    ),
];

/// The one-invocation module behind [`super::GpuDevice::fuses_fma`] (not part of the kernel).
pub const FMA_PROBE_SOURCE: &str = include_str!("../../../shaders/probe_fma.wgsl");

/// Where the kernel reads its scenarios' constants (binding 0, `params`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamsMemory {
    /// A uniform array of this many blocks (the binding is that large whatever the scenario
    /// count): every lane of a warp reads the same address, which a uniform serves from the
    /// constant cache. On lavapipe 1.3–1.9× the storage array's throughput (`docs/gpu.md`);
    /// not yet measured on a real GPU (`scripts/device-check.sh` compares the two).
    Uniform(u32),
    /// A read-only storage array of any length (large ensembles, small uniform limits).
    Storage,
}

/// Most params blocks a uniform binding is declared with (64 × 992 bytes fits the 64 KiB
/// uniform range of desktop GPUs).
pub const MAX_UNIFORM_PARAMS: u32 = 64;

/// Environment variable that forces where the params live (`uniform` or `storage`), so the
/// two can be compared on a real GPU without a rebuild.
pub const PARAMS_MEMORY_ENV: &str = "DETUNE_GPU_PARAMS";

impl ParamsMemory {
    /// Uniform when `scenarios` blocks fit in [`MAX_UNIFORM_PARAMS`] and in the device's
    /// uniform range `uniform_limit` [bytes], storage otherwise; [`PARAMS_MEMORY_ENV`] forces
    /// one (uniform then fails when they do not fit).
    pub fn choose(scenarios: usize, uniform_limit: u64) -> Result<ParamsMemory, GpuError> {
        Self::parse(
            std::env::var(PARAMS_MEMORY_ENV).ok().as_deref(),
            scenarios,
            uniform_limit,
        )
    }

    fn parse(
        forced: Option<&str>,
        scenarios: usize,
        uniform_limit: u64,
    ) -> Result<ParamsMemory, GpuError> {
        let block = std::mem::size_of::<super::layout::Params>() as u64;
        let blocks = u32::try_from(uniform_limit / block)
            .unwrap_or(u32::MAX)
            .min(MAX_UNIFORM_PARAMS);
        let fits = blocks > 0 && scenarios <= blocks as usize;
        match forced.map(str::trim) {
            None if fits => Ok(ParamsMemory::Uniform(blocks)),
            None | Some("storage") => Ok(ParamsMemory::Storage),
            Some("uniform") if fits => Ok(ParamsMemory::Uniform(blocks)),
            Some("uniform") => Err(GpuError::Setting(format!(
                "{PARAMS_MEMORY_ENV} = uniform: {scenarios} params blocks do not fit a uniform \
                 binding ({blocks} at most on this device); use storage"
            ))),
            Some(other) => Err(GpuError::Setting(format!(
                "{PARAMS_MEMORY_ENV} = {other:?}: uniform or storage"
            ))),
        }
    }

    /// The WGSL declaration of binding 0.
    pub fn declaration(self) -> String {
        match self {
            ParamsMemory::Uniform(n) => {
                format!("@group(0) @binding(0) var<uniform> params: array<Params, {n}>;")
            }
            ParamsMemory::Storage => {
                "@group(0) @binding(0) var<storage, read> params: array<Params>;".to_string()
            }
        }
    }

    /// `uniform` or `storage`.
    pub fn name(self) -> &'static str {
        match self {
            ParamsMemory::Uniform(_) => "uniform",
            ParamsMemory::Storage => "storage",
        }
    }
}

/// A kernel setting named by an environment variable and passed to the pipeline as a WGSL
/// override, so one build compares its variants on a device (`scripts/device-check.sh`).
pub trait KernelVariant: Copy + Default + PartialEq + 'static {
    /// The environment variable that picks the variant.
    const ENV: &'static str;
    /// Every variant, in the order the device check compares them.
    const ALL: &'static [Self];

    /// The variant's name, as the environment variable takes it.
    fn name(self) -> &'static str;

    /// The value of the variant's WGSL override: its place in [`KernelVariant::ALL`], which
    /// lists the variants in the order of their `*_` constants in `layout.wgsl` (the layout
    /// test compares them).
    fn code(self) -> u32 {
        let place = Self::ALL.iter().position(|&v| v == self);
        u32::try_from(place.expect("every variant is in ALL")).expect("a few variants")
    }

    /// [`KernelVariant::ENV`]'s choice, or the default.
    fn choose() -> Result<Self, GpuError> {
        Self::parse(std::env::var(Self::ENV).ok().as_deref())
    }

    /// `text`'s variant (`None`: the default); any other name is an error that lists them.
    fn parse(text: Option<&str>) -> Result<Self, GpuError> {
        let Some(text) = text else {
            return Ok(Self::default());
        };
        Self::ALL
            .iter()
            .copied()
            .find(|v| v.name() == text.trim())
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|v| v.name()).collect();
                let (last, rest) = names.split_last().expect("a variant");
                GpuError::Setting(format!(
                    "{} = {text:?}: {} or {last}",
                    Self::ENV,
                    rest.join(", ")
                ))
            })
    }
}

/// How the kernel forms the chattering measure M each step (the WGSL override `CHATTER_SUM`):
/// three ways to the same sum, so one build can compare their cost on a device
/// (`docs/gpu.md` §The chattering window).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChatterSum {
    /// Adds all `MAX_CHATTER_WINDOW` entries every step, in index order: the CPU's sum bit for
    /// bit, at the same cost for every window length.
    Full,
    /// Adds only the 8-entry blocks that hold the scenario's window (7 of 16 for the default
    /// 50 steps), in the same order: still the CPU's sum bit for bit. The default: fewer reads
    /// for the same bits (on lavapipe a median 1.05× [`ChatterSum::Full`]'s throughput, within
    /// that machine's noise; docs/gpu.md §The chattering window).
    #[default]
    Blocks,
    /// Carries M from step to step (plus the entry in, minus the entry out, each a Kahan add):
    /// two adds instead of up to 128, one window read instead of all of them. Equal to the
    /// window's sum up to rounding, not bit for bit, so results differ from the CPU f32 path at
    /// rounding level; a comparison setting, not a default.
    Running,
}

/// Environment variable that picks the [`ChatterSum`] (`full`, `blocks` or `running`).
pub const CHATTER_SUM_ENV: &str = "DETUNE_GPU_WINDOW";

impl KernelVariant for ChatterSum {
    const ENV: &'static str = CHATTER_SUM_ENV;
    const ALL: &'static [ChatterSum] = &[ChatterSum::Full, ChatterSum::Blocks, ChatterSum::Running];

    fn name(self) -> &'static str {
        match self {
            ChatterSum::Full => "full",
            ChatterSum::Blocks => "blocks",
            ChatterSum::Running => "running",
        }
    }
}

/// When the RK4 step adds its middle stages' rates, k2 + k3 (the WGSL override `RK4_SUMS`):
/// the same adds on the same values either way, so the same bits, but a different number of
/// values live through the last stage's evaluation (`docs/gpu.md` §Live registers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Rk4Sums {
    /// In the final combination, as the CPU writes it: k2 and k3 (16 values) are held through
    /// the fourth stage.
    #[default]
    End,
    /// As soon as k3 is known: only their sum (8 values) is held through the fourth stage.
    Early,
}

/// Environment variable that picks the [`Rk4Sums`] (`end` or `early`).
pub const RK4_SUMS_ENV: &str = "DETUNE_GPU_RK4";

impl KernelVariant for Rk4Sums {
    const ENV: &'static str = RK4_SUMS_ENV;
    const ALL: &'static [Rk4Sums] = &[Rk4Sums::End, Rk4Sums::Early];

    fn name(self) -> &'static str {
        match self {
            Rk4Sums::End => "end",
            Rk4Sums::Early => "early",
        }
    }
}

/// Where each use of the active leg gets it (the WGSL override `LEG_LOADS`): the same values
/// either way, but a held copy is nine values live through the whole step (`docs/gpu.md`
/// §Live registers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LegLoads {
    /// Loaded once a step and held through its four stages and the cost update.
    Held,
    /// Read from the legs buffer at each use (five a step; every lane of a leg reads the same
    /// address), so no copy is held. The default: the same bits, and on lavapipe a median
    /// 1.05× [`LegLoads::Held`]'s throughput over 12 pairs, ahead in 9 (docs/gpu.md §Live
    /// registers).
    #[default]
    AtUse,
}

/// Environment variable that picks the [`LegLoads`] (`held` or `at-use`).
pub const LEG_LOADS_ENV: &str = "DETUNE_GPU_LEG";

impl KernelVariant for LegLoads {
    const ENV: &'static str = LEG_LOADS_ENV;
    const ALL: &'static [LegLoads] = &[LegLoads::Held, LegLoads::AtUse];

    fn name(self) -> &'static str {
        match self {
            LegLoads::Held => "held",
            LegLoads::AtUse => "at-use",
        }
    }
}

/// The lane-state binding of a kernel that splits runs in time.
const LANE_STATE_BOUND: &str = include_str!("../../../shaders/lane_state_bound.wgsl");
/// Its stand-in in a kernel that runs every run whole.
const LANE_STATE_UNBOUND: &str = include_str!("../../../shaders/lane_state_unbound.wgsl");

/// Bytes of one `LaneState` row (the layout test checks it against naga).
pub const LANE_STATE_BYTES: u64 = 688;

/// Storage buffers the kernel binds: legs, genomes, results, trace, the lane states when it
/// splits runs in time, and the params when they live in storage.
pub fn storage_buffers(memory: ParamsMemory, split: bool) -> u32 {
    4 + u32::from(split) + u32::from(memory == ParamsMemory::Storage)
}

/// The kernel's files in order, with the declaration of `params` after `layout.wgsl` and the
/// lane-state binding (`split`) or its stand-in after `lane_state.wgsl`.
pub fn shader_files_with(memory: ParamsMemory, split: bool) -> Vec<(&'static str, String)> {
    let mut files = Vec::with_capacity(SHADER_FILES.len() + 2);
    for (name, text) in SHADER_FILES {
        files.push((name, text.to_string()));
        if name == "layout.wgsl" {
            files.push(("params binding", memory.declaration()));
        }
        if name == "lane_state.wgsl" {
            let (label, text) = if split {
                ("lane_state_bound.wgsl", LANE_STATE_BOUND)
            } else {
                ("lane_state_unbound.wgsl", LANE_STATE_UNBOUND)
            };
            files.push((label, text.to_string()));
        }
    }
    files
}

/// [`shader_files_with`] of the kernel that splits runs in time.
pub fn shader_files(memory: ParamsMemory) -> Vec<(&'static str, String)> {
    shader_files_with(memory, true)
}

/// The whole kernel as one WGSL module, able to split runs in time.
pub fn shader_source(memory: ParamsMemory) -> String {
    shader_source_with(memory, true)
}

/// The whole kernel as one WGSL module; `split`: with the lane-state binding.
pub fn shader_source_with(memory: ParamsMemory, split: bool) -> String {
    let mut src = String::new();
    for (name, text) in shader_files_with(memory, split) {
        src.push_str("// ---- ");
        src.push_str(name);
        src.push_str(" ----\n");
        src.push_str(&text);
        src.push('\n');
    }
    src
}

/// Binding numbers of group 0 (the WGSL `@binding`s of `evaluate.wgsl`).
pub mod binding {
    /// `array<Params, N>`, uniform, or `array<Params>`, read-only storage ([`super::ParamsMemory`]).
    pub const PARAMS: u32 = 0;
    /// `array<Leg>`, read-only storage.
    pub const LEGS: u32 = 1;
    /// `array<Genome>`, read-only storage.
    pub const GENOMES: u32 = 2;
    /// `array<LaneResult>`, read-write storage.
    pub const RESULTS: u32 = 3;
    /// `DispatchInfo`, uniform.
    pub const INFO: u32 = 4;
    /// `array<TraceRecord>`, read-write storage.
    pub const TRACE: u32 = 5;
    /// `array<LaneState>`, read-write storage (a kernel that splits runs in time).
    pub const LANE_STATES: u32 = 6;
}

/// The kernel settings a pipeline is built with; none changes a result except
/// [`ChatterSum::Running`], at rounding level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KernelOptions {
    /// Invocations per workgroup (the WGSL `override` `WORKGROUP_SIZE`).
    pub workgroup_size: u32,
    /// Where `params` lives (the WGSL source must declare it there: [`shader_source`] of the
    /// same memory).
    pub params_memory: ParamsMemory,
    /// How the chattering measure is formed (the WGSL `override` `CHATTER_SUM`).
    pub chatter_sum: ChatterSum,
    /// When RK4 adds k2 + k3 (the WGSL `override` `RK4_SUMS`).
    pub rk4_sums: Rk4Sums,
    /// Where each use of the active leg gets it (the WGSL `override` `LEG_LOADS`).
    pub leg_loads: LegLoads,
}

impl KernelOptions {
    /// `workgroup_size` and `params_memory` with the default variants.
    pub fn new(workgroup_size: u32, params_memory: ParamsMemory) -> KernelOptions {
        KernelOptions {
            workgroup_size,
            params_memory,
            chatter_sum: ChatterSum::default(),
            rk4_sums: Rk4Sums::default(),
            leg_loads: LegLoads::default(),
        }
    }

    /// The pipeline-overridable constants these options set, by WGSL name.
    pub fn constants(self) -> [(&'static str, f64); 4] {
        [
            ("WORKGROUP_SIZE", f64::from(self.workgroup_size)),
            ("CHATTER_SUM", f64::from(self.chatter_sum.code())),
            ("RK4_SUMS", f64::from(self.rk4_sums.code())),
            ("LEG_LOADS", f64::from(self.leg_loads.code())),
        ]
    }
}

/// The compiled kernel: its bind group layout and compute pipeline.
#[derive(Debug, Clone)]
pub struct Kernel {
    /// Layout of bind group 0.
    pub bind_group_layout: wgpu::BindGroupLayout,
    /// The compute pipeline of [`ENTRY_POINT`].
    pub pipeline: wgpu::ComputePipeline,
    /// The settings it was built with.
    pub options: KernelOptions,
    /// Whether it binds the lane states and so can split a run over several dispatches.
    pub splits: bool,
}

/// Environment variable that overrides the workgroup size (a power of two within the device's
/// limits), so a sweep on a real GPU needs no rebuild.
pub const WORKGROUP_SIZE_ENV: &str = "DETUNE_GPU_WORKGROUP_SIZE";

/// The workgroup size to build with and where it came from: [`WORKGROUP_SIZE_ENV`] if set,
/// else the measured default of the adapter's `vendor` ([`super::vendor::MEASURED_WORKGROUPS`]),
/// else [`super::layout::WORKGROUP_SIZE`]; `limit` is the device's largest (the smaller of its
/// invocations per workgroup and its x dimension).
pub fn workgroup_size(
    limit: u32,
    vendor: u32,
) -> Result<(u32, super::vendor::WorkgroupOrigin), GpuError> {
    match std::env::var(WORKGROUP_SIZE_ENV) {
        Ok(text) => Ok((
            parse_workgroup_size(&text, limit)?,
            super::vendor::WorkgroupOrigin::Environment,
        )),
        Err(_) => Ok(super::vendor::default_workgroup_size(
            vendor,
            limit,
            super::vendor::MEASURED_WORKGROUPS,
        )),
    }
}

fn parse_workgroup_size(text: &str, limit: u32) -> Result<u32, GpuError> {
    text.trim()
        .parse::<u32>()
        .ok()
        .filter(|n| n.is_power_of_two() && *n <= limit)
        .ok_or_else(|| {
            GpuError::Setting(format!(
                "{WORKGROUP_SIZE_ENV} = {text:?}: a power of two from 1 to {limit} (this device's limit)"
            ))
        })
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl Kernel {
    /// Compiles `wgsl` (normally [`shader_source`] of [`ParamsMemory::Storage`]) into the
    /// kernel's pipeline on `device`. A module or pipeline that fails validation is an error,
    /// never a panic.
    pub fn new(device: &wgpu::Device, wgsl: &str) -> Result<Kernel, GpuError> {
        Self::with_options(
            device,
            wgsl,
            KernelOptions::new(super::layout::WORKGROUP_SIZE, ParamsMemory::Storage),
        )
    }

    /// As [`Kernel::new`], built with `options` (whose params memory `wgsl` must declare:
    /// [`shader_source`] of the same memory). The kernel splits runs in time when `wgsl`
    /// declares the lane-state binding ([`shader_source_with`]).
    pub fn with_options(
        device: &wgpu::Device,
        wgsl: &str,
        options: KernelOptions,
    ) -> Result<Kernel, GpuError> {
        // The shader translators can still panic on input that passed validation (naga 30's
        // SPIR-V writer does on some pointer arguments); that is a pipeline error too.
        let splits = wgsl.contains("var<storage, read_write> lane_states");
        super::error::panic_as_error(
            || Self::build(device, wgsl, options, splits),
            |why| GpuError::Pipeline(format!("the shader translator panicked: {why}")),
        )
    }

    fn build(
        device: &wgpu::Device,
        wgsl: &str,
        options: KernelOptions,
        splits: bool,
    ) -> Result<Kernel, GpuError> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("detune evaluate"),
            source: wgpu::ShaderSource::Wgsl(wgsl.into()),
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(e.to_string()));
        }

        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("detune evaluate"),
            entries: &[
                match options.params_memory {
                    ParamsMemory::Uniform(_) => uniform_entry(binding::PARAMS),
                    ParamsMemory::Storage => storage_entry(binding::PARAMS, true),
                },
                storage_entry(binding::LEGS, true),
                storage_entry(binding::GENOMES, true),
                storage_entry(binding::RESULTS, false),
                uniform_entry(binding::INFO),
                storage_entry(binding::TRACE, false),
                storage_entry(binding::LANE_STATES, false),
            ][..if splits { 7 } else { 6 }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("detune evaluate"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("detune evaluate"),
            layout: Some(&layout),
            module: &module,
            entry_point: Some(ENTRY_POINT),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &options.constants(),
                ..Default::default()
            },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Pipeline(e.to_string()));
        }
        Ok(Kernel {
            bind_group_layout,
            pipeline,
            options,
            splits,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::{
        parse_workgroup_size, ChatterSum, KernelVariant, LegLoads, ParamsMemory, Rk4Sums,
        MAX_UNIFORM_PARAMS,
    };

    #[test]
    fn params_go_to_a_uniform_when_they_fit() {
        let block = std::mem::size_of::<crate::eval::gpu::layout::Params>() as u64;
        let parse = ParamsMemory::parse;
        let all = ParamsMemory::Uniform(MAX_UNIFORM_PARAMS);
        assert_eq!(parse(None, 1, 65536).unwrap(), all);
        assert_eq!(parse(None, 64, 65536).unwrap(), all);
        assert_eq!(parse(None, 65, 65536).unwrap(), ParamsMemory::Storage);
        assert_eq!(parse(None, 16, 16384).unwrap(), ParamsMemory::Uniform(16));
        assert_eq!(parse(None, 1, block - 1).unwrap(), ParamsMemory::Storage);
        assert_eq!(
            parse(Some("storage"), 1, 65536).unwrap(),
            ParamsMemory::Storage
        );
        assert_eq!(parse(Some(" uniform"), 2, 65536).unwrap(), all);
        for (forced, n) in [(Some("uniform"), 65), (Some("constant"), 1)] {
            let e = parse(forced, n, 65536).unwrap_err().to_string();
            assert!(e.contains("DETUNE_GPU_PARAMS"), "{e}");
        }
    }

    #[test]
    fn workgroup_size_is_a_power_of_two_within_the_limit() {
        assert_eq!(parse_workgroup_size(" 256 ", 1024).unwrap(), 256);
        assert_eq!(parse_workgroup_size("1", 1024).unwrap(), 1);
        for bad in ["0", "96", "2048", "x", "-64", ""] {
            let e = parse_workgroup_size(bad, 1024).unwrap_err().to_string();
            assert!(
                e.contains("DETUNE_GPU_WORKGROUP_SIZE") && e.contains("1024"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn chatter_sum_is_one_of_three_names() {
        assert_eq!(ChatterSum::parse(None).unwrap(), ChatterSum::Blocks);
        for &v in ChatterSum::ALL {
            assert_eq!(ChatterSum::parse(Some(v.name())).unwrap(), v);
        }
        assert_eq!(
            ChatterSum::parse(Some(" running ")).unwrap(),
            ChatterSum::Running
        );
        for bad in ["", "Full", "sum", "2"] {
            let e = ChatterSum::parse(Some(bad)).unwrap_err().to_string();
            assert!(
                e.contains("DETUNE_GPU_WINDOW") && e.contains("full, blocks or running"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn leg_loads_is_held_or_at_use() {
        assert_eq!(LegLoads::parse(None).unwrap(), LegLoads::AtUse);
        assert_eq!(LegLoads::parse(Some(" at-use")).unwrap(), LegLoads::AtUse);
        let e = LegLoads::parse(Some("at_use")).unwrap_err().to_string();
        assert!(
            e.contains("DETUNE_GPU_LEG") && e.contains(": held or at-use"),
            "{e}"
        );
    }

    #[test]
    fn rk4_sums_is_end_or_early() {
        assert_eq!(Rk4Sums::parse(None).unwrap(), Rk4Sums::End);
        assert_eq!(Rk4Sums::parse(Some("early ")).unwrap(), Rk4Sums::Early);
        assert_eq!(Rk4Sums::parse(Some("end")).unwrap(), Rk4Sums::End);
        let codes: Vec<u32> = Rk4Sums::ALL.iter().map(|v| v.code()).collect();
        assert_eq!(codes, [0, 1]);
        for bad in ["", "late", "1"] {
            let e = Rk4Sums::parse(Some(bad)).unwrap_err().to_string();
            assert!(
                e.contains("DETUNE_GPU_RK4") && e.contains(": end or early"),
                "{bad}: {e}"
            );
        }
    }
}

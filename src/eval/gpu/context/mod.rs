//! Device setup and the persistent kernel context.
//!
//! [`GpuDevice`] opens an adapter and a device (or wraps one a caller made: tests inject their
//! own) and turns wgpu's asynchronous error reporting into `Result`s: an uncaptured-error
//! handler and a device-lost callback record what happened, and every operation checks them.
//! [`GpuContext`] owns the kernel and the buffers, which live across DE generations: the
//! scenario parameters and legs go up once, and per generation only the genomes go up and the
//! results come down, plus a 32-byte uniform per dispatch.
//!
//! A batch larger than one dispatch can hold (the workgroup-count limit, or the storage binding
//! size of the genome, result and lane-state buffers) is split into consecutive chunks of at
//! most [`GpuContext::lanes_per_dispatch`] lanes; every lane computes the same thing whichever
//! chunk it lands in, so a split batch gives bit-identical results. A chunk whose runs are
//! longer than a dispatch may take ([`INSTANCE_STEPS_PER_DISPATCH`], [`STEPS_PER_DISPATCH_ENV`])
//! is also split in time, inside the chunk's one submission: each dispatch advances every lane
//! by at most that many steps and stores its whole state (`shaders/lane_state.wgsl`), the next
//! continues it, bit for bit the run of one dispatch. The per-dispatch records are copied into
//! the uniform between the passes, so no host round trip separates them.
//!
//! The device (`device`: choosing and opening an adapter, the error handlers, the fma probe,
//! buffer creation and read-back) has a file of its own: every call into wgpu goes through it,
//! tests inject their own, and it knows nothing of the evaluation kernel or its lanes, which are
//! this file's concern.

mod device;

pub(super) use device::probe_adapter;
pub use device::{adapter_list, choose_adapter, GpuDevice, ADAPTER_ENV};

use super::kernel::{
    binding, ChatterSum, Kernel, KernelOptions, KernelVariant, LegLoads, ParamsMemory, Rk4Sums,
};
use super::layout::{DispatchInfo, Genome, LaneResult, Leg, Params, TraceRecord};
use super::vendor::WorkgroupOrigin;
use super::GpuError;

/// Per-lane buffers sized for `capacity` lanes, and the bind group that uses them.
#[derive(Debug)]
struct LaneBuffers {
    capacity: usize,
    genomes: wgpu::Buffer,
    results: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// One `LaneState` row per lane, made the first time a run is split in time.
    states: Option<wgpu::Buffer>,
    bind_group: wgpu::BindGroup,
}

/// Environment variable that sets the most steps one dispatch advances a lane (a positive
/// integer), so a desktop GPU's watchdog never sees a long dispatch; default from
/// [`INSTANCE_STEPS_PER_DISPATCH`].
pub const STEPS_PER_DISPATCH_ENV: &str = "DETUNE_GPU_STEPS_PER_DISPATCH";

/// Instance-steps one dispatch may run by default: 0.2 s at 1e9 instance-steps/s, about a
/// quarter of the op-count ceiling of a mid-range desktop GPU (docs/gpu.md §Runs split in
/// time), so no dispatch nears the 2 s watchdog of desktop drivers. An H100 at its target
/// 1e10/s runs it in 20 ms.
pub const INSTANCE_STEPS_PER_DISPATCH: u64 = 200_000_000;

fn parse_steps_per_dispatch(text: Option<&str>) -> Result<Option<usize>, GpuError> {
    match text.map(str::trim) {
        None => Ok(None),
        Some(t) => match t.parse::<usize>() {
            Ok(n) if (1..=u32::MAX as usize).contains(&n) => Ok(Some(n)),
            _ => Err(GpuError::Setting(format!(
                "{STEPS_PER_DISPATCH_ENV} = {t:?}: a whole number of steps from 1 to {}",
                u32::MAX
            ))),
        },
    }
}

/// What [`GpuContext::run`] records besides the results.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordRequest {
    /// Batch lanes 0..lanes are recorded.
    pub lanes: usize,
    /// Steps recorded per lane (samples k = 0..=steps).
    pub steps: usize,
}

fn byte_len<T>(n: usize) -> u64 {
    // usize → u64 never truncates on the targets wgpu supports.
    (n as u64) * (std::mem::size_of::<T>() as u64)
}

/// The steps a lane of scenario `p` runs unless it runs away: from its start record to the
/// scenario's last step (the whole run, or a horizon).
fn lane_steps(p: &Params) -> u32 {
    p.steps.saturating_sub(p.start.step)
}

/// Checks that `legs` holds the `MAX_LEGS` rows of each of `params`' scenarios and that both
/// fit a storage binding.
fn check_scenarios(gpu: &GpuDevice, params: &[Params], legs: &[Leg]) -> Result<(), GpuError> {
    use super::layout::MAX_LEGS;
    if params.is_empty() || legs.len() != params.len() * MAX_LEGS {
        return Err(GpuError::Input(format!(
            "{} scenarios need {} leg rows, got {}",
            params.len(),
            params.len() * MAX_LEGS,
            legs.len()
        )));
    }
    let max_binding = gpu.device().limits().max_storage_buffer_binding_size;
    for (what, bytes) in [
        ("params", byte_len::<Params>(params.len())),
        ("legs", byte_len::<Leg>(legs.len())),
    ] {
        if bytes > max_binding {
            return Err(GpuError::BufferTooLarge {
                what: what.to_string(),
                bytes,
                limit: max_binding,
            });
        }
    }
    Ok(())
}

/// The most lanes one dispatch can run on a device with `limits` at `workgroup` invocations per
/// workgroup: whole workgroups, at most `max_compute_workgroups_per_dimension` of them, and no
/// more lanes than the genome and result buffers hold within the storage binding and buffer
/// size limits.
pub fn lanes_within(limits: &wgpu::Limits, workgroup: u32) -> usize {
    let group = u64::from(workgroup.max(1));
    let by_groups = u64::from(limits.max_compute_workgroups_per_dimension) * group;
    let bytes = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size);
    let by_binding = bytes / lane_bytes();
    // Whole workgroups, so the buffers (sized in whole workgroups) stay within the binding.
    let lanes = (by_groups.min(by_binding) / group * group).max(group);
    usize::try_from(lanes).unwrap_or(usize::MAX)
}

/// The largest of a lane's genome, result and lane-state records [bytes]: what a lane needs of
/// a binding.
pub fn lane_bytes() -> u64 {
    (std::mem::size_of::<LaneResult>().max(std::mem::size_of::<Genome>()) as u64)
        .max(super::kernel::LANE_STATE_BYTES)
}

/// The kernel, its constant inputs and its reusable per-lane buffers on one device.
#[derive(Debug)]
pub struct GpuContext {
    gpu: GpuDevice,
    kernel: Kernel,
    /// Per scenario, the steps a lane that does not run away runs.
    scenario_steps: Vec<u32>,
    params: wgpu::Buffer,
    legs: wgpu::Buffer,
    info: wgpu::Buffer,
    trace_placeholder: wgpu::Buffer,
    lanes: Option<LaneBuffers>,
    dispatch_limit: Option<usize>,
    dispatches: u64,
    submissions: u64,
    timer: Option<KernelTimer>,
    /// The most steps a dispatch advances a lane: set ([`GpuContext::set_steps_per_dispatch`],
    /// [`STEPS_PER_DISPATCH_ENV`]) or `None` for [`INSTANCE_STEPS_PER_DISPATCH`] / lanes.
    steps_per_dispatch: Option<usize>,
    /// A one-row stand-in for the lane states while no run is split.
    states_placeholder: wgpu::Buffer,
    /// The `DispatchInfo` of every dispatch of a chunk, copied into `info` before each one, so
    /// a run split in time is still one submission.
    slices: Option<(usize, wgpu::Buffer)>,
    /// Where the workgroup size came from (reports).
    workgroup_origin: WorkgroupOrigin,
}

/// Timestamps around every compute pass, where the device has them: the kernel's own time,
/// without uploads, read-back and host work.
#[derive(Debug)]
struct KernelTimer {
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// Nanoseconds per timestamp tick.
    period_ns: f64,
    /// The kernel's time so far [s].
    seconds: f64,
}

impl KernelTimer {
    const BYTES: u64 = 2 * std::mem::size_of::<u64>() as u64;

    fn new(gpu: &GpuDevice) -> Result<Option<KernelTimer>, GpuError> {
        if !gpu
            .device()
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
        {
            return Ok(None);
        }
        let queries = gpu.device().create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("detune kernel time"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let resolved = gpu.buffer(
            "kernel timestamps",
            Self::BYTES,
            wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
        )?;
        let readback = gpu.buffer(
            "kernel timestamps read-back",
            Self::BYTES,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )?;
        Ok(Some(KernelTimer {
            queries,
            resolved,
            readback,
            period_ns: f64::from(gpu.queue().get_timestamp_period()),
            seconds: 0.0,
        }))
    }
}

impl GpuContext {
    /// Compiles the kernel and uploads the scenarios: `params[s]` with its `MAX_LEGS` rows
    /// `legs[s·MAX_LEGS..]`. The workgroup size is [`super::kernel::workgroup_size`]'s
    /// (`DETUNE_GPU_WORKGROUP_SIZE`, else the adapter vendor's measured default, else the
    /// generic one); the params go to a uniform binding when they fit one
    /// ([`ParamsMemory::choose`], or `DETUNE_GPU_PARAMS`).
    pub fn new(gpu: GpuDevice, params: &[Params], legs: &[Leg]) -> Result<GpuContext, GpuError> {
        let limits = gpu.device().limits();
        let size_limit = limits
            .max_compute_invocations_per_workgroup
            .min(limits.max_compute_workgroup_size_x);
        let (size, origin) = super::kernel::workgroup_size(size_limit, gpu.summary().vendor)?;
        let mut context = Self::with_workgroup_size(gpu, params, legs, size)?;
        context.workgroup_origin = origin;
        Ok(context)
    }

    /// As [`GpuContext::new`] with `workgroup_size` invocations per workgroup (a lane's result
    /// does not depend on it).
    pub fn with_workgroup_size(
        gpu: GpuDevice,
        params: &[Params],
        legs: &[Leg],
        workgroup_size: u32,
    ) -> Result<GpuContext, GpuError> {
        let uniform_limit = gpu.device().limits().max_uniform_buffer_binding_size;
        let options = KernelOptions {
            workgroup_size,
            params_memory: ParamsMemory::choose(params.len(), uniform_limit)?,
            chatter_sum: ChatterSum::choose()?,
            rk4_sums: Rk4Sums::choose()?,
            leg_loads: LegLoads::choose()?,
        };
        Self::with_options(gpu, params, legs, options)
    }

    /// As [`GpuContext::with_workgroup_size`] with every kernel setting given (a lane's result
    /// depends on none of them but [`ChatterSum::Running`], at rounding level); a uniform must
    /// hold every block within the device's range.
    pub fn with_options(
        gpu: GpuDevice,
        params: &[Params],
        legs: &[Leg],
        options: KernelOptions,
    ) -> Result<GpuContext, GpuError> {
        check_scenarios(&gpu, params, legs)?;
        let memory = options.params_memory;
        if let ParamsMemory::Uniform(blocks) = memory {
            let bytes = byte_len::<Params>(blocks as usize);
            let limit = gpu.device().limits().max_uniform_buffer_binding_size;
            if (blocks as usize) < params.len() || bytes > limit {
                return Err(GpuError::Input(format!(
                    "a uniform of {blocks} params blocks ({bytes} bytes) cannot hold {} \
                     scenarios within this device's uniform range of {limit} bytes",
                    params.len()
                )));
            }
        }
        // A run splits in time where the device binds one more storage buffer for the lane
        // states; the downlevel limits' four do not (runs there are one dispatch each).
        let splits = gpu.device().limits().max_storage_buffers_per_shader_stage
            >= super::kernel::storage_buffers(memory, true);
        let kernel = Kernel::with_options(
            gpu.device(),
            &super::kernel::shader_source_with(memory, splits),
            options,
        )?;
        let steps_per_dispatch =
            parse_steps_per_dispatch(std::env::var(STEPS_PER_DISPATCH_ENV).ok().as_deref())?;
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        // A uniform binding covers the whole declared array, used blocks or not.
        let params_buf = match memory {
            ParamsMemory::Uniform(blocks) => gpu.buffer(
                "params",
                byte_len::<Params>(blocks as usize),
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            )?,
            ParamsMemory::Storage => {
                gpu.buffer("params", byte_len::<Params>(params.len()), storage)?
            }
        };
        let legs_buf = gpu.buffer("legs", byte_len::<Leg>(legs.len()), storage)?;
        let info = gpu.buffer(
            "dispatch info",
            byte_len::<DispatchInfo>(1),
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        )?;
        let trace_placeholder =
            gpu.buffer("trace placeholder", byte_len::<TraceRecord>(1), storage)?;
        let states_placeholder = gpu.buffer(
            "lane states placeholder",
            super::kernel::LANE_STATE_BYTES,
            wgpu::BufferUsages::STORAGE,
        )?;
        gpu.queue()
            .write_buffer(&params_buf, 0, bytemuck::cast_slice(params));
        gpu.queue()
            .write_buffer(&legs_buf, 0, bytemuck::cast_slice(legs));
        let timer = KernelTimer::new(&gpu)?;
        Ok(GpuContext {
            gpu,
            kernel,
            scenario_steps: params.iter().map(lane_steps).collect(),
            params: params_buf,
            legs: legs_buf,
            info,
            trace_placeholder,
            lanes: None,
            dispatch_limit: None,
            dispatches: 0,
            submissions: 0,
            timer,
            steps_per_dispatch,
            states_placeholder,
            slices: None,
            workgroup_origin: WorkgroupOrigin::Given,
        })
    }

    /// Replaces the scenarios in place — new parameters, start records and legs for the same
    /// number of scenarios — without compiling the kernel again (slow on some drivers) or
    /// reallocating a buffer: one context serves every re-tune of a receding-horizon run. The
    /// queue orders the upload before the next dispatch.
    pub fn set_scenarios(&mut self, params: &[Params], legs: &[Leg]) -> Result<(), GpuError> {
        check_scenarios(&self.gpu, params, legs)?;
        if params.len() != self.scenario_steps.len() {
            return Err(GpuError::Input(format!(
                "{} scenarios given to a context built for {}: the buffers keep their size",
                params.len(),
                self.scenario_steps.len()
            )));
        }
        self.gpu.scoped("uploading the scenarios", || {
            let queue = self.gpu.queue();
            queue.write_buffer(&self.params, 0, bytemuck::cast_slice(params));
            queue.write_buffer(&self.legs, 0, bytemuck::cast_slice(legs));
        })?;
        self.scenario_steps = params.iter().map(lane_steps).collect();
        Ok(())
    }

    /// The device.
    pub fn device(&self) -> &GpuDevice {
        &self.gpu
    }

    /// Invocations per workgroup of the kernel.
    pub fn workgroup_size(&self) -> u32 {
        self.kernel.options.workgroup_size
    }

    /// Where [`GpuContext::workgroup_size`] came from.
    pub fn workgroup_origin(&self) -> &WorkgroupOrigin {
        &self.workgroup_origin
    }

    /// Where the kernel reads the params.
    pub fn params_memory(&self) -> ParamsMemory {
        self.kernel.options.params_memory
    }

    /// The settings the kernel was built with.
    pub fn kernel_options(&self) -> KernelOptions {
        self.kernel.options
    }

    /// The kernel's own time so far [s], from timestamps around every compute pass; `None`
    /// where the device has no timestamp queries.
    pub fn kernel_seconds(&self) -> Option<f64> {
        self.timer.as_ref().map(|t| t.seconds)
    }

    /// Kernel dispatches submitted so far (a batch is one, unless it had to be split by the
    /// device's limits or in time).
    pub fn dispatches(&self) -> u64 {
        self.dispatches
    }

    /// Queue submissions so far: one per chunk of lanes, whatever its dispatches in time.
    pub fn submissions(&self) -> u64 {
        self.submissions
    }

    /// Sets the most steps one dispatch advances a lane (`None`: the default from
    /// [`INSTANCE_STEPS_PER_DISPATCH`], or [`STEPS_PER_DISPATCH_ENV`]); results do not depend
    /// on it, bit for bit.
    pub fn set_steps_per_dispatch(&mut self, steps: Option<usize>) {
        self.steps_per_dispatch = steps.map(|n| n.max(1));
    }

    /// Whether this kernel can split a run over several dispatches (the device binds the lane
    /// states).
    pub fn splits_runs(&self) -> bool {
        self.kernel.splits
    }

    /// The steps one dispatch advances a lane of a chunk of `lanes` lanes.
    fn steps_per_dispatch_for(&self, lanes: usize) -> usize {
        self.steps_per_dispatch.unwrap_or_else(|| {
            let per_lane = INSTANCE_STEPS_PER_DISPATCH / (lanes.max(1) as u64);
            usize::try_from(per_lane.max(1)).unwrap_or(usize::MAX)
        })
    }

    /// Caps the lanes of one dispatch below the device's own limit (`None`: no cap). Exists so
    /// tests can exercise the splitting path with small batches.
    pub fn set_dispatch_limit(&mut self, lanes: Option<usize>) {
        self.dispatch_limit = lanes.map(|n| n.max(1));
    }

    /// The most lanes one dispatch runs: limited by the workgroup count per dimension, by the
    /// storage binding and buffer size of the genome and result buffers, and by
    /// [`GpuContext::set_dispatch_limit`].
    pub fn lanes_per_dispatch(&self) -> usize {
        let device_limit = lanes_within(&self.gpu.device().limits(), self.workgroup_size());
        self.dispatch_limit
            .map_or(device_limit, |cap| cap.min(device_limit))
    }

    fn bind_group(
        &self,
        genomes: &wgpu::Buffer,
        results: &wgpu::Buffer,
        trace: &wgpu::Buffer,
        states: Option<&wgpu::Buffer>,
    ) -> Result<wgpu::BindGroup, GpuError> {
        fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry {
                binding,
                resource: buffer.as_entire_binding(),
            }
        }
        self.gpu.scoped("creating the bind group", || {
            self.gpu
                .device()
                .create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("detune evaluate"),
                    layout: &self.kernel.bind_group_layout,
                    entries: &[
                        entry(binding::PARAMS, &self.params),
                        entry(binding::LEGS, &self.legs),
                        entry(binding::GENOMES, genomes),
                        entry(binding::RESULTS, results),
                        entry(binding::INFO, &self.info),
                        entry(binding::TRACE, trace),
                        entry(
                            binding::LANE_STATES,
                            states.unwrap_or(&self.states_placeholder),
                        ),
                    ][..if self.kernel.splits { 7 } else { 6 }],
                })
        })
    }

    /// Makes sure the per-lane buffers hold at least `lanes` lanes (grown, never shrunk).
    fn ensure_lanes(&mut self, lanes: usize) -> Result<(), GpuError> {
        if self.lanes.as_ref().is_some_and(|b| b.capacity >= lanes) {
            return Ok(());
        }
        let group = self.workgroup_size() as usize;
        let capacity = lanes.div_ceil(group) * group;
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let genomes = self
            .gpu
            .buffer("genomes", byte_len::<Genome>(capacity), storage)?;
        let results = self.gpu.buffer(
            "results",
            byte_len::<LaneResult>(capacity),
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        )?;
        let readback = self.gpu.buffer(
            "results read-back",
            byte_len::<LaneResult>(capacity),
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )?;
        let bind_group = self.bind_group(&genomes, &results, &self.trace_placeholder, None)?;
        self.lanes = Some(LaneBuffers {
            capacity,
            genomes,
            results,
            readback,
            states: None,
            bind_group,
        });
        Ok(())
    }

    /// Makes the lane-state rows of the lane buffers (the first time a run is split in time)
    /// and binds them.
    fn ensure_lane_states(&mut self) -> Result<(), GpuError> {
        let Some(lanes) = self.lanes.as_ref() else {
            return Err(GpuError::Input("lane buffers missing".to_string()));
        };
        if lanes.states.is_some() {
            return Ok(());
        }
        let bytes = super::kernel::LANE_STATE_BYTES * lanes.capacity as u64;
        let states = self
            .gpu
            .buffer("lane states", bytes, wgpu::BufferUsages::STORAGE)?;
        let bind_group = self.bind_group(
            &lanes.genomes,
            &lanes.results,
            &self.trace_placeholder,
            Some(&states),
        )?;
        if let Some(lanes) = self.lanes.as_mut() {
            lanes.states = Some(states);
            lanes.bind_group = bind_group;
        }
        Ok(())
    }

    /// The `DispatchInfo` records of one chunk's dispatches, in a buffer the encoder copies
    /// from (grown as needed).
    fn slice_buffer(&mut self, infos: &[DispatchInfo]) -> Result<&wgpu::Buffer, GpuError> {
        if self.slices.as_ref().is_none_or(|(n, _)| *n < infos.len()) {
            let n = infos.len().next_power_of_two();
            let buffer = self.gpu.buffer(
                "dispatch slices",
                byte_len::<DispatchInfo>(n),
                wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            )?;
            self.slices = Some((n, buffer));
        }
        let Some((_, buffer)) = self.slices.as_ref() else {
            return Err(GpuError::Input("dispatch slices missing".to_string()));
        };
        self.gpu
            .queue()
            .write_buffer(buffer, 0, bytemuck::cast_slice(infos));
        Ok(buffer)
    }

    /// Runs every genome of `genomes` (one lane each) and returns one result per genome, in
    /// order; with `record`, also the trace of the first `record.lanes` lanes,
    /// `record.steps + 1` rows per lane.
    pub fn run(
        &mut self,
        genomes: &[Genome],
        record: Option<RecordRequest>,
    ) -> Result<(Vec<LaneResult>, Vec<TraceRecord>), GpuError> {
        if genomes.is_empty() {
            return Ok((Vec::new(), Vec::new()));
        }
        if let Some(bad) = genomes
            .iter()
            .position(|g| g.scenario as usize >= self.scenario_steps.len())
        {
            return Err(GpuError::Input(format!(
                "genome {bad} names scenario {} of {}",
                genomes[bad].scenario,
                self.scenario_steps.len()
            )));
        }
        let to_u32 = |what: &str, n: usize| {
            u32::try_from(n).map_err(|_| GpuError::Input(format!("{what} = {n} exceeds u32")))
        };
        let chunk = self.lanes_per_dispatch().min(genomes.len());
        self.ensure_lanes(chunk)?;
        // A run longer than a dispatch may take is split in time: every dispatch advances the
        // chunk's lanes by at most `per_dispatch` steps, in one submission per chunk.
        let longest = genomes
            .iter()
            .map(|g| self.scenario_steps[g.scenario as usize] as usize)
            .max()
            .unwrap_or(0);
        let per_dispatch = self.steps_per_dispatch_for(chunk);
        let slices = if self.kernel.splits {
            longest.div_ceil(per_dispatch).max(1)
        } else {
            1
        };
        if slices > 1 {
            self.ensure_lane_states()?;
        }

        let (record_lanes, record_steps, trace) = match record {
            None | Some(RecordRequest { lanes: 0, .. }) => (0, 0, None),
            Some(r) => {
                let lanes = r.lanes.min(genomes.len());
                let rows = lanes * (r.steps + 1);
                let bytes = byte_len::<TraceRecord>(rows);
                let limit = self.gpu.device().limits().max_storage_buffer_binding_size;
                if bytes > limit {
                    return Err(GpuError::BufferTooLarge {
                        what: format!("the trace of {lanes} lanes × {} steps", r.steps),
                        bytes,
                        limit,
                    });
                }
                let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
                let buffer = self.gpu.buffer("trace", bytes, usage)?;
                let readback = self.gpu.buffer(
                    "trace read-back",
                    bytes,
                    wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                )?;
                let lanes_buf = self.lanes.as_ref().ok_or_else(|| {
                    GpuError::Input("lane buffers missing after allocation".to_string())
                })?;
                let group = self.bind_group(
                    &lanes_buf.genomes,
                    &lanes_buf.results,
                    &buffer,
                    lanes_buf.states.as_ref(),
                )?;
                (
                    to_u32("recorded lanes", lanes)?,
                    to_u32("recorded steps", r.steps)?,
                    Some((buffer, readback, bytes, group)),
                )
            }
        };

        let mut results = Vec::with_capacity(genomes.len());
        for (index, part) in genomes.chunks(chunk).enumerate() {
            let infos = (0..slices)
                .map(|slice| {
                    let last = slice + 1 == slices;
                    Ok(DispatchInfo {
                        lane_offset: to_u32("lane offset", index * chunk)?,
                        lane_count: to_u32("lanes", part.len())?,
                        record_lanes,
                        record_steps,
                        steps_end: if last {
                            u32::MAX
                        } else {
                            to_u32("steps per dispatch", (slice + 1) * per_dispatch)?
                        },
                        resume: u32::from(slice > 0),
                        store: u32::from(!last),
                        pad0: 0,
                    })
                })
                .collect::<Result<Vec<_>, GpuError>>()?;
            if slices > 1 {
                self.slice_buffer(&infos)?;
            }
            let lanes = self.lanes.as_ref().ok_or_else(|| {
                GpuError::Input("lane buffers missing after allocation".to_string())
            })?;
            let slice_records = self.slices.as_ref().map(|(_, b)| b);
            let groups = to_u32(
                "workgroups",
                part.len().div_ceil(self.workgroup_size() as usize),
            )?;
            let result_bytes = byte_len::<LaneResult>(part.len());
            let bind_group = trace.as_ref().map_or(&lanes.bind_group, |t| &t.3);
            let info_bytes = byte_len::<DispatchInfo>(1);
            self.gpu.scoped("dispatching the kernel", || {
                let queue = self.gpu.queue();
                queue.write_buffer(&lanes.genomes, 0, bytemuck::cast_slice(part));
                queue.write_buffer(&self.info, 0, bytemuck::bytes_of(&infos[0]));
                let mut encoder =
                    self.gpu
                        .device()
                        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                            label: Some("detune evaluate"),
                        });
                for slice in 0..slices {
                    if slice > 0 {
                        if let Some(records) = slice_records {
                            let from = info_bytes * slice as u64;
                            encoder.copy_buffer_to_buffer(records, from, &self.info, 0, info_bytes);
                        }
                    }
                    // The timer spans the chunk's passes: the first one's start to the last
                    // one's end.
                    let (begin, end) = (
                        (slice == 0).then_some(0),
                        (slice + 1 == slices).then_some(1),
                    );
                    let timestamp_writes = self
                        .timer
                        .as_ref()
                        .filter(|_| begin.is_some() || end.is_some())
                        .map(|t| wgpu::ComputePassTimestampWrites {
                            query_set: &t.queries,
                            beginning_of_pass_write_index: begin,
                            end_of_pass_write_index: end,
                        });
                    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some("detune evaluate"),
                        timestamp_writes,
                    });
                    pass.set_pipeline(&self.kernel.pipeline);
                    pass.set_bind_group(0, bind_group, &[]);
                    pass.dispatch_workgroups(groups, 1, 1);
                }
                encoder.copy_buffer_to_buffer(&lanes.results, 0, &lanes.readback, 0, result_bytes);
                if let Some(t) = &self.timer {
                    encoder.resolve_query_set(&t.queries, 0..2, &t.resolved, 0);
                    encoder.copy_buffer_to_buffer(
                        &t.resolved,
                        0,
                        &t.readback,
                        0,
                        KernelTimer::BYTES,
                    );
                }
                queue.submit([encoder.finish()]);
            })?;
            self.dispatches += slices as u64;
            self.submissions += 1;
            results.extend(
                self.gpu
                    .read_back::<LaneResult>(&lanes.readback, result_bytes)?,
            );
            if let Some(t) = &self.timer {
                let ticks = self.gpu.read_back::<u64>(&t.readback, KernelTimer::BYTES)?;
                let elapsed = ticks[1].saturating_sub(ticks[0]) as f64 * t.period_ns * 1e-9;
                if let Some(t) = self.timer.as_mut() {
                    t.seconds += elapsed;
                }
            }
        }

        // A lane that neither ran away nor reached its scenario's last step (the end of the run
        // or of the horizon) was stopped by the device.
        for (lane, (g, r)) in genomes.iter().zip(&results).enumerate() {
            let steps = self.scenario_steps[g.scenario as usize];
            if r.runaway == 0 && r.steps_run != steps {
                return Err(GpuError::Truncated {
                    lane,
                    steps_run: r.steps_run,
                    steps,
                });
            }
        }

        let rows = match trace {
            None => Vec::new(),
            Some((buffer, readback, bytes, _)) => {
                self.gpu.scoped("copying the trace", || {
                    let mut encoder =
                        self.gpu
                            .device()
                            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                                label: Some("detune trace"),
                            });
                    encoder.copy_buffer_to_buffer(&buffer, 0, &readback, 0, bytes);
                    self.gpu.queue().submit([encoder.finish()]);
                })?;
                self.gpu.read_back::<TraceRecord>(&readback, bytes)?
            }
        };
        Ok((results, rows))
    }
}

//! The device side of the GPU backend: choosing and opening an adapter, and turning wgpu's
//! asynchronous error reporting (an uncaptured-error handler, a device-lost callback) into
//! `Result`s that every operation checks. Apart from the kernel context because everything
//! that talks to wgpu goes through it — the context, the fma probe, and tests that open or
//! inject their own device — and none of it depends on what the kernel computes.

use std::sync::{mpsc, Arc, Mutex, PoisonError};
use std::time::Duration;

use crate::eval::gpu::{kernel, AdapterSummary, GpuError};

/// How long a read-back waits for its map callback once the queue is idle (another thread
/// polling the same device may be the one to run it).
const MAP_CALLBACK_TIMEOUT: Duration = Duration::from_secs(10);

/// What the device reported asynchronously.
#[derive(Debug, Default)]
struct Health {
    uncaptured: Mutex<Option<String>>,
    lost: Mutex<Option<String>>,
}

impl Health {
    fn take_uncaptured(&self) -> Option<String> {
        self.uncaptured
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
    }
    fn lost(&self) -> Option<String> {
        self.lost
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
}

/// An open device and its queue, with wgpu's panicking default error handler replaced.
#[derive(Debug, Clone)]
pub struct GpuDevice {
    summary: AdapterSummary,
    device: wgpu::Device,
    queue: wgpu::Queue,
    health: Arc<Health>,
}

/// The instance every detune adapter request uses: backends and flags from the environment
/// (`WGPU_BACKEND`, `WGPU_DEBUG`, ...), no display.
fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn adapter_options() -> wgpu::RequestAdapterOptions<'static, 'static> {
    wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::from_env()
            .unwrap_or(wgpu::PowerPreference::HighPerformance),
        ..Default::default()
    }
}

fn backend_env() -> String {
    match std::env::var("WGPU_BACKEND") {
        Ok(v) => format!("WGPU_BACKEND={v}"),
        Err(_) => "WGPU_BACKEND unset".to_string(),
    }
}

/// The environment variable that picks an adapter by its place in [`adapter_list`].
pub const ADAPTER_ENV: &str = "DETUNE_GPU_ADAPTER";

/// The adapter index a process chose for itself (a cluster rank takes its node-local rank)
/// when [`ADAPTER_ENV`] does not name one.
static CHOSEN_ADAPTER: Mutex<Option<usize>> = Mutex::new(None);

/// Uses the adapter at `index` of [`adapter_list`] from now on, unless [`ADAPTER_ENV`] names
/// one (`None`: the preferred adapter again).
pub fn choose_adapter(index: Option<usize>) {
    *CHOSEN_ADAPTER
        .lock()
        .unwrap_or_else(PoisonError::into_inner) = index;
}

/// Every adapter of the instance in a stable order: by PCI bus id where the adapter reports
/// one, then by name and backend, so the same node lists its GPUs the same way in every
/// process (Vulkan ignores `CUDA_VISIBLE_DEVICES`).
pub fn adapter_list() -> Vec<wgpu::Adapter> {
    let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all());
    let mut adapters = pollster::block_on(instance().enumerate_adapters(backends));
    adapters.sort_by_cached_key(|a| {
        let info = a.get_info();
        (
            info.device_pci_bus_id.is_empty(),
            info.device_pci_bus_id,
            info.name,
            format!("{:?}", info.backend),
        )
    });
    adapters
}

/// The adapter to open: the one [`ADAPTER_ENV`] or [`choose_adapter`] picks from
/// [`adapter_list`], else the preferred one (high performance unless `WGPU_POWER_PREF` says
/// otherwise).
fn select_adapter() -> Result<wgpu::Adapter, GpuError> {
    let from_env = match std::env::var(ADAPTER_ENV) {
        Ok(text) => Some(text.trim().parse::<usize>().map_err(|_| {
            GpuError::NoAdapter(format!(
                "{ADAPTER_ENV} = {text:?} is not an adapter index (0, 1, ...)"
            ))
        })?),
        Err(_) => None,
    };
    let chosen = *CHOSEN_ADAPTER
        .lock()
        .unwrap_or_else(PoisonError::into_inner);
    let Some(index) = from_env.or(chosen) else {
        return pollster::block_on(instance().request_adapter(&adapter_options()))
            .map_err(|e| GpuError::NoAdapter(format!("{e}; {}", backend_env())));
    };
    let mut adapters = adapter_list();
    let names: Vec<String> = adapters
        .iter()
        .enumerate()
        .map(|(i, a)| format!("{i}: {}", AdapterSummary::of(&a.get_info())))
        .collect();
    if index >= adapters.len() {
        let source = if from_env.is_some() {
            ADAPTER_ENV.to_string()
        } else {
            "the node-local rank's adapter".to_string()
        };
        return Err(GpuError::NoAdapter(format!(
            "{source} = {index} is out of range: allowed 0 to {} ({} adapters: {}; {})",
            adapters.len().saturating_sub(1),
            adapters.len(),
            names.join("; "),
            backend_env()
        )));
    }
    Ok(adapters.swap_remove(index))
}

/// The adapter the backend would use, without opening a device; `None` if there is none.
pub(in crate::eval::gpu) fn probe_adapter() -> Option<AdapterSummary> {
    let adapter = select_adapter().ok()?;
    Some(AdapterSummary::of(&adapter.get_info()))
}

impl GpuDevice {
    /// Opens the adapter `DETUNE_GPU_ADAPTER` (or [`choose_adapter`]) picks, else the preferred
    /// one, and a device with the adapter's own limits.
    pub fn request() -> Result<GpuDevice, GpuError> {
        Self::request_with_limits(None)
    }

    /// As [`GpuDevice::request`] with the device's limits given (`None`: the adapter's own,
    /// the most it offers). Limits beyond the adapter's are an error naming the limit and both
    /// values; smaller ones (`wgpu::Limits::downlevel_defaults()`) make the batch split sooner.
    pub fn request_with_limits(limits: Option<wgpu::Limits>) -> Result<GpuDevice, GpuError> {
        let adapter = select_adapter()?;
        let info = adapter.get_info();
        let summary = AdapterSummary::of(&info);
        let desc = wgpu::DeviceDescriptor {
            label: Some("detune"),
            required_limits: limits.unwrap_or_else(|| adapter.limits()),
            // Timestamps time the kernel alone where the adapter has them (`bench`).
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc)).map_err(|e| {
            GpuError::RequestDevice {
                adapter: summary.to_string(),
                message: e.to_string(),
            }
        })?;
        Ok(GpuDevice::from_parts(summary, device, queue))
    }

    /// Wraps a device made elsewhere (e.g. by a test) and installs the error handlers.
    pub fn from_parts(summary: AdapterSummary, device: wgpu::Device, queue: wgpu::Queue) -> Self {
        let health = Arc::new(Health::default());
        let sink = Arc::clone(&health);
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut slot = sink
                .uncaptured
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            slot.get_or_insert_with(|| e.to_string());
        }));
        let sink = Arc::clone(&health);
        device.set_device_lost_callback(move |reason, message| {
            let mut slot = sink.lost.lock().unwrap_or_else(PoisonError::into_inner);
            slot.get_or_insert_with(|| {
                if message.is_empty() {
                    format!("{reason:?}")
                } else {
                    format!("{reason:?}: {message}")
                }
            });
        });
        GpuDevice {
            summary,
            device,
            queue,
            health,
        }
    }

    /// The adapter this device was opened on.
    pub fn summary(&self) -> &AdapterSummary {
        &self.summary
    }

    /// The wgpu device.
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The wgpu queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// An error if the device was lost or reported an error no scope caught.
    pub(super) fn check(&self, what: &str) -> Result<(), GpuError> {
        if let Some(lost) = self.health.lost() {
            return Err(GpuError::DeviceLost(lost));
        }
        if let Some(message) = self.health.take_uncaptured() {
            return Err(GpuError::Validation {
                what: what.to_string(),
                message,
            });
        }
        Ok(())
    }

    /// Runs `f` inside out-of-memory and validation error scopes.
    pub(super) fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T, GpuError> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = f();
        let invalid = pollster::block_on(validation.pop());
        let out_of_memory = pollster::block_on(oom.pop());
        if let Some(e) = out_of_memory {
            return Err(GpuError::OutOfMemory(format!("{what}: {e}")));
        }
        if let Some(e) = invalid {
            return Err(GpuError::Validation {
                what: what.to_string(),
                message: e.to_string(),
            });
        }
        self.check(what)?;
        Ok(value)
    }

    pub(super) fn buffer(
        &self,
        label: &str,
        bytes: u64,
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, GpuError> {
        let limit = self.device.limits().max_buffer_size;
        if bytes > limit {
            return Err(GpuError::BufferTooLarge {
                what: label.to_string(),
                bytes,
                limit,
            });
        }
        self.scoped(&format!("creating the {label} buffer"), || {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16),
                usage,
                mapped_at_creation: false,
            })
        })
    }

    /// Whether this device rounds WGSL `fma` once, as the CPU's `mul_add` does. WGSL allows a
    /// driver to multiply and then add (llvmpipe does), and then a GPU lane rounds differently
    /// from the CPU f32 model wherever the model fuses; the results stay within the stated
    /// tolerances either way. Runs a one-invocation probe (`shaders/probe_fma.wgsl`).
    pub fn fuses_fma(&self) -> Result<bool, GpuError> {
        let a = 1.0 + f32::EPSILON * 2048.0; // 1 + 2⁻¹²
        let inputs = [a, a, -(1.0 + f32::EPSILON * 4096.0), f32::NAN];
        let bytes = std::mem::size_of_val(&inputs) as u64;
        let values = self.buffer(
            "fma probe",
            bytes,
            wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        )?;
        let readback = self.buffer(
            "fma probe readback",
            bytes,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )?;
        self.scoped("running the fma probe", || {
            let module = self
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("detune fma probe"),
                    source: wgpu::ShaderSource::Wgsl(kernel::FMA_PROBE_SOURCE.into()),
                });
            let pipeline = self
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("detune fma probe"),
                    layout: None,
                    module: &module,
                    entry_point: Some("main"),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    cache: None,
                });
            let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("detune fma probe"),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: values.as_entire_binding(),
                }],
            });
            self.queue
                .write_buffer(&values, 0, bytemuck::cast_slice(&inputs));
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("detune fma probe"),
                });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("detune fma probe"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &group, &[]);
                pass.dispatch_workgroups(1, 1, 1);
            }
            encoder.copy_buffer_to_buffer(&values, 0, &readback, 0, bytes);
            self.queue.submit([encoder.finish()]);
        })?;
        let out = self.read_back::<f32>(&readback, bytes)?;
        let fused = a.mul_add(a, inputs[2]);
        match out.get(3) {
            Some(&x) if x == fused => Ok(true),
            Some(&x) if x == a * a + inputs[2] => Ok(false),
            other => Err(GpuError::Map(format!(
                "the fma probe returned {other:?}, neither the fused {fused:e} nor the unfused 0"
            ))),
        }
    }

    /// Blocks until `buffer`'s first `bytes` are mapped for reading, then copies them out.
    pub(super) fn read_back<T: bytemuck::Pod>(
        &self,
        buffer: &wgpu::Buffer,
        bytes: u64,
    ) -> Result<Vec<T>, GpuError> {
        let slice = buffer.slice(..bytes);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            // The receiver waits below; a send can only fail if it is gone, which it is not.
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Poll(e.to_string()))?;
        self.check("waiting for the kernel")?;
        // The callback runs in whichever thread's poll picks it up: when another thread polls
        // the same device at the same time, it may still be on its way when this poll returns.
        match rx.recv_timeout(MAP_CALLBACK_TIMEOUT) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(GpuError::Map(e.to_string())),
            Err(_) => {
                // Cancels the pending map, so the buffer stays usable for the next dispatch.
                buffer.unmap();
                return Err(GpuError::Map(format!(
                    "the map callback did not run within {} s after the queue was idle",
                    MAP_CALLBACK_TIMEOUT.as_secs()
                )));
            }
        }
        let data = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| GpuError::Map(e.to_string()))?;
            bytemuck::pod_collect_to_vec::<u8, T>(&view)
        };
        buffer.unmap();
        Ok(data)
    }
}

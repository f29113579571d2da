//! What the Vulkan driver itself says about the compiled kernel (`VK_KHR_pipeline_executable_
//! properties`): registers, spills, local memory and instruction counts, as far as a driver
//! reports them, so the device check can tell occupancy and spills apart from arithmetic when
//! the throughput falls short of the op-count ceiling (docs/gpu.md §Live registers).
//!
//! wgpu builds its pipelines without asking for statistics, so the kernel is built a second
//! time here, directly through Vulkan, from the SPIR-V that wgpu's Vulkan backend would hand
//! the driver: the same WGSL, overrides substituted by naga, and wgpu 30's writer options for
//! such a device (bounds-checked indices, loops bounded, buffer checks left to
//! `robustBufferAccess2` where the device has it).

use std::ffi::CStr;

use ash::vk;
use detune::eval::gpu::kernel::{
    shader_source_with, KernelOptions, ParamsMemory, ENTRY_POINT, MAX_UNIFORM_PARAMS,
};
use detune::eval::gpu::{ChatterSum, KernelVariant, LegLoads, Rk4Sums};
use naga::back::spv;
use naga::proc::{BoundsCheckPolicies, BoundsCheckPolicy};

use super::portability::{parse, with_overrides};
use super::{note, shared_device};

/// One compiled stage's statistics, by the driver's names.
struct Executable {
    name: String,
    statistics: Vec<(String, String)>,
}

/// A Vulkan device of the adapter the GPU tests run on, opened with pipeline statistics on.
struct StatisticsDevice {
    instance: ash::Instance,
    device: ash::Device,
    /// `None` where the driver has no `VK_KHR_pipeline_executable_properties`: the kernel is
    /// still built, so the SPIR-V and the binding layout are checked on every Vulkan driver.
    executables: Option<ash::khr::pipeline_executable_properties::Device>,
    spirv_version: (u8, u8),
    robust_buffer_access2: bool,
    // Declared last: the loader outlives the handles it resolved.
    _entry: ash::Entry,
}

fn c_text(chars: &[std::ffi::c_char]) -> String {
    // SAFETY: the driver writes NUL-terminated strings into these fixed arrays (the Vulkan
    // spec's requirement for every `char[VK_MAX_DESCRIPTION_SIZE]` member).
    unsafe { CStr::from_ptr(chars.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

fn value_text(s: &vk::PipelineExecutableStatisticKHR) -> String {
    // SAFETY: `format` says which member of the union the driver wrote.
    unsafe {
        match s.format {
            vk::PipelineExecutableStatisticFormatKHR::BOOL32 => (s.value.b32 != 0).to_string(),
            vk::PipelineExecutableStatisticFormatKHR::INT64 => s.value.i64.to_string(),
            vk::PipelineExecutableStatisticFormatKHR::UINT64 => s.value.u64.to_string(),
            vk::PipelineExecutableStatisticFormatKHR::FLOAT64 => format!("{:.4}", s.value.f64),
            other => format!("(format {other:?})"),
        }
    }
}

impl StatisticsDevice {
    /// The physical device named `adapter` (wgpu's adapter name is the Vulkan device name),
    /// opened with `pipelineExecutableInfo` where the driver has it; `Err` says why not (no
    /// loader, no such device).
    fn open(adapter: &str) -> Result<StatisticsDevice, String> {
        // SAFETY: every call below follows the Vulkan valid-usage rules for the handles it is
        // given, and each handle is destroyed once, in `Drop`, after its children.
        unsafe {
            let entry = ash::Entry::load().map_err(|e| format!("no Vulkan loader: {e}"))?;
            // The newest Vulkan up to 1.3 the loader offers, as wgpu asks for.
            let instance_version = entry
                .try_enumerate_instance_version()
                .ok()
                .flatten()
                .unwrap_or(vk::API_VERSION_1_0)
                .min(vk::API_VERSION_1_3);
            let app = vk::ApplicationInfo::default().api_version(instance_version);
            let instance = entry
                .create_instance(
                    &vk::InstanceCreateInfo::default().application_info(&app),
                    None,
                )
                .map_err(|e| format!("vkCreateInstance: {e}"))?;
            let found = instance
                .enumerate_physical_devices()
                .unwrap_or_default()
                .into_iter()
                .find(|&pd| {
                    let props = instance.get_physical_device_properties(pd);
                    c_text(&props.device_name) == adapter
                });
            let Some(physical) = found else {
                instance.destroy_instance(None);
                return Err(format!("Vulkan lists no device named {adapter:?}"));
            };
            let extensions = instance
                .enumerate_device_extension_properties(physical)
                .unwrap_or_default();
            let has = |name: &CStr| {
                extensions
                    .iter()
                    .any(|e| e.extension_name_as_c_str() == Ok(name))
            };
            let has_statistics = has(ash::khr::pipeline_executable_properties::NAME);
            let mut robustness2 = vk::PhysicalDeviceRobustness2FeaturesEXT::default();
            let robust_buffer_access2 = has(ash::ext::robustness2::NAME) && {
                let mut features =
                    vk::PhysicalDeviceFeatures2::default().push_next(&mut robustness2);
                instance.get_physical_device_features2(physical, &mut features);
                robustness2.robust_buffer_access2 == vk::TRUE
            };
            let mut names = Vec::new();
            if has_statistics {
                names.push(ash::khr::pipeline_executable_properties::NAME.as_ptr());
            }
            let mut robustness2 = vk::PhysicalDeviceRobustness2FeaturesEXT::default()
                .robust_buffer_access2(robust_buffer_access2);
            if robust_buffer_access2 {
                names.push(ash::ext::robustness2::NAME.as_ptr());
            }
            let mut statistics =
                vk::PhysicalDevicePipelineExecutablePropertiesFeaturesKHR::default()
                    .pipeline_executable_info(true);
            let compute = instance
                .get_physical_device_queue_family_properties(physical)
                .iter()
                .position(|q| q.queue_flags.contains(vk::QueueFlags::COMPUTE))
                .and_then(|i| u32::try_from(i).ok())
                .unwrap_or(0);
            let queue = [vk::DeviceQueueCreateInfo::default()
                .queue_family_index(compute)
                .queue_priorities(&[1.0])];
            // wgpu enables robustBufferAccess wherever the device has it (and robustBufferAccess2
            // requires it), and on some drivers it changes the code generated for every buffer
            // access, so the kernel is built with it too.
            let core = vk::PhysicalDeviceFeatures::default().robust_buffer_access(
                instance
                    .get_physical_device_features(physical)
                    .robust_buffer_access
                    == vk::TRUE,
            );
            let mut info = vk::DeviceCreateInfo::default()
                .queue_create_infos(&queue)
                .enabled_extension_names(&names)
                .enabled_features(&core);
            if has_statistics {
                info = info.push_next(&mut statistics);
            }
            if robust_buffer_access2 {
                info = info.push_next(&mut robustness2);
            }
            let device = match instance.create_device(physical, &info, None) {
                Ok(d) => d,
                Err(e) => {
                    instance.destroy_instance(None);
                    return Err(format!("vkCreateDevice: {e}"));
                }
            };
            // The version in use is the lower of the device's and the instance's; wgpu's choice
            // of SPIR-V: the newest that version takes.
            let api = instance
                .get_physical_device_properties(physical)
                .api_version
                .min(instance_version);
            let spirv_version = match (vk::api_version_major(api), vk::api_version_minor(api)) {
                (1, 0) => (1, 0),
                (1, 1) => (1, 3),
                (1, 2) => (1, 5),
                _ => (1, 6),
            };
            let executables = has_statistics
                .then(|| ash::khr::pipeline_executable_properties::Device::new(&instance, &device));
            Ok(StatisticsDevice {
                instance,
                device,
                executables,
                spirv_version,
                robust_buffer_access2,
                _entry: entry,
            })
        }
    }

    /// The SPIR-V wgpu 30's Vulkan backend writes for the kernel built with `options`.
    fn spirv(&self, options: KernelOptions, split: bool, what: &str) -> Vec<u32> {
        let src = shader_source_with(options.params_memory, split);
        let (module, info) = parse(&src, what);
        let (module, info) = with_overrides(&module, &info, options, what);
        let buffer = if self.robust_buffer_access2 {
            BoundsCheckPolicy::Unchecked
        } else {
            BoundsCheckPolicy::Restrict
        };
        let writer = spv::Options {
            lang_version: self.spirv_version,
            bounds_check_policies: BoundsCheckPolicies {
                index: BoundsCheckPolicy::Restrict,
                buffer,
                image_load: BoundsCheckPolicy::Restrict,
                binding_array: BoundsCheckPolicy::Unchecked,
            },
            force_loop_bounding: true,
            emit_int_div_checks: true,
            // wgpu maps its layout's entries to Vulkan bindings 0, 1, 2, ... in order, which for
            // the kernel's bindings 0..=6 is each binding's own number: what naga writes for a
            // binding missing from its map.
            fake_missing_bindings: true,
            use_storage_input_output_16: false,
            flags: spv::WriterFlags::FORCE_POINT_SIZE | spv::WriterFlags::LABEL_VARYINGS,
            ..spv::Options::default()
        };
        let pipeline = spv::PipelineOptions {
            shader_stage: naga::ShaderStage::Compute,
            entry_point: ENTRY_POINT.into(),
        };
        spv::write_vec(&module, &info, &writer, Some(&pipeline))
            .unwrap_or_else(|e| panic!("{what}: SPIR-V: {e}"))
    }

    /// The driver's statistics of the kernel built with `options` (`split`: with the
    /// lane-state binding, as every evaluator's kernel is); `None` where the driver keeps none,
    /// after building the kernel all the same.
    fn statistics(
        &self,
        options: KernelOptions,
        split: bool,
        what: &str,
    ) -> Option<Vec<Executable>> {
        let words = self.spirv(options, split, what);
        let binding = |n: u32, ty: vk::DescriptorType| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(n)
                .descriptor_type(ty)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::COMPUTE)
        };
        let storage = vk::DescriptorType::STORAGE_BUFFER;
        let params = match options.params_memory {
            ParamsMemory::Uniform(_) => vk::DescriptorType::UNIFORM_BUFFER,
            ParamsMemory::Storage => storage,
        };
        let mut bindings = vec![
            binding(0, params),
            binding(1, storage),
            binding(2, storage),
            binding(3, storage),
            binding(4, vk::DescriptorType::UNIFORM_BUFFER),
            binding(5, storage),
        ];
        if split {
            bindings.push(binding(6, storage));
        }
        let flags = match self.executables {
            Some(_) => vk::PipelineCreateFlags::CAPTURE_STATISTICS_KHR,
            None => vk::PipelineCreateFlags::empty(),
        };
        // SAFETY: valid create infos; every object is destroyed before returning, the
        // pipeline first.
        unsafe {
            let d = &self.device;
            let module = d
                .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)
                .unwrap_or_else(|e| panic!("{what}: vkCreateShaderModule: {e}"));
            let set_layout = d
                .create_descriptor_set_layout(
                    &vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings),
                    None,
                )
                .expect("descriptor set layout");
            let set_layouts = [set_layout];
            let layout = d
                .create_pipeline_layout(
                    &vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts),
                    None,
                )
                .expect("pipeline layout");
            let entry = std::ffi::CString::new(ENTRY_POINT).unwrap();
            let stage = vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::COMPUTE)
                .module(module)
                .name(&entry);
            let create = [vk::ComputePipelineCreateInfo::default()
                .flags(flags)
                .stage(stage)
                .layout(layout)];
            let pipeline = d
                .create_compute_pipelines(vk::PipelineCache::null(), &create, None)
                .map_err(|(_, e)| e)
                .unwrap_or_else(|e| panic!("{what}: vkCreateComputePipelines: {e}"))[0];
            let executables = self
                .executables
                .as_ref()
                .map(|x| Self::read(x, pipeline, what));
            d.destroy_pipeline(pipeline, None);
            d.destroy_pipeline_layout(layout, None);
            d.destroy_descriptor_set_layout(set_layout, None);
            d.destroy_shader_module(module, None);
            executables
        }
    }

    /// Every executable of `pipeline` (built with `CAPTURE_STATISTICS_KHR`) and its statistics.
    fn read(
        x: &ash::khr::pipeline_executable_properties::Device,
        pipeline: vk::Pipeline,
        what: &str,
    ) -> Vec<Executable> {
        let info = vk::PipelineInfoKHR::default().pipeline(pipeline);
        // SAFETY: `pipeline` is live and was built with statistics captured.
        let properties = unsafe { x.get_pipeline_executable_properties(&info) }
            .unwrap_or_else(|e| panic!("{what}: executable properties: {e}"));
        (0u32..)
            .zip(&properties)
            .map(|(index, p)| {
                let info = vk::PipelineExecutableInfoKHR::default()
                    .pipeline(pipeline)
                    .executable_index(index);
                // SAFETY: as above, `index` below the count the driver gave.
                let statistics = unsafe { x.get_pipeline_executable_statistics(&info) }
                    .unwrap_or_else(|e| panic!("{what}: statistics: {e}"))
                    .iter()
                    .map(|s| (c_text(&s.name), value_text(s)))
                    .collect();
                Executable {
                    name: format!("{} (subgroup {})", c_text(&p.name), p.subgroup_size),
                    statistics,
                }
            })
            .collect()
    }
}

impl Drop for StatisticsDevice {
    fn drop(&mut self) {
        // SAFETY: no object of this device outlives `statistics`, so both can go.
        unsafe {
            self.device.destroy_device(None);
            self.instance.destroy_instance(None);
        }
    }
}

/// The statistics device for the tests' adapter, or `None` (after a note) where there is no
/// adapter or it is not a Vulkan one.
fn statistics_device(test: &str) -> Option<(StatisticsDevice, String)> {
    let device = shared_device(test)?;
    let summary = device.summary().clone();
    if summary.backend != "Vulkan" {
        note(&format!(
            "{test}: no driver statistics on {}",
            summary.backend
        ));
        return None;
    }
    match StatisticsDevice::open(&summary.name) {
        Ok(d) => Some((d, summary.name)),
        Err(e) => {
            note(&format!(
                "{test}: no driver statistics on {}: {e}",
                summary.name
            ));
            None
        }
    }
}

fn report(adapter: &str, what: &str, executables: Option<&[Executable]>) {
    let Some(executables) = executables else {
        note(&format!(
            "driver statistics, {adapter}, {what}: the kernel builds; the driver has no \
             VK_KHR_pipeline_executable_properties"
        ));
        return;
    };
    for e in executables {
        let stats: Vec<String> = e
            .statistics
            .iter()
            .map(|(n, v)| format!("{n} {v}"))
            .collect();
        note(&format!(
            "driver statistics, {adapter}, {what}, {}: {}",
            e.name,
            if stats.is_empty() {
                "(no statistics)".to_string()
            } else {
                stats.join("; ")
            }
        ));
    }
}

/// The default kernel (params in a uniform of 64 blocks, as for any single scenario on a
/// desktop GPU), written as wgpu writes it, builds on the driver directly; where the driver
/// keeps statistics, it reports at least one stage, and every statistic has a name and a value.
#[test]
fn the_driver_reports_the_kernels_statistics() {
    let Some((device, adapter)) = statistics_device("the_driver_reports_the_kernels_statistics")
    else {
        return;
    };
    let options = KernelOptions::new(64, ParamsMemory::Uniform(MAX_UNIFORM_PARAMS));
    let executables = device.statistics(options, true, "default");
    report(&adapter, "default", executables.as_deref());
    let Some(executables) = executables else {
        return;
    };
    assert!(!executables.is_empty(), "the pipeline has no executables");
    // A driver may keep no statistics for a stage (the extension allows it); the report above
    // then shows none, and only what it does report must be well formed.
    for e in &executables {
        assert!(e
            .statistics
            .iter()
            .all(|(n, v)| !n.is_empty() && !v.is_empty()));
    }
}

/// Every kernel setting the device check times, with the driver's statistics (a measurement,
/// run by `scripts/device-check.sh`).
#[test]
#[ignore = "a measurement: scripts/device-check.sh runs it"]
fn driver_statistics_of_every_variant() {
    let Some((device, adapter)) = statistics_device("driver_statistics_of_every_variant") else {
        return;
    };
    let uniform = KernelOptions::new(64, ParamsMemory::Uniform(MAX_UNIFORM_PARAMS));
    let mut variants: Vec<(String, KernelOptions)> = [32, 64, 128, 256, 512]
        .map(|size| {
            (
                format!("workgroup {size}"),
                KernelOptions::new(size, uniform.params_memory),
            )
        })
        .into();
    variants.push((
        "params storage".into(),
        KernelOptions::new(64, ParamsMemory::Storage),
    ));
    for &chatter_sum in ChatterSum::ALL
        .iter()
        .filter(|&&v| v != ChatterSum::default())
    {
        let options = KernelOptions {
            chatter_sum,
            ..uniform
        };
        variants.push((format!("window {}", chatter_sum.name()), options));
    }
    for &rk4_sums in Rk4Sums::ALL.iter().filter(|&&v| v != Rk4Sums::default()) {
        let options = KernelOptions {
            rk4_sums,
            ..uniform
        };
        variants.push((format!("rk4 sums {}", rk4_sums.name()), options));
    }
    for &leg_loads in LegLoads::ALL.iter().filter(|&&v| v != LegLoads::default()) {
        let options = KernelOptions {
            leg_loads,
            ..uniform
        };
        variants.push((format!("leg {}", leg_loads.name()), options));
    }
    for (what, options) in variants {
        report(
            &adapter,
            &what,
            device.statistics(options, true, &what).as_deref(),
        );
    }
}

//! The kernel on every wgpu backend: naga's SPIR-V (Vulkan), MSL (Metal) and HLSL (DX12) back
//! ends translate the assembled kernel — every params-memory variant, with and without the
//! lane-state binding of runs split in time, every workgroup size the override takes and every
//! way of summing the chattering window — without an error, and `spirv-val` (Debian `spirv-tools`) accepts the SPIR-V
//! where it is installed. Needs no adapter.
//!
//! What this does not prove (docs/gpu.md §Portability): that Apple's Metal compiler and
//! Microsoft's DXC/FXC accept the MSL and HLSL text, or that a driver compiles the SPIR-V; those
//! run only on their platforms.

use std::process::Command;

use detune::eval::gpu::kernel::{
    shader_source, shader_source_with, ChatterSum, KernelOptions, KernelVariant, LegLoads,
    ParamsMemory, Rk4Sums, ENTRY_POINT, FMA_PROBE_SOURCE, MAX_UNIFORM_PARAMS,
};
use naga::back::{hlsl, msl, spv};
use naga::valid::{Capabilities, ModuleInfo, ValidationFlags, Validator};
use naga::{Module, ShaderStage};

use super::{note, shared_gpu};

/// Workgroup sizes the `WORKGROUP_SIZE` override is tested with: the smallest, the default, the
/// largest a desktop adapter takes.
const WORKGROUP_SIZES: [u32; 4] = [1, 32, 64, 256];

/// The WGSL module `src`, parsed and validated (`what` names it in a failure).
pub(super) fn parse(src: &str, what: &str) -> (Module, ModuleInfo) {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{what}: {}", e.emit_to_string(src)));
    let info = Validator::new(ValidationFlags::all(), Capabilities::default())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{what}: {}", e.emit_to_string(src)));
    (module, info)
}

/// `module` with the pipeline constants of `options` substituted for its overrides, as wgpu
/// does before it writes a backend's code.
pub(super) fn with_overrides(
    module: &Module,
    info: &ModuleInfo,
    options: KernelOptions,
    what: &str,
) -> (Module, ModuleInfo) {
    let mut constants = naga::back::PipelineConstants::default();
    for (name, value) in options.constants() {
        constants.insert(name.to_string(), value);
    }
    let (module, info) = naga::back::pipeline_constants::process_overrides(
        module,
        info,
        Some((ShaderStage::Compute, ENTRY_POINT)),
        &constants,
    )
    .unwrap_or_else(|e| panic!("{what}: overrides: {e}"));
    (module.into_owned(), info.into_owned())
}

/// SPIR-V, MSL 2.0 and 2.4, HLSL SM 5.1 and 6.0 of `module`'s compute entry point `entry`;
/// returns the SPIR-V words.
fn translate(module: &Module, info: &ModuleInfo, entry: &str, what: &str) -> Vec<u32> {
    let spirv = spv::write_vec(
        module,
        info,
        &spv::Options::default(),
        Some(&spv::PipelineOptions {
            shader_stage: ShaderStage::Compute,
            entry_point: entry.into(),
        }),
    )
    .unwrap_or_else(|e| panic!("{what}: SPIR-V: {e}"));
    for lang_version in [(2, 0), (2, 4)] {
        let options = msl::Options {
            lang_version,
            ..msl::Options::default()
        };
        let pipeline = msl::PipelineOptions {
            entry_point: Some((ShaderStage::Compute, entry.into())),
            ..msl::PipelineOptions::default()
        };
        let (text, _) = msl::write_string(module, info, &options, &pipeline)
            .unwrap_or_else(|e| panic!("{what}: MSL {lang_version:?}: {e}"));
        assert!(
            text.contains("kernel"),
            "{what}: MSL without a kernel function"
        );
    }
    for shader_model in [hlsl::ShaderModel::V5_1, hlsl::ShaderModel::V6_0] {
        let options = hlsl::Options {
            shader_model,
            ..hlsl::Options::default()
        };
        let pipeline = hlsl::PipelineOptions {
            entry_point: Some((ShaderStage::Compute, entry.into())),
        };
        let mut text = String::new();
        hlsl::Writer::new(&mut text, &options, &pipeline)
            .write(module, info, None)
            .unwrap_or_else(|e| panic!("{what}: HLSL {shader_model:?}: {e}"));
        assert!(
            text.contains("[numthreads("),
            "{what}: HLSL without numthreads"
        );
    }
    spirv
}

/// `spirv-val`'s verdict on the words: `None` when it is not installed, else `Ok` or its
/// complaint.
fn spirv_val(words: &[u32]) -> Option<Result<(), String>> {
    Command::new("spirv-val").arg("--version").output().ok()?;
    let path = std::env::temp_dir().join(format!("detune-kernel-{}.spv", std::process::id()));
    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    std::fs::write(&path, bytes).unwrap();
    let out = Command::new("spirv-val")
        .args(["--target-env", "vulkan1.1"])
        .arg(&path)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&path);
    Some(if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ))
    })
}

/// Counts a module `spirv-val` accepted; fails on one it refused.
fn validated(words: &[u32], what: &str) -> usize {
    match spirv_val(words) {
        None => 0,
        Some(Ok(())) => 1,
        Some(Err(e)) => panic!("{what}: spirv-val: {e}"),
    }
}

/// Every variant of the kernel translates to SPIR-V, MSL and HLSL, and its SPIR-V validates.
#[test]
fn the_kernel_translates_for_every_wgpu_backend() {
    let mut validated = 0;
    let mut translated = 0;
    let variants = [
        ParamsMemory::Storage,
        ParamsMemory::Uniform(MAX_UNIFORM_PARAMS),
        ParamsMemory::Uniform(1),
    ]
    .into_iter()
    .flat_map(|memory| [(memory, true), (memory, false)]);
    for (memory, split) in variants {
        let src = shader_source_with(memory, split);
        let (module, info) = parse(&src, memory.name());
        // Every workgroup size with the default variants, every other variant at the default
        // size.
        let base = KernelOptions::new(64, memory);
        let options = WORKGROUP_SIZES
            .map(|size| KernelOptions::new(size, memory))
            .into_iter()
            .chain(
                ChatterSum::ALL
                    .iter()
                    .filter(|&&sum| sum != ChatterSum::default())
                    .map(|&chatter_sum| KernelOptions {
                        chatter_sum,
                        ..base
                    }),
            )
            .chain(
                Rk4Sums::ALL
                    .iter()
                    .filter(|&&sums| sums != Rk4Sums::default())
                    .map(|&rk4_sums| KernelOptions { rk4_sums, ..base }),
            )
            .chain(
                LegLoads::ALL
                    .iter()
                    .filter(|&&loads| loads != LegLoads::default())
                    .map(|&leg_loads| KernelOptions { leg_loads, ..base }),
            );
        for options in options {
            let what = format!(
                "{} params, {}, workgroup {}, window sum {}, rk4 sums {}, leg {}",
                memory.name(),
                if split {
                    "runs split in time"
                } else {
                    "runs whole"
                },
                options.workgroup_size,
                options.chatter_sum.name(),
                options.rk4_sums.name(),
                options.leg_loads.name()
            );
            let (resolved, resolved_info) = with_overrides(&module, &info, options, &what);
            let words = translate(&resolved, &resolved_info, ENTRY_POINT, &what);
            translated += 1;
            validated += self::validated(&words, &what);
        }
    }
    if validated > 0 {
        // The check can fail: a module cut short is refused.
        let src = shader_source(ParamsMemory::Storage);
        let (module, info) = parse(&src, "storage");
        let options = KernelOptions::new(64, ParamsMemory::Storage);
        let (m, i) = with_overrides(&module, &info, options, "storage");
        let words = translate(&m, &i, ENTRY_POINT, "storage");
        let cut = &words[..words.len() / 2];
        assert!(
            matches!(spirv_val(cut), Some(Err(_))),
            "spirv-val accepted a module cut in half"
        );
    }
    let (probe, probe_info) = parse(FMA_PROBE_SOURCE, "fma probe");
    let entry = probe.entry_points[0].name.clone();
    let words = translate(&probe, &probe_info, &entry, "fma probe");
    validated += self::validated(&words, "fma probe");
    note(&format!(
        "portability: {translated} kernel variants and the fma probe translated to SPIR-V, MSL \
         2.0/2.4 and HLSL SM 5.1/6.0; {validated} SPIR-V modules passed spirv-val{}",
        if validated == 0 {
            " (spirv-val not installed: install spirv-tools)"
        } else {
            ""
        }
    ));
}

/// The batch split follows the device's limits: under wgpu's two standard limit sets (the
/// downlevel set WebGPU-class and older devices meet, and the default) and any workgroup size,
/// one dispatch runs whole workgroups, no more than the workgroup count per dimension allows,
/// and no more lanes than its buffers hold within the binding and buffer size limits.
#[test]
fn dispatch_sizes_respect_the_standard_limit_sets() {
    use detune::eval::gpu::context::{lane_bytes, lanes_within};
    for (name, limits) in [
        ("downlevel_defaults", wgpu::Limits::downlevel_defaults()),
        ("default", wgpu::Limits::default()),
    ] {
        for group in [1u32, 64, 256] {
            let lanes = lanes_within(&limits, group) as u64;
            let bytes = limits
                .max_storage_buffer_binding_size
                .min(limits.max_buffer_size);
            assert_eq!(
                lanes % u64::from(group),
                0,
                "{name}, {group}: whole workgroups"
            );
            assert!(
                lanes <= u64::from(limits.max_compute_workgroups_per_dimension) * u64::from(group),
                "{name}, {group}: {lanes} lanes exceed the workgroup count"
            );
            assert!(
                lanes * lane_bytes() <= bytes,
                "{name}, {group}: {lanes} lanes exceed the binding"
            );
            assert!(
                lanes >= 65_535,
                "{name}, {group}: only {lanes} lanes per dispatch"
            );
        }
    }
}

/// On a device opened with the downlevel limits the kernel gives the adapter-limit device's
/// results bit for bit, also split into many dispatches; limits beyond the adapter's are an
/// error that names the limit.
#[test]
fn a_device_with_downlevel_limits_gives_the_same_results() {
    use detune::eval::gpu::{GpuDevice, GpuEvaluator};
    let Some(mut shared) = shared_gpu("a_device_with_downlevel_limits_gives_the_same_results")
    else {
        return;
    };
    let genomes = super::random_gains(0x5eed_0a11, 80);
    let want = shared.evaluate_totals(&genomes).expect("adapter limits");
    let device = GpuDevice::request_with_limits(Some(wgpu::Limits::downlevel_defaults()))
        .expect("a downlevel device");
    let mut gpu = GpuEvaluator::with_device(device, &super::scenario()).expect("evaluator");
    assert_eq!(gpu.evaluate_totals(&genomes).expect("downlevel"), want);
    gpu.context_mut().set_dispatch_limit(Some(13));
    assert_eq!(
        gpu.evaluate_totals(&genomes).expect("downlevel, split"),
        want
    );
    // The storage-params variant binds five storage buffers, one more than the downlevel set
    // allows: refused with the limit named, not a crash (such devices get uniform params, up to
    // 64 scenarios).
    let downlevel = GpuDevice::request_with_limits(Some(wgpu::Limits::downlevel_defaults()))
        .expect("a downlevel device");
    let err = detune::eval::gpu::kernel::Kernel::with_options(
        downlevel.device(),
        &shader_source(ParamsMemory::Storage),
        KernelOptions::new(64, ParamsMemory::Storage),
    )
    .expect_err("five storage buffers on a four-buffer device");
    note(&format!("downlevel device, storage params: {err}"));
    assert!(err.to_string().contains("limit is 4"), "{err}");
    let beyond = wgpu::Limits {
        max_compute_workgroups_per_dimension: u32::MAX,
        ..wgpu::Limits::default()
    };
    let err = GpuDevice::request_with_limits(Some(beyond)).expect_err("beyond the adapter");
    let text = err.to_string();
    assert!(
        text.contains("max_compute_workgroups_per_dimension"),
        "{text}"
    );
}

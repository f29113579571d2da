//! The buffer structs, constants and bindings against the shader as naga reads it. Needs no GPU,
//! so a layout slip is caught on every machine before any kernel runs.

use detune::eval::gpu::kernel;
use detune::eval::gpu::layout::{
    self, struct_layouts, MAX_CHATTER_WINDOW, MAX_LEGS, WORKGROUP_SIZE,
};
use detune::eval::gpu::{ChatterSum, KernelVariant, LegLoads, ParamsMemory, Rk4Sums};

fn naga_module(src: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("WGSL does not parse:\n{}", e.emit_to_string(src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("WGSL does not validate:\n{}", e.emit_to_string(src)));
    module
}

/// Every file of the kernel parses and validates together with the files before it, with the
/// params binding of `memory`.
fn every_prefix_validates(memory: ParamsMemory) {
    let mut prefix = String::new();
    for (name, text) in kernel::shader_files(memory) {
        prefix.push_str(&text);
        prefix.push('\n');
        let module = naga::front::wgsl::parse_str(&prefix).unwrap_or_else(|e| {
            panic!(
                "{name} (with the files before it, params {memory:?}) does not parse:\n{}",
                e.emit_to_string(&prefix)
            )
        });
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .unwrap_or_else(|e| {
            panic!(
                "{name} (with the files before it, params {memory:?}) does not validate:\n{}",
                e.emit_to_string(&prefix)
            )
        });
    }
}

fn constant(module: &naga::Module, name: &str) -> naga::Literal {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("WGSL has no constant {name}"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(l) => l,
        ref e => panic!("constant {name} is not a literal: {e:?}"),
    }
}

/// Every prefix of the shader files (layout, layout + real, ...) parses and validates, so a
/// broken file is named; every buffer struct has the Rust member names, offsets and sizes; the
/// shared constants, the workgroup size and the bindings agree with the Rust side.
#[test]
fn layout_matches_wgsl() {
    for memory in [ParamsMemory::Storage, ParamsMemory::Uniform(64)] {
        every_prefix_validates(memory);
    }
    naga_module(kernel::FMA_PROBE_SOURCE);
    let src = kernel::shader_source(ParamsMemory::Storage);
    let module = naga_module(&src);
    let ctx = module.to_ctx();

    for rust in struct_layouts() {
        let (_, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(rust.name))
            .unwrap_or_else(|| panic!("WGSL has no struct {}", rust.name));
        let naga::TypeInner::Struct { ref members, span } = ty.inner else {
            panic!("WGSL {} is not a struct", rust.name);
        };
        let wgsl: Vec<(String, usize, usize)> = members
            .iter()
            .map(|m| {
                (
                    m.name.clone().unwrap_or_default(),
                    m.offset as usize,
                    module.types[m.ty].inner.size(ctx) as usize,
                )
            })
            .collect();
        let rust_members: Vec<(String, usize, usize)> = rust
            .members
            .iter()
            .map(|m| (m.name.to_string(), m.offset, m.size))
            .collect();
        assert_eq!(wgsl, rust_members, "members of {}", rust.name);
        assert_eq!(span as usize, rust.size, "size of {}", rust.name);
        // An array member matches a Rust `[f32; N]` / `[u32; N]` only with no padding between
        // elements: 4-byte scalars at stride 4, or `vec4`s of them at stride 16 (the form a
        // uniform buffer can hold).
        for m in members {
            if let naga::TypeInner::Array { base, size, stride } = module.types[m.ty].inner {
                let name = m.name.as_deref().unwrap_or_default();
                let naga::ArraySize::Constant(n) = size else {
                    panic!("{}.{name} is a runtime-sized array", rust.name);
                };
                let scalar = |inner: &naga::TypeInner| {
                    matches!(
                        inner,
                        naga::TypeInner::Scalar(naga::Scalar {
                            kind: naga::ScalarKind::Float | naga::ScalarKind::Uint,
                            width: 4
                        })
                    )
                };
                let per_element = match &module.types[base].inner {
                    inner if scalar(inner) => 1,
                    naga::TypeInner::Vector {
                        size: naga::VectorSize::Quad,
                        scalar: s,
                    } if scalar(&naga::TypeInner::Scalar(*s)) => 4,
                    _ => panic!(
                        "{}.{name} is not an array of 4-byte scalars or vec4s",
                        rust.name
                    ),
                };
                assert_eq!(stride, 4 * per_element, "stride of {}.{name}", rust.name);
                if (rust.name, name) == ("StartState", "window") {
                    assert_eq!(
                        n.get() as usize * per_element as usize,
                        MAX_CHATTER_WINDOW,
                        "StartState.window"
                    );
                }
            }
        }
    }

    let u32_const = |name: &str| match constant(&module, name) {
        naga::Literal::U32(v) => v,
        l => panic!("{name} is {l:?}, expected u32"),
    };
    assert_eq!(u32_const("MAX_LEGS") as usize, MAX_LEGS);
    assert_eq!(u32_const("MAX_CHATTER_WINDOW") as usize, MAX_CHATTER_WINDOW);
    // The workgroup size and the chattering sum are pipeline-overridable; their defaults are
    // the Rust ones, and so are the sum's codes.
    let override_default = |name: &str| {
        let (_, o) = module
            .overrides
            .iter()
            .find(|(_, o)| o.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("WGSL has no override {name}"));
        match o.init.map(|e| &module.global_expressions[e]) {
            Some(naga::Expression::Literal(naga::Literal::U32(n))) => *n,
            other => panic!("{name} defaults to {other:?}"),
        }
    };
    assert_eq!(override_default("WORKGROUP_SIZE"), WORKGROUP_SIZE);
    assert_eq!(
        override_default("CHATTER_SUM"),
        ChatterSum::default().code()
    );
    for (name, sum) in [
        ("CHATTER_SUM_FULL", ChatterSum::Full),
        ("CHATTER_SUM_BLOCKS", ChatterSum::Blocks),
        ("CHATTER_SUM_RUNNING", ChatterSum::Running),
    ] {
        assert_eq!(u32_const(name), sum.code(), "{name}");
    }
    assert_eq!(override_default("RK4_SUMS"), Rk4Sums::default().code());
    assert_eq!(override_default("LEG_LOADS"), LegLoads::default().code());
    for (name, loads) in [
        ("LEG_LOADS_HELD", LegLoads::Held),
        ("LEG_LOADS_AT_USE", LegLoads::AtUse),
    ] {
        assert_eq!(u32_const(name), loads.code(), "{name}");
    }
    for (name, sums) in [
        ("RK4_SUMS_END", Rk4Sums::End),
        ("RK4_SUMS_EARLY", Rk4Sums::Early),
    ] {
        assert_eq!(u32_const(name), sums.code(), "{name}");
    }
    assert_eq!(u32_const("LEG_LINE"), layout::LEG_LINE);
    assert_eq!(u32_const("LEG_ARC"), layout::LEG_ARC);

    use std::f64::consts::PI;
    for (name, want) in [
        ("PI", PI),
        ("TAU", std::f64::consts::TAU),
        ("RAD_TO_DEG", 180.0 / PI),
        ("EIGHT_OVER_PI", 8.0 / PI),
        ("ONE_SIXTH", 1.0 / 6.0),
        ("ONE_120TH", 1.0 / 120.0),
        ("ONE_THIRD", 1.0 / 3.0),
        ("ONE_30TH", 1.0 / 30.0),
        ("ONE_840TH", 1.0 / 840.0),
    ] {
        let want = <f32 as detune::numerics::real::Real>::from_f64(want);
        match constant(&module, name) {
            naga::Literal::F32(got) => {
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "{name}: WGSL {got}, Rust {want}"
                )
            }
            l => panic!("{name} is {l:?}, expected f32"),
        }
    }
    // The tanh clamp changes nothing for a correct f32 tanh.
    let sat = match constant(&module, "TANH_SATURATION") {
        naga::Literal::F32(v) => v,
        l => panic!("TANH_SATURATION is {l:?}"),
    };
    assert_eq!(sat.tanh(), 1.0);
    assert_eq!((-sat).tanh(), -1.0);

    let entry = module
        .entry_points
        .iter()
        .find(|e| e.name == kernel::ENTRY_POINT)
        .expect("entry point");
    let overrides = entry
        .workgroup_size_overrides
        .expect("an overridable workgroup size");
    assert!(overrides[0].is_some() && overrides[1].is_none() && overrides[2].is_none());
    assert_eq!(entry.workgroup_size[1..], [1, 1]);

    let expect_binding = [
        (kernel::binding::PARAMS, "params", "Params"),
        (kernel::binding::LEGS, "legs", "Leg"),
        (kernel::binding::GENOMES, "genomes", "Genome"),
        (kernel::binding::RESULTS, "results", "LaneResult"),
        (kernel::binding::INFO, "info", "DispatchInfo"),
        (kernel::binding::TRACE, "trace", "TraceRecord"),
        (kernel::binding::LANE_STATES, "lane_states", "LaneState"),
    ];
    for (binding, var, element) in expect_binding {
        let (_, g) = module
            .global_variables
            .iter()
            .find(|(_, g)| g.name.as_deref() == Some(var))
            .unwrap_or_else(|| panic!("WGSL has no global {var}"));
        let rb = g.binding.as_ref().expect("bound global");
        assert_eq!((rb.group, rb.binding), (0, binding), "binding of {var}");
        let ty = &module.types[g.ty];
        let inner_name = match ty.inner {
            naga::TypeInner::Array { base, .. } => module.types[base].name.clone(),
            _ => ty.name.clone(),
        };
        assert_eq!(
            inner_name.as_deref(),
            Some(element),
            "element type of {var}"
        );
    }
    // The host sizes the lane-state rows it never reads: the size must be the shader's.
    let (_, lane_state) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("LaneState"))
        .expect("WGSL has no struct LaneState");
    assert_eq!(
        u64::from(lane_state.inner.size(ctx)),
        kernel::LANE_STATE_BYTES,
        "LaneState size"
    );
    // A kernel that runs every run whole declares no lane-state binding and still validates.
    let whole = naga_module(&kernel::shader_source_with(
        ParamsMemory::Uniform(64),
        false,
    ));
    assert!(whole
        .global_variables
        .iter()
        .all(|(_, g)| g.name.as_deref() != Some("lane_states")));
}

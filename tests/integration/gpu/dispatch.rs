//! How a batch reaches the kernel changes no result, bit for bit: its order, a split into
//! several dispatches, the workgroup size and where the params live. These are the freedoms the
//! host takes for speed, so each is held to exact equality.

use detune::eval::gpu::layout::{self, WORKGROUP_SIZE};
use detune::eval::gpu::{KernelOptions, ParamsMemory};
use detune::sim::SimParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{random_gains, scenario, shared_gpu};

/// A lane's result depends only on its genome: evaluating a shuffled batch gives the shuffled
/// results, bit for bit, whichever workgroup and neighbours a genome lands with.
#[test]
fn permuting_a_batch_permutes_its_results() {
    let Some(mut gpu) = shared_gpu("permuting_a_batch_permutes_its_results") else {
        return;
    };
    let rows = 80; // one full workgroup of 64 and a partial one
    let genomes = random_gains(0x5eed_0003, rows);
    let mut order: Vec<usize> = (0..rows).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0004);
    for i in (1..rows).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let shuffled: Vec<f64> = order
        .iter()
        .flat_map(|&i| genomes[6 * i..6 * i + 6].iter().copied())
        .collect();
    let base = gpu.evaluate_totals(&genomes).expect("gpu evaluation");
    let perm = gpu.evaluate_totals(&shuffled).expect("gpu evaluation");
    for (slot, &i) in order.iter().enumerate() {
        assert_eq!(
            perm[slot], base[i],
            "genome {i} moved to lane {slot} changed its result"
        );
    }
    let again = gpu.evaluate_totals(&genomes).expect("gpu evaluation");
    assert_eq!(again, base, "the same batch twice gave different results");
}

/// A batch split into many dispatches (forced limit of 7 lanes, so partial workgroups and
/// several submissions) gives the results of one dispatch bit for bit, and recorded lanes keep
/// their batch index across the split.
#[test]
fn split_dispatches_match_one_dispatch() {
    let Some(mut gpu) = shared_gpu("split_dispatches_match_one_dispatch") else {
        return;
    };
    let genomes = random_gains(0x5eed_0005, 40);
    let whole = gpu.evaluate_totals(&genomes).expect("one dispatch");
    let (_, whole_trace) = gpu.evaluate_traced(&genomes, 10, 50).expect("traced");
    gpu.context_mut().set_dispatch_limit(Some(7));
    let limit = gpu.context_mut().lanes_per_dispatch();
    let split = gpu.evaluate_totals(&genomes);
    let split_trace = gpu.evaluate_traced(&genomes, 10, 50);
    gpu.context_mut().set_dispatch_limit(None);
    assert_eq!(limit, 7);
    assert_eq!(split.expect("split dispatches"), whole);
    let (_, split_trace) = split_trace.expect("split traced");
    assert_eq!(split_trace, whole_trace);
    assert!(gpu.context_mut().lanes_per_dispatch() >= 40);
}

/// A run split in time over several dispatches (997 steps each, which does not divide the 6 000
/// steps of the test scenario) gives the results and the recorded trajectory of one dispatch
/// bit for bit, and more than one dispatch ran.
#[test]
fn runs_split_in_time_match_one_dispatch() {
    let Some(mut gpu) = shared_gpu("runs_split_in_time_match_one_dispatch") else {
        return;
    };
    assert!(
        gpu.context_mut().splits_runs(),
        "lavapipe binds the lane states"
    );
    let genomes = random_gains(0x5eed_0997, 70);
    let whole = gpu.evaluate_totals(&genomes).expect("one dispatch");
    let (_, whole_trace) = gpu.evaluate_traced(&genomes, 3, 2500).expect("traced");
    gpu.context_mut().set_steps_per_dispatch(Some(997));
    let before = gpu.context_mut().dispatches();
    let split = gpu.evaluate_totals(&genomes);
    let ran = gpu.context_mut().dispatches() - before;
    let split_trace = gpu.evaluate_traced(&genomes, 3, 2500);
    gpu.context_mut().set_steps_per_dispatch(None);
    assert!(ran > 1, "{ran} dispatch(es) ran");
    assert_eq!(ran, 7, "6000 steps in dispatches of 997");
    assert_eq!(split.expect("split in time"), whole);
    let (_, split_trace) = split_trace.expect("split traced");
    assert_eq!(split_trace, whole_trace);
}

/// The workgroup size (pipeline-overridable, `DETUNE_GPU_WORKGROUP_SIZE`) changes no result:
/// 70 lanes (no multiple of any size, so the last group is partial) give the same totals bit for
/// bit with 16, 32 and 128 invocations per workgroup as with the default.
#[test]
fn workgroup_size_changes_no_result() {
    let Some(mut shared) = shared_gpu("workgroup_size_changes_no_result") else {
        return;
    };
    let device = shared.context_mut().device().clone();
    let genomes = random_gains(0x5eed_0900, 70);
    let want = shared.evaluate_totals(&genomes).expect("default size");
    // `shared` stays held: no other GPU test runs on the device meanwhile.
    let p = SimParams::<f32>::new(&scenario()).expect("params");
    let (params, legs) = layout::pack_params(&p).expect("pack");
    let packed = detune::eval::gpu::pack_genomes(&genomes).expect("genomes");
    for size in [16, 32, 128] {
        let mut ctx = detune::eval::gpu::GpuContext::with_workgroup_size(
            device.clone(),
            &[params],
            &legs,
            size,
        )
        .expect("context");
        assert_eq!(ctx.workgroup_size(), size);
        let (lanes, _) = ctx.run(&packed, None).expect("run");
        let got: Vec<_> = lanes.iter().map(layout::totals_of).collect();
        assert_eq!(got, want, "workgroup size {size}");
    }
}

/// Where the params live (a uniform array, the default for few scenarios, or a storage array)
/// changes no result: the same 70 lanes give the same totals bit for bit, and a uniform too
/// small for the scenarios is an error.
#[test]
fn params_memory_changes_no_result() {
    let Some(mut shared) = shared_gpu("params_memory_changes_no_result") else {
        return;
    };
    let device = shared.context_mut().device().clone();
    assert!(
        matches!(
            shared.context_mut().params_memory(),
            ParamsMemory::Uniform(_)
        ),
        "one scenario goes to a uniform by default"
    );
    let genomes = random_gains(0x5eed_0a00, 70);
    let want = shared.evaluate_totals(&genomes).expect("default memory");
    // `shared` stays held: no other GPU test runs on the device meanwhile.
    let p = SimParams::<f32>::new(&scenario()).expect("params");
    let (params, legs) = layout::pack_params(&p).expect("pack");
    let packed = detune::eval::gpu::pack_genomes(&genomes).expect("genomes");
    for memory in [ParamsMemory::Storage, ParamsMemory::Uniform(1)] {
        let mut ctx = detune::eval::gpu::GpuContext::with_options(
            device.clone(),
            &[params],
            &legs,
            KernelOptions::new(WORKGROUP_SIZE, memory),
        )
        .expect("context");
        assert_eq!(ctx.params_memory(), memory);
        let (lanes, _) = ctx.run(&packed, None).expect("run");
        let got: Vec<_> = lanes.iter().map(layout::totals_of).collect();
        assert_eq!(got, want, "params in {memory:?}");
    }
    let two_legs: Vec<_> = legs.iter().chain(&legs).copied().collect();
    let e = detune::eval::gpu::GpuContext::with_options(
        device,
        &[params, params],
        &two_legs,
        KernelOptions::new(WORKGROUP_SIZE, ParamsMemory::Uniform(1)),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("uniform") && e.contains("2 scenarios"), "{e}");
}

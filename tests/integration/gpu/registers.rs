//! Kernel variants that hold fewer values live without changing an operation
//! (docs/gpu.md §Live registers): each must give the default kernel's results and trajectories
//! bit for bit.

use detune::eval::gpu::{pack_genomes, GpuDevice, KernelOptions, LegLoads, RecordRequest, Rk4Sums};
use detune::scenario::{ControllerSpec, Scenario};

use super::agreement::path_scenarios;
use super::{random_gains, shared_device, variant_context};

/// The default kernel and the one `set` changes give the same lane results and the same trace
/// rows, step by step, for the baseline and 64 seeded gain vectors, on the paper circle and on
/// a polyline whose legs switch during the run.
fn same_bits(device: &GpuDevice, what: &str, set: impl Fn(&mut KernelOptions)) {
    let polyline = path_scenarios().pop().expect("the polyline");
    let circle: Scenario = super::scenario();
    for (name, sc) in [("circle", circle), ("polyline", polyline)] {
        let mut genomes = ControllerSpec::default().baseline_gains.to_vec();
        genomes.extend(random_gains(0x5eed_0c00, 64));
        let packed = pack_genomes(&genomes).expect("genomes");
        let (mut default, p) = variant_context(device, &sc, |_| {});
        let (mut variant, _) = variant_context(device, &sc, &set);
        let record = Some(RecordRequest {
            lanes: 65,
            steps: p.cost.steps,
        });
        let (want_lanes, want_trace) = default.run(&packed, record).expect("default");
        let (lanes, trace) = variant.run(&packed, record).expect(what);
        assert_eq!(lanes, want_lanes, "{what}, {name}: lane results");
        let differ = trace
            .iter()
            .zip(&want_trace)
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(
            differ,
            0,
            "{what}, {name}: {differ} of {} trace rows differ",
            trace.len()
        );
    }
}

/// k2 + k3 formed before the fourth stage (`DETUNE_GPU_RK4=early`) against the final
/// combination (`scripts/kernel-mutants.sh` shows the comparison can fail).
#[test]
fn early_rk4_sums_change_no_result() {
    let Some(device) = shared_device("early_rk4_sums_change_no_result") else {
        return;
    };
    same_bits(&device, "early rk4 sums", |o| o.rk4_sums = Rk4Sums::Early);
}

/// The leg held through the step (`DETUNE_GPU_LEG=held`) against reading it at each use, the
/// default (`scripts/kernel-mutants.sh` shows the comparison can fail).
#[test]
fn a_held_leg_changes_no_result() {
    assert_eq!(
        LegLoads::default(),
        LegLoads::AtUse,
        "held is compared with the default"
    );
    let Some(device) = shared_device("a_held_leg_changes_no_result") else {
        return;
    };
    same_bits(&device, "a held leg", |o| o.leg_loads = LegLoads::Held);
}

//! Kernel variants that hold fewer values live without changing an operation
//! (docs/gpu.md §Live registers): each must give the default kernel's results and trajectories
//! bit for bit.

use detune::eval::gpu::RecordRequest;
use detune::eval::gpu::{pack_genomes, Rk4Sums};
use detune::scenario::ControllerSpec;

use super::{random_gains, scenario, shared_device, variant_context};

/// k2 + k3 formed before the fourth stage (`DETUNE_GPU_RK4=early`) against the final
/// combination: the same lane results and the same trace rows, step by step, for the baseline
/// and 64 seeded gain vectors (`scripts/kernel-mutants.sh` shows the comparison can fail).
#[test]
fn early_rk4_sums_change_no_result() {
    let Some(device) = shared_device("early_rk4_sums_change_no_result") else {
        return;
    };
    let sc = scenario();
    let mut genomes = ControllerSpec::default().baseline_gains.to_vec();
    genomes.extend(random_gains(0x5eed_0c00, 64));
    let packed = pack_genomes(&genomes).expect("genomes");
    let (mut end, p) = variant_context(&device, &sc, |o| o.rk4_sums = Rk4Sums::End);
    let (mut early, _) = variant_context(&device, &sc, |o| o.rk4_sums = Rk4Sums::Early);
    let record = Some(RecordRequest {
        lanes: 65,
        steps: p.cost.steps,
    });
    let (want_lanes, want_trace) = end.run(&packed, record).expect("end");
    let (lanes, trace) = early.run(&packed, record).expect("early");
    assert_eq!(lanes, want_lanes, "lane results");
    let differ = trace
        .iter()
        .zip(&want_trace)
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(differ, 0, "{differ} of {} trace rows differ", trace.len());
}

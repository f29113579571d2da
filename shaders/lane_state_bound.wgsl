// The lane-state binding of a kernel that can split runs in time (devices with the storage
// buffers for it): lane i of a dispatch keeps its state in row i.
@group(0) @binding(6) var<storage, read_write> lane_states: array<LaneState>;

fn lane_state_load(i: u32) -> LaneState {
    return lane_states[i];
}

fn lane_state_store(i: u32, s: LaneState) {
    lane_states[i] = s;
}

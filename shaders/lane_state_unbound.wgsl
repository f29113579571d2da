// A kernel that runs every run whole (a device with too few storage buffers for the lane-state
// binding): the host never asks it to resume or store, so these are never called with effect.

fn lane_state_load(i: u32) -> LaneState {
    var s: LaneState;
    return s;
}

fn lane_state_store(i: u32, s: LaneState) {}

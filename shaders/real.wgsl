// Twin of src/real.rs: the scalar helpers the physics is written with.

// Twin of `wrap_angle`: a to (−π, π], as a − 2π⌈(a − π)/2π⌉ written with floor.
fn wrap_angle(a: f32) -> f32 {
    return a + TAU * floor((PI - a) / TAU);
}

// Twin of `Real::tanh` for f32. The clamp keeps drivers whose tanh overflows through exp from
// returning NaN; for a correct tanh it changes nothing (see TANH_SATURATION).
fn real_tanh(x: f32) -> f32 {
    return tanh(clamp(x, -TANH_SATURATION, TANH_SATURATION));
}

// Tells whether this device fuses `fma`: out = fma(a, b, c) for the inputs the host writes,
// read from a buffer so no compiler can fold them. With a = b = 1 + 2⁻¹² and c = −(1 + 2⁻¹¹)
// the exact result is 2⁻²⁴; a driver that multiplies and then adds rounds a·b to 1 + 2⁻¹¹ first
// and returns 0 (WGSL lets it: `fma` inherits the accuracy of e1 * e2 + e3).

@group(0) @binding(0) var<storage, read_write> values: array<f32, 4>;

@compute @workgroup_size(1)
fn main() {
    values[3] = fma(values[0], values[1], values[2]);
}

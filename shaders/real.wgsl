// Twin of src/numerics/real.rs: the scalar functions the physics is written with.
//
// sin/cos, atan2 and tanh are computed here instead of with the WGSL built-ins, because the
// built-ins' accuracy is the driver's choice and Vulkan lets it be poor: sin and cos may be off
// by 2⁻¹¹ absolute (relative errors of 10⁻³ for the small rudder and drift angles), atan by 4096
// ulp, and tanh is defined through (eˣ − e⁻ˣ)/(eˣ + e⁻ˣ), which Mesa implements literally, so
// tanh(10⁻³) loses four digits — the ISMC surfaces σ2, σ3, σ4 live there. The versions below
// are within 1.6 ulp (sin, cos, tanh) and 3.1 ulp (atan2) of the exact value on every device,
// as close to the CPU's libm as f32 allows. They are the single-precision Cephes algorithms
// (S. L. Moshier): Cody–Waite reduction by π/4 in three parts, then minimax polynomials; exp and
// sqrt stay built-in (Vulkan bounds them to a few ulp).

// Three-part π/4 for the Cody–Waite reduction; the first two are exact in few bits, so
// q·DP1 and q·DP2 are exact products for the |x| < 8192 this model sees.
const SINCOS_DP1: f32 = 0.78515625;
const SINCOS_DP2: f32 = 2.4187564849853515625e-4;
const SINCOS_DP3: f32 = 3.77489497744594108e-8;
const FOUR_OVER_PI: f32 = 1.2732395447351628;
const SIN_C1: f32 = -1.9515295891e-4;
const SIN_C2: f32 = 8.3321608736e-3;
const SIN_C3: f32 = -1.6666654611e-1;
const COS_C1: f32 = 2.443315711809948e-5;
const COS_C2: f32 = -1.388731625493765e-3;
const COS_C3: f32 = 4.166664568298827e-2;
const ATAN_C1: f32 = 8.05374449538e-2;
const ATAN_C2: f32 = -1.38776856032e-1;
const ATAN_C3: f32 = 1.99777106478e-1;
const ATAN_C4: f32 = -3.33329491539e-1;
const TAN_PI_8: f32 = 0.41421356237309503;
const PI_2: f32 = 1.5707963267948966;
const PI_4: f32 = 0.7853981633974483;
const TANH_C1: f32 = -5.70498872745e-3;
const TANH_C2: f32 = 2.06390887954e-2;
const TANH_C3: f32 = -5.37397155531e-2;
const TANH_C4: f32 = 1.33314422036e-1;
const TANH_C5: f32 = -3.33332819422e-1;
// Below this |x| tanh uses its polynomial, above it 1 − 2/(e^{2|x|} + 1).
const TANH_POLY_LIMIT: f32 = 0.625;
// Keeps atan2's ratio finite where both arguments vanish (the model never asks there).
const ATAN2_TINY: f32 = 1e-30;

// Twin of `wrap_angle`: a to (−π, π], as a − 2π⌈(a − π)/2π⌉ written with floor.
fn wrap_angle(a: f32) -> f32 {
    return fma(TAU, floor((PI - a) / TAU), a);
}

// Twin of `Real::sin_cos`: (sin x, cos x).
fn real_sin_cos(x: f32) -> vec2<f32> {
    let ax = abs(x);
    // The even multiple q of π/4 nearest to |x| from below-or-above, so |r| ≤ π/4.
    let j = floor(ax * FOUR_OVER_PI);
    let q = j + (j - 2.0 * floor(0.5 * j));
    let r = ((ax - q * SINCOS_DP1) - q * SINCOS_DP2) - q * SINCOS_DP3;
    let z = r * r;
    let s = r + r * z * ((SIN_C1 * z + SIN_C2) * z + SIN_C3);
    let c = 1.0 - 0.5 * z + z * z * ((COS_C1 * z + COS_C2) * z + COS_C3);
    // Quadrant of |x|: 0..3 for q/2 = 0, 1, 2, 3 (mod 4).
    let n = u32(0.5 * q) & 3u;
    let sin_abs = select(select(select(-c, -s, n == 2u), c, n == 1u), s, n == 0u);
    let cos_abs = select(select(select(s, -c, n == 2u), -s, n == 1u), c, n == 0u);
    return vec2<f32>(select(sin_abs, -sin_abs, x < 0.0), cos_abs);
}

// Twin of `Real::atan2`: the angle of (x, y) in (−π, π].
fn real_atan2(y: f32, x: f32) -> f32 {
    let ax = abs(x);
    let ay = abs(y);
    let t = min(ax, ay) / max(max(ax, ay), ATAN2_TINY);
    let reduce = t > TAN_PI_8;
    let tr = select(t, (t - 1.0) / (t + 1.0), reduce);
    let z = tr * tr;
    let base = select(0.0, PI_4, reduce);
    let a0 = base + ((((ATAN_C1 * z + ATAN_C2) * z + ATAN_C3) * z + ATAN_C4) * z * tr + tr);
    let a1 = select(a0, PI_2 - a0, ay > ax);
    let a2 = select(a1, PI - a1, x < 0.0);
    return select(a2, -a2, y < 0.0);
}

// Twin of `Real::tanh`. The clamp keeps e^{2|x|} finite; f32 tanh is ±1 exactly from
// |x| ≈ 9.01, so it changes no result (see TANH_SATURATION).
fn real_tanh(x: f32) -> f32 {
    let xc = clamp(x, -TANH_SATURATION, TANH_SATURATION);
    let a = abs(xc);
    let far = 1.0 - 2.0 / (exp(2.0 * a) + 1.0);
    let z = xc * xc;
    let near = ((((TANH_C1 * z + TANH_C2) * z + TANH_C3) * z + TANH_C4) * z + TANH_C5) * z * xc + xc;
    return select(select(far, -far, xc < 0.0), near, a <= TANH_POLY_LIMIT);
}

//! The floating-point abstraction the physics is written against.
//!
//! The model, path, disturbance, controller and cost code is generic over [`Real`] so the same
//! source runs as the `f64` reference, as `f32` (the precision the GPU shader uses, so a GPU
//! result can be told apart from a precision effect), and as SIMD lanes (`wide::f64x4`,
//! `wide::f32x8`: four or eight candidates stepped in lockstep, see [`Lanes`]; [`Interleave`]
//! steps several such vectors as one value). The physics is written branch-free: every choice
//! between two formulas (a coefficient picked by the sign of a drift angle, a clamp, a
//! steering-gear stop) is a [`Real::select`] on a comparison mask, as the WGSL twin writes it
//! with `select`.
//!
//! # Lanes and their transcendentals
//! The scalar types call the platform's libm; the SIMD types use the hardware `sqrt`, `wide`'s
//! polynomial `sin_cos`, `atan2` and `exp`, and this module's branch-free lane `tanh` (`wide` has
//! none). Their accuracy against libm over the ranges the model uses is checked by the `lanes`
//! integration tests; the figures are in `docs/performance.md`. So a SIMD lane is *not*
//! bit-identical to the scalar run of the same candidate (the libm results differ in the last
//! bits and the closed loop amplifies that), but a lane never depends on its neighbours: every
//! operation is lane-wise, so a candidate's result is the same in whichever chunk and lane it is
//! evaluated.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use wide::{f32x8, f64x4, CmpGe, CmpGt, CmpLe, CmpLt};

/// A comparison result: one flag per lane (a plain `bool` for scalars).
pub trait Mask: Copy + std::fmt::Debug + PartialEq + Send + Sync + 'static {
    /// Lane-wise logical and.
    fn and(self, other: Self) -> Self;
    /// Lane-wise logical or.
    fn or(self, other: Self) -> Self;
    /// Lane-wise logical not.
    fn not(self) -> Self;
    /// True when any lane is set (a lockstep batch goes on while any lane is alive).
    fn any(self) -> bool;
}

impl Mask for bool {
    #[inline(always)]
    fn and(self, other: Self) -> Self {
        self && other
    }
    #[inline(always)]
    fn or(self, other: Self) -> Self {
        self || other
    }
    #[inline(always)]
    fn not(self) -> Self {
        !self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
}

/// Floating-point numbers the physics is generic over.
pub trait Real:
    Copy
    + Debug
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// The comparison result type.
    type Mask: Mask;

    /// Converts a model constant. This is the one place where `f64` data become `T`.
    fn from_f64(x: f64) -> Self;
    /// `self · a + b`, rounded once (a fused multiply-add). Written explicitly where the model
    /// multiplies and adds, so every path fuses the same operations: the scalar types call
    /// `mul_add` (the FMA instruction where the target has it, otherwise libm's correctly rounded
    /// `fma`, so the result does not depend on the build), the lanes the vector FMA, the shader
    /// WGSL `fma`. The compiler is never left to contract `a * b + c` itself: its choice would
    /// depend on the inlining context and so on the batch a candidate is evaluated in.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// −self, by flipping the sign bit. The lane types need it: `wide`'s `Neg` computes 0 − x,
    /// a subtraction the compiler may not fold into a fused multiply-add (it differs from −x in
    /// the sign of a zero), so [`Interleave`] negates with this.
    fn flip_sign(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Sine and cosine together.
    fn sin_cos(self) -> (Self, Self);
    /// Four-quadrant arctangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
    /// Natural exponential.
    fn exp(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Largest integer not greater than `self`.
    fn floor(self) -> Self;
    /// The smaller of two values.
    fn min(self, other: Self) -> Self;
    /// The larger of two values.
    fn max(self, other: Self) -> Self;
    /// `self > other`, lane-wise.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self < other`, lane-wise.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self >= other`, lane-wise.
    fn ge(self, other: Self) -> Self::Mask;
    /// `self <= other`, lane-wise. Written `!(a <= b)` it also catches NaN on the CPU.
    fn le(self, other: Self) -> Self::Mask;
    /// `if mask { a } else { b }`, lane-wise (WGSL `select(b, a, mask)`).
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;

    /// Zero.
    #[inline(always)]
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
    /// One.
    #[inline(always)]
    fn one() -> Self {
        Self::from_f64(1.0)
    }
    /// Square.
    #[inline(always)]
    fn sq(self) -> Self {
        self * self
    }
    /// `self` limited to `[lo, hi]`.
    #[inline(always)]
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

/// A scalar [`Real`] whose value can be read back as `f64` (for reports and metrics).
pub trait Scalar: Real<Mask = bool> + PartialOrd {
    /// The value as `f64` (exact for both `f32` and `f64`).
    fn to_f64(self) -> f64;
}

macro_rules! impl_real_for_float {
    ($t:ty) => {
        impl Real for $t {
            type Mask = bool;
            #[inline(always)]
            #[allow(
                clippy::cast_possible_truncation,
                reason = "the one documented f64 -> f32 conversion of model data"
            )]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn flip_sign(self) -> Self {
                -self
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                <$t>::sin_cos(self)
            }
            #[inline(always)]
            fn atan2(self, x: Self) -> Self {
                <$t>::atan2(self, x)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$t>::floor(self)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn gt(self, other: Self) -> bool {
                self > other
            }
            #[inline(always)]
            fn lt(self, other: Self) -> bool {
                self < other
            }
            #[inline(always)]
            fn ge(self, other: Self) -> bool {
                self >= other
            }
            #[inline(always)]
            fn le(self, other: Self) -> bool {
                self <= other
            }
            #[inline(always)]
            fn select(mask: bool, a: Self, b: Self) -> Self {
                if mask {
                    a
                } else {
                    b
                }
            }
        }

        impl Scalar for $t {
            #[inline(always)]
            fn to_f64(self) -> f64 {
                f64::from(self)
            }
        }
    };
}

impl_real_for_float!(f32);
impl_real_for_float!(f64);

/// A [`Real`] made of `LANES` independent lanes of a scalar type: the scalars themselves
/// (one lane) and the SIMD vectors. Lanes are written and read one at a time only at the edges
/// of a run (gains in, totals out, a polyline's per-lane leg), never inside the physics.
pub trait Lanes: Real {
    /// The scalar type of one lane.
    type Elem: Scalar;
    /// Number of lanes.
    const LANES: usize;
    /// A value whose lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> Self::Elem) -> Self;
    /// Lane `i` (`i < LANES`).
    fn lane(self, i: usize) -> Self::Elem;
    /// A mask whose lane `i` is `f(i)`.
    fn mask_from_fn(f: impl FnMut(usize) -> bool) -> Self::Mask;
    /// Lane `i` of a mask.
    fn mask_lane(mask: Self::Mask, i: usize) -> bool;
}

macro_rules! impl_lanes_for_float {
    ($t:ty) => {
        impl Lanes for $t {
            type Elem = $t;
            const LANES: usize = 1;
            #[inline(always)]
            fn from_fn(mut f: impl FnMut(usize) -> $t) -> Self {
                f(0)
            }
            #[inline(always)]
            fn lane(self, _i: usize) -> $t {
                self
            }
            #[inline(always)]
            fn mask_from_fn(mut f: impl FnMut(usize) -> bool) -> bool {
                f(0)
            }
            #[inline(always)]
            fn mask_lane(mask: bool, _i: usize) -> bool {
                mask
            }
        }
    };
}

impl_lanes_for_float!(f32);
impl_lanes_for_float!(f64);

/// The comparison mask of a SIMD [`Real`]: the vector `wide`'s comparisons return, every lane
/// all ones (true) or all zeros (false). A newtype because an all-ones lane is a NaN, so the
/// vector's own float `PartialEq` would call a mask unequal to itself; this one compares the
/// lane flags.
#[derive(Debug, Clone, Copy)]
pub struct LaneMask<V>(V);

/// Lane-wise hyperbolic tangent for SIMD lanes, branch-free (`wide` has none).
///
/// |x| < 0.625: `x + x z P(z)/Q(z)`, z = x², with the rational (f64) or polynomial (f32)
/// minimax coefficients of Cephes `tanh`/`tanhf` (S. L. Moshier), so small arguments keep their
/// relative accuracy (no cancellation in 1 − 2/(e^{2x} + 1)); `small_fraction(z)` returns
/// (z P(z), Q(z)). Otherwise `sign(x) (1 − 2/(e^{2|x|} + 1))` with |x| clamped to 20, where tanh
/// rounds to ±1 in both precisions, so `exp` never overflows. Both branches share one division
/// (numerator and denominator are selected first). Largest relative error against the platform
/// `tanh` over [−30, 30] and down to |x| = 1e-300: 4.0e-16 in f64 and 2.2e-7 in f32 (about
/// 2 ulp, both just above the 0.625 switch; test `lanes::simd_tanh_matches_std`).
#[inline(always)]
fn lane_tanh<V: Real>(x: V, small_fraction: impl Fn(V) -> (V, V)) -> V {
    let one = V::one();
    let two = V::from_f64(2.0);
    let a = x.abs();
    let small = a.lt(V::from_f64(0.625));
    let (p, q) = small_fraction(x * x);
    let e = (two * a.min(V::from_f64(20.0))).exp();
    // One division for both branches: x z P / Q near 0, 2 / (e + 1) elsewhere.
    let ratio = V::select(small, x * p, two) / V::select(small, q, e + one);
    let large = one - ratio;
    V::select(small, x + ratio, V::select(x.lt(V::zero()), -large, large))
}

macro_rules! impl_real_for_simd {
    ($v:ty, $elem:ty, $lanes:expr, $small:expr) => {
        impl PartialEq for LaneMask<$v> {
            fn eq(&self, other: &Self) -> bool {
                self.0.move_mask() == other.0.move_mask()
            }
        }

        impl Mask for LaneMask<$v> {
            #[inline(always)]
            fn and(self, other: Self) -> Self {
                LaneMask(self.0 & other.0)
            }
            #[inline(always)]
            fn or(self, other: Self) -> Self {
                LaneMask(self.0 | other.0)
            }
            #[inline(always)]
            fn not(self) -> Self {
                LaneMask(!self.0)
            }
            #[inline(always)]
            fn any(self) -> bool {
                self.0.any()
            }
        }

        impl Real for $v {
            type Mask = LaneMask<$v>;
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                // Through the scalar conversion, so every lane holds exactly the constant the
                // scalar model of the same precision uses.
                <$v>::splat(<$elem as Real>::from_f64(x))
            }
            // `wide` fuses where the target has FMA (x86-64-v3, aarch64) and otherwise multiplies
            // and adds: such a build's lanes round differently from its scalar path, as they
            // already do through their polynomial transcendentals.
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$v>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn flip_sign(self) -> Self {
                self ^ <$v>::splat(-0.0)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$v>::sqrt(self)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                <$v>::sin_cos(self)
            }
            #[inline(always)]
            fn atan2(self, x: Self) -> Self {
                <$v>::atan2(self, x)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$v>::exp(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                lane_tanh(self, $small)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$v>::abs(self)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$v>::floor(self)
            }
            // `wide`'s min/max pick the other operand when one is NaN, as `f64::min`/`max` do.
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$v>::min(self, other)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$v>::max(self, other)
            }
            // Ordered comparisons: a NaN lane compares false, as the scalar operators do.
            #[inline(always)]
            fn gt(self, other: Self) -> Self::Mask {
                LaneMask(self.cmp_gt(other))
            }
            #[inline(always)]
            fn lt(self, other: Self) -> Self::Mask {
                LaneMask(self.cmp_lt(other))
            }
            #[inline(always)]
            fn ge(self, other: Self) -> Self::Mask {
                LaneMask(self.cmp_ge(other))
            }
            #[inline(always)]
            fn le(self, other: Self) -> Self::Mask {
                LaneMask(self.cmp_le(other))
            }
            #[inline(always)]
            fn select(mask: Self::Mask, a: Self, b: Self) -> Self {
                mask.0.blend(a, b)
            }
        }

        impl Lanes for $v {
            type Elem = $elem;
            const LANES: usize = $lanes;
            #[inline(always)]
            fn from_fn(f: impl FnMut(usize) -> $elem) -> Self {
                <$v>::new(std::array::from_fn(f))
            }
            #[inline(always)]
            fn lane(self, i: usize) -> $elem {
                self.to_array()[i]
            }
            #[inline(always)]
            fn mask_from_fn(mut f: impl FnMut(usize) -> bool) -> Self::Mask {
                let on = <$elem>::from_bits(!0);
                LaneMask(<$v>::new(std::array::from_fn(
                    |i| if f(i) { on } else { 0.0 },
                )))
            }
            #[inline(always)]
            fn mask_lane(mask: Self::Mask, i: usize) -> bool {
                (mask.0.move_mask() >> i) & 1 == 1
            }
        }
    };
}

/// Cephes `tanh` (double) for |x| < 0.625: tanh x = x + x z P(z)/Q(z), z = x²; returns
/// (z P(z), Q(z)).
#[inline(always)]
fn tanh_fraction_f64(z: f64x4) -> (f64x4, f64x4) {
    let c = |x: f64| f64x4::splat(x);
    let p = c(-9.643_991_794_250_522e-1)
        .mul_add(z, c(-9.928_772_310_019_186e1))
        .mul_add(z, c(-1.614_687_684_417_084_5e3))
        * z;
    let q = (z + c(1.128_116_784_916_329_3e2))
        .mul_add(z, c(2.235_488_390_601_004_6e3))
        .mul_add(z, c(4.844_063_053_251_255e3));
    (p, q)
}

/// Cephes `tanhf` for |x| < 0.625: tanh x = x + x z P(z), z = x²; returns (z P(z), 1).
#[inline(always)]
fn tanh_fraction_f32(z: f32x8) -> (f32x8, f32x8) {
    let c = |x: f32| f32x8::splat(x);
    let p = c(-5.704_988_7e-3)
        .mul_add(z, c(2.063_909e-2))
        .mul_add(z, c(-5.373_971_6e-2))
        .mul_add(z, c(1.333_144_2e-1))
        .mul_add(z, c(-3.333_328e-1))
        * z;
    (p, c(1.0))
}

impl_real_for_simd!(f64x4, f64, 4, tanh_fraction_f64);
impl_real_for_simd!(f32x8, f32, 8, tanh_fraction_f32);

/// `N` SIMD vectors used as one [`Real`] of `N × V::LANES` lanes: every operation is applied to
/// each vector in turn. The model is one long chain of dependent operations (four RK4 stages,
/// each a chain of forces, path errors and sliding surfaces), so one vector keeps the core's
/// floating-point pipes mostly waiting on latency; `N` independent chains interleaved in one
/// instruction stream let the out-of-order core overlap them. Lanes stay independent: lane `i`
/// lives in vector `i / V::LANES`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interleave<V, const N: usize>(pub [V; N]);

/// The mask of an [`Interleave`]: one mask per vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterleaveMask<M, const N: usize>([M; N]);

impl<M: Mask, const N: usize> Mask for InterleaveMask<M, N> {
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        InterleaveMask(std::array::from_fn(|i| self.0[i].and(o.0[i])))
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        InterleaveMask(std::array::from_fn(|i| self.0[i].or(o.0[i])))
    }
    #[inline(always)]
    fn not(self) -> Self {
        InterleaveMask(self.0.map(Mask::not))
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().any(|m| m.any())
    }
}

macro_rules! interleave_binop {
    ($tr:ident, $f:ident, $assign_tr:ident, $assign_f:ident, $op:tt) => {
        impl<V: Real, const N: usize> $tr for Interleave<V, N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Interleave(std::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
        impl<V: Real, const N: usize> $assign_tr for Interleave<V, N> {
            #[inline(always)]
            fn $assign_f(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    };
}

interleave_binop!(Add, add, AddAssign, add_assign, +);
interleave_binop!(Sub, sub, SubAssign, sub_assign, -);
interleave_binop!(Mul, mul, MulAssign, mul_assign, *);

impl<V: Real, const N: usize> Div for Interleave<V, N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Interleave(std::array::from_fn(|i| self.0[i] / o.0[i]))
    }
}

impl<V: Real, const N: usize> Neg for Interleave<V, N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.flip_sign()
    }
}

impl<V: Real, const N: usize> Real for Interleave<V, N> {
    type Mask = InterleaveMask<V::Mask, N>;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        Interleave([V::from_f64(x); N])
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Interleave(std::array::from_fn(|i| self.0[i].mul_add(a.0[i], b.0[i])))
    }
    #[inline(always)]
    fn flip_sign(self) -> Self {
        Interleave(self.0.map(V::flip_sign))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Interleave(self.0.map(V::sqrt))
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let sc = self.0.map(V::sin_cos);
        (
            Interleave(std::array::from_fn(|i| sc[i].0)),
            Interleave(std::array::from_fn(|i| sc[i].1)),
        )
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        Interleave(std::array::from_fn(|i| self.0[i].atan2(x.0[i])))
    }
    #[inline(always)]
    fn exp(self) -> Self {
        Interleave(self.0.map(V::exp))
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        Interleave(self.0.map(V::tanh))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Interleave(self.0.map(V::abs))
    }
    #[inline(always)]
    fn floor(self) -> Self {
        Interleave(self.0.map(V::floor))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Interleave(std::array::from_fn(|i| self.0[i].min(o.0[i])))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Interleave(std::array::from_fn(|i| self.0[i].max(o.0[i])))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        InterleaveMask(std::array::from_fn(|i| self.0[i].gt(o.0[i])))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self::Mask {
        InterleaveMask(std::array::from_fn(|i| self.0[i].lt(o.0[i])))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Self::Mask {
        InterleaveMask(std::array::from_fn(|i| self.0[i].ge(o.0[i])))
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self::Mask {
        InterleaveMask(std::array::from_fn(|i| self.0[i].le(o.0[i])))
    }
    #[inline(always)]
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self {
        Interleave(std::array::from_fn(|i| {
            V::select(mask.0[i], a.0[i], b.0[i])
        }))
    }
}

impl<V: Lanes, const N: usize> Lanes for Interleave<V, N> {
    type Elem = V::Elem;
    const LANES: usize = N * V::LANES;
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> V::Elem) -> Self {
        Interleave(std::array::from_fn(|j| V::from_fn(|i| f(j * V::LANES + i))))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> V::Elem {
        self.0[i / V::LANES].lane(i % V::LANES)
    }
    #[inline(always)]
    fn mask_from_fn(mut f: impl FnMut(usize) -> bool) -> Self::Mask {
        InterleaveMask(std::array::from_fn(|j| {
            V::mask_from_fn(|i| f(j * V::LANES + i))
        }))
    }
    #[inline(always)]
    fn mask_lane(mask: Self::Mask, i: usize) -> bool {
        V::mask_lane(mask.0[i / V::LANES], i % V::LANES)
    }
}

/// Wraps an angle to (−π, π] (docs/model.md §1: differences of angles are wrapped).
#[inline(always)]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let two_pi = T::from_f64(std::f64::consts::TAU);
    let pi = T::from_f64(std::f64::consts::PI);
    // a − 2π·⌈(a − π)/2π⌉, written with floor: ⌈z⌉ = −⌊−z⌋.
    two_pi.mul_add(((pi - a) / two_pi).floor(), a)
}

/// `init + Σ aᵢ bᵢ`, one fused multiply-add per term, added in the order written (the WGSL
/// twins nest `fma` the same way).
#[inline(always)]
pub fn sum_of_products<T: Real, const N: usize>(init: T, terms: [(T, T); N]) -> T {
    terms
        .into_iter()
        .fold(init, |acc, (a, b)| a.mul_add(b, acc))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Inputs where a fused and an unfused multiply-add differ — (1 + 2⁻ᵐ)² − (1 + 2¹⁻ᵐ) is
    /// 2⁻²ᵐ exactly and 0 when a·b is rounded first, m = 27 in f64 and 12 in f32 — then an
    /// ordinary case, a signed zero and an overflow.
    fn awkward<T: Scalar>(m: i32) -> [(T, T, T); 4] {
        let f = T::from_f64;
        let a = f(1.0 + 2f64.powi(-m));
        [
            (a, a, f(-(1.0 + 2f64.powi(1 - m)))),
            (f(0.1), f(10.0), f(-1.0)),
            (f(0.0), f(3.0), f(-0.0)),
            (f(1e30), f(1e30), f(-1.0)),
        ]
    }

    /// A lane's multiply-add and negation give the scalar path's bits: fused on a target with
    /// FMA (the default x86-64-v3 build), and a sign flip that keeps −0.
    #[test]
    fn lanes_fuse_and_negate_as_the_scalars_do() {
        let fma = cfg!(target_feature = "fma");
        for (a, b, c) in awkward::<f64>(27) {
            let v = |x: f64| Interleave([f64x4::splat(x); 2]);
            if fma {
                let lane = Real::mul_add(v(a), v(b), v(c)).lane(5);
                assert_eq!(lane.to_bits(), a.mul_add(b, c).to_bits(), "{a} {b} {c}");
            }
            assert_eq!((-v(a)).lane(3).to_bits(), (-a).to_bits(), "-{a}");
        }
        for (a, b, c) in awkward::<f32>(12) {
            let v = |x: f32| Interleave([f32x8::splat(x); 2]);
            if fma {
                let lane = Real::mul_add(v(a), v(b), v(c)).lane(11);
                assert_eq!(lane.to_bits(), a.mul_add(b, c).to_bits(), "{a} {b} {c}");
            }
            assert_eq!((-v(a)).lane(9).to_bits(), (-a).to_bits(), "-{a}");
        }
        let (a, b, c) = awkward::<f64>(27)[0];
        assert!(
            a.mul_add(b, c) > 0.0 && a * b + c == 0.0,
            "the first case tells fused from unfused"
        );
        let (a, b, c) = awkward::<f32>(12)[0];
        assert!(
            a.mul_add(b, c) > 0.0 && a * b + c == 0.0,
            "the first case tells fused from unfused"
        );
    }

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        use std::f64::consts::PI;
        for &(a, want) in &[
            (0.0, 0.0),
            (PI, PI),
            (-PI, PI),
            (3.0 * PI, PI),
            (1.5 * PI, -0.5 * PI),
            (-1.5 * PI, 0.5 * PI),
            (10.0, 10.0 - 4.0 * PI),
        ] {
            let got = wrap_angle(a);
            assert!((got - want).abs() < 1e-12, "wrap({a}) = {got}, want {want}");
            assert!(got > -PI && got <= PI + 1e-15);
        }
    }
}

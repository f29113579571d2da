//! The floating-point abstraction the physics is written against.
//!
//! The model, path, disturbance, controller and cost code is generic over [`Real`] so the same
//! source runs as the `f64` reference, as `f32` (the precision the GPU shader uses, so a GPU
//! result can be told apart from a precision effect), and later as SIMD lanes. The physics is
//! written branch-free: every choice between two formulas (a coefficient picked by the sign of a
//! drift angle, a clamp, a steering-gear stop) is a [`Real::select`] on a comparison mask, as the
//! WGSL twin writes it with `select`.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A comparison result: one flag per lane (a plain `bool` for scalars).
pub trait Mask: Copy + std::fmt::Debug + PartialEq + Send + Sync + 'static {
    /// Lane-wise logical and.
    fn and(self, other: Self) -> Self;
    /// Lane-wise logical or.
    fn or(self, other: Self) -> Self;
    /// Lane-wise logical not.
    fn not(self) -> Self;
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

/// Wraps an angle to (−π, π] (SPEC §1: differences of angles are wrapped).
#[inline(always)]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let two_pi = T::from_f64(std::f64::consts::TAU);
    let pi = T::from_f64(std::f64::consts::PI);
    // a − 2π·⌈(a − π)/2π⌉, written with floor: ⌈z⌉ = −⌊−z⌋.
    a + two_pi * ((pi - a) / two_pi).floor()
}

#[cfg(test)]
mod tests {
    use super::*;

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

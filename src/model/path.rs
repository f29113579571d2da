//! Reference paths and the tracking errors of docs/model.md §3 (paper eq. 2).
//!
//! A path is a sequence of legs (one for a circle or a line). For a ship position p the active
//! leg gives the closest point O, the tangent direction φ_r (as the unit vector
//! t̂ = (cos φ_r, sin φ_r), north and east components) and the signed curvature κ (κ > 0 when the
//! path turns to starboard). Errors:
//!
//! - cross-track error y_e = (p − O) · n̂ with n̂ the starboard normal of t̂ (positive when the
//!   ship is to starboard of the path);
//! - heading error φ_e = wrap(ψ − φ_r), formed as atan2(t̂ × ĥ, t̂ · ĥ) with ĥ = (cos ψ, sin ψ),
//!   so it is wrapped to (−π, π] by construction.
//!
//! A polyline switches to its next leg, between integration steps only, when the along-track
//! distance passes the end of the active leg, or a chosen distance before it (`switch_ahead_m`,
//! so the ship starts its turn before the waypoint, as a wheel-over point does); past the last
//! waypoint the last leg extends as a straight line.

use serde::{Deserialize, Serialize};

use crate::numerics::error::{Error, Result};
use crate::numerics::real::{sum_of_products, Real};

/// Most legs a polyline may have (the GPU keeps them in a fixed-size table).
pub const MAX_LEGS: usize = 64;

/// Direction of travel around a circle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurnDirection {
    /// Clockwise seen from above with north up: starboard turns (κ > 0).
    Clockwise,
    /// Counter-clockwise: port turns (κ < 0).
    Counterclockwise,
}

/// A path as users write it (positions in metres, north then east). Read through
/// `PathTable`, so an error names the field inside `[path]` rather than the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    tag = "kind",
    rename_all = "lowercase",
    deny_unknown_fields,
    try_from = "PathTable"
)]
pub enum PathSpec {
    /// A full circle.
    Circle {
        /// Centre (north, east) [m].
        center_m: [f64; 2],
        /// Radius [m].
        radius_m: f64,
        /// Direction of travel.
        direction: TurnDirection,
    },
    /// An infinite straight line through a point.
    Line {
        /// A point on the line (north, east) [m].
        point_m: [f64; 2],
        /// Direction of travel, clockwise from north [deg].
        heading_deg: f64,
    },
    /// Straight legs through waypoints (north, east) [m].
    Polyline {
        /// At least two waypoints; consecutive waypoints must differ.
        waypoints_m: Vec<[f64; 2]>,
        /// How far before each waypoint, along the track, the next leg takes over [m]: 0 (the
        /// default) switches at the waypoint; a ship that needs room to turn starts its turn
        /// earlier with more. Left out of a written file when 0, so files written before it
        /// existed read and write back the same.
        #[serde(default, skip_serializing_if = "is_zero")]
        switch_ahead_m: f64,
    },
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The `[path]` table as written: every field of every kind optional, so what is missing, of
/// another kind or misspelt is reported by its own name. A tagged enum read directly reports
/// any of these at the table.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PathTable {
    kind: Option<String>,
    #[serde(default, deserialize_with = "crate::numerics::exact::optional_array")]
    center_m: Option<[f64; 2]>,
    radius_m: Option<f64>,
    direction: Option<String>,
    #[serde(default, deserialize_with = "crate::numerics::exact::optional_array")]
    point_m: Option<[f64; 2]>,
    heading_deg: Option<f64>,
    #[serde(default, deserialize_with = "crate::numerics::exact::optional_rows")]
    waypoints_m: Option<Vec<[f64; 2]>>,
    switch_ahead_m: Option<f64>,
}

impl TryFrom<PathTable> for PathSpec {
    type Error = String;

    fn try_from(t: PathTable) -> std::result::Result<Self, String> {
        const KINDS: &str = "circle, line or polyline";
        let kind = t
            .kind
            .ok_or_else(|| format!("path.kind is missing: {KINDS}"))?;
        let needs = match kind.as_str() {
            "circle" => "center_m, radius_m and direction",
            "line" => "point_m and heading_deg",
            "polyline" => "waypoints_m",
            _ => return Err(format!("path.kind = {kind:?} is not a path: {KINDS}")),
        };
        let present = [
            ("center_m", t.center_m.is_some()),
            ("radius_m", t.radius_m.is_some()),
            ("direction", t.direction.is_some()),
            ("point_m", t.point_m.is_some()),
            ("heading_deg", t.heading_deg.is_some()),
            ("waypoints_m", t.waypoints_m.is_some()),
        ];
        if t.switch_ahead_m.is_some() && kind != "polyline" {
            return Err(format!(
                "path.switch_ahead_m is not a field of a {kind} path (only a polyline switches \
                 legs)"
            ));
        }
        for (field, given) in present {
            let belongs = needs.split([',', ' ']).any(|w| w == field);
            if given && !belongs {
                return Err(format!(
                    "path.{field} is not a field of a {kind} path (kind = {kind:?} takes {needs})"
                ));
            }
            if !given && belongs {
                return Err(format!(
                    "path.{field} is missing: a {kind} path needs {needs}"
                ));
            }
        }
        Ok(match kind.as_str() {
            "circle" => PathSpec::Circle {
                center_m: t.center_m.unwrap_or_default(),
                radius_m: t.radius_m.unwrap_or_default(),
                direction: match t.direction.as_deref() {
                    Some("clockwise") => TurnDirection::Clockwise,
                    Some("counterclockwise") => TurnDirection::Counterclockwise,
                    other => {
                        return Err(format!(
                            "path.direction = {:?} is not a direction: clockwise or \
                             counterclockwise",
                            other.unwrap_or_default()
                        ))
                    }
                },
            },
            "line" => PathSpec::Line {
                point_m: t.point_m.unwrap_or_default(),
                heading_deg: t.heading_deg.unwrap_or_default(),
            },
            _ => PathSpec::Polyline {
                waypoints_m: t.waypoints_m.unwrap_or_default(),
                switch_ahead_m: t.switch_ahead_m.unwrap_or_default(),
            },
        })
    }
}

impl PathSpec {
    /// The paper's circle: centre (2000, 2000) m, radius 2000 m, clockwise.
    pub fn paper_circle() -> Self {
        PathSpec::Circle {
            center_m: [2000.0, 2000.0],
            radius_m: 2000.0,
            direction: TurnDirection::Clockwise,
        }
    }

    /// Checks ranges and builds the legs.
    pub fn legs<T: Real>(&self) -> Result<Vec<Leg<T>>> {
        let f = T::from_f64;
        let finite2 = |field: &str, p: [f64; 2]| -> Result<()> {
            if p.iter().all(|v| v.is_finite() && v.abs() <= 1e7) {
                Ok(())
            } else {
                Err(Error::field(
                    field,
                    format!("{p:?}"),
                    "finite coordinates within ±1e7 m",
                ))
            }
        };
        match self {
            PathSpec::Circle {
                center_m,
                radius_m,
                direction,
            } => {
                finite2("path.center_m", *center_m)?;
                if !(radius_m.is_finite() && (10.0..=1e6).contains(radius_m)) {
                    return Err(Error::field("path.radius_m", radius_m, "[10, 1e6] m"));
                }
                let sign = match direction {
                    TurnDirection::Clockwise => 1.0,
                    TurnDirection::Counterclockwise => -1.0,
                };
                Ok(vec![Leg::Arc {
                    center: [f(center_m[0]), f(center_m[1])],
                    radius: f(*radius_m),
                    turn_sign: f(sign),
                    curvature: f(sign / radius_m),
                }])
            }
            PathSpec::Line {
                point_m,
                heading_deg,
            } => {
                finite2("path.point_m", *point_m)?;
                if !(heading_deg.is_finite() && heading_deg.abs() <= 360.0) {
                    return Err(Error::field(
                        "path.heading_deg",
                        heading_deg,
                        "[-360, 360] deg",
                    ));
                }
                let (s, c) = heading_deg.to_radians().sin_cos();
                Ok(vec![Leg::Line {
                    origin: [f(point_m[0]), f(point_m[1])],
                    tangent: [f(c), f(s)],
                    length: f(f64::INFINITY.min(1e30)),
                }])
            }
            PathSpec::Polyline {
                waypoints_m,
                switch_ahead_m,
            } => {
                if waypoints_m.len() < 2 || waypoints_m.len() > MAX_LEGS + 1 {
                    return Err(Error::field(
                        "path.waypoints_m",
                        format!("{} waypoints", waypoints_m.len()),
                        format!("2 to {} waypoints", MAX_LEGS + 1),
                    ));
                }
                let mut legs = Vec::with_capacity(waypoints_m.len() - 1);
                // The shortest leg that switches, and the index of its first waypoint.
                let (mut shortest_switching, mut shortest_leg) = (f64::INFINITY, 0);
                for (i, pair) in waypoints_m.windows(2).enumerate() {
                    finite2(&format!("path.waypoints_m[{i}]"), pair[0])?;
                    finite2(&format!("path.waypoints_m[{}]", i + 1), pair[1])?;
                    let d = [pair[1][0] - pair[0][0], pair[1][1] - pair[0][1]];
                    let length = d[0].hypot(d[1]);
                    if length < 1.0 {
                        return Err(Error::field(
                            format!("path.waypoints_m[{}]", i + 1),
                            format!("{:?}", pair[1]),
                            "at least 1 m from the previous waypoint",
                        ));
                    }
                    let is_last = i + 2 == waypoints_m.len();
                    if !is_last && length < shortest_switching {
                        (shortest_switching, shortest_leg) = (length, i);
                    }
                    legs.push(Leg::Line {
                        origin: [f(pair[0][0]), f(pair[0][1])],
                        tangent: [f(d[0] / length), f(d[1] / length)],
                        length: f(if is_last {
                            1e30
                        } else {
                            length - switch_ahead_m
                        }),
                    });
                }
                // Shorter than every leg that switches, so each switching point lies past its
                // leg's start and no leg is passed over as soon as it is entered.
                // A single leg has no switching leg (the shortest is infinite): only 0 then.
                let limit = if shortest_switching.is_finite() {
                    shortest_switching
                } else {
                    0.0
                };
                if !(*switch_ahead_m == 0.0 || (0.0..limit).contains(switch_ahead_m)) {
                    let allowed = if shortest_switching.is_finite() {
                        format!(
                            "[0, {shortest_switching}) m: less than the shortest leg before the \
                             last (path.waypoints_m[{shortest_leg}] to [{}])",
                            shortest_leg + 1
                        )
                    } else {
                        "0 m: a single leg never switches".to_string()
                    };
                    return Err(Error::field("path.switch_ahead_m", switch_ahead_m, allowed));
                }
                Ok(legs)
            }
        }
    }
}

/// One leg of a path, in the working precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Leg<T> {
    /// A straight leg from `origin` along `tangent`.
    Line {
        /// Start point (north, east) [m].
        origin: [T; 2],
        /// Unit direction of travel (cos φ_r, sin φ_r).
        tangent: [T; 2],
        /// Length [m] after which a polyline switches to its next leg (1e30 for the last).
        length: T,
    },
    /// A circular arc around `center`.
    Arc {
        /// Centre (north, east) [m].
        center: [T; 2],
        /// Radius R [m].
        radius: T,
        /// +1 clockwise (starboard turns), −1 counter-clockwise.
        turn_sign: T,
        /// Signed curvature κ = turn_sign / R [1/m].
        curvature: T,
    },
}

impl<T: Real> Leg<T> {
    /// The leg in another precision (each number by [`Real::from_f64`]).
    pub fn cast<U: Real>(&self) -> Leg<U>
    where
        T: Into<f64>,
    {
        let f = |x: T| U::from_f64(x.into());
        match *self {
            Leg::Line {
                origin,
                tangent,
                length,
            } => Leg::Line {
                origin: origin.map(f),
                tangent: tangent.map(f),
                length: f(length),
            },
            Leg::Arc {
                center,
                radius,
                turn_sign,
                curvature,
            } => Leg::Arc {
                center: center.map(f),
                radius: f(radius),
                turn_sign: f(turn_sign),
                curvature: f(curvature),
            },
        }
    }
}

/// Tracking errors and path geometry at one ship position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathErrors<T> {
    /// Cross-track error y_e [m], positive to starboard of the path.
    pub y_e: T,
    /// Heading error φ_e = wrap(ψ − φ_r) [rad].
    pub phi_e: T,
    /// sin φ_e.
    pub sin_phi_e: T,
    /// cos φ_e.
    pub cos_phi_e: T,
    /// Path tangent (cos φ_r, sin φ_r).
    pub tangent: [T; 2],
    /// Signed curvature κ [1/m].
    pub curvature: T,
    /// Along-track distance from the start of a straight leg [m] (0 on an arc).
    pub along: T,
}

/// Smallest distance from a circle's centre used in the projection [m]; runs stop long before
/// (1 − κ y_e < 0.05 is a runaway).
pub const MIN_RADIUS: f64 = 1e-3;

/// Projects the ship position (x, y) with heading (cos ψ, sin ψ) on `leg`.
#[inline(always)]
pub fn path_errors<T: Real>(leg: &Leg<T>, x: T, y: T, cos_psi: T, sin_psi: T) -> PathErrors<T> {
    let (y_e, tangent, curvature, along) = match *leg {
        Leg::Line {
            origin,
            tangent,
            length: _,
        } => {
            let (dx, dy) = (x - origin[0], y - origin[1]);
            // Starboard normal of t̂ = (t_n, t_e) is (−t_e, t_n).
            let y_e = dy.mul_add(tangent[0], -(dx * tangent[1]));
            let along = dx.mul_add(tangent[0], dy * tangent[1]);
            (y_e, tangent, T::zero(), along)
        }
        Leg::Arc {
            center,
            radius,
            turn_sign,
            curvature,
        } => {
            let (dx, dy) = (x - center[0], y - center[1]);
            let rho = dx.mul_add(dx, dy * dy).sqrt().max(T::from_f64(MIN_RADIUS));
            let inv_rho = T::one() / rho;
            let (nx, ny) = (dx * inv_rho, dy * inv_rho);
            // Clockwise travel: the bearing from the centre increases, t̂ = (−n_e, n_n).
            let tangent = [-turn_sign * ny, turn_sign * nx];
            (turn_sign * (radius - rho), tangent, curvature, T::zero())
        }
    };
    let sin_phi_e = tangent[0].mul_add(sin_psi, -(tangent[1] * cos_psi));
    let cos_phi_e = tangent[0].mul_add(cos_psi, tangent[1] * sin_psi);
    PathErrors {
        y_e,
        phi_e: sin_phi_e.atan2(cos_phi_e),
        sin_phi_e,
        cos_phi_e,
        tangent,
        curvature,
        along,
    }
}

/// The leg to use after a step ended with along-track distance `along` on leg `active`.
#[inline]
pub fn next_leg<T: Real + PartialOrd>(legs: &[Leg<T>], active: usize, along: T) -> usize {
    match legs[active] {
        Leg::Line { length, .. } if active + 1 < legs.len() && along > length => active + 1,
        _ => active,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors_at(spec: &PathSpec, x: f64, y: f64, psi_deg: f64) -> PathErrors<f64> {
        let legs = spec.legs::<f64>().unwrap();
        let (s, c) = psi_deg.to_radians().sin_cos();
        path_errors(&legs[0], x, y, c, s)
    }

    /// The paper start: (0, 0) heading north, 828 m outside a clockwise circle, i.e. to port.
    #[test]
    fn paper_start_is_to_port_and_heading_45_deg_right_of_the_tangent() {
        let e = errors_at(&PathSpec::paper_circle(), 0.0, 0.0, 0.0);
        assert!(
            (e.y_e - (2000.0 - 2000.0 * 2f64.sqrt())).abs() < 1e-9,
            "{}",
            e.y_e
        );
        assert!(
            (e.phi_e.to_degrees() - 45.0).abs() < 1e-9,
            "{}",
            e.phi_e.to_degrees()
        );
        assert!((e.curvature - 1.0 / 2000.0).abs() < 1e-15);
    }

    /// A ship east of a northbound line is to starboard: y_e > 0.
    #[test]
    fn line_cross_track_sign() {
        let spec = PathSpec::Line {
            point_m: [0.0, 0.0],
            heading_deg: 0.0,
        };
        let e = errors_at(&spec, 100.0, 25.0, 10.0);
        assert!((e.y_e - 25.0).abs() < 1e-12);
        assert!((e.along - 100.0).abs() < 1e-12);
        assert!((e.phi_e.to_degrees() - 10.0).abs() < 1e-12);
    }

    #[test]
    fn heading_error_is_wrapped() {
        let spec = PathSpec::Line {
            point_m: [0.0, 0.0],
            heading_deg: 170.0,
        };
        let e = errors_at(&spec, 0.0, 0.0, -170.0);
        assert!((e.phi_e.to_degrees() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn polyline_switches_after_the_leg_end_only() {
        let spec = PathSpec::Polyline {
            waypoints_m: vec![[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]],
            switch_ahead_m: 0.0,
        };
        let legs = spec.legs::<f64>().unwrap();
        assert_eq!(next_leg(&legs, 0, 999.0), 0);
        assert_eq!(next_leg(&legs, 0, 1000.5), 1);
        assert_eq!(next_leg(&legs, 1, 1e9), 1, "the last leg extends");
    }

    #[test]
    fn polyline_switches_ahead_of_the_waypoint_when_asked() {
        let with_ahead = |switch_ahead_m: f64| PathSpec::Polyline {
            waypoints_m: vec![[0.0, 0.0], [1000.0, 0.0], [1000.0, 400.0], [0.0, 400.0]],
            switch_ahead_m,
        };
        let legs = with_ahead(300.0).legs::<f64>().unwrap();
        assert_eq!(next_leg(&legs, 0, 699.0), 0);
        assert_eq!(next_leg(&legs, 0, 700.5), 1);
        assert_eq!(next_leg(&legs, 1, 99.0), 1);
        assert_eq!(next_leg(&legs, 1, 100.5), 2);
        assert_eq!(next_leg(&legs, 2, 1e9), 2, "the last leg extends");
        // The errors are still measured from the leg's own line.
        let e = path_errors(&legs[0], 800.0, 10.0, 1.0, 0.0);
        assert!((e.y_e - 10.0).abs() < 1e-12 && (e.along - 800.0).abs() < 1e-12);

        for bad in [-1.0, 400.0, 1e9, f64::NAN, f64::INFINITY] {
            let err = with_ahead(bad).legs::<f64>().unwrap_err().to_string();
            assert!(
                err.contains("path.switch_ahead_m")
                    && err.contains("[0, 400) m")
                    && err.contains("(path.waypoints_m[1] to [2])"),
                "{bad}: {err}"
            );
        }
        let one_leg = PathSpec::Polyline {
            waypoints_m: vec![[0.0, 0.0], [1000.0, 0.0]],
            switch_ahead_m: 10.0,
        };
        let err = one_leg.legs::<f64>().unwrap_err().to_string();
        assert!(err.contains("a single leg never switches"), "{err}");
    }
}

/// Time derivatives of the tracking errors (docs/model.md §3), exact for the projection point, from the
/// velocities through the water (u, v, r), their accelerations and the current over ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorRates<T> {
    /// ẏ_e [m/s].
    pub y_e_dot: T,
    /// ṡ, speed of the projection point along the path [m/s].
    pub s_dot: T,
    /// φ̇_r = κ ṡ [rad/s].
    pub phi_r_dot: T,
    /// φ̇_e = r − φ̇_r [rad/s].
    pub phi_e_dot: T,
    /// ÿ_e [m/s²].
    pub y_e_ddot: T,
    /// φ̈_r = κ s̈ [rad/s²] (κ constant along a leg).
    pub phi_r_ddot: T,
}

/// The kinematic derivatives of y_e and φ_r along the active leg.
#[inline(always)]
pub fn error_rates<T: Real>(
    e: &PathErrors<T>,
    vel: [T; 3],
    acc: [T; 3],
    current: [T; 2],
) -> ErrorRates<T> {
    let [u, v, r] = vel;
    let [du, dv, _] = acc;
    let (s, c) = (e.sin_phi_e, e.cos_phi_e);
    let kappa = e.curvature;
    // Current along and across the path: V_c cos(β_c − φ_r), V_c sin(β_c − φ_r).
    let [t_n, t_e] = e.tangent;
    let cur_along = current[0].mul_add(t_n, current[1] * t_e);
    let cur_across = current[1].mul_add(t_n, -(current[0] * t_e));
    let inv_scale = T::one() / (-kappa).mul_add(e.y_e, T::one());

    // The ship's velocity through the water across and along the path.
    let across = u.mul_add(s, v * c);
    let along = u.mul_add(c, -(v * s));
    let y_e_dot = across + cur_across;
    let s_dot = (along + cur_along) * inv_scale;
    let phi_r_dot = kappa * s_dot;
    let phi_e_dot = r - phi_r_dot;
    let y_e_ddot = sum_of_products(
        -(cur_along * phi_r_dot),
        [(du, s), (dv, c), (along, phi_e_dot)],
    );
    let s_ddot = sum_of_products(
        du * c,
        [
            (-dv, s),
            (-across, phi_e_dot),
            (cur_across, phi_r_dot),
            (s_dot * kappa, y_e_dot),
        ],
    ) * inv_scale;
    ErrorRates {
        y_e_dot,
        s_dot,
        phi_r_dot,
        phi_e_dot,
        y_e_ddot,
        phi_r_ddot: kappa * s_ddot,
    }
}

//! Control allocation: the forces and the yaw moment the controllers ask for,
//! turned into thruster and tilt-servo outputs from the airframe's actuator
//! geometry alone (what PX4 knows of its airframe through the CA_* parameters:
//! rotor positions, axes and thrusts, servo ranges), never from the state.
//!
//! The main thrusters share one tilt servo, so together they make a thrust
//! vector in the body's x–z plane: a desired forward force F_x and upward
//! force F_up give the tilt angle atan2(F_up, F_x) and the magnitude
//! |(F_x, F_up)|. Reversible motors reach every direction with a tilt range
//! of at least ±90°: a direction beyond the range is made by the opposite
//! tilt and negative thrust. The servo is slow next to the motors (the
//! skyship's turns 20°/s), so the magnitude is the desired force projected on
//! the direction the servo has reached so far, tracked here at the servo's
//! rate limit, rather than the magnitude at the commanded tilt: a thrust
//! vector pointing the wrong way while the servo swings would push the ship
//! off its altitude.
//!
//! The yaw moment is shared between the lateral thrusters and differential
//! main thrust by the least-squares (pseudo-inverse) split over outputs
//! normalised to each actuator's full thrust, as PX4's control allocator
//! does (`ControlAllocationPseudoInverse`); the differential part's arm
//! shrinks with the cosine of the tilt, so in a hover with the thrust
//! turned upwards the tail thruster does it alone. What one side cannot give
//! (saturation) is passed to the other.
//!
//! Differential thrust tilted by τ also rolls the hull, tan τ times as much
//! as it yaws, and nothing resists roll but the pendulum of the gondola under
//! the envelope. PX4's allocator solves for every axis with the roll torque
//! asked at zero (`airship_att_control` asks none); here, where lateral
//! thrusters can yaw too, the differential's share is the least-squares one
//! over its yaw and roll moments with no roll asked, cos² τ of the yaw-only
//! share (without them, as on the Skyship, it is all the yaw there is). Before, a yaw demand beyond the tail
//! in a hover (τ ≈ 80°) went to the differential as ±14 N on the cloudship:
//! 5.7 N·m of roll per N·m of yaw, and a calm hold rocked at 20–30° RMS
//! (`tests/flight_modes.rs`, offboard square).

use nalgebra::{Rotation3, Unit, Vector3};

use crate::model::airframe::Airframe;

/// A thruster that tilts with the servo.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Main {
    channel: usize,
    /// From the CG, body axes.
    position: Vector3<f64>,
    /// Direction at zero tilt, unit.
    direction: Vector3<f64>,
    axis: Unit<Vector3<f64>>,
    max_thrust: f64,
    reversible: bool,
}

/// A fixed thruster used for yaw.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Lateral {
    channel: usize,
    /// Yaw moment per newton of thrust, m.
    arm: f64,
    max_thrust: f64,
    reversible: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Servo {
    channel: usize,
    max_rad: f64,
    rate_rad_s: f64,
}

/// What the controllers want, body axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Demand {
    /// Forward force, N.
    pub force_x: f64,
    /// Upward force (−z), N.
    pub force_up: f64,
    /// Moment about body z (nose right positive), N·m.
    pub yaw_moment: f64,
}

/// The outputs, and what they will give once the actuators get there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Per channel, in [−1, 1].
    pub controls: [f32; 16],
    /// Main thrust as a fraction of all main thrust, 0 to 1.
    pub thrust_fraction: f64,
    /// The yaw moment the outputs make, N·m (less than asked if saturated).
    pub yaw_moment: f64,
    /// Whether the upward or forward force was cut by the thrust limit.
    pub force_saturated: bool,
}

/// The airframe's actuators and the tracked servo angle.
#[derive(Debug, Clone, PartialEq)]
pub struct Allocator {
    mains: Vec<Main>,
    laterals: Vec<Lateral>,
    servo: Option<Servo>,
    /// Where the servo is believed to be, rad.
    tilt: f64,
    /// Tilt commanded last, rad; and whether the thrust was reversed.
    target: f64,
    reversed: bool,
}

/// Hysteresis on reversing the thrust when the wanted direction is just
/// beyond the tilt range, so the servo does not swing across the whole range
/// each time the direction wanders over the edge.
const REVERSE_HYSTERESIS_RAD: f64 = 0.17;

/// The most of the differential's arm a hard turn may ask the tilt for
/// (cos 45°): the thrust keeps at least half its vertical effect.
const YAW_TILT_COS_MAX: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// The share of the lateral thrusters' authority the yaw may use before the
/// tilt is turned for differential thrust: the rest is the margin for a gust.
const LATERAL_MARGIN: f64 = 0.5;

/// Below this fraction of full thrust the direction of the demand is noise;
/// the tilt stays where it is.
const DIRECTION_DEADBAND: f64 = 0.01;

impl Allocator {
    /// Thrusters on a tilt servo are the main group (the first servo's);
    /// fixed thrusters with a yaw arm are the laterals. Fixed thrusters
    /// along x with no servo at all count as mains at zero tilt.
    pub fn new(airframe: &Airframe) -> Self {
        let servo = airframe.tilt_servos.first().map(|s| Servo {
            channel: s.channel,
            max_rad: s.max_rad.abs(),
            rate_rad_s: s.rate_rad_s.abs(),
        });
        let mut mains = Vec::new();
        let mut laterals = Vec::new();
        for t in &airframe.thrusters {
            let on_servo = matches!(t.tilt, Some((0, _)));
            let along_x = t.direction.x.abs() > 0.7;
            if on_servo || (servo.is_none() && along_x) {
                let axis = t.tilt.map_or(Vector3::y(), |(_, a)| a);
                mains.push(Main {
                    channel: t.channel,
                    position: t.point.position,
                    direction: t.direction,
                    axis: Unit::new_normalize(axis),
                    max_thrust: t.max_thrust,
                    reversible: t.reversible,
                });
            } else if t.tilt.is_none() {
                let arm = t.point.position.cross(&t.direction).z;
                if arm.abs() > 1e-3 {
                    laterals.push(Lateral {
                        channel: t.channel,
                        arm,
                        max_thrust: t.max_thrust,
                        reversible: t.reversible,
                    });
                }
            }
        }
        Allocator {
            mains,
            laterals,
            servo,
            tilt: 0.0,
            target: 0.0,
            reversed: false,
        }
    }

    /// Sum of the main thrusters' full thrust, N.
    pub fn main_thrust(&self) -> f64 {
        self.mains.iter().map(|m| m.max_thrust).sum()
    }

    /// The largest yaw moment at a tilt, N·m: lateral thrusters plus full
    /// differential main thrust.
    pub fn yaw_authority(&self, tilt: f64) -> f64 {
        let lateral: f64 = self
            .laterals
            .iter()
            .map(|l| l.arm.abs() * l.max_thrust)
            .sum();
        let differential: f64 = self
            .mains
            .iter()
            .map(|m| yaw_arm(m, tilt).abs() * m.max_thrust)
            .sum();
        lateral + differential * self.differential_share(tilt)
    }

    /// The share of the yaw-only least-norm differential the mains give at
    /// a tilt. With lateral thrusters to yaw, it is the least squares over
    /// the yaw and roll moments with no roll asked: the antisymmetric pair
    /// makes yaw Σk·δ and roll Σρ·δ, so Σk²/(Σk² + Σρ²), cos² τ for mains
    /// beside the CG. Without them (the Skyship) differential thrust is the
    /// only yaw there is, and the whole of it is used: the heading is flown
    /// and the roll left to the pendulum, as before.
    fn differential_share(&self, tilt: f64) -> f64 {
        if self.laterals.is_empty() {
            return 1.0;
        }
        let yaws: f64 = self.mains.iter().map(|m| yaw_arm(m, tilt).powi(2)).sum();
        let rolls: f64 = self.mains.iter().map(|m| roll_arm(m, tilt).powi(2)).sum();
        if yaws + rolls > 0.0 {
            yaws / (yaws + rolls)
        } else {
            0.0
        }
    }

    /// The tilt the servo is believed to be at, rad.
    pub fn tilt(&self) -> f64 {
        self.tilt
    }

    /// Largest tilt the controllers may use: the servo's range, cut to
    /// `limit_rad` (AS_TILT_MAX).
    fn tilt_limit(&self, limit_rad: f64) -> f64 {
        self.servo
            .map_or(0.0, |s| s.max_rad.min(limit_rad.max(0.0)))
    }

    /// Outputs for `demand` after `dt` seconds; `thrust_max` (AS_THR_MAX)
    /// scales every main thruster's limit.
    pub fn allocate(
        &mut self,
        demand: &Demand,
        tilt_limit_rad: f64,
        thrust_max: f64,
        dt: f64,
    ) -> Allocation {
        let mut controls = [0.0f32; 16];
        let thrust_max = finite(thrust_max).clamp(0.0, 1.0);
        let limit = self.tilt_limit(finite(tilt_limit_rad));
        let reversible = self.mains.iter().all(|m| m.reversible);
        let total = self.main_thrust() * thrust_max.clamp(0.0, 1.0);
        let (fx, fup) = (finite(demand.force_x), finite(demand.force_up));
        let magnitude = fx.hypot(fup);

        // Tilt target and thrust sign.
        if magnitude > DIRECTION_DEADBAND * total.max(1e-9) && self.servo.is_some() {
            let angle = fup.atan2(fx);
            let beyond = angle.abs() - limit;
            let reverse =
                reversible && (beyond > REVERSE_HYSTERESIS_RAD || (self.reversed && beyond > 0.0));
            self.reversed = reverse;
            self.target = if reverse {
                angle - std::f64::consts::PI.copysign(angle)
            } else {
                angle.clamp(-limit, limit)
            };
        }
        // Yaw before the force's direction: when the lateral thrusters
        // cannot make the yaw moment, the tilt is turned towards the
        // horizontal until differential thrust can (its arm shrinks with
        // cos tilt). The force then loses its component across the thrust,
        // a few seconds of lost lift in a hard turn against the hull's
        // Munk moment, which the tail alone cannot master in a wind.
        let wanted_yaw = finite(demand.yaw_moment).abs();
        let lateral_max = self.lateral_authority();
        let differential_max: f64 = self
            .mains
            .iter()
            .map(|m| yaw_arm(m, 0.0).abs() * m.max_thrust)
            .sum();
        let lateral_share = LATERAL_MARGIN * lateral_max;
        if wanted_yaw > lateral_share && differential_max > 0.0 && self.servo.is_some() {
            let needed = ((wanted_yaw - lateral_share) / differential_max).min(YAW_TILT_COS_MAX);
            if self.target.cos().abs() < needed {
                let t = needed.acos();
                self.target = if self.target.abs() <= std::f64::consts::FRAC_PI_2 {
                    t.copysign(self.target)
                } else {
                    (std::f64::consts::PI - t).copysign(self.target)
                };
            }
        }
        if let Some(servo) = self.servo {
            let step = servo.rate_rad_s * finite(dt).max(0.0);
            self.tilt += (self.target - self.tilt).clamp(-step, step);
            controls[servo.channel] = (self.target / servo.max_rad).clamp(-1.0, 1.0) as f32;
        }

        // Common thrust: the demand along the direction the servo has reached.
        let along = fx * self.tilt.cos() + fup * self.tilt.sin();
        let lo = if reversible { -total } else { 0.0 };
        let common = along.clamp(lo, total);
        let force_saturated =
            (along - common).abs() > 1e-9 || (magnitude > 1e-9 && along < 0.0 && !reversible);

        // Yaw: pseudo-inverse split over normalised outputs.
        let arms: f64 = self
            .mains
            .iter()
            .map(|m| yaw_arm(m, self.tilt).powi(2))
            .sum();
        let b_main2: f64 = self
            .mains
            .iter()
            .map(|m| (yaw_arm(m, self.tilt) * m.max_thrust).powi(2))
            .sum();
        let b_lat2: f64 = self
            .laterals
            .iter()
            .map(|l| (l.arm * l.max_thrust).powi(2))
            .sum();
        let wanted = finite(demand.yaw_moment);
        let share_main = if b_main2 + b_lat2 > 0.0 {
            b_main2 / (b_main2 + b_lat2)
        } else {
            0.0
        };
        // Lateral first at its share, then the differential takes the rest
        // (the laterals' saturation included), scaled down if a motor would
        // saturate so that the common thrust, the altitude, keeps priority;
        // what the differential cannot give goes back to the laterals.
        let lateral_share = wanted * (1.0 - share_main);
        let mut lateral_moment = self.lateral_outputs(lateral_share, &mut controls);
        let n = self.mains.len().max(1) as f64;
        let base = common / n;
        let mut main_moment = 0.0;
        if arms > 1e-12 {
            let wanted_main = wanted - lateral_moment;
            let mut scale: f64 = 1.0;
            for m in &self.mains {
                // Least-norm differential: δᵢ = M kᵢ / Σk².
                let delta = wanted_main * yaw_arm(m, self.tilt) / arms;
                let (lo_i, hi_i) = motor_range(m, thrust_max);
                if delta.abs() > 1e-12 {
                    let room = if base + delta > hi_i {
                        (hi_i - base) / delta
                    } else if base + delta < lo_i {
                        (lo_i - base) / delta
                    } else {
                        1.0
                    };
                    scale = scale.min(room.max(0.0));
                }
            }
            main_moment = wanted_main * scale * self.differential_share(self.tilt);
        }
        let left = wanted - lateral_moment - main_moment;
        if left.abs() > 1e-9 && !self.laterals.is_empty() {
            lateral_moment = self.lateral_outputs(lateral_share + left, &mut controls);
        }
        let made = lateral_moment + main_moment;
        for m in &self.mains {
            let delta = if arms > 1e-12 {
                main_moment * yaw_arm(m, self.tilt) / arms
            } else {
                0.0
            };
            let (lo_i, hi_i) = motor_range(m, thrust_max);
            let thrust = (base + delta).clamp(lo_i, hi_i);
            controls[m.channel] = (thrust / m.max_thrust).clamp(-1.0, 1.0) as f32;
        }
        Allocation {
            controls,
            thrust_fraction: if total > 0.0 {
                (common.abs() / self.main_thrust()).min(1.0)
            } else {
                0.0
            },
            yaw_moment: made,
            force_saturated,
        }
    }

    /// The laterals' largest yaw moment, N·m.
    fn lateral_authority(&self) -> f64 {
        self.laterals
            .iter()
            .map(|l| l.arm.abs() * l.max_thrust)
            .sum()
    }

    /// Sets the lateral outputs for `moment`, shared in proportion to each
    /// thruster's authority; returns the moment they make.
    fn lateral_outputs(&self, moment: f64, controls: &mut [f32; 16]) -> f64 {
        let authority: f64 = self
            .laterals
            .iter()
            .map(|l| (l.arm * l.max_thrust).powi(2))
            .sum();
        if authority <= 0.0 {
            return 0.0;
        }
        let mut made = 0.0;
        for l in &self.laterals {
            let lo = if l.reversible { -1.0 } else { 0.0 };
            // Least-norm over outputs normalised to full thrust.
            let u = (moment * l.arm * l.max_thrust / authority).clamp(lo, 1.0);
            controls[l.channel] = u as f32;
            made += u * l.max_thrust * l.arm;
        }
        made
    }

    /// All outputs off, the servo left where it is.
    pub fn idle(&self) -> [f32; 16] {
        let mut controls = [0.0f32; 16];
        if let Some(servo) = self.servo {
            controls[servo.channel] = (self.target / servo.max_rad).clamp(-1.0, 1.0) as f32;
        }
        controls
    }
}

/// Yaw moment per newton of a main thruster at a tilt, m.
fn yaw_arm(m: &Main, tilt: f64) -> f64 {
    moment_arm(m, tilt).z
}

/// Roll moment per newton of a main thruster at a tilt, m.
fn roll_arm(m: &Main, tilt: f64) -> f64 {
    moment_arm(m, tilt).x
}

fn moment_arm(m: &Main, tilt: f64) -> Vector3<f64> {
    let d = Rotation3::from_axis_angle(&m.axis, tilt) * m.direction;
    m.position.cross(&d)
}

fn motor_range(m: &Main, thrust_max: f64) -> (f64, f64) {
    let hi = m.max_thrust * thrust_max.clamp(0.0, 1.0);
    (if m.reversible { -hi } else { 0.0 }, hi)
}

/// NaN and infinities (a bad gain, a diverged estimate) ask for nothing.
fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

/// Airframes for the flight code's unit tests.
#[cfg(test)]
pub(crate) mod testing {
    use nalgebra::{DMatrix, Vector3};

    use crate::config::{AeroSpec, GroundSpec};
    use crate::model::airframe::{Airframe, MountPoint, Strip, Thruster, TiltServo};

    fn mount(p: [f64; 3]) -> MountPoint {
        MountPoint {
            position: Vector3::from(p),
            translation: DMatrix::zeros(3, 0),
            rotation: DMatrix::zeros(3, 0),
        }
    }

    fn thruster(channel: usize, p: [f64; 3], d: [f64; 3], max: f64, tilt: bool) -> Thruster {
        Thruster {
            name: format!("t{channel}"),
            channel,
            point: mount(p),
            direction: Vector3::from(d),
            max_thrust: max,
            reversible: true,
            time_constant: 0.05,
            torque_per_thrust: 0.0,
            tilt: tilt.then(|| (0, Vector3::y())),
        }
    }

    /// The cloudship's actuators (PX4 airframe 2507) about its CG, and a
    /// 4.7 m × 1.6 m hull in ten strips.
    pub fn cloudship() -> Airframe {
        let strips = (0..10)
            .map(|i| {
                let x = -2.35 + 0.47 * (f64::from(i) + 0.5);
                let r = 0.8 * (1.0 - (x / 2.35).powi(2)).sqrt();
                Strip {
                    point: mount([x, 0.0, 0.0]),
                    length: 0.47,
                    diameter: 2.0 * r,
                }
            })
            .collect();
        Airframe {
            strips,
            fins: Vec::new(),
            thrusters: vec![
                thruster(0, [0.6, 0.45, 0.6], [1.0, 0.0, 0.0], 15.887, true),
                thruster(1, [0.6, -0.45, 0.6], [1.0, 0.0, 0.0], 15.887, true),
                thruster(3, [-1.6, 0.0, 0.6], [0.0, -1.0, 0.0], 2.354, false),
            ],
            tilt_servos: vec![TiltServo {
                channel: 2,
                max_rad: 135f64.to_radians(),
                rate_rad_s: 180f64.to_radians(),
            }],
            contacts: Vec::new(),
            aero: AeroSpec::default(),
            ground: GroundSpec::default(),
            sensors: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::cloudship;
    use super::*;

    /// Runs the allocator long enough for the servo to arrive.
    fn settle(a: &mut Allocator, d: &Demand) -> Allocation {
        let mut out = a.allocate(d, 135f64.to_radians(), 1.0, 0.004);
        for _ in 0..500 {
            out = a.allocate(d, 135f64.to_radians(), 1.0, 0.004);
        }
        out
    }

    /// The body force and yaw moment the outputs make with the servo at
    /// `tilt`.
    fn effect(airframe: &Airframe, controls: &[f32; 16], tilt: f64) -> (f64, f64, f64) {
        let (mut fx, mut fup, mut mz) = (0.0, 0.0, 0.0);
        for t in &airframe.thrusters {
            let (f, m) = thrust_of(t, controls, tilt);
            fx += f.x;
            fup -= f.z;
            mz += m.z;
        }
        (fx, fup, mz)
    }

    /// A thruster's force and moment about the CG for `controls`, body axes.
    fn thrust_of(
        t: &crate::model::airframe::Thruster,
        controls: &[f32; 16],
        tilt: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut d = t.direction;
        if t.tilt.is_some() {
            d = Rotation3::from_axis_angle(&Vector3::y_axis(), tilt) * d;
        }
        let f = d * f64::from(controls[t.channel]) * t.max_thrust;
        (f, t.point.position.cross(&f))
    }

    /// In a hover the differential's moment is mostly roll (tan τ of its
    /// yaw), which nothing but the pendulum resists: a yaw demand beyond the
    /// tail's authority is not bought with roll. With the yaw-only least
    /// norm the mains took the 2.2 N·m the tail could not give, and rolled
    /// the hull by 7.5 N·m; least squares over yaw and roll, no roll asked,
    /// gives cos² τ of that yaw and a tenth of the roll.
    #[test]
    fn hover_yaw_beyond_the_tail_does_not_roll_the_hull() {
        let airframe = cloudship();
        let mut a = Allocator::new(&airframe);
        let hover = Demand {
            force_x: 0.6,
            force_up: 3.3,
            yaw_moment: 6.0,
        };
        let out = settle(&mut a, &hover);
        let tilt = a.tilt();
        let (mut roll, mut yaw_mains) = (0.0, 0.0);
        for t in airframe.thrusters.iter().filter(|t| t.tilt.is_some()) {
            let (_, m) = thrust_of(t, &out.controls, tilt);
            roll += m.x;
            yaw_mains += m.z;
        }
        println!(
            "tilt {:.0}°: the mains yaw {yaw_mains:.2} N·m and roll {roll:.2} N·m; {:.2} N·m made of 6",
            tilt.to_degrees(),
            out.yaw_moment
        );
        assert!(tilt.to_degrees() > 70.0);
        assert!(roll.abs() < 1.0, "{roll} N·m of roll");
    }

    #[test]
    fn thrust_vector_gives_the_forward_and_upward_force() {
        let airframe = cloudship();
        let mut a = Allocator::new(&airframe);
        for (fx, fup) in [(0.0, 3.3), (5.0, 3.3), (-4.0, 2.0), (8.0, -1.0)] {
            let d = Demand {
                force_x: fx,
                force_up: fup,
                yaw_moment: 0.0,
            };
            let out = settle(&mut a, &d);
            let (gx, gup, gm) = effect(&airframe, &out.controls, a.tilt());
            assert!(
                (gx - fx).abs() < 1e-6 && (gup - fup).abs() < 1e-6,
                "{fx} {fup}: {gx} {gup}"
            );
            assert!(gm.abs() < 1e-6);
            // The servo output is the tilt over its range.
            assert!((f64::from(out.controls[2]) * 135f64.to_radians() - a.tilt()).abs() < 1e-5);
        }
    }

    #[test]
    fn yaw_goes_to_the_tail_in_a_hover_and_is_shared_in_forward_flight() {
        let airframe = cloudship();
        let mut a = Allocator::new(&airframe);
        // Hover: the thrust is vertical, so differential thrust has no arm.
        let hover = Demand {
            force_x: 0.0,
            force_up: 3.3,
            yaw_moment: 1.0,
        };
        let out = settle(&mut a, &hover);
        let (_, _, m) = effect(&airframe, &out.controls, a.tilt());
        assert!((m - 1.0).abs() < 1e-6);
        assert!((out.controls[0] - out.controls[1]).abs() < 1e-6);
        // Cruise: both, least-squares over normalised outputs.
        let cruise = Demand {
            force_x: 6.0,
            force_up: 1.0,
            yaw_moment: 3.0,
        };
        let out = settle(&mut a, &cruise);
        let (fx, _, m) = effect(&airframe, &out.controls, a.tilt());
        assert!((m - 3.0).abs() < 1e-6 && (fx - 6.0).abs() < 1e-6);
        assert!(out.controls[3] != 0.0 && out.controls[0] != out.controls[1]);
    }

    #[test]
    fn saturation_keeps_the_common_thrust_and_says_what_it_made() {
        let airframe = cloudship();
        let mut a = Allocator::new(&airframe);
        let d = Demand {
            force_x: 25.0,
            force_up: 0.0,
            yaw_moment: 100.0,
        };
        let out = settle(&mut a, &d);
        let (fx, _, m) = effect(&airframe, &out.controls, a.tilt());
        assert!((fx - 25.0).abs() < 1e-6, "the forward force is kept: {fx}");
        assert!((m - out.yaw_moment).abs() < 1e-6 && m < 100.0);
        assert!(out.controls.iter().all(|c| c.abs() <= 1.0));
        // More force than the motors have.
        let out = settle(
            &mut a,
            &Demand {
                force_x: 100.0,
                force_up: 0.0,
                yaw_moment: 0.0,
            },
        );
        assert!(out.force_saturated && (out.thrust_fraction - 1.0).abs() < 1e-9);
    }

    #[test]
    fn non_finite_demands_ask_for_nothing() {
        let mut a = Allocator::new(&cloudship());
        let out = a.allocate(
            &Demand {
                force_x: f64::NAN,
                force_up: f64::INFINITY,
                yaw_moment: f64::NAN,
            },
            f64::NAN,
            f64::NAN,
            f64::NAN,
        );
        assert!(out.controls.iter().all(|c| c.is_finite() && c.abs() <= 1.0));
    }
}

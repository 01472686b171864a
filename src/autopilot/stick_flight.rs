//! Flying from sticks in the assisted modes, PX4's manual flight tasks
//! (`FlightTaskManualAltitude`, `FlightTaskManualPosition`) turned into
//! what an airship can do: it pushes only along its nose, so the sticks
//! steer a heading and a speed along it rather than a tilt.
//!
//! In every assisted mode:
//! - **Yaw stick** → yaw rate, up to MPC_MAN_Y_MAX (and AS_YAWR_MAX): it
//!   turns the heading the ship steers; centred, that heading is held.
//! - **Throttle** (centre is mid-stick) → climb rate, up to AS_CLIMB_MAX up
//!   and AS_SINK_MAX down; centred, the altitude is held.
//!
//! And horizontally:
//! - **ALTCTL, STABILIZED**: pitch stick → air speed along the heading, up
//!   to MPC_VEL_MANUAL; centred, the ship drifts with the air, as a
//!   multicopter in Altitude mode drifts with the wind. Roll is not flown.
//! - **POSCTL**: pitch and roll → ground velocity in the heading's frame,
//!   up to MPC_VEL_MANUAL (the ship turns onto a sideways velocity); centred,
//!   it brakes and holds the point it can stop at.
//!
//! Every axis has the deadzone MPC_HOLD_DZ around its centre.

use nalgebra::{Vector2, Vector3};

use super::Px4Mode;
use super::control::{Navigation, Setpoint, Vertical, wrap_pi};
use super::input::Sticks;
use super::params::Params;

/// How far the steered heading may run ahead of the ship's, rad: a yaw
/// stick held against a ship that cannot turn as fast does not wind up a
/// turn it would then finish on its own.
const HEADING_LEAD_MAX: f64 = 1.0;

/// The state of the stick modes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StickFlight {
    /// The heading the sticks steer, rad.
    heading: Option<f64>,
    /// The point held since the sticks were centred (POSCTL).
    hold_ne: Option<Vector2<f64>>,
    /// The height held since the throttle was centred, local down, m.
    hold_down: Option<f64>,
}

/// What the sticks fly with: the ship's braking authority, m/s².
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    pub brake_accel: f64,
}

impl StickFlight {
    /// Forgets the holds and the heading (entering a stick mode).
    pub fn reset(&mut self) {
        *self = StickFlight::default();
    }

    /// The setpoint of the sticks in `mode` (ALTCTL, STABILIZED or POSCTL)
    /// over a period of `dt` s.
    pub fn setpoint(
        &mut self,
        mode: Px4Mode,
        sticks: &Sticks,
        nav: &Navigation,
        params: &Params,
        limits: Limits,
        dt: f64,
    ) -> Setpoint {
        let f = |name: &str| f64::from(params.float(name));
        let dz = f("MPC_HOLD_DZ");
        let (pitch, roll, throttle, yaw) = (
            deadzone(sticks.pitch, dz),
            deadzone(sticks.roll, dz),
            deadzone(sticks.throttle, dz),
            deadzone(sticks.yaw, dz),
        );

        let psi = nav.heading();
        let rate_max = f("MPC_MAN_Y_MAX").min(f("AS_YAWR_MAX")).to_radians();
        let mut heading = self.heading.unwrap_or(psi) + yaw * rate_max * dt.max(0.0);
        heading = psi + wrap_pi(heading - psi).clamp(-HEADING_LEAD_MAX, HEADING_LEAD_MAX);
        let heading = wrap_pi(heading);
        self.heading = Some(heading);

        let vertical = if throttle != 0.0 {
            self.hold_down = None;
            let limit = if throttle > 0.0 {
                f("AS_CLIMB_MAX")
            } else {
                f("AS_SINK_MAX")
            };
            Vertical::Climb(throttle * limit)
        } else {
            // Hold where the climb can stop: v²/2a beyond the present height.
            let vz = nav.velocity.z;
            let stop = vz * vz.abs() / (2.0 * limits.brake_accel.max(1e-3));
            Vertical::Down(*self.hold_down.get_or_insert(nav.position.z + stop))
        };

        let along = Vector2::new(heading.cos(), heading.sin());
        let across = Vector2::new(-heading.sin(), heading.cos());
        let speed = f("MPC_VEL_MANUAL");
        let wind = nav.wind_ne.unwrap_or_else(Vector2::zeros);
        let (velocity_ne, steer) = if mode == Px4Mode::POSCTL {
            let stick = along * pitch + across * roll;
            if stick.norm() > 0.0 {
                self.hold_ne = None;
                // A sideways stick turns the ship onto the velocity; with
                // the pitch stick alone it keeps the steered heading.
                (stick * speed, (roll == 0.0).then_some(heading))
            } else {
                let v = nav.velocity.xy();
                let stop = v * (v.norm() / (2.0 * limits.brake_accel.max(1e-3)));
                let hold = *self.hold_ne.get_or_insert(nav.position.xy() + stop);
                let sp = super::guidance::hold_velocity(
                    &hold,
                    &nav.position.xy(),
                    f("AS_XY_P"),
                    limits.brake_accel,
                    f("MPC_XY_CRUISE"),
                );
                // Centred, the ship picks the heading that holds the
                // point; the yaw stick, deflected, steers it whatever the
                // hold needs (PX4's POSCTL: the yaw stick is always the
                // pilot's).
                (sp, (yaw != 0.0).then_some(heading))
            }
        } else {
            (wind + along * (pitch * speed), Some(heading))
        };
        Setpoint {
            velocity_ne,
            vertical,
            yaw: Some(heading),
            heading: steer,
            climb_max: None,
            sink_max: None,
        }
    }

    /// The point POSCTL holds, if it holds one.
    pub fn hold_point(&self, down: f64) -> Option<Vector3<f64>> {
        self.hold_ne.map(|p| Vector3::new(p.x, p.y, down))
    }
}

/// A stick value with a deadzone of `dz` about the centre, rescaled to
/// reach ±1 at full deflection (PX4 `math::deadzone`); NaN is centred.
pub fn deadzone(value: f64, dz: f64) -> f64 {
    if !value.is_finite() {
        return 0.0;
    }
    let v = value.clamp(-1.0, 1.0);
    let dz = dz.clamp(0.0, 0.99);
    if v.abs() <= dz {
        0.0
    } else {
        (v - dz.copysign(v)) / (1.0 - dz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn nav(heading: f64) -> Navigation {
        Navigation {
            attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, heading),
            position: Vector3::new(10.0, -5.0, -20.0),
            velocity: Vector3::zeros(),
            wind_ne: Some(Vector2::new(1.0, 0.0)),
            yaw_rate: 0.0,
        }
    }

    const LIMITS: Limits = Limits { brake_accel: 0.5 };

    #[test]
    fn deadzone_rescales_to_full_deflection() {
        assert_eq!(deadzone(0.05, 0.1), 0.0);
        assert!((deadzone(1.0, 0.1) - 1.0).abs() < 1e-12);
        assert!((deadzone(-0.55, 0.1) + 0.5).abs() < 1e-12);
        assert_eq!(deadzone(f64::NAN, 0.1), 0.0);
        assert_eq!(deadzone(3.0, 0.0), 1.0);
    }

    #[test]
    fn centred_sticks_hold_height_heading_and_point() {
        let p = Params::default();
        let mut s = StickFlight::default();
        let sp = s.setpoint(
            Px4Mode::POSCTL,
            &Sticks::CENTRED,
            &nav(0.3),
            &p,
            LIMITS,
            0.004,
        );
        assert_eq!(sp.vertical, Vertical::Down(-20.0));
        assert!(sp.yaw.is_some_and(|y| (y - 0.3).abs() < 1e-12));
        assert_eq!(
            sp.velocity_ne,
            Vector2::zeros(),
            "at the held point already"
        );
        assert_eq!(s.hold_point(-20.0), Some(Vector3::new(10.0, -5.0, -20.0)));
    }

    #[test]
    fn sticks_command_speed_climb_and_yaw_rate() {
        let p = Params::default();
        let mut s = StickFlight::default();
        let full = Sticks {
            pitch: 1.0,
            throttle: 1.0,
            yaw: 1.0,
            ..Sticks::CENTRED
        };
        let sp = s.setpoint(Px4Mode::POSCTL, &full, &nav(0.0), &p, LIMITS, 1.0);
        // MPC_VEL_MANUAL 4 m/s along the heading, which 1 s of full yaw
        // stick turned by MPC_MAN_Y_MAX = 20°.
        let h = 20f64.to_radians();
        assert!((sp.velocity_ne - Vector2::new(4.0 * h.cos(), 4.0 * h.sin())).norm() < 1e-9);
        assert_eq!(sp.heading, Some(h));
        assert_eq!(sp.vertical, Vertical::Climb(1.5), "AS_CLIMB_MAX");

        // ALTCTL: the pitch stick asks for air speed, so the ground
        // velocity wanted is the wind plus it; centred, the wind alone.
        let mut s = StickFlight::default();
        let sp = s.setpoint(Px4Mode::ALTCTL, &full, &nav(0.0), &p, LIMITS, 0.0);
        assert!((sp.velocity_ne - Vector2::new(5.0, 0.0)).norm() < 1e-9);
        let sp = s.setpoint(
            Px4Mode::ALTCTL,
            &Sticks::CENTRED,
            &nav(0.0),
            &p,
            LIMITS,
            0.0,
        );
        assert!((sp.velocity_ne - Vector2::new(1.0, 0.0)).norm() < 1e-9);
        assert_eq!(sp.heading, Some(0.0));
    }
}

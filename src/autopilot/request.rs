//! The commander's interface: what the vehicle's command, mode and mission
//! services may ask of the flight software, and its answers; and the
//! setpoint streams they pass on ([`Input`]).

use std::time::Duration;

use super::input::Input;
use super::{GeoPoint, Px4Mode};

/// Which speed DO_CHANGE_SPEED sets (its param1, SPEED_TYPE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpeedKind {
    Air,
    Ground,
    Climb,
    Descent,
}

/// What the services ask of the commander (modes, arming, guidance targets).
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// `force`: MAVLink's magic 21196 in param2, skip the checks.
    Arm {
        force: bool,
    },
    Disarm {
        force: bool,
    },
    /// Climb to this altitude (resolved from MIS_TAKEOFF_ALT above home when
    /// the command leaves it open, as MAVSDK does).
    Takeoff {
        alt_msl_m: f64,
    },
    Land,
    ReturnToLaunch,
    SetMode(Px4Mode),
    /// Fly to and hold a point. MAVSDK's goto (`action_impl.cpp`).
    Reposition {
        target: GeoPoint,
        speed_mps: Option<f32>,
        yaw_deg: Option<f32>,
    },
    /// `None`: back to the default speed.
    ChangeSpeed {
        kind: SpeedKind,
        speed_mps: Option<f32>,
    },
    /// Fly the mission from item `first` to `last` (0, 0: all of it).
    MissionStart {
        first: u16,
        last: u16,
    },
    /// `None`: the current position.
    SetHome {
        position: Option<GeoPoint>,
    },
    SetMissionCurrent(u16),
    /// Circle `centre` (MAV_CMD_DO_ORBIT). `radius_m`'s sign is the
    /// direction, positive clockwise seen from above; `None` keeps the
    /// present orbit's (or the default) radius and speed.
    Orbit {
        centre: GeoPoint,
        radius_m: Option<f64>,
        speed_mps: Option<f64>,
    },
    /// Point the ship at a region of interest (DO_SET_ROI_LOCATION);
    /// `None`: no more (DO_SET_ROI_NONE).
    Roi(Option<GeoPoint>),
    /// DO_FENCE_ENABLE: whether the geofence is checked.
    FenceEnable(bool),
    /// DO_MOTOR_TEST: spin the motor on output `channel` at `thrust` (0 to
    /// 1) for `duration`, disarmed and on the ground.
    MotorTest {
        channel: usize,
        thrust: f32,
        duration: Duration,
    },
}

/// The commander's answer to a [`Request`].
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Accepted,
    /// Started; the final result follows through [`Services::finish_command`].
    InProgress,
    /// Refused; the reason is also sent as a STATUSTEXT.
    Denied(String),
    Unsupported,
    Failed(String),
}

/// The flight code's command interface, answered synchronously.
pub trait Commander {
    fn request(&mut self, request: Request) -> Outcome;

    /// A streamed setpoint, as it arrives; `link_now` is the link clock
    /// (the wall time its sender keeps), on which the streams' timeouts
    /// run, as the ground station's heartbeat does.
    fn input(&mut self, link_now: Duration, input: Input);
}

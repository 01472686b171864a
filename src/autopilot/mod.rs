//! The embedded autopilot: flight software that sees the vehicle only
//! through the simulated sensor messages, exactly what PX4 would be given
//! (HIL_SENSOR, HIL_GPS, the power module's reading), and answers with the
//! actuator outputs PX4 would send. It knows no MAVLink framing or
//! protocol: ground stations reach it through the vehicle's MAVLink
//! services ([`crate::vehicle`]), which read its [`VehicleStatus`] and
//! make [`Request`]s of its [`Commander`].
//!
//! - [`pilot`]: the flight part behind one struct the daemon drives, fed
//!   by the sensors and the [`pilot::Uplink`] from the ground.
//! - [`estimator`]: the navigation filter (attitude, velocity, position,
//!   biases, wind) and its health.
//! - [`commander`]: arming, modes and failsafes; [`request`]: what may be
//!   asked of it; [`mode`]: PX4's modes.
//! - [`guidance`]: missions, holds, returns and landings, over the
//!   [`plan`]s on board, with the [`fence`] checks; the [`orbit`] of
//!   DO_ORBIT and the [`follow_target`] point.
//! - The streamed [`input`]s: [`offboard`] setpoints, and sticks
//!   ([`manual_control`]) flown by [`stick_flight`] in the assisted modes
//!   and by the [`passthrough`] in MANUAL.
//! - [`control`]: speed, height and heading loops through the
//!   thrust-vector [`allocation`], with the gyro [`filter`].
//! - [`params`]: the parameter table; [`status`]: what the flight
//!   software reports, with PX4's IMU [`vibration`] metrics.

pub mod allocation;
pub mod commander;
pub mod control;
pub mod estimator;
pub mod fence;
pub mod filter;
pub mod follow_target;
pub mod guidance;
pub mod input;
pub mod manual_control;
pub mod mode;
pub mod offboard;
pub mod orbit;
pub mod params;
pub mod passthrough;
pub mod pilot;
pub mod plan;
pub mod request;
pub mod status;
pub mod stick_flight;
pub mod vibration;

pub use mode::Px4Mode;
pub use request::{Commander, Outcome, Request, SpeedKind};
pub use status::{
    Attitude, Battery, EstimatorReport, GeoPoint, GlobalPosition, GpsStatus, Health, Home, ImuView,
    LandedState, LocalPosition, OrbitStatus, Sensor, VehicleStatus,
};

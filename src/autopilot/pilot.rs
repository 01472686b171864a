//! The flight part of the embedded autopilot behind one pure struct:
//! estimator, commander, guidance and controllers, fed with the simulator's
//! HIL messages and the power module's reading, clocked by the time since
//! boot the daemon passes in. No sockets, clock or files.
//!
//! Per 4 ms the daemon calls [`Pilot::sensor`] (and [`Pilot::gps`] when a
//! fix comes), [`Pilot::power`], then [`Pilot::update`] with what came up
//! from the ground (an [`Uplink`]: parameters, plans, link liveness), which
//! returns the HIL_ACTUATOR_CONTROLS PX4 would send and the [`Report`]s
//! for the ground; between periods the vehicle's MAVLink services hand
//! commands to the [`Commander`] implementation and read [`Pilot::status`].

use std::time::Duration;

use mavlink::dialects::common::{
    GpsFixType, HIL_ACTUATOR_CONTROLS_DATA, HIL_GPS_DATA, HIL_SENSOR_DATA,
    HilActuatorControlsFlags, HilSensorUpdatedFlags, MavModeFlag, MavSeverity,
};
use nalgebra::{UnitQuaternion, Vector3};

use super::commander::{
    Action, BatteryLevel, CommanderState, Situation, Transition, link_lost, missing_requirement,
    prearm_failure,
};
use super::control::{ControlOutput, Controller, Gains, Navigation, Setpoint, Vertical};
use super::estimator::{Estimate, Estimator, EstimatorConfig, FusionStatus, HeightReference};
use super::follow_target::FollowTarget;
use super::guidance::{Context, Event, Guidance, Hold, Return, Task};
use super::input::{AttitudeTarget, Input, Offboard, Sticks};
use super::manual_control::ManualControl;
use super::offboard::OffboardControl;
use super::orbit::Circle;
use super::params::Params;
use super::passthrough::Passthrough;
use super::plan::MissionStore;
use super::stick_flight::{self, StickFlight};
use super::vibration::Vibration;
use super::{
    Commander, EstimatorReport, GeoPoint, GlobalPosition, GpsStatus, Health, Home, LandedState,
    LocalPosition, OrbitStatus, Outcome, Px4Mode, Request, Sensor, VehicleStatus, fence,
};
use crate::environment::atmosphere::R_AIR;
use crate::environment::geodesy::{Geodetic, LocalFrame};
use crate::link::hil::DIFF_PRESSURE_BITS;
use crate::model::airframe::Airframe;

/// The IMU rate of the simulator protocol (PX4 `IMU_INTEG_RATE` 250).
const IMU_HZ: f64 = 250.0;
/// A sensor group counts as working this long after its last sample.
const SENSOR_FRESH: Duration = Duration::from_secs(1);
/// Longest control period used for integration (a stalled caller).
const MAX_DT: f64 = 0.1;
/// Thrust (fraction) below which the sticks in MANUAL do not take the
/// ship off the ground (the landed state).
const THRUST_IDLE: f64 = 0.05;

/// What the flight software reads from the ground each control period: the
/// parameters and plans as the ground stations last set them, and whether
/// they can still be heard (PX4's `parameter_update`, `mission` and
/// `telemetry_status` topics).
#[derive(Debug, Clone, Copy)]
pub struct Uplink<'a> {
    pub params: &'a Params,
    pub plans: &'a MissionStore,
    /// When a ground station's HEARTBEAT last arrived, on the link clock.
    pub gcs_last_heard: Option<Duration>,
    /// The link clock now (the wall time the ground stations keep).
    pub link_now: Duration,
}

/// What the flight software tells the ground, in the order it happened.
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    /// Guidance reached mission item `seq` (MISSION_ITEM_REACHED).
    Reached(u16),
    /// A commander event or refusal (STATUSTEXT).
    Text(MavSeverity, String),
}

pub struct Pilot {
    estimator: Estimator,
    estimate: Estimate,
    commander: CommanderState,
    guidance: Guidance,
    controller: Controller,
    /// The services' parameters as last seen (requests arrive without them).
    params: Params,
    configured_home: GeoPoint,
    frame: Option<(Geodetic, LocalFrame)>,
    status: VehicleStatus,
    events: Vec<Event>,
    last_update: Option<Duration>,
    power: Option<(f32, f32)>,
    /// State of charge when the first reading came, 0 to 1: a pack plugged
    /// in part-charged (PX4 `battery.cpp` starts its coulomb count from the
    /// voltage-based state of charge likewise).
    battery_initial_charge: Option<f32>,
    gyro_bias_z: f64,
    last_imu_us: Option<u64>,
    last_pitot_us: Option<u64>,
    last_gps_us: Option<u64>,
    plan_items: usize,
    battery_level: BatteryLevel,
    fence_breach: Option<fence::Breach>,
    /// Armed at the last control period (home is set on arming).
    was_armed: bool,
    /// The streams from the ground and what flies them.
    manual: ManualControl,
    stick_flight: StickFlight,
    passthrough: Passthrough,
    offboard: OffboardControl,
    follow: FollowTarget,
    /// The link clock as last seen (requests and streams arrive between
    /// periods).
    link_now: Duration,
    /// The sticks were missing when the ship armed: their absence is then
    /// no failsafe until they come (PX4 `_manual_control_lost_at_arming`).
    sticks_missing_at_arming: bool,
    /// PX4's vibration metrics of the IMU samples received.
    vibration: Vibration,
    /// The DO_MOTOR_TEST running: its motor, thrust and end.
    motor_test: Option<(usize, f32, Duration)>,
    /// Where the IMU sits from the CG, body axes, m (PX4's EKF2_IMU_POS_X/Y/Z).
    imu_position: Vector3<f64>,
}

/// What flies the ship this period.
enum Flight {
    /// The controllers, after a setpoint (`None`: nothing to fly).
    Setpoint(Option<Setpoint>),
    /// MANUAL: the sticks to the outputs.
    Passthrough(Sticks),
    /// An offboard attitude: heading held, the thrust vector as asked.
    Direct(AttitudeTarget),
}

impl Pilot {
    /// `airframe`: the model's actuator and hull geometry (what PX4 knows of
    /// its airframe through its CA_* parameters), never its state. `home`:
    /// the configured home, used until GPS gives one.
    pub fn new(airframe: &Airframe, params: &Params, home: GeoPoint) -> Self {
        let estimator = Estimator::new(estimator_config(params));
        let estimate = estimator.estimate();
        let cutoff = f64::from(params.float("IMU_GYRO_CUTOFF"));
        Pilot {
            estimator,
            estimate,
            commander: CommanderState::new(),
            guidance: Guidance::new(),
            controller: Controller::new(airframe, home.alt_msl_m, IMU_HZ, cutoff),
            params: params.clone(),
            configured_home: home,
            frame: None,
            status: VehicleStatus::default(),
            events: Vec::with_capacity(16),
            last_update: None,
            power: None,
            battery_initial_charge: None,
            gyro_bias_z: 0.0,
            last_imu_us: None,
            last_pitot_us: None,
            last_gps_us: None,
            plan_items: 0,
            battery_level: BatteryLevel::Ok,
            fence_breach: None,
            was_armed: false,
            manual: ManualControl::default(),
            stick_flight: StickFlight::default(),
            passthrough: Passthrough::new(airframe),
            offboard: OffboardControl::default(),
            follow: FollowTarget::default(),
            link_now: Duration::ZERO,
            sticks_missing_at_arming: true,
            vibration: Vibration::default(),
            motor_test: None,
            imu_position: airframe
                .sensors
                .as_ref()
                .map_or_else(Vector3::zeros, |s| s.imu.position),
        }
    }

    /// A HIL_SENSOR (every 4 ms).
    pub fn sensor(&mut self, m: &HIL_SENSOR_DATA) {
        self.estimator.update_sensor(m);
        self.view_sensor(m);
        let bits = m.fields_updated.bits();
        if bits & 0x38 == 0x38 && m.zgyro.is_finite() {
            self.last_imu_us = Some(m.time_usec);
            let cutoff = f64::from(self.params.float("IMU_GYRO_CUTOFF"));
            self.controller
                .gyro(f64::from(m.zgyro) - self.gyro_bias_z, cutoff);
        }
        if m.fields_updated
            .contains(HilSensorUpdatedFlags::from_bits_truncate(
                DIFF_PRESSURE_BITS,
            ))
            && m.diff_pressure.is_finite()
        {
            self.last_pitot_us = Some(m.time_usec);
            let p = f64::from(m.abs_pressure) * 100.0;
            let t = f64::from(m.temperature) + 273.15;
            let rho = if p > 0.0 && t > 0.0 {
                p / (R_AIR * t)
            } else {
                1.225
            };
            let dp = f64::from(m.diff_pressure) * 100.0;
            self.status.airspeed_mps = (2.0 * dp.max(0.0) / rho).sqrt() as f32;
        }
    }

    /// What the ground sees of the sensors (HIGHRES_IMU, VIBRATION): each
    /// group of a HIL_SENSOR as received, when its bits say it is new.
    fn view_sensor(&mut self, m: &HIL_SENSOR_DATA) {
        use HilSensorUpdatedFlags as F;
        let has = |f: F| m.fields_updated.contains(f);
        let v = &mut self.status.imu;
        let t = Some(m.time_usec);
        let dt = v.accel_us.map_or(1.0 / IMU_HZ, |last| {
            m.time_usec.saturating_sub(last) as f64 * 1e-6
        });
        v.time_us = m.time_usec;
        if has(F::HIL_SENSOR_UPDATED_XACC | F::HIL_SENSOR_UPDATED_YACC | F::HIL_SENSOR_UPDATED_ZACC)
        {
            v.accel = [m.xacc, m.yacc, m.zacc];
            v.accel_us = t;
        }
        if has(F::HIL_SENSOR_UPDATED_XGYRO
            | F::HIL_SENSOR_UPDATED_YGYRO
            | F::HIL_SENSOR_UPDATED_ZGYRO)
        {
            v.gyro = [m.xgyro, m.ygyro, m.zgyro];
            v.gyro_us = t;
        }
        if has(F::HIL_SENSOR_UPDATED_XMAG | F::HIL_SENSOR_UPDATED_YMAG | F::HIL_SENSOR_UPDATED_ZMAG)
        {
            v.mag = [m.xmag, m.ymag, m.zmag];
            v.mag_us = t;
        }
        if has(F::HIL_SENSOR_UPDATED_ABS_PRESSURE) {
            v.abs_pressure_hpa = m.abs_pressure;
            v.pressure_alt_m = m.pressure_alt;
            v.temperature_c = m.temperature;
            v.baro_us = t;
        }
        if has(F::from_bits_truncate(DIFF_PRESSURE_BITS)) {
            v.diff_pressure_hpa = m.diff_pressure;
            v.diff_pressure_us = t;
        }
        if v.accel_us == t && v.gyro_us == t && dt > 0.0 {
            let vec = |a: [f32; 3]| Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
            self.vibration.sample(vec(v.gyro), vec(v.accel), dt);
            let vib = &self.vibration;
            v.vibration = [vib.coning as f32, vib.gyro as f32, vib.accel as f32];
        }
    }

    /// A HIL_GPS (10 Hz).
    pub fn gps(&mut self, m: &HIL_GPS_DATA) {
        self.estimator.update_gps(m);
        self.last_gps_us = Some(m.time_usec);
        let cm = |v: u16| {
            if v == u16::MAX {
                f32::NAN
            } else {
                f32::from(v) / 100.0
            }
        };
        self.status.gps = GpsStatus {
            fix_type: fix_type(m.fix_type),
            satellites: m.satellites_visible,
            eph_m: cm(m.eph),
            epv_m: cm(m.epv),
            lat_deg: f64::from(m.lat) * 1e-7,
            lon_deg: f64::from(m.lon) * 1e-7,
            alt_msl_m: f64::from(m.alt) * 1e-3,
            speed_mps: if m.vel == u16::MAX {
                0.0
            } else {
                f32::from(m.vel) / 100.0
            },
            course_deg: (m.cog != u16::MAX).then(|| f32::from(m.cog) / 100.0),
        };
    }

    /// The power module's reading; integrated over each control period.
    pub fn power(&mut self, voltage_v: f32, current_a: f32) {
        self.power =
            (voltage_v.is_finite() && current_a.is_finite()).then_some((voltage_v, current_a));
    }

    pub fn status(&self) -> &VehicleStatus {
        &self.status
    }

    /// The estimator's latest output.
    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }

    pub fn guidance(&self) -> &Guidance {
        &self.guidance
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// One control period after the sensor message of `now`; what there is
    /// to tell the ground is appended to `reports`.
    pub fn update(
        &mut self,
        now: Duration,
        uplink: &Uplink,
        reports: &mut Vec<Report>,
    ) -> HIL_ACTUATOR_CONTROLS_DATA {
        let dt = self
            .last_update
            .map_or(0.0, |t| now.saturating_sub(t).as_secs_f64())
            .min(MAX_DT);
        self.last_update = Some(now);
        self.link_now = self.link_now.max(uplink.link_now);
        if self.params.revision() != uplink.params.revision() || self.params != *uplink.params {
            self.params.clone_from(uplink.params);
        }
        if self.sticks().is_some() {
            self.commander.sticks_appeared();
            if self.manual.moving(self.link_now, &self.params) {
                self.commander
                    .stick_takeover(self.params.int("COM_RC_OVERRIDE"));
            }
        }
        self.plan_items = uplink.plans.mission().items.len();
        self.estimate = self.estimator.estimate();
        self.gyro_bias_z = finite(self.estimate.gyro_bias.z);
        self.update_frame();
        self.update_battery(dt);
        // MISSION_SET_CURRENT needs the plan alone: taken at once, before
        // there is a position to fly from (PX4's navigator sets the current
        // item whatever the estimate), so MISSION_CURRENT reports it.
        if let Some(seq) = self.commander.take_mission_current() {
            self.guidance.set_current(uplink.plans.mission(), seq);
        }

        let controls = match self.frame {
            Some((_, frame)) => self.fly(now, dt, &frame, uplink, reports),
            None => {
                // No position yet: nothing can be flown.
                self.auto_disarm(now);
                self.controller.idle()
            }
        };
        reports.extend(
            self.commander
                .drain_texts()
                .map(|(severity, text)| Report::Text(severity, text)),
        );
        // Disarmed, every output is zero (PX4 `PWMSim`: disarmed values)
        // but the motor under test.
        let mut mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        let test = self.motor_test(now);
        let controls = if self.commander.armed {
            mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
            controls
        } else {
            let mut zero = [0.0; 16];
            if let Some((channel, thrust)) = test {
                zero[channel] = thrust;
                mode |= MavModeFlag::MAV_MODE_FLAG_TEST_ENABLED;
            }
            zero
        };
        self.fill_status(uplink.plans);
        HIL_ACTUATOR_CONTROLS_DATA {
            time_usec: now.as_micros() as u64,
            flags: HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
            controls,
            mode,
        }
    }

    /// The motor under test now and its thrust, as PX4's output modules
    /// run a `test_motor` (`MixingOutput::motorTest`, 1.13): a thrust of
    /// zero stops it, its timeout ends it, and armed outputs take over. A
    /// new test replaces the last (PX4 leaves the last motor running until
    /// the common timeout). The thrust is the fraction of the motor's
    /// forward thrust, reversible or not (PX4 spreads it over the output's
    /// whole range, reverse included).
    fn motor_test(&mut self, now: Duration) -> Option<(usize, f32)> {
        if let Some(t) = self.commander.take_motor_test() {
            self.motor_test = (t.thrust > 0.0).then_some((t.channel, t.thrust, now + t.duration));
        }
        if self.commander.armed || self.motor_test.is_some_and(|(.., end)| now >= end) {
            self.motor_test = None;
        }
        self.motor_test
            .map(|(channel, thrust, _)| (channel, thrust))
            .filter(|&(channel, _)| channel < 16)
    }

    /// The local frame of the estimator's origin, and home at the first fix.
    fn update_frame(&mut self) {
        let Some(origin) = self.estimate.origin else {
            return;
        };
        if self.frame.map(|f| f.0) != Some(origin) {
            self.frame = Some((origin, LocalFrame::new(origin)));
        }
        if self.status.home.is_none() && self.estimate.health.position_ok {
            self.set_home(None);
        }
    }

    /// Home at `position`, or here.
    fn set_home(&mut self, position: Option<GeoPoint>) {
        let Some((_, frame)) = self.frame else { return };
        let position = position.or_else(|| {
            self.estimate.global.map(|g| GeoPoint {
                lat_deg: g.lat_deg,
                lon_deg: g.lon_deg,
                alt_msl_m: g.alt_msl_m,
            })
        });
        let Some(p) = position else { return };
        let local =
            frame.geodetic_to_ned(&Geodetic::from_degrees(p.lat_deg, p.lon_deg, p.alt_msl_m));
        self.status.home = Some(Home {
            position: p,
            local_ned: [local.x as f32, local.y as f32, local.z as f32],
        });
    }

    fn update_battery(&mut self, dt: f64) {
        let Some((v, a)) = self.power else { return };
        let b = &mut self.status.battery;
        b.voltage_v = v;
        b.current_a = Some(a);
        b.consumed_mah += (f64::from(a) * dt / 3.6) as f32;
        b.energy_consumed_j += (f64::from(v * a) * dt) as f32;
        let p = &self.params;
        let capacity = p.float("BAT1_CAPACITY");
        let initial = *self.battery_initial_charge.get_or_insert_with(|| {
            // Open-circuit estimate from the cell voltage at switch-on, while
            // the draw is only the avionics' (its sag is millivolts).
            let cell = v / p.int("BAT1_N_CELLS") as f32;
            let (full, empty) = (p.float("BAT1_V_CHARGED"), p.float("BAT1_V_EMPTY"));
            ((cell - empty) / (full - empty)).clamp(0.0, 1.0)
        });
        b.remaining = Some((initial - b.consumed_mah / capacity).clamp(0.0, 1.0));
    }

    /// COM_DISARM_LAND after landing, COM_DISARM_PRFLT after an arming
    /// that never took off.
    fn auto_disarm(&mut self, now: Duration) {
        self.commander.auto_disarm(
            now,
            self.params.float("COM_DISARM_LAND"),
            self.params.float("COM_DISARM_PRFLT"),
        );
    }

    /// The sticks while they keep coming.
    fn sticks(&self) -> Option<Sticks> {
        self.manual.sticks(self.link_now, &self.params)
    }

    fn situation(&self) -> Situation {
        Situation {
            estimator_healthy: self.estimate.health.healthy,
            gps_ok: self.estimate.health.gps_ok,
            battery: self.status.battery.remaining,
            battery_low_thr: self.params.float("BAT_LOW_THR"),
            home_known: self.status.home.is_some(),
            mission_items: self.plan_items,
            takeoff_alt_msl: self
                .status
                .home
                .map(|h| h.position.alt_msl_m)
                .or(self.estimate.global.map(|g| g.alt_msl_m))
                .map(|ground| ground + f64::from(self.params.float("MIS_TAKEOFF_ALT"))),
            takeoff_height_m: self.params.float("MIS_TAKEOFF_ALT"),
            position_ok: self.estimate.health.position_ok,
            sticks: self.sticks().is_some(),
            offboard: self.offboard.current(self.link_now, &self.params).is_some(),
        }
    }

    /// The estimate as the controllers fly it. The horizontal velocity is
    /// the CG's, not the IMU's: the estimator follows the IMU, in the gondola
    /// 0.9 m below the cloudship's CG, and the hull's roll pendulum
    /// (3.6 rad/s) swings it sideways at up to 1 m/s while the CG hardly
    /// moves. Flown on, that swing drove the thrusters at the pendulum's
    /// frequency. EKF2 likewise gives its outputs at the body origin, taking
    /// off the lever arm's ω × r (`output_predictor.cpp`, `_imu_pos_body`,
    /// EKF2_IMU_POS_*). The vertical stays the IMU's, the derivative of the
    /// height flown: the gondola is what meets the ground, and on the
    /// Skyship, whose IMU is 6 m ahead of the CG, a hull rocking in pitch on
    /// its gondola moves the CG up and down while the gondola stays put, and
    /// the landing was never detected.
    fn navigation(&self) -> Navigation {
        let e = &self.estimate;
        let attitude = if e.attitude.coords.iter().all(|c| c.is_finite()) {
            e.attitude
        } else {
            UnitQuaternion::identity()
        };
        let mut lever = attitude.transform_vector(&finite3(e.rates_body).cross(&self.imu_position));
        lever.z = 0.0;
        Navigation {
            attitude,
            position: finite3(e.position_ned),
            velocity: finite3(e.velocity_ned - lever),
            wind_ne: e.wind_ned.map(|w| finite3(w).xy()),
            yaw_rate: self.controller.yaw_rate(),
        }
    }

    /// Home in the local frame and its altitude above mean sea level (the
    /// configured home until one is set).
    fn home_local(&self, frame: &LocalFrame) -> (Vector3<f64>, f64) {
        match self.status.home {
            Some(h) => (
                Vector3::new(
                    f64::from(h.local_ned[0]),
                    f64::from(h.local_ned[1]),
                    f64::from(h.local_ned[2]),
                ),
                h.position.alt_msl_m,
            ),
            None => {
                let h = self.configured_home;
                let local = frame.geodetic_to_ned(&Geodetic::from_degrees(
                    h.lat_deg,
                    h.lon_deg,
                    h.alt_msl_m,
                ));
                (local, h.alt_msl_m)
            }
        }
    }

    /// Commander, guidance and control with a local frame.
    fn fly(
        &mut self,
        now: Duration,
        dt: f64,
        frame: &LocalFrame,
        uplink: &Uplink,
        reports: &mut Vec<Report>,
    ) -> [f32; 16] {
        let nav = self.navigation();
        let (home_local, home_alt) = self.home_local(frame);
        let height = home_local.z - nav.position.z;
        let gains = Gains::from_params(&self.params);
        let plant = *self.controller.plant();
        let brake_accel = 0.25 * self.controller.allocator().main_thrust() / plant.mass_x;
        let situation = self.situation();

        self.failsafes(&nav, &home_local, frame, uplink, &situation);

        let plan = uplink.plans.mission();
        let follow = self
            .follow
            .update(now, self.link_now, dt, home_local.z, &self.params);
        let ctx = Context {
            now,
            nav: &nav,
            frame,
            home: home_local,
            home_alt_msl: home_alt,
            params: &self.params,
            plan,
            rally: uplink.plans.rally(),
            brake_accel,
            yaw_rate_max: gains.yaw_rate_max,
            yaw_accel: self.controller.planned_yaw_accel(0.0),
            airspeed_max: self.controller.airspeed_max(),
            follow,
            hull_length: plant.length,
        };
        if let Some(roi) = self.commander.take_roi() {
            self.guidance.set_roi(roi.map(|p| ctx.point(&p)));
        }
        if let Some((kind, speed)) = self.commander.take_speed() {
            self.guidance.change_speed(kind, speed);
        }
        if let Some(t) = self.commander.take_transition() {
            match t {
                Transition::Hold(target) => {
                    let hold = target.map(|r| Hold {
                        from: nav.position.xy(),
                        target: ctx.point(&r.target),
                        yaw: r
                            .yaw_deg
                            .filter(|y| y.is_finite())
                            .map(|y| f64::from(y).to_radians()),
                        speed: r
                            .speed_mps
                            .filter(|s| s.is_finite() && *s > 0.0)
                            .map(f64::from),
                    });
                    self.guidance.hold(&ctx, hold);
                }
                Transition::Takeoff { alt_msl_m } => self.guidance.takeoff(&ctx, alt_msl_m),
                Transition::Mission(first) => self.guidance.mission_start(&ctx, first),
                Transition::Rtl => self.guidance.rtl(&ctx),
                Transition::Land => self.guidance.land(&ctx),
                Transition::Idle => self.guidance.idle(),
                Transition::External => {
                    self.stick_flight.reset();
                    self.offboard.restart();
                    self.guidance.external();
                }
                Transition::Orbit(request) => {
                    let previous = match self.guidance.task() {
                        Task::Orbit(c) => Some(*c),
                        _ => None,
                    };
                    let (circle, note) = Circle::from_request(&ctx, request, previous);
                    if let Some(note) = note {
                        self.commander.say(MavSeverity::MAV_SEVERITY_WARNING, note);
                    }
                    self.guidance.orbit(circle);
                }
                Transition::Follow => self.guidance.follow(&ctx),
            }
        }
        if !self.commander.armed {
            self.guidance.idle();
        } else if *self.guidance.task() == Task::Idle {
            // Armed with nothing to do: hold (on the ground, that keeps the
            // motors idle until a takeoff).
            self.guidance.hold(&ctx, None);
        }

        let mode = self.commander.mode;
        let sticks = self.sticks().unwrap_or(Sticks::CENTRED);
        let limits = stick_flight::Limits { brake_accel };
        self.events.clear();
        let flight = if mode == Px4Mode::MANUAL {
            Flight::Passthrough(sticks)
        } else if mode.needs_sticks() {
            Flight::Setpoint(Some(self.stick_flight.setpoint(
                mode,
                &sticks,
                &nav,
                &self.params,
                limits,
                dt,
            )))
        } else if mode == Px4Mode::OFFBOARD {
            match self.offboard.last() {
                Some(Offboard::Trajectory(t)) => {
                    Flight::Setpoint(Some(self.offboard.setpoint(&t, &ctx, dt)))
                }
                Some(Offboard::Attitude(a)) => Flight::Direct(a),
                None => Flight::Setpoint(Some(Setpoint::still(nav.position.z))),
            }
        } else {
            Flight::Setpoint(self.guidance.update(&ctx, &mut self.events))
        };
        let mut home_request = self.commander.take_home();
        for e in self.events.drain(..) {
            match e {
                Event::Reached(seq) => reports.push(Report::Reached(seq)),
                Event::TakeoffDone => {
                    if self.commander.mode == Px4Mode::TAKEOFF {
                        // PX4 loiters once a takeoff is done.
                        self.commander.mode = Px4Mode::HOLD;
                        self.commander
                            .say(MavSeverity::MAV_SEVERITY_INFO, "Takeoff complete");
                        self.guidance.hold_after_takeoff(&ctx);
                    }
                }
                Event::Landed => self.commander.touched_down(now),
                Event::SetHome(p) => home_request = Some(p),
            }
        }

        // Whether the flight takes the ship off the ground: a setpoint
        // more than a metre above home or a climb, or thrust from the
        // sticks or an attitude setpoint. On the ground otherwise, the
        // motors idle (PX4 idles them landed until it disarms).
        let task = *self.guidance.task();
        let wants_up = match &flight {
            Flight::Setpoint(sp) => sp.is_some_and(|sp| match sp.vertical {
                Vertical::Down(d) => home_local.z - d > 1.0,
                Vertical::Climb(c) => c > 0.0,
            }),
            Flight::Passthrough(s) => passthrough_thrust(s) > THRUST_IDLE,
            Flight::Direct(a) => a.thrust > 0.0,
        };
        let landing = matches!(task, Task::Land(_) | Task::Return(Return::Land(_)));
        self.commander.update_landed(height, wants_up, landing);
        self.auto_disarm(now);
        // PX4 sets home where the vehicle arms (`HomePosition::update`,
        // on the arming transition), and at the first fix before that.
        if self.commander.armed && (!self.was_armed || self.status.home.is_none()) {
            self.set_home(None);
        }
        self.was_armed = self.commander.armed;
        if let Some(p) = home_request {
            self.set_home(p);
        }

        let flying =
            self.commander.armed && (wants_up || self.commander.landed != LandedState::OnGround);
        let output = match flight {
            Flight::Setpoint(Some(sp)) if flying => {
                Some(self.controller.update(&sp, &nav, &gains, dt))
            }
            Flight::Direct(a) if flying => {
                let heading = if a.yaw.is_finite() {
                    a.yaw
                } else {
                    self.offboard
                        .steered_heading(f64::NAN, a.yaw_rate, nav.heading(), dt)
                        .unwrap_or(f64::NAN)
                };
                Some(
                    self.controller
                        .direct(heading, a.pitch, a.thrust, &nav, &gains, dt),
                )
            }
            Flight::Passthrough(s) if self.commander.armed => {
                self.controller.reset();
                self.status.throttle_pct = (100.0 * passthrough_thrust(&s)) as f32;
                return self.passthrough.controls(&s);
            }
            _ => None,
        };
        match output {
            Some(ControlOutput { allocation, .. }) => {
                self.status.throttle_pct = (100.0 * allocation.thrust_fraction) as f32;
                allocation.controls
            }
            None => {
                self.status.throttle_pct = 0.0;
                self.controller.idle()
            }
        }
    }

    /// Link loss, battery and geofence: each acts once as it begins.
    fn failsafes(
        &mut self,
        nav: &Navigation,
        home: &Vector3<f64>,
        frame: &LocalFrame,
        uplink: &Uplink,
        s: &Situation,
    ) {
        let p = &self.params;
        let c = &mut self.commander;
        let lost = link_lost(
            uplink.gcs_last_heard,
            uplink.link_now,
            f64::from(p.int("COM_DL_LOSS_T")),
        );
        if lost && !c.failsafes.link_lost {
            c.failsafe(
                Action::of_link_loss(p.int("NAV_DLL_ACT")),
                "no connection to the ground station",
                s,
            );
        } else if !lost && c.failsafes.link_lost {
            c.say(
                MavSeverity::MAV_SEVERITY_INFO,
                "Ground station connection regained",
            );
        }
        c.failsafes.link_lost = lost;

        if let Some(r) = self.status.battery.remaining {
            let level = BatteryLevel::of(
                r,
                p.float("BAT_LOW_THR"),
                p.float("BAT_CRIT_THR"),
                p.float("BAT_EMERGEN_THR"),
            );
            if level > self.battery_level {
                let what = match level {
                    BatteryLevel::Low => "low battery level",
                    BatteryLevel::Critical => "critical battery level",
                    _ => "emergency battery level",
                };
                c.failsafe(Action::of_battery(p.int("COM_LOW_BAT_ACT"), level), what, s);
            }
            self.battery_level = level;
            c.failsafes.battery = level;
        }

        let breach = if c.armed && c.landed != LandedState::OnGround && c.fence_enabled {
            fence::check(
                &nav.position,
                home,
                f64::from(p.float("GF_MAX_HOR_DIST")),
                f64::from(p.float("GF_MAX_VER_DIST")),
                uplink.plans.fence(),
                frame,
            )
        } else {
            None
        };
        if let Some(b) = breach
            && self.fence_breach.is_none()
        {
            c.failsafe(Action::of_fence(p.int("GF_ACTION")), b.describe(), s);
        }
        self.fence_breach = breach;
        c.failsafes.fence = breach.is_some();

        // The offboard stream, in OFFBOARD (PX4's mode fallback,
        // `Failsafe::checkModeFallback`).
        let offboard_lost =
            c.mode == Px4Mode::OFFBOARD && self.offboard.current(self.link_now, p).is_none();
        if offboard_lost && !c.failsafes.offboard_lost {
            c.failsafe(
                Action::of_offboard_loss(p.int("COM_OBL_RC_ACT")),
                "no offboard signal",
                s,
            );
        }
        c.failsafes.offboard_lost = offboard_lost;

        // The sticks: lost once they came while armed, unless the mode is
        // excepted (COM_RCL_EXCEPT bits: mission, hold and takeoff,
        // offboard), as PX4's `Failsafe::checkStateAndMode`.
        if !c.armed || s.sticks {
            self.sticks_missing_at_arming = !s.sticks;
        }
        let except = p.int("COM_RCL_EXCEPT");
        let excepted = match c.mode {
            Px4Mode::MISSION => except & 1 != 0,
            Px4Mode::HOLD | Px4Mode::TAKEOFF => except & 2 != 0,
            Px4Mode::OFFBOARD => except & 4 != 0,
            _ => false,
        };
        let sticks_lost = c.armed
            && !s.sticks
            && !self.sticks_missing_at_arming
            && p.int("COM_RC_IN_MODE") != 4
            && !excepted;
        if sticks_lost && !c.failsafes.sticks_lost {
            c.failsafe(
                Action::of_link_loss(p.int("NAV_RCL_ACT")),
                "no manual control input",
                s,
            );
        }
        c.failsafes.sticks_lost = sticks_lost;
    }

    fn fill_status(&mut self, plans: &MissionStore) {
        let e = &self.estimate;
        let st = &mut self.status;
        st.armed = self.commander.armed;
        st.mode = self.commander.mode;
        st.landed = self.commander.landed;
        st.failsafe = self.commander.failsafes.any();
        st.attitude.quaternion = {
            let q = e.attitude;
            [q.w as f32, q.i as f32, q.j as f32, q.k as f32]
        };
        st.attitude.rates = [
            e.rates_body.x as f32,
            e.rates_body.y as f32,
            e.rates_body.z as f32,
        ];
        let velocity = [
            e.velocity_ned.x as f32,
            e.velocity_ned.y as f32,
            e.velocity_ned.z as f32,
        ];
        let home_alt = st
            .home
            .map_or(self.configured_home.alt_msl_m, |h| h.position.alt_msl_m);
        st.global = e
            .global
            .filter(|_| e.health.position_ok)
            .map(|g| GlobalPosition {
                lat_deg: g.lat_deg,
                lon_deg: g.lon_deg,
                alt_msl_m: g.alt_msl_m,
                alt_rel_m: g.alt_msl_m - home_alt,
                velocity_ned: velocity,
            });
        st.local = (e.aligned && e.origin.is_some()).then(|| LocalPosition {
            position_ned: [
                e.position_ned.x as f32,
                e.position_ned.y as f32,
                e.position_ned.z as f32,
            ],
            velocity_ned: velocity,
        });
        let now_us = e.time_us;
        let fresh = |t: Option<u64>| {
            t.is_some_and(|t| now_us.saturating_sub(t) <= SENSOR_FRESH.as_micros() as u64)
        };
        let sensor = |present: bool, healthy: bool| Sensor {
            present,
            enabled: present,
            healthy: present && healthy,
        };
        let h = &e.health;
        let imu = fresh(self.last_imu_us);
        st.health = Health {
            gyro: sensor(true, imu),
            accel: sensor(true, imu),
            mag: sensor(true, h.mag_ok),
            abs_pressure: sensor(true, h.baro_ok),
            diff_pressure: sensor(self.last_pitot_us.is_some(), fresh(self.last_pitot_us)),
            gps: sensor(self.last_gps_us.is_some(), h.gps_ok),
            ahrs: sensor(true, h.attitude_ok && h.position_ok),
            prearm_ok: false,
        };
        st.estimator = estimator_report(e);
        let (seq, state) = self
            .guidance
            .mission_status(plans.mission(), self.commander.mode == Px4Mode::MISSION);
        st.mission_current = seq;
        st.mission_state = state;
        let s = self.situation();
        self.status.health.prearm_ok = prearm_failure(&s).is_none();
        self.status.selectable_modes = Px4Mode::FLOWN
            .iter()
            .enumerate()
            .filter(|(_, m)| missing_requirement(**m, &s).is_none())
            .fold(0, |bits, (i, _)| bits | 1 << i);
        self.status.orbit = match (self.guidance.task(), self.frame) {
            (Task::Orbit(c), Some((_, frame))) if self.commander.mode == Px4Mode::ORBIT => {
                let (home, home_alt) = self.home_local(&frame);
                let g = frame.ned_to_geodetic(&c.centre);
                Some(OrbitStatus {
                    centre: GeoPoint {
                        lat_deg: g.lat_deg(),
                        lon_deg: g.lon_deg(),
                        alt_msl_m: home_alt + (home.z - c.centre.z),
                    },
                    radius_m: (if c.clockwise { c.radius } else { -c.radius }) as f32,
                })
            }
            _ => None,
        };
    }
}

/// ESTIMATOR_STATUS's view of the estimate, as PX4's EKF2 fills
/// `estimator_status` (`Ekf::get_ekf_soln_status`: the predicted horizontal
/// position flags are the present ones; the test ratios of the latest
/// measurement of each aiding source; accuracies 1-σ).
fn estimator_report(e: &Estimate) -> EstimatorReport {
    let h = &e.health;
    let f = &e.fusion;
    let ratio = |s: &FusionStatus| s.test_ratio as f32;
    EstimatorReport {
        attitude: h.attitude_ok,
        velocity_horiz: h.velocity_ok,
        velocity_vert: h.velocity_ok,
        pos_horiz_rel: h.position_ok,
        pos_horiz_abs: h.position_ok && e.global.is_some(),
        pos_vert_abs: e.aligned && h.baro_ok,
        const_pos_mode: e.aligned && !h.velocity_ok,
        gps_glitch: f.gps_position.test_ratio > 1.0,
        vel_ratio: ratio(&f.gps_velocity),
        pos_horiz_ratio: ratio(&f.gps_position),
        pos_vert_ratio: ratio(&f.baro).max(ratio(&f.gps_height)),
        mag_ratio: ratio(&f.mag_heading),
        tas_ratio: ratio(&f.airspeed),
        pos_horiz_accuracy: e.position_std_m.xy().norm() as f32,
        pos_vert_accuracy: e.position_std_m.z as f32,
    }
}

impl Commander for Pilot {
    fn request(&mut self, request: Request) -> Outcome {
        let s = self.situation();
        let outcome = self.commander.request(request, &s);
        // Mode and arming changes show in the next heartbeat already.
        self.status.armed = self.commander.armed;
        self.status.mode = self.commander.mode;
        outcome
    }

    fn input(&mut self, link_now: Duration, input: Input) {
        self.link_now = self.link_now.max(link_now);
        match input {
            Input::Offboard(setpoint) => self.offboard.sample(link_now, setpoint),
            Input::Sticks(sticks) => self.manual.sample(link_now, sticks, &self.params),
            Input::Target(fix) => {
                // Taken into the local frame as it comes; the estimate runs
                // on the simulated time of the last period.
                let Some((_, frame)) = self.frame else { return };
                let (home, home_alt) = self.home_local(&frame);
                let position = super::guidance::local_point(
                    &frame,
                    home.z,
                    home_alt,
                    &GeoPoint {
                        lat_deg: fix.lat_deg,
                        lon_deg: fix.lon_deg,
                        alt_msl_m: fix.alt_msl_m,
                    },
                );
                let now = self.last_update.unwrap_or_default();
                self.follow
                    .report(now, link_now, position, &fix, &self.params);
            }
        }
    }
}

/// The estimator's configuration: its defaults, and what the parameters
/// set. Read once, when the pilot starts: PX4 too needs a reboot for
/// EKF2_HGT_REF.
fn estimator_config(params: &Params) -> EstimatorConfig {
    let height_reference = match params.int("EKF2_HGT_REF") {
        0 => HeightReference::Baro,
        // The table's range leaves 1 only.
        _ => HeightReference::Gps,
    };
    EstimatorConfig {
        height_reference,
        ..EstimatorConfig::default()
    }
}

fn fix_type(v: u8) -> GpsFixType {
    use GpsFixType::*;
    match v {
        1 => GPS_FIX_TYPE_NO_FIX,
        2 => GPS_FIX_TYPE_2D_FIX,
        3 => GPS_FIX_TYPE_3D_FIX,
        4 => GPS_FIX_TYPE_DGPS,
        5 => GPS_FIX_TYPE_RTK_FLOAT,
        6 => GPS_FIX_TYPE_RTK_FIXED,
        7 => GPS_FIX_TYPE_STATIC,
        8 => GPS_FIX_TYPE_PPP,
        _ => GPS_FIX_TYPE_NO_GPS,
    }
}

/// MANUAL's collective thrust from the throttle stick, 0 to 1 (PX4's
/// airship: (throttle + 1)/2).
fn passthrough_thrust(s: &Sticks) -> f64 {
    let t = if s.throttle.is_finite() {
        s.throttle
    } else {
        -1.0
    };
    0.5 * (t.clamp(-1.0, 1.0) + 1.0)
}

fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

fn finite3(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(finite(v.x), finite(v.y), finite(v.z))
}

#[cfg(test)]
mod tests {
    use super::super::params::Value;
    use super::*;

    #[test]
    fn ekf2_hgt_ref_chooses_the_height_reference() {
        let mut params = Params::default();
        let reference = |p: &Params| estimator_config(p).height_reference;
        assert_eq!(reference(&params), HeightReference::Baro);
        params.set("EKF2_HGT_REF", Value::Int(1)).expect("in range");
        assert_eq!(reference(&params), HeightReference::Gps);
        assert!(params.set("EKF2_HGT_REF", Value::Int(2)).is_err());
    }
}

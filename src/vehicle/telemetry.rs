//! Telemetry: the streams a ground station reads, at PX4's default rates
//! for the link's mode. The GCS link is PX4's "normal" mode and the API
//! link its "onboard" mode (`px4-rc.mavlink` starts them so), with the
//! rates of `Mavlink::configure_streams_to_default` in PX4's
//! `mavlink_main.cpp`. MAV_CMD_SET_MESSAGE_INTERVAL changes a stream's rate
//! on the link it came in on; HEARTBEAT goes out once a second on every
//! link.
// Input from files and the network reaches this module: no unwrap, expect,
// panic or unchecked indexing outside its tests (issue 18).
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::indexing_slicing,
        clippy::panic
    )
)]

use std::time::Duration;

use mavlink::MessageData;
use mavlink::dialects::common::{
    ALTITUDE_DATA, ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA, AVAILABLE_MODES_MONITOR_DATA,
    BATTERY_STATUS_DATA, CURRENT_MODE_DATA, ESTIMATOR_STATUS_DATA, EXTENDED_SYS_STATE_DATA,
    GLOBAL_POSITION_INT_DATA, GPS_RAW_INT_DATA, HEARTBEAT_DATA, HIGHRES_IMU_DATA,
    HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA, MISSION_CURRENT_DATA, MavBatteryChargeState,
    MavBatteryFault, MavBatteryFunction, MavBatteryMode, MavBatteryType, MavFrame, MavLandedState,
    MavMessage, MavResult, MavSysStatusSensor, MavSysStatusSensorExtended, MavVtolState,
    ORBIT_EXECUTION_STATUS_DATA, SYS_STATUS_DATA, SYSTEM_TIME_DATA, VFR_HUD_DATA, VIBRATION_DATA,
};

use super::identity::heartbeat;
use super::{Outgoing, mission_protocol, modes, sensor_telemetry};
use crate::autopilot::params::Params;
use crate::autopilot::plan::MissionStore;
use crate::autopilot::{Home, LandedState, Px4Mode, VehicleStatus};

/// Which of PX4's MAVLink modes a link follows for its default rates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamProfile {
    /// A ground station (QGroundControl on UDP 14550).
    Normal,
    /// An API or companion computer (MAVSDK on UDP 14540).
    Onboard,
}

/// The telemetry streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    SysStatus,
    ExtendedSysState,
    Attitude,
    AttitudeQuaternion,
    GlobalPositionInt,
    LocalPositionNed,
    GpsRawInt,
    VfrHud,
    HomePosition,
    BatteryStatus,
    MissionCurrent,
    Altitude,
    CurrentMode,
    AvailableModesMonitor,
    OrbitExecutionStatus,
    HighresImu,
    EstimatorStatus,
    Vibration,
    SystemTime,
}

impl Stream {
    pub const ALL: [Stream; 19] = [
        Stream::SysStatus,
        Stream::ExtendedSysState,
        Stream::Attitude,
        Stream::AttitudeQuaternion,
        Stream::GlobalPositionInt,
        Stream::LocalPositionNed,
        Stream::GpsRawInt,
        Stream::VfrHud,
        Stream::HomePosition,
        Stream::BatteryStatus,
        Stream::MissionCurrent,
        Stream::Altitude,
        Stream::CurrentMode,
        Stream::AvailableModesMonitor,
        Stream::OrbitExecutionStatus,
        Stream::HighresImu,
        Stream::EstimatorStatus,
        Stream::Vibration,
        Stream::SystemTime,
    ];

    pub fn message_id(self) -> u32 {
        match self {
            Stream::SysStatus => SYS_STATUS_DATA::ID,
            Stream::ExtendedSysState => EXTENDED_SYS_STATE_DATA::ID,
            Stream::Attitude => ATTITUDE_DATA::ID,
            Stream::AttitudeQuaternion => ATTITUDE_QUATERNION_DATA::ID,
            Stream::GlobalPositionInt => GLOBAL_POSITION_INT_DATA::ID,
            Stream::LocalPositionNed => LOCAL_POSITION_NED_DATA::ID,
            Stream::GpsRawInt => GPS_RAW_INT_DATA::ID,
            Stream::VfrHud => VFR_HUD_DATA::ID,
            Stream::HomePosition => HOME_POSITION_DATA::ID,
            Stream::BatteryStatus => BATTERY_STATUS_DATA::ID,
            Stream::MissionCurrent => MISSION_CURRENT_DATA::ID,
            Stream::Altitude => ALTITUDE_DATA::ID,
            Stream::CurrentMode => CURRENT_MODE_DATA::ID,
            Stream::AvailableModesMonitor => AVAILABLE_MODES_MONITOR_DATA::ID,
            Stream::OrbitExecutionStatus => ORBIT_EXECUTION_STATUS_DATA::ID,
            Stream::HighresImu => HIGHRES_IMU_DATA::ID,
            Stream::EstimatorStatus => ESTIMATOR_STATUS_DATA::ID,
            Stream::Vibration => VIBRATION_DATA::ID,
            Stream::SystemTime => SYSTEM_TIME_DATA::ID,
        }
    }

    pub fn from_message_id(id: u32) -> Option<Self> {
        Stream::ALL.into_iter().find(|s| s.message_id() == id)
    }

    /// PX4's default rate in Hz (`configure_streams_to_default`, modes
    /// MAVLINK_MODE_NORMAL and MAVLINK_MODE_ONBOARD). MISSION_CURRENT is not
    /// a PX4 stream: its mission manager sends it at 1 Hz
    /// (`_slow_rate_limiter`) and whenever it changes, as here. PX4's onboard
    /// GPS_RAW_INT is "unlimited", one per GPS fix: 10 Hz, the simulated
    /// receiver's rate. 0: off by default (HIGHRES_IMU and SYSTEM_TIME are
    /// onboard streams only), until SET_MESSAGE_INTERVAL asks for them.
    pub fn default_rate_hz(self, profile: StreamProfile) -> f32 {
        use StreamProfile::*;
        match (self, profile) {
            (Stream::SysStatus, Normal) => 1.0,
            (Stream::SysStatus, Onboard) => 5.0,
            (Stream::ExtendedSysState, Normal) => 1.0,
            (Stream::ExtendedSysState, Onboard) => 5.0,
            (Stream::Attitude, Normal) => 15.0,
            (Stream::Attitude, Onboard) => 100.0,
            (Stream::AttitudeQuaternion, Normal) => 10.0,
            (Stream::AttitudeQuaternion, Onboard) => 50.0,
            (Stream::GlobalPositionInt, Normal) => 5.0,
            (Stream::GlobalPositionInt, Onboard) => 50.0,
            (Stream::LocalPositionNed, Normal) => 1.0,
            (Stream::LocalPositionNed, Onboard) => 30.0,
            (Stream::GpsRawInt, Normal) => 5.0,
            (Stream::GpsRawInt, Onboard) => 10.0,
            (Stream::VfrHud, Normal) => 4.0,
            (Stream::VfrHud, Onboard) => 10.0,
            (Stream::HomePosition, _) => 0.5,
            (Stream::BatteryStatus, _) => 0.5,
            (Stream::MissionCurrent, _) => 1.0,
            (Stream::Altitude, Normal) => 1.0,
            (Stream::Altitude, Onboard) => 10.0,
            // CURRENT_MODE also goes out at once when the mode changes, and
            // AVAILABLE_MODES_MONITOR only once the selectable modes changed
            // (PX4 sends it only after such an update).
            (Stream::CurrentMode, _) => 0.5,
            (Stream::AvailableModesMonitor, _) => 0.3,
            // Only while orbiting.
            (Stream::OrbitExecutionStatus, Normal) => 2.0,
            (Stream::OrbitExecutionStatus, Onboard) => 5.0,
            (Stream::HighresImu, Normal) => 0.0,
            (Stream::HighresImu, Onboard) => 50.0,
            (Stream::EstimatorStatus, Normal) => 0.5,
            (Stream::EstimatorStatus, Onboard) => 1.0,
            (Stream::Vibration, Normal) => 0.1,
            (Stream::Vibration, Onboard) => 0.5,
            (Stream::SystemTime, Normal) => 0.0,
            (Stream::SystemTime, Onboard) => 1.0,
        }
    }

    /// `None`: off by default.
    fn default_interval(self, profile: StreamProfile) -> Option<Duration> {
        let rate = self.default_rate_hz(profile);
        (rate > 0.0).then(|| Duration::from_secs_f32(1.0 / rate))
    }
}
const HEARTBEAT_INTERVAL: Duration = Duration::from_secs(1);
/// Intervals below this many µs fit MESSAGE_INTERVAL's int32 (2^31 as f32).
const MAX_INTERVAL_US: f32 = 2_147_483_648.0;

#[derive(Debug)]
struct LinkStreams {
    profile: StreamProfile,
    /// `None`: the stream is off.
    interval: [Option<Duration>; Stream::ALL.len()],
    due: [Duration; Stream::ALL.len()],
    heartbeat_due: Duration,
    /// MISSION_CURRENT and HOME_POSITION as last sent: a change goes out at
    /// once, not at the next 1 or 0.5 Hz slot.
    mission_sent: Option<(u16, u8, u32)>,
    home_sent: Option<Home>,
    mode_sent: Option<Px4Mode>,
    /// The sensor time of the last HIGHRES_IMU sent (its `fields_updated`
    /// flags what came since).
    imu_sent_us: Option<u64>,
}

impl LinkStreams {
    fn new(profile: StreamProfile) -> Self {
        LinkStreams {
            profile,
            interval: Stream::ALL.map(|s| s.default_interval(profile)),
            due: [Duration::ZERO; Stream::ALL.len()],
            heartbeat_due: Duration::ZERO,
            mission_sent: None,
            home_sent: None,
            mode_sent: None,
            imu_sent_us: None,
        }
    }
}
/// The streams of every link.
#[derive(Debug)]
pub struct Telemetry {
    links: Vec<LinkStreams>,
    /// The selectable modes as last seen, and AVAILABLE_MODES_MONITOR's
    /// `seq`, which counts their changes (0: none yet).
    selectable_modes: Option<u32>,
    modes_seq: u8,
    /// The Unix time now, µs (0: unknown), for SYSTEM_TIME.
    unix_us: u64,
}

impl Telemetry {
    pub fn new(links: &[StreamProfile]) -> Self {
        Telemetry {
            links: links.iter().map(|&p| LinkStreams::new(p)).collect(),
            selectable_modes: None,
            modes_seq: 0,
            unix_us: 0,
        }
    }

    /// The Unix time now, µs (the daemon's wall clock).
    pub fn set_unix_time(&mut self, unix_us: u64) {
        self.unix_us = unix_us;
    }

    pub fn unix_us(&self) -> u64 {
        self.unix_us
    }

    /// AVAILABLE_MODES_MONITOR's seq: how often the selectable modes
    /// changed (0: never).
    pub fn modes_seq(&self) -> u8 {
        self.modes_seq
    }

    /// The interval of a stream on a link; `None` when it is off.
    pub fn interval(&self, link: usize, stream: Stream) -> Option<Duration> {
        self.links
            .get(link)
            .and_then(|l| l.interval.get(stream as usize).copied())
            .flatten()
    }

    /// The streams and heartbeats due at `now`.
    pub fn tick(
        &mut self,
        now: Duration,
        vehicle: &VehicleStatus,
        params: &Params,
        store: &MissionStore,
        out: &mut Vec<Outgoing>,
    ) {
        match self.selectable_modes {
            Some(m) if m != vehicle.selectable_modes => {
                self.modes_seq = self.modes_seq.wrapping_add(1).max(1);
            }
            _ => {}
        }
        self.selectable_modes = Some(vehicle.selectable_modes);
        let modes_seq = self.modes_seq;
        for (link, streams) in self.links.iter_mut().enumerate() {
            if now >= streams.heartbeat_due {
                out.push(Outgoing::to(link, heartbeat(vehicle)));
                streams.heartbeat_due = next_due(streams.heartbeat_due, HEARTBEAT_INTERVAL, now);
            }
            let mission = (
                vehicle.mission_current,
                vehicle.mission_state as u8,
                store.mission().id,
            );
            for (stream, (slot, due)) in Stream::ALL
                .into_iter()
                .zip(streams.interval.iter().zip(streams.due.iter_mut()))
            {
                let Some(interval) = *slot else {
                    continue;
                };
                let changed = match stream {
                    Stream::MissionCurrent => streams.mission_sent != Some(mission),
                    Stream::HomePosition => streams.home_sent != vehicle.home,
                    Stream::CurrentMode => streams.mode_sent != Some(vehicle.mode),
                    _ => false,
                };
                if now < *due && !changed {
                    continue;
                }
                let source = Source {
                    vehicle,
                    params,
                    store,
                    modes_seq,
                    imu_since_us: streams.imu_sent_us,
                    unix_us: self.unix_us,
                };
                if let Some(message) = build(stream, now, &source) {
                    out.push(Outgoing::to(link, message));
                    match stream {
                        Stream::MissionCurrent => streams.mission_sent = Some(mission),
                        Stream::HomePosition => streams.home_sent = vehicle.home,
                        Stream::CurrentMode => streams.mode_sent = Some(vehicle.mode),
                        Stream::HighresImu => streams.imu_sent_us = Some(vehicle.imu.time_us),
                        _ => {}
                    }
                }
                *due = next_due(*due, interval, now);
            }
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL param2 for one stream on one link, as
    /// the command defines it: −1 off, 0 the default rate, else the
    /// interval in µs. PX4 keeps a stream's interval in a C `int` of µs
    /// (`Mavlink::configure_stream`), and MESSAGE_INTERVAL reports it in an
    /// int32, so intervals up to i32::MAX µs (35.8 min) are taken. Other
    /// negative values (which PX4 takes for "off"), larger ones and
    /// non-numbers are refused with MAV_RESULT_FAILED, PX4's answer to a
    /// refused interval (`MavlinkReceiver::set_message_interval`), so that
    /// a wrong value cannot silently stop a stream.
    pub fn set_interval(&mut self, link: usize, stream: Stream, interval_us: f32) -> MavResult {
        let Some(streams) = self.links.get_mut(link) else {
            return MavResult::MAV_RESULT_FAILED;
        };
        let i = stream as usize;
        let interval = match interval_us {
            -1.0 => None,
            0.0 => stream.default_interval(streams.profile),
            v if v > 0.0 && v < MAX_INTERVAL_US => Some(Duration::from_micros(v.round() as u64)),
            _ => return MavResult::MAV_RESULT_FAILED,
        };
        if let (Some(slot), Some(due)) = (streams.interval.get_mut(i), streams.due.get_mut(i)) {
            *slot = interval;
            *due = Duration::ZERO;
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// MESSAGE_INTERVAL.interval_us of message `id` on a link: -1 off, 0
    /// not available.
    pub fn message_interval_us(&self, link: usize, id: u32) -> i32 {
        match Stream::from_message_id(id) {
            Some(s) => match self
                .links
                .get(link)
                .and_then(|l| l.interval.get(s as usize))
            {
                Some(Some(d)) => i32::try_from(d.as_micros()).unwrap_or(i32::MAX),
                _ => -1,
            },
            None if id == HEARTBEAT_DATA::ID => HEARTBEAT_INTERVAL.as_micros() as i32,
            // "0 if the message is not available".
            None => 0,
        }
    }
}

/// The next due time of a periodic message just sent: one interval on, or
/// one interval from now if the caller fell behind (no bursts to catch up).
fn next_due(due: Duration, interval: Duration, now: Duration) -> Duration {
    let next = due + interval;
    if next <= now { now + interval } else { next }
}
fn time_boot_ms(now: Duration) -> u32 {
    now.as_millis() as u32
}

fn deg_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// A stream's message, or `None` when there is nothing to say yet (no
/// position estimate, no home).
/// What the streams are built from.
#[derive(Debug, Clone, Copy)]
pub struct Source<'a> {
    pub vehicle: &'a VehicleStatus,
    pub params: &'a Params,
    pub store: &'a MissionStore,
    /// AVAILABLE_MODES_MONITOR's seq; 0 until the modes changed.
    pub modes_seq: u8,
    /// HIGHRES_IMU flags the sensor groups that came after this (µs);
    /// `None`: every group received.
    pub imu_since_us: Option<u64>,
    /// The Unix time, µs (0: unknown).
    pub unix_us: u64,
}

pub fn build(stream: Stream, now: Duration, source: &Source) -> Option<MavMessage> {
    let Source {
        vehicle: v,
        params,
        store,
        modes_seq,
        imu_since_us,
        unix_us,
    } = *source;
    let velocity = v
        .global
        .map(|g| g.velocity_ned)
        .or(v.local.map(|l| l.velocity_ned));
    Some(match stream {
        Stream::SysStatus => sys_status(v),
        Stream::ExtendedSysState => MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: landed_state(v.landed),
        }),
        Stream::Attitude => {
            let [roll, pitch, yaw] = v.attitude.euler();
            let [rollspeed, pitchspeed, yawspeed] = v.attitude.rates;
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: time_boot_ms(now),
                roll,
                pitch,
                yaw,
                rollspeed,
                pitchspeed,
                yawspeed,
            })
        }
        Stream::AttitudeQuaternion => {
            let [q1, q2, q3, q4] = v.attitude.quaternion;
            let [rollspeed, pitchspeed, yawspeed] = v.attitude.rates;
            MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
                time_boot_ms: time_boot_ms(now),
                q1,
                q2,
                q3,
                q4,
                rollspeed,
                pitchspeed,
                yawspeed,
                repr_offset_q: [0.0; 4],
            })
        }
        Stream::GlobalPositionInt => {
            let g = v.global?;
            let cm_s = |x: f32| (x * 100.0).round() as i16;
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: time_boot_ms(now),
                lat: deg_e7(g.lat_deg),
                lon: deg_e7(g.lon_deg),
                alt: (g.alt_msl_m * 1000.0).round() as i32,
                relative_alt: (g.alt_rel_m * 1000.0).round() as i32,
                vx: cm_s(g.velocity_ned[0]),
                vy: cm_s(g.velocity_ned[1]),
                vz: cm_s(g.velocity_ned[2]),
                hdg: ((v.attitude.heading_deg() * 100.0).round() as u16) % 36000,
            })
        }
        Stream::LocalPositionNed => {
            let l = v.local?;
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: time_boot_ms(now),
                x: l.position_ned[0],
                y: l.position_ned[1],
                z: l.position_ned[2],
                vx: l.velocity_ned[0],
                vy: l.velocity_ned[1],
                vz: l.velocity_ned[2],
            })
        }
        Stream::GpsRawInt => {
            let gps = &v.gps;
            // UINT16_MAX: unknown.
            let cm = |m: f32| {
                if m.is_finite() {
                    (m * 100.0).round() as u16
                } else {
                    u16::MAX
                }
            };
            let mm = |m: f32| {
                if m.is_finite() {
                    (m * 1000.0).round() as u32
                } else {
                    0
                }
            };
            MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: now.as_micros() as u64,
                lat: deg_e7(gps.lat_deg),
                lon: deg_e7(gps.lon_deg),
                alt: (gps.alt_msl_m * 1000.0).round() as i32,
                eph: cm(gps.eph_m),
                epv: cm(gps.epv_m),
                vel: cm(gps.speed_mps),
                cog: gps
                    .course_deg
                    .map_or(u16::MAX, |c| (c * 100.0).round() as u16 % 36000),
                fix_type: gps.fix_type,
                satellites_visible: gps.satellites,
                // The simulated world's geoid is its ellipsoid (no geoid
                // model), so the separation is zero, as in PX4's own SITL
                // (`SensorGpsSim`: altitude_ellipsoid_m = altitude).
                alt_ellipsoid: (gps.alt_msl_m * 1000.0).round() as i32,
                h_acc: mm(gps.eph_m),
                v_acc: mm(gps.epv_m),
                // Unknown: 0 (GPS_RAW_INT's "0 if unknown"); no GPS yaw.
                vel_acc: 0,
                hdg_acc: 0,
                yaw: 0,
            })
        }
        Stream::VfrHud => {
            let [vn, ve, vd] = velocity.unwrap_or([0.0; 3]);
            let alt = match (v.global, v.local) {
                (Some(g), _) => g.alt_msl_m as f32,
                (None, Some(l)) => -l.position_ned[2],
                (None, None) => 0.0,
            };
            MavMessage::VFR_HUD(VFR_HUD_DATA {
                airspeed: v.airspeed_mps,
                groundspeed: vn.hypot(ve),
                alt,
                climb: -vd,
                heading: v.attitude.heading_deg().round() as i16 % 360,
                throttle: v.throttle_pct.clamp(0.0, 100.0).round() as u16,
            })
        }
        Stream::HomePosition => {
            let home = v.home?;
            let [x, y, z] = home.local_ned;
            MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                latitude: deg_e7(home.position.lat_deg),
                longitude: deg_e7(home.position.lon_deg),
                altitude: (home.position.alt_msl_m * 1000.0).round() as i32,
                x,
                y,
                z,
                q: [1.0, 0.0, 0.0, 0.0],
                approach_x: 0.0,
                approach_y: 0.0,
                approach_z: 0.0,
                time_usec: now.as_micros() as u64,
            })
        }
        Stream::BatteryStatus => battery_status(v, params),
        Stream::MissionCurrent => mission_protocol::mission_current(v.mission_current, v, store),
        Stream::CurrentMode => modes::current_mode(v.mode, v.mode),
        Stream::AvailableModesMonitor => {
            if modes_seq == 0 {
                return None;
            }
            MavMessage::AVAILABLE_MODES_MONITOR(AVAILABLE_MODES_MONITOR_DATA { seq: modes_seq })
        }
        Stream::OrbitExecutionStatus => {
            let o = v.orbit?;
            MavMessage::ORBIT_EXECUTION_STATUS(ORBIT_EXECUTION_STATUS_DATA {
                time_usec: now.as_micros() as u64,
                radius: o.radius_m,
                frame: MavFrame::MAV_FRAME_GLOBAL,
                x: deg_e7(o.centre.lat_deg),
                y: deg_e7(o.centre.lon_deg),
                z: o.centre.alt_msl_m as f32,
            })
        }
        Stream::HighresImu => return sensor_telemetry::highres_imu(v, imu_since_us),
        Stream::EstimatorStatus => sensor_telemetry::estimator_status(v),
        Stream::Vibration => sensor_telemetry::vibration(v),
        Stream::SystemTime => sensor_telemetry::system_time(unix_us, time_boot_ms(now)),
        Stream::Altitude => {
            let g = v.global?;
            MavMessage::ALTITUDE(ALTITUDE_DATA {
                time_usec: now.as_micros() as u64,
                altitude_monotonic: g.alt_msl_m as f32,
                altitude_amsl: g.alt_msl_m as f32,
                altitude_local: v.local.map_or(f32::NAN, |l| -l.position_ned[2]),
                altitude_relative: g.alt_rel_m as f32,
                altitude_terrain: f32::NAN,
                bottom_clearance: f32::NAN,
            })
        }
    })
}

fn landed_state(landed: LandedState) -> MavLandedState {
    match landed {
        LandedState::OnGround => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
        LandedState::Takeoff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
        LandedState::InAir => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        LandedState::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
    }
}

fn sys_status(v: &VehicleStatus) -> MavMessage {
    use MavSysStatusSensor as S;
    let h = &v.health;
    let groups = [
        (h.gyro, S::MAV_SYS_STATUS_SENSOR_3D_GYRO),
        (h.accel, S::MAV_SYS_STATUS_SENSOR_3D_ACCEL),
        (h.mag, S::MAV_SYS_STATUS_SENSOR_3D_MAG),
        (h.abs_pressure, S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
        (
            h.diff_pressure,
            S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE,
        ),
        (h.gps, S::MAV_SYS_STATUS_SENSOR_GPS),
        (h.ahrs, S::MAV_SYS_STATUS_AHRS),
    ];
    let mut present = S::MAV_SYS_STATUS_PREARM_CHECK;
    let mut enabled = S::MAV_SYS_STATUS_PREARM_CHECK;
    let mut health = S::empty();
    for (sensor, bit) in groups {
        present.set(bit, sensor.present);
        enabled.set(bit, sensor.enabled);
        health.set(bit, sensor.healthy);
    }
    // MAVSDK's is_armable reads this health bit only; "always healthy when
    // armed" (MAV_SYS_STATUS_PREARM_CHECK).
    health.set(S::MAV_SYS_STATUS_PREARM_CHECK, h.prearm_ok || v.armed);
    let b = &v.battery;
    // Every field set: a bitflags type's `Default` in rust-mavlink is its
    // first flag (MAV_SYS_STATUS_RECOVERY_SYSTEM for the extended sets),
    // not the empty set.
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: enabled,
        onboard_control_sensors_health: health,
        // No CPU load measured, no link errors counted here.
        load: 0,
        voltage_battery: (b.voltage_v * 1000.0).round() as u16,
        current_battery: b.current_a.map_or(-1, |a| (a * 100.0).round() as i16),
        drop_rate_comm: 0,
        errors_comm: 0,
        errors_count1: 0,
        errors_count2: 0,
        errors_count3: 0,
        errors_count4: 0,
        battery_remaining: b.remaining.map_or(-1, |r| (r * 100.0).round() as i8),
        // No recovery system, leak sensor or third IMU.
        onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
    })
}

fn battery_status(v: &VehicleStatus, params: &Params) -> MavMessage {
    let b = &v.battery;
    // Unused cells are UINT16_MAX. MAVSDK reads the battery voltage from
    // voltages[0] (`process_battery_status`), so the total goes there.
    let mut voltages = [u16::MAX; 10];
    voltages[0] = (b.voltage_v * 1000.0).round() as u16;
    let charge_state = match b.remaining {
        None => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_UNDEFINED,
        Some(r) if r <= params.float("BAT_EMERGEN_THR") => {
            MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_EMERGENCY
        }
        Some(r) if r <= params.float("BAT_CRIT_THR") => {
            MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL
        }
        Some(r) if r <= params.float("BAT_LOW_THR") => {
            MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW
        }
        Some(_) => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
    };
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: b.consumed_mah.round() as i32,
        // hJ.
        energy_consumed: (b.energy_consumed_j / 100.0).round() as i32,
        temperature: i16::MAX,
        voltages,
        current_battery: b.current_a.map_or(-1, |a| (a * 100.0).round() as i16),
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        battery_remaining: b.remaining.map_or(-1, |r| (r * 100.0).round() as i8),
        // 0: not estimated.
        time_remaining: 0,
        charge_state,
        // Cells 11 to 14: none (0 is "not sent" for the extension).
        voltages_ext: [0; 4],
        mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
        // The simulated pack has no fault (rust-mavlink's `Default` would
        // be DEEP_DISCHARGE, its first flag).
        fault_bitmask: MavBatteryFault::empty(),
    })
}

// The older request commands are deprecated, but MAVSDK still sends them.
#[allow(deprecated)]
#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::{Battery, Sensor};
    use crate::vehicle::identity::firmware_version;
    use crate::vehicle::testing::*;
    use crate::vehicle::{Identity, Route};
    use MavCmd::*;
    use MavResult::*;
    use mavlink::dialects::common::{
        AUTOPILOT_VERSION_DATA, MESSAGE_INTERVAL_DATA, MavProtocolCapability, STATUSTEXT_DATA,
    };
    use mavlink::dialects::common::{MavCmd, MissionState};

    #[test]
    fn default_rates_follow_px4_normal_and_onboard_modes() {
        let mut h = Harness::new();
        let out = h.run(Duration::from_secs(10));
        // These two say something only once there is something to say.
        let conditional = [Stream::AvailableModesMonitor, Stream::OrbitExecutionStatus];
        for stream in Stream::ALL.into_iter().filter(|s| !conditional.contains(s)) {
            for (link, profile) in [(0, StreamProfile::Normal), (1, StreamProfile::Onboard)] {
                let expected = stream.default_rate_hz(profile) * 10.0;
                let got = count(&out, link, stream.message_id()) as f32;
                assert!(
                    (got - expected).abs() <= 1.0,
                    "{stream:?} {profile:?}: {got} in 10 s, expected {expected}"
                );
            }
        }
        // The two headline numbers, from PX4's mavlink_main.cpp.
        assert_eq!(count(&out, 0, ATTITUDE_DATA::ID), 150);
        assert_eq!(count(&out, 1, GLOBAL_POSITION_INT_DATA::ID), 500);
    }

    #[test]
    fn mode_streams_follow_the_mode_the_choice_and_the_orbit() {
        let mut h = Harness::new();
        h.vehicle.selectable_modes = 0b1;
        let quiet = h.run(Duration::from_secs(5));
        assert_eq!(count(&quiet, 0, AVAILABLE_MODES_MONITOR_DATA::ID), 0);
        assert_eq!(count(&quiet, 0, ORBIT_EXECUTION_STATUS_DATA::ID), 0);

        // A mode becomes selectable (sticks came): the monitor's seq moves
        // and it goes out at 0.3 Hz; the mode change goes out at once.
        h.vehicle.selectable_modes = 0b11;
        h.vehicle.mode = Px4Mode::ORBIT;
        h.vehicle.orbit = Some(crate::autopilot::OrbitStatus {
            centre: HOME,
            radius_m: -15.0,
        });
        let out = h.tick();
        let MavMessage::CURRENT_MODE(c) = first(&out, CURRENT_MODE_DATA::ID) else {
            unreachable!()
        };
        assert_eq!(
            (c.custom_mode, c.standard_mode),
            (
                Px4Mode::ORBIT.custom_mode(),
                mavlink::dialects::common::MavStandardMode::MAV_STANDARD_MODE_ORBIT
            )
        );
        let out = h.run(Duration::from_secs(10));
        assert_eq!(count(&out, 0, AVAILABLE_MODES_MONITOR_DATA::ID), 3);
        let MavMessage::AVAILABLE_MODES_MONITOR(m) = first(&out, AVAILABLE_MODES_MONITOR_DATA::ID)
        else {
            unreachable!()
        };
        assert_eq!(m.seq, 1);
        assert_eq!(count(&out, 1, ORBIT_EXECUTION_STATUS_DATA::ID), 50);
        let MavMessage::ORBIT_EXECUTION_STATUS(o) = first(&out, ORBIT_EXECUTION_STATUS_DATA::ID)
        else {
            unreachable!()
        };
        assert_eq!((o.radius, o.x, o.z), (-15.0, 473_977_420, 488.0));
    }

    #[test]
    fn streams_without_data_stay_quiet_and_home_goes_out_when_set() {
        let mut h = Harness::new();
        h.vehicle = VehicleStatus::default();
        let out = h.run(Duration::from_secs(3));
        for id in [
            GLOBAL_POSITION_INT_DATA::ID,
            LOCAL_POSITION_NED_DATA::ID,
            HOME_POSITION_DATA::ID,
            ALTITUDE_DATA::ID,
        ] {
            assert_eq!(count(&out, 0, id) + count(&out, 1, id), 0, "{id}");
        }
        assert_eq!(count(&out, 0, SYS_STATUS_DATA::ID), 3);
        let ack = only_ack(&h.long(
            API,
            MAV_CMD_REQUEST_MESSAGE,
            [HOME_POSITION_DATA::ID as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        assert_eq!(ack.result, MAV_RESULT_TEMPORARILY_REJECTED);

        // Home appears between two 0.5 Hz slots: sent at once, on both links.
        h.vehicle.home = flying().home;
        let out = h.tick();
        assert_eq!(
            (
                count(&out, 0, HOME_POSITION_DATA::ID),
                count(&out, 1, HOME_POSITION_DATA::ID)
            ),
            (1, 1)
        );
        let MavMessage::HOME_POSITION(home) = first(&out, HOME_POSITION_DATA::ID) else {
            unreachable!()
        };
        assert_eq!(
            (home.latitude, home.longitude, home.altitude),
            (473_977_420, 85_455_940, 488_000)
        );
        assert!(h.tick().is_empty());
    }

    #[test]
    fn mission_current_goes_out_when_it_changes() {
        let mut h = Harness::new();
        let out = h.tick();
        assert_eq!(count(&out, 0, MISSION_CURRENT_DATA::ID), 1);
        h.now = Duration::from_millis(100);
        assert_eq!(count(&h.tick(), 0, MISSION_CURRENT_DATA::ID), 0);
        h.vehicle.mission_current = 1;
        h.vehicle.mission_state = MissionState::MISSION_STATE_ACTIVE;
        h.now = Duration::from_millis(200);
        let out = h.tick();
        assert_eq!(
            (
                count(&out, 0, MISSION_CURRENT_DATA::ID),
                count(&out, 1, MISSION_CURRENT_DATA::ID)
            ),
            (1, 1)
        );
        let MavMessage::MISSION_CURRENT(c) = first(&out, MISSION_CURRENT_DATA::ID) else {
            unreachable!()
        };
        assert_eq!(c.seq, 1);
    }

    #[test]
    fn set_message_interval_changes_one_stream_on_one_link() {
        let mut h = Harness::new();
        let set = |id: u32, us: f32| [id as f32, us, NAN, NAN, NAN, NAN, NAN];
        let ack = only_ack(&h.long(
            GCS,
            MAV_CMD_SET_MESSAGE_INTERVAL,
            set(ATTITUDE_DATA::ID, 100_000.0),
        ));
        assert_eq!(
            (ack.command, ack.result),
            (MAV_CMD_SET_MESSAGE_INTERVAL, MAV_RESULT_ACCEPTED)
        );
        assert_eq!(
            h.services.telemetry.interval(0, Stream::Attitude),
            Some(Duration::from_millis(100))
        );
        let out = h.run(Duration::from_secs(5));
        assert_eq!(count(&out, 0, ATTITUDE_DATA::ID), 50);
        assert_eq!(
            count(&out, 1, ATTITUDE_DATA::ID),
            500,
            "the other link keeps its rate"
        );

        assert_eq!(
            h.result(MAV_CMD_SET_MESSAGE_INTERVAL, set(ATTITUDE_DATA::ID, -1.0)),
            MAV_RESULT_ACCEPTED
        );
        let out = h.run(Duration::from_secs(1));
        assert_eq!(count(&out, 0, ATTITUDE_DATA::ID), 0);

        assert_eq!(
            h.result(MAV_CMD_SET_MESSAGE_INTERVAL, set(ATTITUDE_DATA::ID, 0.0)),
            MAV_RESULT_ACCEPTED
        );
        let out = h.run(Duration::from_secs(2));
        assert_eq!(count(&out, 0, ATTITUDE_DATA::ID), 30, "back to 15 Hz");

        // As PX4: HEARTBEAT and messages without a stream are refused.
        assert_eq!(
            h.result(
                MAV_CMD_SET_MESSAGE_INTERVAL,
                set(HEARTBEAT_DATA::ID, 100_000.0)
            ),
            MAV_RESULT_FAILED
        );
        assert_eq!(
            h.result(
                MAV_CMD_SET_MESSAGE_INTERVAL,
                set(STATUSTEXT_DATA::ID, 100_000.0)
            ),
            MAV_RESULT_FAILED
        );
        // Issue 18: values the command does not define are refused and
        // change nothing, as are PX4's unsupported param3, param4, param7.
        for us in [NAN, -2.0, -1e38, 1e38, f32::INFINITY, 2_147_483_648.0] {
            assert_eq!(
                h.result(MAV_CMD_SET_MESSAGE_INTERVAL, set(ATTITUDE_DATA::ID, us)),
                MAV_RESULT_FAILED,
                "{us}"
            );
        }
        let mut extra = set(ATTITUDE_DATA::ID, 100_000.0);
        for p in [2, 3, 6] {
            extra[p] = 1.0;
            assert_eq!(
                h.result(MAV_CMD_SET_MESSAGE_INTERVAL, extra),
                MAV_RESULT_FAILED,
                "param{}",
                p + 1
            );
            extra[p] = 0.0;
        }
        assert_eq!(
            h.services.telemetry.interval(0, Stream::Attitude),
            Stream::Attitude.default_interval(StreamProfile::Normal)
        );
        assert_eq!(
            h.result(
                MAV_CMD_SET_MESSAGE_INTERVAL,
                set(ATTITUDE_DATA::ID, 2_147_483_520.0)
            ),
            MAV_RESULT_ACCEPTED,
            "the largest interval an int32 reports"
        );
        assert_eq!(
            h.services
                .telemetry
                .message_interval_us(0, ATTITUDE_DATA::ID),
            2_147_483_520
        );

        let out = h.long(
            GCS,
            MAV_CMD_GET_MESSAGE_INTERVAL,
            [GPS_RAW_INT_DATA::ID as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        assert_eq!(only_ack(&out).result, MAV_RESULT_ACCEPTED);
        let MavMessage::MESSAGE_INTERVAL(m) = first(&out, MESSAGE_INTERVAL_DATA::ID) else {
            unreachable!()
        };
        assert_eq!(
            (m.message_id, m.interval_us),
            (GPS_RAW_INT_DATA::ID as u16, 200_000)
        );
    }

    #[test]
    fn request_message_sends_once_then_acknowledges() {
        let mut h = Harness::new();
        let out = h.long(
            API,
            MAV_CMD_REQUEST_MESSAGE,
            [
                AUTOPILOT_VERSION_DATA::ID as f32,
                NAN,
                NAN,
                NAN,
                NAN,
                NAN,
                NAN,
            ],
        );
        assert!(
            matches!(out[0].message, MavMessage::AUTOPILOT_VERSION(_)),
            "the message before the ACK"
        );
        assert_eq!(out[0].route, Route::Link(1));
        assert_eq!(only_ack(&out).result, MAV_RESULT_ACCEPTED);
        let MavMessage::AUTOPILOT_VERSION(v) = &out[0].message else {
            unreachable!()
        };
        use MavProtocolCapability as C;
        assert!(v.capabilities.contains(
            C::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | C::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | C::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
        ));
        assert!(
            v.capabilities.contains(C::from_bits_retain(2)),
            "PARAM_FLOAT"
        );
        assert!(
            !v.capabilities
                .contains(C::MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT)
        );
        assert!(!v.capabilities.contains(C::MAV_PROTOCOL_CAPABILITY_FTP));
        assert_eq!(
            v.flight_sw_version,
            firmware_version(env!("CARGO_PKG_VERSION"))
        );
        assert_eq!(v.uid, Identity::default().uid);

        let out = h.long(
            API,
            MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            [1.0, NAN, NAN, NAN, NAN, NAN, NAN],
        );
        assert!(matches!(out[0].message, MavMessage::AUTOPILOT_VERSION(_)));
        assert_eq!(only_ack(&out).result, MAV_RESULT_ACCEPTED);

        let out = h.long(
            API,
            MAV_CMD_REQUEST_MESSAGE,
            [
                GLOBAL_POSITION_INT_DATA::ID as f32,
                NAN,
                NAN,
                NAN,
                NAN,
                NAN,
                NAN,
            ],
        );
        assert!(matches!(out[0].message, MavMessage::GLOBAL_POSITION_INT(_)));
        let out = h.long(API, MAV_CMD_GET_HOME_POSITION, [NAN; 7]);
        assert!(matches!(out[0].message, MavMessage::HOME_POSITION(_)));
        assert_eq!(
            h.result(
                MAV_CMD_REQUEST_MESSAGE,
                [9999.0, NAN, NAN, NAN, NAN, NAN, NAN]
            ),
            MAV_RESULT_UNSUPPORTED
        );
        assert_eq!(
            h.result(
                MAV_CMD_REQUEST_MESSAGE,
                [33.5, NAN, NAN, NAN, NAN, NAN, NAN]
            ),
            MAV_RESULT_DENIED
        );
        assert!(h.commander.requests.is_empty());
    }

    #[test]
    fn no_flag_is_claimed_by_default() {
        // rust-mavlink's `Default` of a bitflags field is its first flag.
        assert_eq!(
            MavBatteryFault::default(),
            MavBatteryFault::MAV_BATTERY_FAULT_DEEP_DISCHARGE
        );
        let v = flying();
        let MavMessage::SYS_STATUS(s) = sys_status(&v) else {
            unreachable!()
        };
        for extended in [
            s.onboard_control_sensors_present_extended,
            s.onboard_control_sensors_enabled_extended,
            s.onboard_control_sensors_health_extended,
        ] {
            assert!(extended.is_empty(), "{extended:?}");
        }
        let MavMessage::BATTERY_STATUS(b) = battery_status(&v, &Params::default()) else {
            unreachable!()
        };
        assert!(b.fault_bitmask.is_empty(), "{:?}", b.fault_bitmask);
        let source = Source {
            vehicle: &v,
            params: &Params::default(),
            store: &MissionStore::default(),
            modes_seq: 0,
            imu_since_us: None,
            unix_us: 0,
        };
        let Some(MavMessage::GPS_RAW_INT(g)) = build(Stream::GpsRawInt, Duration::ZERO, &source)
        else {
            panic!("no GPS_RAW_INT")
        };
        assert_eq!(g.alt_ellipsoid, g.alt);
        assert_eq!(g.alt, (v.gps.alt_msl_m * 1000.0).round() as i32);
    }

    #[test]
    fn sys_status_carries_the_health_bits_mavsdk_reads() {
        let mut v = flying();
        v.health.gps = Sensor {
            present: true,
            enabled: true,
            healthy: false,
        };
        v.health.diff_pressure = Sensor::default();
        v.battery = Battery {
            voltage_v: 12.6,
            current_a: None,
            remaining: Some(0.8),
            consumed_mah: 0.0,
            energy_consumed_j: 0.0,
        };
        let MavMessage::SYS_STATUS(s) = sys_status(&v) else {
            unreachable!()
        };
        use MavSysStatusSensor as S;
        let (gps, prearm) = (S::MAV_SYS_STATUS_SENSOR_GPS, S::MAV_SYS_STATUS_PREARM_CHECK);
        assert_eq!(gps.bits(), 0x20);
        assert_eq!(prearm.bits(), 0x1000_0000);
        assert!(
            s.onboard_control_sensors_present
                .contains(gps | prearm | S::MAV_SYS_STATUS_SENSOR_3D_GYRO)
        );
        assert!(s.onboard_control_sensors_enabled.contains(gps | prearm));
        assert!(!s.onboard_control_sensors_health.contains(gps));
        assert!(s.onboard_control_sensors_health.contains(
            S::MAV_SYS_STATUS_SENSOR_3D_ACCEL | S::MAV_SYS_STATUS_SENSOR_3D_MAG | prearm
        ));
        assert!(
            !s.onboard_control_sensors_present
                .contains(S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE)
        );
        assert_eq!(
            (s.voltage_battery, s.current_battery, s.battery_remaining),
            (12600, -1, 80)
        );

        v.armed = false;
        v.health.prearm_ok = false;
        let MavMessage::SYS_STATUS(s) = sys_status(&v) else {
            unreachable!()
        };
        assert!(
            !s.onboard_control_sensors_health.contains(prearm),
            "not armable"
        );
        assert!(s.onboard_control_sensors_present.contains(prearm));
    }

    #[test]
    fn telemetry_units_and_unknowns() {
        let v = flying();
        let params = Params::default();
        let store = MissionStore::default();
        let now = Duration::from_millis(12_345);
        let source = Source {
            vehicle: &v,
            params: &params,
            store: &store,
            modes_seq: 0,
            imu_since_us: None,
            unix_us: 0,
        };
        let msg = |s| build(s, now, &source).unwrap();
        let MavMessage::GLOBAL_POSITION_INT(g) = msg(Stream::GlobalPositionInt) else {
            unreachable!()
        };
        assert_eq!(
            (g.time_boot_ms, g.lat, g.lon, g.alt, g.relative_alt),
            (12_345, 473_978_420, 85_455_940, 508_000, 20_000)
        );
        assert_eq!((g.vx, g.vy, g.vz, g.hdg), (300, 400, -50, 0));
        let MavMessage::VFR_HUD(hud) = msg(Stream::VfrHud) else {
            unreachable!()
        };
        assert_eq!((hud.groundspeed, hud.climb, hud.alt), (5.0, 0.5, 508.0));
        let MavMessage::GPS_RAW_INT(gps) = msg(Stream::GpsRawInt) else {
            unreachable!()
        };
        assert_eq!(
            (gps.eph, gps.cog, gps.fix_type, gps.time_usec),
            (
                u16::MAX,
                u16::MAX,
                mavlink::dialects::common::GpsFixType::GPS_FIX_TYPE_NO_GPS,
                12_345_000
            )
        );
        let MavMessage::ALTITUDE(a) = msg(Stream::Altitude) else {
            unreachable!()
        };
        assert_eq!(
            (a.altitude_amsl, a.altitude_relative, a.altitude_local),
            (508.0, 20.0, 20.0)
        );
        let MavMessage::EXTENDED_SYS_STATE(e) = msg(Stream::ExtendedSysState) else {
            unreachable!()
        };
        assert_eq!(
            e.landed_state,
            mavlink::dialects::common::MavLandedState::MAV_LANDED_STATE_IN_AIR
        );

        let charge = |remaining| {
            let mut v = flying();
            v.battery = Battery {
                voltage_v: 15.2,
                remaining,
                current_a: Some(3.25),
                consumed_mah: 1234.4,
                energy_consumed_j: 55_000.0,
            };
            let MavMessage::BATTERY_STATUS(b) = battery_status(&v, &params) else {
                unreachable!()
            };
            assert_eq!(
                (
                    b.voltages[0],
                    b.voltages[1],
                    b.current_battery,
                    b.current_consumed,
                    b.energy_consumed
                ),
                (15_200, u16::MAX, 325, 1234, 550)
            );
            b.charge_state
        };
        use MavBatteryChargeState::*;
        assert_eq!(
            [
                charge(Some(0.5)),
                charge(Some(0.1)),
                charge(Some(0.06)),
                charge(Some(0.04)),
                charge(None)
            ],
            [
                MAV_BATTERY_CHARGE_STATE_OK,
                MAV_BATTERY_CHARGE_STATE_LOW,
                MAV_BATTERY_CHARGE_STATE_CRITICAL,
                MAV_BATTERY_CHARGE_STATE_EMERGENCY,
                MAV_BATTERY_CHARGE_STATE_UNDEFINED
            ]
        );
    }
}

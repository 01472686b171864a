//! The embedded autopilot. It sees the vehicle only through the simulated
//! sensor messages, exactly what PX4 would be given, and its MAVLink
//! services make it look like PX4 to QGroundControl and MAVSDK
//! (`DESIGN.md` §7, "Vehicle side").
//!
//! - [`estimator`]: the navigation filter (attitude, velocity, position,
//!   biases, wind) and its health.
//! - [`vehicle_link`]: identity (HEARTBEAT, AUTOPILOT_VERSION), telemetry
//!   streams with PX4's default rates, the command protocol, TIMESYNC and
//!   STATUSTEXT.
//! - [`params`]: the parameter table, the parameter protocol and the file the
//!   values that differ from the defaults are kept in.
//! - [`mission`]: the mission protocol for missions, geofences and rally
//!   points, and the [`mission::MissionStore`] guidance reads.
//! - [`pilot`]: the flight part, one struct the daemon drives: the
//!   [`commander`] (arming, modes, failsafes), [`guidance`] (missions,
//!   holds, returns, landings), [`control`] (speed, height and heading
//!   loops) through the thrust-vector [`allocation`], with the gyro
//!   [`filter`] and the [`fence`] checks.
//!
//! The services are clock-free state machines: the caller passes the
//! simulated time since boot and each decoded message with its [`Sender`],
//! and sends the [`Outgoing`] messages it gets back. No sockets, threads or
//! wall clock, so the lockstep loop stays in charge of time and every
//! exchange is reproducible in a unit test.

pub mod allocation;
pub mod commander;
pub mod control;
pub mod estimator;
pub mod fence;
pub mod filter;
pub mod guidance;
pub mod mission;
pub mod params;
pub mod pilot;
pub mod vehicle_link;

use std::time::Duration;

use mavlink::dialects::common::{
    GpsFixType, MavCmd, MavMessage, MavSeverity, MissionState, STATUSTEXT_DATA,
};

use crate::link::Header;
use mission::MissionServer;
use params::{ParamServer, Params};
use vehicle_link::{StreamProfile, VehicleLink};

/// Who we are on every link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    pub system_id: u8,
    /// 1: MAVSDK and QGroundControl take a system for an autopilot only
    /// once a HEARTBEAT from component 1 arrives (MAVSDK `system_impl.cpp`).
    pub component_id: u8,
    /// AUTOPILOT_VERSION.uid, which ground stations use to tell vehicles
    /// (and their cached parameters) apart.
    pub uid: u64,
}

impl Default for Identity {
    fn default() -> Self {
        Identity {
            system_id: 1,
            component_id: 1,
            // "dirigibl" in ASCII.
            uid: 0x6469_7269_6769_626c,
        }
    }
}

impl Identity {
    /// Whether a message addressed to (`system`, `component`) is for us; 0 is
    /// the broadcast address of both (MAVLink routing rules).
    pub fn addressed(&self, system: u8, component: u8) -> bool {
        (system == 0 || system == self.system_id)
            && (component == 0 || component == self.component_id)
    }
}

/// The origin of a received message: the link it came in on (an index into
/// the daemon's list of links) and the ids in its frame header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sender {
    pub link: usize,
    pub system_id: u8,
    pub component_id: u8,
}

impl Sender {
    pub fn new(link: usize, header: &Header) -> Self {
        Sender {
            link,
            system_id: header.system_id,
            component_id: header.component_id,
        }
    }
}

/// Where a message is to be sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// To every peer of one link: replies go back where the request came from.
    Link(usize),
    /// To every peer of every link: events all ground stations should see
    /// (STATUSTEXT, a changed parameter, a new current mission item).
    All,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub route: Route,
    pub message: MavMessage,
}

impl Outgoing {
    pub fn to(link: usize, message: MavMessage) -> Self {
        Outgoing {
            route: Route::Link(link),
            message,
        }
    }

    pub fn all(message: MavMessage) -> Self {
        Outgoing {
            route: Route::All,
            message,
        }
    }
}

/// A PX4 flight mode: `custom_mode = main << 16 | sub << 24`
/// (PX4 `src/modules/commander/px4_custom_mode.h`, MAVSDK `px4_custom_mode.hpp`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Px4Mode {
    pub main: u8,
    pub sub: u8,
}

impl Px4Mode {
    pub const MANUAL: Px4Mode = Px4Mode::new(1, 0);
    pub const ALTCTL: Px4Mode = Px4Mode::new(2, 0);
    pub const POSCTL: Px4Mode = Px4Mode::new(3, 0);
    pub const READY: Px4Mode = Px4Mode::new(4, 1);
    pub const TAKEOFF: Px4Mode = Px4Mode::new(4, 2);
    /// AUTO/LOITER, which MAVSDK calls "hold".
    pub const HOLD: Px4Mode = Px4Mode::new(4, 3);
    pub const MISSION: Px4Mode = Px4Mode::new(4, 4);
    pub const RTL: Px4Mode = Px4Mode::new(4, 5);
    pub const LAND: Px4Mode = Px4Mode::new(4, 6);
    pub const OFFBOARD: Px4Mode = Px4Mode::new(6, 0);

    pub const MAIN_AUTO: u8 = 4;
    pub const MAIN_OFFBOARD: u8 = 6;

    pub const fn new(main: u8, sub: u8) -> Self {
        Px4Mode { main, sub }
    }

    pub fn custom_mode(self) -> u32 {
        u32::from(self.main) << 16 | u32::from(self.sub) << 24
    }

    pub fn from_custom_mode(custom_mode: u32) -> Self {
        Px4Mode {
            main: (custom_mode >> 16) as u8,
            sub: (custom_mode >> 24) as u8,
        }
    }
}

/// A point on the WGS-84 ellipsoid with its altitude above mean sea level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoPoint {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_msl_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LandedState {
    #[default]
    OnGround,
    Takeoff,
    InAir,
    Landing,
}

/// Attitude of the body (FRD) in local NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// w, x, y, z; rotates body vectors into NED.
    pub quaternion: [f32; 4],
    /// Body rates about x, y, z in rad/s.
    pub rates: [f32; 3],
}

impl Default for Attitude {
    fn default() -> Self {
        Attitude {
            quaternion: [1.0, 0.0, 0.0, 0.0],
            rates: [0.0; 3],
        }
    }
}

impl Attitude {
    /// Roll, pitch, yaw (ZYX Euler angles) in rad.
    pub fn euler(&self) -> [f32; 3] {
        let [w, x, y, z] = self.quaternion;
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        [roll, pitch, yaw]
    }

    /// Heading in degrees, 0 to 360.
    pub fn heading_deg(&self) -> f32 {
        self.euler()[2].to_degrees().rem_euclid(360.0)
    }
}

/// The estimator's global position, once it has one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalPosition {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_msl_m: f64,
    /// Above home.
    pub alt_rel_m: f64,
    pub velocity_ned: [f32; 3],
}

/// The estimator's position in its local NED frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPosition {
    pub position_ned: [f32; 3],
    pub velocity_ned: [f32; 3],
}

/// What the GPS receiver reports (GPS_RAW_INT).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsStatus {
    pub fix_type: GpsFixType,
    pub satellites: u8,
    /// Horizontal and vertical position accuracy, m.
    pub eph_m: f32,
    pub epv_m: f32,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_msl_m: f64,
    pub speed_mps: f32,
    /// Course over ground, 0 to 360; `None` when unknown (at rest).
    pub course_deg: Option<f32>,
}

impl Default for GpsStatus {
    fn default() -> Self {
        GpsStatus {
            fix_type: GpsFixType::GPS_FIX_TYPE_NO_GPS,
            satellites: 0,
            eph_m: f32::NAN,
            epv_m: f32::NAN,
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_msl_m: 0.0,
            speed_mps: 0.0,
            course_deg: None,
        }
    }
}

/// The home position and where it is in the estimator's local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    pub position: GeoPoint,
    pub local_ned: [f32; 3],
}

/// One SYS_STATUS sensor group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sensor {
    pub present: bool,
    pub enabled: bool,
    pub healthy: bool,
}

impl Sensor {
    pub const OK: Sensor = Sensor {
        present: true,
        enabled: true,
        healthy: true,
    };
}

/// The SYS_STATUS sensor bits, which is all MAVSDK's health checks read
/// (`telemetry_impl.cpp`: calibration = gyro, accel, mag present and
/// healthy; global position ok = GPS bit; armable = PREARM_CHECK).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Health {
    pub gyro: Sensor,
    pub accel: Sensor,
    pub mag: Sensor,
    pub abs_pressure: Sensor,
    pub diff_pressure: Sensor,
    pub gps: Sensor,
    /// The attitude and position estimator.
    pub ahrs: Sensor,
    /// The commander's pre-arm checks pass.
    pub prearm_ok: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    pub voltage_v: f32,
    pub current_a: Option<f32>,
    /// State of charge, 0 to 1.
    pub remaining: Option<f32>,
    pub consumed_mah: f32,
    pub energy_consumed_j: f32,
}

impl Default for Battery {
    fn default() -> Self {
        Battery {
            voltage_v: 0.0,
            current_a: None,
            remaining: None,
            consumed_mah: 0.0,
            energy_consumed_j: 0.0,
        }
    }
}

/// What the services read of the vehicle each tick; the flight code fills it.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleStatus {
    pub armed: bool,
    pub mode: Px4Mode,
    pub landed: LandedState,
    /// A failsafe is active: the heartbeat reports MAV_STATE_CRITICAL.
    pub failsafe: bool,
    pub attitude: Attitude,
    pub global: Option<GlobalPosition>,
    pub local: Option<LocalPosition>,
    pub airspeed_mps: f32,
    /// Thrust command, 0 to 100 %.
    pub throttle_pct: f32,
    pub gps: GpsStatus,
    pub home: Option<Home>,
    pub health: Health,
    pub battery: Battery,
    /// The mission item guidance is flying to (or last flew to).
    pub mission_current: u16,
    pub mission_state: MissionState,
}

impl Default for VehicleStatus {
    fn default() -> Self {
        VehicleStatus {
            armed: false,
            mode: Px4Mode::HOLD,
            landed: LandedState::OnGround,
            failsafe: false,
            attitude: Attitude::default(),
            global: None,
            local: None,
            airspeed_mps: 0.0,
            throttle_pct: 0.0,
            gps: GpsStatus::default(),
            home: None,
            health: Health::default(),
            battery: Battery::default(),
            mission_current: 0,
            mission_state: MissionState::MISSION_STATE_UNKNOWN,
        }
    }
}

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
}

/// STATUSTEXT messages for a text: one message up to 50 bytes, else 50-byte
/// chunks sharing a non-zero `id` (MAVLink 2 `id`/`chunk_seq` extension; a
/// text that fills its last chunk is closed by an empty one, so the
/// receiver sees the terminating NUL). The id is a hash of the text, so
/// chunks of different texts never share one, with no counter to keep.
pub fn status_text(severity: MavSeverity, text: &str) -> Vec<MavMessage> {
    const CHUNK: usize = 50;
    let bytes = text.as_bytes();
    if bytes.len() <= CHUNK {
        return vec![MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity,
            text: text.into(),
            id: 0,
            chunk_seq: 0,
        })];
    }
    // FNV-1a, folded to 16 bits.
    let hash = bytes.iter().fold(0x811c_9dc5_u32, |h, &b| {
        (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
    });
    let id = ((hash >> 16) as u16 ^ hash as u16).max(1);
    let mut chunks: Vec<&[u8]> = bytes.chunks(CHUNK).collect();
    if bytes.len().is_multiple_of(CHUNK) {
        chunks.push(&[]);
    }
    chunks
        .iter()
        .enumerate()
        .map(|(seq, chunk)| {
            let mut data = [0; CHUNK];
            data[..chunk.len()].copy_from_slice(chunk);
            MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity,
                text: data.into(),
                id,
                chunk_seq: seq as u8,
            })
        })
        .collect()
}

/// Appends the STATUSTEXT messages of `text` for `route`.
fn push_status(out: &mut Vec<Outgoing>, route: Route, severity: MavSeverity, text: &str) {
    out.extend(
        status_text(severity, text)
            .into_iter()
            .map(|message| Outgoing { route, message }),
    );
}

/// The three services on all links, as the daemon drives them.
#[derive(Debug)]
pub struct Services {
    link: VehicleLink,
    params: ParamServer,
    mission: MissionServer,
}

impl Services {
    /// `links`: the stream profile of each link, in the daemon's link order
    /// (PX4 SITL: the GCS link is "normal", the API link "onboard").
    pub fn new(identity: Identity, links: &[StreamProfile], params: Params) -> Self {
        Services {
            link: VehicleLink::new(identity, links),
            params: ParamServer::new(identity, links.len(), params),
            mission: MissionServer::new(identity),
        }
    }

    /// Handles one received message; replies are appended to `out`.
    /// `from.link` indexes the `links` given to [`Services::new`].
    pub fn handle(
        &mut self,
        now: Duration,
        from: Sender,
        message: &MavMessage,
        vehicle: &VehicleStatus,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) {
        if self.params.handle(from, message, out) {
            return;
        }
        // The mission protocol's timeouts are about the peer: link clock.
        let link_now = self.link.link_time(now);
        if self
            .mission
            .handle(link_now, from, message, vehicle, commander, out)
        {
            return;
        }
        self.link.handle(
            now,
            from,
            message,
            vehicle,
            self.params.params(),
            self.mission.store(),
            commander,
            out,
        );
    }

    /// Streams, paced parameter lists, protocol timeouts and queued
    /// STATUSTEXTs due at `now`.
    pub fn tick(&mut self, now: Duration, vehicle: &VehicleStatus, out: &mut Vec<Outgoing>) {
        self.link.tick(
            now,
            vehicle,
            self.params.params(),
            self.mission.store(),
            out,
        );
        self.params.tick(out);
        self.mission.tick(self.link.link_time(now), out);
    }

    /// Queues a STATUSTEXT for every link (commander events, failsafes).
    pub fn status_text(&mut self, severity: MavSeverity, text: &str) {
        self.link.status_text(severity, text);
    }

    /// Sends the final COMMAND_ACK of a command the commander answered with
    /// [`Outcome::InProgress`].
    pub fn finish_command(
        &mut self,
        now: Duration,
        command: MavCmd,
        outcome: Outcome,
        out: &mut Vec<Outgoing>,
    ) {
        self.link.finish_command(now, command, outcome, out);
    }

    /// When a ground station's HEARTBEAT last arrived on any link, on the
    /// link clock (for the data-link-loss failsafe, NAV_DLL_ACT after
    /// COM_DL_LOSS_T; compare it with [`Services::link_time`]).
    pub fn gcs_last_heard(&self) -> Option<Duration> {
        self.link.gcs_last_heard()
    }

    /// Sets the clock of what concerns the links' peers: protocol timeouts
    /// and retries, command resends, ground-station silence. The daemon
    /// gives the wall time since start, which the peers keep whatever the
    /// speed factor; unset (tests, a flight without peers) it is the
    /// simulated time of each call.
    pub fn set_link_clock(&mut self, link_now: Duration) {
        self.link.set_link_clock(link_now);
    }

    /// The link clock at simulated time `now`.
    pub fn link_time(&self, now: Duration) -> Duration {
        self.link.link_time(now)
    }

    pub fn params(&self) -> &Params {
        self.params.params()
    }

    pub fn missions(&self) -> &mission::MissionStore {
        self.mission.store()
    }
}

/// Helpers for the services' unit tests.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;

    /// A commander that records what it is asked and gives one answer.
    pub struct FakeCommander {
        pub requests: Vec<Request>,
        pub answer: Outcome,
    }

    impl FakeCommander {
        pub fn answering(answer: Outcome) -> Self {
            FakeCommander {
                requests: Vec::new(),
                answer,
            }
        }

        pub fn accepting() -> Self {
            Self::answering(Outcome::Accepted)
        }
    }

    impl Commander for FakeCommander {
        fn request(&mut self, request: Request) -> Outcome {
            self.requests.push(request);
            self.answer.clone()
        }
    }

    /// QGroundControl on link 0 and MAVSDK on link 1, with their usual ids.
    pub const GCS: Sender = Sender {
        link: 0,
        system_id: 255,
        component_id: 190,
    };
    pub const API: Sender = Sender {
        link: 1,
        system_id: 245,
        component_id: 190,
    };

    pub const HOME: GeoPoint = GeoPoint {
        lat_deg: 47.397742,
        lon_deg: 8.545594,
        alt_msl_m: 488.0,
    };

    /// A vehicle 20 m above home with every sensor healthy.
    pub fn flying() -> VehicleStatus {
        VehicleStatus {
            armed: true,
            mode: Px4Mode::MISSION,
            landed: LandedState::InAir,
            global: Some(GlobalPosition {
                lat_deg: HOME.lat_deg + 1e-4,
                lon_deg: HOME.lon_deg,
                alt_msl_m: HOME.alt_msl_m + 20.0,
                alt_rel_m: 20.0,
                velocity_ned: [3.0, 4.0, -0.5],
            }),
            local: Some(LocalPosition {
                position_ned: [11.1, 0.0, -20.0],
                velocity_ned: [3.0, 4.0, -0.5],
            }),
            home: Some(Home {
                position: HOME,
                local_ned: [0.0; 3],
            }),
            health: Health {
                gyro: Sensor::OK,
                accel: Sensor::OK,
                mag: Sensor::OK,
                abs_pressure: Sensor::OK,
                diff_pressure: Sensor::OK,
                gps: Sensor::OK,
                ahrs: Sensor::OK,
                prearm_ok: true,
            },
            ..VehicleStatus::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::*;
    use super::*;
    use mavlink::dialects::common::{HEARTBEAT_DATA, MavType, PARAM_REQUEST_READ_DATA};

    #[test]
    fn px4_custom_mode_encoding() {
        // PX4 px4_custom_mode.h: AUTO (4) / MISSION (4) = 0x0404_0000.
        assert_eq!(Px4Mode::MISSION.custom_mode(), 0x0404_0000);
        assert_eq!(Px4Mode::POSCTL.custom_mode(), 0x0003_0000);
        assert_eq!(Px4Mode::from_custom_mode(0x0503_0000), Px4Mode::new(3, 5));
        for mode in [
            Px4Mode::HOLD,
            Px4Mode::RTL,
            Px4Mode::LAND,
            Px4Mode::OFFBOARD,
        ] {
            assert_eq!(Px4Mode::from_custom_mode(mode.custom_mode()), mode);
        }
    }

    fn text_of(m: &MavMessage) -> (u16, u8, Vec<u8>) {
        match m {
            MavMessage::STATUSTEXT(s) => {
                let end = s.text.iter().position(|&b| b == 0).unwrap_or(50);
                (s.id, s.chunk_seq, s.text[..end].to_vec())
            }
            other => panic!("not a STATUSTEXT: {other:?}"),
        }
    }

    #[test]
    fn long_status_texts_are_chunked_with_one_id() {
        let short = status_text(MavSeverity::MAV_SEVERITY_INFO, "Takeoff");
        assert_eq!(short.len(), 1);
        assert_eq!(text_of(&short[0]), (0, 0, b"Takeoff".to_vec()));

        let long: String = (0..120)
            .map(|i| char::from(b'a' + (i % 26) as u8))
            .collect();
        let chunks = status_text(MavSeverity::MAV_SEVERITY_WARNING, &long);
        assert_eq!(chunks.len(), 3);
        let parts: Vec<_> = chunks.iter().map(text_of).collect();
        assert!(parts[0].0 != 0 && parts.iter().all(|p| p.0 == parts[0].0));
        assert_eq!(parts.iter().map(|p| p.1).collect::<Vec<_>>(), [0, 1, 2]);
        let joined: Vec<u8> = parts.iter().flat_map(|p| p.2.clone()).collect();
        assert_eq!(joined, long.as_bytes());

        // Exactly two chunks' worth: an empty third chunk carries the NUL.
        let exact = "x".repeat(100);
        let chunks = status_text(MavSeverity::MAV_SEVERITY_INFO, &exact);
        assert_eq!(chunks.len(), 3);
        assert_eq!(text_of(&chunks[2]).2, b"");
    }

    #[test]
    fn attitude_heading_from_quaternion() {
        let yaw = 100f32.to_radians();
        let attitude = Attitude {
            quaternion: [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()],
            rates: [0.0; 3],
        };
        assert!((attitude.heading_deg() - 100.0).abs() < 1e-3);
        let west = Attitude {
            quaternion: [
                (-0.25 * std::f32::consts::PI).cos(),
                0.0,
                0.0,
                (-0.25 * std::f32::consts::PI).sin(),
            ],
            rates: [0.0; 3],
        };
        assert!((west.heading_deg() - 270.0).abs() < 1e-3);
    }

    #[test]
    fn services_route_each_message_to_its_service() {
        let mut services = Services::new(
            Identity::default(),
            &[StreamProfile::Normal, StreamProfile::Onboard],
            Params::default(),
        );
        let vehicle = flying();
        let mut commander = FakeCommander::accepting();
        let mut out = Vec::new();
        let read = MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: "SYS_AUTOSTART".into(),
        });
        services.handle(
            Duration::ZERO,
            API,
            &read,
            &vehicle,
            &mut commander,
            &mut out,
        );
        assert!(matches!(
            out.as_slice(),
            [Outgoing {
                route: Route::Link(1),
                message: MavMessage::PARAM_VALUE(_)
            }]
        ));

        out.clear();
        let gcs_heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            mavtype: MavType::MAV_TYPE_GCS,
            ..HEARTBEAT_DATA::DEFAULT
        });
        services.handle(
            Duration::from_secs(3),
            GCS,
            &gcs_heartbeat,
            &vehicle,
            &mut commander,
            &mut out,
        );
        assert!(out.is_empty());
        assert_eq!(services.gcs_last_heard(), Some(Duration::from_secs(3)));

        services.status_text(MavSeverity::MAV_SEVERITY_INFO, "Landed");
        services.tick(Duration::from_secs(3), &vehicle, &mut out);
        let heartbeats = out
            .iter()
            .filter(|o| matches!(o.message, MavMessage::HEARTBEAT(_)))
            .map(|o| o.route)
            .collect::<Vec<_>>();
        assert_eq!(heartbeats, [Route::Link(0), Route::Link(1)]);
        assert!(
            out.iter()
                .any(|o| o.route == Route::All && matches!(o.message, MavMessage::STATUSTEXT(_)))
        );
        assert_eq!(services.missions().mission().items.len(), 0);
        assert_eq!(services.params().int("SYS_AUTOSTART"), 2507);
    }
}

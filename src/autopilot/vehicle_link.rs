//! Identity, telemetry and commands: what a ground station sees of the
//! vehicle on each link.
//!
//! - HEARTBEAT once a second as a PX4 airship (type 7, autopilot 12) with
//!   PX4's custom-mode encoding; AUTOPILOT_VERSION on request.
//! - Telemetry streams at PX4's default rates for the link's mode: the GCS
//!   link is PX4's "normal" mode and the API link its "onboard" mode
//!   (`px4-rc.mavlink` starts them so), with the rates of
//!   `Mavlink::configure_streams_to_default` in PX4's `mavlink_main.cpp`.
//!   MAV_CMD_SET_MESSAGE_INTERVAL changes a stream's rate on the link it
//!   came in on, MAV_CMD_REQUEST_MESSAGE sends a message once.
//! - The command protocol: every COMMAND_LONG and COMMAND_INT addressed to
//!   us gets a COMMAND_ACK for its command, addressed to its sender, because
//!   MAVSDK retries and then times out on silence
//!   (`mavlink_command_sender.cpp`); unknown commands get
//!   MAV_RESULT_UNSUPPORTED. MAVSDK resends a command after 0.5 s with the
//!   same parameters: a repeat of a command the commander accepted is
//!   answered again without being executed again.
//! - TIMESYNC answers, STATUSTEXT for refusals and the commander's events.

// SET_MODE, the `_INT` frames and the older request commands are deprecated
// in the MAVLink definitions, but QGroundControl and MAVSDK send them.
#![allow(deprecated)]

use std::collections::VecDeque;
use std::time::Duration;

use mavlink::MessageData;
use mavlink::dialects::common::{
    ALTITUDE_DATA, ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA, AUTOPILOT_VERSION_DATA,
    BATTERY_STATUS_DATA, COMMAND_ACK_DATA, COMMAND_INT_DATA, COMMAND_LONG_DATA,
    EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA, GPS_RAW_INT_DATA, HEARTBEAT_DATA,
    HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA, MESSAGE_INTERVAL_DATA, MISSION_CURRENT_DATA,
    MavAutopilot, MavBatteryChargeState, MavBatteryFunction, MavBatteryType, MavCmd, MavFrame,
    MavLandedState, MavMessage, MavModeFlag, MavProtocolCapability, MavResult, MavSeverity,
    MavState, MavSysStatusSensor, MavType, MavVtolState, SYS_STATUS_DATA, TIMESYNC_DATA,
    VFR_HUD_DATA,
};

use super::mission::{self, MissionStore};
use super::params::Params;
use super::{
    Commander, GeoPoint, Home, Identity, LandedState, Outcome, Outgoing, Px4Mode, Request, Route,
    Sender, SpeedKind, VehicleStatus, push_status,
};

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
}

impl Stream {
    pub const ALL: [Stream; 12] = [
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
    /// receiver's rate.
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
        }
    }

    fn default_interval(self, profile: StreamProfile) -> Duration {
        Duration::from_secs_f32(1.0 / self.default_rate_hz(profile))
    }
}

const HEARTBEAT_INTERVAL: Duration = Duration::from_secs(1);
/// How long a repeat of an accepted command is answered from memory.
/// MAVSDK resends after 0.5 s, up to 3 times (`mavlink_command_sender.cpp`,
/// `timeout_s` and `retries_to_do`), so its last resend comes 1.5 s after
/// the first.
const REPEAT_WINDOW: Duration = Duration::from_secs(2);
/// MAV_CMD_COMPONENT_ARM_DISARM param2: arm or disarm regardless of checks.
const FORCE_MAGIC: f32 = 21196.0;
const MAV_TYPE_GCS: MavType = MavType::MAV_TYPE_GCS;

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
}

impl LinkStreams {
    fn new(profile: StreamProfile) -> Self {
        LinkStreams {
            profile,
            interval: Stream::ALL.map(|s| Some(s.default_interval(profile))),
            due: [Duration::ZERO; Stream::ALL.len()],
            heartbeat_due: Duration::ZERO,
            mission_sent: None,
            home_sent: None,
        }
    }
}

/// COMMAND_LONG and COMMAND_INT in one shape.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Command {
    id: MavCmd,
    params: [f32; 4],
    position: Position,
    z: f32,
}

/// Parameters 5 and 6.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Position {
    /// COMMAND_LONG: floats; latitude and longitude in degrees, altitude
    /// above mean sea level (MAVSDK and PX4 read positions in COMMAND_LONG so).
    Long(f32, f32),
    /// COMMAND_INT: degE7 and the frame of z.
    Int(i32, i32, MavFrame),
}

impl Command {
    fn from_long(m: &COMMAND_LONG_DATA) -> Self {
        Command {
            id: m.command,
            params: [m.param1, m.param2, m.param3, m.param4],
            position: Position::Long(m.param5, m.param6),
            z: m.param7,
        }
    }

    fn from_int(m: &COMMAND_INT_DATA) -> Self {
        Command {
            id: m.command,
            params: [m.param1, m.param2, m.param3, m.param4],
            position: Position::Int(m.x, m.y, m.frame),
            z: m.z,
        }
    }

    /// Equal as sent, NaN included: the test for a resend.
    fn same(&self, other: &Command) -> bool {
        let bits = |c: &Command| {
            let (x, y, frame) = match c.position {
                Position::Long(x, y) => (x.to_bits(), y.to_bits(), None),
                Position::Int(x, y, f) => (x as u32, y as u32, Some(f)),
            };
            (c.id, c.params.map(f32::to_bits), x, y, frame, c.z.to_bits())
        };
        bits(self) == bits(other)
    }

    /// The target of a positional command; a field left open (NaN, or
    /// INT32_MAX in COMMAND_INT) takes the current position.
    fn target(&self, vehicle: &VehicleStatus) -> Result<GeoPoint, String> {
        let alt_msl_m = self.altitude(vehicle)?;
        let (lat, lon) = match self.position {
            Position::Long(lat, lon) => (
                lat.is_finite().then_some(f64::from(lat)),
                lon.is_finite().then_some(f64::from(lon)),
            ),
            Position::Int(x, y, _) => (
                (x != i32::MAX).then_some(f64::from(x) * 1e-7),
                (y != i32::MAX).then_some(f64::from(y) * 1e-7),
            ),
        };
        let here = || {
            vehicle
                .global
                .ok_or_else(|| "No position estimate".to_string())
        };
        let lat_deg = match lat {
            Some(v) => v,
            None => here()?.lat_deg,
        };
        let lon_deg = match lon {
            Some(v) => v,
            None => here()?.lon_deg,
        };
        if lat_deg.abs() > 90.0 || lon_deg.abs() > 180.0 {
            return Err(format!("Position {lat_deg}, {lon_deg} is not on Earth"));
        }
        Ok(GeoPoint {
            lat_deg,
            lon_deg,
            alt_msl_m,
        })
    }

    /// z as an altitude above mean sea level: as sent in COMMAND_LONG and
    /// the global frames, above home in the relative ones, the current
    /// altitude when NaN. Local and body frames are refused.
    fn altitude(&self, vehicle: &VehicleStatus) -> Result<f64, String> {
        use MavFrame::*;
        let above_home = match self.position {
            Position::Long(..) | Position::Int(_, _, MAV_FRAME_GLOBAL | MAV_FRAME_GLOBAL_INT) => {
                false
            }
            Position::Int(
                _,
                _,
                MAV_FRAME_GLOBAL_RELATIVE_ALT | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ) => true,
            Position::Int(_, _, frame) => return Err(format!("Frame {frame:?} is not supported")),
        };
        if !self.z.is_finite() {
            return vehicle
                .global
                .map(|g| g.alt_msl_m)
                .ok_or_else(|| "No position estimate".to_string());
        }
        let z = f64::from(self.z);
        if above_home {
            let home = vehicle
                .home
                .ok_or("No home position for a relative altitude")?;
            Ok(home.position.alt_msl_m + z)
        } else {
            Ok(z)
        }
    }
}

/// A command the commander accepted or started, remembered to answer its
/// resends.
#[derive(Debug, Clone, Copy)]
struct Recent {
    from: Sender,
    command: Command,
    result: MavResult,
    at: Duration,
}

/// The vehicle's identity, streams and command handling on every link.
#[derive(Debug)]
pub struct VehicleLink {
    identity: Identity,
    links: Vec<LinkStreams>,
    recent: Vec<Recent>,
    /// Commands answered IN_PROGRESS, waiting for their final ACK.
    pending: Vec<(Sender, MavCmd)>,
    status: VecDeque<(MavSeverity, String)>,
    /// On the link clock (see [`VehicleLink::set_link_clock`]).
    gcs_last_heard: Option<Duration>,
    link_clock: Option<Duration>,
}

impl VehicleLink {
    pub fn new(identity: Identity, links: &[StreamProfile]) -> Self {
        VehicleLink {
            identity,
            links: links.iter().map(|&p| LinkStreams::new(p)).collect(),
            recent: Vec::new(),
            pending: Vec::new(),
            status: VecDeque::new(),
            gcs_last_heard: None,
            link_clock: None,
        }
    }

    /// The time of the links' peers, for what is about them rather than
    /// about the flight: when a ground station was last heard, how long a
    /// resent command is answered from memory. A ground station keeps the
    /// wall clock whatever the speed factor (MAVSDK sends its heartbeat each
    /// wall-clock second, resends a command after 0.5 s), so the daemon
    /// passes the wall time here. Unset, it is the simulated time.
    pub fn set_link_clock(&mut self, link_now: Duration) {
        self.link_clock = Some(link_now);
    }

    /// The link clock at simulated time `now`.
    pub fn link_time(&self, now: Duration) -> Duration {
        self.link_clock.unwrap_or(now)
    }

    pub fn gcs_last_heard(&self) -> Option<Duration> {
        self.gcs_last_heard
    }

    /// Queues a STATUSTEXT for every link; it goes out with the next
    /// handled message or tick.
    pub fn status_text(&mut self, severity: MavSeverity, text: &str) {
        self.status.push_back((severity, text.to_string()));
    }

    /// The interval of a stream on a link; `None` when it is off.
    pub fn interval(&self, link: usize, stream: Stream) -> Option<Duration> {
        self.links[link].interval[stream as usize]
    }

    #[allow(clippy::too_many_arguments)]
    pub fn handle(
        &mut self,
        now: Duration,
        from: Sender,
        message: &MavMessage,
        vehicle: &VehicleStatus,
        params: &Params,
        store: &MissionStore,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) {
        let ctx = Context {
            now,
            from,
            vehicle,
            params,
            store,
        };
        match message {
            MavMessage::HEARTBEAT(m) if m.mavtype == MAV_TYPE_GCS => {
                self.gcs_last_heard = Some(self.link_time(now));
            }
            MavMessage::COMMAND_LONG(m)
                if self.identity.addressed(m.target_system, m.target_component) =>
            {
                self.command(&ctx, Command::from_long(m), commander, out);
            }
            MavMessage::COMMAND_INT(m)
                if self.identity.addressed(m.target_system, m.target_component) =>
            {
                self.command(&ctx, Command::from_int(m), commander, out);
            }
            // QGroundControl's PX4 plugin sets modes with SET_MODE and the
            // full custom mode. PX4 turns it into MAV_CMD_DO_SET_MODE from the
            // sender and acknowledges that (`handle_message_set_mode` in
            // `mavlink_receiver.cpp`).
            MavMessage::SET_MODE(m) if self.identity.addressed(m.target_system, 0) => {
                let result = if m
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
                {
                    let mode = Px4Mode::from_custom_mode(m.custom_mode);
                    self.outcome(commander.request(Request::SetMode(mode)))
                } else {
                    self.deny("Only PX4 custom modes can be set")
                };
                self.pending_if_in_progress(result, from, MavCmd::MAV_CMD_DO_SET_MODE);
                out.push(ack(from, MavCmd::MAV_CMD_DO_SET_MODE, result));
            }
            // A request (tc1 = 0) is answered with our time in tc1 and the
            // sender's ts1 echoed (PX4 `mavlink_timesync.cpp`), addressed to the
            // sender as the TIMESYNC extension fields ask; replies to others'
            // requests are not for us.
            MavMessage::TIMESYNC(m) if m.tc1 == 0 => {
                out.push(Outgoing::to(
                    from.link,
                    MavMessage::TIMESYNC(TIMESYNC_DATA {
                        tc1: now.as_nanos() as i64,
                        ts1: m.ts1,
                        target_system: from.system_id,
                        target_component: from.component_id,
                    }),
                ));
            }
            _ => {}
        }
        self.flush_status(out);
    }

    /// The streams and heartbeats due at `now`, and queued STATUSTEXTs.
    pub fn tick(
        &mut self,
        now: Duration,
        vehicle: &VehicleStatus,
        params: &Params,
        store: &MissionStore,
        out: &mut Vec<Outgoing>,
    ) {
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
            for stream in Stream::ALL {
                let i = stream as usize;
                let Some(interval) = streams.interval[i] else {
                    continue;
                };
                let changed = match stream {
                    Stream::MissionCurrent => streams.mission_sent != Some(mission),
                    Stream::HomePosition => streams.home_sent != vehicle.home,
                    _ => false,
                };
                if now < streams.due[i] && !changed {
                    continue;
                }
                if let Some(message) = build(stream, now, vehicle, params, store) {
                    out.push(Outgoing::to(link, message));
                    match stream {
                        Stream::MissionCurrent => streams.mission_sent = Some(mission),
                        Stream::HomePosition => streams.home_sent = vehicle.home,
                        _ => {}
                    }
                }
                streams.due[i] = next_due(streams.due[i], interval, now);
            }
        }
        self.flush_status(out);
    }

    /// The final ACK of commands answered IN_PROGRESS; resends in the
    /// next moments get the same answer.
    pub fn finish_command(
        &mut self,
        now: Duration,
        command: MavCmd,
        outcome: Outcome,
        out: &mut Vec<Outgoing>,
    ) {
        let result = self.outcome(outcome);
        for r in &mut self.recent {
            if r.command.id == command && r.result == MavResult::MAV_RESULT_IN_PROGRESS {
                r.result = result;
                r.at = self.link_clock.unwrap_or(now);
            }
        }
        self.pending.retain(|&(from, id)| {
            if id == command {
                out.push(ack(from, command, result));
            }
            id != command
        });
        self.flush_status(out);
    }

    fn flush_status(&mut self, out: &mut Vec<Outgoing>) {
        while let Some((severity, text)) = self.status.pop_front() {
            push_status(out, Route::All, severity, &text);
        }
    }

    fn command(
        &mut self,
        ctx: &Context,
        command: Command,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) {
        // A command still in progress stays remembered until it finishes.
        let link_now = self.link_time(ctx.now);
        self.recent.retain(|r| {
            r.result == MavResult::MAV_RESULT_IN_PROGRESS
                || link_now.saturating_sub(r.at) < REPEAT_WINDOW
        });
        if let Some(r) = self
            .recent
            .iter()
            .find(|r| r.from == ctx.from && r.command.same(&command))
        {
            out.push(ack(ctx.from, command.id, r.result));
            return;
        }
        let (result, forwarded) = self.execute(ctx, &command, commander, out);
        if forwarded
            && matches!(
                result,
                MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS
            )
        {
            // Refusals are not remembered: they changed nothing, and a retry
            // after the cause is fixed must be evaluated afresh.
            self.recent
                .retain(|r| !(r.from == ctx.from && r.command.id == command.id));
            self.recent.push(Recent {
                from: ctx.from,
                command,
                result,
                at: link_now,
            });
        }
        self.pending_if_in_progress(result, ctx.from, command.id);
        out.push(ack(ctx.from, command.id, result));
    }

    fn pending_if_in_progress(&mut self, result: MavResult, from: Sender, command: MavCmd) {
        if result == MavResult::MAV_RESULT_IN_PROGRESS {
            self.pending.push((from, command));
        }
    }

    /// Carries out a command; returns its result and whether it went to the
    /// commander. Messages a command asks for are appended to `out` before
    /// the ACK, as PX4 sends them (`handle_request_message_command`).
    fn execute(
        &mut self,
        ctx: &Context,
        c: &Command,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) -> (MavResult, bool) {
        use MavCmd::*;
        let [p1, p2, p3, p4] = c.params;
        let request = match c.id {
            MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = p2 == FORCE_MAGIC;
                match p1 {
                    1.0 => Request::Arm { force },
                    0.0 => Request::Disarm { force },
                    _ => {
                        return (
                            self.deny(&format!("Arm/disarm param1 {p1} is neither 0 nor 1")),
                            false,
                        );
                    }
                }
            }
            // MAVSDK leaves every parameter NaN (`takeoff_async_px4`): climb
            // MIS_TAKEOFF_ALT above home, as PX4 does.
            MAV_CMD_NAV_TAKEOFF => {
                let alt_msl_m = if c.z.is_finite() {
                    match c.altitude(ctx.vehicle) {
                        Ok(alt) => alt,
                        Err(e) => return (self.deny(&e), false),
                    }
                } else {
                    let ground = match (ctx.vehicle.home, ctx.vehicle.global) {
                        (Some(home), _) => home.position.alt_msl_m,
                        (None, Some(here)) => here.alt_msl_m,
                        (None, None) => {
                            return (self.deny("Takeoff denied: no position estimate"), false);
                        }
                    };
                    ground + f64::from(ctx.params.float("MIS_TAKEOFF_ALT"))
                };
                Request::Takeoff { alt_msl_m }
            }
            MAV_CMD_NAV_LAND => Request::Land,
            MAV_CMD_NAV_RETURN_TO_LAUNCH => Request::ReturnToLaunch,
            // param1 is the base mode, which must carry the custom-mode flag;
            // its armed flag is to be ignored (MAV_MODE_FLAG docs). MAVSDK
            // sends param1 = 1 | 128 if armed, param2 main, param3 sub.
            MAV_CMD_DO_SET_MODE => {
                let base = MavModeFlag::from_bits_truncate(p1 as u8);
                if !base.contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) {
                    return (self.deny("Only PX4 custom modes can be set"), false);
                }
                let sub = if p3.is_finite() { p3 as u8 } else { 0 };
                Request::SetMode(Px4Mode::new(p2 as u8, sub))
            }
            MAV_CMD_DO_REPOSITION => {
                let target = match c.target(ctx.vehicle) {
                    Ok(t) => t,
                    Err(e) => return (self.deny(&e), false),
                };
                Request::Reposition {
                    target,
                    speed_mps: (p1 > 0.0).then_some(p1),
                    // Radians: MAVSDK converts its yaw_deg before sending
                    // (`goto_location_async`) and PX4's navigator reads it so.
                    yaw_deg: p4.is_finite().then(|| p4.to_degrees()),
                }
            }
            MAV_CMD_DO_CHANGE_SPEED => {
                let kind = match p1 {
                    0.0 => SpeedKind::Air,
                    1.0 => SpeedKind::Ground,
                    2.0 => SpeedKind::Climb,
                    3.0 => SpeedKind::Descent,
                    _ => return (self.deny(&format!("Speed type {p1} is not 0 to 3")), false),
                };
                let speed_mps = match p2 {
                    -1.0 => return (MavResult::MAV_RESULT_ACCEPTED, false),
                    -2.0 => None,
                    s if s >= 0.0 && s.is_finite() => Some(s),
                    _ => return (self.deny(&format!("Speed {p2} is not a speed")), false),
                };
                Request::ChangeSpeed { kind, speed_mps }
            }
            MAV_CMD_MISSION_START => {
                if ctx.store.mission().items.is_empty() {
                    return (self.deny("No mission to start"), false);
                }
                let item = |p: f32| {
                    if p.is_finite() && p >= 0.0 {
                        p as u16
                    } else {
                        0
                    }
                };
                Request::MissionStart {
                    first: item(p1),
                    last: item(p2),
                }
            }
            MAV_CMD_DO_SET_HOME => {
                let position = if p1 == 1.0 {
                    None
                } else {
                    match c.target(ctx.vehicle) {
                        Ok(t) => Some(t),
                        Err(e) => return (self.deny(&e), false),
                    }
                };
                Request::SetHome { position }
            }
            MAV_CMD_DO_SET_MISSION_CURRENT => {
                if !(p1 >= 0.0 && p1.fract() == 0.0 && p1 <= f32::from(u16::MAX)) {
                    return (
                        self.deny(&format!("Mission item {p1} is not an index")),
                        false,
                    );
                }
                return match mission::set_current(p1 as u16, ctx.vehicle, ctx.store, commander) {
                    Ok(current) => {
                        out.push(Outgoing::all(current));
                        (MavResult::MAV_RESULT_ACCEPTED, true)
                    }
                    Err(reason) => (self.deny(&reason), true),
                };
            }
            MAV_CMD_SET_MESSAGE_INTERVAL => {
                return (self.set_interval(ctx.from.link, p1, p2), false);
            }
            MAV_CMD_GET_MESSAGE_INTERVAL => {
                let Some(id) = message_id(p1) else {
                    return (MavResult::MAV_RESULT_DENIED, false);
                };
                let interval_us = match Stream::from_message_id(id) {
                    Some(s) => self.links[ctx.from.link].interval[s as usize]
                        .map_or(-1, |d| d.as_micros() as i32),
                    None if id == HEARTBEAT_DATA::ID => HEARTBEAT_INTERVAL.as_micros() as i32,
                    // "0 if the message is not available".
                    None => 0,
                };
                out.push(Outgoing::to(
                    ctx.from.link,
                    MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                        interval_us,
                        message_id: id as u16,
                    }),
                ));
                return (MavResult::MAV_RESULT_ACCEPTED, false);
            }
            MAV_CMD_REQUEST_MESSAGE => return (self.request_message(ctx, p1, out), false),
            // The older request MAVSDK alternates with REQUEST_MESSAGE(148).
            MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                if p1 == 1.0 {
                    out.push(Outgoing::to(
                        ctx.from.link,
                        autopilot_version(&self.identity),
                    ));
                }
                return (MavResult::MAV_RESULT_ACCEPTED, false);
            }
            MAV_CMD_GET_HOME_POSITION => {
                return (
                    self.request_message(ctx, HOME_POSITION_DATA::ID as f32, out),
                    false,
                );
            }
            _ => return (MavResult::MAV_RESULT_UNSUPPORTED, false),
        };
        (self.outcome(commander.request(request)), true)
    }

    fn set_interval(&mut self, link: usize, id: f32, interval_us: f32) -> MavResult {
        // PX4 refuses HEARTBEAT and messages it has no stream for with
        // MAV_RESULT_FAILED (`MavlinkReceiver::set_message_interval`).
        let Some(stream) = message_id(id).and_then(Stream::from_message_id) else {
            return MavResult::MAV_RESULT_FAILED;
        };
        let streams = &mut self.links[link];
        let i = stream as usize;
        streams.interval[i] = match interval_us {
            // -1: off.
            v if v < 0.0 => None,
            // 0: the default rate.
            0.0 => Some(stream.default_interval(streams.profile)),
            v if v.is_finite() => Some(Duration::from_micros(v as u64)),
            _ => return MavResult::MAV_RESULT_FAILED,
        };
        streams.due[i] = Duration::ZERO;
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn request_message(&mut self, ctx: &Context, id: f32, out: &mut Vec<Outgoing>) -> MavResult {
        let Some(id) = message_id(id) else {
            return MavResult::MAV_RESULT_DENIED;
        };
        let message = if id == AUTOPILOT_VERSION_DATA::ID {
            Some(autopilot_version(&self.identity))
        } else if id == HEARTBEAT_DATA::ID {
            Some(heartbeat(ctx.vehicle))
        } else if let Some(stream) = Stream::from_message_id(id) {
            build(stream, ctx.now, ctx.vehicle, ctx.params, ctx.store)
        } else {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        };
        match message {
            Some(m) => {
                out.push(Outgoing::to(ctx.from.link, m));
                MavResult::MAV_RESULT_ACCEPTED
            }
            // A stream without data yet (no home, no position estimate):
            // valid, but not now.
            None => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        }
    }

    /// The result for an outcome; refusals are also reported as STATUSTEXT.
    fn outcome(&mut self, outcome: Outcome) -> MavResult {
        match outcome {
            Outcome::Accepted => MavResult::MAV_RESULT_ACCEPTED,
            Outcome::InProgress => MavResult::MAV_RESULT_IN_PROGRESS,
            Outcome::Denied(reason) => self.deny(&reason),
            Outcome::Unsupported => MavResult::MAV_RESULT_UNSUPPORTED,
            Outcome::Failed(reason) => {
                self.status_text(MavSeverity::MAV_SEVERITY_ERROR, &reason);
                MavResult::MAV_RESULT_FAILED
            }
        }
    }

    /// PX4 reports refusals as critical messages ("Arming denied: ...").
    fn deny(&mut self, reason: &str) -> MavResult {
        self.status_text(MavSeverity::MAV_SEVERITY_CRITICAL, reason);
        MavResult::MAV_RESULT_DENIED
    }
}

/// What a command handler reads.
struct Context<'a> {
    now: Duration,
    from: Sender,
    vehicle: &'a VehicleStatus,
    params: &'a Params,
    store: &'a MissionStore,
}

/// A message id in a float command parameter.
fn message_id(p: f32) -> Option<u32> {
    (p >= 0.0 && p.fract() == 0.0 && p < 16_777_216.0).then_some(p as u32)
}

/// The next due time of a periodic message just sent: one interval on, or
/// one interval from now if the caller fell behind (no bursts to catch up).
fn next_due(due: Duration, interval: Duration, now: Duration) -> Duration {
    let next = due + interval;
    if next <= now { now + interval } else { next }
}

fn ack(to: Sender, command: MavCmd, result: MavResult) -> Outgoing {
    Outgoing::to(
        to.link,
        MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: to.system_id,
            target_component: to.component_id,
        }),
    )
}

fn heartbeat(vehicle: &VehicleStatus) -> MavMessage {
    // The custom mode carries the PX4 mode; the generic flags let a ground
    // station that does not decode PX4 modes tell manual from automatic.
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if vehicle.armed {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    base_mode |= match vehicle.mode.main {
        Px4Mode::MAIN_AUTO | Px4Mode::MAIN_OFFBOARD => {
            MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
        }
        _ => MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
    };
    let system_status = if vehicle.failsafe {
        MavState::MAV_STATE_CRITICAL
    } else if vehicle.armed {
        MavState::MAV_STATE_ACTIVE
    } else {
        MavState::MAV_STATE_STANDBY
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: vehicle.mode.custom_mode(),
        mavtype: MavType::MAV_TYPE_AIRSHIP,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode,
        system_status,
        ..HEARTBEAT_DATA::DEFAULT
    })
}

/// PX4's version encoding (`px4_firmware_version`, `lib/version/version.h`):
/// major << 24 | minor << 16 | patch << 8 | type, where the type is 0 dev,
/// 64 alpha, 128 beta, 192 release candidate, 255 release.
pub fn firmware_version(version: &str) -> u32 {
    let (numbers, pre) = version.split_once('-').unwrap_or((version, ""));
    let mut parts = numbers
        .split('.')
        .map(|p| p.parse::<u32>().unwrap_or(0).min(255));
    let (major, minor, patch) = (
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
    );
    let kind = match pre {
        "" => 255,
        p if p.starts_with("rc") => 192,
        p if p.starts_with("beta") => 128,
        p if p.starts_with("alpha") => 64,
        _ => 0,
    };
    major << 24 | minor << 16 | patch << 8 | kind
}

/// The capabilities that are true of these services: MISSION_INT (without
/// it MAVSDK refuses mission transfers, `mavlink_mission_transfer_client.cpp`),
/// COMMAND_INT, float and bytewise-encoded parameters, MAVLink 2, geofence
/// and rally plans. MISSION_FLOAT is left out: MISSION_ITEM is deprecated
/// and only answered for old peers.
fn autopilot_version(identity: &Identity) -> MavMessage {
    // PARAM_FLOAT is deprecated in favour of the encoding flags, but PX4 still
    // sets it (`Mavlink::send_autopilot_capabilities`) and older ground
    // stations look for it.
    #[allow(deprecated)]
    let param_float = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT;
    let capabilities = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | param_float
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY;
    let version = firmware_version(env!("CARGO_PKG_VERSION"));
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities,
        uid: identity.uid,
        flight_sw_version: version,
        middleware_sw_version: version,
        ..AUTOPILOT_VERSION_DATA::DEFAULT
    })
}

fn time_boot_ms(now: Duration) -> u32 {
    now.as_millis() as u32
}

fn deg_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// A stream's message, or `None` when there is nothing to say yet (no
/// position estimate, no home).
fn build(
    stream: Stream,
    now: Duration,
    vehicle: &VehicleStatus,
    params: &Params,
    store: &MissionStore,
) -> Option<MavMessage> {
    let v = vehicle;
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
                h_acc: mm(gps.eph_m),
                v_acc: mm(gps.epv_m),
                ..GPS_RAW_INT_DATA::DEFAULT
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
        Stream::MissionCurrent => mission::mission_current(v.mission_current, v, store),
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
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: enabled,
        onboard_control_sensors_health: health,
        voltage_battery: (b.voltage_v * 1000.0).round() as u16,
        current_battery: b.current_a.map_or(-1, |a| (a * 100.0).round() as i16),
        battery_remaining: b.remaining.map_or(-1, |r| (r * 100.0).round() as i8),
        ..SYS_STATUS_DATA::DEFAULT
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
        charge_state,
        ..BATTERY_STATUS_DATA::DEFAULT
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::mission::ItemFrame;
    use crate::autopilot::mission::MissionItem;
    use crate::autopilot::testing::{API, FakeCommander, GCS, HOME, flying};
    use crate::autopilot::{Battery, Sensor};
    use MavCmd::*;
    use MavResult::*;
    use mavlink::dialects::common::{MissionState, SET_MODE_DATA, STATUSTEXT_DATA};

    const MS: Duration = Duration::from_millis(1);
    const NAN: f32 = f32::NAN;

    struct Harness {
        link: VehicleLink,
        vehicle: VehicleStatus,
        params: Params,
        store: MissionStore,
        commander: FakeCommander,
        now: Duration,
    }

    impl Harness {
        fn new() -> Self {
            Harness {
                link: VehicleLink::new(
                    Identity::default(),
                    &[StreamProfile::Normal, StreamProfile::Onboard],
                ),
                vehicle: flying(),
                params: Params::default(),
                store: MissionStore::default(),
                commander: FakeCommander::accepting(),
                now: Duration::ZERO,
            }
        }

        fn send(&mut self, from: Sender, message: MavMessage) -> Vec<Outgoing> {
            let mut out = Vec::new();
            self.link.handle(
                self.now,
                from,
                &message,
                &self.vehicle,
                &self.params,
                &self.store,
                &mut self.commander,
                &mut out,
            );
            out
        }

        fn tick(&mut self) -> Vec<Outgoing> {
            let mut out = Vec::new();
            self.link
                .tick(self.now, &self.vehicle, &self.params, &self.store, &mut out);
            out
        }

        /// Ticks every millisecond for `duration`; every message sent.
        fn run(&mut self, duration: Duration) -> Vec<Outgoing> {
            let end = self.now + duration;
            let mut all = Vec::new();
            while self.now < end {
                all.extend(self.tick());
                self.now += MS;
            }
            all
        }

        fn long(&mut self, from: Sender, command: MavCmd, p: [f32; 7]) -> Vec<Outgoing> {
            self.send(from, long(command, p))
        }

        /// The result of a command from the GCS.
        fn result(&mut self, command: MavCmd, p: [f32; 7]) -> MavResult {
            let out = self.long(GCS, command, p);
            only_ack(&out).result
        }
    }

    fn long(command: MavCmd, p: [f32; 7]) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    }

    fn int(command: MavCmd, frame: MavFrame, p: [f32; 4], x: i32, y: i32, z: f32) -> MavMessage {
        MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            x,
            y,
            z,
            command,
            target_system: 1,
            target_component: 1,
            frame,
            current: 0,
            autocontinue: 0,
        })
    }

    fn only_ack(out: &[Outgoing]) -> COMMAND_ACK_DATA {
        let acks: Vec<_> = out
            .iter()
            .filter_map(|o| match &o.message {
                MavMessage::COMMAND_ACK(a) => Some(a.clone()),
                _ => None,
            })
            .collect();
        assert_eq!(acks.len(), 1, "{out:?}");
        acks[0].clone()
    }

    fn count(out: &[Outgoing], link: usize, id: u32) -> usize {
        out.iter()
            .filter(|o| o.route == Route::Link(link) && o.message.message_id() == id)
            .count()
    }

    fn first(out: &[Outgoing], id: u32) -> &MavMessage {
        &out.iter()
            .find(|o| o.message.message_id() == id)
            .unwrap_or_else(|| panic!("no message {id} in {out:?}"))
            .message
    }

    fn texts(out: &[Outgoing]) -> Vec<(Route, MavSeverity, String)> {
        out.iter()
            .filter_map(|o| match &o.message {
                MavMessage::STATUSTEXT(STATUSTEXT_DATA { severity, text, .. }) => {
                    Some((o.route, *severity, text.to_str().unwrap().to_string()))
                }
                _ => None,
            })
            .collect()
    }

    use mavlink::Message;

    #[test]
    fn heartbeat_identifies_a_px4_airship_once_a_second() {
        let mut h = Harness::new();
        let out = h.run(Duration::from_secs(10));
        for link in [0, 1] {
            assert_eq!(count(&out, link, HEARTBEAT_DATA::ID), 10);
        }
        let MavMessage::HEARTBEAT(hb) = first(&out, HEARTBEAT_DATA::ID) else {
            unreachable!()
        };
        assert_eq!(
            (hb.mavtype, hb.autopilot),
            (MavType::MAV_TYPE_AIRSHIP, MavAutopilot::MAV_AUTOPILOT_PX4)
        );
        assert_eq!(hb.custom_mode, 0x0404_0000);
        assert!(hb.base_mode.contains(
            MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
        ));
        assert_eq!(
            (hb.system_status, hb.mavlink_version),
            (MavState::MAV_STATE_ACTIVE, 3)
        );

        let mut v = flying();
        v.armed = false;
        v.mode = Px4Mode::POSCTL;
        let MavMessage::HEARTBEAT(hb) = heartbeat(&v) else {
            unreachable!()
        };
        assert!(
            !hb.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(
            (hb.system_status, hb.custom_mode),
            (MavState::MAV_STATE_STANDBY, 0x0003_0000)
        );
        v.failsafe = true;
        let MavMessage::HEARTBEAT(hb) = heartbeat(&v) else {
            unreachable!()
        };
        assert_eq!(hb.system_status, MavState::MAV_STATE_CRITICAL);
    }

    #[test]
    fn default_rates_follow_px4_normal_and_onboard_modes() {
        let mut h = Harness::new();
        let out = h.run(Duration::from_secs(10));
        for stream in Stream::ALL {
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
            h.link.interval(0, Stream::Attitude),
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
        assert_eq!(
            h.result(MAV_CMD_SET_MESSAGE_INTERVAL, set(ATTITUDE_DATA::ID, NAN)),
            MAV_RESULT_FAILED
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
    fn firmware_version_in_px4_encoding() {
        assert_eq!(firmware_version("0.1.0"), 0x0001_00FF);
        assert_eq!(firmware_version("1.14.3"), 0x010E_03FF);
        assert_eq!(firmware_version("2.0.1-rc.2"), 0x0200_01C0);
        assert_eq!(firmware_version("1.2.3-beta1"), 0x0102_0380);
        assert_eq!(firmware_version("1.2.3-alpha"), 0x0102_0340);
        assert_eq!(firmware_version("1.2.3-dev"), 0x0102_0300);
    }

    #[test]
    fn every_command_is_acknowledged_to_its_sender() {
        let mut h = Harness::new();
        let out = h.long(
            API,
            MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, NAN, NAN, NAN, NAN, NAN],
        );
        let ack = only_ack(&out);
        assert_eq!(
            (
                ack.command,
                ack.result,
                ack.target_system,
                ack.target_component
            ),
            (MAV_CMD_COMPONENT_ARM_DISARM, MAV_RESULT_ACCEPTED, 245, 190)
        );
        assert_eq!(out[0].route, Route::Link(1));
        assert_eq!(h.commander.requests, [Request::Arm { force: false }]);

        assert_eq!(
            h.result(
                MAV_CMD_COMPONENT_ARM_DISARM,
                [0.0, FORCE_MAGIC, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(h.commander.requests[1], Request::Disarm { force: true });
        assert_eq!(
            h.result(MAV_CMD_COMPONENT_ARM_DISARM, [NAN; 7]),
            MAV_RESULT_DENIED
        );
        assert_eq!(h.result(MAV_CMD_NAV_LAND, [NAN; 7]), MAV_RESULT_ACCEPTED);
        assert_eq!(
            h.result(MAV_CMD_NAV_RETURN_TO_LAUNCH, [NAN; 7]),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.commander.requests[2..],
            [Request::Land, Request::ReturnToLaunch]
        );

        // Anything else: UNSUPPORTED, never silence.
        assert_eq!(
            h.result(MAV_CMD_DO_SET_SERVO, [1.0, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            MAV_RESULT_UNSUPPORTED
        );
        assert_eq!(
            h.result(
                MAV_CMD_REQUEST_PROTOCOL_VERSION,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MAV_RESULT_UNSUPPORTED
        );
        assert_eq!(h.commander.requests.len(), 4);

        // Broadcast targets are for us, other systems' and components' are not.
        let mut to = |system: u8, component: u8| {
            let MavMessage::COMMAND_LONG(mut m) = long(MAV_CMD_NAV_LAND, [NAN; 7]) else {
                unreachable!()
            };
            (m.target_system, m.target_component) = (system, component);
            h.send(GCS, MavMessage::COMMAND_LONG(m)).len()
        };
        assert_eq!((to(0, 0), to(1, 0), to(2, 1), to(1, 100)), (1, 1, 0, 0));
    }

    #[test]
    fn a_resent_command_is_not_executed_twice() {
        let mut h = Harness::new();
        let arm = [1.0, 0.0, NAN, NAN, NAN, NAN, NAN];
        h.long(API, MAV_CMD_COMPONENT_ARM_DISARM, arm);
        h.now = Duration::from_millis(500);
        // MAVSDK's resend; the confirmation field is not part of the identity.
        let MavMessage::COMMAND_LONG(mut resend) = long(MAV_CMD_COMPONENT_ARM_DISARM, arm) else {
            unreachable!()
        };
        resend.confirmation = 1;
        let out = h.send(API, MavMessage::COMMAND_LONG(resend.clone()));
        assert_eq!(only_ack(&out).result, MAV_RESULT_ACCEPTED);
        assert_eq!(h.commander.requests.len(), 1);

        // Another command meanwhile does not make the resend new.
        h.long(API, MAV_CMD_NAV_TAKEOFF, [NAN; 7]);
        h.now = Duration::from_millis(1500);
        h.send(API, MavMessage::COMMAND_LONG(resend.clone()));
        assert_eq!(h.commander.requests.len(), 2);
        // The same command from someone else is theirs to give.
        h.send(GCS, MavMessage::COMMAND_LONG(resend.clone()));
        assert_eq!(h.commander.requests.len(), 3);
        // Long after: a new command.
        h.now = Duration::from_millis(2600);
        h.send(API, MavMessage::COMMAND_LONG(resend));
        assert_eq!(h.commander.requests.len(), 4);
    }

    #[test]
    fn a_refused_command_is_reported_and_evaluated_again() {
        let mut h = Harness::new();
        h.commander.answer = Outcome::Denied("Arming denied: battery low".into());
        let arm = [1.0, 0.0, NAN, NAN, NAN, NAN, NAN];
        let out = h.long(GCS, MAV_CMD_COMPONENT_ARM_DISARM, arm);
        assert_eq!(only_ack(&out).result, MAV_RESULT_DENIED);
        assert_eq!(
            texts(&out),
            [(
                Route::All,
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "Arming denied: battery low".to_string()
            )]
        );
        h.commander.answer = Outcome::Accepted;
        assert_eq!(
            h.result(MAV_CMD_COMPONENT_ARM_DISARM, arm),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(h.commander.requests.len(), 2);

        h.commander.answer = Outcome::Failed("Motor 2 failed".into());
        let out = h.long(GCS, MAV_CMD_NAV_LAND, [NAN; 7]);
        assert_eq!(only_ack(&out).result, MAV_RESULT_FAILED);
        assert_eq!(texts(&out)[0].1, MavSeverity::MAV_SEVERITY_ERROR);
        h.commander.answer = Outcome::Unsupported;
        assert_eq!(
            h.result(MAV_CMD_NAV_RETURN_TO_LAUNCH, [NAN; 7]),
            MAV_RESULT_UNSUPPORTED
        );
    }

    #[test]
    fn in_progress_commands_get_their_final_ack_later() {
        let mut h = Harness::new();
        h.commander.answer = Outcome::InProgress;
        let out = h.long(API, MAV_CMD_NAV_TAKEOFF, [NAN; 7]);
        assert_eq!(only_ack(&out).result, MAV_RESULT_IN_PROGRESS);
        h.now = Duration::from_secs(3);
        assert_eq!(
            only_ack(&h.long(API, MAV_CMD_NAV_TAKEOFF, [NAN; 7])).result,
            MAV_RESULT_IN_PROGRESS
        );
        assert_eq!(h.commander.requests.len(), 1, "in progress, however long");

        let mut out = Vec::new();
        h.now = Duration::from_secs(10);
        h.link
            .finish_command(h.now, MAV_CMD_NAV_TAKEOFF, Outcome::Accepted, &mut out);
        let ack = only_ack(&out);
        assert_eq!(
            (out[0].route, ack.result, ack.target_system),
            (Route::Link(1), MAV_RESULT_ACCEPTED, 245)
        );
        assert_eq!(
            only_ack(&h.long(API, MAV_CMD_NAV_TAKEOFF, [NAN; 7])).result,
            MAV_RESULT_ACCEPTED,
            "a late resend sees the end"
        );
        out.clear();
        h.link
            .finish_command(h.now, MAV_CMD_NAV_TAKEOFF, Outcome::Accepted, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn takeoff_altitude_defaults_to_mis_takeoff_alt_above_home() {
        let mut h = Harness::new();
        h.long(GCS, MAV_CMD_NAV_TAKEOFF, [NAN; 7]);
        h.long(
            GCS,
            MAV_CMD_NAV_TAKEOFF,
            [NAN, NAN, NAN, NAN, NAN, NAN, 600.0],
        );
        h.send(
            GCS,
            int(
                MAV_CMD_NAV_TAKEOFF,
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                [NAN; 4],
                i32::MAX,
                i32::MAX,
                30.0,
            ),
        );
        assert_eq!(
            h.commander.requests,
            [
                Request::Takeoff { alt_msl_m: 498.0 },
                Request::Takeoff { alt_msl_m: 600.0 },
                Request::Takeoff { alt_msl_m: 518.0 }
            ]
        );
        h.vehicle.home = None;
        h.long(API, MAV_CMD_NAV_TAKEOFF, [NAN; 7]);
        assert_eq!(
            h.commander.requests[3],
            Request::Takeoff { alt_msl_m: 518.0 },
            "from the current altitude"
        );
        h.vehicle.global = None;
        assert_eq!(h.result(MAV_CMD_NAV_TAKEOFF, [NAN; 7]), MAV_RESULT_DENIED);
        assert_eq!(h.commander.requests.len(), 4);
    }

    #[test]
    fn modes_by_command_and_by_set_mode() {
        let mut h = Harness::new();
        // MAVSDK: param1 = custom | armed, param2 main, param3 sub.
        assert_eq!(
            h.result(MAV_CMD_DO_SET_MODE, [129.0, 4.0, 4.0, NAN, NAN, NAN, NAN]),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_SET_MODE, [1.0, 3.0, NAN, NAN, NAN, NAN, NAN]),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_SET_MODE, [4.0, 4.0, 4.0, NAN, NAN, NAN, NAN]),
            MAV_RESULT_DENIED
        );
        // QGroundControl: SET_MODE with the whole custom mode.
        let set_mode = |base_mode, mode: Px4Mode| {
            MavMessage::SET_MODE(SET_MODE_DATA {
                custom_mode: mode.custom_mode(),
                target_system: 1,
                base_mode,
            })
        };
        let out = h.send(
            GCS,
            set_mode(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Px4Mode::RTL),
        );
        let ack = only_ack(&out);
        assert_eq!(
            (ack.command, ack.result, ack.target_system),
            (MAV_CMD_DO_SET_MODE, MAV_RESULT_ACCEPTED, 255)
        );
        assert_eq!(
            h.commander.requests,
            [
                Request::SetMode(Px4Mode::MISSION),
                Request::SetMode(Px4Mode::POSCTL),
                Request::SetMode(Px4Mode::RTL)
            ]
        );
        let out = h.send(
            GCS,
            set_mode(MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED, Px4Mode::RTL),
        );
        assert_eq!(only_ack(&out).result, MAV_RESULT_DENIED);
        assert_eq!(h.commander.requests.len(), 3);
    }

    #[test]
    fn reposition_in_every_frame() {
        let mut h = Harness::new();
        use MavFrame::*;
        let (x, y) = (473_980_000, 85_460_000);
        let quarter = std::f32::consts::FRAC_PI_2;
        h.send(
            API,
            int(
                MAV_CMD_DO_REPOSITION,
                MAV_FRAME_GLOBAL_INT,
                [-1.0, 1.0, 0.0, quarter],
                x,
                y,
                520.0,
            ),
        );
        h.send(
            API,
            int(
                MAV_CMD_DO_REPOSITION,
                MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                [2.5, 0.0, 0.0, NAN],
                x,
                y,
                15.0,
            ),
        );
        h.send(
            API,
            int(
                MAV_CMD_DO_REPOSITION,
                MAV_FRAME_GLOBAL,
                [NAN; 4],
                i32::MAX,
                i32::MAX,
                NAN,
            ),
        );
        h.long(
            API,
            MAV_CMD_DO_REPOSITION,
            [3.0, 0.0, 0.0, NAN, 47.5, 8.5, 500.0],
        );
        let Request::Reposition {
            target,
            speed_mps,
            yaw_deg,
        } = &h.commander.requests[0]
        else {
            panic!()
        };
        assert!((target.lat_deg - 47.398).abs() < 1e-9 && (target.lon_deg - 8.546).abs() < 1e-9);
        assert_eq!((target.alt_msl_m, *speed_mps), (520.0, None));
        assert!(
            (yaw_deg.unwrap() - 90.0).abs() < 1e-4,
            "param4 is in radians"
        );
        let Request::Reposition {
            target,
            speed_mps,
            yaw_deg,
        } = &h.commander.requests[1]
        else {
            panic!()
        };
        assert_eq!(
            (target.alt_msl_m, *speed_mps, *yaw_deg),
            (HOME.alt_msl_m + 15.0, Some(2.5), None)
        );
        let here = flying().global.unwrap();
        let Request::Reposition { target, .. } = &h.commander.requests[2] else {
            panic!()
        };
        assert_eq!(
            (target.lat_deg, target.lon_deg, target.alt_msl_m),
            (here.lat_deg, here.lon_deg, here.alt_msl_m)
        );
        let Request::Reposition {
            target, speed_mps, ..
        } = &h.commander.requests[3]
        else {
            panic!()
        };
        assert_eq!(
            (target.lat_deg, target.lon_deg, target.alt_msl_m, *speed_mps),
            (47.5, 8.5, 500.0, Some(3.0))
        );

        // Local frames, bad coordinates and no home for a relative altitude.
        let out = h.send(
            API,
            int(
                MAV_CMD_DO_REPOSITION,
                MAV_FRAME_LOCAL_NED,
                [NAN; 4],
                10,
                10,
                -5.0,
            ),
        );
        assert_eq!(only_ack(&out).result, MAV_RESULT_DENIED);
        assert_eq!(
            h.result(
                MAV_CMD_DO_REPOSITION,
                [NAN, NAN, NAN, NAN, 95.0, 8.5, 500.0]
            ),
            MAV_RESULT_DENIED
        );
        h.vehicle.home = None;
        let out = h.send(
            API,
            int(
                MAV_CMD_DO_REPOSITION,
                MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                [NAN; 4],
                x,
                y,
                15.0,
            ),
        );
        assert_eq!(only_ack(&out).result, MAV_RESULT_DENIED);
        assert_eq!(h.commander.requests.len(), 4);
    }

    #[test]
    fn speed_home_and_mission_commands() {
        let mut h = Harness::new();
        h.long(
            API,
            MAV_CMD_DO_CHANGE_SPEED,
            [1.0, 5.0, -1.0, 0.0, 0.0, 0.0, 0.0],
        );
        h.long(
            API,
            MAV_CMD_DO_CHANGE_SPEED,
            [0.0, -2.0, -1.0, 0.0, 0.0, 0.0, 0.0],
        );
        assert_eq!(
            h.result(
                MAV_CMD_DO_CHANGE_SPEED,
                [1.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(
                MAV_CMD_DO_CHANGE_SPEED,
                [9.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MAV_RESULT_DENIED
        );
        assert_eq!(
            h.commander.requests,
            [
                Request::ChangeSpeed {
                    kind: SpeedKind::Ground,
                    speed_mps: Some(5.0)
                },
                Request::ChangeSpeed {
                    kind: SpeedKind::Air,
                    speed_mps: None
                },
            ],
            "-1: no change, nothing to ask"
        );
        h.commander.requests.clear();

        h.long(
            GCS,
            MAV_CMD_DO_SET_HOME,
            [1.0, NAN, NAN, NAN, NAN, NAN, NAN],
        );
        h.long(
            GCS,
            MAV_CMD_DO_SET_HOME,
            [0.0, NAN, NAN, NAN, 47.4, 8.5, 490.0],
        );
        assert_eq!(
            h.commander.requests,
            [
                Request::SetHome { position: None },
                Request::SetHome {
                    position: Some(GeoPoint {
                        lat_deg: f64::from(47.4f32),
                        lon_deg: 8.5,
                        alt_msl_m: 490.0
                    })
                },
            ]
        );
        h.commander.requests.clear();

        assert_eq!(
            h.result(MAV_CMD_MISSION_START, [0.0; 7]),
            MAV_RESULT_DENIED,
            "no mission"
        );
        let waypoint = MissionItem {
            command: MAV_CMD_NAV_WAYPOINT,
            frame: ItemFrame::GlobalRelativeAlt,
            autocontinue: true,
            params: [0.0; 4],
            x: 473_977_420,
            y: 85_455_940,
            z: 20.0,
        };
        h.store = MissionStore::with_mission(vec![waypoint; 3]);
        assert_eq!(
            h.result(MAV_CMD_MISSION_START, [1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            MAV_RESULT_ACCEPTED
        );
        let out = h.long(
            GCS,
            MAV_CMD_DO_SET_MISSION_CURRENT,
            [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        assert_eq!(only_ack(&out).result, MAV_RESULT_ACCEPTED);
        assert!(out.iter().any(|o| o.route == Route::All
            && matches!(&o.message, MavMessage::MISSION_CURRENT(c) if c.seq == 2)));
        assert_eq!(
            h.result(
                MAV_CMD_DO_SET_MISSION_CURRENT,
                [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MAV_RESULT_DENIED
        );
        assert_eq!(
            h.commander.requests,
            [
                Request::MissionStart { first: 1, last: 2 },
                Request::SetMissionCurrent(2)
            ]
        );
    }

    #[test]
    fn timesync_requests_are_answered_with_our_time() {
        let mut h = Harness::new();
        h.now = Duration::from_secs(5);
        let request = |tc1| {
            MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1,
                ts1: 123,
                target_system: 0,
                target_component: 0,
            })
        };
        let out = h.send(API, request(0));
        let [
            Outgoing {
                route: Route::Link(1),
                message: MavMessage::TIMESYNC(t),
            },
        ] = &out[..]
        else {
            panic!("{out:?}")
        };
        assert_eq!(
            (t.tc1, t.ts1, t.target_system, t.target_component),
            (5_000_000_000, 123, 245, 190)
        );
        assert!(
            h.send(API, request(77)).is_empty(),
            "a reply to someone else's request"
        );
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
        let msg = |s| build(s, now, &v, &params, &store).unwrap();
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

    #[test]
    fn queued_status_texts_go_to_every_link_once() {
        let mut h = Harness::new();
        h.link
            .status_text(MavSeverity::MAV_SEVERITY_NOTICE, "Low battery, returning");
        let out = h.tick();
        assert_eq!(
            texts(&out),
            [(
                Route::All,
                MavSeverity::MAV_SEVERITY_NOTICE,
                "Low battery, returning".to_string()
            )]
        );
        h.now = MS;
        assert!(texts(&h.tick()).is_empty());
    }

    #[test]
    fn only_ground_station_heartbeats_count_for_link_loss() {
        let mut h = Harness::new();
        let beat = |mavtype| {
            MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                mavtype,
                ..HEARTBEAT_DATA::DEFAULT
            })
        };
        h.now = Duration::from_secs(2);
        h.send(API, beat(MavType::MAV_TYPE_ONBOARD_CONTROLLER));
        assert_eq!(h.link.gcs_last_heard(), None);
        h.send(GCS, beat(MavType::MAV_TYPE_GCS));
        assert_eq!(h.link.gcs_last_heard(), Some(Duration::from_secs(2)));
    }
}

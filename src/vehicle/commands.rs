//! The command protocol: every COMMAND_LONG and COMMAND_INT addressed to
//! the vehicle gets a COMMAND_ACK for its command, addressed to its sender,
//! because MAVSDK retries and then times out on silence
//! (`mavlink_command_sender.cpp`); unknown commands get
//! MAV_RESULT_UNSUPPORTED. MAVSDK resends a command after 0.5 s with the
//! same parameters: a repeat of a command the commander accepted is
//! answered again without being executed again. SET_MODE, which
//! QGroundControl sends, is answered as MAV_CMD_DO_SET_MODE.

// SET_MODE, the `_INT` frames and the older request commands are deprecated
// in the MAVLink definitions, but QGroundControl and MAVSDK send them.
#![allow(deprecated)]

use std::time::Duration;

use mavlink::MessageData;
use mavlink::dialects::common::{
    AUTOPILOT_VERSION_DATA, AVAILABLE_MODES_DATA, COMMAND_ACK_DATA, COMMAND_INT_DATA,
    COMMAND_LONG_DATA, HEARTBEAT_DATA, HOME_POSITION_DATA, MESSAGE_INTERVAL_DATA, MavCmd, MavFrame,
    MavMessage, MavModeFlag, MavResult, MavSeverity, SET_MODE_DATA,
};

use super::identity::{autopilot_version, heartbeat};
use super::mission_items::MAX_ALTITUDE_M;
use super::reach::Reach;
use super::status_text::StatusQueue;
use super::telemetry::{Source, Stream, Telemetry, build};
use super::{Identity, Outgoing, Sender, failure_injection, mission_protocol, modes};
use crate::autopilot::params::Params;
use crate::autopilot::plan::MissionStore;
use crate::autopilot::{Commander, GeoPoint, Outcome, Px4Mode, Request, SpeedKind, VehicleStatus};
use crate::failures::Injection;
use crate::link::{UnknownCommand, UnknownCommandAck};

/// How long a repeat of an accepted command is answered from memory.
/// MAVSDK resends after 0.5 s, up to 3 times (`mavlink_command_sender.cpp`,
/// `timeout_s` and `retries_to_do`), so its last resend comes 1.5 s after
/// the first.
const REPEAT_WINDOW: Duration = Duration::from_secs(2);
/// MAV_CMD_COMPONENT_ARM_DISARM param2: arm or disarm regardless of checks.
const FORCE_MAGIC: f32 = 21196.0;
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

    /// [`Command::target`] if within NAV_TGT_MAX_DIST of the ship
    /// ([`Reach`]); a refusal starts with `refusal`.
    fn target_within_reach(&self, ctx: &Context, refusal: &str) -> Result<GeoPoint, String> {
        let target = self.target(ctx.vehicle)?;
        Reach::new(ctx.vehicle, ctx.params)
            .check(&target)
            .map_err(|e| format!("{refusal}{e}"))?;
        Ok(target)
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
        if self.z.abs() > MAX_ALTITUDE_M {
            return Err(format!(
                "Altitude {} m is beyond ±{MAX_ALTITUDE_M} m",
                self.z
            ));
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
/// Commands remembered to answer resends, and those waiting for their
/// final ACK.
#[derive(Debug, Default)]
pub struct Commands {
    recent: Vec<Recent>,
    /// Commands answered IN_PROGRESS, waiting for their final ACK.
    pending: Vec<(Sender, MavCmd)>,
}

/// What a command reads, and the services it may change.
pub struct Context<'a> {
    pub now: Duration,
    /// The link clock (see `Services::set_link_clock`).
    pub link_now: Duration,
    pub from: Sender,
    pub identity: &'a Identity,
    pub vehicle: &'a VehicleStatus,
    pub params: &'a Params,
    pub store: &'a MissionStore,
    pub telemetry: &'a mut Telemetry,
    pub texts: &'a mut StatusQueue,
    /// The airframe's motor channels, in PX4's motor order.
    pub motor_channels: &'a [usize],
    /// Failures to inject into the simulator (MAV_CMD_INJECT_FAILURE).
    pub injections: &'a mut Vec<Injection>,
}

impl Commands {
    /// A COMMAND_LONG.
    pub fn long(
        &mut self,
        ctx: &mut Context,
        m: &COMMAND_LONG_DATA,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) {
        self.command(ctx, Command::from_long(m), commander, out);
    }

    /// A COMMAND_INT.
    pub fn int(
        &mut self,
        ctx: &mut Context,
        m: &COMMAND_INT_DATA,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) {
        self.command(ctx, Command::from_int(m), commander, out);
    }

    /// QGroundControl's PX4 plugin sets modes with SET_MODE and the full
    /// custom mode. PX4 turns it into MAV_CMD_DO_SET_MODE from the sender and
    /// acknowledges that (`handle_message_set_mode` in `mavlink_receiver.cpp`).
    pub fn set_mode(
        &mut self,
        ctx: &mut Context,
        m: &SET_MODE_DATA,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) {
        let result = if m
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        {
            let mode = Px4Mode::from_custom_mode(m.custom_mode);
            outcome(ctx.texts, commander.request(Request::SetMode(mode)))
        } else {
            deny(ctx.texts, "Only PX4 custom modes can be set")
        };
        self.pending_if_in_progress(result, ctx.from, MavCmd::MAV_CMD_DO_SET_MODE);
        out.push(ack(ctx.from, MavCmd::MAV_CMD_DO_SET_MODE, result));
    }

    /// The final ACK of commands answered IN_PROGRESS; resends in the
    /// next moments get the same answer.
    pub fn finish(
        &mut self,
        link_now: Duration,
        command: MavCmd,
        result: Outcome,
        texts: &mut StatusQueue,
        out: &mut Vec<Outgoing>,
    ) {
        let result = outcome(texts, result);
        for r in &mut self.recent {
            if r.command.id == command && r.result == MavResult::MAV_RESULT_IN_PROGRESS {
                r.result = result;
                r.at = link_now;
            }
        }
        self.pending.retain(|&(from, id)| {
            if id == command {
                out.push(ack(from, command, result));
            }
            id != command
        });
    }

    fn command(
        &mut self,
        ctx: &mut Context,
        command: Command,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) {
        // A command still in progress stays remembered until it finishes.
        let link_now = ctx.link_now;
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
        ctx: &mut Context,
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
                            deny(
                                ctx.texts,
                                &format!("Arm/disarm param1 {p1} is neither 0 nor 1"),
                            ),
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
                        Err(e) => return (deny(ctx.texts, &e), false),
                    }
                } else {
                    let ground = match (ctx.vehicle.home, ctx.vehicle.global) {
                        (Some(home), _) => home.position.alt_msl_m,
                        (None, Some(here)) => here.alt_msl_m,
                        (None, None) => {
                            return (
                                deny(ctx.texts, "Takeoff denied: no position estimate"),
                                false,
                            );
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
                    return (deny(ctx.texts, "Only PX4 custom modes can be set"), false);
                }
                let sub = if p3.is_finite() { p3 as u8 } else { 0 };
                Request::SetMode(Px4Mode::new(p2 as u8, sub))
            }
            MAV_CMD_DO_REPOSITION => {
                let target = match c.target_within_reach(ctx, "Reposition denied: ") {
                    Ok(t) => t,
                    Err(e) => return (deny(ctx.texts, &e), false),
                };
                Request::Reposition {
                    target,
                    speed_mps: (p1 > 0.0 && p1.is_finite()).then_some(p1),
                    // Radians: MAVSDK converts its yaw_deg before sending
                    // (`goto_location_async`) and PX4's navigator reads it so.
                    yaw_deg: p4.is_finite().then(|| p4.to_degrees()),
                }
            }
            // param1 radius (sign: direction, positive clockwise), param2
            // speed, param3 yaw behaviour, param4 orbits (PX4 ignores it),
            // x, y, z the centre (open: here). An airship flies the circle
            // nose first whatever the yaw behaviour asked for.
            MAV_CMD_DO_ORBIT => {
                // z is above mean sea level whatever the frame: PX4 copies it
                // to param7 and FlightTaskOrbit takes it so, and MAVSDK's
                // `do_orbit` relies on that (it sends the absolute altitude
                // in COMMAND_INT's default GLOBAL_RELATIVE_ALT frame).
                let amsl = Command {
                    position: match c.position {
                        Position::Int(x, y, _) => Position::Int(x, y, MavFrame::MAV_FRAME_GLOBAL),
                        p => p,
                    },
                    ..*c
                };
                let centre = match amsl.target_within_reach(ctx, "Orbit denied: centre ") {
                    Ok(t) => t,
                    Err(e) => return (deny(ctx.texts, &e), false),
                };
                Request::Orbit {
                    centre,
                    radius_m: p1.is_finite().then_some(f64::from(p1)),
                    speed_mps: p2.is_finite().then_some(f64::from(p2)),
                }
            }
            // PX4 answers a standard mode it cannot map with FAILED and one
            // it cannot enter now with TEMPORARILY_REJECTED
            // (`Commander::handle_command`, VEHICLE_CMD_DO_SET_STANDARD_MODE).
            MAV_CMD_DO_SET_STANDARD_MODE => {
                let standard = if p1.is_finite() {
                    p1.round() as i64
                } else {
                    -1
                };
                let Some(mode) = modes::from_standard_mode(standard) else {
                    return (MavResult::MAV_RESULT_FAILED, false);
                };
                return match commander.request(Request::SetMode(mode)) {
                    Outcome::Accepted | Outcome::InProgress => {
                        (MavResult::MAV_RESULT_ACCEPTED, true)
                    }
                    Outcome::Denied(reason) | Outcome::Failed(reason) => {
                        ctx.texts.push(MavSeverity::MAV_SEVERITY_CRITICAL, &reason);
                        (MavResult::MAV_RESULT_TEMPORARILY_REJECTED, false)
                    }
                    Outcome::Unsupported => (MavResult::MAV_RESULT_FAILED, false),
                };
            }
            MAV_CMD_DO_CHANGE_SPEED => {
                let kind = match p1 {
                    0.0 => SpeedKind::Air,
                    1.0 => SpeedKind::Ground,
                    2.0 => SpeedKind::Climb,
                    3.0 => SpeedKind::Descent,
                    _ => {
                        return (
                            deny(ctx.texts, &format!("Speed type {p1} is not 0 to 3")),
                            false,
                        );
                    }
                };
                let speed_mps = match p2 {
                    -1.0 => return (MavResult::MAV_RESULT_ACCEPTED, false),
                    -2.0 => None,
                    s if s >= 0.0 && s.is_finite() => Some(s),
                    _ => {
                        return (
                            deny(ctx.texts, &format!("Speed {p2} is not a speed")),
                            false,
                        );
                    }
                };
                Request::ChangeSpeed { kind, speed_mps }
            }
            MAV_CMD_MISSION_START => {
                if ctx.store.mission().items.is_empty() {
                    return (deny(ctx.texts, "No mission to start"), false);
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
                        Err(e) => return (deny(ctx.texts, &e), false),
                    }
                };
                Request::SetHome { position }
            }
            MAV_CMD_DO_SET_MISSION_CURRENT => {
                if !(p1 >= 0.0 && p1.fract() == 0.0 && p1 <= f32::from(u16::MAX)) {
                    return (
                        deny(ctx.texts, &format!("Mission item {p1} is not an index")),
                        false,
                    );
                }
                return match mission_protocol::set_current(
                    p1 as u16,
                    ctx.vehicle,
                    ctx.store,
                    commander,
                ) {
                    Ok(current) => {
                        out.push(Outgoing::all(current));
                        (MavResult::MAV_RESULT_ACCEPTED, true)
                    }
                    Err(reason) => (deny(ctx.texts, &reason), true),
                };
            }
            MAV_CMD_SET_MESSAGE_INTERVAL => {
                // PX4 refuses HEARTBEAT and messages it has no stream for with
                // MAV_RESULT_FAILED (`MavlinkReceiver::set_message_interval`),
                // and so a request for another response target or with
                // parameters 3 and 4 set (PX4 reads them rounded).
                let unsupported = |p: f32| p.is_finite() && (p + 0.5).trunc() != 0.0;
                if unsupported(p3) || unsupported(p4) || unsupported(c.z) {
                    return (MavResult::MAV_RESULT_FAILED, false);
                }
                let Some(stream) = message_id(p1).and_then(Stream::from_message_id) else {
                    return (MavResult::MAV_RESULT_FAILED, false);
                };
                return (ctx.telemetry.set_interval(ctx.from.link, stream, p2), false);
            }
            MAV_CMD_GET_MESSAGE_INTERVAL => {
                let Some(id) = message_id(p1) else {
                    return (MavResult::MAV_RESULT_DENIED, false);
                };
                let interval_us = ctx.telemetry.message_interval_us(ctx.from.link, id);
                out.push(Outgoing::to(
                    ctx.from.link,
                    MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                        interval_us,
                        message_id: id as u16,
                    }),
                ));
                return (MavResult::MAV_RESULT_ACCEPTED, false);
            }
            MAV_CMD_INJECT_FAILURE => {
                return (
                    failure_injection::command(
                        ctx.params,
                        ctx.motor_channels,
                        [p1, p2, p3],
                        ctx.texts,
                        ctx.injections,
                    ),
                    false,
                );
            }
            // PX4 has no case for DO_PAUSE_CONTINUE (`Commander::handle_command`
            // answers it UNSUPPORTED); its ground stations pause a mission by
            // switching to Hold (MAVSDK `MissionImpl::pause_mission_async`,
            // QGroundControl's Pause) and continue it by switching back to
            // Mission, which resumes at the current item
            // (`Mission::on_activation`). The command does just that, as
            // MAVLink defines it: param1 0 holds where the ship can stop,
            // 1 flies on from the current item.
            MAV_CMD_DO_PAUSE_CONTINUE => match p1 {
                0.0 => Request::SetMode(Px4Mode::HOLD),
                1.0 => Request::SetMode(Px4Mode::MISSION),
                _ => {
                    return (
                        deny(
                            ctx.texts,
                            &format!("Pause/continue param1 {p1} is neither 0 nor 1"),
                        ),
                        false,
                    );
                }
            },
            // As a command, loiter at x, y, z with no end: a reposition to
            // there and Hold (MAVLink: a latitude and longitude of 0, or
            // left open, is here). PX4 itself only sends it
            // (`Navigator::check_traffic`) and answers it UNSUPPORTED.
            MAV_CMD_NAV_LOITER_UNLIM => {
                let here = Command {
                    position: match c.position {
                        Position::Long(x, y) if x == 0.0 && y == 0.0 => {
                            Position::Long(f32::NAN, f32::NAN)
                        }
                        Position::Int(0, 0, frame) => Position::Int(i32::MAX, i32::MAX, frame),
                        p => p,
                    },
                    ..*c
                };
                let target = match here.target_within_reach(ctx, "Loiter denied: ") {
                    Ok(t) => t,
                    Err(e) => return (deny(ctx.texts, &e), false),
                };
                Request::Reposition {
                    target,
                    speed_mps: None,
                    yaw_deg: None,
                }
            }
            // PX4's navigator starts the mission at its DO_LAND_START item,
            // a marker passed at once, with a landing after it; without one
            // the answer is CANCELLED (`Navigator::run`,
            // `get_land_start_available`, `hasMissionLandStart`).
            MAV_CMD_DO_LAND_START => {
                let items = &ctx.store.mission().items;
                let marker = items
                    .iter()
                    .position(|i| i.command == MAV_CMD_DO_LAND_START)
                    .filter(|&m| items[m..].iter().any(|i| i.command == MAV_CMD_NAV_LAND));
                let Some(first) = marker.and_then(|m| u16::try_from(m).ok()) else {
                    ctx.texts.push(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Planned mission landing not available",
                    );
                    return (MavResult::MAV_RESULT_CANCELLED, false);
                };
                Request::MissionStart { first, last: 0 }
            }
            // PX4's navigator stores the ROI whatever the mode and accepts
            // it (`Navigator::run`, `vehicle_roi`); how the airship faces it
            // is guidance's (`Guidance::set_roi`).
            MAV_CMD_DO_SET_ROI_LOCATION => match c.target_within_reach(ctx, "ROI denied: ") {
                Ok(t) => Request::Roi(Some(t)),
                Err(e) => return (deny(ctx.texts, &e), false),
            },
            MAV_CMD_DO_SET_ROI_NONE => Request::Roi(None),
            // PX4 answers DO_FENCE_ENABLE UNSUPPORTED; this is MAVLink's and
            // ArduPilot's (`GCS_MAVLINK::handle_command_do_fence_enable`):
            // 0 disable, 1 enable, 2 disable the floor only. The fence here
            // has no floor (GF_MAX_VER_DIST is a ceiling), so 2 changes
            // nothing.
            MAV_CMD_DO_FENCE_ENABLE => match p1 {
                0.0 => Request::FenceEnable(false),
                1.0 => Request::FenceEnable(true),
                2.0 => return (MavResult::MAV_RESULT_ACCEPTED, false),
                _ => {
                    return (
                        deny(
                            ctx.texts,
                            &format!("Fence enable param1 {p1} is not 0, 1 or 2"),
                        ),
                        false,
                    );
                }
            },
            MAV_CMD_DO_MOTOR_TEST => match motor_test(ctx, c) {
                Ok(request) => request,
                Err(result) => return (result, false),
            },
            MAV_CMD_REQUEST_MESSAGE => return (self.request_message(ctx, p1, p2, out), false),
            // The older request MAVSDK alternates with REQUEST_MESSAGE(148).
            MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                if p1 == 1.0 {
                    out.push(Outgoing::to(ctx.from.link, autopilot_version(ctx.identity)));
                }
                return (MavResult::MAV_RESULT_ACCEPTED, false);
            }
            MAV_CMD_GET_HOME_POSITION => {
                return (
                    self.request_message(ctx, HOME_POSITION_DATA::ID as f32, 0.0, out),
                    false,
                );
            }
            _ => return (MavResult::MAV_RESULT_UNSUPPORTED, false),
        };
        (outcome(ctx.texts, commander.request(request)), true)
    }
    /// MAV_CMD_REQUEST_MESSAGE: message `id`; `p2` is the message's own
    /// parameter (AVAILABLE_MODES: the mode index, 0 for all).
    fn request_message(
        &mut self,
        ctx: &Context,
        id: f32,
        p2: f32,
        out: &mut Vec<Outgoing>,
    ) -> MavResult {
        let Some(id) = message_id(id) else {
            return MavResult::MAV_RESULT_DENIED;
        };
        if id == AVAILABLE_MODES_DATA::ID {
            let index = if p2.is_finite() && p2 >= 0.0 {
                p2.round() as usize
            } else {
                0
            };
            let modes = modes::available_modes(index, ctx.vehicle.selectable_modes);
            if modes.is_empty() {
                return MavResult::MAV_RESULT_DENIED;
            }
            out.extend(modes.into_iter().map(|m| Outgoing::to(ctx.from.link, m)));
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        let message = if id == AUTOPILOT_VERSION_DATA::ID {
            Some(autopilot_version(ctx.identity))
        } else if id == HEARTBEAT_DATA::ID {
            Some(heartbeat(ctx.vehicle))
        } else if let Some(stream) = Stream::from_message_id(id) {
            let source = Source {
                vehicle: ctx.vehicle,
                params: ctx.params,
                store: ctx.store,
                modes_seq: ctx.telemetry.modes_seq(),
                imu_since_us: None,
                unix_us: ctx.telemetry.unix_us(),
            };
            build(stream, ctx.now, &source)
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
}

/// A command whose id the dialect lacks, addressed to us: answered
/// UNSUPPORTED to its sender, as PX4's commander answers every command it
/// has no case for (`Commander::handle_command`, its `default:`). Nothing
/// to remember for resends: the answer cannot change.
pub fn unknown(
    identity: &Identity,
    from: Sender,
    command: &UnknownCommand,
) -> Option<UnknownCommandAck> {
    identity
        .addressed(command.target_system, command.target_component)
        .then_some(UnknownCommandAck {
            command: command.command,
            result: MavResult::MAV_RESULT_UNSUPPORTED,
            target_system: from.system_id,
            target_component: from.component_id,
        })
}

/// DO_MOTOR_TEST as PX4 1.13 read it (`Commander::handle_command_motor_test`):
/// refused unless COM_MOT_TEST_EN; param1 the motor (1-based, PX4's motor
/// order), param2 the throttle type (only MOTOR_TEST_THROTTLE_PERCENT, 0),
/// param3 the throttle in per cent (0 to 100), param4 the timeout (s; 0 or
/// more than 3 s: 3 s), param5 the motor count (more than one:
/// UNSUPPORTED). Disarmed and landed are the commander's to check.
fn motor_test(ctx: &mut Context, c: &Command) -> Result<Request, MavResult> {
    let [p1, p2, p3, p4] = c.params;
    // PX4 reads COMMAND_INT's x as param5 in degE7 (`handle_message_command_int`).
    let p5 = match c.position {
        Position::Long(x, _) => x,
        Position::Int(x, ..) => x as f32 * 1e-7,
    };
    let round = |p: f32| (p + 0.5) as i32;
    if ctx.params.int("COM_MOT_TEST_EN") != 1 {
        return Err(deny(ctx.texts, "Motor test denied: COM_MOT_TEST_EN is 0"));
    }
    if round(p2) != 0 || round(p5) > 1 {
        return Err(MavResult::MAV_RESULT_UNSUPPORTED);
    }
    let motor = round(p1);
    let channel = usize::try_from(motor - 1)
        .ok()
        .and_then(|i| ctx.motor_channels.get(i).copied());
    let Some(channel) = channel else {
        return Err(deny(
            ctx.texts,
            &format!("Motor test denied: no motor {motor}"),
        ));
    };
    if !p3.is_finite() {
        return Err(deny(ctx.texts, "Motor test denied: no throttle"));
    }
    let timeout_ms = (p4 * 1000.0 + 0.5) as i32;
    let timeout_ms = if timeout_ms <= 0 || timeout_ms > 3000 {
        3000
    } else {
        timeout_ms
    };
    Ok(Request::MotorTest {
        channel,
        thrust: (p3 / 100.0).clamp(0.0, 1.0),
        duration: Duration::from_millis(timeout_ms as u64),
    })
}

/// The result for an outcome; refusals are also reported as STATUSTEXT.
fn outcome(texts: &mut StatusQueue, outcome: Outcome) -> MavResult {
    match outcome {
        Outcome::Accepted => MavResult::MAV_RESULT_ACCEPTED,
        Outcome::InProgress => MavResult::MAV_RESULT_IN_PROGRESS,
        Outcome::Denied(reason) => deny(texts, &reason),
        Outcome::Unsupported => MavResult::MAV_RESULT_UNSUPPORTED,
        Outcome::Failed(reason) => {
            texts.push(MavSeverity::MAV_SEVERITY_ERROR, &reason);
            MavResult::MAV_RESULT_FAILED
        }
    }
}

/// PX4 reports refusals as critical messages ("Arming denied: ...").
fn deny(texts: &mut StatusQueue, reason: &str) -> MavResult {
    texts.push(MavSeverity::MAV_SEVERITY_CRITICAL, reason);
    MavResult::MAV_RESULT_DENIED
}

/// A message id in a float command parameter.
fn message_id(p: f32) -> Option<u32> {
    (p >= 0.0 && p.fract() == 0.0 && p < 16_777_216.0).then_some(p as u32)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::plan::{ItemFrame, MissionItem};
    use crate::vehicle::Route;
    use crate::vehicle::testing::*;
    use MavCmd::*;
    use MavResult::*;

    #[test]
    fn unknown_command_ids_are_unsupported_to_their_sender_if_ours() {
        use crate::link::unknown_command::CommandKind;
        let h = Harness::new();
        let command = |target_system| UnknownCommand {
            kind: CommandKind::Int,
            command: 31999,
            target_system,
            target_component: 0,
        };
        assert_eq!(
            h.services.unknown_command(API, &command(1)),
            Some(UnknownCommandAck {
                command: 31999,
                result: MAV_RESULT_UNSUPPORTED,
                target_system: 245,
                target_component: 190,
            })
        );
        assert!(h.services.unknown_command(API, &command(0)).is_some());
        assert_eq!(h.services.unknown_command(API, &command(7)), None);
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
        h.services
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
        h.services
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
    fn orbit_standard_modes_and_the_mode_list() {
        let mut h = Harness::new();
        // MAVSDK `do_orbit`: radius, speed, yaw behaviour, centre (AMSL).
        assert_eq!(
            h.result(MAV_CMD_DO_ORBIT, [-15.0, 2.0, 3.0, NAN, 47.4, 8.55, 500.0]),
            MAV_RESULT_ACCEPTED
        );
        let Request::Orbit {
            centre,
            radius_m,
            speed_mps,
        } = h.commander.requests[0].clone()
        else {
            panic!("{:?}", h.commander.requests)
        };
        assert!((centre.lat_deg - 47.4).abs() < 1e-5 && (centre.alt_msl_m - 500.0).abs() < 1e-3);
        assert_eq!((radius_m, speed_mps), (Some(-15.0), Some(2.0)));
        // Centre left open: here.
        h.result(MAV_CMD_DO_ORBIT, [20.0, NAN, NAN, NAN, NAN, NAN, NAN]);
        let Request::Orbit { centre, .. } = h.commander.requests[1].clone() else {
            panic!()
        };
        assert_eq!(centre.alt_msl_m, flying().global.unwrap().alt_msl_m);

        // MAV_STANDARD_MODE_SAFE_RECOVERY (5) is RTL; CRUISE (3), a
        // fixed-wing mode, is FAILED; a refusal is TEMPORARILY_REJECTED.
        assert_eq!(
            h.result(
                MAV_CMD_DO_SET_STANDARD_MODE,
                [5.0, NAN, NAN, NAN, NAN, NAN, NAN]
            ),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(h.commander.requests[2], Request::SetMode(Px4Mode::RTL));
        assert_eq!(
            h.result(
                MAV_CMD_DO_SET_STANDARD_MODE,
                [3.0, NAN, NAN, NAN, NAN, NAN, NAN]
            ),
            MAV_RESULT_FAILED
        );
        h.commander.answer =
            Outcome::Denied("Switching to Position is currently not available".into());
        let out = h.long(
            GCS,
            MAV_CMD_DO_SET_STANDARD_MODE,
            [1.0, NAN, NAN, NAN, NAN, NAN, NAN],
        );
        assert_eq!(only_ack(&out).result, MAV_RESULT_TEMPORARILY_REJECTED);
        assert!(texts(&out).iter().any(|t| t.2.contains("Position")));

        // REQUEST_MESSAGE(AVAILABLE_MODES, 0): every mode, then the ACK.
        let out = h.long(
            API,
            MAV_CMD_REQUEST_MESSAGE,
            [
                AVAILABLE_MODES_DATA::ID as f32,
                0.0,
                NAN,
                NAN,
                NAN,
                NAN,
                NAN,
            ],
        );
        assert_eq!(
            count(&out, 1, AVAILABLE_MODES_DATA::ID),
            Px4Mode::FLOWN.len()
        );
        assert_eq!(only_ack(&out).result, MAV_RESULT_ACCEPTED);
        let out = h.long(
            API,
            MAV_CMD_REQUEST_MESSAGE,
            [
                AVAILABLE_MODES_DATA::ID as f32,
                99.0,
                NAN,
                NAN,
                NAN,
                NAN,
                NAN,
            ],
        );
        assert_eq!(only_ack(&out).result, MAV_RESULT_DENIED);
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
        h.services
            .missions
            .store_mut()
            .clone_from(&MissionStore::with_mission(vec![waypoint; 3]));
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
    fn pause_continue_and_loiter_unlimited() {
        let mut h = Harness::new();
        let p1 = |v: f32| [v, NAN, NAN, NAN, NAN, NAN, NAN];
        assert_eq!(
            h.result(MAV_CMD_DO_PAUSE_CONTINUE, p1(0.0)),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_PAUSE_CONTINUE, p1(1.0)),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_PAUSE_CONTINUE, p1(2.0)),
            MAV_RESULT_DENIED
        );
        assert_eq!(
            h.commander.requests,
            [
                Request::SetMode(Px4Mode::HOLD),
                Request::SetMode(Px4Mode::MISSION)
            ]
        );
        h.commander.requests.clear();

        // A position, then lat/lon 0 (here) in both frames.
        h.long(
            GCS,
            MAV_CMD_NAV_LOITER_UNLIM,
            [NAN, NAN, NAN, NAN, 47.398, 8.546, 510.0],
        );
        h.long(
            GCS,
            MAV_CMD_NAV_LOITER_UNLIM,
            [NAN, NAN, NAN, NAN, 0.0, 0.0, NAN],
        );
        h.send(
            API,
            int(
                MAV_CMD_NAV_LOITER_UNLIM,
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                [NAN; 4],
                0,
                0,
                25.0,
            ),
        );
        let here = flying().global.unwrap();
        let targets: Vec<_> = h
            .commander
            .requests
            .iter()
            .map(|r| match r {
                Request::Reposition {
                    target,
                    speed_mps: None,
                    yaw_deg: None,
                } => *target,
                r => panic!("{r:?}"),
            })
            .collect();
        assert!((targets[0].lat_deg - 47.398).abs() < 1e-5 && targets[0].alt_msl_m == 510.0);
        assert_eq!(
            (targets[1].lat_deg, targets[1].lon_deg, targets[1].alt_msl_m),
            (here.lat_deg, here.lon_deg, here.alt_msl_m)
        );
        assert_eq!(
            (targets[2].lat_deg, targets[2].alt_msl_m),
            (here.lat_deg, HOME.alt_msl_m + 25.0)
        );
        // Beyond NAV_TGT_MAX_DIST: refused.
        assert_eq!(
            h.result(
                MAV_CMD_NAV_LOITER_UNLIM,
                [NAN, NAN, NAN, NAN, 48.0, 8.546, 510.0]
            ),
            MAV_RESULT_DENIED
        );
        assert_eq!(h.commander.requests.len(), 3);
    }

    #[test]
    fn land_start_jumps_to_the_marker_of_a_landing() {
        let mut h = Harness::new();
        let item = |command| MissionItem {
            command,
            frame: ItemFrame::GlobalRelativeAlt,
            autocontinue: true,
            params: [0.0; 4],
            x: 473_977_420,
            y: 85_455_940,
            z: 20.0,
        };
        let store = |h: &mut Harness, items| {
            h.services
                .missions
                .store_mut()
                .clone_from(&MissionStore::with_mission(items));
        };
        // A marker with no landing after it is no landing sequence.
        store(
            &mut h,
            vec![
                item(MAV_CMD_NAV_WAYPOINT),
                item(MAV_CMD_NAV_LAND),
                item(MAV_CMD_DO_LAND_START),
                item(MAV_CMD_NAV_WAYPOINT),
            ],
        );
        let out = h.long(GCS, MAV_CMD_DO_LAND_START, [NAN; 7]);
        assert_eq!(only_ack(&out).result, MAV_RESULT_CANCELLED);
        assert!(texts(&out)[0].2.contains("landing not available"));
        store(
            &mut h,
            vec![
                item(MAV_CMD_NAV_WAYPOINT),
                item(MAV_CMD_NAV_WAYPOINT),
                item(MAV_CMD_DO_LAND_START),
                item(MAV_CMD_NAV_WAYPOINT),
                item(MAV_CMD_NAV_LAND),
            ],
        );
        assert_eq!(
            h.result(MAV_CMD_DO_LAND_START, [NAN; 7]),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.commander.requests,
            [Request::MissionStart { first: 2, last: 0 }]
        );
    }

    #[test]
    fn roi_and_fence_enable() {
        let mut h = Harness::new();
        assert_eq!(
            h.result(
                MAV_CMD_DO_SET_ROI_LOCATION,
                [0.0, NAN, NAN, NAN, 47.3982, 8.5459, 490.0]
            ),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_SET_ROI_NONE, [0.0; 7]),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(
                MAV_CMD_DO_SET_ROI_LOCATION,
                [0.0, NAN, NAN, NAN, 95.0, 8.5459, 490.0]
            ),
            MAV_RESULT_DENIED
        );
        let Request::Roi(Some(roi)) = h.commander.requests[0] else {
            panic!("{:?}", h.commander.requests)
        };
        assert!((roi.lat_deg - 47.3982).abs() < 1e-5 && roi.alt_msl_m == 490.0);
        assert_eq!(h.commander.requests[1..], [Request::Roi(None)]);
        h.commander.requests.clear();

        let p1 = |v: f32| [v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(
            h.result(MAV_CMD_DO_FENCE_ENABLE, p1(0.0)),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_FENCE_ENABLE, p1(1.0)),
            MAV_RESULT_ACCEPTED
        );
        // No floor to disable: accepted, nothing asked.
        assert_eq!(
            h.result(MAV_CMD_DO_FENCE_ENABLE, p1(2.0)),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_FENCE_ENABLE, p1(3.0)),
            MAV_RESULT_DENIED
        );
        assert_eq!(
            h.commander.requests,
            [Request::FenceEnable(false), Request::FenceEnable(true)]
        );
    }

    #[test]
    fn motor_test_as_px4_reads_it() {
        let mut h = Harness::with(Params::default(), vec![0, 1, 2]);
        // Motor 2 at 30 % for 2 s; then a 10 s timeout is PX4's 3 s and
        // a throttle above 100 % is full.
        let test = |motor, value, timeout| [motor, 0.0, value, timeout, 0.0, NAN, NAN];
        assert_eq!(
            h.result(MAV_CMD_DO_MOTOR_TEST, test(2.0, 30.0, 2.0)),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_MOTOR_TEST, test(3.0, 150.0, 10.0)),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_MOTOR_TEST, test(1.0, 10.0, 0.0)),
            MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            h.commander.requests,
            [
                Request::MotorTest {
                    channel: 1,
                    thrust: 0.3,
                    duration: Duration::from_secs(2)
                },
                Request::MotorTest {
                    channel: 2,
                    thrust: 1.0,
                    duration: Duration::from_secs(3)
                },
                Request::MotorTest {
                    channel: 0,
                    thrust: 0.1,
                    duration: Duration::from_secs(3)
                },
            ]
        );
        // No such motor; a throttle type other than per cent, several
        // motors (UNSUPPORTED, as PX4); no throttle.
        assert_eq!(
            h.result(MAV_CMD_DO_MOTOR_TEST, test(4.0, 30.0, 1.0)),
            MAV_RESULT_DENIED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_MOTOR_TEST, test(0.0, 30.0, 1.0)),
            MAV_RESULT_DENIED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_MOTOR_TEST, [1.0, 1.0, 30.0, 1.0, 0.0, NAN, NAN]),
            MAV_RESULT_UNSUPPORTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_MOTOR_TEST, [1.0, 0.0, 30.0, 1.0, 2.0, NAN, NAN]),
            MAV_RESULT_UNSUPPORTED
        );
        assert_eq!(
            h.result(MAV_CMD_DO_MOTOR_TEST, test(1.0, NAN, 1.0)),
            MAV_RESULT_DENIED
        );
        assert_eq!(h.commander.requests.len(), 3);
        // COM_MOT_TEST_EN 0: denied.
        let mut params = Params::default();
        params
            .set("COM_MOT_TEST_EN", crate::autopilot::params::Value::Int(0))
            .unwrap();
        let mut h = Harness::with(params, vec![0, 1, 2]);
        let out = h.long(GCS, MAV_CMD_DO_MOTOR_TEST, test(1.0, 20.0, 1.5));
        assert_eq!(only_ack(&out).result, MAV_RESULT_DENIED);
        assert!(texts(&out)[0].2.contains("COM_MOT_TEST_EN"));
        assert!(h.commander.requests.is_empty());
    }
}

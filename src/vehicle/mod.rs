//! The vehicle's MAVLink face: what QGroundControl, MAVProxy and MAVSDK
//! talk to. It looks like PX4 to its peers, because MAVSDK and
//! QGroundControl give full flight control only to PX4 or ArduPilot
//! (`DESIGN.md` §7, "Vehicle side"). The flight software behind it
//! ([`crate::autopilot`]) knows nothing of MAVLink framing: it reports a
//! [`VehicleStatus`] and answers the [`Commander`] requests made here.
//!
//! - [`identity`]: HEARTBEAT and AUTOPILOT_VERSION; [`modes`]: the flight
//!   modes as PX4 custom modes and MAVLink standard modes.
//! - [`telemetry`]: the streams at PX4's default rates per link;
//!   [`sensor_telemetry`]: HIGHRES_IMU, ESTIMATOR_STATUS, VIBRATION,
//!   SYSTEM_TIME.
//! - [`commands`]: the command protocol (COMMAND_LONG, COMMAND_INT,
//!   SET_MODE), each answered by a COMMAND_ACK; [`failure_injection`]:
//!   MAV_CMD_INJECT_FAILURE, handed to the simulator.
//! - [`param_protocol`], [`param_file`]: the parameter protocol, and the
//!   file the changed values are kept in.
//! - [`mission_protocol`], [`mission_items`]: the mission protocol for
//!   missions, geofences and rally points, and the checks items pass.
//! - [`reach`]: how far a position target may be (NAV_TGT_MAX_DIST).
//! - [`setpoints`]: the offboard setpoints, sticks and follow target
//!   streamed to the flight software.
//! - [`status_text`]: STATUSTEXT, chunked.
//!
//! The services are clock-free state machines: the caller passes the
//! simulated time since boot and each decoded message with its [`Sender`],
//! and sends the [`Outgoing`] messages it gets back. No sockets, threads or
//! wall clock, so the lockstep loop stays in charge of time and every
//! exchange is reproducible in a unit test.

pub mod commands;
pub mod failure_injection;
pub mod identity;
pub mod mission_items;
pub mod mission_protocol;
pub mod modes;
pub mod param_file;
pub mod param_protocol;
pub mod reach;
pub mod sensor_telemetry;
pub mod setpoints;
pub mod status_text;
pub mod telemetry;
#[cfg(test)]
pub(crate) mod testing;

use std::time::Duration;

use mavlink::dialects::common::{MavCmd, MavMessage, MavSeverity, MavType, TIMESYNC_DATA};

use crate::autopilot::input::Input;
use crate::autopilot::params::Params;
use crate::autopilot::pilot::{Report, Uplink};
use crate::autopilot::plan::MissionStore;
use crate::autopilot::{Commander, Outcome, VehicleStatus};
use crate::failures::Injection;
use crate::link::{Header, UnknownCommand, UnknownCommandAck};
use commands::{Commands, Context};
pub use identity::Identity;
use mission_protocol::MissionServer;
use param_protocol::ParamServer;
use reach::Reach;
use status_text::StatusQueue;
use telemetry::{StreamProfile, Telemetry};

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
/// The services on all links, as the daemon drives them.
#[derive(Debug)]
pub struct Services {
    identity: Identity,
    telemetry: Telemetry,
    commands: Commands,
    params: ParamServer,
    missions: MissionServer,
    texts: StatusQueue,
    /// On the link clock (see [`Services::set_link_clock`]).
    gcs_last_heard: Option<Duration>,
    link_clock: Option<Duration>,
    /// The last refused setpoint's reason and when it was said: a stream
    /// of bad setpoints is reported once a second, not at its own rate.
    setpoint_refusal: Option<(String, Duration)>,
    /// The airframe's motor channels in PX4's motor order (the motor
    /// instances of MAV_CMD_INJECT_FAILURE).
    motor_channels: Vec<usize>,
    /// Failures accepted and not yet handed to the simulator.
    injections: Vec<Injection>,
}

/// How often the same refusal of a streamed setpoint is repeated.
const REFUSAL_REPEAT: Duration = Duration::from_secs(1);

impl Services {
    /// `links`: the stream profile of each link, in the daemon's link order
    /// (PX4 SITL: the GCS link is "normal", the API link "onboard").
    pub fn new(identity: Identity, links: &[StreamProfile], params: Params) -> Self {
        Services {
            identity,
            telemetry: Telemetry::new(links),
            commands: Commands::default(),
            params: ParamServer::new(identity, links.len(), params),
            missions: MissionServer::new(identity),
            texts: StatusQueue::default(),
            gcs_last_heard: None,
            link_clock: None,
            setpoint_refusal: None,
            motor_channels: Vec::new(),
            injections: Vec::new(),
        }
    }

    /// The airframe's motors: their output channels, motor 1 first.
    pub fn with_motors(mut self, channels: Vec<usize>) -> Self {
        self.motor_channels = channels;
        self
    }

    /// The failures accepted since the last call, for the simulator to
    /// apply now (the daemon does, `daemon::run`).
    pub fn take_injections(&mut self) -> std::vec::Drain<'_, Injection> {
        self.injections.drain(..)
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
        let link_now = self.link_time(now);
        let reach = Reach::new(vehicle, self.params.params());
        if self
            .missions
            .handle(link_now, from, message, vehicle, &reach, commander, out)
        {
            return;
        }
        if let Some(decoded) = self.setpoint(from, message, vehicle) {
            match decoded {
                Ok(input) => commander.input(link_now, input),
                Err(reason) => self.refuse_setpoint(link_now, reason),
            }
            self.texts.flush(out);
            return;
        }
        let mut ctx = Context {
            now,
            link_now,
            from,
            identity: &self.identity,
            vehicle,
            params: self.params.params(),
            store: self.missions.store(),
            telemetry: &mut self.telemetry,
            texts: &mut self.texts,
            motor_channels: &self.motor_channels,
            injections: &mut self.injections,
        };
        match message {
            MavMessage::HEARTBEAT(m) if m.mavtype == MavType::MAV_TYPE_GCS => {
                self.gcs_last_heard = Some(link_now);
            }
            MavMessage::COMMAND_LONG(m)
                if self.identity.addressed(m.target_system, m.target_component) =>
            {
                self.commands.long(&mut ctx, m, commander, out);
            }
            MavMessage::COMMAND_INT(m)
                if self.identity.addressed(m.target_system, m.target_component) =>
            {
                self.commands.int(&mut ctx, m, commander, out);
            }
            // Deprecated in the MAVLink definitions, but QGroundControl sends it.
            #[allow(deprecated)]
            MavMessage::SET_MODE(m) if self.identity.addressed(m.target_system, 0) => {
                self.commands.set_mode(&mut ctx, m, commander, out);
            }
            // A PING to everyone (targets 0, 0) is a request: echoed to its
            // sender, time and sequence as sent (PX4
            // `MavlinkReceiver::handle_message_ping`). One addressed to a
            // component is a reply, not for us to answer. PING is deprecated
            // in the definitions, but MAVProxy's `ping` and link-quality
            // tools send it.
            #[allow(deprecated)]
            MavMessage::PING(m) if m.target_system == 0 && m.target_component == 0 => {
                out.push(Outgoing::to(
                    from.link,
                    MavMessage::PING(mavlink::dialects::common::PING_DATA {
                        target_system: from.system_id,
                        target_component: from.component_id,
                        ..m.clone()
                    }),
                ));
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
        self.texts.flush(out);
    }

    /// A command whose id the dialect lacks: the COMMAND_ACK that answers
    /// it (UNSUPPORTED), to be sent on the link `from.link`, if the command
    /// is addressed to us.
    pub fn unknown_command(
        &self,
        from: Sender,
        command: &UnknownCommand,
    ) -> Option<UnknownCommandAck> {
        commands::unknown(&self.identity, from, command)
    }

    /// A streamed setpoint addressed to us, decoded; `None` for any other
    /// message.
    fn setpoint(
        &self,
        from: Sender,
        message: &MavMessage,
        vehicle: &VehicleStatus,
    ) -> Option<Result<Input, String>> {
        let id = &self.identity;
        Some(match message {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)
                if id.addressed(m.target_system, m.target_component) =>
            {
                setpoints::local_ned(m)
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m)
                if id.addressed(m.target_system, m.target_component) =>
            {
                setpoints::global_int(m, vehicle, &Reach::new(vehicle, self.params.params()))
            }
            MavMessage::SET_ATTITUDE_TARGET(m)
                if id.addressed(m.target_system, m.target_component) =>
            {
                setpoints::attitude(m)
            }
            MavMessage::MANUAL_CONTROL(m) => Ok(setpoints::manual_control(m, from, id.system_id)?),
            // FOLLOW_TARGET is a broadcast of the target's own position.
            MavMessage::FOLLOW_TARGET(m) => setpoints::follow_target(m),
            _ => return None,
        })
    }

    fn refuse_setpoint(&mut self, link_now: Duration, reason: String) {
        let repeat = self
            .setpoint_refusal
            .as_ref()
            .is_some_and(|(r, t)| *r == reason && link_now.saturating_sub(*t) < REFUSAL_REPEAT);
        if !repeat {
            self.texts.push(MavSeverity::MAV_SEVERITY_CRITICAL, &reason);
            self.setpoint_refusal = Some((reason, link_now));
        }
    }

    /// Streams, paced parameter lists, protocol timeouts and queued
    /// STATUSTEXTs due at `now`.
    pub fn tick(&mut self, now: Duration, vehicle: &VehicleStatus, out: &mut Vec<Outgoing>) {
        self.telemetry.tick(
            now,
            vehicle,
            self.params.params(),
            self.missions.store(),
            out,
        );
        self.texts.flush(out);
        self.params.tick(out);
        self.missions.tick(self.link_time(now), out);
    }

    /// Queues a STATUSTEXT for every link (commander events, failsafes).
    pub fn status_text(&mut self, severity: MavSeverity, text: &str) {
        self.texts.push(severity, text);
    }

    /// What the flight software reads of the ground at simulated time `now`.
    pub fn uplink(&self, now: Duration) -> Uplink<'_> {
        Uplink {
            params: self.params.params(),
            plans: self.missions.store(),
            gcs_last_heard: self.gcs_last_heard,
            link_now: self.link_time(now),
        }
    }

    /// Passes the flight software's reports on to every link: a reached
    /// item at once, texts with the next handled message or tick.
    pub fn report(&mut self, reports: &mut Vec<Report>, out: &mut Vec<Outgoing>) {
        for report in reports.drain(..) {
            match report {
                Report::Reached(seq) => out.push(Outgoing::all(mission_protocol::reached(seq))),
                Report::Text(severity, text) => self.texts.push(severity, &text),
            }
        }
    }

    /// Sends the final COMMAND_ACK of a command the commander answered with
    /// [`Outcome::InProgress`]; resends in the next moments get the same
    /// answer.
    pub fn finish_command(
        &mut self,
        now: Duration,
        command: MavCmd,
        outcome: Outcome,
        out: &mut Vec<Outgoing>,
    ) {
        let link_now = self.link_time(now);
        self.commands
            .finish(link_now, command, outcome, &mut self.texts, out);
        self.texts.flush(out);
    }

    /// When a ground station's HEARTBEAT last arrived on any link, on the
    /// link clock (for the data-link-loss failsafe, NAV_DLL_ACT after
    /// COM_DL_LOSS_T; compare it with [`Services::link_time`]).
    pub fn gcs_last_heard(&self) -> Option<Duration> {
        self.gcs_last_heard
    }

    /// Sets the clock of what concerns the links' peers: protocol timeouts
    /// and retries, command resends, ground-station silence. A ground
    /// station keeps the wall clock whatever the speed factor (MAVSDK sends
    /// its heartbeat each wall-clock second, resends a command after
    /// 0.5 s), so the daemon gives the wall time since start; unset (tests,
    /// a flight without peers) it is the simulated time of each call.
    pub fn set_link_clock(&mut self, link_now: Duration) {
        self.link_clock = Some(link_now);
    }

    /// The Unix time now (the wall clock's; SYSTEM_TIME).
    pub fn set_unix_time(&mut self, since_epoch: Duration) {
        self.telemetry.set_unix_time(since_epoch.as_micros() as u64);
    }

    /// The link clock at simulated time `now`.
    pub fn link_time(&self, now: Duration) -> Duration {
        self.link_clock.unwrap_or(now)
    }

    pub fn params(&self) -> &Params {
        self.params.params()
    }

    pub fn missions(&self) -> &MissionStore {
        self.missions.store()
    }
}

#[cfg(test)]
mod tests {
    use super::testing::*;
    use super::*;
    use mavlink::dialects::common::{HEARTBEAT_DATA, PARAM_REQUEST_READ_DATA};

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
    #[allow(deprecated)] // PING, as above.
    fn pings_to_everyone_are_echoed_to_their_sender() {
        use mavlink::dialects::common::PING_DATA;
        let mut h = Harness::new();
        let ping = |target_system, target_component| {
            MavMessage::PING(PING_DATA {
                time_usec: 1_234_567,
                seq: 42,
                target_system,
                target_component,
            })
        };
        let out = h.send(API, ping(0, 0));
        assert_eq!(
            out,
            [Outgoing::to(
                1,
                MavMessage::PING(PING_DATA {
                    time_usec: 1_234_567,
                    seq: 42,
                    target_system: 245,
                    target_component: 190,
                })
            )]
        );
        assert!(h.send(API, ping(245, 190)).is_empty(), "a reply");
    }

    #[test]
    fn queued_status_texts_go_to_every_link_once() {
        let mut h = Harness::new();
        h.services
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
        assert_eq!(h.services.gcs_last_heard(), None);
        h.send(GCS, beat(MavType::MAV_TYPE_GCS));
        assert_eq!(h.services.gcs_last_heard(), Some(Duration::from_secs(2)));
    }

    #[test]
    fn setpoint_streams_reach_the_commander_and_bad_ones_are_said_once_a_second() {
        use crate::autopilot::input::{Input, Offboard};
        use mavlink::dialects::common::{
            MANUAL_CONTROL_DATA, MavFrame, PositionTargetTypemask,
            SET_POSITION_TARGET_LOCAL_NED_DATA,
        };
        let mut h = Harness::new();
        let sticks = MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
            z: 500,
            target: 1,
            ..MANUAL_CONTROL_DATA::DEFAULT
        });
        assert!(h.send(API, sticks).is_empty());
        h.now = Duration::from_millis(50);
        let velocity = SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx: 1.0,
            type_mask: PositionTargetTypemask::from_bits_truncate(0b1101_1100_0111),
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            target_system: 1,
            target_component: 1,
            ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
        };
        h.send(
            GCS,
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(velocity.clone()),
        );
        assert!(matches!(
            h.commander.inputs.as_slice(),
            [
                (_, Input::Sticks(s)),
                (t, Input::Offboard(Offboard::Trajectory(_)))
            ] if s.throttle == 0.0 && *t == Duration::from_millis(50)
        ));
        // For another vehicle: not ours.
        let other = SET_POSITION_TARGET_LOCAL_NED_DATA {
            target_system: 7,
            ..velocity.clone()
        };
        h.send(GCS, MavMessage::SET_POSITION_TARGET_LOCAL_NED(other));
        assert_eq!(h.commander.inputs.len(), 2);
        // A frame the airship cannot fly, 20 times a second: refused, and
        // said once per second.
        let enu = SET_POSITION_TARGET_LOCAL_NED_DATA {
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_ENU,
            ..velocity
        };
        let mut said = 0;
        for i in 0..40 {
            h.now = Duration::from_millis(100 + 50 * i);
            let out = h.send(GCS, MavMessage::SET_POSITION_TARGET_LOCAL_NED(enu.clone()));
            // A long text goes in two chunks: count the first ones.
            said += texts(&out)
                .iter()
                .filter(|t| t.2.starts_with("SET_POSITION_TARGET_LOCAL_NED"))
                .count();
        }
        assert_eq!(h.commander.inputs.len(), 2);
        assert_eq!(said, 2, "once at the start, once a second later");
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

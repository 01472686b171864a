//! `dirigible sim`: the simulator side of PX4's `simulator_mavlink` protocol
//! (DESIGN §7; PX4 `src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp`).
//!
//! Until PX4's first HIL_ACTUATOR_CONTROLS the simulator freewheels: every
//! sensor period it sends a HIL_SENSOR with all groups (PX4's start-up
//! blocks until it has sensors), steps the physics with no thrust and keeps
//! pace with the wall clock. Once a PX4 in lockstep (`flags` bit 0) has
//! answered, the simulator never advances without its answer: HIL_SENSOR(t)
//! → wait for the HIL_ACTUATOR_CONTROLS stamped t or later (PX4 stamps its
//! answer with `hrt_absolute_time()`, which lockstep sets from HIL_SENSOR's
//! `time_usec`: `actuator_controls_from_outputs`) → step one period → repeat,
//! paced to the speed factor. It waits however long PX4 takes — a debugger
//! breakpoint, a slow module on a loaded machine — while the link is open,
//! and says so in the log every [`WAIT_WARNING_EVERY`]. Gazebo's PX4 plugin
//! does the same in lockstep (it blocks on the socket until an actuator
//! message arrives). Matching the answer's time, not just any answer, keeps
//! the exchange in step when answers to freewheel frames arrive late, so the
//! same answers give the same flight at any speed factor.
//!
//! The link is gone when TCP closes (PX4 exited or was killed), or, over
//! UDP, which has no connection, after [`SimOptions::udp_peer_timeout`] of
//! silence. Then the simulator freewheels again with zero thrust, ready for
//! a restarted PX4 (over TCP it arrives as a new connection). Over UDP a
//! PX4 restarted on the same port is recognised sooner: while waiting, the
//! simulator sends it a heartbeat with every warning (a PX4 starting over
//! UDP blocks until some datagram arrives), and the new PX4 then asks for
//! HIL_STATE_QUATERNION, as a starting PX4 does once.
//!
//! A PX4 built without lockstep (`px4_sitl_nolockstep`, flags bit 0 clear)
//! is not waited for: its latest controls fly, paced by the wall clock.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{
    COMMAND_ACK_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult,
    MavState, MavType,
};

use super::{Pacer, Recorder, Speed, world_clock};
use crate::link::hil::{self, Controls, ControlsGuard, Latest};
use crate::link::{Frame, RawFrame, TcpServer, UdpConfig, UdpLink};
use crate::simulator::Simulator;

/// Where PX4 is.
#[derive(Debug, Clone, Copy)]
pub enum Px4Endpoint {
    /// We listen, PX4 connects (PX4's default).
    Tcp(SocketAddr),
    /// PX4 runs `simulator_mavlink start -u PORT` on this address; we speak first.
    Udp(SocketAddr),
}

/// One simulated airship and where its PX4 is; `dirigible sim --count K`
/// serves K of them, each to its own PX4 instance, on one clock.
pub struct Airship {
    pub sim: Simulator,
    pub recorder: Recorder,
    pub endpoint: Px4Endpoint,
    /// The PX4 instance it serves (for the log).
    pub instance: u8,
}

/// The world's clock and the links' patience, the same for every airship.
pub struct SimOptions {
    pub speed: Speed,
    /// Stop after this much simulated time (None: until Ctrl-C).
    pub duration_s: Option<f64>,
    /// UDP only: wall time without a single frame from PX4 after which it
    /// counts as gone (stopped or restarted). TCP needs no timeout: a PX4
    /// that exits closes the connection. Default [`DEFAULT_UDP_PEER_TIMEOUT`].
    pub udp_peer_timeout: Duration,
}

/// Default of [`SimOptions::udp_peer_timeout`]: a minute, far beyond any
/// pause of a PX4 that still runs (a breakpoint, a loaded machine; PX4's own
/// simulator link never gives up at all), and short enough that a PX4
/// restarted over UDP finds the simulator sending to its port again.
pub const DEFAULT_UDP_PEER_TIMEOUT: Duration = Duration::from_secs(60);

/// While waiting for PX4's answer, a warning this often.
pub const WAIT_WARNING_EVERY: Duration = Duration::from_secs(2);

/// The simulator's own identity on the link (PX4 ignores it).
const SYSTEM_ID: u8 = 1;
const COMPONENT_ID: u8 = 51;

/// HIL_STATE_QUATERNION's id, for SET_MESSAGE_INTERVAL.
const HIL_STATE_QUATERNION_ID: f32 = 115.0;

enum Link {
    Tcp(TcpServer),
    Udp(UdpLink),
}

impl Link {
    fn open(endpoint: Px4Endpoint, udp_peer_timeout: Duration) -> std::io::Result<Self> {
        Ok(match endpoint {
            Px4Endpoint::Tcp(addr) => Link::Tcp(TcpServer::bind(addr, SYSTEM_ID, COMPONENT_ID)?),
            Px4Endpoint::Udp(px4) => {
                let mut config = UdpConfig::new(SocketAddr::from(([127, 0, 0, 1], 0)));
                config.remote = Some(px4);
                config.system_id = SYSTEM_ID;
                config.component_id = COMPONENT_ID;
                config.peer_timeout = udp_peer_timeout;
                Link::Udp(UdpLink::bind(config)?)
            }
        })
    }

    fn local_addr(&self) -> std::io::Result<SocketAddr> {
        match self {
            Link::Tcp(t) => t.local_addr(),
            Link::Udp(u) => u.local_addr(),
        }
    }

    /// Queues a frame for PX4 (UDP: sends it to its port until it answers);
    /// the frame, for the log. TCP frames go out together at [`Link::flush`].
    fn send(&mut self, m: &MavMessage) -> Option<RawFrame> {
        match self {
            Link::Tcp(t) => t.queue(m).ok(),
            Link::Udp(u) => Some(u.send(m)),
        }
    }

    /// Sends what is queued: one write per exchange.
    fn flush(&mut self) {
        if let Link::Tcp(t) = self {
            t.flush();
        }
    }

    fn poll(&mut self, out: &mut Vec<Frame>, from: &mut Vec<(SocketAddr, Frame)>) {
        match self {
            Link::Tcp(t) => {
                if let Err(e) = t.poll(out) {
                    tracing::warn!("TCP: {e}");
                }
            }
            Link::Udp(u) => {
                from.clear();
                if let Err(e) = u.poll(Instant::now(), from) {
                    tracing::warn!("UDP: {e}");
                }
                out.extend(from.drain(..).map(|(_, f)| f));
            }
        }
    }

    /// Blocks until PX4 sends something or `timeout` passes.
    fn wait(&mut self, timeout: Duration) {
        let ready = match self {
            Link::Tcp(t) => t.wait_readable(timeout),
            Link::Udp(u) => u.wait_readable(timeout),
        };
        if let Err(e) = ready {
            tracing::warn!("waiting for PX4: {e}");
        }
    }

    fn stats(&self) -> crate::link::LinkStats {
        match self {
            Link::Tcp(t) => t.stats(),
            Link::Udp(u) => *u.stats(),
        }
    }

    /// PX4 is there: TCP connected, or a UDP peer heard within the timeout.
    fn open_to_peer(&self) -> bool {
        match self {
            Link::Tcp(t) => t.is_connected(),
            Link::Udp(u) => !u.peers().is_empty(),
        }
    }
}

fn no_controls() -> Controls {
    Controls {
        outputs: [0.0; 16],
        armed: false,
        motor_test: false,
        lockstep: false,
    }
}

/// How the simulator and PX4 keep time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// No answer yet (or PX4 gone): zero thrust, paced by the wall clock.
    Freewheel,
    /// A lockstep PX4 answered: every step waits for its answer.
    Lockstep,
    /// A PX4 without lockstep answers: its latest controls, wall-clock pace.
    Free,
}

/// What PX4 said during one exchange.
#[derive(Debug, Default)]
struct Answer {
    /// Controls of the latest HIL_ACTUATOR_CONTROLS.
    controls: Option<Controls>,
    /// Whether one of them was stamped at or after the HIL_SENSOR sent.
    current: bool,
    /// PX4 asked for HIL_STATE_QUATERNION, which its simulator link does
    /// once, right after it connects (`SimulatorMavlink::run()`,
    /// `request_hil_state_quaternion`): a PX4 that has just started.
    started: bool,
}

/// Runs the airships against their PX4s until `duration_s` or `stop`.
/// Every sensor period each airship sends its sensors, then each waits for
/// its PX4's answer as the module's header says (its PX4s compute in
/// parallel meanwhile), then all step one period. While every PX4 is in
/// lockstep the world runs at the speed factor; while any freewheels or
/// runs without lockstep, at the wall clock's pace (a starting PX4 needs
/// time to pass as on the wall). Gazebo's multi-vehicle worlds step the
/// same way: the world waits for every vehicle's lockstep plugin.
pub fn run(
    airships: &mut [Airship],
    options: &SimOptions,
    stop: &Arc<AtomicBool>,
) -> Result<(), String> {
    let Some((mut time_us, period_us)) =
        world_clock(airships.iter().map(|a| (a.instance, &a.sim)))?
    else {
        return Ok(());
    };
    let mut peers = airships
        .iter()
        .map(|a| {
            Peer::open(a.endpoint, options.udp_peer_timeout).map_err(|e| match a.endpoint {
                Px4Endpoint::Tcp(addr) if e.kind() == std::io::ErrorKind::AddrInUse => format!(
                    "tcp {addr}, the simulator port of PX4 instance {}, is in use (another `dirigible sim` or simulator?): pass --instance N for another instance's port",
                    a.instance
                ),
                _ => format!("instance {}: cannot open the PX4 link: {e}", a.instance),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    // A formation's lines name their instance; a single airship's read as
    // they always have (scripts wait for them).
    let formation = airships.len() > 1;
    let label = |instance: u8| {
        if formation {
            format!(" (instance {instance})")
        } else {
            String::new()
        }
    };
    for (a, peer) in airships.iter().zip(&peers) {
        let addr = peer.link.local_addr().map_err(|e| e.to_string())?;
        let instance = label(a.instance);
        match a.endpoint {
            Px4Endpoint::Tcp(_) => {
                eprintln!("dirigible sim: waiting for PX4 on tcp://{addr}{instance}")
            }
            Px4Endpoint::Udp(px4) => {
                eprintln!("dirigible sim: sending to PX4 at udp://{px4} from {addr}{instance}")
            }
        }
    }
    // Before PX4 answers there is nobody to set the pace but the wall clock.
    let wall_speed = match options.speed {
        Speed::Max => Speed::Factor(1.0),
        s => s,
    };
    let pace = |peers: &[Peer]| {
        if peers.iter().all(|p| p.mode == Mode::Lockstep) {
            options.speed
        } else {
            wall_speed
        }
    };
    let mut speed = pace(&peers);
    let mut pacer = Pacer::new(speed, time_us);
    let end_us = options.duration_s.map(|d| (d * 1e6) as u64);

    while !stop.load(Ordering::SeqCst) && end_us.is_none_or(|e| time_us < e) {
        for (a, peer) in airships.iter_mut().zip(&mut peers) {
            peer.send_sensors(&mut a.sim, &mut a.recorder);
        }
        for (a, peer) in airships.iter_mut().zip(&mut peers) {
            peer.await_answer(a.sim.time_us, &mut a.recorder, stop);
        }
        if stop.load(Ordering::SeqCst) {
            break;
        }
        for (a, peer) in airships.iter_mut().zip(&peers) {
            a.sim
                .advance(&peer.controls)
                .map_err(|e| format!("instance {}: {e}", a.instance))?;
            a.recorder
                .truth(&a.sim.flight.model, &a.sim.flight.state, &a.sim.flight.env);
        }
        time_us += period_us;
        let now = pace(&peers);
        if now != speed {
            speed = now;
            pacer = Pacer::new(speed, time_us);
        }
        pacer.wait(time_us);
    }
    for (a, peer) in airships.iter_mut().zip(&peers) {
        eprintln!(
            "dirigible sim: link: {}; actuator controls refused {}{}",
            peer.link.stats(),
            peer.guard.refused,
            label(a.instance)
        );
        a.recorder.finish().map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// One airship's side of its PX4 link and what it keeps between periods.
struct Peer {
    link: Link,
    latest: Latest,
    guard: ControlsGuard,
    /// What flies the next period.
    controls: Controls,
    mode: Mode,
    truth_interval_us: Option<u64>,
    next_truth_us: u64,
    next_heartbeat_us: u64,
    frames: Vec<Frame>,
    datagrams: Vec<(SocketAddr, Frame)>,
    outgoing: Vec<MavMessage>,
}

impl Peer {
    fn open(endpoint: Px4Endpoint, udp_peer_timeout: Duration) -> std::io::Result<Self> {
        Ok(Peer {
            link: Link::open(endpoint, udp_peer_timeout)?,
            latest: Latest::default(),
            guard: ControlsGuard::default(),
            controls: no_controls(),
            mode: Mode::Freewheel,
            truth_interval_us: Some(0),
            next_truth_us: 0,
            next_heartbeat_us: 0,
            frames: Vec::new(),
            datagrams: Vec::new(),
            outgoing: Vec::with_capacity(4),
        })
    }

    /// Samples the sensors and sends them, with the truth message and the
    /// heartbeat when due. The HIL_SENSOR is stamped with the simulator's
    /// time, which stays until the period is stepped.
    fn send_sensors(&mut self, sim: &mut Simulator, recorder: &mut Recorder) {
        let frame = sim.sample();
        self.latest.update(&frame);
        self.outgoing.clear();
        self.outgoing.push(MavMessage::HIL_SENSOR(hil::hil_sensor(
            &frame,
            &self.latest,
            self.mode == Mode::Freewheel,
        )));
        if let Some(fix) = &frame.gps {
            self.outgoing
                .push(MavMessage::HIL_GPS(hil::hil_gps(fix, frame.time_us)));
        }
        if let Some(interval) = self
            .truth_interval_us
            .filter(|_| sim.time_us >= self.next_truth_us)
        {
            let accel = sim.specific_force();
            let s = &sim.flight.state;
            self.outgoing
                .push(MavMessage::HIL_STATE_QUATERNION(hil::hil_state_quaternion(
                    s,
                    &sim.local,
                    &accel,
                    frame.time_us,
                )));
            self.next_truth_us = sim.time_us + interval.max(1);
        }
        if sim.time_us >= self.next_heartbeat_us {
            self.outgoing.push(heartbeat());
            self.next_heartbeat_us = sim.time_us + 1_000_000;
        }
        for m in &self.outgoing {
            if let Some(bytes) = self.link.send(m) {
                recorder.frame(&bytes);
            }
        }
        self.link.flush();
    }

    /// PX4's answer to the HIL_SENSOR of `sent_us` (the simulator's time):
    /// in lockstep, waits for it (or for `stop`); sets the controls of the
    /// next period.
    fn await_answer(&mut self, sent_us: u64, recorder: &mut Recorder, stop: &Arc<AtomicBool>) {
        let t = sent_us as f64 * 1e-6;
        let waited_since = Instant::now();
        let mut next_warning = WAIT_WARNING_EVERY;
        loop {
            self.frames.clear();
            self.link.poll(&mut self.frames, &mut self.datagrams);
            let answer = handle(
                &self.frames,
                sent_us,
                &mut self.guard,
                &mut self.link,
                recorder,
                &mut self.truth_interval_us,
            );
            if let Some(c) = answer.controls {
                let now = if c.lockstep {
                    Mode::Lockstep
                } else {
                    Mode::Free
                };
                if self.mode != now {
                    tracing::info!(t, ?now, "PX4 answered");
                    self.mode = now;
                }
                if self.mode == Mode::Free || answer.current {
                    self.controls = c;
                }
            }
            if self.mode == Mode::Lockstep && answer.current {
                // Answered: this step flies PX4's controls, even if PX4
                // closed the link right after sending them.
                return;
            }
            if self.mode != Mode::Freewheel && (!self.link.open_to_peer() || answer.started) {
                tracing::warn!(t, "PX4 gone: freewheeling with zero thrust");
                self.mode = Mode::Freewheel;
                self.controls = no_controls();
                return;
            }
            if self.mode != Mode::Lockstep || stop.load(Ordering::SeqCst) {
                return;
            }
            let waited = waited_since.elapsed();
            if waited >= next_warning {
                tracing::warn!(
                    t,
                    "lockstep: waiting {:.0} s for PX4's HIL_ACTUATOR_CONTROLS",
                    waited.as_secs_f64()
                );
                next_warning += WAIT_WARNING_EVERY;
                if let Link::Udp(u) = &mut self.link {
                    // A PX4 restarted on the same UDP port waits for a
                    // datagram before it starts; a paused one ignores it.
                    recorder.frame(&u.send(&heartbeat()));
                }
            }
            // Blocks until PX4 speaks; the bound only brings the next
            // warning (and, over UDP, the peer's timeout) in time.
            self.link.wait(next_warning.saturating_sub(waited));
        }
    }
}

/// Takes PX4's frames of one poll: actuator controls (the latest, and
/// whether any answers the HIL_SENSOR of `sent_us`), SET_MESSAGE_INTERVAL for
/// the truth message, a COMMAND_ACK for every command.
fn handle(
    frames: &[Frame],
    sent_us: u64,
    guard: &mut ControlsGuard,
    link: &mut Link,
    recorder: &mut Recorder,
    truth_interval_us: &mut Option<u64>,
) -> Answer {
    let mut answer = Answer::default();
    for f in frames {
        recorder.frame(&f.raw);
        let Some(message) = f.message() else {
            continue;
        };
        match message {
            MavMessage::HIL_ACTUATOR_CONTROLS(m) => {
                answer.controls = Some(guard.accept(hil::controls(m)));
                answer.current |= m.time_usec >= sent_us;
            }
            MavMessage::COMMAND_LONG(c) => {
                if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
                    && c.param1 == HIL_STATE_QUATERNION_ID
                {
                    *truth_interval_us = (c.param2 >= 0.0).then_some(c.param2 as u64);
                    answer.started = true;
                }
                let result = if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_UNSUPPORTED
                };
                let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                    command: c.command,
                    result,
                    ..COMMAND_ACK_DATA::DEFAULT
                });
                if let Some(bytes) = link.send(&ack) {
                    recorder.frame(&bytes);
                }
                link.flush();
            }
            _ => {}
        }
    }
    answer
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GENERIC,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

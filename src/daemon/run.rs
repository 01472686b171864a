//! `dirigible run`: the simulator and the embedded autopilot in one process,
//! with the vehicle's MAVLink links of PX4 SITL instance N (DESIGN §7); with
//! `--count K`, K such [`Vehicle`]s on one clock.
//!
//! Every sensor period (4 ms), for each vehicle in turn:
//! 1. the simulator samples its sensors into the messages of PX4's simulator
//!    protocol (HIL_SENSOR, HIL_GPS at its rate) plus the power module's
//!    BATTERY_STATUS;
//! 2. the autopilot takes them — handed over in process, or over a real
//!    loopback UDP link with `--hil-over-udp` — and answers with
//!    HIL_ACTUATOR_CONTROLS, checked like PX4's (NaN or out of range:
//!    refused, counted, held one period, then zero);
//! 3. the ground-station and API links are polled; every message goes to the
//!    vehicle services, whose replies and streams go out at once; failures
//!    they accepted (MAV_CMD_INJECT_FAILURE) are applied to the simulator;
//! 4. the physics steps one period under the controls;
//!
//! then the world's clock is paced to the speed factor.
//!
//! The autopilot never sees the simulator's state: only those messages.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{HIL_ACTUATOR_CONTROLS_DATA, MavMessage};

use super::vehicle_link::VehicleLink;
use super::{Pacer, Recorder, Speed, world_clock};
use crate::autopilot::params::Params;
use crate::autopilot::pilot::{Pilot, Report};
use crate::link::hil::{self, ControlsGuard, Latest};
use crate::link::{Body, Encoder, Frame, LinkStats, Loss, TcpClients, UdpConfig, UdpLink};
use crate::simulator::Simulator;
use crate::vehicle::status_text::push_status;
use crate::vehicle::{Outgoing, Route, Sender, Services, param_file};
use mavlink::dialects::common::MavSeverity;

/// How the sensor messages reach the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HilTransport {
    /// Function calls: the same messages, no sockets.
    InProcess,
    /// A pair of UDP sockets on 127.0.0.1, the autopilot's side bound where
    /// PX4's simulator port would be (4560 + N).
    Udp,
}

/// The world's clock: how fast and how long every vehicle flies.
pub struct RunOptions {
    pub speed: Speed,
    /// Stop after this much simulated time (None: until Ctrl-C).
    pub duration_s: Option<f64>,
}

/// One airship of the world, as PX4 SITL instance N: its simulator, its
/// autopilot, its vehicle services, its links and its logs. `dirigible run
/// --count K` flies K of them on one clock.
pub struct Vehicle {
    pub sim: Simulator,
    pub pilot: Pilot,
    pub services: Services,
    /// The GCS and API links, in [`GCS_LINK`], [`API_LINK`] order, then
    /// the ground stations' TCP server if there is one ([`TCP_GCS_LINK`]).
    pub links: Vec<VehicleLink>,
    pub recorder: Recorder,
    pub instance: u8,
    /// The autopilot's MAVLink system id (PX4 instance N: N + 1).
    pub system_id: u8,
    pub hil: HilTransport,
    /// Where the parameters that differ from the defaults are kept.
    pub params_path: PathBuf,
}

/// The vehicle's links, in the order of their stream profiles.
pub const GCS_LINK: usize = 0;
pub const API_LINK: usize = 1;
/// The TCP server for ground stations (`--gcs-tcp`), when asked for: the
/// GCS link's streams (PX4's normal profile).
pub const TCP_GCS_LINK: usize = 2;

/// Changed parameters are written before the PARAM_VALUE that acknowledges
/// them goes out, but at most once per this spacing: a change that comes
/// sooner after a write is written when the spacing is over, and its
/// acknowledgement waits for that write (under 0.1 s). This bounds the
/// writes a PARAM_SET flood can cost the loop to ten a second. (PX4 saves from a work queue 300 ms after
/// a change and at most every 2 s, `src/lib/parameters/autosave.cpp`; a
/// simulator is killed more casually than a flight controller, so an
/// acknowledged value must reach the disk sooner.)
const PARAM_SAVE_SPACING: Duration = Duration::from_millis(100);
/// After a failed write the same values are tried again this often (and
/// at once when they change again): the disk may have been freed.
const PARAM_SAVE_RETRY: Duration = Duration::from_secs(5);

/// How long the HIL link over UDP may take for one message on loopback
/// before the exchange counts as lost.
const HIL_UDP_TIMEOUT: Duration = Duration::from_secs(1);

/// The HIL link over real sockets: the simulator's end and the autopilot's.
struct HilSockets {
    sim: UdpLink,
    autopilot: UdpLink,
    frames: Vec<(SocketAddr, Frame)>,
}

impl HilSockets {
    fn open(instance: u8, system_id: u8) -> std::io::Result<Self> {
        let loopback = |port: u16| SocketAddr::from(([127, 0, 0, 1], port));
        let autopilot_addr = loopback(crate::link::tcp::px4_sim_addr(instance).port());
        let mut sim = UdpConfig::new(loopback(0));
        sim.remote = Some(autopilot_addr);
        sim.system_id = SIM_SYSTEM_ID;
        sim.component_id = SIM_COMPONENT_ID;
        let sim = UdpLink::bind(sim)?;
        // The simulator sends no HEARTBEAT (PX4's simulator protocol has
        // none), so neither end becomes the other's peer: each sends to
        // the other's address.
        let mut autopilot = UdpConfig::new(autopilot_addr);
        autopilot.remote = Some(sim.local_addr()?);
        autopilot.system_id = system_id;
        Ok(HilSockets {
            sim,
            autopilot: UdpLink::bind(autopilot)?,
            frames: Vec::new(),
        })
    }

    /// Sends the simulator's messages and hands what arrives to the pilot.
    fn carry_sensors(
        &mut self,
        messages: &[MavMessage],
        pilot: &mut Pilot,
        recorder: &mut Recorder,
    ) -> Result<(), String> {
        for m in messages {
            recorder.frame(&self.sim.send(m));
        }
        let want = messages.len();
        let mut got = 0;
        let deadline = Instant::now() + HIL_UDP_TIMEOUT;
        while got < want {
            self.frames.clear();
            self.autopilot
                .poll(Instant::now(), &mut self.frames)
                .map_err(|e| format!("HIL link: {e}"))?;
            for (_, f) in &self.frames {
                if let Some(m) = f.message() {
                    deliver(m, pilot);
                }
                got += 1;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if got < want {
                if left.is_zero() {
                    return Err("HIL link: a sensor message did not arrive on loopback".into());
                }
                self.autopilot
                    .wait_readable(left)
                    .map_err(|e| format!("HIL link: {e}"))?;
            }
        }
        Ok(())
    }

    /// Sends the autopilot's controls back; what the simulator received.
    fn carry_controls(
        &mut self,
        controls: HIL_ACTUATOR_CONTROLS_DATA,
        recorder: &mut Recorder,
    ) -> Result<HIL_ACTUATOR_CONTROLS_DATA, String> {
        recorder.frame(
            &self
                .autopilot
                .send(&MavMessage::HIL_ACTUATOR_CONTROLS(controls)),
        );
        let deadline = Instant::now() + HIL_UDP_TIMEOUT;
        loop {
            self.frames.clear();
            self.sim
                .poll(Instant::now(), &mut self.frames)
                .map_err(|e| format!("HIL link: {e}"))?;
            let received = self
                .frames
                .iter()
                .rev()
                .find_map(|(_, f)| match f.message() {
                    Some(MavMessage::HIL_ACTUATOR_CONTROLS(c)) => Some(c.clone()),
                    _ => None,
                });
            if let Some(c) = received {
                return Ok(c);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err("HIL link: the controls did not arrive on loopback".into());
            }
            self.sim
                .wait_readable(left)
                .map_err(|e| format!("HIL link: {e}"))?;
        }
    }
}

/// The simulator's ids on the HIL link (PX4 ignores them).
const SIM_SYSTEM_ID: u8 = 1;
const SIM_COMPONENT_ID: u8 = 51;

/// One simulator message into the autopilot.
fn deliver(message: &MavMessage, pilot: &mut Pilot) {
    match message {
        MavMessage::HIL_SENSOR(m) => pilot.sensor(m),
        MavMessage::HIL_GPS(m) => pilot.gps(m),
        MavMessage::BATTERY_STATUS(m) => {
            if let Some((v, i)) = hil::power_reading(m) {
                pilot.power(v, i);
            }
        }
        _ => {}
    }
}

/// Where a vehicle's links send (PX4's `mavlink start -t PARTNER -o PORT`);
/// `None`: PX4 SITL's defaults for the instance, on loopback. `gcs_tcp`:
/// where the ground stations' TCP server listens, if there is one.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkAddresses {
    pub gcs: Option<SocketAddr>,
    pub api: Option<SocketAddr>,
    pub gcs_tcp: Option<SocketAddr>,
}

/// The GCS link and the API link of instance N, in [`GCS_LINK`], [`API_LINK`]
/// order, then the TCP server if asked for. A port that is taken is an error
/// that names it and the way out.
pub fn vehicle_links(
    instance: u8,
    loss: Option<Loss>,
    system_id: u8,
    addresses: LinkAddresses,
) -> Result<Vec<VehicleLink>, String> {
    let mut links = udp_links(instance, loss, system_id, addresses)?
        .into_iter()
        .map(VehicleLink::Udp)
        .collect::<Vec<_>>();
    if let Some(addr) = addresses.gcs_tcp {
        let server = TcpClients::bind(addr, system_id, 1).map_err(|e| {
            bind_error(
                &format!("tcp {addr}, the ground stations' TCP server of instance {instance}"),
                instance,
                &e,
            )
        })?;
        links.push(VehicleLink::Tcp(server));
    }
    Ok(links)
}

fn udp_links(
    instance: u8,
    loss: Option<Loss>,
    system_id: u8,
    addresses: LinkAddresses,
) -> Result<Vec<UdpLink>, String> {
    [
        ("ground-station", UdpConfig::gcs(instance), addresses.gcs),
        ("API", UdpConfig::api(instance), addresses.api),
    ]
    .into_iter()
    .enumerate()
    .map(|(i, (name, config, remote))| {
        let mut config = match remote {
            Some(r) => config.toward(r),
            None => config,
        };
        config.system_id = system_id;
        config.component_id = 1;
        // Each link's loss pattern is its own.
        config.loss = loss.map(|l| Loss {
            seed: l.seed.wrapping_add(i as u64),
            ..l
        });
        let bind = config.bind;
        UdpLink::bind(config).map_err(|e| {
            bind_error(
                &format!("udp {bind}, the {name} link of instance {instance}"),
                instance,
                &e,
            )
        })
    })
    .collect()
}

/// A port that could not be bound: taken (named, with the way out) or
/// another error.
fn bind_error(what: &str, instance: u8, e: &std::io::Error) -> String {
    if e.kind() == std::io::ErrorKind::AddrInUse {
        format!(
            "{what}, is in use (another `dirigible run` or PX4 SITL instance {instance}?): pass --instance N for the ports of another instance"
        )
    } else {
        format!("cannot open {what}: {e}")
    }
}

/// Counters printed at exit, per vehicle.
pub struct RunReport {
    pub links: Vec<LinkStats>,
    pub controls_refused: u64,
}

/// Runs every vehicle until `duration_s` or `stop`: each sensor period
/// every vehicle takes its turn (sensors, autopilot, links, one physics
/// period), then the world's one clock is paced to the speed factor. The
/// vehicles share nothing but that clock and the scenario's air: one
/// vehicle's messages never reach another's autopilot. A vehicle's failure
/// (its physics diverged, its HIL link broke) stops the world, naming the
/// instance.
pub fn run(
    vehicles: &mut [Vehicle],
    options: &RunOptions,
    stop: &Arc<AtomicBool>,
) -> Result<Vec<RunReport>, String> {
    let Some((start_us, period_us)) = world_clock(vehicles.iter().map(|v| (v.instance, &v.sim)))?
    else {
        return Ok(Vec::new());
    };
    let mut turns = vehicles
        .iter()
        .map(Turn::new)
        .collect::<Result<Vec<_>, _>>()?;
    let mut pacer = Pacer::new(options.speed, start_us);
    let end_us = options.duration_s.map(|d| (d * 1e6) as u64);
    // Ground stations keep the wall clock: their timeouts are measured on it.
    let started = Instant::now();
    let mut time_us = start_us;
    while !stop.load(Ordering::SeqCst) && end_us.is_none_or(|e| time_us < e) {
        for (v, turn) in vehicles.iter_mut().zip(&mut turns) {
            turn.period(v, started)
                .map_err(|e| format!("instance {}: {e}", v.instance))?;
        }
        time_us += period_us;
        pacer.wait(time_us);
    }
    vehicles
        .iter_mut()
        .zip(turns)
        .map(|(v, turn)| {
            turn.finish(v)
                .map_err(|e| format!("instance {}: {e}", v.instance))
        })
        .collect()
}

/// What one vehicle keeps between its periods: the HIL link's ends, the
/// controls guard, the parameter writer and reused buffers.
struct Turn {
    hil_sockets: Option<HilSockets>,
    /// In process the HIL messages are still logged as the link would carry
    /// them, so a tlog holds the sensor data the autopilot flew on.
    hil_log: (Encoder, Encoder),
    latest: Latest,
    guard: ControlsGuard,
    to_pilot: Vec<MavMessage>,
    out: Vec<Outgoing>,
    reports: Vec<Report>,
    received: Vec<(SocketAddr, Frame)>,
    saver: ParamSaver,
    held_acks: Vec<Outgoing>,
}

impl Turn {
    fn new(v: &Vehicle) -> Result<Self, String> {
        let hil_sockets = match v.hil {
            HilTransport::InProcess => None,
            HilTransport::Udp => Some(
                HilSockets::open(v.instance, v.system_id)
                    .map_err(|e| format!("cannot open the HIL link: {e}"))?,
            ),
        };
        Ok(Turn {
            hil_sockets,
            hil_log: (
                Encoder::new(SIM_SYSTEM_ID, SIM_COMPONENT_ID),
                Encoder::new(v.system_id, 1),
            ),
            latest: Latest::default(),
            guard: ControlsGuard::default(),
            to_pilot: Vec::with_capacity(3),
            out: Vec::with_capacity(64),
            reports: Vec::with_capacity(8),
            received: Vec::with_capacity(64),
            saver: ParamSaver::new(v.params_path.clone(), v.services.params().revision()),
            held_acks: Vec::new(),
        })
    }

    /// One sensor period of `v` (the steps of the module's header).
    fn period(&mut self, v: &mut Vehicle, started: Instant) -> Result<(), String> {
        let Vehicle {
            sim,
            pilot,
            services,
            links,
            recorder,
            ..
        } = v;
        let now = Duration::from_micros(sim.time_us);
        let frame = sim.sample();
        self.latest.update(&frame);
        self.to_pilot.clear();
        self.to_pilot.push(MavMessage::HIL_SENSOR(hil::hil_sensor(
            &frame,
            &self.latest,
            false,
        )));
        if let Some(fix) = &frame.gps {
            self.to_pilot
                .push(MavMessage::HIL_GPS(hil::hil_gps(fix, frame.time_us)));
        }
        if let Some(power) = sim.power() {
            self.to_pilot
                .push(MavMessage::BATTERY_STATUS(hil::power_module(&power)));
        }
        match &mut self.hil_sockets {
            None => {
                for m in &self.to_pilot {
                    if recorder.logs_frames() {
                        recorder.frame(&self.hil_log.0.encode(m));
                    }
                    deliver(m, pilot);
                }
            }
            Some(s) => s.carry_sensors(&self.to_pilot, pilot, recorder)?,
        }

        let out = &mut self.out;
        out.clear();
        services.set_link_clock(started.elapsed());
        if let Ok(unix) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
            services.set_unix_time(unix);
        }
        let commanded = pilot.update(now, &services.uplink(now), &mut self.reports);
        services.report(&mut self.reports, out);
        let commanded = match &mut self.hil_sockets {
            None => {
                if recorder.logs_frames() {
                    let m = MavMessage::HIL_ACTUATOR_CONTROLS(commanded.clone());
                    recorder.frame(&self.hil_log.1.encode(&m));
                }
                commanded
            }
            Some(s) => s.carry_controls(commanded, recorder)?,
        };
        let controls = self.guard.accept(hil::controls(&commanded));

        for (index, link) in links.iter_mut().enumerate() {
            self.received.clear();
            if let Err(e) = link.poll(Instant::now(), &mut self.received) {
                tracing::warn!("link {index}: {e}");
            }
            for (_, f) in &self.received {
                recorder.frame(&f.raw);
                let from = Sender::new(index, &f.header);
                match &f.body {
                    Body::Message(message) => {
                        // The services read the vehicle's status as it was
                        // before this message; the commander (the pilot)
                        // may change it.
                        let status = pilot.status().clone();
                        services.handle(now, from, message, &status, pilot, out);
                    }
                    Body::UnknownCommand(command) => {
                        if let Some(ack) = services.unknown_command(from, command) {
                            recorder.frame(&link.send_unknown_command_ack(&ack));
                        }
                    }
                }
            }
        }
        // Failures a ground station injected are the simulator's: from now
        // on its sensors and motors fail.
        let t = sim.time_us as f64 * 1e-6;
        for injection in services.take_injections() {
            sim.failures.inject(injection, t);
        }
        services.tick(now, pilot.status(), out);
        // Before the replies go out: a PARAM_VALUE acknowledges a value on
        // disk. The echoes of sets that wait for the next write are held
        // back until it is done (or failed, which its STATUSTEXT reports).
        self.saver
            .save_if_due(services.params(), Instant::now(), out);
        if self.saver.settled(services.params().revision()) {
            self.held_acks.append(out);
            std::mem::swap(out, &mut self.held_acks);
        } else {
            self.held_acks
                .extend(out.extract_if(.., |o| is_set_echo(o)));
        }
        send(links, out, recorder);

        sim.advance(&controls).map_err(|e| e.to_string())?;
        recorder.truth(&sim.flight.model, &sim.flight.state, &sim.flight.env);
        Ok(())
    }

    /// The last parameter write, the held acknowledgements, the logs' end.
    fn finish(mut self, v: &mut Vehicle) -> Result<RunReport, String> {
        self.saver.save_at_exit(v.services.params())?;
        send(&mut v.links, &self.held_acks, &mut v.recorder);
        v.recorder
            .finish()
            .map_err(|e| format!("cannot finish a log: {e}"))?;
        Ok(RunReport {
            links: v.links.iter().map(VehicleLink::stats).collect(),
            controls_refused: self.guard.refused,
        })
    }
}

fn send(links: &mut [VehicleLink], out: &[Outgoing], recorder: &mut Recorder) {
    for o in out {
        match o.route {
            Route::Link(i) => {
                if let Some(link) = links.get_mut(i) {
                    recorder.frame(&link.send(&o.message));
                }
            }
            Route::All => {
                for link in links.iter_mut() {
                    recorder.frame(&link.send(&o.message));
                }
            }
        }
    }
}

/// The echo of an accepted PARAM_SET: its PARAM_VALUE goes to every link
/// (`ParamServer::set`); reads and refusals go to one.
fn is_set_echo(o: &Outgoing) -> bool {
    o.route == Route::All && matches!(o.message, MavMessage::PARAM_VALUE(_))
}

/// Keeps the parameter file in step with the parameters in memory. A write
/// that fails is reported (STATUSTEXT to every link and a log line) and the
/// values stay in memory: the flight goes on, the daemon does not stop.
struct ParamSaver {
    path: PathBuf,
    /// Revision of the values on disk.
    saved: u64,
    /// The last write tried: revision and when.
    tried: Option<(u64, Instant)>,
}

impl ParamSaver {
    fn new(path: PathBuf, revision: u64) -> Self {
        ParamSaver {
            path,
            saved: revision,
            tried: None,
        }
    }

    /// Whether the values of `revision` are on disk or their write was
    /// tried (and reported).
    fn settled(&self, revision: u64) -> bool {
        revision == self.saved || self.tried.is_some_and(|(tried, _)| tried == revision)
    }

    fn due(&self, revision: u64, now: Instant) -> bool {
        match self.tried {
            _ if revision == self.saved => false,
            None => true,
            Some((tried, at)) => {
                let since = now.saturating_duration_since(at);
                since >= PARAM_SAVE_SPACING && (tried != revision || since >= PARAM_SAVE_RETRY)
            }
        }
    }

    /// Writes the values if they changed and a write is due.
    fn save_if_due(&mut self, params: &Params, now: Instant, out: &mut Vec<Outgoing>) {
        let revision = params.revision();
        if !self.due(revision, now) {
            return;
        }
        self.tried = Some((revision, now));
        match param_file::save(params, &self.path) {
            Ok(()) => self.saved = revision,
            Err(e) => {
                tracing::warn!(
                    file = %self.path.display(),
                    error = %e,
                    "parameters not saved; the values are kept in memory"
                );
                push_status(
                    out,
                    Route::All,
                    MavSeverity::MAV_SEVERITY_ERROR,
                    &format!("Parameters not saved ({e}); kept in memory"),
                );
            }
        }
    }

    /// The last write, at exit; failing it is the run's error, since the
    /// values are about to be lost.
    fn save_at_exit(&mut self, params: &Params) -> Result<(), String> {
        if params.revision() == self.saved {
            return Ok(());
        }
        param_file::save(params, &self.path).map_err(|e| {
            format!(
                "the parameters set during the run could not be saved to {}: {e}",
                self.path.display()
            )
        })?;
        self.saved = params.revision();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::params::Value;

    #[test]
    fn params_are_saved_before_the_ack_then_spaced_and_retried() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        let mut params = Params::default();
        let mut saver = ParamSaver::new(path.clone(), params.revision());
        let t0 = Instant::now();
        let mut out = Vec::new();
        assert!(!saver.due(params.revision(), t0), "nothing changed");

        params.set("MIS_TAKEOFF_ALT", Value::Float(11.0)).unwrap();
        saver.save_if_due(&params, t0, &mut out);
        assert!(param_file::load(&path).unwrap().float("MIS_TAKEOFF_ALT") == 11.0);
        // A second change 50 ms later waits for the spacing, then goes.
        assert!(saver.settled(params.revision()));
        params.set("MIS_TAKEOFF_ALT", Value::Float(12.0)).unwrap();
        assert!(!saver.due(params.revision(), t0 + Duration::from_millis(50)));
        assert!(!saver.settled(params.revision()), "its echo waits");
        assert!(saver.due(params.revision(), t0 + PARAM_SAVE_SPACING));
        saver.save_if_due(&params, t0 + PARAM_SAVE_SPACING, &mut out);
        assert!(param_file::load(&path).unwrap().float("MIS_TAKEOFF_ALT") == 12.0);
        assert!(out.is_empty(), "no complaint while the writes succeed");

        // An unwritable file: reported, kept in memory, retried later.
        let unwritable = dir.path().join("none/p.toml");
        let mut bad = ParamSaver::new(unwritable, 0);
        bad.save_if_due(&params, t0, &mut out);
        assert!(
            out.iter()
                .any(|o| matches!(&o.message, MavMessage::STATUSTEXT(s)
                    if s.text.to_str().unwrap().starts_with("Parameters not saved")))
        );
        assert!(
            bad.settled(params.revision()),
            "a failed write releases the echo"
        );
        assert!(!bad.due(params.revision(), t0 + Duration::from_secs(1)));
        assert!(bad.due(params.revision(), t0 + PARAM_SAVE_RETRY));
        params.set("MIS_TAKEOFF_ALT", Value::Float(13.0)).unwrap();
        assert!(bad.due(params.revision(), t0 + PARAM_SAVE_SPACING));
        assert!(
            bad.save_at_exit(&params)
                .unwrap_err()
                .contains("could not be saved")
        );
    }
}

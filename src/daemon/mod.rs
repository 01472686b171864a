//! The running simulator (the I/O edge): wall clock, pacing, sockets, logs.
//! [`sim`] serves PX4 over its simulator protocol; [`run`] flies the
//! airship with the embedded autopilot behind the vehicle's MAVLink links.

pub mod run;
pub mod sim;
pub mod vehicle_link;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::link::TlogWriter;
use crate::physics::{Environment, FlightModel, State};
use crate::simulator::Simulator;
use crate::truth;

/// How fast simulated time runs against the wall clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// Simulated seconds per wall-clock second.
    Factor(f64),
    /// As fast as the peer answers.
    Max,
}

impl std::str::FromStr for Speed {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "max" {
            return Ok(Speed::Max);
        }
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => Ok(Speed::Factor(x)),
            _ => Err(format!(
                "`{s}`: a speed factor is a positive number or `max`"
            )),
        }
    }
}

/// Keeps simulated time in step with the wall clock at a speed factor.
pub struct Pacer {
    speed: Speed,
    wall_start: Instant,
    sim_start_us: u64,
}

/// Falling behind by more than this, the pacer starts afresh instead of
/// racing to catch up.
const MAX_LAG: Duration = Duration::from_millis(500);

impl Pacer {
    pub fn new(speed: Speed, sim_now_us: u64) -> Self {
        Self {
            speed,
            wall_start: Instant::now(),
            sim_start_us: sim_now_us,
        }
    }

    /// Sleeps until simulated time `sim_us` is due on the wall clock.
    pub fn wait(&mut self, sim_us: u64) {
        let Speed::Factor(x) = self.speed else {
            return;
        };
        let due = self.wall_start
            + Duration::from_secs_f64((sim_us - self.sim_start_us) as f64 * 1e-6 / x);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        } else if now - due > MAX_LAG {
            *self = Pacer::new(self.speed, sim_us);
        }
    }
}

/// The one clock of a world's simulators, given as (instance, simulator):
/// their time and sensor period, µs (None for no simulator). The world
/// steps them together, so one out of step with the first is an error.
pub fn world_clock<'a>(
    sims: impl IntoIterator<Item = (u8, &'a Simulator)>,
) -> Result<Option<(u64, u64)>, String> {
    let mut clock = None;
    for (instance, sim) in sims {
        let own = (sim.time_us, sim.period_us);
        match clock {
            None => clock = Some(own),
            Some((t, p)) if own != (t, p) => {
                return Err(format!(
                    "instance {instance}: its clock ({} µs, every {} µs) is not the world's ({t} µs, every {p} µs)",
                    own.0, own.1
                ));
            }
            Some(_) => {}
        }
    }
    Ok(clock)
}

/// Set by Ctrl-C (SIGINT) or SIGTERM: loops finish their period and stop.
pub fn shutdown_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // Only one handler per process can be set; a second daemon in the same
    // process (tests) keeps its own flag unset.
    let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
    flag
}

/// The tlog of every frame both ways and the ground-truth CSV.
pub struct Recorder {
    tlog: Option<TlogWriter<File>>,
    truth: Option<BufWriter<File>>,
}

impl Recorder {
    pub fn new(
        tlog: Option<&Path>,
        truth: Option<&Path>,
        model: &FlightModel,
    ) -> std::io::Result<Self> {
        let tlog = tlog.map(TlogWriter::create).transpose()?;
        let truth = match truth {
            Some(p) => {
                let mut w = BufWriter::new(File::create(p)?);
                writeln!(w, "{}", truth::header(model))?;
                Some(w)
            }
            None => None,
        };
        Ok(Self { tlog, truth })
    }

    /// Whether frames are being logged (callers skip encoding otherwise).
    pub fn logs_frames(&self) -> bool {
        self.tlog.is_some()
    }

    /// Logs one frame, stamped with the wall clock (the tlog format's time).
    pub fn frame(&mut self, bytes: &[u8]) {
        if let Some(t) = &mut self.tlog {
            let unix_us = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_micros() as u64);
            if let Err(e) = t.write(unix_us, bytes) {
                tracing::warn!("tlog: {e}");
                self.tlog = None;
            }
        }
    }

    pub fn truth(&mut self, model: &FlightModel, state: &State, env: &Environment) {
        if let Some(w) = &mut self.truth
            && let Err(e) = writeln!(w, "{}", truth::row(model, state, env))
        {
            tracing::warn!("truth CSV: {e}");
            self.truth = None;
        }
    }

    pub fn finish(&mut self) -> std::io::Result<()> {
        if let Some(t) = &mut self.tlog {
            t.flush()?;
        }
        if let Some(w) = &mut self.truth {
            w.flush()?;
        }
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

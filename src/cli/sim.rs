//! `dirigible sim`: the simulator for PX4 SITL.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use super::Failure as CliFailure;
use super::world::{fleet, per_instance};
use crate::daemon::sim::{Airship, Px4Endpoint, SimOptions};
use crate::daemon::{self, Recorder, Speed};
use crate::failures::Failure;
use crate::link::tcp::px4_sim_addr;

/// Options shared by the commands that run the simulator in real time.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Shipped model name or path to a model file (default: the scenario's, else cloudship).
    #[arg(long)]
    pub model: Option<String>,
    /// Instance number N: ports shift by N, as PX4's instances do.
    #[arg(long, default_value_t = 0)]
    pub instance: u8,
    /// Fly this many airships in one world and on one clock, as PX4's
    /// multi-vehicle SITL: instances N, N+1, … with ports, parameters and
    /// logs of their own (a log named by --tlog or --truth gets .N before
    /// its extension).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..))]
    pub count: u8,
    /// Metres between neighbours of a --count formation, in a line north
    /// of the start (default: three hull lengths).
    #[arg(long)]
    pub spacing: Option<f64>,
    /// Simulated seconds per wall-clock second, or `max`.
    #[arg(long, default_value = "1")]
    pub speed_factor: Speed,
    /// Home LAT,LON,ALT (deg, deg, m AMSL; the ground there).
    #[arg(long, value_parser = super::parse_home)]
    pub home: Option<(f64, f64, f64)>,
    /// Seed of every random draw (wind, sensor noise).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write every MAVLink frame both ways to a .tlog file.
    #[arg(long)]
    pub tlog: Option<PathBuf>,
    /// Write the ground truth (the columns of `dirigible fly`) to a CSV file.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Scenario file for the start, environment, wind and failures.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Inject a failure: gps-loss@T[..T2], stuck:SENSOR@T[..T2], off:SENSOR@T[..T2],
    /// wrong:SENSOR@T[..T2], motor:CH@T[..T2].
    #[arg(long = "fail", value_parser = Failure::parse)]
    pub failures: Vec<Failure>,
    /// Stop after this many simulated seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Build the model even if a cached copy exists.
    #[arg(long)]
    pub no_cache: bool,
}

#[derive(clap::Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Listen for PX4 on this TCP address (default 127.0.0.1:4560+N).
    #[arg(long, conflicts_with = "udp")]
    pub tcp: Option<SocketAddr>,
    /// Talk UDP to PX4's `simulator_mavlink start -u PORT` at this address.
    #[arg(long)]
    pub udp: Option<SocketAddr>,
    /// UDP only: wall-clock seconds without a frame from PX4 after which it
    /// counts as gone and the simulator freewheels for a restarted one (TCP
    /// needs none: PX4 closes the connection when it goes). In lockstep the
    /// simulator waits for PX4 however long it takes while the link is open.
    #[arg(long, default_value_t = crate::daemon::sim::DEFAULT_UDP_PEER_TIMEOUT.as_secs_f64())]
    pub peer_timeout: f64,
}

pub(crate) fn run(args: SimArgs) -> Result<(), CliFailure> {
    if !(args.peer_timeout.is_finite() && args.peer_timeout > 0.0) {
        return Err(CliFailure::Input(
            "--peer-timeout must be a positive number of seconds".into(),
        ));
    }
    let count = args.run.count;
    let base = args.run.instance;
    // Instance i of a formation: its PX4 on the port after instance i − 1's,
    // as PX4 instance N connects to 4560 + N.
    let nth = |addr: SocketAddr, i: u8| -> Result<SocketAddr, CliFailure> {
        let port = addr.port().checked_add(u16::from(i)).ok_or_else(|| {
            CliFailure::Input(format!(
                "{addr} with --count {count}: the ports run past 65535"
            ))
        })?;
        Ok(SocketAddr::new(addr.ip(), port))
    };
    if u16::from(base) + u16::from(count) > 256 {
        return Err(CliFailure::Input(format!(
            "--instance {base} --count {count}: instances run past 255"
        )));
    }
    let (sims, _) = fleet(&args.run)?;
    let mut airships = sims
        .into_iter()
        .zip(0u8..)
        .map(|(sim, i)| {
            let instance = base + i;
            let endpoint = match (args.tcp, args.udp) {
                (_, Some(px4)) => Px4Endpoint::Udp(nth(px4, i)?),
                (Some(addr), None) => Px4Endpoint::Tcp(nth(addr, i)?),
                (None, None) => Px4Endpoint::Tcp(px4_sim_addr(instance)),
            };
            let log = |p: &Option<PathBuf>| p.as_deref().map(|p| per_instance(p, instance, count));
            let recorder = Recorder::new(
                log(&args.run.tlog).as_deref(),
                log(&args.run.truth).as_deref(),
                &sim.flight.model,
            )
            .map_err(|e| {
                CliFailure::Runtime(format!("instance {instance}: cannot create a log: {e}"))
            })?;
            Ok(Airship {
                sim,
                recorder,
                endpoint,
                instance,
            })
        })
        .collect::<Result<Vec<_>, CliFailure>>()?;
    let options = SimOptions {
        speed: args.run.speed_factor,
        duration_s: args.run.duration,
        udp_peer_timeout: Duration::from_secs_f64(args.peer_timeout),
    };
    let stop = daemon::shutdown_flag();
    daemon::sim::run(&mut airships, &options, &stop).map_err(CliFailure::Runtime)
}

//! `dirigible run`: the simulated airship with its embedded autopilot, as a
//! PX4 SITL vehicle that ground stations and MAVSDK scripts connect to;
//! with `--count K`, K of them in one world, as PX4's multi-vehicle SITL.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use super::Failure;
use super::sim::RunArgs;
use super::world::{fleet, per_instance};
use crate::autopilot::GeoPoint;
use crate::autopilot::pilot::Pilot;
use crate::config::LoadedModel;
use crate::daemon::run::{self, HilTransport, LinkAddresses, RunOptions, Vehicle};
use crate::daemon::vehicle_link::VehicleLink;
use crate::daemon::{self, Recorder};
use crate::link::Loss;
use crate::link::udp::{GCS_REMOTE_PORT, api_remote_port};
use crate::simulator::Simulator;
use crate::vehicle::telemetry::StreamProfile;
use crate::vehicle::{Identity, Services, param_file};

#[derive(clap::Args, Debug)]
pub struct RunCmdArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Carry the autopilot's sensor and actuator messages over UDP on
    /// 127.0.0.1 (the autopilot's end on 4560+N) instead of in process.
    #[arg(long)]
    pub hil_over_udp: bool,
    /// Parameter file (default: NAME.params.toml in the working directory;
    /// NAME.params.N.toml for instance N). With --count, instance N's is
    /// this file's name with .N before its extension.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Where the ground station listens, HOST:PORT (default 127.0.0.1:14550);
    /// any address but loopback makes the link's port open on every
    /// interface, as PX4's `mavlink start -t`.
    #[arg(long)]
    pub gcs_address: Option<SocketAddr>,
    /// Where the API client (MAVSDK) listens, HOST:PORT (default
    /// 127.0.0.1:14540+N, 14549 above instance 9, as PX4); with --count,
    /// instance N + i's is PORT + i.
    #[arg(long)]
    pub api_address: Option<SocketAddr>,
    /// Send both links to this host, at their default ports (PX4's `-t`
    /// partner address); --gcs-address and --api-address override it.
    #[arg(long)]
    pub partner: Option<IpAddr>,
    /// Also serve ground stations over TCP, listening on HOST:PORT
    /// (QGroundControl's TCP link, `mavproxy.py --master tcp:HOST:PORT`;
    /// 127.0.0.1:5760 is the port those tools default to). With --count,
    /// instance N + i's is PORT + i.
    #[arg(long)]
    pub gcs_tcp: Option<SocketAddr>,
    /// Drop this fraction of the datagrams on the GCS and API links, each
    /// direction, seeded by --seed (for tests of the protocols under loss).
    #[arg(long, hide = true)]
    pub inject_loss: Option<f64>,
}

/// Where a model's parameters are kept unless --params names a file: in
/// the working directory, `NAME.params.toml` (`NAME.params.N.toml` for
/// instance N), as PX4 SITL keeps instance N's in the folder it runs in
/// (`build/px4_sitl_default/rootfs/N/parameters.bson`); never beside the
/// model file, which may be in the source tree or an installed package.
fn params_path(loaded: &LoadedModel, instance: u8) -> PathBuf {
    let name = loaded.name();
    PathBuf::from(match instance {
        0 => format!("{name}.params.toml"),
        n => format!("{name}.params.{n}.toml"),
    })
}

pub(crate) fn run(args: RunCmdArgs) -> Result<(), Failure> {
    let loss = match args.inject_loss {
        None => None,
        Some(p) if (0.0..1.0).contains(&p) => Some(Loss {
            probability: p,
            seed: args.run.seed.unwrap_or(0),
        }),
        Some(p) => {
            return Err(Failure::Input(format!(
                "--inject-loss {p}: a fraction in [0, 1)"
            )));
        }
    };
    let base = args.run.instance;
    // PX4 SITL instance N is MAVLink system N + 1, at most 255.
    if u16::from(base) + u16::from(args.run.count) > 255 {
        return Err(Failure::Input(format!(
            "--instance {base} --count {}: instances above 254 have no MAVLink system id",
            args.run.count
        )));
    }
    let (sims, loaded) = fleet(&args.run)?;
    let mut vehicles = sims
        .into_iter()
        .zip(base..)
        .map(|(sim, instance)| vehicle(&args, &loaded, sim, instance, loss))
        .collect::<Result<Vec<_>, _>>()?;

    let options = RunOptions {
        speed: args.run.speed_factor,
        duration_s: args.run.duration,
    };
    let home = vehicles[0].sim.local.home();
    eprintln!(
        "dirigible run: {}{} at {:.6}, {:.6}, {:.1} m AMSL, speed {}",
        match vehicles.len() {
            1 => String::new(),
            n => format!("{n} × "),
        },
        loaded.name(),
        home.lat_deg(),
        home.lon_deg(),
        home.alt_m,
        match options.speed {
            daemon::Speed::Max => "max".to_string(),
            daemon::Speed::Factor(x) => format!("{x}x"),
        }
    );
    for v in &vehicles {
        // (+ 0.0 prints a resting −0.0 as 0.0.)
        let start = v.sim.flight.state.position;
        eprintln!(
            "instance {}: system id {}, starting {:.1} m north, {:.1} m east of home",
            v.instance,
            v.system_id,
            start.x + 0.0,
            start.y + 0.0
        );
        let ends = |link: &VehicleLink| {
            let (local, remote) = link.ends();
            let local = local.map_or_else(|e| format!("({e})"), |a| a.to_string());
            let port = remote.map_or(0, |a| a.port());
            let remote = remote.map_or_else(|| "(first peer)".to_string(), |a| a.to_string());
            (local, remote, port)
        };
        let (local, remote, _) = ends(&v.links[run::GCS_LINK]);
        eprintln!("  ground station (QGroundControl, MAVProxy): udp {local} -> {remote}");
        let (local, remote, port) = ends(&v.links[run::API_LINK]);
        eprintln!("  API (MAVSDK): udp {local} -> {remote}; connect with udpin://0.0.0.0:{port}");
        if let Some(tcp) = v.links.get(run::TCP_GCS_LINK) {
            let (local, _, _) = ends(tcp);
            eprintln!("  ground stations over TCP: tcp {local}; connect with tcp:{local}");
        }
        eprintln!("  parameters: {}", v.params_path.display());
    }
    eprintln!("  Ctrl-C stops");

    let stop = daemon::shutdown_flag();
    let reports = run::run(&mut vehicles, &options, &stop).map_err(Failure::Runtime)?;
    for (v, report) in vehicles.iter().zip(reports) {
        // A single airship's line reads as it always has (scripts parse it).
        let who = if args.run.count > 1 {
            format!("instance {} ", v.instance)
        } else {
            String::new()
        };
        let tcp = report
            .links
            .get(run::TCP_GCS_LINK)
            .map_or_else(String::new, |s| format!("; GCS TCP: {s}"));
        eprintln!(
            "dirigible run: {who}stopped at {:.3} s; GCS link: {}; API link: {}; actuator controls refused {}{tcp}",
            v.sim.time_us as f64 * 1e-6,
            report.links[run::GCS_LINK],
            report.links[run::API_LINK],
            report.controls_refused
        );
    }
    Ok(())
}

/// Where instance `instance`'s links send, from --partner, --gcs-address and
/// --api-address (None: PX4's defaults). The ground station's address is
/// every instance's, as PX4's instances all send to 14550; a named API
/// port shifts with the instance.
fn link_addresses(args: &RunCmdArgs, instance: u8) -> Result<LinkAddresses, Failure> {
    let offset = instance - args.run.instance;
    let partner = |port: u16| args.partner.map(|ip| SocketAddr::new(ip, port));
    let api = match args.api_address {
        Some(a) => Some(shifted(a, offset, "--api-address", args.run.count)?),
        None => partner(api_remote_port(instance)),
    };
    let gcs_tcp = args
        .gcs_tcp
        .map(|a| shifted(a, offset, "--gcs-tcp", args.run.count))
        .transpose()?;
    Ok(LinkAddresses {
        gcs: args.gcs_address.or(partner(GCS_REMOTE_PORT)),
        api,
        gcs_tcp,
    })
}

/// A named address for the `offset`-th airship of a formation: its port
/// plus the offset.
fn shifted(a: SocketAddr, offset: u8, flag: &str, count: u8) -> Result<SocketAddr, Failure> {
    let port = a.port().checked_add(u16::from(offset)).ok_or_else(|| {
        Failure::Input(format!(
            "{flag} {a} with --count {count}: the ports run past 65535"
        ))
    })?;
    Ok(SocketAddr::new(a.ip(), port))
}

/// Instance `instance` of the run: its parameters, identity, links,
/// autopilot and logs around `sim`.
fn vehicle(
    args: &RunCmdArgs,
    loaded: &LoadedModel,
    sim: Simulator,
    instance: u8,
    loss: Option<Loss>,
) -> Result<Vehicle, Failure> {
    let count = args.run.count;
    let params_path = match &args.params {
        Some(p) => per_instance(p, instance, count),
        None => params_path(loaded, instance),
    };
    let params = param_file::load(&params_path)?;

    // PX4 SITL instance N is MAVLink system N + 1 (`px4-rc.params`).
    let identity = Identity {
        system_id: instance.saturating_add(1),
        ..Identity::default()
    };
    // Each vehicle's loss pattern is its own.
    let loss = loss.map(|l| Loss {
        seed: l
            .seed
            .wrapping_add(u64::from(instance - args.run.instance) << 8),
        ..l
    });
    let links = run::vehicle_links(
        instance,
        loss,
        identity.system_id,
        link_addresses(args, instance)?,
    )
    .map_err(Failure::Runtime)?;
    let motors = sim.flight.model.reduced.airframe.motor_channels();
    // The TCP server streams as the GCS link does (PX4's normal profile).
    let profiles = [
        StreamProfile::Normal,
        StreamProfile::Onboard,
        StreamProfile::Normal,
    ];
    let services = Services::new(identity, &profiles[..links.len()], params).with_motors(motors);
    let home = sim.local.home();
    let pilot = Pilot::new(
        &sim.flight.model.reduced.airframe,
        services.params(),
        GeoPoint {
            lat_deg: home.lat_deg(),
            lon_deg: home.lon_deg(),
            alt_msl_m: home.alt_m,
        },
    );
    let log = |p: &Option<PathBuf>| p.as_deref().map(|p| per_instance(p, instance, count));
    let recorder = Recorder::new(
        log(&args.run.tlog).as_deref(),
        log(&args.run.truth).as_deref(),
        &sim.flight.model,
    )
    .map_err(|e| Failure::Runtime(format!("instance {instance}: cannot create a log: {e}")))?;
    Ok(Vehicle {
        sim,
        pilot,
        services,
        links,
        recorder,
        instance,
        system_id: identity.system_id,
        hil: if args.hil_over_udp {
            HilTransport::Udp
        } else {
            HilTransport::InProcess
        },
        params_path,
    })
}

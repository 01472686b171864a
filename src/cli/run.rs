//! `dirigible run`: the simulated airship with its embedded autopilot, as a
//! PX4 SITL vehicle that ground stations and MAVSDK scripts connect to;
//! with `--count K`, K of them in one world, as PX4's multi-vehicle SITL.

use std::path::{Path, PathBuf};

use super::Failure;
use super::sim::RunArgs;
use super::world::{fleet, per_instance};
use crate::autopilot::GeoPoint;
use crate::autopilot::pilot::Pilot;
use crate::config::LoadedModel;
use crate::daemon::run::{self, HilTransport, RunOptions, Vehicle};
use crate::daemon::{self, Recorder};
use crate::link::Loss;
use crate::link::udp::{API_LOCAL_PORT, API_REMOTE_PORT, GCS_LOCAL_PORT, GCS_REMOTE_PORT};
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
    /// Parameter file (default: next to the model file, NAME.params.toml;
    /// NAME.params.N.toml for instance N). With --count, instance N's is
    /// this file's name with .N before its extension.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Drop this fraction of the datagrams on the GCS and API links, each
    /// direction, seeded by --seed (for tests of the protocols under loss).
    #[arg(long, hide = true)]
    pub inject_loss: Option<f64>,
}

/// Where a model's parameters are kept: next to its file when it is one on
/// disk, else (a model built into the binary) in the user's data folder.
fn params_path(loaded: &LoadedModel, instance: u8) -> PathBuf {
    let name = loaded.name();
    let file = match instance {
        0 => format!("{name}.params.toml"),
        n => format!("{name}.params.{n}.toml"),
    };
    let path = &loaded.source.path;
    if path.is_file() {
        path.parent().unwrap_or(Path::new(".")).join(file)
    } else {
        dirs::data_dir()
            .unwrap_or_else(std::env::temp_dir)
            .join("dirigible")
            .join(file)
    }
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
        let n = u16::from(v.instance);
        // (+ 0.0 prints a resting −0.0 as 0.0.)
        let start = v.sim.flight.state.position;
        eprintln!(
            "instance {}: system id {}, starting {:.1} m north, {:.1} m east of home",
            v.instance,
            v.system_id,
            start.x + 0.0,
            start.y + 0.0
        );
        eprintln!(
            "  ground station (QGroundControl, MAVProxy): udp 127.0.0.1:{} -> 127.0.0.1:{GCS_REMOTE_PORT}",
            GCS_LOCAL_PORT + n
        );
        eprintln!(
            "  API (MAVSDK): udp 127.0.0.1:{} -> 127.0.0.1:{}; connect with udpin://0.0.0.0:{}",
            API_LOCAL_PORT + n,
            API_REMOTE_PORT + n,
            API_REMOTE_PORT + n
        );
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
        eprintln!(
            "dirigible run: {who}stopped at {:.3} s; GCS link: {}; API link: {}; actuator controls refused {}",
            v.sim.time_us as f64 * 1e-6,
            report.links[run::GCS_LINK],
            report.links[run::API_LINK],
            report.controls_refused
        );
    }
    Ok(())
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
        None => {
            // The default folder (the user's data folder for a shipped
            // model) may not exist yet; a folder the user named must.
            let p = params_path(loaded, instance);
            if let Some(folder) = p.parent()
                && let Err(e) = std::fs::create_dir_all(folder)
            {
                tracing::warn!(folder = %folder.display(), error = %e, "cannot create the parameters' folder");
            }
            p
        }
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
    let links = run::vehicle_links(instance, loss, identity.system_id).map_err(|e| {
        Failure::Runtime(format!(
            "instance {instance}: cannot open the MAVLink links: {e}"
        ))
    })?;
    // The model's thrusters in file order are PX4's MOTOR1, MOTOR2, … (the
    // cloudship's: PWM_MAIN_FUNC 101, 102, 103 on channels 0, 1, 3).
    let motors = sim
        .flight
        .model
        .reduced
        .airframe
        .thrusters
        .iter()
        .map(|t| t.channel)
        .collect();
    let services = Services::new(
        identity,
        &[StreamProfile::Normal, StreamProfile::Onboard],
        params,
    )
    .with_motors(motors);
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

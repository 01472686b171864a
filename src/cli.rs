//! Command line (the I/O edge): parses arguments, loads files, shows progress,
//! prints results. Exit codes: 0 success, 1 runtime failure, 2 bad input.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::model::cache::{self, CachePolicy};
use crate::model::{self, BuildError, StructuralModel};
use crate::{config, physics};

mod fly;
mod info;
mod log;
mod run;
mod sim;
mod stability;
mod vtk;
mod world;

#[derive(Parser, Debug)]
#[command(
    name = "dirigible",
    version,
    about = "Flexible-airship simulator that speaks MAVLink"
)]
struct Cli {
    /// Without a command: `run`, the default airship with its autopilot.
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Inspect an airship model: mass properties, modes, exports.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
    },
    /// The airship with its embedded autopilot: a PX4-like vehicle for
    /// QGroundControl and MAVSDK (UDP 14550 and 14540+N).
    Run(Box<run::RunCmdArgs>),
    /// Simulator for PX4 SITL (HIL over TCP or UDP, lockstep).
    Sim(Box<sim::SimArgs>),
    /// Fly a scenario without an autopilot and write its trajectory (CSV).
    Fly {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output CSV (default: the scenario's `output`, else stdout).
        #[arg(long)]
        output: Option<PathBuf>,
        /// Build the model even if a cached copy exists.
        #[arg(long)]
        no_cache: bool,
    },
}

#[derive(Subcommand, Debug)]
enum ModelCommand {
    /// Mass properties, buoyancy and natural frequencies.
    Info {
        /// Shipped model name or path to a model file.
        #[arg(long, default_value = config::DEFAULT_MODEL)]
        model: String,
        /// Home position LAT,LON,ALT (deg, deg, m AMSL) for the buoyancy figures.
        #[arg(long, value_parser = parse_home)]
        home: Option<(f64, f64, f64)>,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
        /// Build the model even if a cached copy exists (and do not store it).
        #[arg(long)]
        no_cache: bool,
    },
    /// Level-flight trim and open-loop stability at each airspeed: the
    /// eigenvalues of the whole 6 + n model, named by mode.
    Stability {
        /// Shipped model name or path to a model file.
        #[arg(long, default_value = config::DEFAULT_MODEL)]
        model: String,
        /// Airspeeds to trim at, m/s, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0,1,2,4,6", value_parser = parse_speed)]
        speeds: Vec<f64>,
        /// Home position LAT,LON,ALT (deg, deg, m AMSL): the air's density.
        #[arg(long, value_parser = parse_home)]
        home: Option<(f64, f64, f64)>,
        /// Machine-readable output (keys in the README).
        #[arg(long)]
        json: bool,
        /// Build the model even if a cached copy exists (and do not store it).
        #[arg(long)]
        no_cache: bool,
    },
    /// Mode shapes.
    Modes {
        #[arg(long, default_value = config::DEFAULT_MODEL)]
        model: String,
        /// Write the mode shapes as a VTK XML unstructured grid (.vtu).
        #[arg(long)]
        export: PathBuf,
    },
}

/// Parses an airspeed: a finite number ≥ 0.
fn parse_speed(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("airspeed `{s}` is not a number ≥ 0 (m/s)")),
    }
}

/// Parses `LAT,LON,ALT`.
pub fn parse_home(s: &str) -> Result<(f64, f64, f64), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected LAT,LON,ALT, got `{s}`"));
    }
    let num = |p: &str, what: &str| -> Result<f64, String> {
        p.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or(format!("{what} `{p}` is not a number"))
    };
    let (lat, lon, alt) = (
        num(parts[0], "latitude")?,
        num(parts[1], "longitude")?,
        num(parts[2], "altitude")?,
    );
    if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
        return Err(format!("home `{s}` is off the globe"));
    }
    Ok((lat, lon, alt))
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    // Dropped when `main` returns: writes the repeat counts still held.
    let _log = log::init();
    let command = match cli.command {
        Some(command) => command,
        None => match Cli::parse_from(["dirigible", "run"]).command {
            Some(run) => run,
            None => unreachable!("`run` parses to a command"),
        },
    };
    let result = match command {
        Command::Model { command } => run_model(command),
        Command::Fly {
            scenario,
            output,
            no_cache,
        } => fly::run(&scenario, output.as_deref(), cache_policy(no_cache)),
        Command::Sim(args) => sim::run(*args),
        Command::Run(args) => run::run(*args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
    }
}

/// Why a command failed: bad input (exit 2) or a failure while running (exit 1).
#[derive(Debug)]
pub(crate) enum Failure {
    Input(String),
    Runtime(String),
}

impl From<config::ConfigError> for Failure {
    fn from(e: config::ConfigError) -> Self {
        Failure::Input(e.to_string())
    }
}

impl From<BuildError> for Failure {
    fn from(e: BuildError) -> Self {
        match e {
            BuildError::Config(c) => Failure::Input(c.to_string()),
            other => Failure::Runtime(other.to_string()),
        }
    }
}

fn run_model(command: ModelCommand) -> Result<(), Failure> {
    match command {
        ModelCommand::Info {
            model,
            home,
            json,
            no_cache,
        } => {
            let home = home.unwrap_or(model::DEFAULT_HOME);
            let reduced = reduced_model(&model, no_cache, !json)?;
            if json {
                let value = info::json(&reduced, home.2);
                println!(
                    "{}",
                    serde_json::to_string_pretty(&value).expect("serialisable")
                );
            } else {
                print!("{}", info::text(&reduced, home.2));
            }
            Ok(())
        }
        ModelCommand::Stability {
            model,
            speeds,
            home,
            json,
            no_cache,
        } => {
            let home = home.unwrap_or(model::DEFAULT_HOME);
            let reduced = reduced_model(&model, no_cache, !json)?;
            let g = crate::environment::geodesy::normal_gravity(home.0.to_radians(), home.2);
            let env = physics::stability::environment(home.2, g);
            let flight_model = physics::FlightModel::new(reduced, &env);
            let dt = crate::simulator::PHYSICS_DT;
            let results = physics::stability::analyse_speeds(&flight_model, &env, &speeds, dt)
                .map_err(|e| Failure::Runtime(e.to_string()))?;
            let name = &flight_model.reduced.name;
            if json {
                let value = stability::json(name, home.2, dt, &results);
                println!(
                    "{}",
                    serde_json::to_string_pretty(&value).expect("serialisable")
                );
            } else {
                print!("{}", stability::text(name, &results));
            }
            Ok(())
        }
        ModelCommand::Modes { model, export } => {
            let loaded = config::load_model(&model)?;
            let built = with_progress(&loaded, true, |report| {
                StructuralModel::build(&loaded, report)
            })?;
            vtk::write_modes(&built, &export)
                .map_err(|e| Failure::Runtime(format!("writing {}: {e}", export.display())))?;
            eprintln!(
                "wrote {} mode shapes to {}",
                built.modes.ncols(),
                export.display()
            );
            Ok(())
        }
    }
}

/// The reduced model of a model name or file, from the cache or built
/// (with a spinner when `show`).
fn reduced_model(
    model: &str,
    no_cache: bool,
    show: bool,
) -> Result<model::reduced::ReducedModel, Failure> {
    let loaded = config::load_model(model)?;
    let policy = cache_policy(no_cache);
    let (reduced, outcome) = with_progress(&loaded, show, |report| {
        cache::load_or_build(&loaded, &policy, report)
    })?;
    tracing::info!(?outcome, "model ready");
    Ok(reduced)
}

fn cache_policy(no_cache: bool) -> CachePolicy {
    if no_cache {
        CachePolicy::Off
    } else {
        CachePolicy::user_default()
    }
}

/// Runs a model build with a spinner on a terminal (none in `--json` mode or
/// when stderr is not a terminal).
pub(crate) fn with_progress<T>(
    loaded: &config::LoadedModel,
    show: bool,
    build: impl FnOnce(&dyn Fn(model::Stage)) -> Result<T, BuildError>,
) -> Result<T, Failure> {
    let bar = if show && std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.enable_steady_tick(std::time::Duration::from_millis(100));
        bar.set_message(format!("{}: starting", loaded.name()));
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let name = loaded.name();
    let report = |stage: model::Stage| bar.set_message(format!("{name}: {}", stage.label()));
    let built = build(&report);
    bar.finish_and_clear();
    Ok(built?)
}

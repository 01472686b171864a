//! The simulators of one run: the model, the scenario and its air, and
//! where each airship of a `--count` formation starts.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use super::sim::RunArgs;
use super::{Failure as CliFailure, with_progress};
use crate::battery::Battery;
use crate::config::{self, LoadedModel, Scenario, Source};
use crate::failures::Failures;
use crate::model::cache::{self, CachePolicy};
use crate::simulator::Simulator;

/// The default start: resting on the ground at home, calm air.
const DEFAULT_SCENARIO: &str =
    "model = \"cloudship\"\nduration_s = 1.0\n[initial]\non_ground = true\n";

/// Decimal year now, for the magnetic model (the one read of the calendar).
fn decimal_year_now() -> f64 {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    1970.0 + secs / (365.2425 * 86_400.0)
}

/// A formation's default spacing, in hull lengths. PX4's multi-vehicle SITL
/// lines its vehicles up 3 m apart, six lengths of a small quadcopter
/// (`Tools/simulation/gazebo-classic/sitl_multiple_run.sh`: Y = 3·N); an
/// airship lying in the wind on the ground swings round its nose, so three
/// of its lengths keep neighbours clear of each other.
const DEFAULT_SPACING_HULLS: f64 = 3.0;

/// The simulators of `args` (model, scenario, home, failures, battery) and
/// the model file they fly: `--count` airships in one world, one model, one
/// scenario and its air (the scenario's seed draws the wind for all of
/// them). Airship i starts `--spacing` × i north of the scenario's start,
/// its sensors drawn from seed + i (airship 0's are a single airship's).
pub(crate) fn fleet(args: &RunArgs) -> Result<(Vec<Simulator>, LoadedModel), CliFailure> {
    if let Some(d) = args.duration
        && !(d > 0.0 && d <= config::MAX_DURATION_S)
    {
        return Err(CliFailure::Input(format!(
            "--duration {d}: a number of seconds in (0, {:e}]",
            config::MAX_DURATION_S
        )));
    }
    let mut scenario = match &args.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::parse(Source::new("(default scenario)", DEFAULT_SCENARIO))?,
    };
    if let Some(seed) = args.seed {
        scenario.file.seed = seed;
    }
    let model_name = args.model.clone().unwrap_or_else(|| match &args.scenario {
        Some(_) => scenario.model_reference(),
        None => config::DEFAULT_MODEL.to_string(),
    });
    let loaded = config::load_model(&model_name)?;
    let spacing_m = match args.spacing {
        None => DEFAULT_SPACING_HULLS * loaded.file.hull_extent().0,
        Some(s) if s.is_finite() && (0.0..=MAX_SPACING_M).contains(&s) => s,
        Some(s) => {
            return Err(CliFailure::Input(format!(
                "--spacing {s}: metres in [0, {MAX_SPACING_M}]"
            )));
        }
    };
    let policy = if args.no_cache {
        CachePolicy::Off
    } else {
        CachePolicy::user_default()
    };
    let (reduced, _) = with_progress(&loaded, true, |report| {
        cache::load_or_build(&loaded, &policy, report)
    })?;
    let home = args
        .home
        .or(scenario.file.home.map(|[a, b, c]| (a, b, c)))
        .unwrap_or(crate::model::DEFAULT_HOME);
    let mut failures = scenario.file.failures.clone();
    failures.extend(args.failures.iter().cloned());
    let year = decimal_year_now();
    let fleet = (0..args.count)
        .map(|i| {
            let mut scenario = scenario.clone();
            scenario.file.initial.position_ned_m[0] += f64::from(i) * spacing_m;
            let seed = scenario.file.seed.wrapping_add(u64::from(i));
            let mut sim = Simulator::new(
                reduced.clone(),
                scenario,
                home,
                year,
                Failures(failures.clone()),
            )
            .map_err(CliFailure::Input)?
            .with_sensor_seed(seed);
            if let Some(spec) = &loaded.file.battery {
                sim = sim.with_battery(Battery::new(spec, &loaded.file.thrusters));
            }
            Ok(sim)
        })
        .collect::<Result<Vec<_>, CliFailure>>()?;
    Ok((fleet, loaded))
}

/// The farthest apart neighbours may start: a formation stays within the
/// few kilometres where the flat local frame holds.
const MAX_SPACING_M: f64 = 1000.0;

/// A file the user named, for instance N of a formation: `truth.csv` →
/// `truth.N.csv` (a single airship keeps the name as given).
pub(crate) fn per_instance(path: &Path, instance: u8, count: u8) -> PathBuf {
    if count == 1 {
        return path.to_path_buf();
    }
    let mut name = path
        .file_stem()
        .map_or_else(|| "dirigible".into(), |s| s.to_os_string());
    name.push(format!(".{instance}"));
    if let Some(ext) = path.extension() {
        name.push(".");
        name.push(ext);
    }
    path.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_formation_names_each_instance_s_files_and_a_single_airship_keeps_the_name() {
        let p = Path::new("logs/truth.csv");
        assert_eq!(per_instance(p, 0, 1), p);
        assert_eq!(per_instance(p, 0, 3), Path::new("logs/truth.0.csv"));
        assert_eq!(per_instance(p, 12, 3), Path::new("logs/truth.12.csv"));
        assert_eq!(
            per_instance(Path::new("flight"), 2, 2),
            Path::new("flight.2")
        );
        assert_eq!(
            per_instance(Path::new("a.params.toml"), 1, 2),
            Path::new("a.params.1.toml")
        );
    }
}

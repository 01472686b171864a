//! Scenario files for headless flights (`dirigible fly SCENARIO.toml`): the
//! model, the start, the environment and a schedule of actuator outputs.
//!
//! ```toml
//! model = "cloudship"          # shipped name, or a path relative to this file
//! duration_s = 60.0
//! dt_s = 0.001
//! seed = 1
//! output = "flight.csv"        # relative to this file
//! output_rate_hz = 100.0       # 0: every step
//! [initial]
//! position_ned_m = [0.0, 0.0, -20.0]
//! attitude_euler_deg = [0.0, 0.0, 90.0]   # roll, pitch, yaw (or attitude_quat_wxyz)
//! velocity_body_mps = [2.0, 0.0, 0.0]
//! rates_body_radps = [0.0, 0.0, 0.0]
//! modal = [0.001]              # initial η (missing modes are 0)
//! [environment]
//! gravity = true
//! air = "viscous"              # "ideal" (added mass only) | "none" (vacuum)
//! ground = true
//! wind = { speed_mps = 3.0, from_deg = 270.0, turbulence = "light" }
//! [[actuators]]
//! t_s = 5.0
//! outputs = [0.5, 0.5, 0.2]    # ch0, ch1, ch2…; channels not given are 0
//! ramp_s = 1.0                 # reach them linearly over this time (0: at once)
//! [[failure]]
//! kind = "motor"               # "gps_loss"; "stuck", "off", "wrong" (with sensor = "imu"…); "motor"
//! channel = 1
//! start_s = 30.0               # end_s = … to end it
//! ```

use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};
use serde::Deserialize;

use super::error::ConfigError;
use super::source::Source;
use crate::environment::wind::Wind;
use crate::failures::Failure;
use crate::physics::Air;
use crate::physics::state::Initial;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub model: String,
    pub duration_s: f64,
    #[serde(default = "ScenarioFile::default_dt")]
    pub dt_s: f64,
    #[serde(default)]
    pub seed: u64,
    /// Home latitude, longitude (deg) and ground altitude AMSL (m).
    #[serde(default)]
    pub home: Option<[f64; 3]>,
    #[serde(default)]
    pub output: Option<String>,
    #[serde(default = "ScenarioFile::default_rate")]
    pub output_rate_hz: f64,
    #[serde(default)]
    pub initial: InitialSpec,
    #[serde(default)]
    pub environment: EnvironmentSpec,
    #[serde(default)]
    pub actuators: Vec<ActuatorStep>,
    /// Injected failures: `[[failure]]` with `kind = "gps_loss" | "stuck" |
    /// "off" | "wrong" | "motor"`, `start_s`, optional `end_s`, and `sensor`
    /// or `channel` (`crate::failures`).
    #[serde(default, rename = "failure")]
    pub failures: Vec<Failure>,
}

impl ScenarioFile {
    fn default_dt() -> f64 {
        0.001
    }
    fn default_rate() -> f64 {
        100.0
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    #[serde(default)]
    pub position_ned_m: [f64; 3],
    #[serde(default)]
    pub attitude_quat_wxyz: Option<[f64; 4]>,
    #[serde(default)]
    pub attitude_euler_deg: Option<[f64; 3]>,
    #[serde(default)]
    pub velocity_body_mps: [f64; 3],
    #[serde(default)]
    pub rates_body_radps: [f64; 3],
    #[serde(default)]
    pub modal: Vec<f64>,
    #[serde(default)]
    pub modal_rate: Vec<f64>,
    /// Put the airship down on its lowest contact point (overrides the
    /// position's down coordinate).
    #[serde(default)]
    pub on_ground: bool,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSpec {
    #[serde(default = "yes")]
    pub gravity: bool,
    #[serde(default)]
    pub air: Air,
    #[serde(default = "yes")]
    pub ground: bool,
    #[serde(default)]
    pub wind: Wind,
    #[serde(default)]
    pub temperature_offset_k: f64,
    /// Uniform air density (kg/m³) instead of the ISA's, for validation.
    #[serde(default)]
    pub uniform_density_kg_m3: Option<f64>,
}

fn yes() -> bool {
    true
}

impl Default for EnvironmentSpec {
    fn default() -> Self {
        Self {
            gravity: true,
            air: Air::default(),
            ground: true,
            wind: Wind::default(),
            temperature_offset_k: 0.0,
            uniform_density_kg_m3: None,
        }
    }
}

/// From `t_s` on, the outputs move to `outputs` over `ramp_s` and stay.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorStep {
    pub t_s: f64,
    pub outputs: Vec<f64>,
    #[serde(default)]
    pub ramp_s: f64,
}

/// A parsed, validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub source: Source,
    pub file: ScenarioFile,
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::parse(Source::read(path)?)
    }

    pub fn parse(source: Source) -> Result<Self, ConfigError> {
        let file: ScenarioFile = source.parse()?;
        validate(&file, &source)?;
        Ok(Self { source, file })
    }

    /// The model as `config::load_model` takes it: a shipped name, or a path
    /// made relative to the scenario file's folder.
    pub fn model_reference(&self) -> String {
        let m = &self.file.model;
        if m.contains('/') || m.ends_with(".toml") {
            self.relative(m).display().to_string()
        } else {
            m.clone()
        }
    }

    /// The output file, relative to the scenario file's folder.
    pub fn output_path(&self) -> Option<PathBuf> {
        self.file.output.as_deref().map(|o| self.relative(o))
    }

    fn relative(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.source.path.parent().unwrap_or(Path::new(".")).join(p)
        }
    }

    /// The initial state as the physics takes it.
    pub fn initial(&self) -> Initial {
        let i = &self.file.initial;
        let attitude = match (i.attitude_quat_wxyz, i.attitude_euler_deg) {
            (Some([w, x, y, z]), _) => {
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
            }
            (None, Some([r, p, y])) => {
                UnitQuaternion::from_euler_angles(r.to_radians(), p.to_radians(), y.to_radians())
            }
            (None, None) => UnitQuaternion::identity(),
        };
        Initial {
            position_ned: Vector3::from(i.position_ned_m),
            attitude,
            velocity_body: Vector3::from(i.velocity_body_mps),
            rates_body: Vector3::from(i.rates_body_radps),
            modal: i.modal.clone(),
            modal_rate: i.modal_rate.clone(),
        }
    }

    /// Actuator outputs at time `t` from the schedule.
    pub fn outputs_at(&self, t: f64) -> [f64; 16] {
        let mut current = [0.0; 16];
        // A change at t_s applies from the step that starts at t_s, allowing
        // for the rounding of t.
        for step in self.file.actuators.iter().take_while(|s| s.t_s <= t + 1e-9) {
            let frac = if step.ramp_s > 0.0 {
                ((t - step.t_s) / step.ramp_s).min(1.0)
            } else {
                1.0
            };
            for (c, value) in current.iter_mut().enumerate() {
                let target = step.outputs.get(c).copied().unwrap_or(0.0);
                *value += (target - *value) * frac;
            }
        }
        current
    }
}

/// The longest flight a scenario or `--duration` may ask for: eleven and a
/// half days of simulated time. Beyond, a duration is a slip (`1e300`), and
/// the run would never end.
pub const MAX_DURATION_S: f64 = 1.0e6;
/// The shortest physics step: 10 µs, a hundredth of the default. Below, a
/// flight of any length takes forever.
pub const MIN_DT_S: f64 = 1.0e-5;

fn validate(f: &ScenarioFile, src: &Source) -> Result<(), ConfigError> {
    if !(f.duration_s.is_finite() && f.duration_s > 0.0 && f.duration_s <= MAX_DURATION_S) {
        return Err(src.error(
            "duration_s",
            format!(
                "must lie in (0, {MAX_DURATION_S:e}] s, got {}",
                f.duration_s
            ),
        ));
    }
    if !(f.dt_s.is_finite() && f.dt_s >= MIN_DT_S && f.dt_s <= 0.1) {
        return Err(src.error("dt_s", format!("must lie in [{MIN_DT_S:e}, 0.1] s")));
    }
    if !(f.output_rate_hz.is_finite() && f.output_rate_hz >= 0.0) {
        return Err(src.error("output_rate_hz", "must be ≥ 0 (0: every step)"));
    }
    if let Some([lat, lon, alt]) = f.home
        && !(lat.abs() <= 90.0 && lon.abs() <= 180.0 && alt.is_finite())
    {
        return Err(src.error(
            "home",
            "must be [latitude, longitude, altitude] on the globe",
        ));
    }
    let i = &f.initial;
    if i.attitude_quat_wxyz.is_some() && i.attitude_euler_deg.is_some() {
        return Err(src.error(
            "initial.attitude_euler_deg",
            "give the attitude as a quaternion or as Euler angles, not both",
        ));
    }
    if let Some(q) = i.attitude_quat_wxyz {
        let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm.is_finite() && (norm - 1.0).abs() < 1e-3) {
            return Err(src.error(
                "initial.attitude_quat_wxyz",
                format!("must be a unit quaternion, |q| = {norm}"),
            ));
        }
    }
    let finite = |field: &str, v: &[f64]| -> Result<(), ConfigError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(src.error(field, "must hold finite numbers"))
        }
    };
    finite("initial.position_ned_m", &i.position_ned_m)?;
    // A start within 1000 km of home and below 100 km (the local frame is
    // flat-Earth around home; there is no air beyond).
    if i.position_ned_m.iter().take(2).any(|x| x.abs() > 1.0e6)
        || !(-1.0e5..=1.0e4).contains(&i.position_ned_m[2])
    {
        return Err(src.error(
            "initial.position_ned_m",
            "must lie within 1000 km of home, between 100 km up and 10 km down",
        ));
    }
    finite("initial.velocity_body_mps", &i.velocity_body_mps)?;
    finite("initial.rates_body_radps", &i.rates_body_radps)?;
    finite("initial.modal", &i.modal)?;
    finite("initial.modal_rate", &i.modal_rate)?;
    if let Some(e) = i.attitude_euler_deg {
        finite("initial.attitude_euler_deg", &e)?;
    }
    if let Some(rho) = f.environment.uniform_density_kg_m3
        && !(rho.is_finite() && rho > 0.0)
    {
        return Err(src.error(
            "environment.uniform_density_kg_m3",
            "must be a positive density",
        ));
    }
    if !f.environment.temperature_offset_k.is_finite() {
        return Err(src.error("environment.temperature_offset_k", "must be finite"));
    }
    let mut last = f64::NEG_INFINITY;
    for (k, step) in f.actuators.iter().enumerate() {
        let field = |name: &str| format!("actuators[{k}].{name}");
        if !(step.t_s.is_finite() && step.t_s >= last) {
            return Err(src.error(&field("t_s"), "times must be finite and not decrease"));
        }
        last = step.t_s;
        if step.outputs.len() > 16 {
            return Err(src.error(&field("outputs"), "at most 16 channels"));
        }
        if let Some(v) = step
            .outputs
            .iter()
            .find(|v| !(v.is_finite() && v.abs() <= 1.0))
        {
            return Err(src.error(
                &field("outputs"),
                format!("outputs lie in [−1, 1], got {v}"),
            ));
        }
        if !(step.ramp_s.is_finite() && step.ramp_s >= 0.0) {
            return Err(src.error(&field("ramp_s"), "must be ≥ 0"));
        }
    }
    Ok(())
}

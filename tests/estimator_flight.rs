//! The navigation filter on the simulator (issue 16, item 5): the embedded
//! estimator (`autopilot::estimator`, through its public API only) fed with
//! the HIL_SENSOR and HIL_GPS messages of the simulated sensors over a
//! whole flight of the cloudship, judged against the ground truth by its
//! own covariance.
//!
//! The flight: on the ground for 25 s (alignment, the GPS checks, the
//! origin; the 0.34 kg heavy ship slides with the wind meanwhile), a climb
//! on the tilted main thrusters, a cruise at up to 5 m/s through the air
//! with turns both ways on the tail thruster that climbs on to about 125 m,
//! and a descent at 1.2 m/s; 200 s in a steady 2 m/s wind from the north,
//! with the hull's vibration in the IMU and the pitot fused (so the wind is
//! estimated). The actuators follow a fixed schedule (no autopilot: the
//! estimator alone is under test, and the flight is the same for every
//! seed; the seeds change the sensors' noise).
//!
//! The anchors (the filter's own claims):
//! - NEES (normalised estimation error squared, Bar-Shalom, Li &
//!   Kirubarajan, *Estimation with Applications to Tracking and
//!   Navigation*, 2001, §5.4): per axis, the error over the standard
//!   deviation the filter reports, squared, has mean 1 for a consistent
//!   filter. The errors are correlated in time, so the samples count for
//!   ν = Σ n/τ_int degrees of freedom, τ_int the integrated autocorrelation
//!   time of each error series (in samples, summed while positive; Sokal,
//!   "Monte Carlo methods in statistical mechanics", 1996); the mean must
//!   not exceed the 99.9 % point of χ²_ν/ν (Wilson & Hilferty 1931). Only
//!   overconfidence fails: EKF2, which this filter follows, is tuned to be
//!   conservative.
//! - NIS and PX4's innovation test ratios (EKF2's `estimator_aid_source`
//!   topics): every measurement of a nominal flight passes its gate (test
//!   ratio ≤ 1), and the mean normalised innovation squared (test ratio ×
//!   gate²; for a group, the largest component's) stays below the same
//!   χ² bound, with ν from the autocorrelation of the NIS series.
//!
//! The truth: position, velocity and attitude of the IMU's mount
//! (`physics::kinematics::point`, the hull's deformation included); the
//! estimate's position is its global one (origin plus local position)
//! mapped into the simulator's NED frame.

use dirigible::autopilot::estimator::{Estimate, Estimator, EstimatorConfig, FusionStatus};
use dirigible::config::{self, Scenario, Source};
use dirigible::environment::geodesy::{Geodetic, LocalFrame};
use dirigible::failures::Failures;
use dirigible::link::hil::{self, Controls, Latest};
use dirigible::model::cache::{self, CachePolicy};
use dirigible::model::reduced::ReducedModel;
use dirigible::physics::kinematics;
use dirigible::simulator::Simulator;
use nalgebra::Vector3;

const HOME: (f64, f64, f64) = (47.397_742, 8.545_594, 488.0);
const YEAR: f64 = 2026.9;
const FLIGHT_S: f64 = 200.0;
/// Judged from 10 s after the origin is set (at about 6 s), every 0.5 s.
const JUDGED_FROM_S: f64 = 16.0;
const EVERY_US: u64 = 500_000;

/// Outputs (ch0, ch1 main motors, ch2 tilt servo, ch3 tail thruster) at `t`.
fn schedule(t: f64) -> [f64; 4] {
    match t {
        t if t < 25.0 => [0.0; 4],
        t if t < 55.0 => [0.2, 0.2, 0.5, 0.0],
        t if t < 75.0 => [0.6, 0.6, 0.06, 0.0],
        t if t < 95.0 => [0.6, 0.6, 0.06, 0.5],
        t if t < 115.0 => [0.6, 0.6, 0.06, 0.0],
        t if t < 135.0 => [0.6, 0.6, 0.06, -0.5],
        t if t < 175.0 => [0.4, 0.4, 0.0, 0.0],
        _ => [0.0; 4],
    }
}

fn cloudship() -> ReducedModel {
    let loaded = config::load_model("cloudship").expect("shipped");
    cache::load_or_build(&loaded, &CachePolicy::user_default(), &|_| {})
        .expect("builds")
        .0
}

/// The estimator configured for the simulated sensors: the defaults (which
/// are the simulator's default sensors'), with the accelerometer-bias random
/// walk, the receiver's white noise and its correlation time the model
/// file specifies (`ImuSpec`, `GpsSpec`) and the field model's date the
/// simulator's.
fn configured_for(reduced: &ReducedModel) -> EstimatorConfig {
    let spec = &reduced.airframe.sensors.as_ref().expect("sensors").spec;
    EstimatorConfig {
        accel_bias_noise: spec.imu.accel_bias_random_walk,
        gps_white_noise_m: spec.gps.white_noise_m,
        gps_correlation_s: spec.gps.correlation_s,
        magnetic_date: dirigible::environment::magnetic::date_from_decimal_year(YEAR)
            .expect("a date"),
        ..EstimatorConfig::default()
    }
}

/// The aiding sources, their gates and the names they are printed with.
const SOURCES: [&str; 6] = [
    "GPS position",
    "GPS height",
    "GPS velocity",
    "barometer",
    "heading",
    "airspeed",
];

fn sources(e: &Estimate) -> [FusionStatus; 6] {
    let f = e.fusion;
    [
        f.gps_position,
        f.gps_height,
        f.gps_velocity,
        f.baro,
        f.mag_heading,
        f.airspeed,
    ]
}

fn gates(c: &EstimatorConfig) -> [f64; 6] {
    [
        c.gps_position_gate,
        c.gps_position_gate,
        c.gps_velocity_gate,
        c.baro_gate,
        c.heading_gate,
        c.airspeed_gate,
    ]
}

/// What one flight leaves: per error axis (attitude N, E, D; velocity N,
/// E, D; position N, E, D) the series of error/σ, per source the series of
/// NIS, and the worst counters.
#[derive(Default)]
struct Record {
    z: [Vec<f64>; 9],
    nis: [Vec<f64>; 6],
    rejected: [u64; 6],
    rms: [f64; 9],
    unhealthy: usize,
    resets: u64,
}

/// Flies the schedule with `seed`, the IMU at `imu_hz`, the estimator
/// configured by `cfg`.
fn fly(seed: u64, imu_hz: f64, cfg: EstimatorConfig) -> Record {
    let mut reduced = cloudship();
    reduced
        .airframe
        .sensors
        .as_mut()
        .expect("sensors")
        .spec
        .imu
        .rate_hz = imu_hz;
    let text = format!(
        "model = \"cloudship\"\nduration_s = 1.0\nseed = {seed}\n[initial]\non_ground = true\n\
         [environment]\nground = true\nwind = {{ speed_mps = 2.0, from_deg = 10.0 }}\n"
    );
    let scenario = Scenario::parse(Source::new("flight.toml", &text)).expect("scenario");
    let mut sim =
        Simulator::new(reduced, scenario, HOME, YEAR, Failures::default()).expect("simulator");
    let mounts = sim.flight.model.reduced.airframe.sensors.as_ref();
    let imu = mounts.expect("sensors").imu.clone();
    let home = LocalFrame::new(Geodetic::from_degrees(HOME.0, HOME.1, HOME.2));
    let mut estimator = Estimator::new(cfg);
    let gate = gates(&cfg);
    let mut latest = Latest::default();
    let mut record = Record::default();
    let mut counts = [(0u64, 0u64); 6];
    let mut squares = [0.0; 9];
    let mut samples = 0usize;
    while sim.time_us < (FLIGHT_S * 1e6) as u64 {
        let frame = sim.sample();
        latest.update(&frame);
        estimator.update_sensor(&hil::hil_sensor(&frame, &latest, false));
        if let Some(fix) = &frame.gps {
            estimator.update_gps(&hil::hil_gps(fix, frame.time_us));
        }
        let e = estimator.estimate();
        for (i, s) in sources(&e).iter().enumerate() {
            if (s.accepted, s.rejected) != counts[i] {
                record.nis[i].push(s.test_ratio * gate[i] * gate[i]);
                record.rejected[i] += s.rejected - counts[i].1;
                counts[i] = (s.accepted, s.rejected);
            }
        }
        let t = frame.time_us as f64 * 1e-6;
        if t >= JUDGED_FROM_S && frame.time_us.is_multiple_of(EVERY_US) {
            let mut state = sim.flight.state.clone();
            let acc = kinematics::accelerations(&sim.flight.model, &mut state, &sim.flight.env);
            let truth = kinematics::point(&state, &acc, &imu);
            let g = e.global.expect("an origin");
            let position =
                home.geodetic_to_ned(&Geodetic::from_degrees(g.lat_deg, g.lon_deg, g.alt_msl_m));
            let attitude: Vector3<f64> = (e.attitude * truth.attitude.inverse()).scaled_axis();
            let errors = [
                (attitude, e.attitude_std_rad),
                (e.velocity_ned - truth.velocity_ned, e.velocity_std_m_s),
                (position - truth.position_ned, e.position_std_m),
            ];
            for (g, (error, sd)) in errors.iter().enumerate() {
                for i in 0..3 {
                    record.z[3 * g + i].push(error[i] / sd[i]);
                    squares[3 * g + i] += error[i] * error[i];
                }
            }
            samples += 1;
            record.unhealthy += usize::from(!e.health.healthy);
        }
        let mut outputs = [0.0; 16];
        outputs[..4].copy_from_slice(&schedule(t));
        sim.advance(&Controls {
            outputs,
            armed: true,
            motor_test: false,
            lockstep: true,
        })
        .expect("the flight steps");
    }
    let c = estimator.estimate().counters;
    record.resets = c.filter_resets + c.numerical_faults + c.gps_resets + c.yaw_resets;
    record.rms = squares.map(|s| (s / samples as f64).sqrt());
    record
}

/// Integrated autocorrelation time of a series, in samples: 1 + 2Σρ(k)
/// over the lags while ρ stays positive. For estimation errors, whose mean
/// is zero if the filter is unbiased, about zero (`mean` = 0: a constant
/// offset then counts as fully correlated, one degree of freedom); for NIS
/// series about their own mean.
fn correlation_time(x: &[f64], mean: f64) -> f64 {
    let n = x.len();
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    if var == 0.0 {
        return n as f64;
    }
    let mut tau = 1.0;
    for lag in 1..n {
        let rho = (0..n - lag)
            .map(|i| (x[i] - mean) * (x[i + lag] - mean))
            .sum::<f64>()
            / ((n - lag) as f64 * var);
        if rho <= 0.0 {
            break;
        }
        tau += 2.0 * rho;
    }
    tau.min(n as f64)
}

/// The 99.9 % point of χ²_ν/ν (Wilson & Hilferty 1931, z = 3.09).
fn chi2_mean_bound(nu: f64) -> f64 {
    let a = 2.0 / (9.0 * nu);
    (1.0 - a + 3.09 * a.sqrt()).powi(3)
}

/// Mean of the squares of the pooled series and the bound their degrees of
/// freedom give: ν = Σ n/τ_int over the flights (each at least one).
fn mean_and_bound(series: &[&[f64]], squared: bool) -> (f64, f64, f64) {
    let (mut sum, mut count, mut nu) = (0.0, 0usize, 0.0);
    for x in series {
        if x.is_empty() {
            continue;
        }
        let values: Vec<f64> = if squared {
            x.iter().map(|v| v * v).collect()
        } else {
            x.to_vec()
        };
        sum += values.iter().sum::<f64>();
        count += values.len();
        // For the NEES the error series itself carries the correlation;
        // for the NIS only its squares are known.
        let centre = if squared {
            0.0
        } else {
            x.iter().sum::<f64>() / x.len() as f64
        };
        nu += (x.len() as f64 / correlation_time(x, centre)).max(1.0);
    }
    (sum / count.max(1) as f64, chi2_mean_bound(nu), nu)
}

const AXES: [&str; 9] = [
    "attitude N",
    "attitude E",
    "attitude D (yaw)",
    "velocity N",
    "velocity E",
    "velocity D",
    "position N",
    "position E",
    "position D",
];

/// Flies `seeds` at `imu_hz` and checks the NEES of the axes `judged` and
/// the NIS of every source; returns the failures (axis or source, mean,
/// bound).
fn consistency(
    seeds: &[u64],
    imu_hz: f64,
    cfg: &dyn Fn(&ReducedModel) -> EstimatorConfig,
    judged: &[usize],
) -> Vec<String> {
    let reduced = cloudship();
    let records: Vec<Record> = seeds
        .iter()
        .map(|&s| fly(s, imu_hz, cfg(&reduced)))
        .collect();
    let mut failures = Vec::new();
    for (i, axis) in AXES.iter().enumerate() {
        let series: Vec<&[f64]> = records.iter().map(|r| r.z[i].as_slice()).collect();
        let (mean, bound, nu) = mean_and_bound(&series, true);
        let rms = records.iter().map(|r| r.rms[i]).sum::<f64>() / records.len() as f64;
        let unit = if i < 3 {
            "°"
        } else if i < 6 {
            " m/s"
        } else {
            " m"
        };
        let rms = if i < 3 { rms.to_degrees() } else { rms };
        println!(
            "IMU {imu_hz} Hz, {axis:>16}: RMS error {rms:.3}{unit}, mean NEES {mean:.3} (bound {bound:.3}, ν = {nu:.0}){}",
            if judged.contains(&i) {
                ""
            } else {
                " — not judged here"
            }
        );
        if judged.contains(&i) && mean > bound {
            failures.push(format!("{axis}: mean NEES {mean:.3} > {bound:.3}"));
        }
    }
    for (i, source) in SOURCES.iter().enumerate() {
        let series: Vec<&[f64]> = records.iter().map(|r| r.nis[i].as_slice()).collect();
        let (mean, bound, nu) = mean_and_bound(&series, false);
        let count: usize = series.iter().map(|s| s.len()).sum();
        let rejected: u64 = records.iter().map(|r| r.rejected[i]).sum();
        println!(
            "IMU {imu_hz} Hz, {source:>12}: {count} measurements, {rejected} rejected, mean NIS {mean:.3} (bound {bound:.3}, ν = {nu:.0})"
        );
        if rejected > 0 {
            failures.push(format!("{source}: {rejected} measurements rejected"));
        }
        if count > 0 && mean > bound {
            failures.push(format!("{source}: mean NIS {mean:.3} > {bound:.3}"));
        }
    }
    for (seed, r) in seeds.iter().zip(&records) {
        if r.unhealthy > 0 || r.resets > 0 {
            failures.push(format!(
                "seed {seed}: {} unhealthy samples, {} resets",
                r.unhealthy, r.resets
            ));
        }
    }
    failures
}

/// The axes the filter is consistent in when configured for its sensors:
/// tilt (attitude about north and east), velocity, height.
const CONSISTENT: [usize; 6] = [0, 1, 3, 4, 5, 8];

/// Consistency of the estimator configured for the simulated sensors, at
/// IMU rates of 250 Hz (four seeds) and 500 Hz (two): tilt, velocity and
/// height within their own covariance (NEES), every source's innovations
/// within theirs (NIS), no measurement rejected by PX4's innovation test, no
/// reset, healthy throughout. Measured, 250 Hz / 500 Hz: mean NEES tilt
/// 0.81, 0.70 / 1.25, 0.72; velocity N, E, D 1.21, 1.10, 0.41 / 1.23,
/// 1.28, 0.48; height 1.42 / 3.73 (its error is mostly the first fix's
/// height error, one draw per flight, hence ν = 2 at 500 Hz); mean NIS at
/// most 0.66 (GPS height), no rejection among 7 796 GPS fixes, 39 800
/// barometer, 79 600 heading and 41 285 airspeed samples (250 Hz). Catches
/// an estimator whose covariance no longer covers its errors in these
/// states, a measurement model that makes innovations larger than their
/// variance, a gate that rejects good data. Run time: about 40 s.
#[test]
fn estimator_on_the_simulator_is_consistent_in_tilt_velocity_and_height() {
    let mut failures = consistency(&[1, 2, 3, 4], 250.0, &configured_for, &CONSISTENT);
    failures.extend(consistency(&[5, 6], 500.0, &configured_for, &CONSISTENT));
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Consistency in every state, yaw and horizontal position included, both
/// configured for the sensors as above and with the default configuration
/// (two seeds at 250 Hz each). Measured, configured / default: mean NEES
/// yaw 0.72 / 1.69 (RMS 0.52°), position N, E 1.63, 0.90 / 1.63, 0.90 (RMS
/// 0.54 and 0.43 m), tilt 0.80, 0.60 / 0.81, 0.60, vertical velocity 0.43
/// / 0.43. Catches what it caught before these were fixed: a heading fused
/// with no sensitivity to tilt, which at Zurich's 63.6° dip averages a
/// tilt error of up to tan 63.6° ≈ 2 times itself into a yaw it is sure of
/// (yaw NEES 17.5, RMS 0.67° against σ 0.15°); GPS fixes fused as
/// independent while the receiver's error wanders over 60 s (position N, E
/// 39.7, 21.1, RMS 0.64 and 0.52 m against σ 0.12 m); and an
/// accelerometer-bias random walk of 3e-4 m/s³/√Hz, a twentieth of the
/// simulated IMU's, in the defaults (tilt 3.0, 3.3, yaw 16.1, vertical
/// velocity 19.6). Run time: about 5 s.
#[test]
fn estimator_is_consistent_in_every_state_with_its_default_configuration() {
    let all: Vec<usize> = (0..9).collect();
    let mut failures = consistency(&[1, 2], 250.0, &configured_for, &all);
    failures.extend(consistency(
        &[1, 2],
        250.0,
        &|_| EstimatorConfig::default(),
        &all,
    ));
    assert!(failures.is_empty(), "{failures:#?}");
}

//! The sensors of the cloudship resting on the ground for 30 minutes of
//! simulated time (issue 14, acceptance 3), judged against the ground truth:
//!
//! - the GPS position errors (fix minus the antenna's true position) have
//!   the RMS the receiver reports: per horizontal axis within 20 % of the
//!   mean eph, vertically within 20 % of the mean epv. PX4 reads eph as the
//!   1-σ of each horizontal axis (EKF2 `gps_control.cpp` uses it as the
//!   north and the east standard deviation alike), so the horizontal RMS is
//!   taken over north and east together: √(mean(e_N² + e_E²)/2).
//! - a heading from the magnetometer alone, levelled with the true tilt of
//!   its mount and the WMM declination added, is within 0.5° of the true
//!   heading on average: nothing but the magnetometer's own noise and bias
//!   is in it. Levelled with the accelerometer at the same mount, as a
//!   compass does, the accelerometer's bias adds tan(inclination) ≈ 2 times
//!   its tilt error; that heading is asserted to the same 0.5°.
//!
//! The GPS error is a Gauss–Markov process of 60 s correlation: over 30
//! minutes its RMS has a relative standard deviation of about 13 %
//! vertically and 9 % horizontally (`src/sensors/gps.rs`), so the 20 % hold
//! for most seeds but not for every one; three seeds are flown.

use dirigible::config::{self, Scenario, Source};
use dirigible::environment::geodesy::Geodetic;
use dirigible::environment::magnetic;
use dirigible::failures::Failures;
use dirigible::link::hil::Controls;
use dirigible::model::reduced::ReducedModel;
use dirigible::physics::kinematics;
use dirigible::simulator::Simulator;
use nalgebra::UnitQuaternion;

const HOME: (f64, f64, f64) = (47.397742, 8.545594, 488.0);
const YEAR: f64 = 2026.5;
const MINUTES: f64 = 30.0;

struct AtRest {
    horizontal_rms_m: f64,
    vertical_rms_m: f64,
    mean_eph_m: f64,
    mean_epv_m: f64,
    heading_error_mean_deg: f64,
    heading_error_sd_deg: f64,
    compass_error_mean_deg: f64,
    fixes: usize,
}

fn at_rest(reduced: &ReducedModel, seed: u64) -> AtRest {
    let text = format!(
        "model = \"cloudship\"\nduration_s = 1.0\nseed = {seed}\n[initial]\non_ground = true\n"
    );
    let scenario = Scenario::parse(Source::new("rest.toml", text)).expect("valid scenario");
    let mut sim = Simulator::new(reduced.clone(), scenario, HOME, YEAR, Failures::default())
        .expect("a simulator");
    let home = Geodetic::from_degrees(HOME.0, HOME.1, HOME.2);
    let date = magnetic::date_from_decimal_year(YEAR).unwrap();
    let declination = magnetic::earth_field(&home, date).unwrap().declination_rad;
    let mounts = sim.flight.model.reduced.airframe.sensors.clone().unwrap();
    let idle = Controls {
        outputs: [0.0; 16],
        armed: false,
        motor_test: false,
        lockstep: true,
    };
    let (mut h2, mut v2, mut eph, mut epv, mut fixes) = (0.0, 0.0, 0.0, 0.0, 0usize);
    let (mut headings, mut compass) = (Vec::new(), Vec::new());
    let periods = (MINUTES * 60.0 * 1e6 / sim.period_us as f64) as usize;
    for _ in 0..periods {
        let frame = sim.sample();
        let f = &mut sim.flight;
        let acc = kinematics::accelerations(&f.model, &mut f.state, &f.env);
        let accel = frame.imu.accel;
        if let Some(fix) = &frame.gps {
            let antenna = kinematics::point(&f.state, &acc, &mounts.gps).position_ned;
            let measured = sim.local.geodetic_to_ned(&Geodetic::from_degrees(
                fix.lat_deg,
                fix.lon_deg,
                fix.alt_m,
            ));
            let e = measured - antenna;
            h2 += e.x * e.x + e.y * e.y;
            v2 += e.z * e.z;
            eph += fix.eph_m;
            epv += fix.epv_m;
            fixes += 1;
        }
        if let Some(m) = frame.mag {
            let (_, _, truth) = f.state.attitude.euler_angles();
            let wrap = |a: f64| {
                (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
            };
            // Levelled with the mount's true tilt: the magnetometer alone.
            let mount = kinematics::point(&f.state, &acc, &mounts.mag).attitude;
            let (roll, pitch, _) = mount.euler_angles();
            let h = UnitQuaternion::from_euler_angles(roll, pitch, 0.0) * m;
            headings.push(wrap(declination - h.y.atan2(h.x) - truth).to_degrees());
            // Levelled with the accelerometer, as a compass does.
            let roll = (-accel.y).atan2(-accel.z);
            let pitch = accel.x.atan2(accel.y.hypot(accel.z));
            let h = UnitQuaternion::from_euler_angles(roll, pitch, 0.0) * m;
            compass.push(wrap(declination - h.y.atan2(h.x) - truth).to_degrees());
        }
        sim.advance(&idle).expect("steps");
    }
    let n = fixes as f64;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let sd = |v: &[f64]| {
        let m = mean(v);
        (v.iter().map(|e| (e - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    AtRest {
        horizontal_rms_m: (h2 / (2.0 * n)).sqrt(),
        vertical_rms_m: (v2 / n).sqrt(),
        mean_eph_m: eph / n,
        mean_epv_m: epv / n,
        heading_error_mean_deg: mean(&headings),
        heading_error_sd_deg: sd(&headings),
        compass_error_mean_deg: mean(&compass),
        fixes,
    }
}

#[test]
fn gps_errors_match_the_reported_accuracy_and_the_compass_has_no_bias() {
    let loaded = config::load_model("cloudship").expect("shipped");
    let reduced = ReducedModel::build(&loaded, &|_| {}).expect("builds");
    for seed in [1, 2, 3] {
        let r = at_rest(&reduced, seed);
        println!(
            "seed {seed}, {MINUTES} min at rest, {} fixes: GPS horizontal RMS {:.3} m per axis \
             (radial {:.3} m) vs mean eph {:.3} m ({:+.1} %); vertical RMS {:.3} m vs mean epv {:.3} m \
             ({:+.1} %); magnetic heading error {:+.3}° mean, {:.3}° SD; levelled by the \
             accelerometer {:+.3}° mean",
            r.fixes,
            r.horizontal_rms_m,
            r.horizontal_rms_m * 2f64.sqrt(),
            r.mean_eph_m,
            (r.horizontal_rms_m / r.mean_eph_m - 1.0) * 100.0,
            r.vertical_rms_m,
            r.mean_epv_m,
            (r.vertical_rms_m / r.mean_epv_m - 1.0) * 100.0,
            r.heading_error_mean_deg,
            r.heading_error_sd_deg,
            r.compass_error_mean_deg
        );
        assert!((r.horizontal_rms_m / r.mean_eph_m - 1.0).abs() < 0.2);
        assert!((r.vertical_rms_m / r.mean_epv_m - 1.0).abs() < 0.2);
        assert!(r.heading_error_mean_deg.abs() < 0.5);
        assert!(r.compass_error_mean_deg.abs() < 0.5);
    }
}

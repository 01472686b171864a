//! The navigation filter against a synthetic flight whose truth is known in
//! closed form: an airship hovering with a pendulum swing of its hull, then
//! flying a 100 m square with rounded corners at 4 m/s, climbing 10 m on the
//! second side, with a 6 Hz elastic mode shaking the accelerometer, constant
//! sensor biases, a steady wind, and sensors at the simulator's default
//! rates and noise densities. The filter is given only the HIL_SENSOR and
//! HIL_GPS messages such a flight produces.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use dirigible::autopilot::estimator::{Estimate, Estimator, EstimatorConfig};
use dirigible::environment::atmosphere::isa;
use dirigible::environment::geodesy::{Geodetic, LocalFrame, normal_gravity};
use dirigible::environment::magnetic::earth_field;
use dirigible::random::{SeededRng, seeded};
use mavlink::dialects::common::{HIL_GPS_DATA, HIL_SENSOR_DATA, HilSensorUpdatedFlags};
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rand_distr::{Distribution, StandardNormal};

mod allocations;

#[global_allocator]
static ALLOCATOR: allocations::Counting = allocations::Counting;

use allocations::count as allocations;

// --- The truth.

const HOVER_S: f64 = 15.0;
const CRUISE_M_S: f64 = 4.0;
const RAMP_S: f64 = 8.0;
const SIDE_M: f64 = 100.0;
const CORNER_RADIUS_M: f64 = 10.0;
const HOVER_HEIGHT_M: f64 = 30.0;
const CLIMB_M: f64 = 10.0;
const CLIMB_START_S: f64 = 45.0;
const CLIMB_S: f64 = 20.0;
/// Pendulum swing of the hull: frequency and roll, pitch and yaw amplitudes.
const SWING_HZ: f64 = 0.2;
const SWING_RAD: [f64; 3] = [0.026, 0.017, 0.01];
/// Elastic hull mode felt by the accelerometer.
const VIBRATION_HZ: f64 = 6.0;
const VIBRATION_M_S2: f64 = 0.3;

const GYRO_BIAS: [f64; 3] = [0.005, -0.005, 0.005];
const ACCEL_BIAS: [f64; 3] = [0.05, -0.05, 0.05];
/// Barometer reads this much high (a non-standard sea-level pressure).
const BARO_OFFSET_M: f64 = 6.0;
const WIND_NE: [f64; 2] = [1.5, -1.0];

const IMU_PERIOD_US: u64 = 4_000;
const MAG_PERIOD_US: u64 = 10_000;
const BARO_PERIOD_US: u64 = 20_000;
const GPS_PERIOD_US: u64 = 100_000;
const GPS_DELAY_S: f64 = 0.01;

fn home() -> Geodetic {
    Geodetic::from_degrees(47.397_742, 8.545_594, 488.0)
}

#[derive(Debug, Clone, Copy)]
struct Truth {
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    acceleration: Vector3<f64>,
    attitude: UnitQuaternion<f64>,
    rates_body: Vector3<f64>,
}

/// Distance along the path, speed and its rate at time `t`: still while
/// hovering, then a (1 − cos) ramp to cruise.
fn progress(t: f64) -> (f64, f64, f64) {
    let t = t - HOVER_S;
    if t <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let v = CRUISE_M_S;
    if t < RAMP_S {
        let w = PI / RAMP_S;
        (
            0.5 * v * (t - (w * t).sin() / w),
            0.5 * v * (1.0 - (w * t).cos()),
            0.5 * v * w * (w * t).sin(),
        )
    } else {
        (0.5 * v * RAMP_S + v * (t - RAMP_S), v, 0.0)
    }
}

/// Point, heading and curvature at distance `s` along a square flown
/// clockwise seen from above (right turns), starting north from the origin.
fn path(s: f64) -> (Vector2<f64>, f64, f64) {
    let r = CORNER_RADIUS_M;
    let straight = SIDE_M - 2.0 * r;
    let arc = FRAC_PI_2 * r;
    let lap = 4.0 * (straight + arc);
    let mut s = s.rem_euclid(lap);
    let mut start = Vector2::zeros();
    let mut heading: f64 = 0.0;
    loop {
        let dir = Vector2::new(heading.cos(), heading.sin());
        let right = Vector2::new(-heading.sin(), heading.cos());
        if s < straight {
            return (start + dir * s, heading, 0.0);
        }
        s -= straight;
        let corner = start + dir * straight;
        let centre = corner + right * r;
        if s < arc {
            let h = heading + s / r;
            let point = centre - Vector2::new(-h.sin(), h.cos()) * r;
            return (point, h, 1.0 / r);
        }
        s -= arc;
        heading += FRAC_PI_2;
        start = centre - Vector2::new(-heading.sin(), heading.cos()) * r;
    }
}

fn truth(t: f64) -> Truth {
    let (s, speed, speed_rate) = progress(t);
    let (xy, track, curvature) = path(s);
    let dir = Vector2::new(track.cos(), track.sin());
    let right = Vector2::new(-track.sin(), track.cos());
    let v_h = dir * speed;
    let a_h = dir * speed_rate + right * speed * speed * curvature;

    // Height: hover, then a (1 − cos) climb.
    let tau = ((t - CLIMB_START_S) / CLIMB_S).clamp(0.0, 1.0);
    let climbing = (0.0..1.0).contains(&tau) && t > CLIMB_START_S;
    let w = PI / CLIMB_S;
    let height = HOVER_HEIGHT_M + CLIMB_M * 0.5 * (1.0 - (PI * tau).cos());
    let (climb_rate, climb_accel) = if climbing {
        (
            CLIMB_M * 0.5 * w * (PI * tau).sin(),
            CLIMB_M * 0.5 * w * w * (PI * tau).cos(),
        )
    } else {
        (0.0, 0.0)
    };

    // Attitude: along the track, with the pendulum swing.
    let ws = TAU * SWING_HZ;
    let phase = [ws * t, ws * t + 1.0, 0.5 * ws * t];
    let rates = [ws, ws, 0.5 * ws];
    let roll = SWING_RAD[0] * phase[0].sin();
    let pitch = SWING_RAD[1] * phase[1].sin();
    let yaw = track + SWING_RAD[2] * phase[2].sin();
    let roll_rate = SWING_RAD[0] * rates[0] * phase[0].cos();
    let pitch_rate = SWING_RAD[1] * rates[1] * phase[1].cos();
    let yaw_rate = speed * curvature + SWING_RAD[2] * rates[2] * phase[2].cos();
    // Body rates from Euler-angle rates (Z-Y-X).
    let rates_body = Vector3::new(
        roll_rate - yaw_rate * pitch.sin(),
        pitch_rate * roll.cos() + yaw_rate * roll.sin() * pitch.cos(),
        -pitch_rate * roll.sin() + yaw_rate * roll.cos() * pitch.cos(),
    );
    Truth {
        position: Vector3::new(xy.x, xy.y, -height),
        velocity: Vector3::new(v_h.x, v_h.y, -climb_rate),
        acceleration: Vector3::new(a_h.x, a_h.y, -climb_accel),
        attitude: UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        rates_body,
    }
}

// --- The sensors.

#[derive(Debug, Clone, Copy, Default)]
struct Scenario {
    seed: u64,
    duration_s: f64,
    /// GPS silent from .0 to .1, s.
    gps_outage: Option<(f64, f64)>,
    /// One GPS fix at this time displaced north by this much, m.
    gps_jump: Option<(f64, f64)>,
    /// The magnetometer's field turned by this much about the vertical until
    /// this time (steel near the mooring mast), rad and s.
    mag_disturbance: Option<(f64, f64)>,
    /// Age of the GPS fixes when sent, s, if not `GPS_DELAY_S`.
    gps_delay_s: Option<f64>,
    /// The filter's configuration, if not the default.
    config: Option<EstimatorConfig>,
    /// Every this many HIL_SENSOR messages, one carries NaNs (and every
    /// `GPS_CORRUPT_EVERY` HIL_GPS, an impossible latitude).
    nan_every: Option<u64>,
}

struct Sensors {
    rng: SeededRng,
    frame: LocalFrame,
    field_gauss: Vector3<f64>,
    gravity: f64,
    gps_walk: Vector3<f64>,
}

fn normal(rng: &mut SeededRng) -> f64 {
    StandardNormal.sample(rng)
}

fn noise3(rng: &mut SeededRng, sigma: f64) -> Vector3<f64> {
    Vector3::new(normal(rng), normal(rng), normal(rng)) * sigma
}

/// The simulator's receiver (`GpsSpec`): white noise of 0.1 m on a
/// Gauss–Markov wander of 0.5 m (horizontal) and 0.8 m (vertical) over 60 s.
const GPS_WHITE_M: [f64; 3] = [0.1, 0.1, 0.1];
const GPS_WALK_M: [f64; 3] = [0.5, 0.5, 0.8];
const GPS_WALK_TAU_S: f64 = 60.0;
const GPS_VEL_NOISE_M_S: f64 = 0.1;
const GPS_CORRUPT_EVERY: u64 = 7;

impl Sensors {
    fn new(seed: u64) -> Self {
        let home = home();
        let cfg = EstimatorConfig::default();
        Self {
            rng: seeded(seed),
            frame: LocalFrame::new(home),
            field_gauss: earth_field(&home, cfg.magnetic_date).unwrap().ned_gauss(),
            gravity: normal_gravity(home.lat_rad, home.alt_m),
            gps_walk: Vector3::zeros(),
        }
    }

    fn hil_sensor(&mut self, time_us: u64, sc: &Scenario) -> HIL_SENSOR_DATA {
        let t = time_us as f64 * 1e-6;
        let x = truth(t);
        let r_t = x.attitude.inverse();
        let rate = 1e6 / IMU_PERIOD_US as f64;
        let cfg = EstimatorConfig::default();

        let vib = (TAU * VIBRATION_HZ * t).sin() * VIBRATION_M_S2;
        let specific_force = r_t * (x.acceleration - Vector3::new(0.0, 0.0, self.gravity))
            + Vector3::new(0.5 * vib, 0.0, vib);
        let accel = specific_force
            + Vector3::from(ACCEL_BIAS)
            + noise3(&mut self.rng, cfg.accel_noise * rate.sqrt());
        let gyro = x.rates_body
            + Vector3::from(GYRO_BIAS)
            + noise3(&mut self.rng, cfg.gyro_noise * rate.sqrt());

        let mut bits = 0b111_111_u32;
        let mut m = HIL_SENSOR_DATA {
            time_usec: time_us,
            xacc: accel.x as f32,
            yacc: accel.y as f32,
            zacc: accel.z as f32,
            xgyro: gyro.x as f32,
            ygyro: gyro.y as f32,
            zgyro: gyro.z as f32,
            ..HIL_SENSOR_DATA::DEFAULT
        };
        if time_us % MAG_PERIOD_US < IMU_PERIOD_US {
            let mut field = self.field_gauss;
            if let Some((angle, until)) = sc.mag_disturbance
                && t < until
            {
                field = UnitQuaternion::from_euler_angles(0.0, 0.0, angle) * field;
            }
            let sigma = 4e-4 * (1e6 / MAG_PERIOD_US as f64).sqrt();
            let mag = r_t * field + noise3(&mut self.rng, sigma);
            (m.xmag, m.ymag, m.zmag) = (mag.x as f32, mag.y as f32, mag.z as f32);
            bits |= 0b111 << 6;
        }
        if time_us.is_multiple_of(BARO_PERIOD_US) {
            let alt = home().alt_m - x.position.z;
            let air = isa(alt, 0.0);
            let baro = isa(alt + BARO_OFFSET_M, 0.0).pressure_pa + 10.0 * normal(&mut self.rng);
            let wind = Vector3::new(WIND_NE[0], WIND_NE[1], 0.0);
            let u = (r_t * (x.velocity - wind)).x;
            let dp = 0.5 * air.density_kg_m3 * u * u + normal(&mut self.rng);
            m.abs_pressure = (baro / 100.0) as f32;
            m.diff_pressure = (dp / 100.0) as f32;
            m.pressure_alt = (alt + BARO_OFFSET_M) as f32;
            m.temperature = (air.temperature_k - 273.15) as f32;
            bits |= 0b1111 << 9;
        }
        if let Some(every) = sc.nan_every
            && (time_us / IMU_PERIOD_US) % every == every - 1
        {
            // Rotate through the groups so each is hit.
            match (time_us / IMU_PERIOD_US / every) % 3 {
                0 => m.ygyro = f32::NAN,
                1 => {
                    m.zmag = f32::INFINITY;
                    bits |= 0b111 << 6;
                }
                _ => {
                    m.abs_pressure = f32::NAN;
                    m.temperature = f32::NAN;
                    bits |= 0b1111 << 9;
                }
            }
        }
        m.fields_updated = HilSensorUpdatedFlags::from_bits_retain(bits);
        m
    }

    fn hil_gps(&mut self, time_us: u64, sc: &Scenario) -> HIL_GPS_DATA {
        let dt = GPS_PERIOD_US as f64 * 1e-6;
        let decay = (-dt / GPS_WALK_TAU_S).exp();
        for (walk, sigma) in self.gps_walk.iter_mut().zip(GPS_WALK_M) {
            *walk = decay * *walk + sigma * (1.0 - decay * decay).sqrt() * normal(&mut self.rng);
        }
        let t = time_us as f64 * 1e-6;
        // The fix describes the antenna some milliseconds before it is sent.
        let x = truth(t - sc.gps_delay_s.unwrap_or(GPS_DELAY_S));
        let white = Vector3::from_fn(|i, _| GPS_WHITE_M[i] * normal(&mut self.rng));
        let mut p = x.position + self.gps_walk + white;
        if let Some((at, metres)) = sc.gps_jump
            && (t - at).abs() < 0.5 * dt
        {
            p.x += metres;
        }
        let v = x.velocity + noise3(&mut self.rng, GPS_VEL_NOISE_M_S);
        let g = self.frame.ned_to_geodetic(&p);
        let corrupt = sc.nan_every.is_some()
            && (time_us / GPS_PERIOD_US) % GPS_CORRUPT_EVERY == GPS_CORRUPT_EVERY - 1;
        let eph = (GPS_WHITE_M[0].hypot(GPS_WALK_M[0]) * 100.0) as u16;
        let epv = (GPS_WHITE_M[2].hypot(GPS_WALK_M[2]) * 100.0) as u16;
        HIL_GPS_DATA {
            time_usec: time_us,
            lat: if corrupt {
                i32::MAX
            } else {
                (g.lat_deg() * 1e7).round() as i32
            },
            lon: (g.lon_deg() * 1e7).round() as i32,
            alt: (g.alt_m * 1000.0).round() as i32,
            eph,
            epv,
            vel: (v.xy().norm() * 100.0).round() as u16,
            vn: (v.x * 100.0).round() as i16,
            ve: (v.y * 100.0).round() as i16,
            vd: (v.z * 100.0).round() as i16,
            cog: (v.y.atan2(v.x).to_degrees().rem_euclid(360.0) * 100.0).round() as u16,
            fix_type: 3,
            satellites_visible: 12,
            ..HIL_GPS_DATA::DEFAULT
        }
    }
}

// --- Running a flight and scoring it.

/// Errors at one instant.
#[derive(Debug, Clone, Copy)]
struct Errors {
    t: f64,
    attitude_rad: f64,
    yaw_rad: f64,
    horizontal_m: f64,
    vertical_m: f64,
    velocity_m_s: f64,
}

struct Flight {
    errors: Vec<Errors>,
    estimates: Vec<(f64, Estimate)>,
    last: Estimate,
}

fn errors(t: f64, est: &Estimate, frame: &LocalFrame) -> Option<Errors> {
    let g = est.global?;
    let x = truth(t);
    // In the truth's frame, whatever origin the filter chose.
    let p = frame.geodetic_to_ned(&Geodetic::from_degrees(g.lat_deg, g.lon_deg, g.alt_msl_m));
    let dyaw = est.attitude.euler_angles().2 - x.attitude.euler_angles().2;
    Some(Errors {
        t,
        attitude_rad: est.attitude.angle_to(&x.attitude),
        yaw_rad: (dyaw + PI).rem_euclid(TAU) - PI,
        horizontal_m: (p - x.position).xy().norm(),
        vertical_m: (p.z - x.position.z).abs(),
        velocity_m_s: (est.velocity_ned - x.velocity).norm(),
    })
}

/// Flies a scenario, scoring every 20 ms once the filter has an origin.
fn fly(sc: &Scenario) -> Flight {
    let mut sensors = Sensors::new(sc.seed);
    let mut est = Estimator::new(sc.config.unwrap_or_default());
    let frame = LocalFrame::new(home());
    let mut flight = Flight {
        errors: Vec::new(),
        estimates: Vec::new(),
        last: est.estimate(),
    };
    let end_us = (sc.duration_s * 1e6) as u64;
    let mut allocated = 0;
    for time_us in (0..=end_us).step_by(IMU_PERIOD_US as usize) {
        let m = sensors.hil_sensor(time_us, sc);
        let before = allocations();
        est.update_sensor(&m);
        allocated += allocations() - before;
        let t = time_us as f64 * 1e-6;
        if time_us.is_multiple_of(GPS_PERIOD_US) {
            let out = sc.gps_outage.is_some_and(|(a, b)| (a..b).contains(&t));
            let g = sensors.hil_gps(time_us, sc);
            if !out {
                let before = allocations();
                est.update_gps(&g);
                allocated += allocations() - before;
            }
        }
        if time_us.is_multiple_of(BARO_PERIOD_US) {
            let before = allocations();
            let e = est.estimate();
            allocated += allocations() - before;
            if let Some(err) = errors(t, &e, &frame) {
                flight.errors.push(err);
            }
            if time_us.is_multiple_of(GPS_PERIOD_US) {
                flight.estimates.push((t, e));
            }
        }
    }
    assert_eq!(allocated, 0, "the filter allocated");
    flight.last = est.estimate();
    flight
}

fn rms(errors: &[Errors], from_s: f64, to_s: f64, f: impl Fn(&Errors) -> f64) -> f64 {
    let v: Vec<f64> = errors
        .iter()
        .filter(|e| e.t >= from_s && e.t <= to_s)
        .map(|e| f(e).powi(2))
        .collect();
    assert!(!v.is_empty());
    (v.iter().sum::<f64>() / v.len() as f64).sqrt()
}

fn max(errors: &[Errors], from_s: f64, to_s: f64, f: impl Fn(&Errors) -> f64) -> f64 {
    errors
        .iter()
        .filter(|e| e.t >= from_s && e.t <= to_s)
        .map(f)
        .fold(0.0, f64::max)
}

/// The state at the latest sample at or before `t`.
fn at(flight: &Flight, t: f64) -> &Estimate {
    &flight
        .estimates
        .iter()
        .rev()
        .find(|(s, _)| *s <= t + 1e-9)
        .expect("a sample")
        .1
}

const FLIGHT_S: f64 = 130.0;

#[test]
fn tracks_a_square_flight_with_climb_swing_and_vibration() {
    let sc = Scenario {
        seed: 1,
        duration_s: FLIGHT_S,
        ..Scenario::default()
    };
    let f = fly(&sc);
    let e = &f.errors;
    let deg = f64::to_degrees;
    let att = deg(rms(e, 10.0, FLIGHT_S, |e| e.attitude_rad));
    let yaw = deg(rms(e, 10.0, FLIGHT_S, |e| e.yaw_rad));
    let horiz = rms(e, 10.0, FLIGHT_S, |e| e.horizontal_m);
    let vert = rms(e, 10.0, FLIGHT_S, |e| e.vertical_m);
    let vel = rms(e, 10.0, FLIGHT_S, |e| e.velocity_m_s);
    let last = &f.last;
    println!(
        "after 10 s: attitude {att:.3}° RMS (yaw {yaw:.3}°), horizontal {horiz:.2} m, \
         altitude {vert:.2} m, velocity {vel:.3} m/s RMS; max attitude {:.3}°",
        deg(max(e, 10.0, FLIGHT_S, |e| e.attitude_rad))
    );
    println!(
        "final: gyro bias {:.5?} rad/s (truth {GYRO_BIAS:?}), accel bias {:.4?} m/s² \
         (truth {ACCEL_BIAS:?}), baro offset {:.2} m (truth {BARO_OFFSET_M}), wind {:.2?} m/s \
         (truth {WIND_NE:?})",
        last.gyro_bias.as_slice(),
        last.accel_bias.as_slice(),
        last.baro_bias_m,
        last.wind_ned.map(|w| [w.x, w.y]),
    );
    println!("fusion: {:?}\ncounters: {:?}", last.fusion, last.counters);
    assert!(att < 1.0, "attitude {att}°");
    assert!(horiz < 2.0, "horizontal {horiz} m");
    assert!(vert < 1.0, "altitude {vert} m");
    assert!(vel < 0.3, "velocity {vel} m/s");
    for i in 0..3 {
        let (g, a) = (last.gyro_bias[i], last.accel_bias[i]);
        assert!(
            (g - GYRO_BIAS[i]).abs() < 0.3 * GYRO_BIAS[i].abs(),
            "gyro bias {i}: {g}"
        );
        assert!(
            (a - ACCEL_BIAS[i]).abs() < 0.3 * ACCEL_BIAS[i].abs(),
            "accel bias {i}: {a}"
        );
    }
    let w = last.wind_ned.expect("wind observable");
    assert!((w.xy() - Vector2::from(WIND_NE)).norm() < 0.5, "wind {w}");
    assert!((last.baro_bias_m - BARO_OFFSET_M).abs() < 1.5);
    assert!(last.health.healthy, "{:?}", last.health);
    assert_eq!(
        last.counters.filter_resets + last.counters.numerical_faults,
        0
    );
}

#[test]
fn health_comes_up_in_order() {
    let f = fly(&Scenario {
        seed: 2,
        duration_s: 12.0,
        ..Scenario::default()
    });
    // Alignment takes the first second; the origin waits for five seconds of
    // good fixes.
    let early = at(&f, 0.5);
    assert!(!early.aligned && !early.health.attitude_ok);
    let aligned = at(&f, 2.0);
    assert!(aligned.aligned && aligned.health.attitude_ok && aligned.health.baro_ok);
    assert!(!aligned.health.position_ok && !aligned.health.healthy);
    assert!(aligned.origin.is_none());
    let ready = at(&f, 8.0);
    assert!(
        ready.origin.is_some() && ready.health.healthy,
        "{:?}",
        ready.health
    );
    let first = f
        .estimates
        .iter()
        .find(|(_, e)| e.health.healthy)
        .map(|(t, _)| *t)
        .unwrap();
    println!("healthy for arming from {first:.1} s");
}

#[test]
fn yaw_converges_from_a_30_degree_wrong_alignment() {
    // Aligned next to steel that turns the field 30°; clean from 10 s on.
    let clean_s = 10.0;
    let f = fly(&Scenario {
        seed: 3,
        duration_s: 40.0,
        mag_disturbance: Some((30_f64.to_radians(), clean_s)),
        ..Scenario::default()
    });
    let e = &f.errors;
    let start = e.first().unwrap();
    let initial = start.yaw_rad.abs().to_degrees();
    let converged = e
        .iter()
        .find(|e| e.t > clean_s && e.yaw_rad.abs() < 2_f64.to_radians())
        .map(|e| e.t)
        .expect("yaw converges");
    let after = max(e, converged + 2.0, 40.0, |e| e.yaw_rad.abs()).to_degrees();
    println!(
        "yaw error {initial:.1}° at {:.1} s, within 2° at {converged:.2} s \
         ({:.2} s after the field is clean), then at most {after:.2}°; {} yaw reset(s)",
        start.t,
        converged - clean_s,
        f.last.counters.yaw_resets
    );
    assert!(initial > 25.0);
    assert!(converged - clean_s < 10.0);
    assert!(after < 1.5);
    assert!(f.last.health.healthy);
}

#[test]
fn a_50_m_gps_jump_is_rejected_and_counted() {
    let jump_s = 60.0;
    let f = fly(&Scenario {
        seed: 4,
        duration_s: 70.0,
        gps_jump: Some((jump_s, 50.0)),
        ..Scenario::default()
    });
    let before = at(&f, jump_s - 0.1).fusion.gps_position;
    let after = at(&f, jump_s).fusion.gps_position;
    let worst = max(&f.errors, jump_s - 1.0, jump_s + 5.0, |e| e.horizontal_m);
    println!(
        "jump: test ratio {:.1}, rejected {} → {}, worst horizontal error around it {worst:.2} m",
        after.test_ratio, before.rejected, after.rejected
    );
    assert_eq!(after.rejected, before.rejected + 1);
    assert!(after.test_ratio > 1.0);
    assert!(worst < 3.0);
    let next = at(&f, jump_s + 0.1).fusion.gps_position;
    assert!(next.test_ratio <= 1.0 && next.accepted == after.accepted + 1);
    assert!(f.last.health.healthy);
}

#[test]
fn a_10_s_gps_loss_degrades_gracefully_and_recovers() {
    let (lost, back) = (50.0, 60.0);
    let f = fly(&Scenario {
        seed: 5,
        duration_s: 75.0,
        gps_outage: Some((lost, back)),
        ..Scenario::default()
    });
    let e = &f.errors;
    let before = rms(e, 20.0, lost, |e| e.horizontal_m);
    let worst = max(e, lost, back, |e| e.horizontal_m);
    let worst_vel = max(e, lost, back, |e| e.velocity_m_s);
    let att = max(e, lost, back + 5.0, |e| e.attitude_rad).to_degrees();
    let recovered = max(e, back + 1.0, 75.0, |e| e.horizontal_m);
    let during = at(&f, back - 0.2);
    let after = at(&f, back + 1.0);
    println!(
        "GPS loss: horizontal {before:.2} m RMS before, worst {worst:.2} m and \
         {worst_vel:.2} m/s during, worst attitude {att:.2}°, worst {recovered:.2} m after; \
         position_ok during {}, healthy 1 s after {}, gps resets {}",
        during.health.position_ok, after.health.healthy, f.last.counters.gps_resets
    );
    assert!(worst > before, "the error grows without GPS");
    assert!(att < 2.0);
    assert!(!during.health.position_ok && !during.health.healthy);
    assert!(after.health.healthy, "{:?}", after.health);
    assert!(recovered < 3.0);
}

#[test]
fn nan_inputs_are_rejected_and_cost_nothing() {
    let clean = Scenario {
        seed: 6,
        duration_s: 40.0,
        ..Scenario::default()
    };
    let every = 97;
    let f = fly(&Scenario {
        nan_every: Some(every),
        ..clean
    });
    let g = fly(&clean);
    let c = f.last.counters;
    // One group in each corrupt message, two (pressure and temperature) in
    // every third.
    let corrupt = (40.0 / (IMU_PERIOD_US as f64 * 1e-6)) as u64 / every;
    let gps_corrupt = (40.0 / (GPS_PERIOD_US as f64 * 1e-6)) as u64 / GPS_CORRUPT_EVERY;
    let att = |f: &Flight| rms(&f.errors, 10.0, 40.0, |e| e.attitude_rad).to_degrees();
    let horiz = |f: &Flight| rms(&f.errors, 10.0, 40.0, |e| e.horizontal_m);
    println!(
        "NaN: {} groups rejected from {corrupt} corrupt HIL_SENSOR messages, {} of {gps_corrupt} \
         corrupt HIL_GPS; attitude {:.3}° RMS (clean {:.3}°), horizontal {:.2} m (clean {:.2} m)",
        c.rejected_sensor_groups,
        c.rejected_gps_messages,
        att(&f),
        att(&g),
        horiz(&f),
        horiz(&g),
    );
    assert!(c.rejected_sensor_groups >= corrupt + corrupt / 3);
    assert_eq!(c.rejected_gps_messages, gps_corrupt);
    assert_eq!(c.filter_resets + c.numerical_faults, 0);
    assert!((att(&f) - att(&g)).abs() < 0.1 && att(&f) < 1.0);
    assert!((horiz(&f) - horiz(&g)).abs() < 0.2 && horiz(&f) < 2.0);
    assert!(f.last.health.healthy);
}

#[test]
fn the_gps_delay_is_compensated() {
    // A slow receiver: 200 ms. Told of it, the filter compares each fix with
    // its own past; not told, it lags by the distance flown meanwhile.
    let delay = 0.2;
    let sc = Scenario {
        seed: 8,
        duration_s: 80.0,
        gps_delay_s: Some(delay),
        ..Scenario::default()
    };
    let score = |gps_delay_s| {
        let f = fly(&Scenario {
            config: Some(EstimatorConfig {
                gps_delay_s,
                ..EstimatorConfig::default()
            }),
            ..sc
        });
        (
            rms(&f.errors, 20.0, 80.0, |e| e.horizontal_m),
            rms(&f.errors, 20.0, 80.0, |e| e.velocity_m_s),
        )
    };
    let (told, ignored) = (score(delay), score(0.0));
    println!(
        "200 ms GPS delay: horizontal {:.2} m and velocity {:.3} m/s RMS compensated, \
         {:.2} m and {:.3} m/s not",
        told.0, told.1, ignored.0, ignored.1
    );
    assert!(told.0 < 1.0 && told.1 < 0.1);
    assert!(ignored.0 > told.0 + 0.3);
}

#[test]
fn the_same_messages_give_the_same_estimate() {
    let sc = Scenario {
        seed: 7,
        duration_s: 10.0,
        ..Scenario::default()
    };
    assert_eq!(fly(&sc).last, fly(&sc).last);
}

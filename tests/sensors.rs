//! The sensors at their mounts on the hull (issue 16, item 3; DESIGN §6)
//! against closed forms, through the simulator's own sensor suite (the
//! cloudship's mounts, `Simulator::new`'s WMM field), and the noise
//! processes against the densities they are specified with.
//!
//! The anchors:
//! - Rigid-body kinematics: a point r of a body whose reference point moves
//!   along p(t) while the body turns about a fixed axis k by ψ(t),
//!   R(t) = exp(ψ [k]×) R₀, accelerates at p̈ + (ψ̈ K + ψ̇² K²) R r with
//!   K = [k]× — in body axes ω̇ × r + ω × (ω × r) + a; an accelerometer
//!   there reads Rᵀ(ẍ − g), a gyro ω = ψ̇ Rᵀk. Written here from the
//!   trajectory, not from the simulator's formulas.
//! - One elastic mode η = η₀ cos Ωt: the mount moves by X η and turns by
//!   Θ η, so it accelerates at −Ω² X η and the accelerometer, turned with
//!   it, reads exp(Θη)ᵀ(−Ω² X η − g).
//! - WGS-84 (NIMA TR8350.2, 3rd ed., Table 3.1 and eq. 4-14) for the GPS
//!   antenna's latitude, longitude and height, inverted here by Bowring's
//!   iteration (independent of the simulator's closed-form inverse).
//! - The U.S. Standard Atmosphere 1976 (NOAA/NASA/USAF), Table I, at 1000 m
//!   geometric altitude: 8.9876 × 10⁴ Pa, 281.651 K, 1.1117 kg/m³.
//! - The magnetic field: the WMM2025 test values published by NOAA NCEI and
//!   the British Geological Survey with the model (WMM2025 Technical Report,
//!   Table of test values): at 80° N, 0° E, height 0, 2025.0,
//!   X = 6521.6, Y = 145.9, Z = 54791.5 nT. (NOAA's online calculator
//!   evaluates the same model; it could not be queried from here, so the
//!   values are the report's.)
//! - Pitot: q = ½ρu|u| of the air-relative velocity along the probe
//!   (Bernoulli).
//! - Noise: white noise of density N sampled every τ₀ has standard deviation
//!   N/√τ₀; the Allan variance of white noise is N²/τ and that of a
//!   first-order Gauss–Markov process of variance σ² and correlation time T
//!   is (σ²T²/τ²)(4e^{−τ/T} − e^{−2τ/T} + 2τ/T − 3) (IEEE Std 952-1997,
//!   Annex C; for τ ≪ T a rate random walk K²τ/3 with σ² = K²T/2); a random
//!   walk of intensity K has K²τ/3.

mod common;

use std::sync::OnceLock;

use dirigible::config::{Scenario, Source};
use dirigible::environment::geodesy::{WGS84_A, WGS84_E2};
use dirigible::failures::Failures;
use dirigible::model::airframe::MountPoint;
use dirigible::model::airframe::SensorMounts;
use dirigible::model::cache::{self, CachePolicy};
use dirigible::model::reduced::ReducedModel;
use dirigible::physics::kinematics::{Accelerations, PointKinematics};
use dirigible::random::seeded;
use dirigible::sensors::SensorFrame;
use dirigible::sensors::gps::GpsSample;
use dirigible::sensors::imu::Imu;
use dirigible::simulator::Simulator;
use nalgebra::{DVector, Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};

type V3 = Vector3<f64>;

/// The cloudship (sensors in the gondola, GPS on its roof, pitot at its nose).
fn cloudship() -> &'static ReducedModel {
    static CELL: OnceLock<ReducedModel> = OnceLock::new();
    CELL.get_or_init(|| {
        let loaded = dirigible::config::load_model("cloudship").expect("shipped");
        cache::load_or_build(&loaded, &CachePolicy::user_default(), &|_| {})
            .expect("builds")
            .0
    })
}

/// The cloudship with every sensor noise, bias and latency set to zero.
fn quiet_cloudship() -> ReducedModel {
    let mut r = cloudship().clone();
    let spec = &mut r.airframe.sensors.as_mut().expect("sensors").spec;
    let imu = &mut spec.imu;
    (imu.gyro_noise_density, imu.accel_noise_density) = (0.0, 0.0);
    (imu.gyro_bias_random_walk, imu.accel_bias_random_walk) = (0.0, 0.0);
    (imu.gyro_turn_on_bias, imu.accel_turn_on_bias) = (0.0, 0.0);
    (spec.mag.noise_density, spec.mag.bias_random_walk) = (0.0, 0.0);
    (spec.baro.noise_pa, spec.baro.drift_pa_per_sqrt_s) = (0.0, 0.0);
    let gps = &mut spec.gps;
    (gps.horizontal_error_m, gps.vertical_error_m) = (0.0, 0.0);
    (gps.white_noise_m, gps.velocity_noise_mps, gps.delay_s) = (0.0, 0.0, 0.0);
    if let Some(a) = spec.airspeed.as_mut() {
        a.noise_pa = 0.0;
    }
    r
}

/// The WMM2025 test point (80° N, 0° E, 0 m) on 1 January 2025 and its
/// published field, NED, gauss (1 G = 10⁵ nT).
const WMM_HOME: (f64, f64, f64) = (80.0, 0.0, 0.0);
const WMM_YEAR: f64 = 2025.0;
const WMM_FIELD_NT: [f64; 3] = [6521.6, 145.9, 54791.5];

/// A simulator of `reduced` at the WMM test point, in calm viscous air.
fn simulator(reduced: ReducedModel) -> Simulator {
    let text = "model = \"x\"\nduration_s = 1.0\n[environment]\nground = false\n";
    let scenario = Scenario::parse(Source::new("sensors.toml", text)).expect("scenario");
    Simulator::new(reduced, scenario, WMM_HOME, WMM_YEAR, Failures::default()).expect("simulator")
}

/// NED position → (latitude, longitude, height) in WGS-84 through ECEF
/// (TR8350.2 eq. 4-14 and the home's NED axes), inverted by Bowring's
/// iteration on the latitude.
fn wgs84(home: (f64, f64, f64), ned: &V3) -> (f64, f64, f64) {
    let (lat0, lon0, h0) = (home.0.to_radians(), home.1.to_radians(), home.2);
    let ecef = |lat: f64, lon: f64, h: f64| {
        let n = WGS84_A / (1.0 - WGS84_E2 * lat.sin().powi(2)).sqrt();
        V3::new(
            (n + h) * lat.cos() * lon.cos(),
            (n + h) * lat.cos() * lon.sin(),
            (n * (1.0 - WGS84_E2) + h) * lat.sin(),
        )
    };
    let (sl, cl, so, co) = (lat0.sin(), lat0.cos(), lon0.sin(), lon0.cos());
    let north = V3::new(-sl * co, -sl * so, cl);
    let east = V3::new(-so, co, 0.0);
    let down = V3::new(-cl * co, -cl * so, -sl);
    let x = ecef(lat0, lon0, h0) + north * ned.x + east * ned.y + down * ned.z;
    let p = x.x.hypot(x.y);
    let mut lat = x.z.atan2(p * (1.0 - WGS84_E2));
    let mut h = 0.0;
    for _ in 0..20 {
        let n = WGS84_A / (1.0 - WGS84_E2 * lat.sin().powi(2)).sqrt();
        h = if lat.cos().abs() > 0.5 {
            p / lat.cos() - n
        } else {
            x.z / lat.sin() - n * (1.0 - WGS84_E2)
        };
        lat = x.z.atan2(p * (1.0 - WGS84_E2 * n / (n + h)));
    }
    (lat.to_degrees(), x.y.atan2(x.x).to_degrees(), h)
}

/// A prescribed rigid motion: the CG along p(t) = p₀ + v₀t + ½at², the
/// body turning about the fixed NED axis `axis` by ψ(t) = ψ₀ + ψ̇₀t + ½ψ̈t²
/// from the attitude `start`.
struct Motion {
    p0: V3,
    v0: V3,
    a: V3,
    axis: Unit<V3>,
    psi: [f64; 3],
    start: Rotation3<f64>,
}

impl Motion {
    fn angle(&self, t: f64) -> (f64, f64, f64) {
        let [psi0, rate, acc] = self.psi;
        (psi0 + rate * t + 0.5 * acc * t * t, rate + acc * t, acc)
    }

    fn attitude(&self, t: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&self.axis, self.angle(t).0) * self.start
    }

    fn cg(&self, t: f64) -> (V3, V3) {
        (
            self.p0 + self.v0 * t + 0.5 * self.a * t * t,
            self.v0 + self.a * t,
        )
    }

    /// NED position, velocity and acceleration of the body point `r`.
    fn point(&self, r: &V3, t: f64) -> (V3, V3, V3) {
        let (_, rate, acc) = self.angle(t);
        let k: Matrix3<f64> = self.axis.cross_matrix();
        let arm = self.attitude(t) * r;
        let (p, v) = self.cg(t);
        (
            p + arm,
            v + rate * (k * arm),
            self.a + (acc * k + rate * rate * k * k) * arm,
        )
    }

    /// Body rates and their rate, ω = ψ̇ Rᵀk (constant direction in the body).
    fn rates(&self, t: f64) -> (V3, V3) {
        let (_, rate, acc) = self.angle(t);
        let k_body = self.attitude(t).inverse() * self.axis.into_inner();
        (k_body * rate, k_body * acc)
    }

    /// Puts the simulator's state at the motion's instant `t` and returns
    /// the accelerations (v̇ = d/dt(Rᵀṗ) = Rᵀp̈ − ω × v in body axes).
    fn apply(&self, sim: &mut Simulator, t: f64) -> Accelerations {
        let r = self.attitude(t);
        let (p, v) = self.cg(t);
        let (w, w_dot) = self.rates(t);
        let s = &mut sim.flight.state;
        s.attitude = UnitQuaternion::from_rotation_matrix(&r);
        s.position = p;
        s.velocity = r.inverse() * v;
        s.rates = w;
        Accelerations {
            linear: r.inverse() * self.a - w.cross(&s.velocity),
            angular: w_dot,
            eta: DVector::zeros(sim.flight.model.nd()),
        }
    }
}

/// A noise-free cloudship simulator at the WMM test point, and its mounts.
fn quiet_simulator() -> (Simulator, SensorMounts) {
    let sim = simulator(quiet_cloudship());
    let mounts = sim.flight.model.reduced.airframe.sensors.clone();
    (sim, mounts.expect("sensors"))
}

/// Distance (m) between a fix and the WGS-84 position of the NED point `x`.
fn fix_error(fix: &GpsSample, x: &V3) -> f64 {
    let (lat, lon, h) = wgs84(WMM_HOME, x);
    let metres_per_degree = WGS84_A.to_radians();
    ((fix.lat_deg - lat) * metres_per_degree)
        .hypot((fix.lon_deg - lon) * metres_per_degree * lat.to_radians().cos())
        .hypot(fix.alt_m - h)
}

fn sample(sim: &mut Simulator, acc: &Accelerations, time_us: u64) -> SensorFrame {
    let f = &sim.flight;
    sim.sensors
        .sample(&f.model, &f.state, acc, &f.env, &sim.failures, time_us)
}

/// US Standard Atmosphere 1976, Table I, 1000 m geometric altitude.
const US76_1000M: (f64, f64, f64) = (89_876.0, 281.651, 1.1117);

/// Rigid hull in a prescribed rotation (about a fixed vertical axis, from a
/// 12° roll, with angular acceleration) and translation (with acceleration,
/// in a steady wind): every sensor at its mount against the closed forms.
/// The CG is placed so that the barometer's mount is at exactly 1000 m.
/// Tolerances: 1e-9 (m/s², rad/s) for the IMU, as DESIGN asks; 1 mm for the
/// antenna's position and 1e-9 m/s for its velocity; the printed precision
/// of the US76 table (0.5 Pa, 0.0005 K) and of the WMM test values (0.1 nT,
/// the model evaluated in single precision: 0.2 nT); for the pitot, the
/// table's density to its printed digits (5e-5). Run time: under a second once the cloudship is built
/// (shared with the rest of the suite through the model cache).
#[test]
fn sensors_on_a_rigid_hull_in_prescribed_motion_read_the_closed_forms() {
    let (mut sim, mounts) = quiet_simulator();
    let t = 0.7;
    let mut motion = Motion {
        p0: V3::new(30.0, -20.0, 0.0),
        v0: V3::new(3.0, 1.0, -0.5),
        a: V3::new(0.4, -0.3, 0.2),
        axis: Unit::new_normalize(V3::z()),
        psi: [0.5, 0.3, 0.8],
        start: Rotation3::from_euler_angles(12f64.to_radians(), 0.0, 0.0),
    };
    // Barometer at 1000 m (home at 0 m).
    let baro_z = motion.point(&mounts.baro.position, t).0.z;
    motion.p0.z += -1000.0 - baro_z;
    let acc = motion.apply(&mut sim, t);
    let wind = V3::new(2.0, -1.5, 0.3);
    sim.flight.state.wind = wind;
    let frame = sample(&mut sim, &acc, 0);
    let r = motion.attitude(t);
    let g = V3::new(0.0, 0.0, sim.flight.env.g);

    let (_, _, a_imu) = motion.point(&mounts.imu.position, t);
    let specific = r.inverse() * (a_imu - g);
    let (w, _) = motion.rates(t);
    let accel_error = (frame.imu.accel - specific).norm();
    let gyro_error = (frame.imu.gyro - w).norm();
    println!(
        "IMU: accel {:.6} vs {specific:.6} (error {accel_error:.1e}), gyro error {gyro_error:.1e}",
        frame.imu.accel
    );
    assert!(accel_error < 1e-9 && gyro_error < 1e-9);

    let field_ned = V3::from(WMM_FIELD_NT) * 1e-5;
    let mag = frame.mag.expect("a magnetometer sample");
    let mag_error = (mag - r.inverse() * field_ned).norm();
    println!("mag: {mag:.6} G, error {:.2} nT", mag_error * 1e5);
    assert!(mag_error < 0.2e-5);

    let baro = frame.baro.expect("a barometer sample");
    println!(
        "baro at 1000 m: {:.2} Pa, {:.3} K (US76 {} Pa, {} K), pressure altitude {:.4} m",
        baro.pressure_pa, baro.temperature_k, US76_1000M.0, US76_1000M.1, baro.pressure_altitude_m
    );
    assert!((baro.pressure_pa - US76_1000M.0).abs() <= 0.5);
    assert!((baro.temperature_k - US76_1000M.1).abs() <= 5e-4);
    // Pressure altitude is a geopotential altitude (ICAO; US76 Table I
    // lists H = 999.843 m at Z = 1000 m): H = r₀Z/(r₀ + Z), r₀ = 6 356 766 m.
    let geopotential = 6_356_766.0 * 1000.0 / (6_356_766.0 + 1000.0);
    assert!((baro.pressure_altitude_m - geopotential).abs() < 1e-6);

    // The pitot sits at the barometer's height (a rotation about the
    // vertical keeps points differing along the body's x at one height).
    let (probe, axis) = mounts.airspeed.clone().expect("a pitot");
    let (_, v_probe, _) = motion.point(&probe.position, t);
    let u = (r.inverse() * (v_probe - wind)).dot(&axis);
    let q = 0.5 * US76_1000M.2 * u * u.abs();
    let pitot = frame.airspeed_pa.expect("a pitot sample");
    println!("pitot: {pitot:.6} Pa against ½ρu|u| = {q:.6} Pa (u = {u:.4} m/s)");
    assert!(
        (pitot / q - 1.0).abs() < 5e-5,
        "density to the table's digits"
    );

    let fix = frame.gps.expect("a GPS fix");
    let (x, v, _) = motion.point(&mounts.gps.position, t);
    let position_error = fix_error(&fix, &x);
    let velocity_error = (fix.velocity_ned - v).norm();
    println!(
        "GPS: {:.9}° {:.9}° {:.4} m, position error {position_error:.1e} m, velocity error {velocity_error:.1e} m/s",
        fix.lat_deg, fix.lon_deg, fix.alt_m
    );
    assert!(position_error < 1e-3 && velocity_error < 1e-9);
}

/// The WMM field the simulator computes at the test point agrees with the
/// published values (the report allows 0.1 nT for single precision; the
/// table is printed to 0.1 nT), and is what its magnetometer is given.
#[test]
fn the_simulators_magnetic_field_is_the_published_wmm2025_value() {
    let date = dirigible::environment::magnetic::date_from_decimal_year(WMM_YEAR).expect("date");
    let home =
        dirigible::environment::geodesy::Geodetic::from_degrees(WMM_HOME.0, WMM_HOME.1, WMM_HOME.2);
    let field =
        dirigible::environment::magnetic::earth_field(&home, date).expect("in the model's range");
    let nt = field.ned_t * 1e9;
    println!("WMM at 80° N 0° E, 2025.0: {nt:.2} nT (published {WMM_FIELD_NT:?})");
    for (got, want) in nt.iter().zip(WMM_FIELD_NT) {
        assert!((got - want).abs() < 0.2, "{got} nT vs {want} nT");
    }
}

/// One elastic mode, η = η₀ cos Ωt, the rigid hull at rest and level with
/// gravity on (the accelerometer feels 1 g, so the mount's small rotation
/// shows at first order): IMU, gyro, magnetometer and GPS antenna against
/// the closed forms of the mode's rows at their mounts. The cloudship's
/// first elastic mode, η₀ = 0.05 (mount displacements of millimetres).
/// Tolerance 1e-9: the kinematics is exact.
#[test]
fn sensors_on_a_hull_vibrating_in_one_mode_read_its_closed_form() {
    let (mut sim, mounts) = quiet_simulator();
    let nd = sim.flight.model.nd();
    let omega = sim.flight.model.reduced.stiffness[6].sqrt();
    let (eta0, t) = (0.05, 0.013);
    let mut eta = DVector::zeros(nd);
    let mut eta_dot = DVector::zeros(nd);
    eta[0] = eta0 * (omega * t).cos();
    eta_dot[0] = -eta0 * omega * (omega * t).sin();
    let s = &mut sim.flight.state;
    s.position = V3::new(0.0, 0.0, -50.0);
    (s.eta, s.eta_dot) = (eta.clone(), eta_dot.clone());
    let acc = Accelerations {
        linear: V3::zeros(),
        angular: V3::zeros(),
        eta: -&eta * omega * omega,
    };
    let frame = sample(&mut sim, &acc, 0);
    let g = V3::new(0.0, 0.0, sim.flight.env.g);
    let column = |m: &MountPoint| {
        (
            V3::new(
                m.translation[(0, 6)],
                m.translation[(1, 6)],
                m.translation[(2, 6)],
            ),
            V3::new(m.rotation[(0, 6)], m.rotation[(1, 6)], m.rotation[(2, 6)]),
        )
    };
    let turn = |theta: V3| Rotation3::from_scaled_axis(theta);
    let (x_imu, th_imu) = column(&mounts.imu);
    let specific = turn(th_imu * eta[0]).inverse() * (-x_imu * omega * omega * eta[0] - g);
    let gyro = th_imu * eta_dot[0];
    let (accel_error, gyro_error) = (
        (frame.imu.accel - specific).norm(),
        (frame.imu.gyro - gyro).norm(),
    );
    println!(
        "mode 1 ({:.3} Hz) at the IMU: Ω²Xη = {:.4e} m/s², rotation {:.2e} rad; accel error {accel_error:.1e}, gyro error {gyro_error:.1e}",
        omega / std::f64::consts::TAU,
        (x_imu * omega * omega * eta[0]).norm(),
        (th_imu * eta[0]).norm()
    );
    assert!(accel_error < 1e-9 && gyro_error < 1e-9);
    // The rotation is what the reading must turn by: dropping it would be
    // an error of g·|Θη| ≫ 1e-9.
    assert!(sim.flight.env.g * (th_imu * eta[0]).norm() > 1e-6);

    let (_, th_mag) = column(&mounts.mag);
    let field_ned = V3::from(WMM_FIELD_NT) * 1e-5;
    let mag_error = (frame.mag.expect("mag") - turn(th_mag * eta[0]).inverse() * field_ned).norm();
    println!("magnetometer error {:.3} nT", mag_error * 1e5);
    assert!(mag_error < 0.2e-5);

    let (x_gps, _) = column(&mounts.gps);
    let antenna = sim.flight.state.position + mounts.gps.position + x_gps * eta[0];
    let fix = frame.gps.expect("fix");
    let error = fix_error(&fix, &antenna);
    let velocity_error = (fix.velocity_ned - x_gps * eta_dot[0]).norm();
    println!(
        "GPS antenna error {error:.1e} m (moved {:.2e} m by the mode), velocity error {velocity_error:.1e}",
        (x_gps * eta[0]).norm()
    );
    assert!(error < 1e-3 && velocity_error < 1e-9);
}

/// Free vibration in one mode, flown by the simulator's step: the same
/// hull without lifting gas (whose inertia couples the rigid and elastic
/// coordinates; the structure's modes are M-orthogonal to the rigid ones),
/// undamped, in vacuum without gravity, so that η(t) = η₀ cos Ωt exactly,
/// and the IMU at its mount reads exp(Θη)ᵀ(−Ω² X η) with η from the closed
/// form, not from the state. Over 0.2 s at steps of 0.5 ms and 0.25 ms:
/// the error is the step's (fourth order: 16 times smaller at half the
/// step); DESIGN asks 1e-6 of the reading's amplitude. (This test found the
/// accelerometer subtracting 1 g in a world without gravity: 17 % of the
/// reading here.)
#[test]
fn imu_reads_a_free_vibration_flown_by_the_step() {
    let mut reduced = quiet_cloudship();
    reduced.gas_mass.fill(0.0);
    reduced.gas_density = 0.0;
    reduced.damping.fill(0.0);
    let omega = reduced.stiffness[6].sqrt();
    let eta0 = 0.05;
    let mut errors = Vec::new();
    for dt in [0.0005, 0.00025] {
        let scenario = format!(
            "model = \"x\"\nduration_s = 0.2\ndt_s = {dt}\noutput_rate_hz = 0.0\n[initial]\nmodal = [{eta0}]\n\
             [environment]\nair = \"none\"\ngravity = false\nground = false\n"
        );
        let mut flight = common::flight(&reduced, &scenario);
        let home = dirigible::environment::geodesy::Geodetic::from_degrees(
            WMM_HOME.0, WMM_HOME.1, WMM_HOME.2,
        );
        let mut sensors =
            dirigible::sensors::Sensors::new(&flight.model, home, V3::zeros(), 1).expect("sensors");
        let mounts = reduced.airframe.sensors.as_ref();
        let mount = mounts.expect("sensors").imu.clone();
        let x = V3::new(
            mount.translation[(0, 6)],
            mount.translation[(1, 6)],
            mount.translation[(2, 6)],
        );
        let theta = V3::new(
            mount.rotation[(0, 6)],
            mount.rotation[(1, 6)],
            mount.rotation[(2, 6)],
        );
        let amplitude = omega * omega * eta0 * x.norm();
        let mut worst = 0.0f64;
        let mut step = 0u64;
        let failures = Failures::default();
        flight
            .run(|f| {
                let mut state = f.state.clone();
                let acc =
                    dirigible::physics::kinematics::accelerations(&f.model, &mut state, &f.env);
                let frame = sensors.sample(&f.model, &state, &acc, &f.env, &failures, step * 250);
                step += 1;
                let eta = eta0 * (omega * f.state.time).cos();
                let expected =
                    Rotation3::from_scaled_axis(theta * eta).inverse() * (-x * omega * omega * eta);
                worst = worst.max((frame.imu.accel - expected).norm() / amplitude);
            })
            .expect("flies");
        println!(
            "dt {dt}: largest IMU error over 0.2 s {worst:.2e} of the amplitude {amplitude:.3e} m/s²"
        );
        errors.push(worst);
    }
    assert!(errors[1] < 1e-6, "{errors:?}");
    assert!(errors[1] < errors[0] / 8.0, "not fourth order: {errors:?}");
}

/// Allan variance of a sampled series at cluster time m·τ₀ (non-overlapping).
fn allan(x: &[f64], m: usize) -> f64 {
    let means: Vec<f64> = x
        .chunks_exact(m)
        .map(|c| c.iter().sum::<f64>() / m as f64)
        .collect();
    let d: f64 = means.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum();
    0.5 * d / (means.len() - 1) as f64
}

/// Standard deviations of a statistical estimate that a test allows: with
/// some thirty estimates in the noise tests, a correct noise model fails one
/// of them with a probability of about 2e-5 at five (0.2 % at four).
const SIGMAS: f64 = 5.0;

/// Asserts the Allan variance of `series` (pooled over its axes) at m
/// samples against `expected`, to five standard deviations of the
/// estimate: about √(3/M) relative for M clusters (Lesage & Audoin, IEEE
/// Trans. Instrum. Meas. 22, 157–161, 1973: adjacent differences share a
/// cluster, so they are not independent), over √(axes).
fn check_allan(name: &str, series: &[Vec<f64>], tau0: f64, m: usize, expected: f64) {
    let measured: f64 = series.iter().map(|x| allan(x, m)).sum::<f64>() / series.len() as f64;
    let clusters = (series[0].len() / m) as f64;
    let tolerance = SIGMAS * (3.0 / (clusters - 2.0)).sqrt() / (series.len() as f64).sqrt();
    println!(
        "{name} Allan deviation at τ = {:.3} s: {:.4e} (model {:.4e}, {:+.2} %, tolerance {:.1} %)",
        m as f64 * tau0,
        measured.sqrt(),
        expected.sqrt(),
        100.0 * (measured / expected - 1.0),
        100.0 * tolerance
    );
    assert!(
        (measured / expected - 1.0).abs() < tolerance,
        "{name} at {m} samples"
    );
}

/// The cloudship's sensor specification (PX4's Gazebo noise defaults).
fn sensor_spec() -> dirigible::config::SensorsSpec {
    let mounts = cloudship().airframe.sensors.as_ref();
    mounts.expect("sensors").spec.clone()
}

/// A mount at rest at the origin, level.
fn at_rest() -> PointKinematics {
    PointKinematics {
        position_ned: V3::zeros(),
        velocity_ned: V3::zeros(),
        acceleration_ned: V3::zeros(),
        attitude: UnitQuaternion::identity(),
        rates: V3::zeros(),
    }
}

/// Allan variance of the means of m samples of a first-order Gauss–Markov
/// sequence (stationary variance σ², φ = e^{−τ₀/T} from one sample to the
/// next), from its autocovariance σ²φ^|k|: ½E[(ȳ₂ − ȳ₁)²] =
/// (σ²/m²)(Σ_{i,j<m} φ^|i−j| − Σ_{i<m≤j<2m} φ^{j−i}). For m τ₀ ≫ τ₀ it is
/// IEEE 952's (σ²T²/τ²)(4e^{−τ/T} − e^{−2τ/T} + 2τ/T − 3) for the
/// continuous process; for short clusters the sampled sequence differs from
/// the averaged one, and this is the sequence the sensors produce.
fn gauss_markov_allan(sigma2: f64, phi: f64, m: usize) -> f64 {
    let within: f64 = m as f64
        + 2.0
            * (1..m)
                .map(|d| (m - d) as f64 * phi.powi(d as i32))
                .sum::<f64>();
    // Σ_{i<m≤j<2m} φ^{j−i} = φ (Σ_{u<m} φᵘ)², with j − i = (j − m) + (m − i).
    let geometric: f64 = (0..m).map(|u| phi.powi(u as i32)).sum();
    let across = phi * geometric * geometric;
    sigma2 / (m * m) as f64 * (within - across)
}

/// Allan variance of sampled white noise of density N (σ² = N²/τ₀ per
/// sample) plus a Gauss–Markov bias of random walk K and correlation T
/// (stationary variance K²T/2, the bias model of `sensors::noise`).
fn allan_model(n: f64, k: f64, t_c: f64, tau0: f64, m: usize) -> f64 {
    n * n / (tau0 * m as f64) + gauss_markov_allan(k * k * t_c / 2.0, (-tau0 / t_c).exp(), m)
}

/// The IMU's accelerometer and gyro noise at rest, sampled at 250 Hz for
/// 4000 s, against their specified white-noise densities and bias random
/// walks (the cloudship's, PX4's Gazebo defaults): Allan variance at
/// τ = 4 ms (white noise dominates), 1 s and 40 s (the bias). An estimate
/// from M clusters has a relative standard deviation of about √(3/M)
/// (Lesage & Audoin, IEEE Trans. Instrum. Meas. 22, 1973: adjacent
/// differences share a cluster, so they are not independent; three axes
/// pooled: 1/√3 of it); the tolerance is five of those (`SIGMAS`). The
/// turn-on bias is drawn once per switch-on: its spread over 3000
/// switch-ons, against the specified standard deviation, to five of its
/// standard errors (1/√(2·9000)). Run time: about 2 s.
#[test]
fn imu_noise_has_its_specified_densities() {
    let spec = sensor_spec().imu;
    let dt = 1.0 / spec.rate_hz;
    let mut quiet = spec.clone();
    (quiet.gyro_turn_on_bias, quiet.accel_turn_on_bias) = (0.0, 0.0);
    let mut rng = seeded(11);
    let mut imu = Imu::new(&quiet, &mut rng);
    let rest = at_rest();
    let samples = (4000.0 / dt) as usize;
    let mut accel = std::array::from_fn::<Vec<f64>, 3, _>(|_| Vec::with_capacity(samples));
    let mut gyro = std::array::from_fn::<Vec<f64>, 3, _>(|_| Vec::with_capacity(samples));
    for _ in 0..samples {
        let s = imu.sample(&rest, 9.8, dt, &mut rng);
        for i in 0..3 {
            accel[i].push(s.accel[i] + if i == 2 { 9.8 } else { 0.0 });
            gyro[i].push(s.gyro[i]);
        }
    }
    for (name, series, n, k, t_c) in [
        (
            "accel",
            &accel,
            spec.accel_noise_density,
            spec.accel_bias_random_walk,
            spec.accel_bias_correlation_s,
        ),
        (
            "gyro",
            &gyro,
            spec.gyro_noise_density,
            spec.gyro_bias_random_walk,
            spec.gyro_bias_correlation_s,
        ),
    ] {
        for m in [1usize, 250, 10_000] {
            check_allan(name, series, dt, m, allan_model(n, k, t_c, dt, m));
        }
    }
    // Turn-on biases: an instrument without white noise or drift reads its
    // bias at switch-on.
    let mut biased = spec.clone();
    (biased.gyro_noise_density, biased.accel_noise_density) = (0.0, 0.0);
    (biased.gyro_bias_random_walk, biased.accel_bias_random_walk) = (0.0, 0.0);
    let (mut g2, mut a2) = (0.0, 0.0);
    let switch_ons = 3000;
    for seed in 0..switch_ons {
        let mut rng = seeded(1000 + seed);
        let s = Imu::new(&biased, &mut rng).sample(&rest, 0.0, 1e-9, &mut rng);
        g2 += s.gyro.norm_squared();
        a2 += s.accel.norm_squared();
    }
    let n = 3.0 * switch_ons as f64;
    let tolerance = SIGMAS / (2.0 * n).sqrt();
    for (name, ms, want) in [
        ("gyro", g2, spec.gyro_turn_on_bias),
        ("accel", a2, spec.accel_turn_on_bias),
    ] {
        let sd = (ms / n).sqrt();
        println!("{name} turn-on bias spread {sd:.4e} (specified {want:.4e})");
        assert!((sd / want - 1.0).abs() < tolerance, "{name} turn-on bias");
    }
}

/// The magnetometer's, barometer's, GPS receiver's and pitot's noise at
/// rest against their specifications (the cloudship's, PX4's Gazebo
/// defaults), by Allan variance as for the IMU: magnetometer white noise
/// and Gauss–Markov bias (100 Hz, 4000 s); barometer white noise of σ per
/// sample (Allan σ²τ₀/τ) and a random-walk offset (K²τ/3) (50 Hz, 4000 s);
/// GPS position error, a Gauss–Markov process of σ 0.5 m (horizontal),
/// 0.8 m (vertical), correlation 60 s, plus white noise (10 Hz, 200 000 s;
/// the antenna's fix converted back to NED), and the velocity's white noise;
/// the pitot's white noise. Tolerance: five standard deviations of each
/// estimate, as above. Run time: about 3 s.
#[test]
fn mag_baro_gps_and_pitot_noise_have_their_specified_statistics() {
    use dirigible::environment::geodesy::{Geodetic, LocalFrame};
    use dirigible::sensors::{airspeed, baro::Baro, gps::Gps, mag::Mag};
    let spec = sensor_spec();
    let rest = at_rest();
    let mut rng = seeded(21);
    let dt = 1.0 / spec.mag.rate_hz;
    let mut mag = Mag::new(&spec.mag, V3::zeros(), &mut rng);
    let samples = (4000.0 / dt) as usize;
    let mut series = std::array::from_fn::<Vec<f64>, 3, _>(|_| Vec::with_capacity(samples));
    for _ in 0..samples {
        let b = mag.sample(&rest, dt, &mut rng);
        for i in 0..3 {
            series[i].push(b[i]);
        }
    }
    for m in [1usize, 100, 4000] {
        let expected = allan_model(
            spec.mag.noise_density,
            spec.mag.bias_random_walk,
            spec.mag.bias_correlation_s,
            dt,
            m,
        );
        check_allan("mag", &series, dt, m, expected);
    }

    let dt = 1.0 / spec.baro.rate_hz;
    let mut baro = Baro::new(&spec.baro);
    let p0 = dirigible::environment::atmosphere::isa(0.0, 0.0).pressure_pa;
    let samples = (4000.0 / dt) as usize;
    let pressure: Vec<f64> = (0..samples)
        .map(|_| baro.sample(0.0, 0.0, dt, &mut rng).pressure_pa - p0)
        .collect();
    for m in [1usize, 50, 2000] {
        let tau = m as f64 * dt;
        let expected = spec.baro.noise_pa.powi(2) * dt / tau
            + spec.baro.drift_pa_per_sqrt_s.powi(2) * tau / 3.0;
        check_allan("baro", std::slice::from_ref(&pressure), dt, m, expected);
    }

    let gps_spec = &spec.gps;
    let dt = 1.0 / gps_spec.rate_hz;
    let frame = LocalFrame::new(Geodetic::from_degrees(47.4, 8.5, 500.0));
    let mut gps = Gps::new(gps_spec, &mut rng);
    let fixes = (200_000.0 / dt) as usize;
    let mut position = std::array::from_fn::<Vec<f64>, 3, _>(|_| Vec::with_capacity(fixes));
    let mut velocity = std::array::from_fn::<Vec<f64>, 3, _>(|_| Vec::with_capacity(fixes));
    let step_us = (dt * 1e6) as u64;
    for i in 0..fixes as u64 {
        let t = i * step_us + (gps_spec.delay_s * 1e6) as u64;
        gps.take_fix(&rest, &frame, i * step_us, dt, None, &mut rng);
        let fix = gps.due(t).expect("the fix is out after the latency");
        let ned =
            frame.geodetic_to_ned(&Geodetic::from_degrees(fix.lat_deg, fix.lon_deg, fix.alt_m));
        for k in 0..3 {
            position[k].push(ned[k]);
            velocity[k].push(fix.velocity_ned[k]);
        }
    }
    let phi = (-dt / gps_spec.correlation_s).exp();
    let gauss_markov = |sigma: f64, m: usize| gauss_markov_allan(sigma * sigma, phi, m);
    for m in [1usize, 100, 600, 3000] {
        let white = gps_spec.white_noise_m.powi(2) / m as f64;
        check_allan(
            "GPS horizontal position",
            &position[..2],
            dt,
            m,
            white + gauss_markov(gps_spec.horizontal_error_m, m),
        );
        check_allan(
            "GPS vertical position",
            &position[2..],
            dt,
            m,
            white + gauss_markov(gps_spec.vertical_error_m, m),
        );
    }
    check_allan(
        "GPS velocity",
        &velocity,
        dt,
        1,
        gps_spec.velocity_noise_mps.powi(2),
    );

    let noise = spec.airspeed.as_ref().expect("pitot").noise_pa;
    let still = vec![
        (0..100_000)
            .map(|_| airspeed::sample(&rest, &V3::x(), &V3::zeros(), 1.2, noise, &mut rng))
            .collect::<Vec<f64>>(),
    ];
    check_allan("pitot", &still, 1.0, 1, noise * noise);
}

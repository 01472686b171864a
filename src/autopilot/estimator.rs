//! The autopilot's navigation filter: an error-state (multiplicative)
//! extended Kalman filter in the style of PX4's EKF2, fed only with the
//! MAVLink messages PX4 itself would get from the simulator (HIL_SENSOR and
//! HIL_GPS), never with ground truth.
//!
//! - State (see [`state`]): attitude, velocity and position in NED, gyro and
//!   accelerometer biases, the horizontal wind, the barometer's offset
//!   from true height and the GPS receiver's wandering horizontal error; 20
//!   error-state components.
//! - Prediction from the IMU at its own rate ([`propagation`]).
//! - Corrections, each a scalar update gated on its innovation ([`gating`]):
//!   GPS position and velocity against the state at the instant they
//!   describe ([`history`]), barometric height, magnetic heading, and the
//!   pitot's dynamic pressure, which with GPS makes the wind observable.
//! - Alignment at rest ([`alignment`]) and the origin of the local frame at
//!   the first GPS fix that passes the quality checks.
//!
//! # Height
//!
//! Two sensors see height, with errors of different kinds. The barometer's
//! is white over seconds (a few pascals, a fraction of a metre) plus an
//! offset that drifts with the weather over minutes to hours: the state
//! `b_h`, barometric minus true height, a random walk of density √q
//! (`baro_bias_noise`). GPS height does not drift but wanders: the
//! receiver's error is correlated over about a minute (the simulator's is a
//! first-order Gauss–Markov process of σ 0.8 m and τ 60 s, `GpsSpec`), so
//! ten fixes a second are not ten independent measurements. The barometer
//! sees height plus `b_h` and GPS height alone, so only GPS can tell the two
//! apart; both are fused whichever the reference, and what
//! [`HeightReference`] (EKF2_HGT_REF) chooses is how much one fix weighs:
//!
//! - GPS: each fix counts as independent, with the variance σ² = epv² the
//!   receiver reports, as EKF2 fuses its reference. `b_h`, and with the
//!   barometer the height, follow GPS with a time constant of √(σ²Δt/q)
//!   (Δt between fixes), half a minute with the defaults: the wander
//!   reaches the height flown.
//! - Barometer (the airship's default): each fix is fused with σ²·2τ/Δt
//!   (τ = `gps_correlation_s`). Over times long against τ a
//!   Gauss–Markov error of variance σ² averages like white noise of density
//!   2σ²τ (its spectrum at zero frequency), and a fix every Δt is a sample
//!   of that. The time constant becomes √(2σ²τ/q), about 17 minutes: the
//!   wander of a minute hardly reaches the height flown, while over a long
//!   flight the barometer's drift is taken out and the altitude above mean
//!   sea level stays as right as GPS averaged over that time.
//!
//! In both modes the origin takes its altitude from the first good fix, so
//! the altitude starts right to GPS accuracy; each fix is gated on σ² alone,
//! so the GPS height's test ratio still says whether a fix agrees with the
//! estimate within the receiver's accuracy; and after dead reckoning the
//! height is reset to GPS only when GPS is the reference. EKF2 with
//! EKF2_HGT_REF = baro differs in one point: it gives GPS height a bias
//! estimate of its own (`HeightBiasEstimator`, `controlGnssHeightFusion`)
//! and lets its altitude drift with the barometer; here the one offset
//! keeps GPS able to correct it. Carrying the receiver's error as a state
//! of its own would model the correlation exactly, but it could be told
//! from `b_h` only by the same difference of time scales, at the cost of a
//! state.
//!
//! # Horizontal position
//!
//! The receiver's north and east errors wander too (the simulator's: a
//! Gauss–Markov process of σ 0.5 m and τ 60 s under 0.1 m of white noise,
//! `sensors::gps`). Fused as independent fixes of σ = eph, as EKF2 fuses
//! them (each with max(eph, EKF2_GPS_P_NOISE)², EKF2_GPS_P_NOISE 0.5 m,
//! `EKF/aid_sources/gnss/gps_control.cpp`), ten a second tell the filter its
//! position to a tenth of eph within seconds while its error is the
//! receiver's, eph, for minutes: mean NEES 40 on the simulator. Here the
//! wander is a state, δe (north, east), the same Gauss–Markov process: a fix
//! reads p + e + w, with w the white part of variance σ_w²
//! (`gps_white_noise_m`) and e of variance eph² − σ_w² decaying with τ
//! (`gps_correlation_s`). The fixes' changes from one to the next, good to
//! σ_w, then hold the position and through it velocity and tilt as tightly
//! as before, while their common wander is known to be there and taken out
//! only as far as velocity and the IMU tell it from motion. The height's
//! treatment (each fix weighted as a sample of the correlated error, σ²·2τ/Δt)
//! would do for the consistency but not for the flight: with no second
//! sensor of horizontal position to hold it meanwhile, it throws away what
//! the fixes say about short-term motion, and tilt and position drift with
//! the velocity's error (over the first 40 s of the synthetic flight of
//! `tests/estimator.rs`, attitude 1.13° RMS against 0.92° with the state;
//! the stick position hold of `tests/flight_modes.rs` drifted 1.93 m
//! against 1.46 m in 30 s). The fixes are gated on
//! H P Hᵀ + eph², which counts the wander twice: a looser gate, as for the
//! height.
//!
//! Units are converted at the message boundary ([`messages`]); inside,
//! everything is SI and NED. Everything is fixed-size, so an update
//! allocates nothing, and nothing depends on wall-clock time.

mod alignment;
mod covariance;
mod gating;
mod history;
mod messages;
mod observations;
mod propagation;
mod state;

pub use gating::FusionStatus;

use mavlink::dialects::common::{HIL_GPS_DATA, HIL_SENSOR_DATA};
use nalgebra::{Matrix3, Unit, UnitQuaternion, Vector2, Vector3};

use crate::environment::atmosphere::{G0, R_AIR, isa, pressure_altitude};
use crate::environment::geodesy::{Geodetic, LocalFrame, normal_gravity};
use crate::environment::magnetic::{Date, earth_field};
use alignment::Alignment;
use history::History;
use messages::{GpsSample, ImuSample};
use observations::Scalar;
use propagation::{Covariance, ProcessNoise};
use state::{
    ACCEL_BIAS, ATT, BARO_BIAS, ErrorVector, GPS_ERROR, GYRO_BIAS, NominalState, POS, VEL, WIND,
};

/// How recent an accepted measurement must be for its sensor to count as
/// working, µs: ten GPS periods, fifty baro periods.
const FRESH_US: u64 = 1_000_000;
/// Longest integration sub-step across a gap between IMU samples, s.
const MAX_SUBSTEP_S: f64 = 0.01;
/// Period of the position-hold pseudo-measurement without GPS, µs.
const FAKE_POSITION_PERIOD_US: u64 = 100_000;
/// A wind estimate is reported once its standard deviation is below this, m/s.
const WIND_VALID_STD: f64 = 1.0;
/// Smallest variance kept on any error-state component.
const VARIANCE_FLOOR: f64 = 1e-12;

/// Noise, gates, delays and thresholds. Where PX4's EKF2 has a parameter
/// for the same thing it is named; the defaults follow the simulator's
/// default sensors and are not always EKF2's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// Gyro white noise, rad/s/√Hz.
    pub gyro_noise: f64,
    /// Accelerometer white noise, m/s²/√Hz.
    pub accel_noise: f64,
    /// Gyro bias random walk, rad/s²/√Hz. The default, 1e-4, is EKF2's
    /// (EKF2_GYR_B_NOISE, below) and above the simulated gyro's 3.9e-5
    /// (`ImuSpec::gyro_bias_random_walk`).
    pub gyro_bias_noise: f64,
    /// Accelerometer bias random walk, m/s³/√Hz. The default is the
    /// simulated IMU's, 6e-3 (`ImuSpec::accel_bias_random_walk`, the Gazebo
    /// IMU plugin's). EKF2's EKF2_ACC_B_NOISE, 3e-3 m/s³
    /// (`src/modules/ekf2/params_accel_bias.yaml`), is not a density: EKF2
    /// adds (σ dt)² to the bias variance at each prediction of dt =
    /// EKF2_PREDICT_US = 10 ms (`EKF/covariance.cpp`), a random walk of
    /// σ√dt = 3e-4 m/s³/√Hz, a twentieth of the simulated IMU's, with which
    /// tilt and vertical velocity come out overconfident on the simulator
    /// (mean NEES 3 and 20); EKF2_GYR_B_NOISE, 1e-3 rad/s²
    /// (`params_gyro_bias.yaml`), is 1e-4 rad/s²/√Hz the same way.
    pub accel_bias_noise: f64,
    /// Magnetometer white noise, T/√Hz (4e-8 T = 4e-4 G).
    pub mag_noise: f64,
    /// Heading noise added to the magnetometer's for disturbances that are
    /// not white (hard iron, nearby steel, currents), rad.
    pub heading_noise_floor_rad: f64,
    /// Date for the Earth's field model at the origin.
    pub magnetic_date: Date,
    /// Declination used until the first GPS fix gives a place, rad
    /// (EKF2_MAG_DECL).
    pub default_declination_rad: f64,
    /// Barometer white noise per sample, Pa.
    pub baro_noise_pa: f64,
    /// Random walk of the barometer's offset (weather), m/s/√Hz: the
    /// simulator's barometer drifts by 0.1 Pa/√s (`BaroSpec`), 8.7e-3 m/√s
    /// where ρg ≈ 11.5 Pa/m, near 500 m.
    pub baro_bias_noise: f64,
    /// The sensor the height follows (EKF2_HGT_REF); see "Height" in the
    /// module's documentation.
    pub height_reference: HeightReference,
    /// Correlation time of the receiver's position error, s: that of the
    /// simulator's receiver (`GpsSpec::correlation_s`, a first-order
    /// Gauss–Markov error on each axis), the order of the minute over which
    /// the satellites' geometry, the atmosphere's delays and multipath
    /// change. The horizontal wander state δe decays with it, and it weighs
    /// GPS height with the barometer as the reference.
    pub gps_correlation_s: f64,
    /// Differential-pressure white noise per sample, Pa.
    pub diff_pressure_noise_pa: f64,
    /// Airspeed error the pitot's fusion allows for on top of that noise,
    /// m/s (EKF2_EAS_NOISE, PX4's default 1.4 m/s): the probe's error is not
    /// white but the slow error of the flow it samples (the hull's own flow
    /// field at the nose, the bending slope of its axis, the sideslip of a
    /// turning airship). Fused as white noise of 1 Pa, hundreds of samples a
    /// second would make a wind component seen only at a few degrees off the
    /// nose look known to centimetres per second, and a 0.05 m/s error along
    /// the nose then became a 0.6 m/s wind across it that was never there
    /// (measured on the cloudship in calm air, with a hold pointing into it).
    pub airspeed_noise_m_s: f64,
    /// Wind random walk, m/s²/√Hz (EKF2_WIND_NSD).
    pub wind_noise: f64,
    /// Least airspeed at which the pitot is used, m/s (EKF2_ARSP_THR).
    pub min_airspeed_m_s: f64,
    /// After this long with every airspeed rejected the wind is started
    /// again from the airspeed, s.
    pub wind_reset_timeout_s: f64,
    /// Age of a GPS fix when its message arrives, s (EKF2_GPS_DELAY); up to
    /// the 0.25 s of state history kept.
    pub gps_delay_s: f64,
    /// Least position noise assumed whatever eph/epv say, m (EKF2_GPS_P_NOISE).
    pub gps_position_noise_min_m: f64,
    /// The white part of the receiver's horizontal error, m: that of the
    /// simulator's (`GpsSpec::white_noise_m`). The rest of eph² is taken as
    /// the wandering error the state δe carries ("Horizontal position" in
    /// the module's documentation).
    pub gps_white_noise_m: f64,
    /// GPS velocity noise, m/s (EKF2_GPS_V_NOISE); HIL_GPS has no speed
    /// accuracy field.
    pub gps_velocity_noise_m_s: f64,
    /// How long the fix must pass the checks before it sets the origin, s
    /// (EKF2_REQ_GPS_H).
    pub gps_check_time_s: f64,
    /// Worst horizontal accuracy accepted, m (EKF2_REQ_EPH).
    pub gps_max_eph_m: f64,
    /// Worst vertical accuracy accepted, m (EKF2_REQ_EPV).
    pub gps_max_epv_m: f64,
    /// Fewest satellites accepted (EKF2_REQ_NSATS).
    pub gps_min_satellites: u8,
    /// Innovation gates, in standard deviations (EKF2_GPS_P_GATE).
    pub gps_position_gate: f64,
    /// (EKF2_GPS_V_GATE)
    pub gps_velocity_gate: f64,
    /// (EKF2_BARO_GATE)
    pub baro_gate: f64,
    /// (EKF2_HDG_GATE)
    pub heading_gate: f64,
    /// (EKF2_TAS_GATE)
    pub airspeed_gate: f64,
    /// Length of the still window for the initial alignment, s.
    pub align_time_s: f64,
    /// A longer silence of the IMU, or its clock stepping back by more,
    /// restarts the filter, s.
    pub max_imu_gap_s: f64,
    /// How long the filter dead-reckons without accepted GPS positions
    /// before it declares position and velocity invalid, holds position with
    /// a pseudo-measurement, and resets to the next good fix (EKF2_NOAID_TOUT).
    pub dead_reckoning_timeout_s: f64,
    /// Noise of that position hold, m (EKF2_NOAID_NOISE).
    pub fake_position_noise_m: f64,
    /// Noise of the position hold before the first fix, m. Arming needs a
    /// position, so until then the vehicle is on the ground or at its mast
    /// and the hold can be tight, as EKF2's is while landed.
    pub fake_position_noise_before_origin_m: f64,
    /// After this long with every heading rejected the yaw is reset to the
    /// magnetometer's, s.
    pub heading_reset_timeout_s: f64,
    /// Initial standard deviations after alignment. The tilt's is what is
    /// left beside the accelerometer bias, which is added correlated.
    pub initial_tilt_std_rad: f64,
    /// Heading, rad.
    pub initial_yaw_std_rad: f64,
    /// Velocity and position, taken as at rest where the filter aligned.
    pub initial_velocity_std_m_s: f64,
    pub initial_position_std_m: f64,
    /// (EKF2_GBIAS_INIT)
    pub initial_gyro_bias_std: f64,
    /// (EKF2_ABIAS_INIT)
    pub initial_accel_bias_std: f64,
    pub initial_wind_std_m_s: f64,
    /// Health thresholds on the standard deviations: tilt (the larger of
    /// north and east), yaw, horizontal velocity and horizontal position.
    pub max_tilt_std_rad: f64,
    pub max_yaw_std_rad: f64,
    pub max_velocity_std_m_s: f64,
    pub max_position_std_m: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            gyro_noise: 8.73e-4,
            accel_noise: 6.37e-3,
            gyro_bias_noise: 1e-4,
            accel_bias_noise: 6e-3,
            mag_noise: 4e-8,
            heading_noise_floor_rad: 0.05,
            magnetic_date: Date::from_calendar_date(
                2025,
                world_magnetic_model::time::Month::July,
                1,
            )
            .expect("a valid date"),
            default_declination_rad: 0.0,
            baro_noise_pa: 10.0,
            baro_bias_noise: 8.7e-3,
            height_reference: HeightReference::Baro,
            gps_correlation_s: 60.0,
            diff_pressure_noise_pa: 1.0,
            airspeed_noise_m_s: 1.4,
            wind_noise: 0.05,
            min_airspeed_m_s: 2.0,
            wind_reset_timeout_s: 5.0,
            gps_delay_s: 0.01,
            gps_position_noise_min_m: 0.5,
            gps_white_noise_m: 0.1,
            gps_velocity_noise_m_s: 0.3,
            gps_check_time_s: 5.0,
            gps_max_eph_m: 3.0,
            gps_max_epv_m: 5.0,
            gps_min_satellites: 6,
            gps_position_gate: 5.0,
            gps_velocity_gate: 5.0,
            baro_gate: 5.0,
            heading_gate: 2.6,
            airspeed_gate: 3.0,
            align_time_s: 1.0,
            max_imu_gap_s: 1.0,
            dead_reckoning_timeout_s: 5.0,
            fake_position_noise_m: 10.0,
            fake_position_noise_before_origin_m: 0.5,
            heading_reset_timeout_s: 3.0,
            initial_tilt_std_rad: 0.02,
            initial_yaw_std_rad: 0.1,
            initial_velocity_std_m_s: 0.5,
            initial_position_std_m: 1.0,
            initial_gyro_bias_std: 0.02,
            initial_accel_bias_std: 0.2,
            initial_wind_std_m_s: 5.0,
            max_tilt_std_rad: 0.1,
            max_yaw_std_rad: 0.3,
            max_velocity_std_m_s: 1.0,
            max_position_std_m: 5.0,
        }
    }
}

/// The height source the estimate follows (EKF2_HGT_REF, whose 0 and 1
/// these are).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeightReference {
    /// Barometric height; GPS corrects only the barometer's slow offset.
    Baro,
    /// GPS height, each fix taken as independent; the barometer's offset
    /// follows it.
    Gps,
}

/// Aiding sources and their innovation checks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Fusion {
    /// GPS north and east position.
    pub gps_position: FusionStatus,
    /// GPS height.
    pub gps_height: FusionStatus,
    pub gps_velocity: FusionStatus,
    pub baro: FusionStatus,
    pub mag_heading: FusionStatus,
    /// Pitot dynamic pressure (airspeed).
    pub airspeed: FusionStatus,
}

/// Inputs refused and recoveries made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// HIL_SENSOR groups with non-finite or impossible values.
    pub rejected_sensor_groups: u64,
    /// HIL_GPS messages whose position is not a place on Earth.
    pub rejected_gps_messages: u64,
    /// IMU samples with a time stamp not after the previous one.
    pub imu_time_faults: u64,
    /// Restarts of the whole filter (simulator reset, IMU gap, clock jump,
    /// numerical fault).
    pub filter_resets: u64,
    /// Position and velocity reset to GPS after dead reckoning.
    pub gps_resets: u64,
    /// Yaw reset to the magnetometer after persistent disagreement.
    pub yaw_resets: u64,
    /// Non-finite state or covariance (each also restarts the filter).
    pub numerical_faults: u64,
}

/// What the filter can vouch for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EstimatorHealth {
    /// Aligned, and tilt and yaw known within their thresholds.
    pub attitude_ok: bool,
    /// Velocity aided by GPS within the dead-reckoning timeout and known
    /// within its threshold.
    pub velocity_ok: bool,
    /// Origin set, position aided by GPS within the dead-reckoning timeout
    /// and known within its threshold.
    pub position_ok: bool,
    /// The receiver's fix passes the quality checks, has for the check time,
    /// and is recent.
    pub gps_ok: bool,
    /// A heading was accepted within the last second.
    pub mag_ok: bool,
    /// A barometric height was accepted within the last second.
    pub baro_ok: bool,
    /// All of the above, with GPS position and velocity accepted within the
    /// last second: what the pre-arm check asks for.
    pub healthy: bool,
}

/// A position on the WGS-84 ellipsoid in the units MAVLink reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalPosition {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Height above mean sea level, m (as HIL_GPS gives it).
    pub alt_msl_m: f64,
}

/// The filter's output at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Time of the latest IMU sample, µs on the HIL_SENSOR clock.
    pub time_us: u64,
    /// Whether the initial alignment is done; before it the state is at its
    /// initial values.
    pub aligned: bool,
    /// Body (FRD) to NED.
    pub attitude: UnitQuaternion<f64>,
    pub velocity_ned: Vector3<f64>,
    /// From the origin, m; before the first fix, from where the filter
    /// aligned.
    pub position_ned: Vector3<f64>,
    /// The first good GPS fix (its `alt_m` is above mean sea level, as
    /// HIL_GPS gives it).
    pub origin: Option<Geodetic>,
    /// `position_ned` on the globe, once there is an origin.
    pub global: Option<GlobalPosition>,
    pub gyro_bias: Vector3<f64>,
    pub accel_bias: Vector3<f64>,
    /// Once it is observable: airspeed measured and the horizontal wind known
    /// within 1 m/s; the vertical component is taken as zero.
    pub wind_ned: Option<Vector3<f64>>,
    /// Barometric height minus true height above mean sea level, m.
    pub baro_bias_m: f64,
    /// Body rates corrected for the gyro bias, rad/s.
    pub rates_body: Vector3<f64>,
    /// Attitude standard deviation about the north, east and down axes, rad.
    pub attitude_std_rad: Vector3<f64>,
    pub velocity_std_m_s: Vector3<f64>,
    pub position_std_m: Vector3<f64>,
    pub health: EstimatorHealth,
    pub fusion: Fusion,
    pub counters: Counters,
}

/// The state a GPS fix is compared with: position and velocity at the
/// instant it describes, and the receiver's wander now (it changes over a
/// minute, not over the delay).
struct Past {
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    gps_error: Vector2<f64>,
}

#[derive(Debug, Clone, Copy)]
enum Phase {
    Aligning(Alignment),
    Running { since_us: u64 },
}

/// The navigation filter. Feed it every HIL_SENSOR and HIL_GPS message in
/// the order they arrive; read [`Estimator::estimate`] at any time.
#[derive(Debug, Clone)]
pub struct Estimator {
    cfg: EstimatorConfig,
    noise: ProcessNoise,
    ceiling: ErrorVector,
    phase: Phase,
    x: NominalState,
    p: Covariance,
    last_imu: Option<ImuSample>,
    history: History,
    frame: Option<LocalFrame>,
    /// Height above mean sea level of the NED origin: the first fix's, or
    /// before it the barometer's when the filter aligned.
    origin_alt_m: Option<f64>,
    declination_rad: f64,
    gravity: f64,
    gps_good_since_us: Option<u64>,
    gps_last_good_us: Option<u64>,
    fake_hold: Option<Vector2<f64>>,
    last_fake_us: u64,
    /// Time the wind was last started from an airspeed.
    wind_started_us: Option<u64>,
    last_mag_us: Option<u64>,
    pressure_pa: Option<f64>,
    temperature_k: Option<f64>,
    fusion: Fusion,
    counters: Counters,
}

fn seconds_to_us(s: f64) -> u64 {
    (s * 1e6).round().max(0.0) as u64
}

impl Estimator {
    pub fn new(cfg: EstimatorConfig) -> Self {
        let noise = ProcessNoise {
            gyro: cfg.gyro_noise,
            accel: cfg.accel_noise,
            gyro_bias: cfg.gyro_bias_noise,
            accel_bias: cfg.accel_bias_noise,
            wind: cfg.wind_noise,
            baro_bias: cfg.baro_bias_noise,
            // Set from eph by every good fix.
            gps_error_var: 0.0,
            gps_correlation_s: cfg.gps_correlation_s,
        };
        // Ceilings keep unobserved states from growing without bound: a
        // quarter turn of attitude, the initial bias uncertainties, 30 m/s of
        // wind; velocity and position are left free.
        let mut ceiling = ErrorVector::repeat(1e12);
        let mut set = |start: usize, len: usize, var: f64| {
            ceiling.rows_mut(start, len).fill(var);
        };
        set(ATT, 3, 2.5);
        set(GYRO_BIAS, 3, cfg.initial_gyro_bias_std.powi(2));
        set(ACCEL_BIAS, 3, cfg.initial_accel_bias_std.powi(2));
        set(WIND, 2, 900.0);
        Self {
            cfg,
            noise,
            ceiling,
            phase: Phase::Aligning(Alignment::new()),
            x: NominalState::at_rest(UnitQuaternion::identity()),
            p: Covariance::zeros(),
            last_imu: None,
            history: History::new(),
            frame: None,
            origin_alt_m: None,
            declination_rad: cfg.default_declination_rad,
            gravity: G0,
            gps_good_since_us: None,
            gps_last_good_us: None,
            fake_hold: None,
            last_fake_us: 0,
            wind_started_us: None,
            last_mag_us: None,
            pressure_pa: None,
            temperature_k: None,
            fusion: Fusion::default(),
            counters: Counters::default(),
        }
    }

    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    /// One HIL_SENSOR message: predict with its IMU sample, then fuse the
    /// magnetometer, barometer and pitot samples it carries.
    pub fn update_sensor(&mut self, m: &HIL_SENSOR_DATA) {
        let s = messages::decode_sensor(m);
        self.counters.rejected_sensor_groups += u64::from(s.rejected_groups);
        if s.reset {
            self.restart();
        }
        if s.temperature_k.is_some() {
            self.temperature_k = s.temperature_k;
        }
        if let Some(imu) = s.imu {
            self.imu(imu);
        }
        if let Some(p) = s.pressure_pa {
            self.pressure_pa = Some(p);
            self.fuse_baro(p);
        }
        if let Some(mag) = s.mag_t {
            self.magnetometer(&mag, m.time_usec);
        }
        if let Some(dp) = s.diff_pressure_pa {
            self.fuse_airspeed(dp);
        }
        self.hold_position_without_gps();
    }

    /// One HIL_GPS message. As in PX4, it is taken to have arrived at the
    /// latest IMU time, and to describe the instant `gps_delay_s` before.
    pub fn update_gps(&mut self, m: &HIL_GPS_DATA) {
        let Some(gps) = messages::decode_gps(m) else {
            self.counters.rejected_gps_messages += 1;
            return;
        };
        let now = self.now_us();
        let quality = gps.fix_type >= 3
            && gps.satellites >= self.cfg.gps_min_satellites
            && gps.eph_m.is_some_and(|e| e <= self.cfg.gps_max_eph_m)
            && gps.epv_m.is_some_and(|e| e <= self.cfg.gps_max_epv_m);
        if !quality {
            self.gps_good_since_us = None;
            return;
        }
        self.gps_good_since_us.get_or_insert(now);
        let previous_good_us = self.gps_last_good_us.replace(now);
        if !self.running() {
            return;
        }
        // The check time guards the origin, which is set once; after it a
        // fix is used as soon as it is good, and the innovation gates judge
        // it.
        match self.frame {
            None if self.gps_checked(now) => self.set_origin(&gps),
            None => {}
            Some(frame) => {
                let interval_us = previous_good_us.map_or(u64::MAX, |t| now.saturating_sub(t));
                self.fuse_gps(&gps, &frame, interval_us);
            }
        }
    }

    pub fn estimate(&self) -> Estimate {
        let now = self.now_us();
        let aligned = self.running();
        let r = self.x.attitude.to_rotation_matrix().into_inner();
        let att_ned = r * self.p.fixed_view::<3, 3>(ATT, ATT) * r.transpose();
        let std = |start: usize| {
            Vector3::new(
                self.p[(start, start)].sqrt(),
                self.p[(start + 1, start + 1)].sqrt(),
                self.p[(start + 2, start + 2)].sqrt(),
            )
        };
        let attitude_std_rad = att_ned.diagonal().map(f64::sqrt);
        let velocity_std_m_s = std(VEL);
        let position_std_m = std(POS);
        let wind_std = self.p[(WIND, WIND)]
            .max(self.p[(WIND + 1, WIND + 1)])
            .sqrt();
        let wind_ned = (aligned && self.fusion.airspeed.accepted > 0 && wind_std < WIND_VALID_STD)
            .then(|| Vector3::new(self.x.wind.x, self.x.wind.y, 0.0));
        let global = self.frame.map(|f| {
            let g = f.ned_to_geodetic(&self.x.position);
            GlobalPosition {
                lat_deg: g.lat_deg(),
                lon_deg: g.lon_deg(),
                alt_msl_m: g.alt_m,
            }
        });

        let gps_aided = self.gps_aided(now);
        let fresh = |s: &FusionStatus| s.accepted_within(now, FRESH_US);
        let attitude_ok = aligned
            && attitude_std_rad.x.max(attitude_std_rad.y) <= self.cfg.max_tilt_std_rad
            && attitude_std_rad.z <= self.cfg.max_yaw_std_rad;
        let velocity_ok =
            aligned && gps_aided && velocity_std_m_s.xy().max() <= self.cfg.max_velocity_std_m_s;
        let position_ok = aligned
            && gps_aided
            && self.frame.is_some()
            && position_std_m.xy().max() <= self.cfg.max_position_std_m;
        let gps_ok = (self.frame.is_some() || self.gps_checked(now))
            && self
                .gps_last_good_us
                .is_some_and(|t| now.saturating_sub(t) <= FRESH_US);
        let mag_ok = aligned && fresh(&self.fusion.mag_heading);
        let baro_ok = aligned && fresh(&self.fusion.baro);
        let healthy = attitude_ok
            && velocity_ok
            && position_ok
            && gps_ok
            && mag_ok
            && baro_ok
            && fresh(&self.fusion.gps_position)
            && fresh(&self.fusion.gps_velocity);

        Estimate {
            time_us: now,
            aligned,
            attitude: self.x.attitude,
            velocity_ned: self.x.velocity,
            position_ned: self.x.position,
            origin: self.frame.map(|f| f.home()),
            global,
            gyro_bias: self.x.gyro_bias,
            accel_bias: self.x.accel_bias,
            wind_ned,
            baro_bias_m: self.x.baro_bias,
            rates_body: self
                .last_imu
                .map_or(Vector3::zeros(), |imu| imu.gyro - self.x.gyro_bias),
            attitude_std_rad,
            velocity_std_m_s,
            position_std_m,
            health: EstimatorHealth {
                attitude_ok,
                velocity_ok,
                position_ok,
                gps_ok,
                mag_ok,
                baro_ok,
                healthy,
            },
            fusion: self.fusion,
            counters: self.counters,
        }
    }

    fn now_us(&self) -> u64 {
        self.last_imu.map_or(0, |imu| imu.time_us)
    }

    fn running(&self) -> bool {
        matches!(self.phase, Phase::Running { .. })
    }

    /// Starts again from alignment, keeping the configuration and counters.
    fn restart(&mut self) {
        let mut counters = self.counters;
        counters.filter_resets += 1;
        *self = Self::new(self.cfg);
        self.counters = counters;
    }

    fn imu(&mut self, imu: ImuSample) {
        let max_gap_us = seconds_to_us(self.cfg.max_imu_gap_s);
        if let Some(prev) = self.last_imu {
            if imu.time_us <= prev.time_us {
                if prev.time_us - imu.time_us > max_gap_us {
                    // The clock went back: the simulator was restarted.
                    self.restart();
                } else {
                    self.counters.imu_time_faults += 1;
                    return;
                }
            } else if imu.time_us - prev.time_us > max_gap_us {
                self.restart();
            }
        }
        let prev = self.last_imu.replace(imu);
        match &mut self.phase {
            Phase::Aligning(a) => {
                a.add_imu(&imu, self.gravity);
                let attitude = a.attitude(
                    imu.time_us,
                    seconds_to_us(self.cfg.align_time_s),
                    self.declination_rad,
                );
                if let Some(q) = attitude {
                    self.start(q, imu.time_us);
                }
            }
            Phase::Running { .. } => {
                if let Some(prev) = prev {
                    self.predict(&prev, &imu);
                }
            }
        }
    }

    /// Leaves alignment with attitude `q`. The biases start at zero: a hull
    /// swinging at its mooring never holds still long enough for the mean
    /// rate to be the gyro bias.
    fn start(&mut self, q: UnitQuaternion<f64>, now: u64) {
        let cfg = &self.cfg;
        self.x = NominalState::at_rest(q);
        let mut p = Covariance::zeros();
        // Tilt and yaw uncertainty are given about NED axes; the error state
        // is in body axes, Σ_b = Rᵀ Σ_n R.
        let r = q.to_rotation_matrix().into_inner();
        let att_ned = Matrix3::from_diagonal(&Vector3::new(
            cfg.initial_tilt_std_rad.powi(2),
            cfg.initial_tilt_std_rad.powi(2),
            cfg.initial_yaw_std_rad.powi(2),
        ));
        // The levelling took the accelerometer's bias for tilt: with u the
        // up direction in body axes, the tilt error is δθ = [u]× δb_a / g
        // plus noise, so the two start fully correlated and their sum, the
        // horizontal acceleration error, starts small. Only a change of
        // heading can pull them apart.
        let ba_var = cfg.initial_accel_bias_std.powi(2);
        let j = (q.inverse() * -Vector3::z()).cross_matrix() / self.gravity;
        p.fixed_view_mut::<3, 3>(ATT, ATT)
            .copy_from(&(r.transpose() * att_ned * r + j * j.transpose() * ba_var));
        p.fixed_view_mut::<3, 3>(ATT, ACCEL_BIAS)
            .copy_from(&(j * ba_var));
        p.fixed_view_mut::<3, 3>(ACCEL_BIAS, ATT)
            .copy_from(&(j.transpose() * ba_var));
        let mut diag = |start: usize, len: usize, std: f64| {
            for i in start..start + len {
                p[(i, i)] = std * std;
            }
        };
        diag(VEL, 3, cfg.initial_velocity_std_m_s);
        diag(POS, 3, cfg.initial_position_std_m);
        diag(GYRO_BIAS, 3, cfg.initial_gyro_bias_std);
        diag(ACCEL_BIAS, 3, cfg.initial_accel_bias_std);
        diag(WIND, 2, cfg.initial_wind_std_m_s);
        // The offset is zero by definition until GPS gives a true height.
        diag(BARO_BIAS, 1, 0.0);
        self.p = p;
        covariance::condition(&mut self.p, VARIANCE_FLOOR, &self.ceiling);
        self.history.clear();
        self.history.push(now, self.x.position, self.x.velocity);
        self.phase = Phase::Running { since_us: now };
    }

    fn predict(&mut self, prev: &ImuSample, now: &ImuSample) {
        let dt = (now.time_us - prev.time_us) as f64 * 1e-6;
        // A gap of missed samples is bridged in short steps, holding the
        // rate and specific force linear between the two samples around it.
        let steps = (dt / MAX_SUBSTEP_S).ceil().max(1.0) as u32;
        let lerp = |s: f64| ImuSample {
            time_us: 0,
            gyro: prev.gyro.lerp(&now.gyro, s),
            accel: prev.accel.lerp(&now.accel, s),
        };
        let h = dt / f64::from(steps);
        for k in 0..steps {
            let a = lerp(f64::from(k) / f64::from(steps));
            let b = lerp(f64::from(k + 1) / f64::from(steps));
            propagation::propagate(
                &mut self.x,
                &mut self.p,
                &a,
                &b,
                h,
                self.gravity,
                &self.noise,
            );
        }
        if self.numerics_ok() {
            self.history
                .push(now.time_us, self.x.position, self.x.velocity);
        }
    }

    /// Conditions the covariance; on a non-finite state or covariance,
    /// counts the fault, restarts and returns false.
    fn numerics_ok(&mut self) -> bool {
        if covariance::condition(&mut self.p, VARIANCE_FLOOR, &self.ceiling) && self.x.is_finite() {
            return true;
        }
        self.counters.numerical_faults += 1;
        self.restart();
        false
    }

    fn test_ratio(&self, obs: &Scalar, gate: f64) -> f64 {
        let s = covariance::innovation_variance(&self.p, &obs.h, obs.variance);
        gating::test_ratio(obs.innovation, s, gate)
    }

    /// The Kalman update with one scalar, folded into the nominal state and
    /// the stored past (Solà §6.1–6.3).
    fn fuse(&mut self, obs: &Scalar) -> bool {
        let dx = covariance::update(&mut self.p, &obs.h, obs.innovation, obs.variance);
        self.apply(&dx)
    }

    /// A heading update that corrects the yaw and the gyro bias about the
    /// yaw axis alone, u = Rᵀ e_D in body axes: the gain's attitude and
    /// gyro-bias parts are projected onto u and the rest of it is zeroed.
    /// The row keeps the heading's sensitivity to tilt
    /// ([`observations::heading`]), so the innovation's variance and the
    /// yaw's correlation with the tilt come out right, and the covariance
    /// follows the gain used (Joseph's form). EKF2's heading mode holds the
    /// tilt the same way, so that a disturbed magnetometer cannot tilt the
    /// estimate (`fuseMag` with `update_tilt` false zeroes the tilt's
    /// gains); here what the tilt is corrected through is held too (the
    /// horizontal gyro bias, the accelerometer bias, velocity, position,
    /// wind): with only the tilt held, their gains, which are the tilt's
    /// share of the heading innovation, took the tilt error on the
    /// simulator from 0.27° to 0.68° RMS about north, and its mean NEES
    /// about east to 2.1, past its bound (`estimator_flight`).
    fn fuse_heading(&mut self, obs: &Scalar) -> bool {
        let s = covariance::innovation_variance(&self.p, &obs.h, obs.variance);
        let optimal = self.p * obs.h / s;
        let u = self.x.attitude.inverse() * Vector3::z();
        let mut k = ErrorVector::zeros();
        for start in [ATT, GYRO_BIAS] {
            let along = u * optimal.fixed_rows::<3>(start).dot(&u);
            k.fixed_rows_mut::<3>(start).copy_from(&along);
        }
        let dx =
            covariance::update_with_gain(&mut self.p, &obs.h, obs.innovation, obs.variance, &k);
        self.apply(&dx)
    }

    /// Folds an error estimate into the nominal state and the stored past,
    /// and resets the attitude error's covariance to the new reference.
    fn apply(&mut self, dx: &ErrorVector) -> bool {
        self.x.inject(dx);
        covariance::reset_attitude(&mut self.p, &dx.fixed_rows::<3>(ATT).into_owned());
        self.history.shift(
            &dx.fixed_rows::<3>(POS).into_owned(),
            &dx.fixed_rows::<3>(VEL).into_owned(),
        );
        self.numerics_ok()
    }

    fn air_density(&self, pressure_pa: f64) -> f64 {
        let t = self
            .temperature_k
            .unwrap_or_else(|| isa(pressure_altitude(pressure_pa), 0.0).temperature_k);
        pressure_pa / (R_AIR * t)
    }

    fn fuse_baro(&mut self, pressure_pa: f64) {
        if !self.running() {
            return;
        }
        let z = pressure_altitude(pressure_pa);
        // Until GPS gives a true height the origin is wherever the barometer
        // says the filter started, so the offset is zero.
        let origin_alt = *self
            .origin_alt_m
            .get_or_insert(z + self.x.position.z - self.x.baro_bias);
        // dh/dp = −1/(ρ g), hydrostatics.
        let sigma_m = self.cfg.baro_noise_pa / (self.air_density(pressure_pa) * self.gravity);
        let obs = observations::baro_height(&self.x, origin_alt, z, sigma_m * sigma_m);
        let ratio = self.test_ratio(&obs, self.cfg.baro_gate);
        if self.fusion.baro.record(ratio, self.now_us()) {
            self.fuse(&obs);
        }
    }

    fn magnetometer(&mut self, mag_t: &Vector3<f64>, time_us: u64) {
        // White noise of density σ sampled every dt has variance σ²/dt.
        let dt = self.last_mag_us.map_or(0.01, |t| {
            (time_us.saturating_sub(t) as f64 * 1e-6).clamp(1e-3, 1.0)
        });
        self.last_mag_us = Some(time_us);
        let since_us = match &mut self.phase {
            Phase::Aligning(a) => {
                a.add_mag(mag_t);
                return;
            }
            Phase::Running { since_us } => *since_us,
        };
        let Some(obs) = observations::heading(
            &self.x,
            mag_t,
            self.declination_rad,
            self.cfg.mag_noise.powi(2) / dt,
            self.cfg.heading_noise_floor_rad.powi(2),
        ) else {
            return;
        };
        let now = self.now_us();
        let ratio = self.test_ratio(&obs, self.cfg.heading_gate);
        if self.fusion.mag_heading.record(ratio, now) {
            self.fuse_heading(&obs);
            return;
        }
        // Every heading rejected for the timeout: the yaw is wrong, not the
        // magnetometer (a disturbed alignment, say). Turn to the measured
        // heading about NED down and restart the yaw's uncertainty.
        let last = self.fusion.mag_heading.last_accepted_us.unwrap_or(since_us);
        if now.saturating_sub(last) > seconds_to_us(self.cfg.heading_reset_timeout_s) {
            self.rotate_yaw(obs.innovation);
            self.reset_yaw_covariance(obs.variance);
            self.counters.yaw_resets += 1;
            self.fusion.mag_heading.last_accepted_us = Some(now);
        }
    }

    /// Forgets everything the filter knew about its yaw, as EKF2 does when
    /// it resets yaw: the component of the attitude error about NED down,
    /// u = Rᵀ e_D in body axes, is projected out of the covariance (P ← M P
    /// Mᵀ with M = I − u uᵀ on the attitude block), removing its
    /// correlations with every other state, and given the variance `var`.
    /// Without this, measurements correlated with the old yaw (a wind
    /// estimated under it, say) would turn the new one back.
    fn reset_yaw_covariance(&mut self, var: f64) {
        let u = self.x.attitude.inverse() * Vector3::z();
        let m = Matrix3::identity() - u * u.transpose();
        let rows = m * self.p.fixed_rows::<3>(ATT);
        self.p.fixed_rows_mut::<3>(ATT).copy_from(&rows);
        let cols = self.p.fixed_columns::<3>(ATT) * m.transpose();
        self.p.fixed_columns_mut::<3>(ATT).copy_from(&cols);
        let mut block = self.p.fixed_view_mut::<3, 3>(ATT, ATT);
        block += u * u.transpose() * var;
    }

    /// Turns the attitude by `angle` about NED down. The error state is in
    /// body axes, so its covariance is unchanged by the turn.
    fn rotate_yaw(&mut self, angle: f64) {
        let turn = UnitQuaternion::from_axis_angle(&Unit::new_unchecked(Vector3::z()), angle);
        self.x.attitude = turn * self.x.attitude;
    }

    fn fuse_airspeed(&mut self, dp_pa: f64) {
        // Wind is observable only against a ground velocity, so the pitot is
        // fused only while GPS aids the filter; without GPS it would drag the
        // wind to whatever explains the dead-reckoned velocity.
        let now = self.now_us();
        let Some(pressure) = self.pressure_pa else {
            return;
        };
        if !self.running() || !self.gps_aided(now) {
            return;
        }
        // q = ½ρu² cannot tell flow from ahead from flow from behind, and
        // carries nothing at low speed; like EKF2 (EKF2_ARSP_THR) the pitot
        // is used only above a threshold airspeed, where the hull meets the
        // air head on.
        let density = self.air_density(pressure);
        let airspeed = (2.0 * dp_pa.max(0.0) / density).sqrt();
        if airspeed < self.cfg.min_airspeed_m_s {
            return;
        }
        let forward = self.x.attitude * Vector3::x();
        let noise = self.cfg.diff_pressure_noise_pa;
        let last_good = self
            .fusion
            .airspeed
            .last_accepted_us
            .max(self.wind_started_us);
        let stale = last_good
            .is_none_or(|t| now.saturating_sub(t) > seconds_to_us(self.cfg.wind_reset_timeout_s));
        // Start (or, after a run of rejections, restart) the wind's
        // component along the nose where the airspeed puts it, as EKF2's
        // resetWindUsingAirspeed does (it picks the branch with the flow from
        // ahead). EKF2 also takes the flow across the nose as zero, which
        // holds for an aeroplane but not for an airship, which slides
        // sideways through the air as it turns: that component keeps its
        // estimate, its variance reset. Only on a reading well clear of the
        // sensor's noise, so that noise at rest cannot start it.
        if stale {
            if dp_pa < 5.0 * noise {
                return;
            }
            let ahead = forward.xy();
            if ahead.norm() > 1e-3 {
                let ahead = ahead / ahead.norm();
                // forward·(v − w) = airspeed, with w horizontal.
                let along = (forward.dot(&self.x.velocity) - airspeed) / forward.xy().norm();
                self.x.wind += ahead * (along - ahead.dot(&self.x.wind));
            }
            for i in WIND..WIND + 2 {
                self.p.row_mut(i).fill(0.0);
                self.p.column_mut(i).fill(0.0);
                self.p[(i, i)] = self.cfg.initial_wind_std_m_s.powi(2);
            }
            self.wind_started_us = Some(now);
        }
        let u_var = (density * airspeed * self.cfg.airspeed_noise_m_s).powi(2);
        let obs = observations::dynamic_pressure(&self.x, dp_pa, density, noise * noise + u_var);
        let wind = Vector3::new(self.x.wind.x, self.x.wind.y, 0.0);
        if forward.dot(&(self.x.velocity - wind)) <= 0.0 {
            return;
        }
        let ratio = self.test_ratio(&obs, self.cfg.airspeed_gate);
        if self.fusion.airspeed.record(ratio, now) {
            self.fuse(&obs);
        }
    }

    fn gps_checked(&self, now: u64) -> bool {
        self.gps_good_since_us
            .is_some_and(|t| now.saturating_sub(t) >= seconds_to_us(self.cfg.gps_check_time_s))
    }

    fn gps_aided(&self, now: u64) -> bool {
        self.fusion
            .gps_position
            .accepted_within(now, seconds_to_us(self.cfg.dead_reckoning_timeout_s))
    }

    fn gps_noise(&self, gps: &GpsSample) -> (f64, f64) {
        let min = self.cfg.gps_position_noise_min_m;
        (
            gps.eph_m.unwrap_or(min).max(min),
            gps.epv_m.unwrap_or(min).max(min),
        )
    }

    /// The first good fix: the origin of the local frame, the declination
    /// and gravity there, position and velocity reset to the fix and the
    /// barometer's offset measured against its height.
    fn set_origin(&mut self, gps: &GpsSample) {
        let frame = LocalFrame::new(gps.position);
        if let Ok(field) = earth_field(&gps.position, self.cfg.magnetic_date) {
            // The heading was referred to the default declination; turn it to
            // the true one (EKF2 resets yaw the same way when it learns D).
            self.rotate_yaw(field.declination_rad - self.declination_rad);
            self.declination_rad = field.declination_rad;
        }
        self.gravity = normal_gravity(gps.position.lat_rad, gps.position.alt_m);
        self.frame = Some(frame);
        let (sigma_h, sigma_v) = self.gps_noise(gps);
        self.reset_to_gps(&Vector3::zeros(), &gps.velocity_ned, sigma_h, Some(sigma_v));

        let origin_alt = gps.position.alt_m;
        self.origin_alt_m = Some(origin_alt);
        let mut baro_var = sigma_v * sigma_v;
        if let Some(p) = self.pressure_pa {
            self.x.baro_bias = pressure_altitude(p) - (origin_alt - self.x.position.z);
            let sigma_baro = self.cfg.baro_noise_pa / (self.air_density(p) * self.gravity);
            baro_var += sigma_baro * sigma_baro;
        }
        self.p.row_mut(BARO_BIAS).fill(0.0);
        self.p.column_mut(BARO_BIAS).fill(0.0);
        self.p[(BARO_BIAS, BARO_BIAS)] = baro_var;
    }

    /// Sets velocity and horizontal position to a fix (NED, at the delayed
    /// instant), and the height too where `sigma_v` is given, each with its
    /// uncertainty and no correlation to the rest of the state. Returns the
    /// step in p_D (zero where the height is kept).
    fn reset_to_gps(
        &mut self,
        z_pos: &Vector3<f64>,
        z_vel: &Vector3<f64>,
        sigma_h: f64,
        sigma_v: Option<f64>,
    ) -> f64 {
        let now = self.now_us();
        let then = now.saturating_sub(seconds_to_us(self.cfg.gps_delay_s));
        let (p_then, v_then) = self
            .history
            .at(then)
            .unwrap_or((self.x.position, self.x.velocity));
        let mut dp = z_pos - p_then;
        if sigma_v.is_none() {
            dp.z = 0.0;
        }
        let dv = z_vel - v_then;
        self.x.position += dp;
        self.x.velocity += dv;
        self.history.shift(&dp, &dv);
        // The fix is p + e + w: the position takes its error e + w, the
        // wander estimate starts at zero with error −e, so the two are
        // correlated by −σ_e².
        let (_, wander_var) = self.gps_error_split(sigma_h);
        self.x.gps_error = Vector2::zeros();
        self.noise.gps_error_var = wander_var;
        let mut reset = |i: usize, var: f64| {
            self.p.row_mut(i).fill(0.0);
            self.p.column_mut(i).fill(0.0);
            self.p[(i, i)] = var;
        };
        for i in VEL..VEL + 3 {
            reset(i, self.cfg.gps_velocity_noise_m_s.powi(2));
        }
        for axis in 0..2 {
            reset(POS + axis, sigma_h * sigma_h);
            reset(GPS_ERROR + axis, wander_var);
        }
        if let Some(sigma_v) = sigma_v {
            reset(POS + 2, sigma_v * sigma_v);
        }
        for axis in 0..2 {
            self.p[(POS + axis, GPS_ERROR + axis)] = -wander_var;
            self.p[(GPS_ERROR + axis, POS + axis)] = -wander_var;
        }
        // The reset stands for an accepted fix.
        self.fusion.gps_position.last_accepted_us = Some(now);
        self.fusion.gps_velocity.last_accepted_us = Some(now);
        self.fake_hold = None;
        dp.z
    }

    /// Fuses a fix that came `interval_us` after the previous good one.
    fn fuse_gps(&mut self, gps: &GpsSample, frame: &LocalFrame, interval_us: u64) {
        let now = self.now_us();
        let z_pos = frame.geodetic_to_ned(&gps.position);
        let (sigma_h, sigma_v) = self.gps_noise(gps);
        if !self.gps_aided(now) {
            // Back from a loss (or a run of rejections) longer than the
            // dead-reckoning timeout: the estimate has drifted by more than
            // the gate can tell, so start again from the fix, as EKF2 does.
            // The height only if GPS is its reference: the barometer kept it
            // all along (EKF2 resets height to its reference sensor alone).
            let height = (self.cfg.height_reference == HeightReference::Gps).then_some(sigma_v);
            let step = self.reset_to_gps(&z_pos, &gps.velocity_ned, sigma_h, height);
            // The barometer has not changed its reading: with h_baro =
            // h_origin − p_D + b_h its offset takes the step, so that it
            // agrees with the new height (EKF2's resetVerticalPositionTo
            // moves its baro bias the same way).
            self.x.baro_bias += step;
            self.counters.gps_resets += 1;
            return;
        }
        let then = now.saturating_sub(seconds_to_us(self.cfg.gps_delay_s));
        let vel_var = self.cfg.gps_velocity_noise_m_s.powi(2);
        // A group that ends in a numerical fault has restarted the filter,
        // and the rest is skipped.
        let velocity = |past: &Past, axis| {
            observations::velocity(&gps.velocity_ned, &past.velocity, axis, vel_var)
        };
        if !self.fuse_gps_group(
            then,
            &[0, 1, 2],
            velocity,
            self.cfg.gps_velocity_gate,
            1.0,
            |f| &mut f.gps_velocity,
        ) {
            return;
        }
        // Gated on eph² (S = H P Hᵀ + eph² counts the wander twice, a
        // looser gate), fused with the white part alone.
        let (white_var, wander_var) = self.gps_error_split(sigma_h);
        self.noise.gps_error_var = wander_var;
        let horizontal = |past: &Past, axis| {
            observations::gps_horizontal(
                &z_pos,
                &past.position,
                &past.gps_error,
                axis,
                sigma_h * sigma_h,
            )
        };
        if !self.fuse_gps_group(
            then,
            &[0, 1],
            horizontal,
            self.cfg.gps_position_gate,
            white_var / (sigma_h * sigma_h),
            |f| &mut f.gps_position,
        ) {
            return;
        }
        let Some(variance_factor) = self.gps_height_variance_factor(interval_us) else {
            return;
        };
        let vertical = |past: &Past, axis| {
            observations::position(&z_pos, &past.position, axis, sigma_v * sigma_v)
        };
        self.fuse_gps_group(
            then,
            &[2],
            vertical,
            self.cfg.gps_position_gate,
            variance_factor,
            |f| &mut f.gps_height,
        );
    }

    /// What a GPS height fix's variance is multiplied by when it is fused,
    /// `interval_us` after the previous good fix ("Height" in the module's
    /// documentation): 1 with GPS as the reference; with the barometer,
    /// 2τ/Δt, so that the fixes of a time T together weigh as the T/2τ
    /// independent ones the receiver's correlated error allows, but never
    /// below 1, where fixes lie further apart than the error's memory. `None`
    /// for a fix at the instant of the previous one, which adds nothing.
    fn gps_height_variance_factor(&self, interval_us: u64) -> Option<f64> {
        match self.cfg.height_reference {
            HeightReference::Gps => Some(1.0),
            HeightReference::Baro if interval_us == 0 => None,
            HeightReference::Baro => {
                let dt = interval_us as f64 * 1e-6;
                Some((2.0 * self.cfg.gps_correlation_s / dt).max(1.0))
            }
        }
    }

    /// The horizontal accuracy `eph_m` split into the variances of its white
    /// part and of the wander δe: σ_w = min(`gps_white_noise_m`, eph), and
    /// eph² − σ_w².
    fn gps_error_split(&self, eph_m: f64) -> (f64, f64) {
        let white = self.cfg.gps_white_noise_m.min(eph_m).powi(2);
        (white, eph_m * eph_m - white)
    }

    /// Gates the components `axes` of a GPS measurement together on their
    /// largest test ratio, then fuses them one by one, each against the
    /// past state as corrected by the ones before and with the model's
    /// variance times `variance_factor` (the gate takes it as it is).
    /// Returns false if a numerical fault restarted the filter.
    fn fuse_gps_group(
        &mut self,
        then_us: u64,
        axes: &[usize],
        model: impl Fn(&Past, usize) -> Scalar,
        gate: f64,
        variance_factor: f64,
        status: impl Fn(&mut Fusion) -> &mut FusionStatus,
    ) -> bool {
        let past = |h: &History, x: &NominalState| {
            let (position, velocity) = h.at(then_us).unwrap_or((x.position, x.velocity));
            Past {
                position,
                velocity,
                gps_error: x.gps_error,
            }
        };
        let mut ratio: f64 = 0.0;
        for &axis in axes {
            let obs = model(&past(&self.history, &self.x), axis);
            ratio = ratio.max(self.test_ratio(&obs, gate));
        }
        let now = self.now_us();
        if !status(&mut self.fusion).record(ratio, now) {
            return true;
        }
        axes.iter().all(|&axis| {
            let mut obs = model(&past(&self.history, &self.x), axis);
            obs.variance *= variance_factor;
            self.fuse(&obs)
        })
    }

    /// Without GPS for longer than the dead-reckoning timeout (or before the
    /// first fix), holds the horizontal position with a loose
    /// pseudo-measurement, as EKF2's fake position fusion does, so that
    /// velocity and tilt stay bounded instead of drifting with the biases.
    fn hold_position_without_gps(&mut self) {
        let now = self.now_us();
        if !self.running() || self.gps_aided(now) {
            self.fake_hold = None;
            return;
        }
        let hold = *self.fake_hold.get_or_insert(self.x.position.xy());
        if now.saturating_sub(self.last_fake_us) < FAKE_POSITION_PERIOD_US {
            return;
        }
        self.last_fake_us = now;
        let noise = if self.frame.is_some() {
            self.cfg.fake_position_noise_m
        } else {
            self.cfg.fake_position_noise_before_origin_m
        };
        let var = noise * noise;
        let z = Vector3::new(hold.x, hold.y, 0.0);
        for axis in 0..2 {
            let obs = observations::position(&z, &self.x.position, axis, var);
            if !self.fuse(&obs) {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HilSensorUpdatedFlags;

    /// A level, still vehicle heading north at Zurich: HIL_SENSOR at 250 Hz
    /// with every group in every message.
    fn at_rest(time_usec: u64) -> HIL_SENSOR_DATA {
        HIL_SENSOR_DATA {
            time_usec,
            zacc: -9.806,
            xmag: 0.216,
            ymag: 0.0125,
            zmag: 0.43,
            abs_pressure: 955.0,
            temperature: 15.0,
            fields_updated: HilSensorUpdatedFlags::from_bits_retain(0x1fff),
            ..HIL_SENSOR_DATA::DEFAULT
        }
    }

    fn aligned() -> Estimator {
        let mut e = Estimator::new(EstimatorConfig::default());
        for i in 0..300 {
            e.update_sensor(&at_rest(i * 4_000));
        }
        assert!(e.estimate().aligned);
        e
    }

    #[test]
    fn aligns_at_rest_and_waits_for_gps() {
        let e = aligned();
        let est = e.estimate();
        assert!(est.attitude.angle() < 0.06, "{}", est.attitude.angle());
        assert!(est.health.attitude_ok && est.health.mag_ok && est.health.baro_ok);
        assert!(!est.health.position_ok && !est.health.healthy && est.global.is_none());
    }

    #[test]
    fn non_finite_fields_never_reach_the_state() {
        let mut e = aligned();
        let before = e.estimate();
        let t = 300 * 4_000;
        let mut m = at_rest(t);
        m.xgyro = f32::NAN;
        m.zmag = f32::INFINITY;
        m.abs_pressure = f32::NAN;
        m.diff_pressure = f32::NEG_INFINITY;
        m.temperature = f32::NAN;
        e.update_sensor(&m);
        let after = e.estimate();
        assert_eq!(after.counters.rejected_sensor_groups, 5);
        assert_eq!(after.attitude, before.attitude);
        assert_eq!(after.time_us, before.time_us);
        // The next good sample carries on.
        e.update_sensor(&at_rest(t + 4_000));
        assert!(e.estimate().time_us == t + 4_000 && e.estimate().aligned);
    }

    #[test]
    fn repeated_time_stamps_are_skipped_and_a_long_gap_restarts() {
        let mut e = aligned();
        let t = 299 * 4_000;
        e.update_sensor(&at_rest(t));
        assert_eq!(e.estimate().counters.imu_time_faults, 1);
        e.update_sensor(&at_rest(t + 2_000_000));
        let est = e.estimate();
        assert!(!est.aligned && est.counters.filter_resets == 1);
    }

    #[test]
    fn a_short_gap_is_bridged() {
        let mut e = aligned();
        let before = e.estimate();
        // 25 samples (100 ms) lost, then one with the IMU alone.
        let mut m = at_rest(299 * 4_000 + 100_000);
        m.fields_updated = HilSensorUpdatedFlags::from_bits_retain(0x3f);
        e.update_sensor(&m);
        let after = e.estimate();
        assert!(after.aligned && after.counters.filter_resets == 0);
        assert!(after.attitude.angle_to(&before.attitude) < 1e-3);
        assert!((after.velocity_ned - before.velocity_ned).norm() < 0.01);
        // The uncertainty grew with the time bridged (vertically, where no
        // position hold pulls it back).
        assert!(after.position_std_m.z > before.position_std_m.z);
    }

    #[test]
    fn a_yaw_reset_forgets_the_yaw_and_only_the_yaw() {
        let mut e = aligned();
        let tilted = UnitQuaternion::from_euler_angles(0.2, -0.1, 1.0);
        e.x.attitude = tilted;
        // Correlate everything with everything.
        let a = Covariance::from_fn(|i, j| (((i * 7 + j * 5) % 11) as f64 - 5.0) * 0.01);
        e.p = a * a.transpose() + Covariance::identity() * 1e-3;
        let (p0, u) = (e.p, tilted.inverse() * Vector3::z());
        e.reset_yaw_covariance(0.25);
        let mut yaw = ErrorVector::zeros();
        yaw.fixed_rows_mut::<3>(ATT).copy_from(&u);
        assert!((yaw.dot(&(e.p * yaw)) - 0.25).abs() < 1e-12);
        // No correlation of the yaw with any other direction…
        let py = e.p * yaw - yaw * 0.25;
        assert!(py.norm() < 1e-12, "{py}");
        // …and everything else as it was.
        let tilt = u.cross(&Vector3::x()).normalize();
        let mut t = ErrorVector::zeros();
        t.fixed_rows_mut::<3>(ATT).copy_from(&tilt);
        assert!((t.dot(&(e.p * t)) - t.dot(&(p0 * t))).abs() < 1e-12);
        assert_eq!(
            e.p.fixed_view::<15, 15>(VEL, VEL),
            p0.fixed_view::<15, 15>(VEL, VEL)
        );
    }

    /// Reset to a fix of accuracy eph, the position takes the fix's whole
    /// error and the wander starts at zero correlated with it by −σ_e², so
    /// that what the next fix reads, p + e, is known to the white part
    /// alone: eph² + σ_e² − 2σ_e² = σ_w².
    #[test]
    fn a_reset_to_gps_leaves_the_fixes_reading_known_to_its_white_part() {
        let mut e = aligned();
        let eph = 0.51;
        e.reset_to_gps(&Vector3::zeros(), &Vector3::zeros(), eph, None);
        let (white, wander) = e.gps_error_split(eph);
        assert!((white - 0.01).abs() < 1e-15 && (wander - (eph * eph - 0.01)).abs() < 1e-15);
        for axis in 0..2 {
            let obs = observations::gps_horizontal(
                &Vector3::zeros(),
                &e.x.position,
                &e.x.gps_error,
                axis,
                0.0,
            );
            let s = covariance::innovation_variance(&e.p, &obs.h, 0.0);
            assert!((s - white).abs() < 1e-12, "{s}");
            assert!((e.p[(POS + axis, POS + axis)] - eph * eph).abs() < 1e-15);
        }
    }

    #[test]
    fn the_simulator_reset_bit_restarts() {
        let mut e = aligned();
        let mut m = at_rest(300 * 4_000);
        m.fields_updated |= HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_RESET;
        e.update_sensor(&m);
        assert!(!e.estimate().aligned);
        assert_eq!(e.estimate().counters.filter_resets, 1);
    }

    #[test]
    fn gps_of_poor_quality_sets_no_origin() {
        let mut e = aligned();
        let fix = HIL_GPS_DATA {
            lat: 473_977_420,
            lon: 85_455_940,
            alt: 488_000,
            eph: 500,
            epv: 300,
            fix_type: 3,
            satellites_visible: 12,
            ..HIL_GPS_DATA::DEFAULT
        };
        for i in 300..3_000 {
            e.update_sensor(&at_rest(i * 4_000));
            if i % 25 == 0 {
                e.update_gps(&fix);
            }
        }
        let est = e.estimate();
        assert!(est.origin.is_none() && !est.health.gps_ok);
    }
}

/// The height reference, with a vehicle standing still at Zurich whose
/// barometer or GPS height moves while it does not.
#[cfg(test)]
mod height_tests {
    use super::*;
    use mavlink::dialects::common::HilSensorUpdatedFlags;

    const HOME_ALT_M: f64 = 488.0;
    /// Long enough for the offset's variance to come near its steady state:
    /// with the barometer as the reference its time constant is about 17
    /// minutes ("Height" in the module's documentation).
    const SETTLE_S: f64 = 1_800.0;

    fn with_reference(height_reference: HeightReference) -> Estimator {
        Estimator::new(EstimatorConfig {
            height_reference,
            ..EstimatorConfig::default()
        })
    }

    /// Still at home from `from_s` to `to_s`: HIL_SENSOR every 10 ms with
    /// the barometer reading `baro_high_m(t)` above the true height, and a
    /// good fix (epv 0.8 m) every 100 ms `gps_high_m(t)` above it, or none
    /// where that is `None`.
    fn stay(
        e: &mut Estimator,
        (from_s, to_s): (f64, f64),
        baro_high_m: impl Fn(f64) -> f64,
        gps_high_m: impl Fn(f64) -> Option<f64>,
    ) {
        let step_us = 10_000;
        let first = (from_s * 1e6) as u64 / step_us;
        let last = (to_s * 1e6) as u64 / step_us;
        for i in first..last {
            let time_usec = i * step_us;
            let t = time_usec as f64 * 1e-6;
            let pressure = isa(HOME_ALT_M + baro_high_m(t), 0.0).pressure_pa;
            e.update_sensor(&HIL_SENSOR_DATA {
                time_usec,
                zacc: -9.806,
                xmag: 0.216,
                ymag: 0.0125,
                zmag: 0.43,
                abs_pressure: (pressure / 100.0) as f32,
                temperature: 15.0,
                fields_updated: HilSensorUpdatedFlags::from_bits_retain(0x1fff),
                ..HIL_SENSOR_DATA::DEFAULT
            });
            if i % 10 == 0
                && let Some(high) = gps_high_m(t)
            {
                e.update_gps(&HIL_GPS_DATA {
                    lat: 473_977_420,
                    lon: 85_455_940,
                    alt: ((HOME_ALT_M + high) * 1000.0).round() as i32,
                    eph: 80,
                    epv: 80,
                    fix_type: 3,
                    satellites_visible: 12,
                    ..HIL_GPS_DATA::DEFAULT
                });
            }
        }
    }

    fn altitude(e: &Estimator) -> f64 {
        e.estimate().global.expect("an origin").alt_msl_m
    }

    /// GPS height wandering 3 m up over a minute and staying there for
    /// another, as the receiver's error does, while the barometer says the
    /// vehicle has not moved: the height follows it with GPS as the
    /// reference and hardly moves with the barometer.
    #[test]
    fn gps_wander_moves_the_height_only_with_gps_as_the_reference() {
        let wander = |t: f64| Some(3.0 * ((t - SETTLE_S) / 60.0).clamp(0.0, 1.0));
        let moved = |reference| {
            let mut e = with_reference(reference);
            stay(&mut e, (0.0, SETTLE_S), |_| 0.0, |_| Some(0.0));
            let before = altitude(&e);
            let mut farthest: f64 = 0.0;
            for s in 0..120 {
                let t = SETTLE_S + f64::from(s);
                stay(&mut e, (t, t + 1.0), |_| 0.0, wander);
                farthest = farthest.max((altitude(&e) - before).abs());
            }
            farthest
        };
        let (baro, gps) = (moved(HeightReference::Baro), moved(HeightReference::Gps));
        assert!(baro < 0.3, "baro reference: {baro} m");
        assert!(gps > 2.4, "GPS reference: {gps} m");
    }

    /// The barometer drifting 2 m high over ten minutes (the weather, about
    /// 0.2 hPa) while GPS stays right: with the barometer as the reference
    /// the height first follows it, and GPS takes the drift back out over
    /// the following tens of minutes, into the offset.
    #[test]
    fn gps_corrects_a_slow_baro_drift_with_the_baro_as_the_reference() {
        let mut e = with_reference(HeightReference::Baro);
        let drift = |t: f64| 2.0 * ((t - 60.0) / 600.0).clamp(0.0, 1.0);
        stay(&mut e, (0.0, 60.0), drift, |_| Some(0.0));
        // The origin took its altitude from GPS.
        assert!((altitude(&e) - HOME_ALT_M).abs() < 0.1, "{}", altitude(&e));
        stay(&mut e, (60.0, 660.0), drift, |_| Some(0.0));
        let after_drift = altitude(&e) - HOME_ALT_M;
        stay(&mut e, (660.0, 3_600.0), drift, |_| Some(0.0));
        let after_hour = altitude(&e) - HOME_ALT_M;
        let est = e.estimate();
        assert!(after_drift > 0.5, "{after_drift} m");
        assert!(after_hour.abs() < 0.2, "{after_hour} m");
        assert!(
            (est.baro_bias_m - drift(3_600.0)).abs() < 0.2,
            "{}",
            est.baro_bias_m
        );
        assert!(est.fusion.gps_height.rejected == 0);
    }

    /// Weighted as little as it is, a fix is still gated on the receiver's
    /// own accuracy: a height 10 m off (12.5 epv) is rejected and counted.
    #[test]
    fn a_gps_height_jump_is_rejected_with_the_baro_as_the_reference() {
        let mut e = with_reference(HeightReference::Baro);
        stay(&mut e, (0.0, 60.0), |_| 0.0, |_| Some(0.0));
        let before = e.estimate().fusion.gps_height;
        let jump = |t: f64| {
            Some(if (60.0..60.05).contains(&t) {
                10.0
            } else {
                0.0
            })
        };
        stay(&mut e, (60.0, 60.1), |_| 0.0, jump);
        let after = e.estimate().fusion.gps_height;
        assert_eq!(after.rejected, before.rejected + 1);
        assert!(after.test_ratio > 1.0, "{}", after.test_ratio);
        stay(&mut e, (60.1, 61.0), |_| 0.0, |_| Some(0.0));
        assert!(e.estimate().fusion.gps_height.test_ratio < 1.0);
    }

    /// Back from a GPS loss longer than the dead-reckoning timeout, position
    /// is reset to the fix, and the height too only with GPS as the
    /// reference: with the barometer it kept the height meanwhile.
    #[test]
    fn after_a_gps_loss_the_height_is_reset_only_to_its_reference() {
        let reset_by = |reference| {
            let mut e = with_reference(reference);
            stay(&mut e, (0.0, 60.0), |_| 0.0, |_| Some(0.0));
            let before = altitude(&e);
            stay(&mut e, (60.0, 70.0), |_| 0.0, |_| None);
            stay(&mut e, (70.0, 71.0), |_| 0.0, |_| Some(3.0));
            assert_eq!(e.estimate().counters.gps_resets, 1);
            altitude(&e) - before
        };
        let (baro, gps) = (
            reset_by(HeightReference::Baro),
            reset_by(HeightReference::Gps),
        );
        assert!(baro.abs() < 0.1, "baro reference: {baro} m");
        assert!((gps - 3.0).abs() < 0.1, "GPS reference: {gps} m");
    }
}

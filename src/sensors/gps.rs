//! GNSS receiver: the WGS-84 position and the NED velocity of the antenna on
//! the deformed hull, a Gauss–Markov position error with white noise on top,
//! velocity noise, a latency, and the fix quality the receiver reports.
//!
//! The accuracy reported is the 1-σ of the errors made: eph is the standard
//! deviation of each horizontal axis, epv that of the vertical,
//! √(σ_GM² + σ_white²) — the model file's `horizontal_error_m` /
//! `vertical_error_m` (defaults 0.5 m, 0.8 m) and `white_noise_m` (0.1 m).
//! Per axis because that is how PX4 reads eph: EKF2 fuses the north and the
//! east position each with the variance max(eph, EKF2_GPS_P_NOISE)²
//! (`src/modules/ekf2/EKF/aid_sources/gnss/gps_control.cpp`); the radial
//! error's RMS is √2 eph. The Gauss–Markov part has the correlation time
//! `correlation_s` (default 60 s, Gazebo's GPS plugin's): the error drifts
//! over a minute and peaks of 3σ within half an hour are expected, while its
//! RMS over 30 minutes is within 20 % of eph and epv
//! (`tests/sensors_at_rest.rs`; the RMS over T = 30 min has a relative
//! standard deviation of √(τ/2T) ≈ 13 % vertically, 9 % over the two
//! horizontal axes).

use std::collections::VecDeque;

use nalgebra::Vector3;
use rand::Rng;

use super::noise::{GaussMarkov, normal3};
use crate::config::GpsSpec;
use crate::environment::geodesy::LocalFrame;
use crate::physics::kinematics::PointKinematics;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsSample {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Height; the simulator's home altitude is AMSL and the ellipsoid is
    /// taken at mean sea level.
    pub alt_m: f64,
    pub velocity_ned: Vector3<f64>,
    pub eph_m: f64,
    pub epv_m: f64,
    /// 0–1 no fix, 3 3-D fix (GPS_FIX_TYPE).
    pub fix_type: u8,
    pub satellites: u8,
}

/// What is wrong with the receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GpsFault {
    /// No fix: it reports no GPS (fix type 0), no satellites.
    NoGps,
    /// Consistently wrong, as PX4's SITL makes it
    /// (`SimulatorMavlink::handle_message_hil_gps`, `_gps_wrong`): 1° north
    /// and east, 100 m up, the velocity off by (+5, −8, +2) m/s NED.
    Wrong,
}

#[derive(Debug, Clone)]
pub struct Gps {
    spec: GpsSpec,
    error: GaussMarkov,
    /// Samples on their way through the receiver's latency: (ready at µs, sample).
    pending: VecDeque<(u64, GpsSample)>,
}

impl Gps {
    pub fn new(spec: &GpsSpec, rng: &mut impl Rng) -> Self {
        let sigma = Vector3::new(
            spec.horizontal_error_m,
            spec.horizontal_error_m,
            spec.vertical_error_m,
        );
        Self {
            error: GaussMarkov::new(sigma, spec.correlation_s, rng),
            spec: spec.clone(),
            pending: VecDeque::new(),
        }
    }

    /// Takes a fix now (`time_us`); it comes out of the receiver after the
    /// latency ([`Gps::due`]), as a `fault` makes it.
    pub fn take_fix(
        &mut self,
        antenna: &PointKinematics,
        frame: &LocalFrame,
        time_us: u64,
        dt: f64,
        fault: Option<GpsFault>,
        rng: &mut impl Rng,
    ) {
        self.error.advance(dt, rng);
        let white = normal3(rng) * self.spec.white_noise_m;
        let position = antenna.position_ned + self.error.value + white;
        let geo = frame.ned_to_geodetic(&position);
        let (eph, epv) = (
            (self.spec.horizontal_error_m.powi(2) + self.spec.white_noise_m.powi(2)).sqrt(),
            (self.spec.vertical_error_m.powi(2) + self.spec.white_noise_m.powi(2)).sqrt(),
        );
        let fix = GpsSample {
            lat_deg: geo.lat_deg(),
            lon_deg: geo.lon_deg(),
            alt_m: geo.alt_m,
            velocity_ned: antenna.velocity_ned + normal3(rng) * self.spec.velocity_noise_mps,
            eph_m: eph,
            epv_m: epv,
            fix_type: 3,
            satellites: self.spec.satellites,
        };
        let fix = match fault {
            None => fix,
            Some(GpsFault::NoGps) => GpsSample {
                fix_type: 0,
                satellites: 0,
                eph_m: 99.99,
                epv_m: 99.99,
                ..fix
            },
            Some(GpsFault::Wrong) => GpsSample {
                lat_deg: fix.lat_deg + 1.0,
                lon_deg: fix.lon_deg + 1.0,
                alt_m: fix.alt_m + 100.0,
                velocity_ned: fix.velocity_ned + Vector3::new(5.0, -8.0, 2.0),
                ..fix
            },
        };
        let ready = time_us + (self.spec.delay_s * 1e6).round() as u64;
        self.pending.push_back((ready, fix));
    }

    /// The next fix whose latency has passed at `time_us`.
    pub fn due(&mut self, time_us: u64) -> Option<GpsSample> {
        match self.pending.front() {
            Some(&(t, _)) if t <= time_us => self.pending.pop_front().map(|(_, s)| s),
            _ => None,
        }
    }
}

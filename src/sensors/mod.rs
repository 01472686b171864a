//! Sensors (DESIGN §6), taken at their mount points on the deformed hull:
//! the mount-node kinematics (eqs. 22–24) give each sensor what it feels —
//! the IMU the hull's vibration, the GPS antenna the bending.
//!
//! Every IMU period (the lockstep step) [`Sensors::sample`] returns a frame
//! with an IMU sample and, when due at their own rates, magnetometer,
//! barometer, airspeed and GPS samples. All noise comes from the suite's own
//! seeded generator; failures (`crate::failures`) are injected by time window.

pub mod airspeed;
pub mod baro;
pub mod gps;
pub mod imu;
pub mod mag;
pub mod noise;

use nalgebra::Vector3;

use crate::environment::geodesy::{Geodetic, LocalFrame};
use crate::failures::{Failures, SensorKind};
use crate::model::airframe::MountPoint;
use crate::physics::kinematics::{self, Accelerations};
use crate::physics::{Environment, FlightModel, State};
use crate::random::{self, SeededRng};
use baro::{Baro, BaroSample};
use gps::{Gps, GpsFault, GpsSample};
use imu::{Imu, ImuSample};
use mag::Mag;

/// What the sensors measured at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    /// Simulation time of the frame, µs.
    pub time_us: u64,
    pub imu: ImuSample,
    /// Magnetic field, sensor axes, gauss.
    pub mag: Option<Vector3<f64>>,
    pub baro: Option<BaroSample>,
    /// Differential pressure of the pitot, Pa.
    pub airspeed_pa: Option<f64>,
    pub gps: Option<GpsSample>,
}

/// A sensor sampled at its own rate: next time due and period, µs.
#[derive(Debug, Clone, Copy)]
struct Schedule {
    next_us: u64,
    period_us: u64,
}

impl Schedule {
    fn new(rate_hz: f64) -> Self {
        Self {
            next_us: 0,
            period_us: (1e6 / rate_hz).round() as u64,
        }
    }

    /// Whether a sample is due at `t`; if so the next one is scheduled.
    fn due(&mut self, t: u64) -> bool {
        if t < self.next_us {
            return false;
        }
        self.next_us = if self.next_us == 0 {
            t + self.period_us
        } else {
            self.next_us + self.period_us
        };
        true
    }
}

/// The sensor suite of one airship and the state of its noise.
#[derive(Debug, Clone)]
pub struct Sensors {
    imu: Imu,
    mag: Mag,
    baro: Baro,
    gps: Gps,
    airspeed_noise_pa: f64,
    schedules: [Schedule; 4],
    last_us: Option<u64>,
    local: LocalFrame,
    home_altitude_m: f64,
    last: Option<SensorFrame>,
    rng: SeededRng,
}

impl Sensors {
    /// The suite of a model with sensors (None for a hull-only model), at
    /// `home`, with the Earth field there (NED, gauss).
    pub fn new(
        model: &FlightModel,
        home: Geodetic,
        field_ned_gauss: Vector3<f64>,
        seed: u64,
    ) -> Option<Self> {
        let mounts = model.reduced.airframe.sensors.as_ref()?;
        let spec = &mounts.spec;
        // A generator of their own, so that the sensors' draws do not shift
        // the wind's sequence for the same seed.
        let mut rng = random::seeded(seed ^ 0x5e45_0a5e_0a5e_0a5e);
        Some(Self {
            imu: Imu::new(&spec.imu, &mut rng),
            mag: Mag::new(&spec.mag, field_ned_gauss, &mut rng),
            baro: Baro::new(&spec.baro),
            gps: Gps::new(&spec.gps, &mut rng),
            airspeed_noise_pa: spec.airspeed.as_ref().map_or(0.0, |a| a.noise_pa),
            schedules: [
                Schedule::new(spec.mag.rate_hz),
                Schedule::new(spec.baro.rate_hz),
                Schedule::new(spec.gps.rate_hz),
                Schedule::new(spec.imu.rate_hz),
            ],
            last_us: None,
            home_altitude_m: home.alt_m,
            local: LocalFrame::new(home),
            last: None,
            rng,
        })
    }

    /// IMU period, µs (the lockstep step).
    pub fn imu_period_us(&self) -> u64 {
        self.schedules[3].period_us
    }

    /// Samples the sensors at time `time_us` (call once per IMU period) from
    /// the state and its accelerations, with the failures active then.
    pub fn sample(
        &mut self,
        model: &FlightModel,
        state: &State,
        acc: &Accelerations,
        env: &Environment,
        failures: &Failures,
        time_us: u64,
    ) -> SensorFrame {
        let mounts = model
            .reduced
            .airframe
            .sensors
            .as_ref()
            .expect("a suite has mounts");
        let t = time_us as f64 * 1e-6;
        let dt = self
            .last_us
            .map_or(self.imu_period_us(), |l| time_us.saturating_sub(l).max(1))
            as f64
            * 1e-6;
        self.last_us = Some(time_us);
        let at = |m: &MountPoint| kinematics::point(state, acc, m);
        let rng = &mut self.rng;
        let period = |s: &Schedule| s.period_us as f64 * 1e-6;

        // The accelerometer measures a − g of the world simulated: without
        // gravity (a vacuum or zero-g scenario) there is none to subtract.
        let g = if env.gravity { env.g } else { 0.0 };
        let imu = self.imu.sample(&at(&mounts.imu), g, dt, rng);
        let mag = self.schedules[0].due(time_us).then(|| {
            self.mag
                .sample(&at(&mounts.mag), period(&self.schedules[0]), rng)
        });
        let baro = self.schedules[1].due(time_us).then(|| {
            let altitude = self.home_altitude_m - at(&mounts.baro).position_ned.z;
            self.baro.sample(
                altitude,
                env.temperature_offset_k,
                period(&self.schedules[1]),
                rng,
            )
        });
        // The pitot is read with the magnetometer, as PX4's simulators do.
        // Blocked (wrong), its pressure ramps down to 30 % over a second
        // (PX4 `SimulatorMavlink::update_sensors`, `blockage_fraction`).
        let blockage = failures
            .wrong_since(SensorKind::Airspeed, t)
            .map_or(1.0, |since| (1.0 - (t - since)).clamp(0.3, 1.0));
        let airspeed_pa = mag.and(mounts.airspeed.as_ref()).map(|(mount, axis)| {
            let m = at(mount);
            blockage
                * airspeed::sample(
                    &m,
                    axis,
                    &state.wind,
                    env.air_density(m.position_ned.z),
                    self.airspeed_noise_pa,
                    rng,
                )
        });
        if self.schedules[2].due(time_us) {
            let fault = if failures.gps_lost(t) {
                Some(GpsFault::NoGps)
            } else if failures.wrong_since(SensorKind::Gps, t).is_some() {
                Some(GpsFault::Wrong)
            } else {
                None
            };
            self.gps.take_fix(
                &at(&mounts.gps),
                &self.local,
                time_us,
                period(&self.schedules[2]),
                fault,
                rng,
            );
        }
        let mut frame = SensorFrame {
            time_us,
            imu,
            mag,
            baro,
            airspeed_pa,
            gps: self.gps.due(time_us),
        };

        // A stuck sensor repeats its last sample whenever it would give a new one.
        if let Some(last) = &self.last {
            let stuck = |k| failures.stuck(k, t);
            if stuck(SensorKind::Accel) {
                frame.imu.accel = last.imu.accel;
            }
            if stuck(SensorKind::Gyro) {
                frame.imu.gyro = last.imu.gyro;
            }
            fn hold<T: Copy>(new: &mut Option<T>, old: Option<T>, stuck: bool) {
                if stuck && new.is_some() {
                    *new = old.or(*new);
                }
            }
            hold(&mut frame.mag, last.mag, stuck(SensorKind::Mag));
            hold(&mut frame.baro, last.baro, stuck(SensorKind::Baro));
            hold(
                &mut frame.airspeed_pa,
                last.airspeed_pa,
                stuck(SensorKind::Airspeed),
            );
            hold(&mut frame.gps, last.gps, stuck(SensorKind::Gps));
        }
        // A sensor switched off gives nothing (the GPS reports it has none,
        // above).
        let off = |k| failures.off(k, t);
        if off(SensorKind::Mag) {
            frame.mag = None;
        }
        if off(SensorKind::Baro) {
            frame.baro = None;
        }
        if off(SensorKind::Airspeed) {
            frame.airspeed_pa = None;
        }
        // Remember the latest sample of each sensor.
        let old = self.last.take();
        let old = old.as_ref();
        self.last = Some(SensorFrame {
            time_us,
            imu: frame.imu,
            mag: frame.mag.or_else(|| old.and_then(|p| p.mag)),
            baro: frame.baro.or_else(|| old.and_then(|p| p.baro)),
            airspeed_pa: frame
                .airspeed_pa
                .or_else(|| old.and_then(|p| p.airspeed_pa)),
            gps: frame.gps.or_else(|| old.and_then(|p| p.gps)),
        });
        frame
    }
}

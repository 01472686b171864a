//! PX4's vibration metrics of the IMU (`VehicleIMU`, `vehicle_imu.cpp`,
//! reported in VIBRATION as `VIBRATION.hpp` documents): each a first-order
//! filter (0.99 old, 0.01 new, once per IMU sample) of
//! - the coning: |Δθ × Δθ_prev|, rad²;
//! - the gyro's high-frequency vibration: |Δθ − Δθ_prev|, rad;
//! - the accelerometer's: |Δv − Δv_prev|, m/s;
//!
//! with Δθ and Δv the sample's angle and velocity increments (rate and
//! specific force times the sample interval).

use nalgebra::Vector3;

/// Weight of the newest sample in each metric (PX4: 0.01).
const NEW: f64 = 0.01;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Vibration {
    pub coning: f64,
    pub gyro: f64,
    pub accel: f64,
    previous: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl Vibration {
    /// One IMU sample: body rates (rad/s) and specific force (m/s²) over
    /// `dt` seconds.
    pub fn sample(&mut self, gyro: Vector3<f64>, accel: Vector3<f64>, dt: f64) {
        let (angle, velocity) = (gyro * dt, accel * dt);
        if let Some((angle_prev, velocity_prev)) = self.previous {
            let filter = |metric: &mut f64, value: f64| *metric += NEW * (value - *metric);
            filter(&mut self.coning, angle.cross(&angle_prev).norm());
            filter(&mut self.gyro, (angle - angle_prev).norm());
            filter(&mut self.accel, (velocity - velocity_prev).norm());
        }
        self.previous = Some((angle, velocity));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn still_is_zero_and_a_shaking_accelerometer_is_seen() {
        let mut v = Vibration::default();
        let g = Vector3::new(0.0, 0.0, -9.81);
        for _ in 0..1000 {
            v.sample(Vector3::zeros(), g, 0.004);
        }
        assert_eq!((v.coning, v.gyro, v.accel), (0.0, 0.0, 0.0));
        // ±1 m/s² alternating each sample: |Δv − Δv_prev| = 2 · 0.004 m/s,
        // which the filter approaches.
        for i in 0..2000 {
            let s = if i % 2 == 0 { 1.0 } else { -1.0 };
            v.sample(Vector3::zeros(), g + Vector3::new(s, 0.0, 0.0), 0.004);
        }
        assert!((v.accel - 0.008).abs() < 1e-6, "{}", v.accel);
        assert_eq!(v.gyro, 0.0);
        // Two rates at right angles: the coning metric sees their cross product.
        for i in 0..2000 {
            let w = if i % 2 == 0 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            v.sample(w, g, 0.004);
        }
        assert!((v.coning - 0.004 * 0.004).abs() < 1e-9, "{}", v.coning);
    }
}

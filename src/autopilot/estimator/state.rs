//! The nominal state and the layout of the error state (Solà, "Quaternion
//! kinematics for the error-state Kalman filter", 2017, §5.2): the filter
//! estimates a small error δx around the nominal x and folds it back in
//! after every correction.
//!
//! Error state, 20 components:
//!
//! | index | symbol | meaning |
//! | --- | --- | --- |
//! | 0–2 | δθ | attitude error, local (body) axes: R_true = R Exp(δθ) |
//! | 3–5 | δv | velocity, NED, m/s |
//! | 6–8 | δp | position, NED from the origin, m |
//! | 9–11 | δb_g | gyro bias, body, rad/s |
//! | 12–14 | δb_a | accelerometer bias, body, m/s² |
//! | 15–16 | δw | horizontal wind, north and east, m/s |
//! | 17 | δb_h | barometric height offset, m |
//! | 18–19 | δe | the GPS receiver's slow position error, north and east, m |

use nalgebra::{SVector, UnitQuaternion, Vector2, Vector3};

pub(super) const ATT: usize = 0;
pub(super) const VEL: usize = 3;
pub(super) const POS: usize = 6;
pub(super) const GYRO_BIAS: usize = 9;
pub(super) const ACCEL_BIAS: usize = 12;
pub(super) const WIND: usize = 15;
pub(super) const BARO_BIAS: usize = 17;
pub(super) const GPS_ERROR: usize = 18;
/// Size of the error state.
pub(super) const N: usize = 20;

pub(super) type ErrorVector = SVector<f64, N>;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct NominalState {
    /// Body (FRD) to NED.
    pub attitude: UnitQuaternion<f64>,
    pub velocity: Vector3<f64>,
    pub position: Vector3<f64>,
    pub gyro_bias: Vector3<f64>,
    pub accel_bias: Vector3<f64>,
    /// Air mass velocity over the ground, north and east, m/s.
    pub wind: Vector2<f64>,
    /// Barometric height minus true height above mean sea level, m.
    pub baro_bias: f64,
    /// The receiver's wandering horizontal error: a fix reads the antenna's
    /// position plus this plus white noise.
    pub gps_error: Vector2<f64>,
}

impl NominalState {
    /// At rest at the origin with the given attitude and no biases.
    pub fn at_rest(attitude: UnitQuaternion<f64>) -> Self {
        Self {
            attitude,
            velocity: Vector3::zeros(),
            position: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
            wind: Vector2::zeros(),
            baro_bias: 0.0,
            gps_error: Vector2::zeros(),
        }
    }

    /// Folds an estimated error into the nominal state (Solà §6.2): the
    /// attitude by right-multiplying the quaternion of δθ (local error),
    /// everything else by addition.
    pub fn inject(&mut self, dx: &ErrorVector) {
        let dtheta: Vector3<f64> = dx.fixed_rows::<3>(ATT).into_owned();
        self.attitude *= UnitQuaternion::from_scaled_axis(dtheta);
        self.velocity += dx.fixed_rows::<3>(VEL);
        self.position += dx.fixed_rows::<3>(POS);
        self.gyro_bias += dx.fixed_rows::<3>(GYRO_BIAS);
        self.accel_bias += dx.fixed_rows::<3>(ACCEL_BIAS);
        self.wind += dx.fixed_rows::<2>(WIND);
        self.baro_bias += dx[BARO_BIAS];
        self.gps_error += dx.fixed_rows::<2>(GPS_ERROR);
    }

    pub fn is_finite(&self) -> bool {
        self.attitude.coords.iter().all(|c| c.is_finite())
            && self.velocity.iter().all(|c| c.is_finite())
            && self.position.iter().all(|c| c.is_finite())
            && self.gyro_bias.iter().all(|c| c.is_finite())
            && self.accel_bias.iter().all(|c| c.is_finite())
            && self.wind.iter().all(|c| c.is_finite())
            && self.baro_bias.is_finite()
            && self.gps_error.iter().all(|c| c.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn injection_rotates_in_the_body_axes() {
        let yaw90 = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let mut x = NominalState::at_rest(yaw90);
        let mut dx = ErrorVector::zeros();
        // A roll error in the body axes of a ship heading east is a rotation
        // about the east axis in NED.
        dx[ATT] = 0.1;
        dx[POS + 2] = -2.0;
        dx[WIND + 1] = 3.0;
        dx[BARO_BIAS] = 0.5;
        dx[GPS_ERROR] = -0.3;
        x.inject(&dx);
        let east = Vector3::new(0.0, 1.0, 0.0);
        let expected = UnitQuaternion::from_scaled_axis(east * 0.1) * yaw90;
        assert!(x.attitude.angle_to(&expected) < 1e-12);
        assert_eq!(x.position.z, -2.0);
        assert_eq!(x.wind, Vector2::new(0.0, 3.0));
        assert_eq!(x.baro_bias, 0.5);
        assert_eq!(x.gps_error, Vector2::new(-0.3, 0.0));
        assert!(x.is_finite());
    }
}

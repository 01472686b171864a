//! Prediction from the IMU: the nominal state integrated through one IMU
//! interval and the error covariance carried along with it (Solà 2017,
//! §5.4, "System kinematics in discrete time", with local angular errors).
//!
//! The IMU reports instantaneous samples, so the rate and specific force over
//! an interval are taken as the trapezoid of its two ends; position then
//! follows from the trapezoid of the velocities. That is second-order
//! accurate, which at 250 Hz leaves integration error far below the sensor
//! noise. The Earth's rotation (7.3e-5 rad/s) and the Coriolis term (under
//! 1e-3 m/s² at airship speeds) are below the gyro and accelerometer noise
//! and are left out, as the local frame is treated as inertial.

use nalgebra::{Matrix3, SMatrix, Vector3};

use super::messages::ImuSample;
use super::state::{
    ACCEL_BIAS, ATT, BARO_BIAS, ErrorVector, GPS_ERROR, GYRO_BIAS, N, NominalState, POS, VEL, WIND,
};

pub(super) type Covariance = SMatrix<f64, N, N>;

/// Continuous-time noise densities of the process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ProcessNoise {
    /// Gyro white noise, rad/s/√Hz.
    pub gyro: f64,
    /// Accelerometer white noise, m/s²/√Hz.
    pub accel: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    pub gyro_bias: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias: f64,
    /// Wind random walk, m/s²/√Hz.
    pub wind: f64,
    /// Barometric offset random walk, m/s/√Hz.
    pub baro_bias: f64,
    /// The receiver's horizontal error, a first-order Gauss–Markov process
    /// (the simulator's, `sensors::gps`): its stationary variance, m², and
    /// correlation time, s.
    pub gps_error_var: f64,
    pub gps_correlation_s: f64,
}

/// Advances the nominal state and the error covariance from `prev` to `now`
/// over `dt` seconds, with gravity `gravity` m/s² along NED down.
pub(super) fn propagate(
    x: &mut NominalState,
    p: &mut Covariance,
    prev: &ImuSample,
    now: &ImuSample,
    dt: f64,
    gravity: f64,
    noise: &ProcessNoise,
) {
    let g = Vector3::new(0.0, 0.0, gravity);
    let rate = 0.5 * (prev.gyro + now.gyro) - x.gyro_bias;
    let f_prev = prev.accel - x.accel_bias;
    let f_now = now.accel - x.accel_bias;
    let r0 = x.attitude.to_rotation_matrix().into_inner();

    // Error-state transition, taken about the state at the start of the
    // interval (Solà §5.4.3).
    let f_mean = 0.5 * (f_prev + f_now);
    // e ← a e over dt, a = exp(−dt/τ); the driving noise keeps its variance
    // at σ², adding σ²(1 − a²) per step (the exact discretisation).
    let gps_decay = if noise.gps_correlation_s > 0.0 {
        (-dt / noise.gps_correlation_s).exp()
    } else {
        0.0
    };
    let blocks = Transition {
        theta_theta: nalgebra::Rotation3::new(-rate * dt).into_inner(),
        v_theta: -r0 * f_mean.cross_matrix() * dt,
        v_accel_bias: -r0 * dt,
        gps_decay,
        dt,
    };

    // Nominal state (Solà §5.4.1).
    x.attitude *= nalgebra::UnitQuaternion::from_scaled_axis(rate * dt);
    let r1 = x.attitude.to_rotation_matrix().into_inner();
    let accel_ned = 0.5 * (r0 * f_prev + r1 * f_now) + g;
    let v0 = x.velocity;
    x.velocity += accel_ned * dt;
    x.position += 0.5 * (v0 + x.velocity) * dt;
    x.gps_error *= gps_decay;

    *p = blocks.apply(p);
    // Process noise (Solà §5.4.3): white noise integrates to a variance of
    // density² · dt per step, and so do the random walks of the biases.
    let mut q = ErrorVector::zeros();
    let mut set = |start: usize, len: usize, density: f64| {
        for i in start..start + len {
            q[i] = density * density * dt;
        }
    };
    set(ATT, 3, noise.gyro);
    set(VEL, 3, noise.accel);
    set(GYRO_BIAS, 3, noise.gyro_bias);
    set(ACCEL_BIAS, 3, noise.accel_bias);
    set(WIND, 2, noise.wind);
    set(BARO_BIAS, 1, noise.baro_bias);
    for i in GPS_ERROR..GPS_ERROR + 2 {
        q[i] = noise.gps_error_var * (1.0 - gps_decay * gps_decay);
    }
    for i in 0..N {
        p[(i, i)] += q[i];
    }
}

/// The non-identity blocks of the error-state transition F = I + …:
///
/// ```text
/// δθ ← Exp(−ω dt) δθ − δb_g dt
/// δv ← δv − R [f]× dt δθ − R dt δb_a
/// δp ← δp + δv dt
/// δe ← a δe
/// ```
///
/// F P Fᵀ is formed block by block, in O(N²) instead of two dense O(N³)
/// products, because it runs at the IMU rate.
struct Transition {
    theta_theta: Matrix3<f64>,
    v_theta: Matrix3<f64>,
    v_accel_bias: Matrix3<f64>,
    gps_decay: f64,
    dt: f64,
}

impl Transition {
    fn apply(&self, p: &Covariance) -> Covariance {
        // Rows: B = F P.
        let mut b = *p;
        let rows = |i: usize| p.fixed_rows::<3>(i);
        let theta = self.theta_theta * rows(ATT) - rows(GYRO_BIAS) * self.dt;
        let vel = rows(VEL) + self.v_theta * rows(ATT) + self.v_accel_bias * rows(ACCEL_BIAS);
        let pos = rows(POS) + rows(VEL) * self.dt;
        b.fixed_rows_mut::<3>(ATT).copy_from(&theta);
        b.fixed_rows_mut::<3>(VEL).copy_from(&vel);
        b.fixed_rows_mut::<3>(POS).copy_from(&pos);
        b.fixed_rows_mut::<2>(GPS_ERROR).scale_mut(self.gps_decay);

        // Columns: C = B Fᵀ.
        let mut c = b;
        let cols = |j: usize| b.fixed_columns::<3>(j);
        let theta = cols(ATT) * self.theta_theta.transpose() - cols(GYRO_BIAS) * self.dt;
        let vel = cols(VEL)
            + cols(ATT) * self.v_theta.transpose()
            + cols(ACCEL_BIAS) * self.v_accel_bias.transpose();
        let pos = cols(POS) + cols(VEL) * self.dt;
        c.fixed_columns_mut::<3>(ATT).copy_from(&theta);
        c.fixed_columns_mut::<3>(VEL).copy_from(&vel);
        c.fixed_columns_mut::<3>(POS).copy_from(&pos);
        c.fixed_columns_mut::<2>(GPS_ERROR)
            .scale_mut(self.gps_decay);
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector2};

    fn noise() -> ProcessNoise {
        ProcessNoise {
            gyro: 1e-3,
            accel: 1e-2,
            gyro_bias: 1e-4,
            accel_bias: 1e-3,
            wind: 0.05,
            baro_bias: 1e-3,
            gps_error_var: 0.25,
            gps_correlation_s: 60.0,
        }
    }

    fn dense(t: &Transition) -> Covariance {
        let mut f = Covariance::identity();
        f.fixed_view_mut::<3, 3>(ATT, ATT).copy_from(&t.theta_theta);
        f.fixed_view_mut::<3, 3>(ATT, GYRO_BIAS)
            .copy_from(&(-Matrix3::identity() * t.dt));
        f.fixed_view_mut::<3, 3>(VEL, ATT).copy_from(&t.v_theta);
        f.fixed_view_mut::<3, 3>(VEL, ACCEL_BIAS)
            .copy_from(&t.v_accel_bias);
        f.fixed_view_mut::<3, 3>(POS, VEL)
            .copy_from(&(Matrix3::identity() * t.dt));
        for i in GPS_ERROR..GPS_ERROR + 2 {
            f[(i, i)] = t.gps_decay;
        }
        f
    }

    #[test]
    fn blockwise_product_equals_the_dense_one() {
        let t = Transition {
            theta_theta: nalgebra::Rotation3::new(Vector3::new(0.01, -0.02, 0.03)).into_inner(),
            v_theta: Matrix3::new(0.1, -0.2, 0.3, 0.0, 0.5, -0.1, 0.2, 0.0, 0.4),
            v_accel_bias: Matrix3::new(-0.9, 0.1, 0.0, 0.2, -0.8, 0.1, 0.0, 0.3, -1.0) * 0.004,
            gps_decay: 0.97,
            dt: 0.004,
        };
        let a = Covariance::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 * 0.1);
        let p = a * a.transpose() + Covariance::identity();
        let f = dense(&t);
        let dense = f * p * f.transpose();
        assert!((t.apply(&p) - dense).abs().max() < 1e-12);
    }

    /// The receiver's wander is a stationary Gauss–Markov process: left to
    /// itself its variance stays σ² whatever the step, while its estimate
    /// and its correlation with the rest decay as exp(−t/τ).
    #[test]
    fn the_gps_wander_keeps_its_variance_and_forgets_at_its_correlation_time() {
        let n = noise();
        let mut x = NominalState::at_rest(UnitQuaternion::identity());
        x.gps_error = Vector2::new(1.0, -0.5);
        let mut p = Covariance::identity() * 1e-6;
        for i in GPS_ERROR..GPS_ERROR + 2 {
            p[(i, i)] = n.gps_error_var;
        }
        p[(POS, GPS_ERROR)] = -0.2;
        p[(GPS_ERROR, POS)] = -0.2;
        let still = |i: u64| ImuSample {
            time_us: i * 4_000,
            gyro: Vector3::zeros(),
            accel: Vector3::new(0.0, 0.0, -9.81),
        };
        // 30 s at 250 Hz.
        for i in 1..=7_500 {
            propagate(&mut x, &mut p, &still(i - 1), &still(i), 0.004, 9.81, &n);
        }
        let decay = (-30.0 / n.gps_correlation_s).exp();
        assert!((p[(GPS_ERROR, GPS_ERROR)] - n.gps_error_var).abs() < 1e-12);
        assert!((x.gps_error - Vector2::new(1.0, -0.5) * decay).norm() < 1e-12);
        assert!((p[(POS, GPS_ERROR)] + 0.2 * decay).abs() < 1e-9);
    }

    #[test]
    fn integrates_a_constant_turn_and_acceleration_exactly_enough() {
        // Level, yawing at 0.5 rad/s and accelerating at 1 m/s² along the
        // body's x axis, so the specific force is (1, 0, −g) throughout:
        // integrate 2 s at 250 Hz and compare with the closed form.
        let g = 9.81;
        let (w, a) = (0.5, 1.0);
        let mut x = NominalState::at_rest(UnitQuaternion::identity());
        let mut p = Covariance::identity() * 1e-6;
        let imu = |i: u64| ImuSample {
            time_us: i * 4_000,
            gyro: Vector3::new(0.0, 0.0, w),
            accel: Vector3::new(a, 0.0, -g),
        };
        for i in 1..=500 {
            propagate(&mut x, &mut p, &imu(i - 1), &imu(i), 0.004, g, &noise());
        }
        let t = 2.0_f64;
        let yaw = w * t;
        // v = ∫ a (cos wt, sin wt) dt.
        let v = Vector3::new(a * yaw.sin() / w, a * (1.0 - yaw.cos()) / w, 0.0);
        // p = ∫ v dt.
        let pos = Vector3::new(
            a * (1.0 - yaw.cos()) / (w * w),
            a * (t - yaw.sin() / w) / w,
            0.0,
        );
        assert!((x.attitude.euler_angles().2 - yaw).abs() < 1e-12);
        assert!((x.velocity - v).norm() < 1e-5, "{}", x.velocity - v);
        assert!((x.position - pos).norm() < 1e-5, "{}", x.position - pos);
        assert!((p - p.transpose()).abs().max() < 1e-15);
    }
}

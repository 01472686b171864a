//! Measurement models: for each scalar measurement, the innovation y = z −
//! h(x̂) and the Jacobian row H = ∂h/∂δx with respect to the error state
//! (Solà 2017, §6.1.1), in SI units.

use nalgebra::{Vector2, Vector3};

use super::state::{ATT, BARO_BIAS, ErrorVector, GPS_ERROR, NominalState, POS, VEL, WIND};

/// One scalar measurement, ready for the Kalman update.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scalar {
    pub innovation: f64,
    pub h: ErrorVector,
    /// Measurement noise variance.
    pub variance: f64,
}

fn unit(i: usize, sign: f64) -> ErrorVector {
    let mut h = ErrorVector::zeros();
    h[i] = sign;
    h
}

/// Component `axis` of a NED position measurement `z`, compared with the
/// (possibly past) predicted position `predicted`.
pub(super) fn position(
    z: &Vector3<f64>,
    predicted: &Vector3<f64>,
    axis: usize,
    variance: f64,
) -> Scalar {
    direct(POS + axis, z[axis] - predicted[axis], variance)
}

/// Component `axis` (north or east) of a GPS position fix, which reads the
/// antenna's position plus the receiver's wander `gps_error` (the state δe)
/// plus white noise: H has 1 on both.
pub(super) fn gps_horizontal(
    z: &Vector3<f64>,
    predicted: &Vector3<f64>,
    gps_error: &Vector2<f64>,
    axis: usize,
    variance: f64,
) -> Scalar {
    let mut h = unit(POS + axis, 1.0);
    h[GPS_ERROR + axis] = 1.0;
    Scalar {
        innovation: z[axis] - (predicted[axis] + gps_error[axis]),
        h,
        variance,
    }
}

/// Component `axis` of a NED velocity measurement.
pub(super) fn velocity(
    z: &Vector3<f64>,
    predicted: &Vector3<f64>,
    axis: usize,
    variance: f64,
) -> Scalar {
    direct(VEL + axis, z[axis] - predicted[axis], variance)
}

/// A measurement of one error state itself (H is a unit row).
fn direct(state: usize, innovation: f64, variance: f64) -> Scalar {
    Scalar {
        innovation,
        h: unit(state, 1.0),
        variance,
    }
}

/// Barometric height above mean sea level: h = h_origin − p_D + b_h.
pub(super) fn baro_height(x: &NominalState, origin_alt_m: f64, z_m: f64, variance: f64) -> Scalar {
    let mut h = unit(POS + 2, -1.0);
    h[BARO_BIAS] = 1.0;
    Scalar {
        innovation: z_m - (origin_alt_m - x.position.z + x.baro_bias),
        h,
        variance,
    }
}

/// Heading of the horizontal magnetic field as seen through the estimated
/// attitude, against the declination of the Earth's field, or `None` where
/// the field is too steep to give a heading.
///
/// With m_N = R m_b the predicted heading is ψ_m = atan2(m_N,y, m_N,x) and
/// the true one the declination D; the innovation is D minus the
/// prediction, wrapped. A local attitude error δθ turns the field seen by
/// δφ = R δθ about NED axes, δm_N = δφ × m_N, and with ∂ψ_m/∂m_N = (−m_y,
/// m_x, 0)/|m_h|² the row about NED axes is
///
///   H_φ = (−tan I cos ψ_m, −tan I sin ψ_m, 1),   tan I = m_N,z / |m_h|,
///
/// I the field's inclination (dip), so H_θ = H_φ R. Yaw moves the heading
/// one for one, and a tilt about the field's horizontal direction by tan I
/// times itself: about 2 at Zurich's 63.6°. Without that share (a row e_Dᵀ
/// R, as EKF2's heading fusion `fuseYaw` differentiates its yaw alone) the
/// filter takes each heading as white noise around the yaw, averages a tilt
/// error that changes over minutes into the yaw, and is overconfident of it
/// by a factor of 17 in variance on the simulator. The row is the
/// horizontal-direction part of EKF2's 3-D field model
/// (`predict_mag_body` in `EKF/python/ekf_derivation/derivation.py`, fused
/// by `fuseMag` in `EKF/aid_sources/magnetometer/mag_fusion.cpp`), with the
/// field's direction from the model rather than estimated. Whether the
/// heading may also correct tilt is the caller's choice.
///
/// The noise variance is that of the field's direction, (σ_m / |m_h|)², plus
/// `floor_var` for disturbances that white noise does not describe.
pub(super) fn heading(
    x: &NominalState,
    mag_body: &Vector3<f64>,
    declination_rad: f64,
    mag_noise_var: f64,
    floor_var: f64,
) -> Option<Scalar> {
    /// Below this fraction of the field's magnitude in the horizontal, the
    /// heading is too noisy to use (within ~6° of vertical).
    const MIN_HORIZONTAL_FRACTION: f64 = 0.1;
    let r = x.attitude.to_rotation_matrix().into_inner();
    let m_ned = r * mag_body;
    let horizontal = m_ned.xy().norm();
    if horizontal < MIN_HORIZONTAL_FRACTION * m_ned.norm() || horizontal == 0.0 {
        return None;
    }
    let predicted = m_ned.y.atan2(m_ned.x);
    let tan_dip = m_ned.z / horizontal;
    let (sin, cos) = predicted.sin_cos();
    let h_ned = Vector3::new(-tan_dip * cos, -tan_dip * sin, 1.0);
    let mut h = ErrorVector::zeros();
    h.fixed_rows_mut::<3>(ATT)
        .copy_from(&(r.transpose() * h_ned));
    Some(Scalar {
        innovation: wrap_pi(declination_rad - predicted),
        h,
        variance: mag_noise_var / (horizontal * horizontal) + floor_var,
    })
}

/// Dynamic pressure on a pitot along body x: q = ½ ρ u², u = x_bᵀ Rᵀ (v − w),
/// so ∂q/∂v = ρ u (R e_x)ᵀ and ∂q/∂w = −ρ u (R e_x)ᵀ in the horizontal.
///
/// The attitude's part of the Jacobian (ρ u e_xᵀ [Rᵀ(v − w)]×) is left out
/// on purpose: heading comes from the magnetometer, and letting the pitot
/// turn it would let a wind estimated under an old heading (before a yaw
/// reset, say) drag the new one back. At airship speeds its information on
/// attitude is slight anyway. The measured quantity is fused rather than an
/// airspeed derived from it, so that at low speed (q ≈ 0, common on an
/// airship) the noise stays Gaussian and the Jacobian simply fades out.
pub(super) fn dynamic_pressure(x: &NominalState, z_pa: f64, density: f64, variance: f64) -> Scalar {
    let forward = x.attitude * Vector3::x();
    let wind = Vector3::new(x.wind.x, x.wind.y, 0.0);
    let u = forward.dot(&(x.velocity - wind));
    let k = density * u;
    let mut h = ErrorVector::zeros();
    h.fixed_rows_mut::<3>(VEL).copy_from(&(forward * k));
    h.fixed_rows_mut::<2>(WIND)
        .copy_from(&(-Vector2::new(forward.x, forward.y) * k));
    Scalar {
        innovation: z_pa - 0.5 * density * u * u,
        h,
        variance,
    }
}

/// An angle brought into (−π, π].
pub(super) fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w == -PI { PI } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn state() -> NominalState {
        let mut x = NominalState::at_rest(UnitQuaternion::from_euler_angles(0.1, -0.15, 0.8));
        x.velocity = Vector3::new(3.0, 2.5, -0.4);
        x.wind = Vector2::new(-1.0, 1.5);
        x
    }

    /// Central finite difference of a model's prediction, −innovation(z),
    /// along each error-state direction.
    fn numeric_jacobian(x: &NominalState, predict: impl Fn(&NominalState) -> f64) -> ErrorVector {
        let eps = 1e-6;
        ErrorVector::from_fn(|i, _| {
            let mut dx = ErrorVector::zeros();
            dx[i] = eps;
            let (mut plus, mut minus) = (*x, *x);
            plus.inject(&dx);
            minus.inject(&(-dx));
            (predict(&plus) - predict(&minus)) / (2.0 * eps)
        })
    }

    #[test]
    fn dynamic_pressure_jacobian_matches_finite_differences_but_for_attitude() {
        let x = state();
        let (rho, z) = (1.15, 4.0);
        let analytic = dynamic_pressure(&x, z, rho, 1.0).h;
        let mut numeric = numeric_jacobian(&x, |s| z - dynamic_pressure(s, z, rho, 1.0).innovation);
        // Everything but the attitude part, which is left out by design.
        assert!(numeric.fixed_rows::<3>(ATT).norm() > 0.1);
        numeric.fixed_rows_mut::<3>(ATT).fill(0.0);
        assert!(
            (analytic - numeric).norm() < 1e-6,
            "{analytic} vs {numeric}"
        );
    }

    #[test]
    fn heading_jacobian_matches_finite_differences() {
        let x = state();
        let m_ned = Vector3::new(0.21, 0.012, 0.43);
        let m_body = x.attitude.inverse() * m_ned;
        let d = 0.05;
        let obs = heading(&x, &m_body, d, 1e-6, 0.0).unwrap();
        // The true field's heading is atan2(0.012, 0.21), so with this
        // attitude as truth the innovation is D minus it.
        assert!((obs.innovation - (d - 0.012_f64.atan2(0.21))).abs() < 1e-12);
        let numeric = numeric_jacobian(&x, |s| {
            d - heading(s, &m_body, d, 1e-6, 0.0).unwrap().innovation
        });
        assert!((obs.h - numeric).norm() < 1e-6, "{} vs {numeric}", obs.h);
        // A yaw rotation about NED down changes the prediction one for one.
        let mut dx = ErrorVector::zeros();
        dx.fixed_rows_mut::<3>(ATT)
            .copy_from(&(x.attitude.inverse() * Vector3::z()));
        assert!((obs.h.dot(&dx) - 1.0).abs() < 1e-12);
    }

    /// Level at Zurich (dip 63.6°, declination 3°), heading ψ: a roll error
    /// ε about the body's x axis, δφ = ε (cos ψ, sin ψ, 0), turns the field's
    /// heading by −tan I cos(ψ − D) ε, a pitch error about y, δφ = ε (−sin
    /// ψ, cos ψ, 0), by tan I sin(ψ − D) ε: closed forms of H_φ.
    #[test]
    fn heading_sensitivity_to_tilt_is_tan_dip_at_the_field_inclination() {
        let (dip, decl) = (63.6_f64.to_radians(), 3_f64.to_radians());
        let m_ned =
            4.8e-5 * Vector3::new(dip.cos() * decl.cos(), dip.cos() * decl.sin(), dip.sin());
        let mut largest: f64 = 0.0;
        for k in 0..12 {
            let psi = f64::from(k) * 30_f64.to_radians() - 2.9;
            let x = NominalState::at_rest(UnitQuaternion::from_euler_angles(0.0, 0.0, psi));
            let obs = heading(&x, &(x.attitude.inverse() * m_ned), decl, 1e-12, 0.0).unwrap();
            assert!(obs.innovation.abs() < 1e-12);
            let att = obs.h.fixed_rows::<3>(ATT);
            let (roll, pitch, yaw) = (att[0], att[1], att[2]);
            assert!(
                (roll + dip.tan() * (psi - decl).cos()).abs() < 1e-12,
                "{roll} at {psi}"
            );
            assert!(
                (pitch - dip.tan() * (psi - decl).sin()).abs() < 1e-12,
                "{pitch} at {psi}"
            );
            assert!((yaw - 1.0).abs() < 1e-12);
            largest = largest.max(roll.hypot(pitch));
        }
        // tan 63.6° = 2.01: at every heading the tilt about the field's
        // horizontal direction moves the heading twice as much as itself.
        assert!((largest - 2.014).abs() < 1e-3, "{largest}");
    }

    #[test]
    fn baro_and_gps_rows() {
        let mut x = state();
        x.position.z = -20.0;
        x.baro_bias = 1.5;
        let b = baro_height(&x, 488.0, 510.0, 1.0);
        assert!((b.innovation - (510.0 - 509.5)).abs() < 1e-12);
        assert_eq!((b.h[POS + 2], b.h[BARO_BIAS]), (-1.0, 1.0));
        let p = position(&Vector3::new(1.0, 2.0, 3.0), &Vector3::zeros(), 1, 1.0);
        assert_eq!((p.innovation, p.h[POS + 1]), (2.0, 1.0));
        let g = gps_horizontal(
            &Vector3::new(1.0, 2.0, 3.0),
            &Vector3::new(0.5, 1.0, 0.0),
            &Vector2::new(0.2, -0.3),
            1,
            1.0,
        );
        assert!((g.innovation - 1.3).abs() < 1e-12);
        assert_eq!(
            (g.h[POS + 1], g.h[GPS_ERROR + 1], g.h.sum()),
            (1.0, 1.0, 2.0)
        );
        let v = velocity(&Vector3::new(1.0, 2.0, 3.0), &x.velocity, 2, 1.0);
        assert!((v.innovation - 3.4).abs() < 1e-12 && v.h[VEL + 2] == 1.0);
    }

    #[test]
    fn angles_wrap_into_a_half_open_interval() {
        use std::f64::consts::PI;
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert_eq!(wrap_pi(-PI), PI);
        assert!((wrap_pi(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
    }
}

//! Corrections of the error covariance: the scalar Kalman update, the reset
//! that follows folding the error into the nominal state, and the
//! conditioning that keeps the matrix a covariance.
//!
//! Measurements are fused one scalar at a time, as PX4's EKF2 does: with
//! uncorrelated measurement noise this is the same as a vector update, needs
//! no matrix inverse and no allocation, and each component can be gated on
//! its own.

use nalgebra::{Matrix3, SVector, Vector3};

use super::propagation::Covariance;
use super::state::{ATT, ErrorVector, N};

/// The innovation variance S = H P Hᵀ + R of a scalar measurement with
/// Jacobian row `h` and noise variance `r`.
pub(super) fn innovation_variance(p: &Covariance, h: &ErrorVector, r: f64) -> f64 {
    h.dot(&(p * h)) + r
}

/// The Kalman update for one scalar measurement (Solà 2017, §6.1): returns
/// the error estimate δx = K y and leaves P = P − K S Kᵀ.
///
/// The short form rather than Joseph's is used, as in EKF2, and [`condition`]
/// restores what rounding takes from symmetry and positivity afterwards.
pub(super) fn update(p: &mut Covariance, h: &ErrorVector, innovation: f64, r: f64) -> ErrorVector {
    let ph = *p * h;
    let s = h.dot(&ph) + r;
    // P − K S Kᵀ = P − (P Hᵀ)(P Hᵀ)ᵀ / S, with K = P Hᵀ / S.
    *p -= ph * ph.transpose() / s;
    ph * (innovation / s)
}

/// The update with a gain `k` other than Kalman's, one that leaves some
/// directions of the state alone (as EKF2's `fuseMag` zeroes the tilt's
/// gains when it must not tilt the estimate, `update_tilt` false in
/// `EKF/aid_sources/magnetometer/mag_fusion.cpp`): returns δx = K y and
/// leaves Joseph's P = (I − K H) P (I − K H)ᵀ + K r Kᵀ, which holds for any
/// gain where the short form holds for Kalman's alone (Bar-Shalom, Li &
/// Kirubarajan 2001, §5.2.3). Expanded, P − K (P Hᵀ)ᵀ − (P Hᵀ) Kᵀ + S K Kᵀ.
pub(super) fn update_with_gain(
    p: &mut Covariance,
    h: &ErrorVector,
    innovation: f64,
    r: f64,
    k: &ErrorVector,
) -> ErrorVector {
    let ph = *p * h;
    let s = h.dot(&ph) + r;
    *p += k * k.transpose() * s - k * ph.transpose() - ph * k.transpose();
    k * innovation
}

/// The covariance after the error has been injected and reset to zero
/// (Solà §6.3): P ← G P Gᵀ with G = I except G_θθ = I − [½ δθ]×, the
/// Jacobian of the new local attitude error with respect to the old.
pub(super) fn reset_attitude(p: &mut Covariance, dtheta: &Vector3<f64>) {
    let g = Matrix3::identity() - (0.5 * dtheta).cross_matrix();
    let rows = g * p.fixed_rows::<3>(ATT);
    p.fixed_rows_mut::<3>(ATT).copy_from(&rows);
    let cols = p.fixed_columns::<3>(ATT) * g.transpose();
    p.fixed_columns_mut::<3>(ATT).copy_from(&cols);
}

/// Forces symmetry, raises every variance to at least `floor` and scales
/// any state whose variance exceeds its ceiling down to it, the guards of
/// EKF2's `fixCovarianceErrors`. The ceiling scales a whole row and column
/// (D P D with D diagonal), so correlations and positivity are kept. Returns
/// false if the matrix holds anything non-finite.
pub(super) fn condition(p: &mut Covariance, floor: f64, ceiling: &SVector<f64, N>) -> bool {
    if !p.iter().all(|v| v.is_finite()) {
        return false;
    }
    *p = 0.5 * (*p + p.transpose());
    for i in 0..N {
        if p[(i, i)] < floor {
            p[(i, i)] = floor;
        }
        if p[(i, i)] > ceiling[i] {
            let s = (ceiling[i] / p[(i, i)]).sqrt();
            p.row_mut(i).scale_mut(s);
            p.column_mut(i).scale_mut(s);
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd() -> Covariance {
        let a = Covariance::from_fn(|i, j| (((i * 5 + j * 11) % 13) as f64 - 6.0) * 0.05);
        a * a.transpose() + Covariance::identity() * 0.1
    }

    #[test]
    fn scalar_update_equals_the_joseph_form() {
        let mut p = spd();
        let mut h = ErrorVector::zeros();
        h[4] = 1.0;
        h[17] = -0.5;
        let r = 0.3;
        let p0 = p;
        let dx = update(&mut p, &h, 2.0, r);
        let k = p0 * h / innovation_variance(&p0, &h, r);
        let a = Covariance::identity() - k * h.transpose();
        let joseph = a * p0 * a.transpose() + k * k.transpose() * r;
        assert!((p - joseph).abs().max() < 1e-12);
        assert!((dx - k * 2.0).norm() < 1e-12);
        // The measured combination is now better known.
        assert!(innovation_variance(&p, &h, 0.0) < innovation_variance(&p0, &h, 0.0));
    }

    #[test]
    fn an_update_with_a_restricted_gain_is_josephs_and_leaves_those_states_alone() {
        let p0 = spd();
        let mut h = ErrorVector::zeros();
        h[1] = 0.7;
        h[2] = 1.0;
        h[9] = 0.2;
        let r = 0.05;
        // Kalman's gain: the same as the short form.
        let (mut p, mut q) = (p0, p0);
        let kalman = p0 * h / innovation_variance(&p0, &h, r);
        let dx = update_with_gain(&mut p, &h, 0.4, r, &kalman);
        let dy = update(&mut q, &h, 0.4, r);
        assert!((p - q).abs().max() < 1e-12 && (dx - dy).norm() < 1e-12);
        // States 0 and 1 held: their row of (I − K H) is the identity's.
        let mut k = kalman;
        k[0] = 0.0;
        k[1] = 0.0;
        let mut p = p0;
        let dx = update_with_gain(&mut p, &h, 0.4, r, &k);
        let a = Covariance::identity() - k * h.transpose();
        let joseph = a * p0 * a.transpose() + k * k.transpose() * r;
        assert!((p - joseph).abs().max() < 1e-12);
        assert!(dx[0] == 0.0 && dx[1] == 0.0);
        assert!((p[(0, 0)] - p0[(0, 0)]).abs() < 1e-15 && (p[(1, 1)] - p0[(1, 1)]).abs() < 1e-15);
        // Held states cost information: the measured combination is known
        // less well than after the optimal update, better than before.
        let after = innovation_variance(&p, &h, 0.0);
        assert!(after > innovation_variance(&q, &h, 0.0));
        assert!(after < innovation_variance(&p0, &h, 0.0));
    }

    #[test]
    fn reset_matches_the_dense_product() {
        let mut p = spd();
        let dtheta = Vector3::<f64>::new(0.02, -0.01, 0.05);
        let mut g = Covariance::identity();
        g.fixed_view_mut::<3, 3>(ATT, ATT)
            .copy_from(&(Matrix3::<f64>::identity() - (0.5 * dtheta).cross_matrix()));
        let dense = g * p * g.transpose();
        reset_attitude(&mut p, &dtheta);
        assert!((p - dense).abs().max() < 1e-14);
    }

    #[test]
    fn conditioning_bounds_variances_and_keeps_correlations() {
        let mut p = spd();
        p[(2, 5)] += 1e-9;
        let corr = p[(0, 3)] / (p[(0, 0)] * p[(3, 3)]).sqrt();
        let mut ceiling = SVector::<f64, N>::repeat(1e9);
        ceiling[0] = p[(0, 0)] / 4.0;
        assert!(condition(&mut p, 1e-12, &ceiling));
        assert!((p - p.transpose()).abs().max() == 0.0);
        assert!((p[(0, 0)] - ceiling[0]).abs() < 1e-15);
        let after = p[(0, 3)] / (p[(0, 0)] * p[(3, 3)]).sqrt();
        assert!((after - corr).abs() < 1e-12);
        p[(1, 1)] = f64::NAN;
        assert!(!condition(&mut p, 1e-12, &ceiling));
    }
}

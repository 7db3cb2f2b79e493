//! Euler-angle kinematics (MODEL §1, paper eq. 1): the rotation `R(φ,θ,ψ)` (Rzyx), the
//! angular-rate transform `T(φ,θ)` (Tzyx), the 6-DOF Jacobian `J(η) = blockdiag(R, T)`, its
//! inverse and its analytic time derivative `J̇(η, η̇)` used by the earth-frame form (MODEL §2).
//!
//! Reference: Fossen (2021), *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed.,
//! ch. 2 (zyx Euler angles). `T` is singular at θ = ±90°: every function that needs it returns
//! [`SimError::Singular`] when |cos θ| < [`COS_THETA_MIN`], never a clamped value and never NaN.

use crate::core::error::SimError;
use crate::core::math::{Matrix3, Matrix6, Vector3, Vector6, skew};

/// Smallest |cos θ| for which `T(φ,θ)` is evaluated (MODEL §1).
pub const COS_THETA_MIN: f64 = 1e-9;

/// Largest angle change, rad, that [`Attitude::advanced`] takes by series.
pub const ANGLE_STEP_MAX: f64 = 0.1;

/// Sines and cosines of the three Euler angles, computed once and shared by every matrix of a
/// derivative evaluation (each stage of RK4 needs R, T and sometimes J̇ at the same attitude).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// sin φ (roll).
    pub sphi: f64,
    /// cos φ.
    pub cphi: f64,
    /// sin θ (pitch).
    pub sth: f64,
    /// cos θ.
    pub cth: f64,
    /// sin ψ (yaw).
    pub spsi: f64,
    /// cos ψ.
    pub cpsi: f64,
    /// Pitch angle θ, rad, kept for the singularity report.
    pub theta: f64,
}

impl Attitude {
    /// Trigonometry of the attitude part `η[3..6] = (φ, θ, ψ)` of a pose, rad.
    #[inline]
    pub fn new(eta: &Vector6) -> Self {
        let (sphi, cphi) = eta[3].sin_cos();
        let (sth, cth) = eta[4].sin_cos();
        let (spsi, cpsi) = eta[5].sin_cos();
        Attitude {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
            theta: eta[4],
        }
    }

    /// The attitude of `eta` from this one's trigonometry at `base` by the angle-addition
    /// formulas, `sin(a + δ) = sin a cos δ + cos a sin δ`, with sin δ and cos δ by their Taylor
    /// series: no libm call, within a few ulp of [`Attitude::new`]. `None` when an angle moved
    /// by more than [`ANGLE_STEP_MAX`] rad or is not finite (the caller computes it afresh).
    #[inline(always)]
    pub fn advanced(&self, base: &Vector6, eta: &Vector6) -> Option<Self> {
        let d = [eta[3] - base[3], eta[4] - base[4], eta[5] - base[5]];
        if !d.iter().all(|x| x.abs() <= ANGLE_STEP_MAX) {
            return None;
        }
        let sc = d.map(|x| {
            // |δ| ≤ 0.1: the next terms are below 1e-19 (sin: δ^11/11!, cos: δ^12/12!).
            let x2 = x * x;
            let s = x
                * (1.0
                    + x2 * (-1.0 / 6.0
                        + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0)))));
            let c = 1.0
                + x2 * (-0.5
                    + x2 * (1.0 / 24.0
                        + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0 + x2 * (-1.0 / 3_628_800.0)))));
            (s, c)
        });
        let add = |s0: f64, c0: f64, (s, c): (f64, f64)| (s0 * c + c0 * s, c0 * c - s0 * s);
        let (sphi, cphi) = add(self.sphi, self.cphi, sc[0]);
        let (sth, cth) = add(self.sth, self.cth, sc[1]);
        let (spsi, cpsi) = add(self.spsi, self.cpsi, sc[2]);
        Some(Attitude {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
            theta: eta[4],
        })
    }

    /// `Err(Singular)` when |cos θ| < [`COS_THETA_MIN`] (T and T⁻¹ of J are undefined there),
    /// `Err(Diverged)` when the pitch is not finite.
    #[inline]
    pub fn check(&self) -> Result<(), SimError> {
        if !self.cth.is_finite() {
            return Err(SimError::Diverged(format!(
                "pitch angle theta = {} rad is not finite",
                self.theta
            )));
        }
        if self.cth.abs() < COS_THETA_MIN {
            return Err(SimError::Singular {
                theta: self.theta,
                cos_theta: self.cth.abs(),
            });
        }
        Ok(())
    }

    /// `R = Rz(ψ) Ry(θ) Rx(φ)`, body → NED (Fossen 2021 ch. 2, zyx convention).
    #[inline]
    pub fn rotation(&self) -> Matrix3 {
        let Attitude {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
            ..
        } = *self;
        Matrix3::new(
            cpsi * cth,
            -spsi * cphi + cpsi * sth * sphi,
            spsi * sphi + cpsi * cphi * sth,
            spsi * cth,
            cpsi * cphi + sphi * sth * spsi,
            -cpsi * sphi + sth * spsi * cphi,
            -sth,
            cth * sphi,
            cth * cphi,
        )
    }

    /// `T(φ,θ)` with `Θ̇ = T ω` (Fossen 2021 ch. 2, Tzyx); call [`Attitude::check`] first.
    #[inline]
    pub fn transform_unchecked(&self) -> Matrix3 {
        let Attitude {
            sphi,
            cphi,
            sth,
            cth,
            ..
        } = *self;
        let tth = sth / cth;
        Matrix3::new(
            1.0,
            sphi * tth,
            cphi * tth,
            0.0,
            cphi,
            -sphi,
            0.0,
            sphi / cth,
            cphi / cth,
        )
    }

    /// `T⁻¹(φ,θ)` with `ω = T⁻¹ Θ̇`; defined for every θ, so it needs no check.
    #[inline]
    pub fn transform_inv(&self) -> Matrix3 {
        let Attitude {
            sphi,
            cphi,
            sth,
            cth,
            ..
        } = *self;
        Matrix3::new(
            1.0,
            0.0,
            -sth,
            0.0,
            cphi,
            cth * sphi,
            0.0,
            -sphi,
            cth * cphi,
        )
    }

    /// `Ṫ(φ,θ; φ̇,θ̇)`: the entry-wise time derivative of T; call [`Attitude::check`] first.
    #[inline]
    pub fn transform_dot_unchecked(&self, phi_dot: f64, theta_dot: f64) -> Matrix3 {
        let Attitude {
            sphi,
            cphi,
            sth,
            cth,
            ..
        } = *self;
        let tth = sth / cth;
        let sec = 1.0 / cth;
        let sec2 = sec * sec;
        // d/dt(1/cos θ) = sin θ / cos² θ · θ̇
        let dsec = sth * sec2 * theta_dot;
        Matrix3::new(
            0.0,
            cphi * tth * phi_dot + sphi * sec2 * theta_dot,
            -sphi * tth * phi_dot + cphi * sec2 * theta_dot,
            0.0,
            -sphi * phi_dot,
            -cphi * phi_dot,
            0.0,
            cphi * sec * phi_dot + sphi * dsec,
            -sphi * sec * phi_dot + cphi * dsec,
        )
    }
}

/// A checked attitude with its rotation `R` and rate transform `T`: every model evaluated at
/// one pose (the plant and the observer's nominal model at an RK4 stage) shares one set of
/// trigonometry.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    /// The attitude's trigonometry.
    pub attitude: Attitude,
    /// `R(φ,θ,ψ)`, body → NED.
    pub r: Matrix3,
    /// `T(φ,θ)`, `Θ̇ = T ω`.
    pub t: Matrix3,
}

impl Pose {
    /// The pose of `eta`; `Err(Singular)` near θ = ±90°.
    #[inline]
    pub fn new(eta: &Vector6) -> Result<Self, SimError> {
        Pose::of(Attitude::new(eta))
    }

    /// The pose of a computed attitude; `Err(Singular)` near θ = ±90°.
    #[inline]
    pub fn of(attitude: Attitude) -> Result<Self, SimError> {
        attitude.check()?;
        Ok(Pose {
            attitude,
            r: attitude.rotation(),
            t: attitude.transform_unchecked(),
        })
    }
}

/// Rotation matrix `R(φ,θ,ψ)` (Rzyx), body → NED; always defined.
pub fn rotation(eta: &Vector6) -> Matrix3 {
    Attitude::new(eta).rotation()
}

/// Angular-rate transform `T(φ,θ)`, `Θ̇ = T ω`; `Err(Singular)` near θ = ±90°.
pub fn angular_transform(eta: &Vector6) -> Result<Matrix3, SimError> {
    let a = Attitude::new(eta);
    a.check()?;
    Ok(a.transform_unchecked())
}

/// The 6-DOF Jacobian `J(η) = blockdiag(R, T)`, `η̇ = J v` (paper eq. 1); `Err(Singular)` near θ = ±90°.
pub fn jacobian(eta: &Vector6) -> Result<Matrix6, SimError> {
    let a = Attitude::new(eta);
    a.check()?;
    Ok(block_diag(&a.rotation(), &a.transform_unchecked()))
}

/// `J⁻¹(η) = blockdiag(Rᵀ, T⁻¹)`; `Err(Singular)` near θ = ±90° (J itself does not exist there).
pub fn jacobian_inv(eta: &Vector6) -> Result<Matrix6, SimError> {
    let a = Attitude::new(eta);
    a.check()?;
    Ok(block_diag(&a.rotation().transpose(), &a.transform_inv()))
}

/// Analytic `J̇(η, η̇) = blockdiag(R S(ω), Ṫ)` with `ω = T⁻¹ Θ̇` (MODEL §2); `Err(Singular)` near θ = ±90°.
pub fn jacobian_dot(eta: &Vector6, eta_dot: &Vector6) -> Result<Matrix6, SimError> {
    let a = Attitude::new(eta);
    a.check()?;
    let omega = a.transform_inv() * Vector3::new(eta_dot[3], eta_dot[4], eta_dot[5]);
    // Ṙ = R S(ω) for the body-frame angular velocity ω (Fossen 2021 ch. 2).
    let r_dot = a.rotation() * skew(&omega);
    Ok(block_diag(
        &r_dot,
        &a.transform_dot_unchecked(eta_dot[3], eta_dot[4]),
    ))
}

/// `blockdiag(a, b)` of two 3×3 blocks.
#[inline]
pub(crate) fn block_diag(a: &Matrix3, b: &Matrix3) -> Matrix6 {
    let mut j = Matrix6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
    j.fixed_view_mut::<3, 3>(3, 3).copy_from(b);
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series attitude agrees with libm's sines and cosines to rounding (absolute 4e-16 on
    /// unit quantities), across the whole circle and the largest step it takes.
    #[test]
    fn advanced_attitude_matches_sin_cos() {
        let mut worst = 0.0f64;
        for i in 0..2000 {
            let a = -7.0 + i as f64 * 0.007;
            let base = Vector6::new(0.0, 0.0, 0.0, a, 0.5 * a, -a);
            let att0 = Attitude::new(&base);
            for d in [0.0, 1e-9, -3e-4, 0.01, -0.05, 0.999 * ANGLE_STEP_MAX] {
                let eta = base + Vector6::new(0.0, 0.0, 0.0, d, -d, 0.5 * d);
                let got = att0.advanced(&base, &eta).unwrap();
                let want = Attitude::new(&eta);
                for (g, w) in [
                    (got.sphi, want.sphi),
                    (got.cphi, want.cphi),
                    (got.sth, want.sth),
                    (got.cth, want.cth),
                    (got.spsi, want.spsi),
                    (got.cpsi, want.cpsi),
                ] {
                    worst = worst.max((g - w).abs());
                }
            }
        }
        assert!(worst <= 4e-16, "{worst:e}");
        let base = Vector6::zeros();
        let far = Vector6::new(0.0, 0.0, 0.0, 0.0, ANGLE_STEP_MAX * 1.01, 0.0);
        assert!(Attitude::new(&base).advanced(&base, &far).is_none());
        let nan = Vector6::new(0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0);
        assert!(Attitude::new(&base).advanced(&base, &nan).is_none());
    }

    #[test]
    fn t_inverse_is_inverse() {
        let eta = Vector6::new(0.0, 0.0, 0.0, 0.3, -0.4, 1.1);
        let a = Attitude::new(&eta);
        let err = (a.transform_unchecked() * a.transform_inv() - Matrix3::identity()).norm();
        assert!(err < 1e-14, "{err}");
    }

    #[test]
    fn nan_pitch_is_diverged_not_nan() {
        let eta = Vector6::new(0.0, 0.0, 0.0, 0.0, f64::NAN, 0.0);
        assert!(matches!(
            angular_transform(&eta),
            Err(SimError::Diverged(_))
        ));
    }
}

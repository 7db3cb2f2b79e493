//! The earth-frame form used by the observer and the controllers (MODEL §2, paper eq. 10-11):
//! `x1 = η`, `x2 = η̇ = J v`, `ẋ2 = F(x1, x2) + G(x1) sat(τ) + Dl`, with F and G from the nominal
//! model, and the true lumped disturbance `Dl` computed from the true plant (what the observer
//! should estimate, paper Fig. 11).

use crate::core::error::SimError;
use crate::core::math::{Matrix3, Matrix6, Vector3, Vector6};

use super::PlantState;
use super::dynamics::VehicleModel;
use super::kinematics::{Attitude, Pose};

impl VehicleModel {
    /// `F(x1, x2) = J̇ J⁻¹ x2 − J M⁻¹ (C + D) J⁻¹ x2 − J M⁻¹ g` (MODEL §2, paper eq. 11), m/s² and
    /// rad/s², NED; C = C_RB + C_A and D are evaluated at `v = J⁻¹ x2` with no current.
    /// Call it on the nominal model. `Err(Singular)` when |cos θ| < 1e-9.
    pub fn earth_f(&self, x1: &Vector6, x2: &Vector6) -> Result<Vector6, SimError> {
        Ok(self.earth_f_pose(&Pose::new(x1)?, x2))
    }

    /// [`VehicleModel::earth_f`] at a computed pose (the sample's pose is shared by control,
    /// statistics and integration: one set of trigonometry per follower and sample).
    #[inline]
    pub fn earth_f_pose(&self, pose: &Pose, x2: &Vector6) -> Vector6 {
        self.earth_f_at(&pose.attitude, &pose.r, &pose.t, x2)
    }

    /// `F(x1, x2)` and `G(x1) sat(τ)` together at the pose of `x1`, given `M⁻¹ sat(τ)` (constant
    /// over a sample): two 3×3 products instead of forming the 6×6 `G`. The observer's
    /// right-hand side needs exactly this pair at every RK4 stage.
    #[inline(always)]
    pub fn earth_f_and_g_tau(
        &self,
        pose: &Pose,
        x2: &Vector6,
        m_inv_tau: &Vector6,
    ) -> (Vector6, Vector6) {
        let f = self.earth_f_at(&pose.attitude, &pose.r, &pose.t, x2);
        let lin = pose.r * Vector3::new(m_inv_tau[0], m_inv_tau[1], m_inv_tau[2]);
        let ang = pose.t * Vector3::new(m_inv_tau[3], m_inv_tau[4], m_inv_tau[5]);
        (f, Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z))
    }

    /// `F` of [`VehicleModel::earth_f`] from a checked attitude, `R` and `T`.
    // Inlined so that the integration's AVX2 copy has its own (`sim::stepping`).
    #[inline(always)]
    fn earth_f_at(&self, a: &Attitude, r: &Matrix3, t: &Matrix3, x2: &Vector6) -> Vector6 {
        let v_lin = r.tr_mul(&Vector3::new(x2[0], x2[1], x2[2]));
        let omega = a.transform_inv() * Vector3::new(x2[3], x2[4], x2[5]);
        let v = Vector6::new(v_lin.x, v_lin.y, v_lin.z, omega.x, omega.y, omega.z);
        // J̇ v = [R S(ω) v_lin; Ṫ ω]
        let jdv_lin = r * omega.cross(&v_lin);
        let jdv_ang = a.transform_dot_unchecked(x2[3], x2[4]) * omega;
        let inner = self.mul_mass_inv(
            &(self.coriolis_times(&v) + self.damping_times(&v) + self.restoring_at(a)),
        );
        let j_lin = r * Vector3::new(inner[0], inner[1], inner[2]);
        let j_ang = t * Vector3::new(inner[3], inner[4], inner[5]);
        Vector6::new(
            jdv_lin.x - j_lin.x,
            jdv_lin.y - j_lin.y,
            jdv_lin.z - j_lin.z,
            jdv_ang.x - j_ang.x,
            jdv_ang.y - j_ang.y,
            jdv_ang.z - j_ang.z,
        )
    }

    /// `G(x1) = J(x1) M⁻¹` (MODEL §2): maps a body-frame τ to an earth-frame acceleration.
    /// Call it on the nominal model. `Err(Singular)` when |cos θ| < 1e-9.
    pub fn earth_g(&self, x1: &Vector6) -> Result<Matrix6, SimError> {
        Ok(self.earth_g_pose(&Pose::new(x1)?))
    }

    /// [`VehicleModel::earth_g`] at a computed pose.
    #[inline]
    pub fn earth_g_pose(&self, pose: &Pose) -> Matrix6 {
        j_times(&pose.r, &pose.t, self.mass_inv())
    }

    /// The true earth-frame acceleration `ẋ2 = J̇ v + J v̇` of this (true) model, m/s² and rad/s²,
    /// NED, with `v̇` from [`VehicleModel::body_acceleration`]. `Err(Singular)` when |cos θ| < 1e-9.
    pub fn earth_acceleration(
        &self,
        x: &PlantState,
        tau_act: &Vector6,
        vc_ned: &Vector3,
        d: &Vector6,
    ) -> Result<Vector6, SimError> {
        Ok(self.earth_acceleration_pose(&Pose::new(&x.eta)?, x, tau_act, vc_ned, d))
    }

    /// [`VehicleModel::earth_acceleration`] at the computed pose of `x.eta`.
    #[inline(always)]
    pub fn earth_acceleration_pose(
        &self,
        pose: &Pose,
        x: &PlantState,
        tau_act: &Vector6,
        vc_ned: &Vector3,
        d: &Vector6,
    ) -> Vector6 {
        let (a, r, t) = (&pose.attitude, &pose.r, &pose.t);
        let v_lin = Vector3::new(x.v[0], x.v[1], x.v[2]);
        let omega = Vector3::new(x.v[3], x.v[4], x.v[5]);
        let theta_dot = t * omega;
        let v_dot = self.body_acceleration_at(a, r, &x.v, tau_act, vc_ned, d);
        let lin = r * (omega.cross(&v_lin) + Vector3::new(v_dot[0], v_dot[1], v_dot[2]));
        let ang = a.transform_dot_unchecked(theta_dot.x, theta_dot.y) * omega
            + t * Vector3::new(v_dot[3], v_dot[4], v_dot[5]);
        Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }
}

/// `J M` for `J = blockdiag(r, t)` without forming J.
fn j_times(r: &Matrix3, t: &Matrix3, m: &Matrix6) -> Matrix6 {
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 6>(0, 0)
        .copy_from(&(r * m.fixed_view::<3, 6>(0, 0)));
    out.fixed_view_mut::<3, 6>(3, 0)
        .copy_from(&(t * m.fixed_view::<3, 6>(3, 0)));
    out
}

/// The true lumped disturbance of MODEL §2: `Dl = ẋ2_true − F_nom(x1, x2) − G_nom(x1) sat(τ)`, m/s²
/// and rad/s², NED, where `ẋ2_true = J̇ v + J v̇` comes from the true plant under `tau_act`, the
/// current `vc_ned` and the body force `d`, and `x2 = J v`. It lumps faults, current and model error.
pub fn lumped_disturbance(
    truth: &VehicleModel,
    nominal: &VehicleModel,
    x: &PlantState,
    tau_sat: &Vector6,
    tau_act: &Vector6,
    vc_ned: &Vector3,
    d: &Vector6,
) -> Result<Vector6, SimError> {
    let pose = Pose::new(&x.eta)?;
    Ok(lumped_disturbance_pose(
        truth, nominal, &pose, x, tau_sat, tau_act, vc_ned, d,
    ))
}

/// [`lumped_disturbance`] at the computed pose of `x.eta`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn lumped_disturbance_pose(
    truth: &VehicleModel,
    nominal: &VehicleModel,
    pose: &Pose,
    x: &PlantState,
    tau_sat: &Vector6,
    tau_act: &Vector6,
    vc_ned: &Vector3,
    d: &Vector6,
) -> Vector6 {
    let x2_dot = truth.earth_acceleration_pose(pose, x, tau_act, vc_ned, d);
    let lin = pose.r * Vector3::new(x.v[0], x.v[1], x.v[2]);
    let ang = pose.t * Vector3::new(x.v[3], x.v[4], x.v[5]);
    let x2 = Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z);
    let f = nominal.earth_f_pose(pose, &x2);
    let g = nominal.earth_g_pose(pose);
    x2_dot - f - g * tau_sat
}

//! 6-DOF kinetics of the true plant (MODEL §1, paper eq. 1): the precomputed mass matrices
//! `M = M_RB + M_A` and `M⁻¹`, Coriolis–centripetal `C_RB`, `C_A` in Kirchhoff form, damping
//! `D(v_r) = D_L + D_Q |v_r|`, restoring `g(η)`, the relative-velocity (current) form of the body
//! acceleration, the 12-state derivative and the mechanical energy.
//!
//! References: Fossen (2021) ch. 3 (M_RB and C_RB with r_g, Theorem 3.2 Kirchhoff form),
//! ch. 6 (added mass C_A), eq. (4.6) (restoring forces), ch. 10 (relative velocity, Property 10.1).

use crate::core::error::SimError;
use crate::core::math::{Matrix3, Matrix6, Vector3, Vector6, skew};

use super::PlantState;
use super::kinematics::{Attitude, Pose};
use super::params::VehicleParams;

/// The vehicle's constant matrices, precomputed once from [`VehicleParams`] so that no per-stage
/// evaluation inverts or assembles a 6×6 matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleModel {
    m_rb: Matrix6,
    m_a: Matrix6,
    m: Matrix6,
    m_inv: Matrix6,
    /// `(diag M, diag M⁻¹)` when M is diagonal (r_g = 0, the paper's vehicle): products with M
    /// and M⁻¹ then cost 6 multiplications instead of 36.
    m_diag: Option<(Vector6, Vector6)>,
    d_l: Vector6,
    d_q: Vector6,
    /// Weight W, N.
    w: f64,
    /// Buoyancy B, N.
    b: f64,
    /// `W r_g − B r_b`, N·m, body frame: the moment arm of the restoring couple.
    wr: Vector3,
}

impl VehicleModel {
    /// Validates `p` (fields reported under `vehicle`) and precomputes M_RB, M_A, M and M⁻¹.
    pub fn new(p: &VehicleParams) -> Result<Self, SimError> {
        p.validate("vehicle")?;
        let m = p.mass;
        let r_g = Vector3::from(p.r_g);
        let s_rg = skew(&r_g);
        // Inertia about CO from the inertia about CG (parallel axes): I_o = I_g − m S²(r_g)
        // (Fossen 2021 ch. 3). The congruence M_RB = Hᵀ diag(m I, I_g) H keeps M_RB > 0 for any r_g.
        let i_g = Matrix3::from_diagonal(&Vector3::from(p.inertia));
        let i_o = i_g - s_rg * s_rg * m;
        let mut m_rb = Matrix6::zeros();
        m_rb.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * m));
        m_rb.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-s_rg * m));
        m_rb.fixed_view_mut::<3, 3>(3, 0).copy_from(&(s_rg * m));
        m_rb.fixed_view_mut::<3, 3>(3, 3).copy_from(&i_o);
        let m_a = Matrix6::from_diagonal(&Vector6::from(p.added_mass));
        let m_total = m_rb + m_a;
        let is_diagonal = (0..6).all(|i| (0..6).all(|j| i == j || m_total[(i, j)] == 0.0));
        let (m_inv, m_diag) = if is_diagonal {
            let d = m_total.diagonal();
            let d_inv = d.map(|x| 1.0 / x);
            (Matrix6::from_diagonal(&d_inv), Some((d, d_inv)))
        } else {
            let inv = m_total.try_inverse().ok_or_else(|| {
                SimError::invalid("vehicle", "mass matrix M = M_RB + M_A is not invertible")
            })?;
            (inv, None)
        };
        let w = p.weight_n();
        let b = p.buoyancy_n();
        Ok(VehicleModel {
            m_rb,
            m_a,
            m: m_total,
            m_inv,
            m_diag,
            d_l: Vector6::from(p.damping_linear),
            d_q: Vector6::from(p.damping_quadratic),
            w,
            b,
            wr: r_g * w - Vector3::from(p.r_b) * b,
        })
    }

    /// Total inertia `M = M_RB + M_A`, SI units, body frame at CO.
    pub fn mass_matrix(&self) -> &Matrix6 {
        &self.m
    }

    /// `M⁻¹`, precomputed.
    pub fn mass_inv(&self) -> &Matrix6 {
        &self.m_inv
    }

    /// `M x`, using the diagonal when M is diagonal: the values of the full product, where only
    /// the sign of a zero and how far a non-finite entry spreads can differ.
    #[inline]
    pub fn mul_mass(&self, x: &Vector6) -> Vector6 {
        match &self.m_diag {
            Some((d, _)) => d.component_mul(x),
            None => self.m * x,
        }
    }

    /// `M⁻¹ x`, using the diagonal when M is diagonal: the values of `mass_inv() * x`, where only
    /// the sign of a zero and how far a non-finite entry spreads can differ.
    #[inline]
    pub fn mul_mass_inv(&self, x: &Vector6) -> Vector6 {
        match &self.m_diag {
            Some((_, d)) => d.component_mul(x),
            None => self.m_inv * x,
        }
    }

    /// Rigid-body inertia `M_RB` about CO (Fossen 2021 ch. 3).
    pub fn mass_rigid_body(&self) -> &Matrix6 {
        &self.m_rb
    }

    /// Added-mass inertia `M_A = diag(added_mass)`.
    pub fn mass_added(&self) -> &Matrix6 {
        &self.m_a
    }

    /// Weight W, N.
    pub fn weight(&self) -> f64 {
        self.w
    }

    /// Buoyancy B, N.
    pub fn buoyancy(&self) -> f64 {
        self.b
    }

    /// Rigid-body Coriolis–centripetal matrix `C_RB(v)` in Kirchhoff form (MODEL §1, Fossen 2021 Thm 3.2).
    pub fn coriolis_rb(&self, v: &Vector6) -> Matrix6 {
        kirchhoff_coriolis(&self.m_rb, v)
    }

    /// Added-mass Coriolis–centripetal matrix `C_A(v_r)` in Kirchhoff form (MODEL §1, Fossen 2021 ch. 6).
    pub fn coriolis_added(&self, vr: &Vector6) -> Matrix6 {
        kirchhoff_coriolis(&self.m_a, vr)
    }

    /// `(C_RB(x) + C_A(x)) x`, N and N·m, without building either matrix (the Kirchhoff form is
    /// linear in the inertia, so the sum is the form of `M`).
    #[inline]
    pub fn coriolis_times(&self, x: &Vector6) -> Vector6 {
        kirchhoff_from_momentum(&self.mul_mass(x), x)
    }

    /// Damping matrix `D(v_r) = diag(D_L) + diag(D_Q ∘ |v_r|)` (MODEL §1, paper Table 2).
    pub fn damping(&self, vr: &Vector6) -> Matrix6 {
        Matrix6::from_diagonal(&self.damping_diag(vr))
    }

    /// `D(v_r) v_r`, N and N·m.
    #[inline]
    pub fn damping_times(&self, vr: &Vector6) -> Vector6 {
        self.damping_diag(vr).component_mul(vr)
    }

    #[inline]
    fn damping_diag(&self, vr: &Vector6) -> Vector6 {
        self.d_l + self.d_q.component_mul(&vr.abs())
    }

    /// Restoring forces and moments `g(η)`, N and N·m, body frame (Fossen 2021 eq. 4.6, MODEL §1).
    pub fn restoring(&self, eta: &Vector6) -> Vector6 {
        self.restoring_at(&Attitude::new(eta))
    }

    /// `g(η)` from a precomputed attitude: `g = [−(W−B) k; −(W r_g − B r_b) × k]`, `k = Rᵀ e₃`,
    /// which is eq. (4.6) written with cross products.
    #[inline]
    pub fn restoring_at(&self, a: &Attitude) -> Vector6 {
        // Rᵀ e₃: the NED down axis seen in the body frame (third row of R).
        let k = Vector3::new(-a.sth, a.cth * a.sphi, a.cth * a.cphi);
        let f = k * -(self.w - self.b);
        let mmt = k.cross(&self.wr);
        Vector6::new(f.x, f.y, f.z, mmt.x, mmt.y, mmt.z)
    }

    /// Body-frame acceleration `v̇` of the true plant in the relative-velocity (current) form,
    /// MODEL §1: `v̇ = ν̇_c + M⁻¹(τ_act + d − C_RB(v_r)v_r − C_A(v_r)v_r − D(v_r)v_r − g(η))`,
    /// `v_r = v − ν_c`, `ν_c = [Rᵀ vc_n; 0]`, `ν̇_c = [−S(ω) Rᵀ vc_n; 0]` (vc_n constant over a step).
    /// `tau_act` and `d` are body-frame forces (N) and moments (N·m); `vc_ned` is the current, m/s, NED.
    pub fn body_acceleration(
        &self,
        eta: &Vector6,
        v: &Vector6,
        tau_act: &Vector6,
        vc_ned: &Vector3,
        d: &Vector6,
    ) -> Vector6 {
        let a = Attitude::new(eta);
        self.body_acceleration_at(&a, &a.rotation(), v, tau_act, vc_ned, d)
    }

    /// [`Self::body_acceleration`] with the attitude trigonometry and `R` already computed.
    #[inline(always)]
    pub fn body_acceleration_at(
        &self,
        a: &Attitude,
        r: &Matrix3,
        v: &Vector6,
        tau_act: &Vector6,
        vc_ned: &Vector3,
        d: &Vector6,
    ) -> Vector6 {
        let vc_b = r.tr_mul(vc_ned);
        let omega = Vector3::new(v[3], v[4], v[5]);
        let mut vr = *v;
        vr[0] -= vc_b.x;
        vr[1] -= vc_b.y;
        vr[2] -= vc_b.z;
        let rhs =
            tau_act + d - self.coriolis_times(&vr) - self.damping_times(&vr) - self.restoring_at(a);
        let mut v_dot = self.mul_mass_inv(&rhs);
        // ν̇_c = −ω × (Rᵀ vc_n): an irrotational current constant in NED, seen from the rotating body.
        let nu_c_dot = -omega.cross(&vc_b);
        v_dot[0] += nu_c_dot.x;
        v_dot[1] += nu_c_dot.y;
        v_dot[2] += nu_c_dot.z;
        v_dot
    }

    /// The 12-state derivative `[η̇; v̇] = [J(η) v; v̇]` (paper eq. 1); `Err(Singular)` when
    /// |cos θ| < 1e-9.
    #[inline]
    pub fn state_derivative(
        &self,
        x: &PlantState,
        tau_act: &Vector6,
        vc_ned: &Vector3,
        d: &Vector6,
    ) -> Result<PlantState, SimError> {
        Ok(self.state_derivative_at(&Pose::new(&x.eta)?, x, tau_act, vc_ned, d))
    }

    /// [`VehicleModel::state_derivative`] at a pose already computed from `x.eta`.
    #[inline(always)]
    pub fn state_derivative_at(
        &self,
        pose: &Pose,
        x: &PlantState,
        tau_act: &Vector6,
        vc_ned: &Vector3,
        d: &Vector6,
    ) -> PlantState {
        let lin = pose.r * Vector3::new(x.v[0], x.v[1], x.v[2]);
        let ang = pose.t * Vector3::new(x.v[3], x.v[4], x.v[5]);
        PlantState {
            eta: Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z),
            v: self.body_acceleration_at(&pose.attitude, &pose.r, &x.v, tau_act, vc_ned, d),
        }
    }

    /// Kinetic energy `½ vᵀ M v`, J (rigid body plus added mass).
    pub fn kinetic_energy(&self, v: &Vector6) -> f64 {
        0.5 * v.dot(&self.mul_mass(v))
    }

    /// Potential of the restoring forces, J: `U = (B − W) z − (W r_g − B r_b)·(Rᵀ e₃) + |W r_g − B r_b|`,
    /// whose body-frame gradient `Jᵀ ∂U/∂η` is `g(η)`; zero upright when `W r_g − B r_b` is vertical.
    pub fn potential_energy(&self, eta: &Vector6) -> f64 {
        let a = Attitude::new(eta);
        let k = Vector3::new(-a.sth, a.cth * a.sphi, a.cth * a.cphi);
        (self.b - self.w) * eta[2] - self.wr.dot(&k) + self.wr.norm()
    }

    /// Total mechanical energy, J: kinetic plus restoring potential; non-increasing without input or current.
    pub fn energy(&self, x: &PlantState) -> f64 {
        self.kinetic_energy(&x.v) + self.potential_energy(&x.eta)
    }
}

/// Kirchhoff-form Coriolis–centripetal matrix of a symmetric inertia `M` at `x` (Fossen's `m2c`):
/// `C = [[0, −S(M₁₁x₁ + M₁₂x₂)], [−S(M₁₁x₁ + M₁₂x₂), −S(M₂₁x₁ + M₂₂x₂)]]`, skew-symmetric.
pub fn kirchhoff_coriolis(m: &Matrix6, x: &Vector6) -> Matrix6 {
    let p = m * x;
    let s1 = -skew(&Vector3::new(p[0], p[1], p[2]));
    let s2 = -skew(&Vector3::new(p[3], p[4], p[5]));
    let mut c = Matrix6::zeros();
    c.fixed_view_mut::<3, 3>(0, 3).copy_from(&s1);
    c.fixed_view_mut::<3, 3>(3, 0).copy_from(&s1);
    c.fixed_view_mut::<3, 3>(3, 3).copy_from(&s2);
    c
}

/// `C(M, x) x` of [`kirchhoff_coriolis`] from the generalised momentum `p = M x`, without the
/// matrix: `[x₂ × a; x₁ × a + x₂ × b]`, `[a; b] = p`.
#[inline]
fn kirchhoff_from_momentum(p: &Vector6, x: &Vector6) -> Vector6 {
    let a = Vector3::new(p[0], p[1], p[2]);
    let b = Vector3::new(p[3], p[4], p[5]);
    let x1 = Vector3::new(x[0], x[1], x[2]);
    let x2 = Vector3::new(x[3], x[4], x[5]);
    let top = x2.cross(&a);
    let bot = x1.cross(&a) + x2.cross(&b);
    Vector6::new(top.x, top.y, top.z, bot.x, bot.y, bot.z)
}

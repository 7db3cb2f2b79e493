//! Kinetics and integration of the plant (MODEL §1 and §7, paper eq. 1; Fossen 2021 ch. 3, 6, 10,
//! eq. 4.6): Coriolis skew-symmetry, restoring forces and their potential, the relative-velocity
//! form, passivity, steady surge, RK4 order, singularity, parameters and determinism.

use auvswarm::core::error::SimError;
use auvswarm::core::integrate::rk4_step;
use auvswarm::core::math::{Matrix6, Vector3, Vector6};
use auvswarm::core::rng::{CURRENT_STREAM, stream};
use auvswarm::core::vehicle::kinematics::jacobian;
use auvswarm::core::vehicle::{
    ActuatorFault, Actuators, Current, CurrentParams, ExternalForce, Plant, PlantState,
    VehicleModel, VehicleParams,
};
use nalgebra::Vector2;
use proptest::prelude::*;

fn paper() -> VehicleModel {
    VehicleModel::new(&VehicleParams::default()).unwrap()
}

/// The paper's vehicle with the centre of gravity moved to `r_g` (and r_b given), so the general
/// M_RB / C_RB of Fossen 2021 ch. 3 is exercised.
fn offset_vehicle(r_g: [f64; 3], r_b: [f64; 3]) -> VehicleModel {
    VehicleModel::new(&VehicleParams {
        r_g,
        r_b,
        ..VehicleParams::default()
    })
    .unwrap()
}

fn v6() -> impl Strategy<Value = Vector6> {
    proptest::array::uniform6(-2.0..2.0f64).prop_map(Vector6::from)
}

fn r3(scale: f64) -> impl Strategy<Value = [f64; 3]> {
    proptest::array::uniform3(-scale..scale)
}

proptest! {
    /// Fossen 2021 Thm 3.2 and ch. 6 (MODEL §1): the Kirchhoff-form C_RB(v) and C_A(v) are
    /// skew-symmetric, so vᵀC(v)v = 0, for any r_g; and (C_RB + C_A)v matches `coriolis_times`.
    #[test]
    fn coriolis_matrices_are_skew_symmetric(v in v6(), rg in r3(0.2)) {
        let m = offset_vehicle(rg, [0.0, 0.0, -0.05]);
        let crb = m.coriolis_rb(&v);
        let ca = m.coriolis_added(&v);
        prop_assert!((crb + crb.transpose()).norm() < 1e-12);
        prop_assert!((ca + ca.transpose()).norm() < 1e-12);
        prop_assert!(v.dot(&(crb * v)).abs() < 1e-10);
        prop_assert!(v.dot(&(ca * v)).abs() < 1e-10);
        prop_assert!(((crb + ca) * v - m.coriolis_times(&v)).norm() < 1e-10);
    }

    /// Fossen 2021 ch. 3: M_RB (with r_g ≠ 0) and M are symmetric positive definite, and M⁻¹ is
    /// their inverse.
    #[test]
    fn mass_matrices_are_symmetric_positive_definite(rg in r3(0.3)) {
        let m = offset_vehicle(rg, [0.0, 0.0, -0.05]);
        let mrb = *m.mass_rigid_body();
        prop_assert!((mrb - mrb.transpose()).norm() < 1e-12);
        prop_assert!(mrb.cholesky().is_some());
        prop_assert!(m.mass_matrix().cholesky().is_some());
        prop_assert!((m.mass_matrix() * m.mass_inv() - Matrix6::identity()).norm() < 1e-12);
    }

    /// The diagonal fast path for M x and M⁻¹ x (r_g = 0) and the general path (r_g ≠ 0) both
    /// agree with the full matrix products.
    #[test]
    fn mass_products_match_the_matrices(x in v6(), rg in r3(0.2)) {
        for m in [paper(), offset_vehicle(rg, [0.0, 0.0, -0.05])] {
            prop_assert!((m.mul_mass(&x) - m.mass_matrix() * x).norm() < 1e-12);
            prop_assert!((m.mul_mass_inv(&x) - m.mass_inv() * x).norm() < 1e-14);
        }
    }

    /// g(η) equals Fossen 2021 eq. (4.6) written out component by component, for any W, B, r_g, r_b.
    #[test]
    fn restoring_matches_fossen_eq_4_6(
        phi in -3.0..3.0f64, theta in -1.5..1.5f64, psi in -3.0..3.0f64,
        rg in r3(0.2), rb in r3(0.2), w in 500.0..1500.0f64, b in 500.0..1500.0f64
    ) {
        let m = VehicleModel::new(&VehicleParams {
            r_g: rg, r_b: rb, weight: Some(w), buoyancy: Some(b), ..VehicleParams::default()
        }).unwrap();
        let (sp, cp, st, ct) = (phi.sin(), phi.cos(), theta.sin(), theta.cos());
        let [xg, yg, zg] = rg;
        let [xb, yb, zb] = rb;
        let expect = Vector6::new(
            (w - b) * st,
            -(w - b) * ct * sp,
            -(w - b) * ct * cp,
            -(yg * w - yb * b) * ct * cp + (zg * w - zb * b) * ct * sp,
            (zg * w - zb * b) * st + (xg * w - xb * b) * ct * cp,
            -(xg * w - xb * b) * ct * sp - (yg * w - yb * b) * st,
        );
        let g = m.restoring(&Vector6::new(1.0, 2.0, 3.0, phi, theta, psi));
        prop_assert!((g - expect).norm() < 1e-10);
    }

    /// The restoring potential U of `potential_energy` generates g: Jᵀ ∂U/∂η = g(η) (central
    /// differences), so dU/dt = vᵀ g and the energy balance of the passivity test is exact.
    #[test]
    fn restoring_is_the_gradient_of_the_potential(
        pose in proptest::array::uniform6(-1.2..1.2f64), rg in r3(0.2), rb in r3(0.2),
        w in 500.0..1500.0f64, b in 500.0..1500.0f64
    ) {
        let m = VehicleModel::new(&VehicleParams {
            r_g: rg, r_b: rb, weight: Some(w), buoyancy: Some(b), ..VehicleParams::default()
        }).unwrap();
        let eta = Vector6::from(pose);
        let eps = 1e-6;
        let mut grad = Vector6::zeros();
        for i in 0..6 {
            let mut e = Vector6::zeros();
            e[i] = eps;
            grad[i] = (m.potential_energy(&(eta + e)) - m.potential_energy(&(eta - e))) / (2.0 * eps);
        }
        let body = jacobian(&eta).unwrap().transpose() * grad;
        prop_assert!((body - m.restoring(&eta)).norm() < 1e-5, "{}", (body - m.restoring(&eta)).norm());
    }

    /// MODEL §1's relative-velocity form v̇ = ν̇_c + M⁻¹(τ + d − C_RB(v_r)v_r − C_A(v_r)v_r − D v_r − g)
    /// equals Fossen's original M_RB v̇ + C_RB(v)v + M_A v̇_r + C_A(v_r)v_r + D(v_r)v_r + g = τ + d
    /// for an irrotational current constant in NED (Fossen 2021 ch. 10, Property 10.1), even with
    /// r_g ≠ 0.
    #[test]
    fn relative_velocity_form_matches_fossen_form(
        pose in proptest::array::uniform6(-1.2..1.2f64), v in v6(), tau in v6(), d in v6(),
        vc in r3(1.0), rg in r3(0.2)
    ) {
        let m = offset_vehicle(rg, [0.0, 0.0, -0.05]);
        let eta = Vector6::from(pose);
        let vc = Vector3::from(vc);
        let tau = tau * 100.0;
        let ours = m.body_acceleration(&eta, &v, &tau, &vc, &d);
        let r = auvswarm::core::vehicle::kinematics::rotation(&eta);
        let vcb = r.transpose() * vc;
        let nu_c = Vector6::new(vcb.x, vcb.y, vcb.z, 0.0, 0.0, 0.0);
        let omega = Vector3::new(v[3], v[4], v[5]);
        let ncd = -omega.cross(&vcb);
        let nu_c_dot = Vector6::new(ncd.x, ncd.y, ncd.z, 0.0, 0.0, 0.0);
        let vr = v - nu_c;
        let rhs = tau + d - m.coriolis_rb(&v) * v - m.coriolis_added(&vr) * vr
            - m.damping(&vr) * vr - m.restoring(&eta) + m.mass_added() * nu_c_dot;
        let fossen = m.mass_inv() * rhs;
        prop_assert!((ours - fossen).norm() < 1e-10, "{}", (ours - fossen).norm());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    /// Passivity (Fossen 2021 ch. 3/6 skew-symmetry, eq. 4.6 potential): with no input, no current,
    /// W = B and r_b directly above r_g, dE/dt = −vᵀD(v)v ≤ 0, so the total energy
    /// ½vᵀMv + U(η) never rises over a 100 s RK4 run (h = 0.01 s) from a random initial state.
    #[test]
    fn energy_never_rises_without_input(
        pose in proptest::array::uniform6(-0.4..0.4f64),
        lin in proptest::array::uniform3(-0.5..0.5f64),
        ang in proptest::array::uniform3(-0.3..0.3f64),
        rg in r3(0.05), bg in 0.02..0.1f64
    ) {
        let m = offset_vehicle(rg, [rg[0], rg[1], rg[2] - bg]);
        let mut x = PlantState::new(
            Vector6::from(pose),
            Vector6::new(lin[0], lin[1], lin[2], ang[0], ang[1], ang[2]),
        );
        let zero6 = Vector6::zeros();
        let zero3 = Vector3::zeros();
        let h = 0.01;
        let e0 = m.energy(&x);
        let tol = 1e-12 * e0 + 1e-12;
        let mut e_prev = e0;
        for k in 0..10_000u32 {
            let t = k as f64 * h;
            rk4_step(|_, y| m.state_derivative(y, &zero6, &zero3, &zero6), t, h, &mut x).unwrap();
            let e = m.energy(&x);
            prop_assert!(e <= e_prev + tol, "step {k}: E rose from {e_prev} to {e}");
            e_prev = e;
        }
        prop_assert!(x.is_finite());
        prop_assert!(e_prev < 1e-3 * e0 + 1e-12, "E(100 s) = {e_prev} of E(0) = {e0}");
    }
}

/// Runs the paper's vehicle under a constant body force from rest for `seconds` at h = 0.01 s.
fn run_constant(tau: Vector6, vc: Vector3, seconds: f64) -> PlantState {
    let m = paper();
    let mut x = PlantState::default();
    let h = 0.01;
    let zero = Vector6::zeros();
    for k in 0..(seconds / h) as u32 {
        rk4_step(
            |_, y| m.state_derivative(y, &tau, &vc, &zero),
            k as f64 * h,
            h,
            &mut x,
        )
        .unwrap();
    }
    x
}

/// Steady surge (MODEL §1, paper Table 2): under constant τ₁ the surge speed settles at the
/// positive root of τ₁ = d_L u + d_Q u², u = (−d_L + √(d_L² + 4 d_Q τ₁)) / (2 d_Q); τ₁ = 20 N gives
/// 0.561 m/s, below the ~0.8 m/s open-loop stability limit. The other channels stay exactly zero.
#[test]
fn steady_surge_matches_the_damping_root() {
    let (dl, dq, tau1): (f64, f64, f64) = (21.9, 24.5, 20.0);
    let root = (-dl + (dl * dl + 4.0 * dq * tau1).sqrt()) / (2.0 * dq);
    let x = run_constant(
        Vector6::new(tau1, 0.0, 0.0, 0.0, 0.0, 0.0),
        Vector3::zeros(),
        120.0,
    );
    assert!((x.v[0] - root).abs() < 1e-9, "u = {} vs {root}", x.v[0]);
    assert!((root - 0.5610).abs() < 1e-3);
    for k in 1..6 {
        assert_eq!(x.v[k], 0.0);
        assert_eq!(x.eta[k], 0.0);
    }
}

/// Relative-velocity form (MODEL §1, Fossen 2021 ch. 10): in a current of 0.3 m/s along the surge
/// axis the damping sees u_r = u − 0.3, so the ground speed settles at root + 0.3.
#[test]
fn steady_surge_in_a_following_current() {
    let (dl, dq, tau1): (f64, f64, f64) = (21.9, 24.5, 20.0);
    let root = (-dl + (dl * dl + 4.0 * dq * tau1).sqrt()) / (2.0 * dq);
    let x = run_constant(
        Vector6::new(tau1, 0.0, 0.0, 0.0, 0.0, 0.0),
        Vector3::new(0.3, 0.0, 0.0),
        120.0,
    );
    assert!((x.v[0] - (root + 0.3)).abs() < 1e-9, "u = {}", x.v[0]);
    // Without thrust the vehicle drifts with the current.
    let drift = run_constant(Vector6::zeros(), Vector3::new(0.3, 0.0, 0.0), 120.0);
    assert!((drift.v[0] - 0.3).abs() < 1e-9);
}

/// RK4 is fourth order (MODEL §7): on ÿ = −y with exact solution (cos t, −sin t), halving h cuts the
/// error at t = 10 s by 2⁴ = 16.
#[test]
fn rk4_is_fourth_order_on_a_linear_ode() {
    let err = |h: f64| {
        let mut y = Vector2::new(1.0, 0.0);
        let n = (10.0 / h).round() as u32;
        for k in 0..n {
            rk4_step(
                |_, y: &Vector2<f64>| Ok(Vector2::new(y[1], -y[0])),
                k as f64 * h,
                h,
                &mut y,
            )
            .unwrap();
        }
        (y - Vector2::new(10f64.cos(), -10f64.sin())).norm()
    };
    let (e1, e2, e3) = (err(0.1), err(0.05), err(0.025));
    for ratio in [e1 / e2, e2 / e3] {
        assert!((14.0..18.5).contains(&ratio), "ratio {ratio}");
    }
}

/// RK4 order on the plant itself (MODEL §7): the paper vehicle without quadratic damping, with a
/// fault active from t = 0 (b(t) smooth for t ≥ Tf), a constant current and a sinusoidal body
/// force, integrated 4 s; the error against h = 0.5 ms falls ≈16× per halving of h.
#[test]
fn rk4_is_fourth_order_on_the_plant() {
    // |v_r|∘v_r is only C¹ where a velocity component crosses zero, which locally costs RK4 its
    // order; this smooth case turns the quadratic damping off and keeps everything else.
    let smooth = VehicleParams {
        damping_quadratic: [0.0; 6],
        ..VehicleParams::default()
    };
    let mut plant = Plant::new(VehicleModel::new(&smooth).unwrap());
    plant.actuators.fault = Some(ActuatorFault {
        onset_s: 0.0,
        severity: [1.0; 6],
        health: [0.5, 0.5, 0.5, 0.7, 0.7, 0.7],
        bias: [4.0; 6],
    });
    plant.external = Some(ExternalForce {
        amplitude: [5.0, 3.0, 0.0, 1.0, 0.0, 2.0],
        omega: [1.0, 2.0, 0.0, 0.5, 0.0, 1.5],
        ..ExternalForce::default()
    });
    let tau = Vector6::new(80.0, -40.0, 20.0, 10.0, -15.0, 25.0);
    let vc = Vector3::new(0.3, 0.17, 0.0);
    let x0 = PlantState::new(
        Vector6::new(1.0, 2.0, 3.0, 0.1, -0.05, 0.3),
        Vector6::new(0.3, 0.1, -0.1, 0.1, 0.05, -0.1),
    );
    let run = |h: f64| {
        let mut x = x0;
        for k in 0..(4.0 / h).round() as u32 {
            plant.step(k as f64 * h, h, &mut x, &tau, &vc).unwrap();
        }
        x
    };
    let reference = run(0.0005);
    let err = |h: f64| (run(h) - reference).to_vector().norm();
    let (e1, e2, e3) = (err(0.08), err(0.04), err(0.02));
    for ratio in [e1 / e2, e2 / e3] {
        assert!(
            (15.0..17.0).contains(&ratio),
            "ratio {ratio} ({e1}, {e2}, {e3})"
        );
    }
}

/// MODEL §1: at θ = ±90° the state derivative is `Err(Singular)`, never NaN, and a failed RK4 step
/// leaves the state as it was; v̇ alone (which needs only R) stays finite.
#[test]
fn singular_pitch_is_an_error_not_nan() {
    let plant = Plant::new(paper());
    let zero6 = Vector6::zeros();
    let zero3 = Vector3::zeros();
    for theta in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
        let x = PlantState::new(
            Vector6::new(0.0, 0.0, 0.0, 0.1, theta, 0.2),
            Vector6::repeat(0.1),
        );
        assert!(matches!(
            plant.model.state_derivative(&x, &zero6, &zero3, &zero6),
            Err(SimError::Singular { .. })
        ));
        let mut y = x;
        assert!(matches!(
            plant.step(0.0, 0.001, &mut y, &zero6, &zero3),
            Err(SimError::Singular { .. })
        ));
        assert_eq!(y, x);
        let a = plant
            .model
            .body_acceleration(&x.eta, &x.v, &zero6, &zero3, &zero6);
        assert!(a.iter().all(|z| z.is_finite()));
    }
}

/// Paper Tables 1-2 as decoded in MODEL §1 are the default, and `{}` deserialises to them.
#[test]
fn default_is_the_paper_vehicle() {
    let p = VehicleParams::default();
    assert_eq!(p.mass, 92.0);
    assert_eq!(p.inertia, [49.0, 84.0, 79.0]);
    assert_eq!(p.added_mass, [40.6, 82.3, 114.6, 55.7, 76.5, 59.1]);
    assert_eq!(p.damping_linear, [21.9, 47.4, 53.5, 71.9, 97.3, 86.9]);
    assert_eq!(p.damping_quadratic, [24.5, 34.7, 40.2, 42.1, 48.3, 39.3]);
    assert_eq!(p.r_b, [0.0, 0.0, -0.05]);
    assert_eq!(serde_json::from_str::<VehicleParams>("{}").unwrap(), p);
    assert!(serde_json::from_str::<VehicleParams>(r#"{"mas": 1}"#).is_err());
    let m = paper();
    let diag = Vector6::new(132.6, 174.3, 206.6, 104.7, 160.5, 138.1);
    assert!((m.mass_matrix() - Matrix6::from_diagonal(&diag)).norm() < 1e-12);
    // MODEL §1: g = [0, 0, 0, W·BG·cosθ·sinφ, W·BG·sinθ, 0], BG = 0.05 m, W = m·9.81.
    let eta = Vector6::new(0.0, 0.0, 0.0, 0.3, 0.2, 0.0);
    let wbg = 92.0 * 9.81 * 0.05;
    let g = m.restoring(&eta);
    let expect = Vector6::new(
        0.0,
        0.0,
        0.0,
        wbg * 0.2f64.cos() * 0.3f64.sin(),
        wbg * 0.2f64.sin(),
        0.0,
    );
    assert!((g - expect).norm() < 1e-12);
}

/// Paper sec. 4.1 / MODEL §1: the nominal model scales m, I, M_A, D_L, D_Q by 0.7, so W_nom = B_nom
/// = 0.7 m g; BG is unchanged.
#[test]
fn nominal_model_is_seventy_percent() {
    let p = VehicleParams::default();
    let n = p.nominal(0.7);
    assert!((n.mass - 64.4).abs() < 1e-12);
    assert!((n.inertia[1] - 58.8).abs() < 1e-12);
    assert!((n.added_mass[2] - 80.22).abs() < 1e-12);
    assert!((n.damping_linear[0] - 15.33).abs() < 1e-12);
    assert!((n.damping_quadratic[5] - 27.51).abs() < 1e-12);
    assert_eq!((n.r_g, n.r_b, n.gravity), (p.r_g, p.r_b, p.gravity));
    assert!((n.weight_n() - 0.7 * 92.0 * 9.81).abs() < 1e-9);
    assert_eq!(n.weight_n(), n.buoyancy_n());
    let truth = VehicleModel::new(&p).unwrap();
    let nominal = VehicleModel::new(&n).unwrap();
    assert!((nominal.mass_matrix() - truth.mass_matrix() * 0.7).norm() < 1e-12);
    // Explicit W and B are scaled too.
    let wb = VehicleParams {
        weight: Some(1000.0),
        buoyancy: Some(1010.0),
        ..p
    }
    .nominal(0.5);
    assert_eq!((wb.weight, wb.buoyancy), (Some(500.0), Some(505.0)));
}

/// Validation names the bad field: `<field>.added_mass[2]: must be >= 0`.
#[test]
fn validation_names_the_field() {
    let p = VehicleParams {
        added_mass: [1.0, 1.0, -1.0, 1.0, 1.0, 1.0],
        ..VehicleParams::default()
    };
    let e = p.validate("vehicles[3].params").unwrap_err().to_string();
    assert!(
        e.starts_with("vehicles[3].params.added_mass[2]: must be >= 0"),
        "{e}"
    );
    let e = VehicleModel::new(&p).unwrap_err().to_string();
    assert!(e.starts_with("vehicle.added_mass[2]"), "{e}");
    let p = VehicleParams {
        mass: 0.0,
        ..VehicleParams::default()
    };
    assert!(
        p.validate("v")
            .unwrap_err()
            .to_string()
            .starts_with("v.mass:")
    );
    let p = VehicleParams {
        inertia: [1.0, f64::NAN, 1.0],
        ..VehicleParams::default()
    };
    assert!(
        p.validate("v")
            .unwrap_err()
            .to_string()
            .starts_with("v.inertia[1]")
    );
    assert!(VehicleParams::default().validate("v").is_ok());
}

/// Determinism (MODEL §7): the same seed and inputs give a bit-identical trajectory with the
/// current and a fault active; the integer clock t = k·h is used throughout.
#[test]
fn plant_runs_are_bit_identical() {
    let run = || {
        let mut plant = Plant::new(paper());
        plant.actuators = Actuators {
            tau_max: Vector6::repeat(300.0),
            fault: Some(ActuatorFault {
                onset_s: 0.5,
                severity: [1.0; 6],
                health: [0.9; 6],
                bias: [10.0, 10.0, 10.0, 4.0, 4.0, 4.0],
            }),
        };
        let mut current = Current::new(&CurrentParams::default());
        let mut rng = stream(11, CURRENT_STREAM);
        let mut x = PlantState::default();
        let tau_sat = plant
            .actuators
            .saturate(&Vector6::new(50.0, 0.0, 0.0, 0.0, 0.0, 5.0));
        let (ts, n_sub) = (0.01, 10u32);
        let h = ts / n_sub as f64;
        let mut out = Vec::new();
        for sample in 0..200u32 {
            let vc = current.velocity_ned();
            for sub in 0..n_sub {
                let k = sample * n_sub + sub;
                plant.step(k as f64 * h, h, &mut x, &tau_sat, &vc).unwrap();
            }
            current.step(&mut rng, ts);
            out.extend(x.to_vector().iter().map(|z| z.to_bits()));
        }
        out
    };
    assert_eq!(run(), run());
}

//! Actuators and environment (MODEL §1, paper eq. 3-5 and sec. 4.1): saturation per channel, the
//! fault model, the Gauss–Markov current and the external force d(t).

use auvswarm::core::math::Vector6;
use auvswarm::core::rng::{CURRENT_STREAM, SimRng, stream};
use auvswarm::core::vehicle::{
    ActuatorFault, Actuators, Current, CurrentDiscretisation, CurrentParams, ExternalForce,
};
use proptest::prelude::*;
use rand::RngExt;

/// The fault of AUV-1 in paper sec. 4.1 (MODEL §1 table).
fn auv1_fault() -> ActuatorFault {
    ActuatorFault {
        onset_s: 10.0,
        severity: [1.0; 6],
        health: [0.5, 0.5, 0.5, 0.7, 0.7, 0.7],
        bias: [4.0; 6],
    }
}

/// Paper eq. 5: b_k(t) = 0 before Tf and 1 − exp(−af_k (t − Tf)) from Tf on, per channel.
#[test]
fn fault_profile_has_the_shape_of_eq_5() {
    let mut f = auv1_fault();
    f.severity = [1.0, 2.0, 0.5, 0.5, 10.0, 1.0];
    let act = Actuators {
        tau_max: Vector6::repeat(300.0),
        fault: Some(f.clone()),
    };
    assert_eq!(act.fault_profile(0.0), Vector6::zeros());
    assert_eq!(act.fault_profile(9.999_999), Vector6::zeros());
    assert_eq!(act.fault_profile(10.0), Vector6::zeros());
    let mut prev = Vector6::zeros();
    for i in 1..=2000 {
        let t = 10.0 + i as f64 * 0.01;
        let b = act.fault_profile(t);
        for k in 0..6 {
            let expected = 1.0 - (-f.severity[k] * (t - 10.0)).exp();
            assert!((b[k] - expected).abs() < 1e-15, "t = {t}, k = {k}");
            assert!(b[k] >= prev[k] && b[k] <= 1.0);
        }
        prev = b;
    }
    assert_eq!(act.fault_profile(1e6), Vector6::repeat(1.0));
    // No fault: no profile.
    assert_eq!(Actuators::default().fault_profile(50.0), Vector6::zeros());
}

/// Paper eq. 3-4: τ_act = sat(τ) + B(t)((E − I) sat(τ) + τ̄) → E sat(τ) + τ̄ as t → ∞, equals sat(τ)
/// before the onset, and is not saturated again.
#[test]
fn fault_output_tends_to_health_times_sat_plus_bias() {
    let f = auv1_fault();
    let act = Actuators {
        tau_max: Vector6::repeat(300.0),
        fault: Some(f.clone()),
    };
    let tau = Vector6::new(500.0, -120.0, 30.0, -400.0, 0.0, 299.0);
    let sat = act.saturate(&tau);
    assert_eq!(sat, Vector6::new(300.0, -120.0, 30.0, -300.0, 0.0, 299.0));
    assert_eq!(act.output(&sat, 9.99), sat);
    let limit = Vector6::from(f.health).component_mul(&sat) + Vector6::from(f.bias);
    let late = act.output(&sat, 10.0 + 60.0);
    assert!((late - limit).norm() < 1e-9, "{late} vs {limit}");
    // Midway: exactly the eq. 4 formula.
    let t = 11.0;
    let b = 1.0 - (-1.0f64).exp();
    let mid = act.output(&sat, t);
    for k in 0..6 {
        let expect = sat[k] + b * ((f.health[k] - 1.0) * sat[k] + f.bias[k]);
        assert!((mid[k] - expect).abs() < 1e-12);
    }
    // A bias on a saturated channel pushes past τ_max: the output is not saturated again (MODEL §1).
    let full = Actuators {
        tau_max: Vector6::repeat(300.0),
        fault: Some(ActuatorFault {
            health: [1.0; 6],
            ..f
        }),
    };
    assert!((full.output(&Vector6::repeat(300.0), 1e3)[0] - 304.0).abs() < 1e-12);
}

/// Paper eq. 3 per channel with distinct limits.
#[test]
fn saturation_is_per_channel() {
    let act = Actuators {
        tau_max: Vector6::new(10.0, 20.0, 30.0, 40.0, 50.0, 60.0),
        fault: None,
    };
    let tau = Vector6::new(5.0, -25.0, 30.0, -100.0, 49.9, 1e9);
    assert_eq!(
        act.saturate(&tau),
        Vector6::new(5.0, -20.0, 30.0, -40.0, 49.9, 60.0)
    );
    // Without a fault the output is sat(τ) at all times.
    assert_eq!(act.output(&act.saturate(&tau), 1e3), act.saturate(&tau));
}

proptest! {
    /// sat is the identity inside the box, ±τ_max outside, per channel (paper eq. 3).
    #[test]
    fn saturation_properties(tau in proptest::array::uniform6(-1000.0..1000.0f64),
                             lim in proptest::array::uniform6(1.0..500.0f64)) {
        let act = Actuators { tau_max: Vector6::from(lim), fault: None };
        let s = act.saturate(&Vector6::from(tau));
        for k in 0..6 {
            if tau[k].abs() < lim[k] {
                prop_assert_eq!(s[k], tau[k]);
            } else {
                prop_assert_eq!(s[k], lim[k].copysign(tau[k]));
            }
        }
    }
}

/// Validation names the offending field.
#[test]
fn fault_and_limits_validation_name_the_field() {
    let mut f = auv1_fault();
    f.health[3] = 0.0;
    let err = f.validate("vehicles[1].fault").unwrap_err().to_string();
    assert!(
        err.starts_with("vehicles[1].fault.health[3]: must be in (0, 1]"),
        "{err}"
    );
    let mut f = auv1_fault();
    f.severity[0] = -1.0;
    assert!(
        f.validate("f")
            .unwrap_err()
            .to_string()
            .starts_with("f.severity[0]")
    );
    let act = Actuators {
        tau_max: Vector6::new(1.0, 1.0, 0.0, 1.0, 1.0, 1.0),
        fault: None,
    };
    assert!(
        act.validate("a")
            .unwrap_err()
            .to_string()
            .starts_with("a.tau_max[2]")
    );
    assert!(Actuators::default().validate("a").is_ok());
    assert!(auv1_fault().validate("f").is_ok());
}

/// Serde: unknown fields are rejected (deny_unknown_fields), and the fault round-trips.
#[test]
fn fault_serde_round_trip_and_strictness() {
    let f = auv1_fault();
    let json = serde_json::to_string(&f).unwrap();
    assert_eq!(serde_json::from_str::<ActuatorFault>(&json).unwrap(), f);
    let bad = r#"{"onset_s":1,"severity":[1,1,1,1,1,1],"health":[1,1,1,1,1,1],"bias":[0,0,0,0,0,0],"x":1}"#;
    assert!(serde_json::from_str::<ActuatorFault>(bad).is_err());
}

/// Runs the current for `n` samples after a burn-in; returns (mean, variance) of the speed.
fn current_moments(p: &CurrentParams, seed: u64, ts: f64, n: usize) -> (f64, f64) {
    let mut c = Current::new(p);
    let mut rng = stream(seed, CURRENT_STREAM);
    for _ in 0..2000 {
        c.step(&mut rng, ts);
    }
    let (mut s, mut s2) = (0.0, 0.0);
    for _ in 0..n {
        c.step(&mut rng, ts);
        s += c.speed();
        s2 += c.speed() * c.speed();
    }
    let mean = s / n as f64;
    (mean, s2 / n as f64 - mean * mean)
}

/// Paper sec. 4.1 / MODEL §1: the "sample" option's recursion Vc(k+1) = Vc + Ts(w − μVc) is AR(1) with
/// coefficient φ = 1 − μTs, so its mean is mean/μ and its exact stationary variance is
/// Ts²σ²/(1 − φ²). Over 2·10⁶ samples the effective sample size is N(1−φ)/(1+φ) ≈ 3·10⁴, so the
/// mean is known to ±3·10⁻⁴ (1σ) and the variance to ±1 % (1σ); the tolerances are about 5σ.
#[test]
fn sample_current_has_the_ar1_stationary_moments() {
    let p = CurrentParams {
        discretisation: CurrentDiscretisation::Sample,
        ..CurrentParams::default()
    };
    let ts = 0.01;
    let (mean, var) = current_moments(&p, 42, ts, 2_000_000);
    let var_exact = ts * ts * 1.0 / (1.0 - (1.0 - 3.0 * ts).powi(2));
    assert!((p.stationary_variance(ts) - var_exact).abs() < 1e-15);
    assert!((mean - 1.0 / 3.0).abs() < 1.5e-3, "mean {mean}");
    assert!(
        (var / var_exact - 1.0).abs() < 0.05,
        "var {var} vs {var_exact}"
    );
    // MODEL §1: the steady spread is about 0.04 m/s.
    assert!((var.sqrt() - 0.041).abs() < 0.003);
}

/// The "continuous" (Euler–Maruyama) reading, the default: mean/μ and stationary variance Ts σ²/(1 − (1−μTs)²)
/// (spread ≈ 0.41 m/s, MODEL §1).
#[test]
fn continuous_current_has_its_stationary_moments() {
    let p = CurrentParams {
        discretisation: CurrentDiscretisation::Continuous,
        ..CurrentParams::default()
    };
    let ts = 0.01;
    let (mean, var) = current_moments(&p, 7, ts, 2_000_000);
    let var_exact = p.stationary_variance(ts);
    assert!((var_exact - ts / (1.0 - 0.97f64.powi(2))).abs() < 1e-12);
    // σ_mean ≈ 0.41 / √(3·10⁴) ≈ 2.4·10⁻³.
    assert!((mean - 1.0 / 3.0).abs() < 0.012, "mean {mean}");
    assert!(
        (var / var_exact - 1.0).abs() < 0.05,
        "var {var} vs {var_exact}"
    );
    assert!((var.sqrt() - 0.41).abs() < 0.03);
}

fn trace(seed: u64, n: usize) -> Vec<u64> {
    let mut c = Current::new(&CurrentParams::default());
    let mut rng = stream(seed, CURRENT_STREAM);
    (0..n)
        .map(|_| {
            c.step(&mut rng, 0.01);
            c.speed().to_bits()
        })
        .collect()
}

/// Determinism (DESIGN convention 4): one seed repeats bit for bit, two seeds differ.
#[test]
fn current_is_reproducible_per_seed() {
    assert_eq!(trace(1, 5000), trace(1, 5000));
    assert_ne!(trace(1, 5000), trace(2, 5000));
}

/// MODEL §1: vc_n = Vc (cos 30°, sin 30°, 0), Vc(0) = 1/μ; disabled means zero and no draws;
/// set_params keeps the present speed.
#[test]
fn current_direction_initial_speed_and_switches() {
    let p = CurrentParams::default();
    let c = Current::new(&p);
    assert!((c.speed() - 1.0 / 3.0).abs() < 1e-15);
    let vc = c.velocity_ned();
    let h = 30f64.to_radians();
    assert!((vc - nalgebra::Vector3::new(h.cos(), h.sin(), 0.0) / 3.0).norm() < 1e-15);

    let off = CurrentParams {
        enabled: false,
        ..p.clone()
    };
    let mut c = Current::new(&off);
    let mut rng = stream(3, CURRENT_STREAM);
    let mut reference: SimRng = stream(3, CURRENT_STREAM);
    c.step(&mut rng, 0.01);
    assert_eq!(c.velocity_ned(), nalgebra::Vector3::zeros());
    assert_eq!(rng.random::<u64>(), reference.random::<u64>());

    let mut c = Current::new(&CurrentParams {
        initial_speed: Some(0.8),
        ..p.clone()
    });
    c.set_params(&CurrentParams {
        heading_deg: 90.0,
        ..p
    });
    assert_eq!(c.speed(), 0.8);
    assert!((c.velocity_ned() - nalgebra::Vector3::new(0.0, 0.8, 0.0)).norm() < 1e-15);
}

/// Validation of the current names the field; the sample-time check enforces 0 < μTs < 2.
#[test]
fn current_validation() {
    let p = CurrentParams::default();
    assert!(p.validate("current").is_ok());
    let bad = CurrentParams {
        mu: 0.0,
        ..p.clone()
    };
    assert!(
        bad.validate("current")
            .unwrap_err()
            .to_string()
            .starts_with("current.mu")
    );
    let bad = CurrentParams {
        noise_variance: -1.0,
        ..p.clone()
    };
    assert!(
        bad.validate("current")
            .unwrap_err()
            .to_string()
            .starts_with("current.noise_variance")
    );
    assert!(p.validate_sample_time("dt", 0.01).is_ok());
    assert!(p.validate_sample_time("dt", 0.7).is_err());
    // Serde: an empty object is the paper's current; names are snake_case.
    let d: CurrentParams = serde_json::from_str("{}").unwrap();
    assert_eq!(d, p);
    let c: CurrentParams = serde_json::from_str(r#"{"discretisation":"continuous"}"#).unwrap();
    assert_eq!(c.discretisation, CurrentDiscretisation::Continuous);
    assert!(serde_json::from_str::<CurrentParams>(r#"{"speed":1}"#).is_err());
}

/// d(t)_k = offset_k + amplitude_k sin(ω_k t + phase_k) (MODEL §1, optional); default zero.
#[test]
fn external_force_is_a_sinusoid_per_channel() {
    let zero = ExternalForce::default();
    assert!(zero.is_zero());
    assert_eq!(zero.at(12.3), Vector6::zeros());
    let f = ExternalForce {
        amplitude: [10.0, 0.0, 0.0, 0.0, 0.0, 2.0],
        omega: [0.5, 0.0, 0.0, 0.0, 0.0, 1.0],
        phase: [0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
        offset: [0.0, 3.0, 0.0, 0.0, 0.0, 0.0],
    };
    let t = 2.0;
    let d = f.at(t);
    assert!((d[0] - 10.0 * (0.5 * t + 0.1f64).sin()).abs() < 1e-15);
    assert_eq!(d[1], 3.0);
    assert!((d[5] - 2.0 * t.sin()).abs() < 1e-15);
    assert!(f.validate("d").is_ok());
    let g: ExternalForce = serde_json::from_str(r#"{"offset":[1,0,0,0,0,0]}"#).unwrap();
    assert_eq!(g.at(5.0)[0], 1.0);
}

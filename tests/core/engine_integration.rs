//! The multirate integration (docs/integration.md): the plant at the control sample, the
//! observer at h = Ts / n_sub against the interpolated pose. Measured against the step-study
//! reference (coupled RK4, n_sub = 20) with the tolerances of `engine_convergence`, the same
//! ones the default coupled scheme at n_sub = 10 meets; deterministic; validated.

use auvswarm::core::error::SimError;
use auvswarm::core::scenario::{self, IntegrationParams, IntegrationScheme, ObserverMethod};
use auvswarm::core::sim::{Simulation, Summary};

fn run(n_sub: u32, integration: IntegrationParams) -> Summary {
    let mut s = scenario::paper();
    s.n_sub = n_sub;
    s.integration = integration;
    s.telemetry.every = 100;
    let mut sim = Simulation::new(s, None).unwrap();
    sim.run_to_end();
    sim.summary()
}

fn multirate(plant_steps: u32, observer_method: ObserverMethod) -> IntegrationParams {
    IntegrationParams {
        scheme: IntegrationScheme::Multirate,
        plant_steps,
        observer_method,
    }
}

fn norm(v: &[f64; 6]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The largest deviation from `reference` as a fraction of each tolerance of
/// `engine_convergence` (1.0 = at the tolerance): settling, overshoot, observer RMS, triggers.
fn deviation(reference: &Summary, b: &Summary) -> [f64; 4] {
    let mut worst = [0.0f64; 4];
    for (fa, fb) in reference.followers.iter().zip(&b.followers) {
        assert_eq!(fa.bound_exits, fb.bound_exits, "follower {}", fa.id);
        assert_eq!(fa.samples_outside_bound, fb.samples_outside_bound);
        assert_eq!(fa.phases.len(), fb.phases.len());
        for (pa, pb) in fa.phases.iter().zip(&fb.phases) {
            let (sa, sb) = (pa.settling_time_s.unwrap(), pb.settling_time_s.unwrap());
            worst[0] = worst[0].max((sa - sb).abs() / (0.01 * sa).max(0.02));
            let (oa, ob) = (pa.overshoot_percent, pb.overshoot_percent);
            worst[1] = worst[1].max((oa - ob).abs() / (0.05 * oa).max(0.5));
        }
        let (ea, eb) = (
            norm(&fa.observer_rms_error.disturbance),
            norm(&fb.observer_rms_error.disturbance),
        );
        worst[2] = worst[2].max((ea - eb).abs() / (0.05 * ea));
        let ta = fa.triggers.iter().sum::<u64>() as f64;
        let tb = fb.triggers.iter().sum::<u64>() as f64;
        worst[3] = worst[3].max((ta - tb).abs() / (0.1 * ta));
    }
    worst
}

/// A [`deviation`] as the docs' tables give it.
fn of_the_tolerance(d: &[f64; 4]) -> String {
    format!(
        "settling {:.2}, overshoot {:.2}, observer RMS {:.2}, triggers {:.2} of the tolerance",
        d[0], d[1], d[2], d[3]
    )
}

#[test]
fn multirate_meets_the_step_study_tolerances() {
    let reference = run(20, IntegrationParams::default());
    for (name, n_sub, integration) in [
        ("coupled, n_sub 10", 10, IntegrationParams::default()),
        ("multirate rk4", 10, multirate(1, ObserverMethod::Rk4)),
        ("multirate rk3", 10, multirate(1, ObserverMethod::Rk3)),
        (
            "multirate rk4, 2 plant steps",
            10,
            multirate(2, ObserverMethod::Rk4),
        ),
    ] {
        let d = deviation(&reference, &run(n_sub, integration));
        eprintln!("{name}: {}", of_the_tolerance(&d));
        assert!(d.iter().all(|&x| x <= 1.0), "{name}: {d:?}");
    }
}

/// The observer step is what the scheme keeps at 1 ms: at 2 ms it leaves the tolerances
/// (MODEL §7), and so it does at 1.25 ms (n_sub 8) under either explicit method, so a cheaper
/// observer step is not on offer. n_sub 9 (1.11 ms) is printed, not asserted: it sits at the
/// edge (docs/integration.md, the table of observer steps).
#[test]
fn the_observer_still_needs_a_millisecond() {
    let reference = run(20, IntegrationParams::default());
    for (n_sub, method, must_fail) in [
        (9, ObserverMethod::Rk3, false),
        (9, ObserverMethod::Rk4, false),
        (8, ObserverMethod::Rk3, true),
        (8, ObserverMethod::Rk4, true),
        (5, ObserverMethod::Rk4, true),
    ] {
        let d = deviation(&reference, &run(n_sub, multirate(1, method)));
        eprintln!("n_sub {n_sub}, {method:?}: {}", of_the_tolerance(&d));
        if must_fail {
            assert!(
                d.iter().any(|&x| x > 1.0),
                "n_sub {n_sub}, {method:?}: {d:?}"
            );
        }
    }
}

#[test]
fn multirate_is_deterministic_and_differs_from_coupled() {
    let mut s = scenario::paper();
    s.duration_s = 5.0;
    s.integration = multirate(1, ObserverMethod::Rk4);
    let go = |s: &scenario::Scenario| {
        let mut sim = Simulation::new(s.clone(), None).unwrap();
        sim.run_to_end();
        sim.telemetry().iter().map(|r| r.eta).collect::<Vec<_>>()
    };
    let (a, b) = (go(&s), go(&s));
    assert_eq!(a, b);
    let mut c = s.clone();
    c.integration = IntegrationParams::default();
    assert_ne!(a, go(&c));
}

#[test]
fn plant_steps_must_divide_n_sub() {
    for bad in [0, 3, 11] {
        let mut s = scenario::paper();
        s.integration = multirate(bad, ObserverMethod::Rk4);
        match Simulation::new(s, None) {
            Err(SimError::Invalid { field, message }) => {
                assert_eq!(field, "integration.plant_steps");
                assert!(message.contains("divide n_sub = 10"), "{message}");
            }
            Err(other) => panic!("{other:?}"),
            Ok(_) => panic!("plant_steps {bad} accepted"),
        }
    }
    let mut s = scenario::paper();
    s.integration = multirate(5, ObserverMethod::Rk3);
    assert!(Simulation::new(s.clone(), None).is_ok());
    // The coupled scheme ignores plant_steps.
    s.integration.scheme = IntegrationScheme::Coupled;
    s.integration.plant_steps = 3;
    assert!(Simulation::new(s, None).is_ok());
}

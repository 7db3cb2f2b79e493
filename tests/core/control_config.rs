//! Controller configuration (serde, presets, validation) and the event-trigger
//! policies (paper eq. 44-46, MODEL §5).

use auvswarm::core::control::trigger::{
    EventTrigger, TriggerInputs, TriggerParams, paper_condition, relative_fires,
};
use auvswarm::core::control::{
    AuxMode, ControllerConfig, FollowerSignals, FtitsmcParams, PpfntsmcParams,
};
use auvswarm::core::error::SimError;
use auvswarm::core::math::{Matrix6, Vector6};
use auvswarm::core::observer::EsoParams;

fn field_of(r: Result<(), SimError>) -> String {
    match r {
        Err(SimError::Invalid { field, .. }) => field,
        other => panic!("expected Invalid, got {other:?}"),
    }
}

/// MODEL §5, §9: an empty PPFNTSMC object is the preset `paper`.
#[test]
fn kind_only_is_the_paper_preset() {
    let c: ControllerConfig = serde_json::from_str(r#"{"kind":"ppfntsmc"}"#).unwrap();
    assert_eq!(c, ControllerConfig::default());
    let ControllerConfig::Ppfntsmc(p) = &c else {
        panic!()
    };
    assert_eq!(p.trigger, TriggerParams::Relative { m: 0.05, d0: 1.0 });
    assert_eq!(p.aux.mode, AuxMode::Paper);
    assert_eq!(p.performance.rho_inf, [0.1; 6]);
    assert!(c.validate("controller").is_ok());
    let lit = ControllerConfig::paper_literal();
    assert!(lit.validate("controller").is_ok());
    let ControllerConfig::Ppfntsmc(l) = &lit else {
        panic!()
    };
    assert_eq!(
        l.trigger,
        TriggerParams::Paper {
            sigma3: 1.25,
            gamma: 2.0
        }
    );
}

#[test]
fn serde_round_trips() {
    let cases = [
        ControllerConfig::default(),
        ControllerConfig::paper_literal(),
        ControllerConfig::Ftitsmc(FtitsmcParams::default()),
        ControllerConfig::OpenLoop {
            tau: [1.0, -2.0, 3.0, 0.0, 0.5, -0.5],
        },
        ControllerConfig::Ppfntsmc(PpfntsmcParams {
            trigger: TriggerParams::Periodic,
            ..PpfntsmcParams::default()
        }),
    ];
    for c in cases {
        let s = serde_json::to_string(&c).unwrap();
        let back: ControllerConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(back, c, "{s}");
    }
    let e = EsoParams::paper_literal();
    let back: EsoParams = serde_json::from_str(&serde_json::to_string(&e).unwrap()).unwrap();
    assert_eq!(back, e);
    let e: EsoParams = serde_json::from_str("{}").unwrap();
    assert_eq!(e, EsoParams::default());
}

#[test]
fn partial_objects_and_scalar_rho_inf() {
    let c: ControllerConfig = serde_json::from_str(
        r#"{"kind":"ppfntsmc","k1":2.0,"trigger":{"policy":"relative","m":0.2},
            "aux":{"mode":"filtered"},"performance":{"rho_inf":0.05}}"#,
    )
    .unwrap();
    let ControllerConfig::Ppfntsmc(p) = c else {
        panic!()
    };
    assert_eq!(p.k1, 2.0);
    assert_eq!(p.k2, 1.2);
    assert_eq!(p.trigger, TriggerParams::Relative { m: 0.2, d0: 1.0 });
    assert_eq!(p.aux.mode, AuxMode::Filtered);
    assert_eq!(p.aux.kappa, 1000.0);
    assert_eq!(p.performance.rho_inf, [0.05; 6]);
    let c: ControllerConfig = serde_json::from_str(
        r#"{"kind":"ppfntsmc","performance":{"rho_inf":[0.1,0.1,0.1,0.05,0.05,0.05]}}"#,
    )
    .unwrap();
    let ControllerConfig::Ppfntsmc(p) = c else {
        panic!()
    };
    assert_eq!(p.performance.rho_inf[4], 0.05);
    let c: ControllerConfig = serde_json::from_str(r#"{"kind":"ftitsmc"}"#).unwrap();
    assert_eq!(c, ControllerConfig::Ftitsmc(FtitsmcParams::default()));
}

#[test]
fn unknown_fields_and_kinds_are_rejected() {
    for bad in [
        r#"{"kind":"ppfntsmc","k3":1}"#,
        r#"{"kind":"pid"}"#,
        r#"{"kind":"ppfntsmc","trigger":{"policy":"relative","sigma3":1}}"#,
        r#"{"kind":"ppfntsmc","aux":{"mode":"clamp"}}"#,
        r#"{"kind":"open_loop"}"#,
    ] {
        assert!(
            serde_json::from_str::<ControllerConfig>(bad).is_err(),
            "{bad}"
        );
    }
}

#[test]
fn validation_errors_name_the_field() {
    let with = |f: &dyn Fn(&mut PpfntsmcParams)| {
        let mut p = PpfntsmcParams::default();
        f(&mut p);
        field_of(ControllerConfig::Ppfntsmc(p).validate("controller"))
    };
    assert_eq!(with(&|p| p.k1 = -1.0), "controller.k1");
    assert_eq!(with(&|p| p.q = 1.5), "controller.q");
    assert_eq!(with(&|p| p.a1s = 1.8), "controller.a1s");
    assert_eq!(with(&|p| p.a2s = 1.0), "controller.a2s");
    assert_eq!(with(&|p| p.aux.zeta = 0.0), "controller.aux.zeta");
    assert_eq!(with(&|p| p.aux.substeps = 0), "controller.aux.substeps");
    assert_eq!(
        with(&|p| p.trigger = TriggerParams::Relative { m: -1.0, d0: 1.0 }),
        "controller.trigger.m"
    );
    assert_eq!(
        with(&|p| p.trigger = TriggerParams::Paper {
            sigma3: 1.0,
            gamma: f64::NAN
        }),
        "controller.trigger.gamma"
    );
    assert_eq!(
        with(&|p| p.performance.rho_inf[3] = 0.0),
        "controller.performance.rho_inf[3]"
    );
    assert_eq!(
        with(&|p| p.performance.nu = 1.5),
        "controller.performance.nu"
    );
    let f = FtitsmcParams {
        alpha: 1.2,
        ..FtitsmcParams::default()
    };
    assert_eq!(
        field_of(ControllerConfig::Ftitsmc(f).validate("c")),
        "c.alpha"
    );
    let o = ControllerConfig::OpenLoop {
        tau: [0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0],
    };
    assert_eq!(field_of(o.validate("c")), "c.tau[2]");
    let d = ControllerConfig::default();
    assert_eq!(
        field_of(d.validate_instance(0.05, 8.0, "followers[3]")),
        "followers[3].rho0"
    );
    assert_eq!(
        field_of(d.validate_instance(10.0, 0.0, "followers[3]")),
        "followers[3].tp_s"
    );
    assert!(d.validate_instance(16.0, 10.0, "f").is_ok());
}

fn inputs<'a>(s: &'a Vector6, e1: &'a Vector6, e2: &'a Vector6) -> TriggerInputs<'a> {
    TriggerInputs {
        t: 0.0,
        a_id: 1.0,
        lmax_g: 1.0,
        lmax_b: 1.0,
        s,
        eps1: e1,
        eps2: e2,
        delta: 0.0,
        sigma1: 0.0,
        sigma2: 0.0,
    }
}

/// A deterministic pseudo-random demand sequence.
fn demands(n: usize) -> Vec<Vector6> {
    (0..n)
        .map(|i| {
            Vector6::from_fn(|k, _| {
                50.0 * ((i as f64) * 0.37 + k as f64).sin() * (1.0 + 0.01 * i as f64)
            })
        })
        .collect()
}

/// `periodic` fires on every sample.
#[test]
fn periodic_fires_every_sample() {
    let mut tr = EventTrigger::new(&TriggerParams::Periodic);
    let z = Vector6::zeros();
    for u in demands(200) {
        assert_eq!(tr.update(&u, &inputs(&z, &z, &z)), [true; 6]);
        assert_eq!(*tr.held(), u);
    }
}

/// `relative` fires exactly when |de_k| >= m |u_k| + d0, de = u(t_k) - u(t).
#[test]
fn relative_fires_exactly_on_its_rule() {
    let (m, d0) = (0.05, 1.0);
    let mut tr = EventTrigger::new(&TriggerParams::Relative { m, d0 });
    let z = Vector6::zeros();
    let mut held = Vector6::zeros();
    let mut fired_count = 0;
    for (i, u) in demands(500).into_iter().enumerate() {
        let f = tr.update(&u, &inputs(&z, &z, &z));
        for k in 0..6 {
            let expect = i == 0 || (held[k] - u[k]).abs() >= m * u[k].abs() + d0;
            assert_eq!(f[k], expect, "sample {i} channel {k}");
            if expect {
                held[k] = u[k];
                fired_count += 1;
            }
        }
        assert_eq!(*tr.held(), held);
    }
    assert!(fired_count < 6 * 500 && fired_count > 6);
    assert!(relative_fires(1.0, 0.0, 0.05, 1.0));
    assert!(!relative_fires(1.4, 10.0, 0.05, 1.0));
    assert!(relative_fires(-1.5, 10.0, 0.05, 1.0));
}

/// Eq. 46 on hand values: coef = 0.5 a_id lmax(G) lmax(B).
#[test]
fn paper_condition_on_hand_values() {
    // a_id 1, lmax(G) 0.01, lmax(B) 20 -> coef 0.1; s = 2, de = 3; robust = 0.01 (5*1 + 5*2) = 0.15;
    // decay = 1.25 e^(-2*0.5) = 0.459849...; f = 0.1 * 13 - 0.15 * 2 - 0.459849 = 0.540151
    let decay = 1.25 * (-1.0f64).exp();
    let f = paper_condition(0.1, 2.0, 3.0, 0.15, decay);
    assert!((f - (1.3 - 0.3 - decay)).abs() < 1e-12);
    assert!((f - 0.540_150_6).abs() < 1e-6);

    let mut tr = EventTrigger::new(&TriggerParams::Paper {
        sigma3: 1.25,
        gamma: 2.0,
    });
    let s = Vector6::new(2.0, 2.0, 0.0, 0.1, 2.0, 2.0);
    let e1 = Vector6::repeat(1.0);
    let e2 = Vector6::repeat(2.0);
    let mut inp = TriggerInputs {
        t: 0.5,
        a_id: 1.0,
        lmax_g: 0.01,
        lmax_b: 20.0,
        s: &s,
        eps1: &e1,
        eps2: &e2,
        delta: 0.01,
        sigma1: 5.0,
        sigma2: 5.0,
    };
    assert!(tr.needs_lmax_g());
    assert_eq!(tr.update(&Vector6::zeros(), &inp), [true; 6]); // t0 always fires
    // de = 0 - u: channel 0: de = -3 -> f = 0.540 >= 0 fires; channel 1: de = -0.1 -> 0.1*4.01 - 0.3 - 0.46 < 0;
    // channel 2: s = 0, de = -3 -> 0.9 - 0 - 0.46 >= 0 fires; channel 3: s = 0.1, de = -1 -> 0.101 - 0.015 - 0.46 < 0.
    let u = Vector6::new(3.0, 0.1, 3.0, 1.0, 0.0, -30.0);
    inp.t = 0.5;
    let f = tr.update(&u, &inp);
    assert_eq!(f, [true, false, true, false, false, true]);
    assert_eq!(*tr.held(), Vector6::new(3.0, 0.0, 3.0, 0.0, 0.0, -30.0));
}

/// Non-finite signals are an error, never a panic or a NaN command.
#[test]
fn non_finite_inputs_are_diverged_errors() {
    for cfg in [
        ControllerConfig::default(),
        ControllerConfig::Ftitsmc(FtitsmcParams::default()),
    ] {
        let mut c = cfg.build(
            10.0,
            8.0,
            0.0,
            &Vector6::repeat(1.0),
            &Vector6::repeat(300.0),
        );
        let mut sg = FollowerSignals {
            t: 0.0,
            z1: Vector6::repeat(1.0),
            z2: Vector6::zeros(),
            f: Vector6::zeros(),
            g: Matrix6::identity() * 0.01,
            dl_hat: Vector6::zeros(),
            parent_accel: Vector6::zeros(),
            a_id: 1.0,
        };
        assert!(c.compute(&sg, 0.01).is_ok());
        sg.z2[4] = f64::NAN;
        assert!(matches!(c.compute(&sg, 0.01), Err(SimError::Diverged(m)) if m.contains("z2")));
        sg.z2[4] = 0.0;
        sg.g = Matrix6::zeros();
        assert!(
            matches!(c.compute(&sg, 0.01), Err(SimError::Diverged(m)) if m.contains("singular"))
        );
    }
}

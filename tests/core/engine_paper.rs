//! Acceptance tests of issue 4 on the `paper` preset (MODEL §6, §9; paper sec. 4):
//! reconfigurations, prescribed performance, observer, saturation, triggering,
//! the comparison controller, sub-step convergence and determinism.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use auvswarm::core::scenario::{self, Scenario};
use auvswarm::core::sim::{ReconfigurationCause, SimStatus, Simulation, Summary, VehicleState};

pub(crate) struct Run {
    pub(crate) summary: Summary,
    pub(crate) telemetry: Vec<VehicleState>,
}

fn run(s: Scenario) -> Run {
    let mut sim = Simulation::new(s, None).expect("scenario is valid");
    sim.run_to_end();
    Run {
        summary: sim.summary(),
        telemetry: sim.telemetry().iter().cloned().collect(),
    }
}

pub(crate) fn paper() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| run(scenario::paper()))
}

pub(crate) fn paper_ftitsmc() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let mut s = scenario::paper();
        s.controller = serde_json::from_str(r#"{"kind": "ftitsmc"}"#).unwrap();
        run(s)
    })
}

/// The paper run under a multirate scheme (`--integration` name), for the golden hashes.
pub(crate) fn paper_with(integration: &str) -> Run {
    let mut s = scenario::paper();
    s.integration = auvswarm::cli::run::integration_by_name(integration).expect("a known scheme");
    run(s)
}

fn rho_inf() -> f64 {
    0.1
}

#[test]
fn paper_run_finishes() {
    let r = paper();
    assert_eq!(
        r.summary.status,
        SimStatus::Finished,
        "{:?}",
        r.summary.status
    );
    assert_eq!(r.summary.samples, 10_000);
}

#[test]
fn reconfigurations_match_the_paper() {
    // MODEL §6: at 20 s 0→2, 2→3, 3→5, 5→4 (cost 19); at 70 s 2→①, 3→②, 4→③, 5→④
    // (cost 13) and the star at ② (cost 14).
    let rs = &paper().summary.reconfigurations;
    let loss = rs
        .iter()
        .find(|r| r.cause == ReconfigurationCause::CommLoss)
        .expect("comm loss reconfiguration");
    assert!((loss.t - 20.0).abs() < 1e-9);
    assert_eq!(loss.vehicle, Some(1));
    assert_eq!(
        loss.parent,
        BTreeMap::from([(2, 0), (3, 2), (5, 3), (4, 5)])
    );
    assert!((loss.tree_cost - 19.0).abs() < 1e-9, "{}", loss.tree_cost);
    let change = rs
        .iter()
        .find(|r| r.cause == ReconfigurationCause::FormationChange)
        .expect("formation change");
    assert!((change.t - 70.0).abs() < 1e-9);
    assert_eq!(
        change.assignment,
        Some(BTreeMap::from([(2, 0), (3, 1), (4, 2), (5, 3)]))
    );
    assert!((change.assignment_cost.unwrap() - 13.0).abs() < 1e-9);
    assert_eq!(
        change.parent,
        BTreeMap::from([(3, 0), (2, 3), (4, 3), (5, 3)])
    );
    assert!((change.tree_cost - 14.0).abs() < 1e-9);
}

#[test]
fn no_active_follower_ever_leaves_its_bound() {
    for f in &paper().summary.followers {
        assert_eq!(f.bound_exits, 0, "follower {}", f.id);
        assert_eq!(f.samples_outside_bound, 0, "follower {}", f.id);
    }
    // Cross-check against the telemetry itself: every active sample inside (-cl ρ, cu ρ).
    for r in &paper().telemetry {
        if r.active {
            let (z1, lower, upper) = (r.z1.unwrap(), r.lower.unwrap(), r.upper.unwrap());
            for k in 0..6 {
                assert!(
                    z1[k] > lower[k] && z1[k] < upper[k],
                    "follower {} channel {k} at t = {}: {} not in ({}, {})",
                    r.vehicle,
                    r.t,
                    z1[k],
                    lower[k],
                    upper[k]
                );
            }
        }
    }
}

#[test]
fn errors_settle_inside_rho_inf_within_each_performance_time() {
    let s = scenario::paper();
    for f in &paper().summary.followers {
        let tp = s.followers.iter().find(|x| x.id == f.id).unwrap().tp_s;
        for ph in &f.phases {
            if f.active_until_s.is_some_and(|t| ph.start_s >= t) {
                continue;
            }
            let settle = ph.settling_time_s.unwrap_or(f64::INFINITY);
            assert!(
                settle <= tp,
                "follower {} phase at {} s: settled after {settle} s > Tp = {tp} s",
                f.id,
                ph.start_s
            );
        }
    }
}

#[test]
fn final_errors_are_inside_rho_inf() {
    for f in &paper().summary.followers {
        if f.active_until_s.is_some() {
            assert!(
                f.max_abs_error_last_10s.is_none(),
                "lost follower {} has no final window",
                f.id
            );
            continue;
        }
        let m = f.max_abs_error_last_10s.expect("active at the end");
        for (k, e) in m.iter().enumerate() {
            assert!(*e <= rho_inf(), "follower {} channel {k}: {e}", f.id);
        }
    }
}

#[test]
fn observer_tracks_the_lumped_disturbance() {
    // Paper Fig. 11; MODEL §9 saw an RMS error of 15-20 % of the disturbance RMS.
    for f in &paper().summary.followers {
        let err: f64 = f
            .observer_rms_error
            .disturbance
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt();
        let scale: f64 = f.disturbance_rms.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(scale > 0.0);
        assert!(
            err < 0.5 * scale,
            "follower {}: error RMS {err} vs disturbance RMS {scale}",
            f.id
        );
    }
}

#[test]
fn saturation_while_converging_not_in_steady_state() {
    // Paper Fig. 14: saturation during convergence only.
    let r = paper();
    let any = r
        .summary
        .followers
        .iter()
        .any(|f| f.saturated_fraction.iter().any(|x| *x > 0.0));
    assert!(any, "the paper scenario saturates while converging");
    let tau_max = scenario::paper().tau_max;
    for row in r.telemetry.iter().filter(|row| row.active && row.t >= 90.0) {
        for (k, limit) in tau_max.iter().enumerate() {
            assert!(
                row.tau_cmd[k].abs() < *limit,
                "saturated at t = {} ({})",
                row.t,
                row.vehicle
            );
        }
    }
}

#[test]
fn event_triggering_saves_updates() {
    // Issue 4: trigger ratio <= 0.6 on every channel (paper Table 5: 0.176-0.548).
    for f in &paper().summary.followers {
        for (k, ratio) in f.trigger_ratio.iter().enumerate() {
            assert!(
                *ratio <= 0.6,
                "follower {} channel {k}: ratio {ratio}",
                f.id
            );
            assert!(
                f.triggers[k] > 0,
                "follower {} channel {k} never triggered",
                f.id
            );
        }
        let (lo, hi) = (f.min_inter_event_s.unwrap(), f.max_inter_event_s.unwrap());
        assert!(lo >= 0.01 - 1e-12 && hi >= lo, "{lo} {hi}");
    }
}

#[test]
fn proposed_controller_settles_faster_than_ftitsmc() {
    // Paper Fig. 17 / MODEL §8: PPFNFTSMC converges faster; FTITSMC overshoots.
    let a = &paper().summary;
    let b = &paper_ftitsmc().summary;
    assert_eq!(b.status, SimStatus::Finished, "{:?}", b.status);
    let first = |s: &Summary| -> Vec<f64> {
        s.followers
            .iter()
            .map(|f| f.phases[0].settling_time_s.unwrap_or(f64::INFINITY))
            .collect()
    };
    let (sa, sb) = (first(a), first(b));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(mean(&sa) < mean(&sb), "ppfntsmc {sa:?} vs ftitsmc {sb:?}");
    let worst = |s: &Summary| {
        s.followers
            .iter()
            .flat_map(|f| f.phases.iter().map(|p| p.overshoot_percent))
            .fold(0.0, f64::max)
    };
    assert!(
        worst(b) > worst(a),
        "FTITSMC overshoot {} vs {}",
        worst(b),
        worst(a)
    );
}

#[test]
fn same_scenario_and_seed_are_bit_identical() {
    let mut s = scenario::paper();
    s.duration_s = 25.0;
    let a = run(s.clone());
    let b = run(s);
    assert_eq!(a.telemetry.len(), b.telemetry.len());
    for (x, y) in a.telemetry.iter().zip(&b.telemetry) {
        // Compare bits (NaN != NaN otherwise).
        let bits = |r: &VehicleState| serde_json::to_string(r).unwrap();
        assert_eq!(bits(x), bits(y));
    }
}

#[test]
fn different_seeds_change_the_current() {
    let mut s = scenario::paper();
    s.duration_s = 2.0;
    let a = run(s.clone());
    s.seed = 2;
    let b = run(s);
    let last = |r: &Run| r.telemetry.last().unwrap().vc;
    assert_ne!(last(&a), last(&b));
}

#[test]
fn paper_literal_reports_its_broken_bounds() {
    // MODEL §9: the printed gains break the bounds; the run must say so, never panic or NaN.
    let r = run(scenario::preset("paper-literal").unwrap());
    let violations: u64 = r.summary.followers.iter().map(|f| f.bound_exits).sum();
    match &r.summary.status {
        SimStatus::Finished => assert!(violations > 0, "paper-literal kept every bound"),
        SimStatus::Failed { reason } => assert!(!reason.is_empty()),
        SimStatus::Running => panic!("run_to_end left the run running"),
    }
    for row in &r.telemetry {
        assert!(row.eta.iter().all(|x| x.is_finite()));
    }
}

//! Issue 10 §1: the summary and the telemetry say what happened. Each test moves or breaks one
//! thing of the paper scenario and checks that the results report it honestly: validation that
//! was never called, a follower that leaves before it settles, violations counted alike for both
//! controllers, the crossed bound, the outcome verdicts, the settle band of an override, one
//! saturation definition and the measured metric at a formation change.

use auvswarm::core::error::SimError;
use auvswarm::core::scenario::{self, Event, ScheduledEvent};
use auvswarm::core::sim::{Simulation, Summary, VehicleState};

/// The field an invalid-input error names (shared by the core tests that check refusals).
pub(crate) fn field_of(e: SimError) -> String {
    match e {
        SimError::Invalid { field, .. } => field,
        other => panic!("expected an invalid-input error, got {other}"),
    }
}

// ------------------------------------------------------------------ validation

#[test]
fn a_funnel_starting_inside_its_floor_is_refused_naming_the_follower() {
    let mut s = scenario::paper();
    s.followers[2].rho0 = 0.05; // below rho_inf = 0.1
    assert_eq!(field_of(s.validate().unwrap_err()), "followers[2].rho0");
    assert_eq!(
        field_of(Simulation::new(s, None).err().unwrap()),
        "followers[2].rho0"
    );
}

#[test]
fn the_funnel_check_uses_the_followers_own_controller() {
    let mut s = scenario::paper();
    let mut own: serde_json::Value = serde_json::json!({"kind": "ftitsmc"});
    own["performance"] = serde_json::json!({"rho_inf": 20.0});
    s.followers[4].controller = Some(serde_json::from_value(own).unwrap());
    // rho0 = 14 is fine for the scenario's controller but not for this follower's.
    assert_eq!(field_of(s.validate().unwrap_err()), "followers[4].rho0");
}

#[test]
fn an_unstable_current_recursion_is_refused_naming_mu() {
    // mu Ts = 2.5 >= 2: the per-sample Gauss-Markov recursion diverges.
    let mut s = scenario::paper();
    s.current.mu = 250.0;
    assert_eq!(field_of(s.validate().unwrap_err()), "current.mu");

    let mut s = scenario::paper();
    let mut current = s.current.clone();
    current.mu = 300.0;
    s.events.push(ScheduledEvent {
        at: 5.0,
        event: Event::Current {
            current: current.clone(),
        },
    });
    assert_eq!(field_of(s.validate().unwrap_err()), "events[2].current.mu");

    // The same rule for an event injected at run time.
    let mut sim = Simulation::new(scenario::paper(), None).unwrap();
    let e = Event::Current { current };
    assert_eq!(
        field_of(sim.schedule(Some(1.0), e.clone()).unwrap_err()),
        "event.current.mu"
    );
    assert_eq!(field_of(sim.apply_now(e).unwrap_err()), "event.current.mu");
}

// ------------------------------------------------------------------ settling

/// Settling as the summary defines it, recomputed from the telemetry: the time after `start`
/// at which every channel was last back inside `band` (one sample after the last outside).
fn settling_from_rows(sim: &Simulation, id: u32, start: f64, end: f64, band: f64) -> Option<f64> {
    let ts = sim.sample_time();
    let rows: Vec<_> = sim
        .telemetry()
        .iter()
        .filter(|r| r.vehicle == id && r.active && r.t >= start - 1e-9 && r.t < end - 1e-9)
        .collect();
    let last_out = rows
        .iter()
        .filter(|r| r.z1.is_some_and(|z| z.iter().any(|x| x.abs() > band)))
        .map(|r| r.t)
        .next_back();
    match last_out {
        None => Some(0.0),
        Some(t) if t + ts >= rows.last().unwrap().t + ts - 1e-9 => None,
        Some(t) => Some(t + ts - start),
    }
}

#[test]
fn settling_is_measured_against_the_followers_own_band() {
    let mut s = scenario::paper();
    s.duration_s = 15.0;
    let own: serde_json::Value =
        serde_json::json!({"kind": "ppfntsmc", "performance": {"rho_inf": 1.0}});
    s.followers[2].controller = Some(serde_json::from_value(own).unwrap());
    let mut sim = Simulation::new(s, None).unwrap();
    sim.run_to_end();
    let summary = sim.summary();
    let f = summary.followers.iter().find(|f| f.id == 3).unwrap();
    let expected = settling_from_rows(&sim, 3, 0.0, 15.0, 1.0).expect("settles into 1 m");
    assert_eq!(f.phases[0].settling_time_s, Some(expected));
    // The others keep the scenario's 0.1 band.
    let other = summary.followers.iter().find(|f| f.id == 2).unwrap();
    assert_eq!(
        other.phases[0].settling_time_s,
        settling_from_rows(&sim, 2, 0.0, 15.0, 0.1)
    );
}

// ------------------------------------------------------------------ leaving the formation

fn run(s: scenario::Scenario) -> (Simulation, Summary) {
    let mut sim = Simulation::new(s, None).unwrap();
    sim.run_to_end();
    let summary = sim.summary();
    (sim, summary)
}

fn summary_json(s: &Summary) -> serde_json::Value {
    serde_json::to_value(s).unwrap()
}

#[test]
fn a_follower_lost_before_it_settles_is_reported_unsettled() {
    // Issue 10: AUV-1's comm loss at 2 s reported settling_time_s = 2.0 with a 3.99 m error.
    let mut s = scenario::paper();
    s.duration_s = 6.0;
    s.events = vec![ScheduledEvent {
        at: 2.0,
        event: Event::CommLoss { vehicle: 1 },
    }];
    let (sim, summary) = run(s);
    let z_at_loss = sim
        .telemetry()
        .iter()
        .rfind(|r| r.vehicle == 1 && r.active)
        .unwrap()
        .z1
        .unwrap()[2];
    assert!(
        z_at_loss.abs() > 1.0,
        "still far off when lost: {z_at_loss}"
    );
    let v = summary_json(&summary);
    let f = &v["followers"][0];
    assert_eq!(f["id"], 1);
    assert_eq!(f["active_until_s"], 2.0);
    assert_eq!(f["phases"].as_array().unwrap().len(), 1);
    let ph = &f["phases"][0];
    assert_eq!(ph["end_s"], 2.0);
    assert_eq!(ph["settling_time_s"], serde_json::Value::Null, "{ph}");
    assert_eq!(ph["unsettled_reason"], "left_formation", "{ph}");
    assert_eq!(f["settling_time_s"], serde_json::Value::Null);
    assert_eq!(f["unsettled_reason"], "left_formation");
}

#[test]
fn a_follower_dropped_by_a_rectangular_assignment_leaves_at_the_change() {
    let mut s = scenario::paper();
    s.duration_s = 8.0;
    s.events = vec![ScheduledEvent {
        at: 5.0,
        event: Event::FormationChange {
            slots: vec![[-3.0, 4.0, 0.0], [-3.0, 8.0, 0.0]],
        },
    }];
    let (_, summary) = run(s);
    let change = summary.reconfigurations.last().unwrap();
    assert_eq!(change.unassigned, vec![1, 4, 5]);
    let v = summary_json(&summary);
    for f in v["followers"].as_array().unwrap() {
        let id = f["id"].as_u64().unwrap() as u32;
        let last = f["phases"].as_array().unwrap().last().unwrap();
        if change.unassigned.contains(&id) {
            assert_eq!(f["active_until_s"], 5.0, "dropped follower {id}: {f}");
            assert_eq!(last["end_s"], 5.0, "follower {id}: {last}");
            if last["settling_time_s"].is_null() {
                assert_eq!(last["unsettled_reason"], "left_formation", "{last}");
            } else {
                assert!(last["settling_time_s"].as_f64().unwrap() <= 5.0, "{last}");
            }
        } else {
            assert!(f["active_until_s"].is_null(), "follower {id} stayed: {f}");
        }
    }
}

#[test]
fn a_restored_follower_keeps_the_end_of_the_phase_it_left() {
    let mut s = scenario::paper();
    s.duration_s = 6.0;
    s.events = vec![
        ScheduledEvent {
            at: 2.0,
            event: Event::CommLoss { vehicle: 1 },
        },
        ScheduledEvent {
            at: 4.0,
            event: Event::CommRestore { vehicle: 1 },
        },
    ];
    let (_, summary) = run(s);
    let v = summary_json(&summary);
    let phases = v["followers"][0]["phases"].as_array().unwrap().clone();
    assert_eq!(phases.len(), 2, "{phases:?}");
    assert_eq!(phases[0]["end_s"], 2.0);
    assert_eq!(phases[0]["unsettled_reason"], "left_formation");
    assert_eq!(phases[1]["start_s"], 4.0);
    assert_eq!(phases[1]["end_s"], 6.0);
}

#[test]
fn a_phase_cut_short_by_a_reconfiguration_says_so() {
    // A recompute at 1 s moves nobody; a comm loss of AUV-1 at 1 s moves its children while
    // they are still metres off.
    let mut s = scenario::paper();
    s.duration_s = 3.0;
    s.events = vec![ScheduledEvent {
        at: 1.0,
        event: Event::CommLoss { vehicle: 1 },
    }];
    let (_, summary) = run(s);
    let v = summary_json(&summary);
    let f2 = &v["followers"][1];
    let ph = &f2["phases"][0];
    assert_eq!(ph["end_s"], 1.0, "{f2}");
    assert!(ph["settling_time_s"].is_null(), "{ph}");
    assert_eq!(ph["unsettled_reason"], "reconfigured", "{ph}");
    let last = f2["phases"].as_array().unwrap().last().unwrap();
    assert!(last["settling_time_s"].is_null(), "{last}");
    assert_eq!(last["unsettled_reason"], "run_ended", "{last}");
}

#[test]
fn the_paper_run_settles_every_phase() {
    let (_, summary) = run(scenario::paper());
    let v = summary_json(&summary);
    for f in v["followers"].as_array().unwrap() {
        for ph in f["phases"].as_array().unwrap() {
            assert!(ph["settling_time_s"].is_number(), "{f}");
            assert!(ph["unsettled_reason"].is_null(), "{f}");
        }
    }
}

// ------------------------------------------------------------------ bound violations

/// What tests share of a finished run (a `Simulation` is not `Sync`).
struct Finished {
    telemetry: Vec<VehicleState>,
    summary: Summary,
}

fn finished(s: scenario::Scenario) -> Finished {
    let (sim, summary) = run(s);
    Finished {
        telemetry: sim.telemetry().iter().cloned().collect(),
        summary,
    }
}

/// The paper's printed gains and ρ0 (MODEL §9: they break the bounds), over the first 20 s.
fn literal_run() -> &'static Finished {
    static RUN: std::sync::OnceLock<Finished> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let mut s = scenario::paper_literal();
        s.duration_s = 20.0;
        finished(s)
    })
}

/// The paper scenario under FTITSMC, whose bound is reported but never restarted.
fn ftitsmc_run() -> &'static Finished {
    static RUN: std::sync::OnceLock<Finished> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let mut s = scenario::paper();
        s.duration_s = 20.0;
        s.controller = serde_json::from_str(r#"{"kind": "ftitsmc"}"#).unwrap();
        finished(s)
    })
}

fn strictly_inside(r: &VehicleState) -> bool {
    let (z1, lower, upper) = (r.z1.unwrap(), r.lower.unwrap(), r.upper.unwrap());
    (0..6).all(|k| z1[k] > lower[k] && z1[k] < upper[k])
}

fn flagged(r: &VehicleState) -> bool {
    serde_json::to_value(r).unwrap()["bound_violation"]
        .as_bool()
        .expect("telemetry rows carry bound_violation")
}

#[test]
fn a_violating_row_shows_the_bound_that_was_crossed() {
    for (name, run) in [("literal", literal_run()), ("ftitsmc", ftitsmc_run())] {
        let mut violations = 0;
        let mut worst: f64 = 0.0;
        for r in run.telemetry.iter().filter(|r| r.active) {
            let v = flagged(r);
            assert_eq!(
                v,
                !strictly_inside(r),
                "{name}: follower {} at t = {}: flag {v}, z1 {:?} in ({:?}, {:?})",
                r.vehicle,
                r.t,
                r.z1,
                r.lower,
                r.upper
            );
            if v {
                violations += 1;
                for k in 0..6 {
                    worst = worst.max(r.z1.unwrap()[k].abs() / r.rho.unwrap()[k]);
                }
            }
        }
        assert!(violations > 0, "{name}: the scenario violates its bounds");
        assert!(
            worst >= 1.0,
            "{name}: max |z1|/rho on violating rows {worst}"
        );
    }
}

#[test]
fn the_snapshot_flags_a_violation_too() {
    let mut s = scenario::paper_literal();
    s.duration_s = 20.0;
    let mut sim = Simulation::new(s, None).unwrap();
    let mut seen = false;
    while sim.step().running {
        let snap = serde_json::to_value(sim.snapshot()).unwrap();
        for v in snap["vehicles"].as_array().unwrap() {
            let flag = v["bound_violation"]
                .as_bool()
                .expect("snapshots carry bound_violation");
            if flag {
                seen = true;
                let (z, lo, hi) = (&v["z1"], &v["lower"], &v["upper"]);
                let outside = (0..6).any(|k| {
                    let z = z[k].as_f64().unwrap();
                    !(z > lo[k].as_f64().unwrap() && z < hi[k].as_f64().unwrap())
                });
                assert!(outside, "{v}");
            }
        }
    }
    assert!(seen, "paper-literal violates a bound in its first 20 s");
}

/// (samples outside, exits) of follower `id` counted from its telemetry rows: an exit is a
/// flagged row whose previous sample was not flagged.
fn counted_from_rows(run: &Finished, id: u32) -> (u64, u64) {
    let rows: Vec<_> = run
        .telemetry
        .iter()
        .filter(|r| r.vehicle == id && r.active)
        .collect();
    let outside = rows.iter().filter(|r| flagged(r)).count() as u64;
    let exits = rows
        .iter()
        .enumerate()
        .filter(|(i, r)| flagged(r) && (*i == 0 || !flagged(rows[i - 1])))
        .count() as u64;
    (outside, exits)
}

fn measures(run: &Finished, id: u32) -> (u64, u64) {
    let v = summary_json(&run.summary);
    let f = v["followers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["id"] == id)
        .unwrap()
        .clone();
    let get = |key: &str| {
        f[key]
            .as_u64()
            .unwrap_or_else(|| panic!("follower summary lacks {key}: {f}"))
    };
    (get("samples_outside_bound"), get("bound_exits"))
}

#[test]
fn both_violation_measures_are_reported_for_both_controllers() {
    // FTITSMC never restarts its bound: an exit lasts until the error is back inside.
    let run = ftitsmc_run();
    let (mut outside_total, mut exits_total) = (0, 0);
    for id in 1..=5 {
        let (outside, exits) = measures(run, id);
        assert_eq!(
            (outside, exits),
            counted_from_rows(run, id),
            "ftitsmc follower {id}"
        );
        outside_total += outside;
        exits_total += exits;
    }
    assert!(
        exits_total > 0 && outside_total > exits_total,
        "{outside_total} {exits_total}"
    );

    // The PPFNTSMC restarts its bound at every exit, so the next sample is inside again.
    let run = literal_run();
    let mut exits_total = 0;
    for id in 1..=5 {
        let (outside, exits) = measures(run, id);
        let (rows_outside, _) = counted_from_rows(run, id);
        assert_eq!(outside, rows_outside, "ppfntsmc follower {id}");
        assert_eq!(
            exits, outside,
            "ppfntsmc follower {id}: every exit restarts"
        );
        exits_total += exits;
    }
    assert!(exits_total > 0);

    // And the paper run keeps every bound by both measures.
    let v = summary_json(&paper_summary());
    for f in v["followers"].as_array().unwrap() {
        assert_eq!(f["bound_exits"], 0, "{f}");
        assert_eq!(f["samples_outside_bound"], 0, "{f}");
    }
}

fn paper_summary() -> Summary {
    run(scenario::paper()).1
}

// ------------------------------------------------------------------ outcome verdicts

fn verdict(v: &serde_json::Value) -> &str {
    v["outcome"]["verdict"]
        .as_str()
        .unwrap_or_else(|| panic!("no outcome verdict in {v}"))
}

#[test]
fn the_paper_run_held_every_bound_and_settled() {
    let v = summary_json(&paper_summary());
    assert_eq!(verdict(&v), "held");
    for f in v["followers"].as_array().unwrap() {
        assert_eq!(verdict(f), "held", "{f}");
    }
}

#[test]
fn a_follower_left_far_off_makes_the_run_unsettled_though_it_finished() {
    // Zero thrust for AUV-3: it drifts with the current and never reaches its slot.
    let mut s = scenario::paper();
    s.duration_s = 20.0;
    s.followers[2].controller =
        Some(serde_json::from_str(r#"{"kind": "open_loop", "tau": [0, 0, 0, 0, 0, 0]}"#).unwrap());
    let (_, summary) = run(s);
    let v = summary_json(&summary);
    assert_eq!(v["status"]["state"], "finished");
    let f3 = &v["followers"][2];
    assert!(
        f3["max_abs_error_last_10s"][0].as_f64().unwrap() > 1.0,
        "{f3}"
    );
    assert_eq!(verdict(f3), "unsettled", "{f3}");
    assert_eq!(f3["unsettled_reason"], "run_ended");
    assert_eq!(verdict(&v), "unsettled");
}

#[test]
fn a_follower_lost_before_it_settles_is_unsettled() {
    let mut s = scenario::paper();
    s.duration_s = 6.0;
    s.events = vec![ScheduledEvent {
        at: 2.0,
        event: Event::CommLoss { vehicle: 1 },
    }];
    let v = summary_json(&run(s).1);
    assert_eq!(verdict(&v["followers"][0]), "unsettled");
    assert_eq!(verdict(&v), "unsettled");
}

#[test]
fn violations_and_failures_are_verdicts_with_the_failing_follower_named() {
    let run = literal_run();
    let v = summary_json(&run.summary);
    assert_eq!(
        v["status"]["state"], "failed",
        "paper-literal diverges: {}",
        v["status"]
    );
    let reason = v["status"]["reason"].as_str().unwrap();
    assert_eq!(verdict(&v), "failed");
    assert_eq!(v["outcome"]["reason"], reason);
    let mut failed = 0;
    for f in v["followers"].as_array().unwrap() {
        let id = f["id"].as_u64().unwrap();
        if reason.contains(&format!("follower {id}:")) {
            failed += 1;
            assert_eq!(verdict(f), "failed", "{f}");
            assert_eq!(f["outcome"]["reason"], reason);
        } else {
            assert!(f["bound_exits"].as_u64().unwrap() > 0);
            assert_eq!(verdict(f), "violated", "{f}");
        }
    }
    assert_eq!(failed, 1, "the failure names one follower: {reason}");
    // FTITSMC leaves its (reported) bound in the paper run without failing.
    let v = summary_json(&ftitsmc_run().summary);
    assert_eq!(verdict(&v), "violated");
}

// ------------------------------------------------------------------ saturation

#[test]
fn saturation_means_one_thing_in_the_summary_recordings_and_the_live_stream() {
    // AUV-1's and AUV-2's faults from the start, while they converge under saturation: a
    // faulted output differs from the command.
    let mut s = scenario::paper();
    s.duration_s = 4.0;
    for f in &mut s.followers[..2] {
        f.fault.as_mut().unwrap().onset_s = 0.0;
    }
    let tau_max = s.tau_max;
    let mut sim = Simulation::new(s, None).unwrap();
    let (mut live_saturated, mut differs) = (0, 0);
    loop {
        let running = sim.step().running;
        let snap = sim.snapshot();
        let t = snap.t;
        for v in &snap.vehicles {
            let row = sim
                .telemetry()
                .iter()
                .rev()
                .find(|r| r.vehicle == v.vehicle)
                .unwrap();
            assert!((row.t - t).abs() < 1e-9);
            let recorded = auvswarm::signals::Control::new(row, &tau_max).saturated;
            let live = auvswarm::signals::Control::new(v, &tau_max).saturated;
            assert_eq!(live, recorded, "follower {} at t = {t}", v.vehicle);
            assert_eq!(
                recorded,
                auvswarm::core::vehicle::actuator::saturated(&row.tau_cmd, &tau_max)
            );
            live_saturated += live.iter().filter(|x| **x).count();
            differs += (0..6)
                .filter(|&k| (row.tau_act[k].abs() >= tau_max[k]) != recorded[k])
                .count();
        }
        if !running {
            break;
        }
    }
    assert!(
        live_saturated > 0,
        "the paper run saturates while converging"
    );
    assert!(differs > 0, "faulted outputs tell the two readings apart");
    // The summary counts the same samples.
    let summary = sim.summary();
    for f in &summary.followers {
        let rows: Vec<_> = sim
            .telemetry()
            .iter()
            .filter(|r| r.vehicle == f.id && r.active)
            .collect();
        for k in 0..6 {
            let n = rows
                .iter()
                .filter(|r| auvswarm::signals::Control::new(r, &tau_max).saturated[k])
                .count();
            assert_eq!(f.saturated_fraction[k], n as f64 / rows.len() as f64);
        }
    }
}

// ------------------------------------------------------------------ measured metric

#[test]
fn the_measured_metric_builds_the_new_formations_tree_at_a_formation_change() {
    // Prim over the positions before the change kept the old chain (cost 19.0); the new slots
    // give the paper's star at slot 2 (cost 14), whichever metric.
    let mut s = scenario::paper();
    s.reconfiguration.metric = scenario::CostMetric::Measured;
    s.duration_s = 71.0;
    let (_, summary) = run(s);
    let change = summary
        .reconfigurations
        .iter()
        .find(|r| r.cause == auvswarm::core::sim::ReconfigurationCause::FormationChange)
        .unwrap();
    assert_eq!(
        change.assignment,
        Some(std::collections::BTreeMap::from([
            (2, 0),
            (3, 1),
            (4, 2),
            (5, 3)
        ]))
    );
    assert_eq!(
        change.parent,
        std::collections::BTreeMap::from([(3, 0), (2, 3), (4, 3), (5, 3)]),
        "{change:?}"
    );
    assert!(
        (change.tree_cost - 14.0).abs() < 1e-9,
        "{}",
        change.tree_cost
    );
    // At the comm loss the measured positions are the settled formation: the paper's tree.
    let loss = &summary.reconfigurations[1];
    assert_eq!(
        loss.parent,
        std::collections::BTreeMap::from([(2, 0), (3, 2), (5, 3), (4, 5)])
    );
    assert!((loss.tree_cost - 19.0).abs() < 0.05, "{}", loss.tree_cost);
}

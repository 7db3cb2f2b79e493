//! What `Simulation::step` reports (DESIGN.md: the step returns what happened, as rapier's step
//! reports its events): the trigger instants of the sample, the events it applied and the
//! reconfigurations they caused, agreeing with the telemetry and the event log.

use auvswarm::core::scenario::{self, Event};
use auvswarm::core::sim::{LogEntry, ReconfigurationCause, Simulation};

#[test]
fn reported_triggers_are_the_telemetry_trigger_bits() {
    let mut s = scenario::paper();
    s.duration_s = 2.0;
    let mut sim = Simulation::new(s, None).unwrap();
    let mut reported = Vec::new();
    loop {
        let r = sim.step();
        for fired in r.triggers {
            assert!(fired.channels.contains(&true), "only firings are reported");
            reported.push((r.step, fired.vehicle, fired.channels));
        }
        if !r.running {
            break;
        }
    }
    let ts = sim.sample_time();
    let from_rows: Vec<_> = sim
        .telemetry()
        .iter()
        .filter(|row| row.triggered.contains(&true))
        .map(|row| ((row.t / ts).round() as u64, row.vehicle, row.triggered))
        .collect();
    assert!(!reported.is_empty());
    assert_eq!(reported, from_rows);
}

#[test]
fn reported_log_entries_are_the_event_log_after_setup() {
    let mut s = scenario::paper();
    s.duration_s = 21.0;
    let mut sim = Simulation::new(s, None).unwrap();
    let mut log: Vec<LogEntry> = Vec::new();
    let mut causes = Vec::new();
    let mut events = Vec::new();
    loop {
        let r = sim.step();
        log.extend(r.log.iter().cloned());
        for rc in r.reconfigurations() {
            causes.push((r.step, rc.cause));
        }
        for e in r.applied_events() {
            events.push((r.step, e.clone()));
        }
        if !r.running {
            break;
        }
    }
    // The setup's initial tree is in the log before any step runs.
    assert_eq!(
        sim.event_log()[0].reconfiguration.as_ref().unwrap().cause,
        ReconfigurationCause::Initial
    );
    assert_eq!(log, sim.event_log()[1..]);
    assert_eq!(causes, vec![(2000, ReconfigurationCause::CommLoss)]);
    assert_eq!(events, vec![(2000, Event::CommLoss { vehicle: 1 })]);
}

#[test]
fn a_step_after_the_end_reports_nothing() {
    let mut s = scenario::paper();
    s.duration_s = 0.05;
    let mut sim = Simulation::new(s, None).unwrap();
    sim.run_to_end();
    let r = sim.step();
    assert!(!r.running);
    assert!(r.triggers.is_empty() && r.log.is_empty());
}

#[test]
fn causes_serialise_as_their_snake_case_names() {
    for (cause, name) in [
        (ReconfigurationCause::Initial, "initial"),
        (ReconfigurationCause::CommLoss, "comm_loss"),
        (ReconfigurationCause::CommRestore, "comm_restore"),
        (ReconfigurationCause::FormationChange, "formation_change"),
        (ReconfigurationCause::Recompute, "recompute"),
    ] {
        assert_eq!(serde_json::to_value(cause).unwrap(), name);
        assert_eq!(cause.as_str(), name);
        assert_eq!(cause.to_string(), name);
        let back: ReconfigurationCause = serde_json::from_value(name.into()).unwrap();
        assert_eq!(back, cause);
    }
}

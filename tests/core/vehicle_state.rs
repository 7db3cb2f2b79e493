//! One vehicle-state type: the snapshot's vehicles are the rows telemetry records for the last
//! sample run, field for field, and `faulted` means the fault has begun.

use auvswarm::core::scenario;
use auvswarm::core::sim::{Simulation, Snapshot, VehicleState};

fn last_rows(sim: &Simulation) -> Vec<VehicleState> {
    let n = sim.follower_ids().count();
    let rows: Vec<_> = sim.telemetry().iter().rev().take(n).cloned().collect();
    rows.into_iter().rev().collect()
}

#[test]
fn the_snapshot_shows_the_rows_of_the_last_sample() {
    let mut s = scenario::paper();
    s.duration_s = 21.0;
    s.telemetry.every = 1;
    let mut sim = Simulation::new(s, None).unwrap();
    // Before the first sample: the initial state at t = 0, no bound yet.
    let first = sim.snapshot();
    assert_eq!((first.t, first.step), (0.0, 0));
    assert!(
        first
            .vehicles
            .iter()
            .all(|v| v.rho.is_none() && v.z1.is_some())
    );
    let mut checked = 0;
    // Steps before and after the faults at 10 s and AUV-1's comm loss at 20 s.
    for k in 1..=2100u64 {
        sim.step();
        if !(k <= 3 || k % 250 == 0 || (2000..=2002).contains(&k)) {
            continue;
        }
        let snap: Snapshot = sim.snapshot();
        let rows = last_rows(&sim);
        assert_eq!(snap.step, k);
        assert_eq!(snap.t, rows[0].t, "the snapshot's time is its sample's");
        assert_eq!(snap.vehicles, rows, "snapshot after {k} samples");
        assert_eq!(snap.current, rows[0].vc);
        let (eta_d, _, _) = sim.scenario().leader.evaluate(snap.t);
        assert_eq!(
            snap.leader.to_vec(),
            eta_d.iter().copied().collect::<Vec<_>>()
        );
        checked += 1;
    }
    assert!(checked > 10);
    // AUV-1 is out of formation after its comm loss: nothing that needs the formation is shown.
    let auv1 = &sim.snapshot().vehicles[0];
    assert!(!auv1.comm && !auv1.active);
    assert!(auv1.z1.is_none() && auv1.parent.is_none());
}

#[test]
fn faulted_means_the_fault_has_begun() {
    let mut s = scenario::paper();
    s.duration_s = 10.5;
    let onsets: Vec<Option<f64>> = s
        .followers
        .iter()
        .map(|f| f.fault.as_ref().map(|x| x.onset_s))
        .collect();
    assert!(onsets.iter().flatten().all(|&o| o >= 10.0), "{onsets:?}");
    let mut sim = Simulation::new(s, None).unwrap();
    let mut before = 0;
    let mut after = 0;
    while sim.step().running {
        let snap = sim.snapshot();
        for (v, onset) in snap.vehicles.iter().zip(&onsets) {
            let begun = onset.is_some_and(|o| o <= snap.t);
            assert_eq!(v.faulted, begun, "follower {} at t = {}", v.vehicle, snap.t);
            before += usize::from(onset.is_some() && !begun);
            after += usize::from(begun);
        }
    }
    assert!(before > 0 && after > 0);
    // The telemetry says the same.
    for r in sim.telemetry() {
        let onset = onsets[r.vehicle as usize - 1];
        assert_eq!(r.faulted, onset.is_some_and(|o| o <= r.t));
    }
}

//! Issue 16: the acoustic channel in the run. The ideal channel leaves the paper run as it was
//! (the golden hashes, and here an explicit `ideal`); over the acoustic channel each message's
//! delay is the model's, a follower that drifts out of range loses its link after `stale_s` and
//! the tree is rebuilt without it, a modem switched back on rejoins once packets cross again,
//! the run repeats bit for bit, prediction and the event trigger do what they promise, and bad
//! values are refused naming the field.

use auvswarm::core::comms::{DropReason, physics};
use auvswarm::core::scenario::{self, Event, Scenario, ScheduledEvent};
use auvswarm::core::sim::{ReconfigurationCause, Simulation, Summary};
use serde_json::json;

use crate::summary_honest::field_of;

fn with_comms(mut s: Scenario, comms: serde_json::Value) -> Scenario {
    s.comms = serde_json::from_value(comms).expect("comms decodes");
    s
}

fn run(s: Scenario) -> (Simulation, Summary) {
    let mut sim = Simulation::new(s, None).expect("scenario is valid");
    sim.run_to_end();
    let summary = sim.summary();
    (sim, summary)
}

/// The paper's formation for `duration_s`, without its scripted events.
fn quiet_paper(duration_s: f64) -> Scenario {
    let mut s = scenario::paper();
    s.duration_s = duration_s;
    s.events.clear();
    s
}

fn evologics() -> serde_json::Value {
    json!({"model": "acoustic", "preset": "evologics-s2c-18-34"})
}

/// Largest |z1| over the positions of every follower in the last `window_s`.
fn final_error(summary: &Summary) -> f64 {
    summary
        .followers
        .iter()
        .filter_map(|f| f.max_abs_error_last_10s)
        .flat_map(|e| e[..3].to_vec())
        .fold(0.0, |m: f64, x| m.max(x.abs()))
}

#[test]
fn an_explicit_ideal_channel_is_the_paper_run_bit_for_bit() {
    let mut s = scenario::paper();
    s.duration_s = 30.0;
    let (_, plain) = run(s.clone());
    let (sim, ideal) = run(with_comms(s, json!({"model": "ideal"})));
    let mut a = plain.clone();
    let mut b = ideal.clone();
    a.wall_time_s = None;
    b.wall_time_s = None;
    assert_eq!(a, b);
    assert!(ideal.comms.is_none());
    assert!(sim.snapshot().comms.is_none() && sim.packets().is_none());
    // And the scenario as stored says nothing of it.
    let text = serde_json::to_string(sim.scenario()).unwrap();
    assert!(!text.contains("comms"), "{text}");
}

#[test]
fn every_delivered_message_took_distance_over_c_plus_its_bits_over_the_rate() {
    let (sim, summary) = run(with_comms(quiet_paper(10.0), evologics()));
    let (packets, dropped) = sim.packets().expect("acoustic run keeps packets");
    assert_eq!(dropped, 0);
    let comms = summary.comms.expect("acoustic summary has comms");
    assert_eq!(comms.packet_bytes, 54);
    assert!(comms.delivered > 100, "{comms:?}");
    let mut checked = 0;
    for p in packets.iter().filter(|p| p.lost.is_none()) {
        let model = physics::delay_s(p.distance_m, 1500.0, 54, 4800.0);
        assert!(
            ((p.at - p.sent_at) - model).abs() < 1e-12,
            "{p:?}: delay {} against {model}",
            p.at - p.sent_at
        );
        checked += 1;
    }
    assert_eq!(checked as u64, comms.delivered);
    // Every follower controlled against a message at most a period plus a delay old.
    for f in &comms.followers {
        let max = f
            .message_age_max_s
            .expect("every follower was in formation");
        assert!(max > 0.9 && max < 1.0 + 0.1 + 0.02, "{f:?}");
    }
}

/// Follower 5 pushed sideways by a constant open-loop thrust, under a 20-30 m range model: the
/// shipped example `api/scenarios/acoustic-drift.json`, which is the quiet paper formation for
/// 40 s but for that follower and the channel.
fn drifting() -> Scenario {
    let s: Scenario =
        serde_json::from_str(include_str!("../../api/scenarios/acoustic-drift.json")).unwrap();
    let mut expected = with_comms(
        quiet_paper(40.0),
        json!({"model": "acoustic", "bit_rate_bps": 4800,
               "error": {"model": "range", "certain_m": 20, "max_m": 30}, "stale_s": 3}),
    );
    expected.name = s.name.clone();
    expected.followers[4].controller = Some(
        serde_json::from_value(
            json!({"kind": "open_loop", "tau": [0.0, 60.0, 0.0, 0.0, 0.0, 0.0]}),
        )
        .unwrap(),
    );
    assert_eq!(
        serde_json::to_value(&s).unwrap(),
        serde_json::to_value(&expected).unwrap()
    );
    s
}

#[test]
fn a_follower_that_drifts_out_of_range_loses_its_link_after_stale_s_and_the_tree_drops_it() {
    let (sim, summary) = run(drifting());
    let timeouts: Vec<_> = summary
        .reconfigurations
        .iter()
        .filter(|r| r.cause == ReconfigurationCause::LinkTimeout)
        .collect();
    assert_eq!(timeouts.len(), 1, "{:?}", summary.reconfigurations);
    let r = timeouts[0];
    assert_eq!(r.vehicle, Some(5));
    assert!(!r.parent.contains_key(&5), "{:?}", r.parent);
    assert_eq!(r.parent.len(), 4);
    let link = &r.links[0];
    assert_eq!((link.from, link.to), (3, 5));
    assert!(
        link.directions.iter().any(|d| d.dropped.total() > 0),
        "{link:?}"
    );
    assert_eq!((link.directions[1].from, link.directions[1].to), (5, 3));

    // It came at the first sample more than stale_s after the last packet either way.
    let (packets, _) = sim.packets().unwrap();
    let last = |from: u32, to: u32| {
        packets
            .iter()
            .filter(|p| p.from == from && p.to == to && p.lost.is_none())
            .map(|p| p.at)
            .fold(0.0, f64::max)
    };
    let heard = last(3, 5).min(last(5, 3));
    let expected = ((heard + 3.0) / 0.01).floor() * 0.01 + 0.01;
    assert!(
        (r.t - expected).abs() < 1e-9,
        "timeout at {} against {expected}",
        r.t
    );
    assert!((link.age_s - (r.t - heard)).abs() < 1e-9);
    // Beyond 30 m packets are lost as out of range, and the vehicle stays out of the tree.
    assert!(packets.iter().any(|p| p.lost == Some(DropReason::Range)));
    let f5 = summary.followers.iter().find(|f| f.id == 5).unwrap();
    assert_eq!(f5.active_until_s, Some(r.t));
    let last_row = sim
        .telemetry()
        .iter()
        .rev()
        .find(|row| row.vehicle == 5)
        .unwrap();
    assert!(!last_row.active && last_row.comm && last_row.parent.is_none());
    assert_eq!(summary.comms.unwrap().link_timeouts, 1);
}

#[test]
fn a_modem_switched_off_is_found_by_its_silence_and_rejoins_when_packets_cross_again() {
    let mut s = quiet_paper(30.0);
    s.events = vec![
        ScheduledEvent {
            at: 10.0,
            event: Event::CommLoss { vehicle: 4 },
        },
        ScheduledEvent {
            at: 18.0,
            event: Event::CommRestore { vehicle: 4 },
        },
    ];
    let (sim, summary) = run(with_comms(s, evologics()));
    let causes: Vec<_> = summary
        .reconfigurations
        .iter()
        .map(|r| (r.cause, r.vehicle, r.parent.contains_key(&4)))
        .collect();
    use ReconfigurationCause::*;
    assert_eq!(
        causes,
        vec![
            (Initial, None, true),
            (LinkTimeout, Some(4), false),
            (LinkRestored, Some(4), true),
        ],
        "{:?}",
        summary.reconfigurations
    );
    // Out of formation as its modem went off; dropped from the tree once its parent had heard
    // nothing for stale_s (its last packet came before 10 s).
    let f4 = summary.followers.iter().find(|f| f.id == 4).unwrap();
    assert_eq!(f4.active_until_s, Some(10.0));
    let timeout = &summary.reconfigurations[1];
    assert!(timeout.t > 14.0 && timeout.t <= 15.1, "{}", timeout.t);
    assert!(timeout.links[0].age_s > 5.0);
    // Back once both ways carried a packet after the restore: within two message periods.
    let back = &summary.reconfigurations[2];
    assert!(back.t > 18.0 && back.t <= 20.2, "{}", back.t);
    assert_eq!(back.links.len(), 1);
    let c = summary.comms.unwrap();
    assert_eq!((c.link_timeouts, c.link_restores), (1, 1));
    // Nothing was sent to it or by it while its modem was off.
    let (packets, _) = sim.packets().unwrap();
    assert!(
        !packets
            .iter()
            .any(|p| (p.from == 4 || p.to == 4) && p.sent_at > 10.0 && p.sent_at < 18.0)
    );
}

#[test]
fn the_run_repeats_bit_for_bit_with_the_channel_on_and_the_seed_moves_the_losses() {
    let lossy = |seed: u64| {
        let mut s = with_comms(
            quiet_paper(20.0),
            json!({"model": "acoustic", "preset": "evologics-s2c-18-34",
                   "burst": {"p_good_to_bad": 0.1, "p_bad_to_good": 0.3}}),
        );
        s.seed = seed;
        run(s)
    };
    let (sim_a, mut a) = lossy(7);
    let (sim_b, mut b) = lossy(7);
    a.wall_time_s = None;
    b.wall_time_s = None;
    assert_eq!(a, b);
    assert_eq!(sim_a.telemetry(), sim_b.telemetry());
    assert_eq!(sim_a.packets().unwrap().0, sim_b.packets().unwrap().0);
    let burst = a.comms.as_ref().unwrap().dropped.burst;
    assert!(burst > 50, "{:?}", a.comms);
    let (_, mut c) = lossy(8);
    c.wall_time_s = None;
    assert_ne!(a.comms, c.comms);
}

#[test]
fn prediction_over_the_message_age_cuts_the_formation_error_the_hold_leaves() {
    let (_, ideal) = run(quiet_paper(30.0));
    let (_, held) = run(with_comms(quiet_paper(30.0), evologics()));
    let (_, predicted) = run(with_comms(
        quiet_paper(30.0),
        json!({"model": "acoustic", "preset": "evologics-s2c-18-34", "predict": "velocity"}),
    ));
    let (e0, e_hold, e_pred) = (
        final_error(&ideal),
        final_error(&held),
        final_error(&predicted),
    );
    assert!(e_hold > 10.0 * e0, "held {e_hold} against ideal {e0}");
    assert!(
        e_pred < e_hold / 3.0,
        "predicted {e_pred} against held {e_hold}"
    );
}

#[test]
fn the_event_trigger_sends_fewer_messages_than_the_period_it_may_reach() {
    let every = |messages: serde_json::Value| {
        run(with_comms(
            quiet_paper(30.0),
            json!({"model": "acoustic", "preset": "evologics-s2c-18-34", "predict": "velocity",
                   "messages": messages}),
        ))
        .1
    };
    let periodic = every(json!({"trigger": "periodic", "period_s": 0.6}));
    let event = every(json!({"trigger": "event", "min_interval_s": 0.6, "max_interval_s": 3.0}));
    let (p, e) = (periodic.comms.unwrap(), event.comms.unwrap());
    assert!(
        (e.transmissions as f64) < 0.8 * p.transmissions as f64,
        "event {} against periodic {}",
        e.transmissions,
        p.transmissions
    );
    assert!(e.mean_occupancy < p.mean_occupancy);
    // In TDMA slots nothing collides, and the heartbeat bounds every gap: no link timed out.
    assert_eq!(e.dropped.collision + e.dropped.half_duplex, 0);
    assert_eq!(e.link_timeouts, 0);
    // The defaults leave every node a TDMA slot longer than a packet in the paper's swarm.
    let defaults = every(json!({"trigger": "event"})).comms.unwrap();
    assert_eq!(defaults.dropped.collision + defaults.dropped.half_duplex, 0);
    assert_eq!(defaults.link_timeouts, 0);
    assert!(defaults.transmissions < p.transmissions);
}

#[test]
fn broadcasts_at_once_collide_and_tdma_slots_do_not() {
    let at_once = |tdma: bool| {
        run(with_comms(
            quiet_paper(5.0),
            json!({"model": "acoustic", "preset": "evologics-s2c-18-34",
                   "messages": {"trigger": "periodic", "period_s": 1.0, "tdma": tdma}}),
        ))
        .1
        .comms
        .unwrap()
    };
    let (slotted, together) = (at_once(true), at_once(false));
    assert_eq!(slotted.dropped.collision + slotted.dropped.half_duplex, 0);
    assert_eq!(slotted.delivered, slotted.sent);
    // Six nodes sending at once: every receiver is itself transmitting.
    assert!(together.dropped.half_duplex > 0, "{together:?}");
    assert!(together.delivered < together.sent);
}

#[test]
fn channel_values_out_of_range_are_refused_naming_the_field() {
    let refuse = |comms: serde_json::Value| {
        field_of(
            Simulation::new(with_comms(quiet_paper(5.0), comms), None)
                .err()
                .unwrap(),
        )
    };
    assert_eq!(
        refuse(json!({"model": "acoustic", "preset": "evologics-s2c-18-34", "stale_s": 0.5})),
        "comms.stale_s"
    );
    assert_eq!(
        refuse(json!({"model": "acoustic", "preset": "evologics-s2c-18-34",
                      "messages": {"trigger": "periodic", "period_s": 0.001}})),
        "comms.messages.period_s"
    );
    assert_eq!(
        refuse(json!({"model": "acoustic", "preset": "evologics-s2c-18-34",
                      "messages": {"trigger": "event", "min_interval_s": 2, "max_interval_s": 1}})),
        "comms.messages.max_interval_s"
    );
    let mut big = scenario::swarm(101);
    big.comms = serde_json::from_value(evologics()).unwrap();
    assert_eq!(field_of(big.validate().unwrap_err()), "comms");
}

#[test]
fn etx_weights_rebuild_over_the_links_that_deliver() {
    let mut s = drifting();
    if let auvswarm::core::comms::CommsParams::Acoustic(a) = &mut s.comms {
        a.link_weight = auvswarm::core::comms::LinkWeight::Etx;
    }
    let (_, summary) = run(s);
    let r = summary
        .reconfigurations
        .iter()
        .find(|r| r.cause == ReconfigurationCause::LinkTimeout)
        .expect("the drift still times out");
    assert!(!r.parent.contains_key(&5));
    // The cost is in ETX-weighted metres: at least the plain tree's.
    assert!(r.tree_cost >= 18.0 - 1e-9, "{}", r.tree_cost);
}

#[test]
fn tdma_slots_shorter_than_a_packet_are_warned_about() {
    let warned = |period_s: f64| {
        with_comms(
            quiet_paper(5.0),
            json!({"model": "acoustic", "preset": "evologics-s2c-18-34",
                   "messages": {"trigger": "periodic", "period_s": period_s}}),
        )
        .validate()
        .unwrap()
        .into_iter()
        .any(|w| w.field == "comms.messages")
    };
    // Six nodes of 90 ms packets (54 bytes at 4,800 bit/s) need a frame of 0.54 s.
    assert!(warned(0.5));
    assert!(!warned(0.6));
}

/// The shipped example is the paper scenario with a channel: its degradation figures in
/// docs/comms.md compare like with like.
#[test]
fn the_shipped_acoustic_example_is_the_paper_scenario_but_for_its_channel() {
    let text = include_str!("../../api/scenarios/paper-acoustic.json");
    let example: Scenario = serde_json::from_str(text).expect("the example decodes");
    assert!(!example.comms.is_ideal(), "the example has a channel");
    let mut as_paper = example.clone();
    as_paper.comms = scenario::paper().comms;
    as_paper.name = scenario::paper().name;
    assert_eq!(
        serde_json::to_value(&as_paper).unwrap(),
        serde_json::to_value(scenario::paper()).unwrap()
    );
    Simulation::new(example, None).expect("the example validates");
}

/// Each telemetry row carries the age of the parent message its command used: none on the
/// ideal channel, and over the acoustic one the ages the summary's per-follower figures sum up.
#[test]
fn telemetry_rows_carry_the_parent_message_age_over_the_channel_only() {
    let (ideal, _) = run(quiet_paper(5.0));
    assert!(ideal.telemetry().iter().all(|r| r.message_age_s.is_none()));

    let (sim, summary) = run(with_comms(quiet_paper(5.0), evologics()));
    let comms = summary.comms.expect("acoustic");
    for f in &comms.followers {
        let ages: Vec<f64> = sim
            .telemetry()
            .iter()
            .filter(|r| r.vehicle == f.id && r.active)
            .map(|r| {
                r.message_age_s
                    .expect("an active follower over the channel")
            })
            .collect();
        assert!(!ages.is_empty());
        assert!(ages.iter().all(|&a| a >= 0.0));
        let max = ages.iter().copied().fold(0.0, f64::max);
        assert_eq!(Some(max), f.message_age_max_s, "follower {}", f.id);
    }
}

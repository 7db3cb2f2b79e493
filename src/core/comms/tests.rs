//! The channel against its formulas (docs/comms.md): exact delay, measured loss against the
//! model's probability within binomial (or Markov-chain) 99.9 % intervals, half duplex,
//! collisions, busy senders, determinism and stream independence, validation messages.

use serde_json::json;

use super::physics::{self, bpsk_ber, per_from_ber, range_per, thorp_db_per_km};
use super::*;

/// z of the two-sided 99.9 % normal interval.
const Z999: f64 = 3.290_527;

fn params(v: serde_json::Value) -> CommsParams {
    serde_json::from_value(v).expect("valid comms parameters")
}

/// Evologics preset with a range model; `extra` fields override.
fn evologics(extra: serde_json::Value) -> CommsParams {
    let mut v = json!({"model": "acoustic", "preset": "evologics-s2c-18-34"});
    for (k, x) in extra.as_object().expect("an object") {
        v[k] = x.clone();
    }
    params(v)
}

fn chan(p: &CommsParams, seed: u64) -> Channel<u32> {
    Channel::new(p, seed).expect("a valid channel")
}

fn err_of(v: serde_json::Value) -> (String, String) {
    let p: CommsParams = serde_json::from_value(v).expect("decodes");
    match p.validate("comms", 0.01) {
        Err(crate::core::error::SimError::Invalid { field, message }) => (field, message),
        other => panic!("expected a validation error, got {other:?}"),
    }
}

/// Sends `n` packets from 0 to 1 at `d` m, one per second, and counts the losses by reason.
fn run_link(p: &CommsParams, seed: u64, d: f64, n: u32) -> (u64, DropCounts) {
    let mut ch = chan(p, seed);
    let bytes = ch.packet_bytes();
    let pos = [(0, [0.0, 0.0, 0.0]), (1, [d, 0.0, 0.0])];
    for i in 0..n {
        let t = f64::from(i);
        ch.send(t, 0, &pos, &[1], bytes, i).expect("send");
        ch.deliveries_until(t).for_each(drop);
    }
    ch.deliveries_until(f64::from(n) + 100.0).for_each(drop);
    let s = ch.link_stats(0, 1).expect("the link carried packets");
    assert_eq!(s.sent, u64::from(n));
    assert_eq!(s.delivered + s.dropped.total(), u64::from(n));
    (s.delivered, s.dropped)
}

/// The distance at which `per(d)` crosses `target`, by bisection on [lo, hi] (per increasing).
fn distance_for(per: impl Fn(f64) -> f64, target: f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if per(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

fn assert_binomial(k: u64, n: u32, p: f64, what: &str) {
    let n = f64::from(n);
    let half = Z999 * (n * p * (1.0 - p)).sqrt() + 1.0;
    let k = k as f64;
    assert!(
        (k - n * p).abs() <= half,
        "{what}: {k} losses of {n}, model {:.1} ± {half:.1} (p = {p:.4})",
        n * p
    );
}

#[test]
fn the_delay_is_distance_over_c_plus_bits_over_rate_exactly() {
    let p = evologics(json!({}));
    let mut ch = chan(&p, 1);
    // A 300-400-1200 triangle: the distance, 1300 m, is exact in f64.
    let pos = [(0, [0.0, 0.0, 0.0]), (1, [300.0, 400.0, 1200.0])];
    let t = 2.5;
    let bytes = ch.packet_bytes();
    assert_eq!(bytes, 54);
    ch.send(t, 0, &pos, &[1], bytes, 7).unwrap();
    let expected = t + (1300.0 / 1500.0 + f64::from(8 * bytes) / 4800.0);
    assert_eq!(ch.deliveries_until(expected - 1e-9).count(), 0);
    let got: Vec<_> = ch.deliveries_until(expected).collect();
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].at, expected);
    assert_eq!(got[0].distance_m, Some(1300.0));
    assert_eq!(got[0].message, 7);
    assert!(got[0].is_delivered());
    let s = ch.link_stats(0, 1).unwrap();
    assert_eq!(
        s.delays_s(),
        &[1300.0 / 1500.0 + f64::from(8 * bytes) / 4800.0]
    );
}

#[test]
fn the_ideal_channel_delivers_at_once_and_never_loses() {
    let mut ch = chan(&CommsParams::default(), 1);
    for i in 0..1000u32 {
        let t = f64::from(i) * 0.01;
        // Every sample, every sender: nothing is busy, nothing collides.
        ch.send(t, 0, &[], &[1, 2], 54, i).unwrap();
        ch.send(t, 1, &[], &[2], 54, i).unwrap();
        let got: Vec<_> = ch.deliveries_until(t).collect();
        assert_eq!(got.len(), 3);
        assert!(
            got.iter()
                .all(|d| d.is_delivered() && d.at == t && d.message == i)
        );
    }
    let s = ch.link_stats(0, 1).unwrap();
    assert_eq!((s.sent, s.delivered, s.dropped.total()), (1000, 1000, 0));
    assert_eq!(s.delay_percentile_s(100.0), Some(0.0));
}

#[test]
fn range_model_loss_matches_its_probability_at_several_ranges() {
    let p = evologics(json!({"error": {"model": "range", "certain_m": 500, "max_m": 2000}}));
    let n = 100_000;
    for (i, d) in [600.0, 1000.0, 1250.0, 1500.0, 1900.0]
        .into_iter()
        .enumerate()
    {
        let per = range_per(d, 500.0, 2000.0, 10.0);
        let (_, dropped) = run_link(&p, 10 + i as u64, d, n);
        assert_eq!(dropped.total(), dropped.bit_errors);
        assert_binomial(dropped.bit_errors, n, per, &format!("range model at {d} m"));
    }
    let (delivered, _) = run_link(&p, 3, 499.0, 1000);
    assert_eq!(delivered, 1000);
    let (_, dropped) = run_link(&p, 3, 2000.0, 1000);
    assert_eq!(dropped.range, 1000);
}

#[test]
fn snr_model_loss_matches_its_probability_at_several_ranges() {
    let p = evologics(json!({"error": {
        "model": "snr", "source_level_db": 170, "noise_level_db": 70
    }}));
    let ch = chan(&p, 0);
    let bytes = ch.packet_bytes();
    let per = |d: f64| ch.packet_error_probability(d, bytes);
    let n = 100_000;
    for (i, target) in [0.02, 0.2, 0.5, 0.8, 0.98].into_iter().enumerate() {
        let d = distance_for(per, target, 1.0, 1.0e5);
        let p_model = per(d);
        assert!((p_model - target).abs() < 1e-6);
        let (_, dropped) = run_link(&p, 20 + i as u64, d, n);
        assert_eq!(dropped.total(), dropped.bit_errors);
        assert_binomial(
            dropped.bit_errors,
            n,
            p_model,
            &format!("snr model at {d:.0} m"),
        );
    }
}

#[test]
fn gilbert_elliott_long_run_loss_matches_the_stationary_formula() {
    let burst = BurstParams {
        p_good_to_bad: 0.05,
        p_bad_to_good: 0.25,
        loss_good: 0.02,
        loss_bad: 0.9,
    };
    let p = evologics(json!({
        "error": {"model": "range", "certain_m": 5000, "max_m": 6000},
        "burst": {"p_good_to_bad": 0.05, "p_bad_to_good": 0.25, "loss_good": 0.02, "loss_bad": 0.9}
    }));
    let n = 100_000;
    let (_, dropped) = run_link(&p, 5, 100.0, n);
    assert_eq!(dropped.total(), dropped.burst);
    let mean = physics::burst_stationary_loss(&burst);
    // (1/6)·0.9 + (5/6)·0.02 = 0.1666…; correlated draws widen the interval.
    assert!((mean - (0.9 / 6.0 + 0.02 * 5.0 / 6.0)).abs() < 1e-15);
    let half = Z999 * (physics::burst_loss_variance(&burst) / f64::from(n)).sqrt();
    let measured = dropped.burst as f64 / f64::from(n);
    assert!(
        (measured - mean).abs() <= half,
        "measured {measured:.4}, stationary {mean:.4} ± {half:.4}"
    );
    // The losses come in bursts: more than independent draws at the same rate would give.
    assert!(physics::burst_loss_variance(&burst) > 2.0 * mean * (1.0 - mean));
}

#[test]
fn a_transmitting_node_cannot_receive() {
    // 150 m: 0.1 s of flight; 54 bytes at 4800 bit/s: 0.09 s on the water.
    let pos = [(0, [0.0, 0.0, 0.0]), (1, [150.0, 0.0, 0.0])];
    for half_duplex in [true, false] {
        let p = evologics(json!({"half_duplex": half_duplex}));
        let mut ch = chan(&p, 1);
        ch.send(0.0, 0, &pos, &[1], 54, 1).unwrap(); // at 1 during [0.1, 0.19]
        ch.send(0.12, 1, &pos, &[0], 54, 2).unwrap(); // 1 transmits [0.12, 0.21]
        let got: Vec<_> = ch.deliveries_until(1.0).collect();
        let to_1 = got.iter().find(|d| d.to == 1).unwrap();
        let to_0 = got.iter().find(|d| d.to == 0).unwrap();
        if half_duplex {
            assert_eq!(to_1.lost, Some(DropReason::HalfDuplex));
        } else {
            assert!(to_1.is_delivered());
        }
        // 0 stopped at 0.09; 1's packet reaches it during [0.22, 0.31].
        assert!(to_0.is_delivered());
    }
    // Answering just after the reception ends loses nothing.
    let mut ch = chan(&evologics(json!({})), 1);
    ch.send(0.0, 0, &pos, &[1], 54, 1).unwrap();
    ch.deliveries_until(0.19).for_each(drop);
    ch.send(0.2, 1, &pos, &[0], 54, 2).unwrap();
    assert!(ch.deliveries_until(1.0).all(|d| d.is_delivered()));
}

#[test]
fn overlapping_receptions_from_senders_within_interference_range_are_both_lost() {
    let p = evologics(json!({"interference_range_m": 500}));
    // Receiver 1 at the origin; senders 300 m either side arrive together.
    let pos = [
        (0, [-300.0, 0.0, 0.0]),
        (1, [0.0, 0.0, 0.0]),
        (2, [300.0, 0.0, 0.0]),
    ];
    let mut ch = chan(&p, 1);
    ch.send(0.0, 0, &pos, &[1], 54, 0).unwrap();
    ch.send(0.05, 2, &pos, &[1], 54, 2).unwrap();
    let got: Vec<_> = ch.deliveries_until(2.0).collect();
    assert_eq!(got.len(), 2);
    assert!(got.iter().all(|d| d.lost == Some(DropReason::Collision)));

    // The second arrives after the first has ended (0.29 s): both delivered.
    let mut ch = chan(&p, 1);
    ch.send(0.0, 0, &pos, &[1], 54, 0).unwrap();
    ch.send(0.1, 2, &pos, &[1], 54, 2).unwrap();
    assert!(ch.deliveries_until(2.0).all(|d| d.is_delivered()));

    // A sender beyond the interference range does not hurt; it is hurt by one within it.
    let far = [
        (0, [-300.0, 0.0, 0.0]),
        (1, [0.0, 0.0, 0.0]),
        (2, [600.0, 0.0, 0.0]),
    ];
    let mut ch = chan(&p, 1);
    ch.send(0.0, 0, &far, &[1], 54, 0).unwrap(); // at 1: [0.2, 0.29]
    ch.send(0.0, 2, &far, &[1], 54, 2).unwrap(); // at 1: [0.4, 0.49]
    ch.send(0.25, 0, &far, &[1], 54, 3).unwrap(); // at 1: [0.45, 0.54], overlaps 2's
    let got: Vec<_> = ch.deliveries_until(2.0).collect();
    let lost: Vec<_> = got.iter().map(|d| (d.from, d.message, d.lost)).collect();
    assert!(lost.contains(&(0, 0, None)));
    assert!(lost.contains(&(0, 3, None)));
    assert!(lost.contains(&(2, 2, Some(DropReason::Collision))));

    // Interference does not care whom a packet is for: 2 → 3 kills 0 → 1 at 1.
    let pos4 = [
        (0, [-300.0, 0.0, 0.0]),
        (1, [0.0, 0.0, 0.0]),
        (2, [300.0, 0.0, 0.0]),
        (3, [600.0, 0.0, 0.0]),
    ];
    let mut ch = chan(&p, 1);
    ch.send(0.0, 0, &pos4, &[1], 54, 0).unwrap();
    ch.send(0.0, 2, &pos4, &[3], 54, 2).unwrap();
    let got: Vec<_> = ch.deliveries_until(2.0).collect();
    let to_1 = got.iter().find(|d| d.to == 1).unwrap();
    assert_eq!(to_1.lost, Some(DropReason::Collision));
}

#[test]
fn a_busy_sender_refuses_and_counts_it() {
    let p = evologics(json!({}));
    let pos = [(0, [0.0, 0.0, 0.0]), (1, [100.0, 0.0, 0.0])];
    let mut ch = chan(&p, 1);
    let tx = f64::from(8 * 54) / 4800.0;
    assert_eq!(
        ch.send(0.0, 0, &pos, &[1], 54, 0).unwrap(),
        SendReport::Transmitted { until: tx }
    );
    assert_eq!(
        ch.send(0.05, 0, &pos, &[1], 54, 1).unwrap(),
        SendReport::Busy { until: tx }
    );
    assert_eq!(
        ch.send(tx, 0, &pos, &[1], 54, 2).unwrap(),
        SendReport::Transmitted { until: tx + tx }
    );
    ch.deliveries_until(1.0).for_each(drop);
    let s = ch.link_stats(0, 1).unwrap();
    assert_eq!((s.sent, s.delivered, s.dropped.busy), (3, 2, 1));
    let node = ch.node_stats(0).unwrap();
    assert_eq!((node.transmissions, node.busy_refusals), (2, 1));
    // Two transmissions of 0.09 s in 1 s.
    assert!((node.occupancy(1.0) - 2.0 * tx).abs() < 1e-15);
    // Half of the second transmission lies beyond t = 0.135 s.
    assert!((node.occupancy(1.5 * tx) - 1.0).abs() < 1e-12);
}

#[test]
fn receptions_come_out_in_time_order() {
    let p = evologics(json!({}));
    let pos = [
        (0, [0.0, 0.0, 0.0]),
        (1, [1500.0, 0.0, 0.0]),
        (2, [150.0, 0.0, 0.0]),
    ];
    let mut ch = chan(&p, 1);
    ch.send(0.0, 0, &pos, &[1, 2], 54, 0).unwrap();
    let got: Vec<_> = ch.deliveries_until(5.0).map(|d| (d.to, d.at)).collect();
    assert_eq!(got.len(), 2);
    assert_eq!(got[0].0, 2);
    assert!(got[0].1 < got[1].1);
    assert_eq!(ch.in_flight(), 0);
}

/// The fate of each packet on link 0 → 1 (`None` delivered).
fn fates(ch: &mut Channel<u32>, extra: impl Fn(&mut Channel<u32>, f64)) -> Vec<Option<DropReason>> {
    let mut out = Vec::new();
    for i in 0..2000u32 {
        let t = f64::from(i);
        let pos = [(0, [0.0, 0.0, 0.0]), (1, [1250.0, 0.0, 0.0])];
        let mut all = pos.to_vec();
        all.extend([(2, [0.0, 10_000.0, 0.0]), (3, [1250.0, 100.0, 0.0])]);
        ch.send(t, 0, &all, &[1], 54, i).unwrap();
        extra(ch, t);
        out.extend(
            ch.deliveries_until(t)
                .filter(|d| d.to == 1 && d.from == 0)
                .map(|d| d.lost),
        );
    }
    out.extend(
        ch.deliveries_until(1e9)
            .filter(|d| d.to == 1 && d.from == 0)
            .map(|d| d.lost),
    );
    out
}

#[test]
fn same_seed_same_draws_and_other_links_do_not_shift_them() {
    let p = evologics(json!({
        "interference_range_m": 3000,
        "error": {"model": "range", "certain_m": 500, "max_m": 2000}
    }));
    let all = [
        (0, [0.0, 0.0, 0.0]),
        (1, [1250.0, 0.0, 0.0]),
        (2, [0.0, 10_000.0, 0.0]),
        (3, [1250.0, 100.0, 0.0]),
    ];
    let alone = fates(&mut chan(&p, 9), |_, _| {});
    assert_eq!(alone, fates(&mut chan(&p, 9), |_, _| {}));
    assert_ne!(alone, fates(&mut chan(&p, 10), |_, _| {}));
    let lost = alone.iter().filter(|f| f.is_some()).count();
    assert!(lost > 200 && lost < 1800, "{lost} of 2000 lost at PER 0.5");

    // A vehicle 10 km away, beyond interference range, talking on its own links.
    let with_far = fates(&mut chan(&p, 9), |ch, t| {
        ch.send(t + 0.5, 2, &all, &[0], 54, 0).unwrap();
    });
    assert_eq!(alone, with_far);

    // A vehicle near the receiver that sometimes collides: only the collided packets change.
    let with_near = fates(&mut chan(&p, 9), |ch, t| {
        // At 1 during [t + 0.87, t + 0.96]: over 0's packet, [t + 0.83, t + 0.92].
        if (t as u64).is_multiple_of(7) {
            ch.send(t + 0.8, 3, &all, &[2], 54, 0).unwrap();
        }
    });
    let mut collided = 0;
    for (a, b) in alone.iter().zip(&with_near) {
        if *b == Some(DropReason::Collision) {
            collided += 1;
        } else {
            assert_eq!(a, b);
        }
    }
    assert!(collided > 0);
}

#[test]
fn link_streams_are_disjoint_from_vehicle_and_current_streams() {
    assert_eq!(link_stream(0, 0), Some(1 << 63));
    assert_eq!(
        link_stream(MAX_NODE_ID, MAX_NODE_ID),
        Some((1 << 63) + (1 << 62) - 1)
    );
    assert!(link_stream(MAX_NODE_ID, MAX_NODE_ID).unwrap() < crate::core::rng::CURRENT_STREAM);
    assert_ne!(link_stream(1, 2), link_stream(2, 1));
    assert_ne!(link_stream(0, 1 << 30), link_stream(1, 0));
    assert_eq!(link_stream(MAX_NODE_ID + 1, 0), None);
    let mut ch = chan(&evologics(json!({})), 1);
    let pos = [(0, [0.0; 3]), (u32::MAX, [1.0, 0.0, 0.0])];
    assert!(ch.send(0.0, 0, &pos, &[u32::MAX], 54, 0).is_err());
}

#[test]
fn bad_calls_are_refused_not_panicked() {
    let mut ch = chan(&evologics(json!({})), 1);
    let pos = [(0, [0.0; 3]), (1, [10.0, 0.0, 0.0])];
    assert!(ch.send(0.0, 0, &pos, &[0], 54, 0).is_err());
    assert!(ch.send(0.0, 0, &pos, &[5], 54, 0).is_err());
    assert!(ch.send(0.0, 0, &pos, &[1], 0, 0).is_err());
    assert!(ch.send(f64::NAN, 0, &pos, &[1], 54, 0).is_err());
    ch.deliveries_until(3.0).for_each(drop);
    assert!(ch.send(2.0, 0, &pos, &[1], 54, 0).is_err());
    assert!(ch.send(3.0, 0, &pos, &[1], 54, 0).is_ok());
}

#[test]
fn validation_names_the_field_and_the_valid_range() {
    let (f, m) = err_of(
        json!({"model": "acoustic", "bit_rate_bps": -3, "error": {"model": "range", "certain_m": 1, "max_m": 2}}),
    );
    assert_eq!(f, "comms.bit_rate_bps");
    assert!(
        m.contains("between 1 and 1000000 bit/s") && m.contains("-3"),
        "{m}"
    );

    let (f, m) = err_of(
        json!({"model": "acoustic", "preset": "evologics-s2c-18-34", "sound_speed_m_s": 343}),
    );
    assert_eq!(f, "comms.sound_speed_m_s");
    assert!(m.contains("between 1400 and 1600 m/s"), "{m}");

    let (f, m) = err_of(json!({"model": "acoustic", "preset": "evologics-s2c-18-34",
        "burst": {"p_good_to_bad": 1.5, "p_bad_to_good": 0.1}}));
    assert_eq!(f, "comms.burst.p_good_to_bad");
    assert!(m.contains("between 0 and 1"), "{m}");

    let (f, m) = err_of(json!({"model": "acoustic", "preset": "benthos"}));
    assert_eq!(f, "comms.preset");
    assert!(
        m.contains("evologics-s2c-18-34, whoi-micromodem-psk"),
        "{m}"
    );

    let (f, _) =
        err_of(json!({"model": "acoustic", "preset": "evologics-s2c-18-34", "packet_bytes": 0}));
    assert_eq!(f, "comms.packet_bytes");

    let (f, m) = err_of(json!({"model": "acoustic", "preset": "evologics-s2c-18-34",
        "error": {"model": "range", "certain_m": 900, "max_m": 800}}));
    assert_eq!(f, "comms.error.max_m");
    assert!(m.contains("above certain_m"), "{m}");

    let (f, m) = err_of(json!({"model": "acoustic", "preset": "whoi-micromodem-psk"}));
    assert_eq!(f, "comms.error");
    assert!(m.contains("required"), "{m}");

    let (f, m) = err_of(json!({"model": "acoustic", "preset": "whoi-micromodem-psk",
        "error": {"model": "snr", "source_level_db": 185, "noise_level_db": 60}}));
    assert_eq!(f, "comms.error.carrier_khz");
    assert!(m.contains("required"), "{m}");

    let (f, m) = err_of(json!({"model": "acoustic", "preset": "evologics-s2c-18-34",
        "error": {"model": "snr", "source_level_db": 185, "noise_level_db": 60, "spreading_k": 3}}));
    assert_eq!(f, "comms.error.spreading_k");
    assert!(m.contains("between 1 and 2"), "{m}");

    // The presets themselves are valid.
    assert!(evologics(json!({})).validate("comms", 0.01).is_ok());
    assert!(
        params(json!({"model": "acoustic", "preset": "whoi-micromodem-psk",
            "error": {"model": "snr", "source_level_db": 185, "noise_level_db": 60, "carrier_khz": 25}}))
        .validate("comms", 0.01)
        .is_ok()
    );
}

#[test]
fn decoding_refuses_unknown_fields_and_names_where() {
    let e = serde_json::from_value::<CommsParams>(json!({"model": "ideal", "bit_rate_bps": 1}))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bit_rate_bps"), "{e}");
    let e = serde_json::from_value::<CommsParams>(json!({"model": "radio"}))
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"ideal\", \"acoustic\""), "{e}");
    let e = serde_json::from_value::<CommsParams>(json!({"model": "acoustic",
        "error": {"model": "range", "certain_m": 1, "max_m": 2, "falloff": 3}}))
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("error") && e.contains("falloff"), "{e}");
    let e = serde_json::from_value::<CommsParams>(json!({"model": "acoustic",
        "error": {"model": "range", "certain_m": "far", "max_m": 2}}))
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("error.certain_m"), "{e}");

    assert_eq!(CommsParams::default(), params(json!({"model": "ideal"})));
    assert!(CommsParams::default().is_ideal());
    assert!(!evologics(json!({})).is_ideal());
    let p = evologics(json!({"burst": {"p_good_to_bad": 0.1, "p_bad_to_good": 0.5}}));
    let back: CommsParams = serde_json::from_value(serde_json::to_value(&p).unwrap()).unwrap();
    assert_eq!(back, p);
}

#[test]
fn thorp_absorption_matches_published_values() {
    // About 1 dB/km near 10 kHz (Stojanovic 2007, Fig. 1): 1.19 dB/km from the formula.
    assert!((thorp_db_per_km(10.0) - 1.187).abs() < 1e-3);
    // Thorp's original form in dB/kyd (Thorp 1967), converted at 1 kyd = 0.9144 km, agrees
    // within 2 % from 1 to 50 kHz; Jensen et al. (2011, eq. 1.47) within 6 %.
    for f in [1.0, 2.0, 5.0, 10.0, 20.0, 26.0, 50.0] {
        let f2: f64 = f * f;
        let kyd = 0.1 * f2 / (1.0 + f2) + 40.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003;
        let thorp_1967 = kyd / 0.9144;
        let jensen = 3.3e-3 + 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 3.0e-4 * f2;
        let a = thorp_db_per_km(f);
        assert!(
            (a / thorp_1967 - 1.0).abs() < 0.02,
            "{f} kHz: {a} vs {thorp_1967}"
        );
        assert!((a / jensen - 1.0).abs() < 0.06, "{f} kHz: {a} vs {jensen}");
    }
    // Absorption grows with frequency over the modem bands.
    let a: Vec<f64> = (1..=50).map(|f| thorp_db_per_km(f64::from(f))).collect();
    assert!(a.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn bit_and_packet_error_rates_match_their_references() {
    // BPSK: BER = 1e-5 at Eb/N0 = 9.6 dB (Proakis & Salehi, Digital Communications, Fig. 4.2-4).
    let ber = bpsk_ber(10f64.powf(0.96));
    assert!(ber > 0.8e-5 && ber < 1.2e-5, "{ber}");
    assert_eq!(bpsk_ber(0.0), 0.5);
    // PER = 1 − (1 − BER)^(8L), also where the direct form loses its digits.
    for ber in [1e-12, 1e-6, 1e-3, 0.1] {
        let direct = 1.0 - (1.0f64 - ber).powi(8 * 54);
        assert!((per_from_ber(ber, 54) - direct).abs() <= 1e-12 + 1e-9 * direct);
    }
    assert!((per_from_ber(1e-15, 54) - 432e-15).abs() < 1e-20);
}

#[test]
fn the_range_fall_off_is_continuous_monotone_and_symmetric() {
    assert_eq!(range_per(500.0, 500.0, 2000.0, 10.0), 0.0);
    assert!(range_per(500.001, 500.0, 2000.0, 10.0) < 1e-6);
    assert!(range_per(1999.999, 500.0, 2000.0, 10.0) > 1.0 - 1e-6);
    assert_eq!(range_per(2000.0, 500.0, 2000.0, 10.0), 1.0);
    assert!((range_per(1250.0, 500.0, 2000.0, 10.0) - 0.5).abs() < 1e-15);
    let xs: Vec<f64> = (0..=300)
        .map(|i| range_per(500.0 + 5.0 * f64::from(i), 500.0, 2000.0, 10.0))
        .collect();
    assert!(
        xs.windows(2)
            .all(|w| w[0] < w[1] || (w[0] == 1.0 && w[1] == 1.0))
    );
}

#[test]
fn summaries_report_every_link_and_sender() {
    let p = evologics(json!({"error": {"model": "range", "certain_m": 500, "max_m": 2000}}));
    let mut ch = chan(&p, 4);
    let pos = [
        (0, [0.0; 3]),
        (1, [1250.0, 0.0, 0.0]),
        (2, [100.0, 0.0, 0.0]),
    ];
    for i in 0..100u32 {
        ch.send(f64::from(i), 0, &pos, &[1, 2], 54, i).unwrap();
        ch.deliveries_until(f64::from(i)).for_each(drop);
    }
    // The last packet to each receiver is still on its way.
    assert_eq!(ch.in_flight(), 2);
    let s = ch.link_stats(0, 1).unwrap();
    assert_eq!(s.sent, s.delivered + s.dropped.total() + 1);
    ch.deliveries_until(1000.0).for_each(drop);
    let links = ch.link_summaries();
    assert_eq!(links.len(), 2);
    for l in &links {
        assert_eq!(l.sent, 100);
        assert_eq!(l.sent, l.delivered + l.dropped.total());
        assert!(l.delay_p50_s <= l.delay_p95_s && l.delay_p95_s <= l.delay_max_s);
    }
    let near = &links[1];
    assert_eq!((near.to, near.delivered, near.dropped.total()), (2, 100, 0));
    let d = 100.0 / 1500.0 + 432.0 / 4800.0;
    assert_eq!(near.delay_p50_s, Some(d));
    let nodes = ch.node_summaries(100.0);
    assert_eq!(nodes.len(), 1);
    assert_eq!(nodes[0].transmissions, 100);
    assert!((nodes[0].occupancy - 0.09).abs() < 1e-12);
}

#[test]
fn a_send_to_no_one_still_occupies_the_modem_and_interferes() {
    let p = evologics(json!({}));
    let pos = [
        (0, [-300.0, 0.0, 0.0]),
        (1, [0.0, 0.0, 0.0]),
        (2, [300.0, 0.0, 0.0]),
    ];
    let mut ch = chan(&p, 1);
    ch.send(0.0, 2, &pos, &[], 54, 0).unwrap();
    assert!(matches!(
        ch.send(0.01, 2, &pos, &[1], 54, 1).unwrap(),
        SendReport::Busy { .. }
    ));
    ch.send(0.0, 0, &pos, &[1], 54, 2).unwrap();
    let got: Vec<_> = ch.deliveries_until(2.0).collect();
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].lost, Some(DropReason::Collision));
    assert_eq!(ch.node_stats(2).unwrap().transmissions, 1);
}

#[test]
fn a_links_delay_sample_stays_bounded_and_uniform_and_its_maximum_exact() {
    let params: CommsParams = serde_json::from_value(serde_json::json!({
        "model": "acoustic", "bit_rate_bps": 4800,
        "error": {"model": "range", "certain_m": 1.0e5, "max_m": 2.0e5}
    }))
    .unwrap();
    let mut ch = Channel::<()>::new(&params, 1).unwrap();
    let n = 10_000;
    for k in 0..n {
        // Distances grow with k, so the delays do too and the kept ones show the stride.
        let t = k as f64;
        let d = 100.0 + k as f64 * 0.01;
        let positions = [(1, [0.0; 3]), (2, [d, 0.0, 0.0])];
        ch.send(t, 1, &positions, &[2], 54, ()).unwrap();
        ch.deliveries_until(t + 0.9).count();
    }
    let s = ch.link_stats(1, 2).unwrap();
    assert_eq!(s.delivered, n);
    assert!(s.delays_s().len() <= DELAY_SAMPLE_CAP && s.delays_s().len() > DELAY_SAMPLE_CAP / 2);
    // Uniform: the median of the sample sits at the median delivery.
    let mid =
        crate::core::comms::physics::delay_s(100.0 + 0.01 * (n as f64 / 2.0), 1500.0, 54, 4800.0);
    let p50 = s.delay_percentile_s(50.0).unwrap();
    assert!(
        (p50 - mid).abs() < 0.01 * 20.0 / 1500.0,
        "{p50} against {mid}"
    );
    let last =
        crate::core::comms::physics::delay_s(100.0 + 0.01 * (n - 1) as f64, 1500.0, 54, 4800.0);
    assert_eq!(ch.link_summaries()[0].delay_max_s, Some(last));
}

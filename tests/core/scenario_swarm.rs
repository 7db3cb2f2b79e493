//! The generated swarm preset (issue 12 §1): every layout validates at 1, 2, 7 and 100
//! followers, keeps its neighbours `spacing` apart as the module documents, starts each
//! follower off its own slot, and refuses bad parameters naming the parameter and its range.

use auvswarm::core::error::SimError;
use auvswarm::core::scenario::{
    self, LeaderReference, MAX_FOLLOWERS, PresetParams, Scenario, SwarmLayout, TreeSpec,
    build_preset, validate_slots,
};
use auvswarm::core::sim::Simulation;

const COUNTS: [usize; 4] = [1, 2, 7, 100];
const SPACINGS: [f64; 3] = [4.0, 0.5, 5.0];

fn params(n: usize, layout: SwarmLayout, spacing: f64) -> PresetParams {
    PresetParams {
        followers: Some(n as u64),
        layout: Some(layout.as_str().to_owned()),
        spacing: Some(spacing),
        seed: Some(3),
    }
}

fn build(n: usize, layout: SwarmLayout, spacing: f64) -> Scenario {
    build_preset("swarm", &params(n, layout, spacing))
        .unwrap_or_else(|e| panic!("{} x{n} at {spacing} m: {e}", layout.as_str()))
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// For each slot, the distance to the nearest other slot.
fn nearest(slots: &[[f64; 3]]) -> Vec<f64> {
    slots
        .iter()
        .enumerate()
        .map(|(i, a)| {
            slots
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, b)| dist(a, b))
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs()
}

fn invalid(e: SimError) -> (String, String) {
    match e {
        SimError::Invalid { field, message } => (field, message),
        other => panic!("not an input error: {other}"),
    }
}

#[test]
fn every_layout_validates_at_every_count_and_spacing() {
    let paper = scenario::paper();
    for layout in SwarmLayout::ALL {
        for n in COUNTS {
            for spacing in SPACINGS {
                let s = build(n, layout, spacing);
                let what = format!("{} x{n} at {spacing} m", layout.as_str());
                s.validate().unwrap_or_else(|e| panic!("{what}: {e}"));
                assert_eq!(s.followers.len(), n, "{what}");
                let ids: Vec<u32> = s.followers.iter().map(|f| f.id).collect();
                assert_eq!(ids, (1..=n as u32).collect::<Vec<_>>(), "{what}");
                let slots: Vec<[f64; 3]> = s.followers.iter().map(|f| f.slot).collect();
                validate_slots("slots", &slots).unwrap_or_else(|e| panic!("{what}: {e}"));
                assert_eq!(s.seed, 3, "{what}");
                assert_eq!(s.name, format!("swarm-{}-{n}", layout.as_str()));
                assert!(s.events.is_empty(), "{what}");
                assert_eq!(s.tree, TreeSpec::Prim, "{what}");
                assert_eq!(s.controller, paper.controller, "{what}");
                assert_eq!(s.observer, paper.observer, "{what}");
                assert_eq!(s.vehicle, paper.vehicle, "{what}");
                for f in &s.followers {
                    assert!(f.fault.is_none() && f.controller.is_none(), "{what}");
                    assert_eq!(f.slot[2], 0.0, "{what}: slots lie in the leader's plane");
                }
            }
        }
    }
}

#[test]
fn no_two_slots_are_closer_than_the_spacing_nor_any_slot_to_the_leader() {
    for layout in SwarmLayout::ALL {
        for n in COUNTS {
            for spacing in SPACINGS {
                let s = build(n, layout, spacing);
                let slots: Vec<[f64; 3]> = s.followers.iter().map(|f| f.slot).collect();
                for (i, d) in nearest(&slots).into_iter().enumerate() {
                    assert!(
                        d >= spacing * (1.0 - 1e-9),
                        "{} x{n}: slot {i} is {d} m from its nearest, spacing {spacing}",
                        layout.as_str()
                    );
                }
                for slot in &slots {
                    let r = dist(slot, &[0.0; 3]);
                    assert!(
                        r >= spacing * (1.0 - 1e-9),
                        "{slot:?} is {r} m from the leader"
                    );
                }
            }
        }
    }
}

#[test]
fn grid_and_line_neighbours_are_exactly_the_spacing_apart() {
    for layout in [SwarmLayout::Grid, SwarmLayout::Line] {
        for n in [2, 7, 100] {
            for spacing in SPACINGS {
                let s = build(n, layout, spacing);
                let slots: Vec<[f64; 3]> = s.followers.iter().map(|f| f.slot).collect();
                for (i, d) in nearest(&slots).into_iter().enumerate() {
                    assert!(
                        close(d, spacing),
                        "{} x{n}: slot {i}'s nearest neighbour is {d} m, spacing {spacing}",
                        layout.as_str()
                    );
                }
            }
        }
    }
    // The grid is square: 100 followers make 10 rows of 10; the line is one row.
    let grid = build(100, SwarmLayout::Grid, 5.0);
    let rows: std::collections::BTreeSet<i64> = grid
        .followers
        .iter()
        .map(|f| (f.slot[1] / 5.0).round() as i64)
        .collect();
    assert_eq!(rows.len(), 10);
    let line = build(7, SwarmLayout::Line, 5.0);
    assert!(line.followers.iter().all(|f| f.slot[1] == 5.0));
    let xs: Vec<f64> = line.followers.iter().map(|f| f.slot[0]).collect();
    assert_eq!(xs, [-15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0]);
}

#[test]
fn wedge_arms_step_the_spacing_from_the_leader() {
    for n in [1, 2, 7, 100] {
        let spacing = 5.0;
        let s = build(n, SwarmLayout::Wedge, spacing);
        for (i, f) in s.followers.iter().enumerate() {
            // The slot before it on its arm, or the leader for the first of each arm.
            let before = if i < 2 {
                [0.0; 3]
            } else {
                s.followers[i - 2].slot
            };
            let d = dist(&f.slot, &before);
            assert!(close(d, spacing), "wedge x{n}: slot {i} is {d} m on");
            // Arms at 45° to +y: +x for the even indices, −x for the odd.
            assert!(close(f.slot[0].abs(), f.slot[1]), "{:?}", f.slot);
            assert_eq!(f.slot[0] > 0.0, i % 2 == 0);
        }
        if n >= 3 {
            let slots: Vec<[f64; 3]> = s.followers.iter().map(|f| f.slot).collect();
            let min = nearest(&slots).into_iter().fold(f64::INFINITY, f64::min);
            assert!(close(min, spacing), "wedge x{n}: nearest pair {min} m");
        }
    }
}

#[test]
fn ring_neighbours_are_the_spacing_apart_from_six_followers_on() {
    let spacing = 5.0;
    for n in [1, 2, 5, 6, 7, 100] {
        let s = build(n, SwarmLayout::Ring, spacing);
        let radii: Vec<f64> = s
            .followers
            .iter()
            .map(|f| dist(&f.slot, &[0.0; 3]))
            .collect();
        let r = radii[0];
        assert!(radii.iter().all(|x| close(*x, r)), "ring x{n}: {radii:?}");
        let expected_r = if n > 1 {
            (spacing / (2.0 * (std::f64::consts::PI / n as f64).sin())).max(spacing)
        } else {
            spacing
        };
        assert!(close(r, expected_r), "ring x{n}: radius {r}");
        if n > 1 {
            // Consecutive followers are neighbours on the circle.
            let chord = dist(&s.followers[0].slot, &s.followers[1].slot);
            if n >= 6 {
                assert!(close(chord, spacing), "ring x{n}: chord {chord}");
            } else {
                assert!(chord > spacing * 1.1, "ring x{n}: chord {chord}");
            }
        }
    }
    // 100 followers 5 m apart: a circumference of about 500 m (the chords are shorter than the arcs).
    let s = build(100, SwarmLayout::Ring, spacing);
    let r = dist(&s.followers[0].slot, &[0.0; 3]);
    assert!(
        (r - 500.0 / (2.0 * std::f64::consts::PI)).abs() < 0.05,
        "{r}"
    );
}

#[test]
fn each_follower_starts_off_its_own_slot_nearer_it_than_any_other() {
    let (eta_d, _, _) = LeaderReference::default().evaluate(0.0);
    for layout in SwarmLayout::ALL {
        for spacing in [0.5, 4.0, 40.0] {
            let s = build(7, layout, spacing);
            let offset = (spacing / 4.0).min(1.0);
            for (i, f) in s.followers.iter().enumerate() {
                let pos = [f.initial.eta[0], f.initial.eta[1], f.initial.eta[2]];
                let goal = [
                    eta_d[0] + f.slot[0],
                    eta_d[1] + f.slot[1],
                    eta_d[2] + f.slot[2],
                ];
                let d = dist(&pos, &goal);
                assert!(
                    close(d, offset),
                    "{}: follower {i} {d} m off",
                    layout.as_str()
                );
                for other in &s.followers {
                    if other.id != f.id {
                        let g = [
                            eta_d[0] + other.slot[0],
                            eta_d[1] + other.slot[1],
                            eta_d[2] + other.slot[2],
                        ];
                        assert!(
                            dist(&pos, &g) > d,
                            "follower {i} nearer slot of {}",
                            other.id
                        );
                    }
                }
                assert_eq!(f.initial.v, [0.0; 6]);
            }
        }
    }
}

#[test]
fn the_swarm_of_n_is_the_default_grid_and_builds_alike_twice() {
    let s = scenario::swarm(10);
    assert_eq!(
        s,
        build_preset(
            "swarm",
            &PresetParams {
                followers: Some(10),
                ..PresetParams::default()
            }
        )
        .unwrap()
    );
    assert_eq!(
        s,
        scenario::preset("swarm").unwrap(),
        "10 followers by default"
    );
    assert_eq!(s.name, "swarm-grid-10");
    // The grid of old: 4 m lattice, rows of ⌈√n⌉ centred on the leader, 1 m off the slot.
    assert_eq!(s.followers[0].slot, [-6.0, 4.0, 0.0]);
    assert_eq!(s.followers[5].slot, [-2.0, 8.0, 0.0]);
    assert_eq!(
        build(100, SwarmLayout::Ring, 5.0),
        build(100, SwarmLayout::Ring, 5.0)
    );
}

#[test]
fn a_large_ring_sets_up_and_converges_from_its_start_offsets() {
    // 100 followers build and pass the engine's checks (Prim over the slots included).
    Simulation::new(build(100, SwarmLayout::Ring, 4.0), None).unwrap();
    // Seven run 3 s: the formation error shrinks from the 1 m start offset.
    let mut sim = Simulation::new(build(7, SwarmLayout::Ring, 4.0), None).unwrap();
    let first_max = |sim: &Simulation| {
        sim.telemetry()
            .iter()
            .filter(|r| r.t == sim.telemetry()[0].t)
            .map(|r| {
                r.z1.unwrap()[..3]
                    .iter()
                    .fold(0.0f64, |m, x| m.max(x.abs()))
            })
            .fold(0.0f64, f64::max)
    };
    sim.step();
    let start = first_max(&sim);
    assert!(start > 0.5, "start error {start}");
    while sim.time() < 3.0 {
        assert!(sim.step().running);
    }
    let last_t = sim.telemetry().back().unwrap().t;
    let end = sim
        .telemetry()
        .iter()
        .filter(|r| r.t == last_t)
        .map(|r| {
            r.z1.unwrap()[..3]
                .iter()
                .fold(0.0f64, |m, x| m.max(x.abs()))
        })
        .fold(0.0f64, f64::max);
    assert!(
        end < 0.5 * start,
        "max |z1| {start} m at the start, {end} m at 3 s"
    );
}

#[test]
fn bad_parameters_are_refused_naming_the_parameter_and_its_range() {
    let swarm = |p: PresetParams| invalid(build_preset("swarm", &p).unwrap_err());
    let with = |f: fn(&mut PresetParams)| {
        let mut p = PresetParams::default();
        f(&mut p);
        p
    };
    assert_eq!(
        swarm(with(|p| p.followers = Some(0))),
        (
            "followers".into(),
            format!("must be between 1 and {MAX_FOLLOWERS} (got 0)")
        )
    );
    assert_eq!(
        swarm(with(|p| p.followers = Some(u64::MAX))).1,
        format!("must be between 1 and {MAX_FOLLOWERS} (got {})", u64::MAX)
    );
    assert_eq!(
        swarm(with(|p| p.layout = Some("hex".into()))),
        (
            "layout".into(),
            r#"must be one of grid, line, wedge, ring (got "hex")"#.into()
        )
    );
    for bad in [0.0, -1.0, 0.001, f64::NAN, f64::INFINITY, 20_000.0] {
        let (field, message) = invalid(
            build_preset(
                "swarm",
                &PresetParams {
                    spacing: Some(bad),
                    ..PresetParams::default()
                },
            )
            .unwrap_err(),
        );
        assert_eq!(field, "spacing");
        assert_eq!(
            message,
            format!("must be between 0.01 and 10000 m (got {bad})")
        );
    }
    // The other presets take the seed alone.
    let (field, message) = invalid(
        build_preset(
            "paper",
            &PresetParams {
                followers: Some(3),
                ..PresetParams::default()
            },
        )
        .unwrap_err(),
    );
    assert_eq!(field, "followers");
    assert_eq!(
        message,
        "the paper preset does not take followers (it takes seed; followers is a parameter of swarm)"
    );
    let paper = build_preset(
        "paper",
        &PresetParams {
            seed: Some(9),
            ..PresetParams::default()
        },
    )
    .unwrap();
    assert_eq!(paper.seed, 9);
    let (field, message) = invalid(build_preset("nope", &PresetParams::default()).unwrap_err());
    assert_eq!(field, "preset");
    assert!(message.contains("paper, paper-literal, swarm"), "{message}");
}

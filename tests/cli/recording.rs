//! MCAP recordings (issue 6): read back with the `mcap` crate's reader, a recording has one
//! channel per signal group with its JSON Schema, one message per follower and recorded
//! sample, every event-log entry on the events channel, the scenario, seed and version as
//! metadata, monotone simulated log times, and the same bytes on every run.

#[path = "../support/recording_reader.rs"]
mod reader;

use std::path::Path;
use std::process::Command;

use auvswarm::core::scenario;
use auvswarm::core::sim::Simulation;
use auvswarm::recording::{self, RecordingInput};
use auvswarm::signals::{Topic, time_ns};
use serde_json::Value;

/// The paper preset cut to 22 s: AUV-1's comm loss at 20 s (with its reconfiguration)
/// falls inside it.
fn short_paper() -> Simulation {
    let mut s = scenario::preset("paper").unwrap();
    s.duration_s = 22.0;
    s.events.retain(|e| e.at < s.duration_s);
    let mut sim = Simulation::new(s, None).unwrap();
    sim.run_to_end();
    sim
}

fn bytes_of(sim: &Simulation) -> Vec<u8> {
    recording::to_bytes(
        RecordingInput {
            scenario: sim.scenario(),
            injected: &[],
            log: sim.event_log(),
            packets: None,
        },
        sim.telemetry(),
    )
    .unwrap()
}

#[test]
fn a_recording_has_every_channel_with_its_schema_and_one_message_per_row() {
    let sim = short_paper();
    let rec = reader::read(&bytes_of(&sim));
    let topics: Vec<&str> = rec.channels.keys().map(String::as_str).collect();
    assert_eq!(
        topics,
        [
            "/auvswarm/control",
            "/auvswarm/events",
            "/auvswarm/observer",
            "/auvswarm/state",
            "/auvswarm/triggers",
            "/scene",
            "/tf"
        ]
    );
    for t in Topic::ALL {
        let spec = t.spec();
        let c = &rec.channels[spec.name];
        assert_eq!(c.schema_name, spec.schema_name);
        assert_eq!(c.schema_encoding, "jsonschema");
        assert_eq!(c.message_encoding, "json");
    }
    assert_eq!(rec.channels["/tf"].schema_name, "foxglove.FrameTransforms");
    assert_eq!(rec.channels["/scene"].schema_name, "foxglove.SceneUpdate");

    let rows = sim.telemetry();
    assert_eq!(rows.len(), 5 * 2200, "five followers, 2200 samples");
    for topic in ["/auvswarm/state", "/auvswarm/control", "/auvswarm/observer"] {
        assert_eq!(rec.count(topic), rows.len(), "{topic}");
    }
    let fired = rows.iter().filter(|r| r.triggered.contains(&true)).count();
    assert!(fired > 0);
    assert_eq!(rec.count("/auvswarm/triggers"), fired);
    assert_eq!(rec.count("/auvswarm/events"), sim.event_log().len());
    assert_eq!(rec.stats.message_count as usize, rec.messages.len());
    // Geometry at 20 Hz of simulated time over 22 s, plus the samples where the tree changed.
    let tf = rec.count("/tf");
    assert_eq!(rec.count("/scene"), tf);
    assert!((440..=450).contains(&tf), "{tf} geometry messages");

    // Log time = simulated time, ns, on every signal message.
    for m in &rec.messages {
        assert_eq!(m.publish_time, m.log_time);
        if let Some(t) = m.data.get("t").and_then(Value::as_f64) {
            assert_eq!(m.log_time, time_ns(t), "{}", m.topic);
        }
    }
    assert_eq!(rec.stats.message_start_time, 0);
    assert_eq!(rec.stats.message_end_time, time_ns(2199.0 * 0.01));

    // The rows come through unchanged: the last state of follower 3.
    let last = rows.iter().rev().find(|r| r.vehicle == 3).unwrap();
    let state = rec
        .on("/auvswarm/state")
        .filter(|m| m.data["vehicle"] == 3)
        .last()
        .unwrap();
    let eta: Vec<f64> = state.data["eta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(eta, last.eta);
}

#[test]
fn events_geometry_and_metadata_describe_the_run() {
    let sim = short_paper();
    let rec = reader::read(&bytes_of(&sim));

    let events: Vec<&reader::Msg> = rec.on("/auvswarm/events").collect();
    assert_eq!(events[0].data["reconfiguration"]["cause"], "initial");
    let loss = events
        .iter()
        .find(|m| m.data["reconfiguration"]["cause"] == "comm_loss")
        .expect("the comm loss reconfigures the tree");
    assert_eq!(loss.log_time, 20_000_000_000);
    assert_eq!(loss.data["reconfiguration"]["vehicle"], 1);
    let tree = loss.data["reconfiguration"]["parent"].as_object().unwrap();
    assert!(!tree.contains_key("1"), "the lost vehicle leaves the tree");
    assert_eq!(tree.len(), 4);
    assert!(loss.data["reconfiguration"]["tree_cost"].as_f64().unwrap() > 0.0);
    assert_eq!(events[1].data["event"]["kind"], "comm_loss");
    assert_eq!(events[1].log_time, 20_000_000_000);

    // The scene after the loss draws AUV-1 in the lost colour and leaves it out of the tree.
    let scene = rec.on("/scene").last().unwrap();
    let entities = scene.data["entities"].as_array().unwrap();
    let auv1 = entities.iter().find(|e| e["id"] == "auv1").unwrap();
    assert_eq!(auv1["metadata"][0]["value"], "lost");
    assert_eq!(
        auv1["cubes"][0]["color"]["r"],
        auvswarm::signals::LOST_COLOUR[0]
    );
    let tree = entities.iter().find(|e| e["id"] == "tree").unwrap();
    assert_eq!(tree["lines"][0]["points"].as_array().unwrap().len(), 2 * 4);
    // A geometry message is written at the loss itself, not up to 50 ms later.
    assert!(rec.on("/tf").any(|m| m.log_time == 20_000_000_000));
    let tf = rec.on("/tf").last().unwrap();
    let frames: Vec<&str> = tf.data["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["child_frame_id"].as_str().unwrap())
        .collect();
    assert_eq!(
        frames,
        ["ned", "leader", "auv1", "auv2", "auv3", "auv4", "auv5"]
    );

    assert_eq!(rec.metadata["seed"], sim.scenario().seed.to_string());
    assert_eq!(rec.metadata["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(rec.metadata["injected_events"], "[]");
    let scenario: auvswarm::core::scenario::Scenario =
        serde_json::from_str(&rec.metadata["scenario"]).unwrap();
    assert_eq!(&scenario, sim.scenario());
}

#[test]
fn the_same_run_gives_the_same_bytes() {
    let a = bytes_of(&short_paper());
    let b = bytes_of(&short_paper());
    assert!(a.starts_with(b"\x89MCAP0\r\n"));
    assert_eq!(a.len(), b.len());
    assert!(a == b, "the same run, the same bytes");
}

fn run_cli(out: &Path, mcap: &Path, extra: &[&str]) {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("api/scenarios/open-loop.json");
    let o = Command::new(env!("CARGO_BIN_EXE_auvswarm"))
        .arg("run")
        .arg(&scenario)
        .args(["--quiet", "--out"])
        .arg(out)
        .arg("--mcap")
        .arg(mcap)
        .args(extra)
        .output()
        .expect("binary runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn auvswarm_run_mcap_writes_a_deterministic_recording() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("a.mcap"),
        dir.path().join("b.mcap"),
        dir.path().join("c.mcap"),
    );
    run_cli(&dir.path().join("out-a"), &a, &[]);
    run_cli(&dir.path().join("out-b"), &b, &[]);
    run_cli(&dir.path().join("out-c"), &c, &["--seed", "12345"]);
    let (a, b, c) = (
        std::fs::read(a).unwrap(),
        std::fs::read(b).unwrap(),
        std::fs::read(c).unwrap(),
    );
    // Not assert_eq: a failure would print megabytes.
    assert!(a == b, "two runs, the same bytes");
    assert!(a != c, "another seed, another recording");
    let rec = reader::read(&a);
    let csv = std::fs::read_to_string(dir.path().join("out-a/telemetry.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert_eq!(rec.count("/auvswarm/state"), rows);
    assert_eq!(rec.count("/auvswarm/control"), rows);
    let scenario: Value = serde_json::from_str(&rec.metadata["scenario"]).unwrap();
    assert_eq!(rec.metadata["seed"], scenario["seed"].to_string());
    assert_eq!(reader::read(&c).metadata["seed"], "12345");
    let events: Vec<&reader::Msg> = rec.on("/auvswarm/events").collect();
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].data["reconfiguration"]["cause"], "initial");
}

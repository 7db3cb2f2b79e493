//! `GET /v1/sessions/{id}/recording.mcap` over a real server: the download read back with
//! the `mcap` crate's reader matches the session's telemetry, events and export, two
//! sessions of the same scenario give the same bytes, injected events are recorded as
//! such, an acoustic session's recording carries every packet the summary counts on
//! `/auvswarm/comms` (an ideal one has no such channel), and unknown sessions are 404 with
//! the envelope.

use std::time::{Duration, Instant};

use serde_json::{Value, json};

#[path = "../support/recording_reader.rs"]
pub(crate) mod reader;

use crate::helpers::{TestApp, WAIT, assert_error, spawn_app};

/// The paper preset, 21 s long (AUV-1's comm loss at 20 s is inside), in fast mode.
async fn short_paper(app: &TestApp) -> Value {
    let r = app.get("/v1/presets/paper").await;
    let mut body: Value = r.json().await.unwrap();
    body["scenario"]["duration_s"] = json!(21.0);
    body["scenario"]["events"] = json!([{"at": 20.0, "kind": "comm_loss", "vehicle": 1}]);
    body["scenario"].clone()
}

async fn create(app: &TestApp, body: Value) -> String {
    let r = app.post_json("/v1/sessions", &body).await;
    assert_eq!(r.status(), 201);
    let v: Value = r.json().await.unwrap();
    v["session"]["id"].as_str().unwrap().to_owned()
}

async fn wait_finished(app: &TestApp, id: &str) {
    let deadline = Instant::now() + 3 * WAIT;
    loop {
        let v: Value = app
            .get(&format!("/v1/sessions/{id}"))
            .await
            .json()
            .await
            .unwrap();
        if v["session"]["state"] == "finished" {
            return;
        }
        assert!(Instant::now() < deadline, "still {}", v["session"]["state"]);
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

async fn json_of(app: &TestApp, path: &str) -> Value {
    let r = app.get(path).await;
    assert_eq!(r.status(), 200, "{path}");
    r.json().await.unwrap()
}

async fn download(app: &TestApp, id: &str) -> Vec<u8> {
    let r = app.get(&format!("/v1/sessions/{id}/recording.mcap")).await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "application/octet-stream");
    let disposition = r.headers()["content-disposition"]
        .to_str()
        .unwrap()
        .to_owned();
    assert_eq!(
        disposition,
        format!("attachment; filename=\"auvswarm-paper-{id}.mcap\"")
    );
    r.bytes().await.unwrap().to_vec()
}

#[tokio::test]
async fn a_finished_session_downloads_as_a_recording_of_its_telemetry_and_events() {
    let app = spawn_app().await;
    let scenario = short_paper(&app).await;
    let body = json!({"scenario": scenario, "mode": {"kind": "fast"}});
    let a = create(&app, body.clone()).await;
    let b = create(&app, body).await;
    wait_finished(&app, &a).await;
    wait_finished(&app, &b).await;

    let bytes = download(&app, &a).await;
    assert!(
        bytes == download(&app, &b).await,
        "same scenario, same bytes"
    );
    let rec = reader::read(&bytes);
    assert_eq!(rec.channels.len(), 7);
    assert!(
        !rec.channels.contains_key("/auvswarm/comms"),
        "an ideal run declares no packet channel"
    );
    assert!(!rec.metadata.contains_key("packets_not_recorded"));
    for (topic, c) in &rec.channels {
        assert_eq!(
            (c.message_encoding.as_str(), c.schema_encoding.as_str()),
            ("json", "jsonschema"),
            "{topic}"
        );
    }
    assert!(rec.messages.iter().all(|m| m.publish_time == m.log_time));
    assert_eq!(rec.channels["/scene"].schema_name, "foxglove.SceneUpdate");

    let telemetry = json_of(&app, &format!("/v1/sessions/{a}/telemetry")).await;
    let rows = telemetry["telemetry"].as_array().unwrap();
    assert_eq!(rows.len(), 5 * 2100);
    assert_eq!(rec.count("/auvswarm/state"), rows.len());
    assert_eq!(rec.count("/auvswarm/observer"), rows.len());
    let fired = rows
        .iter()
        .filter(|r| {
            r["triggered"]
                .as_array()
                .unwrap()
                .contains(&Value::Bool(true))
        })
        .count();
    assert_eq!(rec.count("/auvswarm/triggers"), fired);
    let events = json_of(&app, &format!("/v1/sessions/{a}/events")).await;
    let log = events["events"].as_array().unwrap();
    let recorded: Vec<Value> = rec.on("/auvswarm/events").map(|m| m.data.clone()).collect();
    assert_eq!(&recorded, log, "the event log, entry for entry");
    assert!(
        recorded
            .iter()
            .any(|e| e["reconfiguration"]["cause"] == "comm_loss")
    );

    let export = json_of(&app, &format!("/v1/sessions/{a}/export")).await;
    let scenario: Value = serde_json::from_str(&rec.metadata["scenario"]).unwrap();
    assert_eq!(scenario, export["replay"]["scenario"]);
    assert_eq!(
        rec.metadata["seed"],
        export["replay"]["scenario"]["seed"].to_string()
    );
    assert_eq!(rec.metadata["version"], env!("CARGO_PKG_VERSION"));
}

#[tokio::test]
async fn injected_events_are_recorded_and_a_paused_session_is_recorded_so_far() {
    let app = spawn_app().await;
    let scenario = short_paper(&app).await;
    let id = create(
        &app,
        json!({"scenario": scenario, "mode": {"kind": "fast"}, "autostart": false}),
    )
    .await;
    let step = |n: u64| json!({"action": "step", "steps": n});
    let r = app
        .post_json(&format!("/v1/sessions/{id}/control"), &step(100))
        .await;
    assert_eq!(r.status(), 200);
    let r = app
        .post_json(
            &format!("/v1/sessions/{id}/events"),
            &json!({"kind": "comm_loss", "vehicle": 3}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let r = app
        .post_json(&format!("/v1/sessions/{id}/control"), &step(50))
        .await;
    assert_eq!(r.status(), 200);

    let rec = reader::read(&download(&app, &id).await);
    assert_eq!(rec.count("/auvswarm/state"), 5 * 150);
    let injected: Vec<&reader::Msg> = rec
        .on("/auvswarm/events")
        .filter(|m| m.data["injected"] == true)
        .collect();
    assert_eq!(injected.len(), 1);
    assert_eq!(injected[0].data["event"]["kind"], "comm_loss");
    assert_eq!(injected[0].log_time, 1_000_000_000, "applied at sample 100");
    let listed: Value = serde_json::from_str(&rec.metadata["injected_events"]).unwrap();
    assert_eq!(
        listed,
        json!([{"at": 1.0, "kind": "comm_loss", "vehicle": 3}])
    );
    // Vehicle 3 is lost from the injection on, in the state and in the scene.
    let last = rec
        .on("/auvswarm/state")
        .filter(|m| m.data["vehicle"] == 3)
        .last()
        .unwrap();
    assert_eq!(last.data["active"], false);
    assert!(
        last.data.get("error").is_none(),
        "no error out of formation"
    );
    assert!(last.data.get("parent").is_none(), "out of the tree");
    assert_eq!(rec.stats.message_end_time, 1_490_000_000);
}

#[tokio::test]
async fn an_acoustic_session_records_every_packet_the_summary_counts() {
    let app = spawn_app().await;
    let mut scenario = short_paper(&app).await;
    scenario["duration_s"] = json!(10.0);
    scenario["events"] = json!([]);
    scenario["comms"] = json!({"model": "acoustic", "preset": "evologics-s2c-18-34"});
    let id = create(
        &app,
        json!({"scenario": scenario, "mode": {"kind": "fast"}, "autostart": false}),
    )
    .await;
    // Paused 5 s in: the recording is of the run so far, and so is the summary.
    let r = app
        .post_json(
            &format!("/v1/sessions/{id}/control"),
            &json!({"action": "step", "steps": 500}),
        )
        .await;
    assert_eq!(r.status(), 200);

    let rec = reader::read(&download(&app, &id).await);
    assert_eq!(rec.channels.len(), 8);
    assert_eq!(
        rec.channels["/auvswarm/comms"].schema_name,
        "auvswarm.Packet"
    );
    assert_eq!(rec.metadata["packets_not_recorded"], "0");
    let summary = json_of(&app, &format!("/v1/sessions/{id}/summary")).await;
    let comms = &summary["summary"]["comms"];
    let dropped = comms["dropped"].as_object().unwrap();
    let count = |v: &Value| v.as_u64().unwrap();
    // A busy sender puts nothing on the water: counted as dropped, never a packet.
    let resolved = count(&comms["delivered"]) + dropped.values().map(count).sum::<u64>()
        - count(&dropped["busy"]);
    let packets: Vec<&reader::Msg> = rec.on("/auvswarm/comms").collect();
    assert!(resolved > 100, "{resolved} packets in 5 s");
    assert_eq!(packets.len() as u64, resolved);
    let delivered = packets
        .iter()
        .filter(|m| m.data["delivered"] == true)
        .count();
    assert_eq!(delivered as u64, count(&comms["delivered"]));
    for (reason, n) in dropped {
        if reason == "busy" {
            continue;
        }
        let lost = packets.iter().filter(|m| m.data["lost"] == *reason).count();
        assert_eq!(lost as u64, count(n), "{reason}");
    }
    assert_eq!(rec.count("/auvswarm/state"), 5 * 500);
    let last_sample = rec.on("/auvswarm/state").last().unwrap().log_time;
    assert_eq!(last_sample, 4_990_000_000);
    for m in &packets {
        let d = &m.data;
        let (sent, at) = (d["sent_at"].as_f64().unwrap(), d["at"].as_f64().unwrap());
        assert_eq!(
            m.log_time,
            (at * 1e9).round() as u64,
            "logged at the reception's end"
        );
        assert!(
            m.log_time <= last_sample,
            "resolved by the last sample: {d}"
        );
        assert!((d["delay_s"].as_f64().unwrap() - (at - sent)).abs() < 1e-12);
        assert_eq!(d["delivered"] == true, d.get("lost").is_none(), "{d}");
        assert_ne!(d["from"], d["to"]);
    }
    assert!(
        packets.iter().any(|m| m.data["from"] == 0),
        "the leader broadcasts"
    );
}

#[tokio::test]
async fn unknown_sessions_are_404_with_the_envelope() {
    let app = spawn_app().await;
    let r = app
        .get("/v1/sessions/7d1f0c35-3a4b-4f2e-9a71-0c1d2e3f4a5b/recording.mcap")
        .await;
    assert_error(r, 404, "session_not_found").await;
    let r = app.get("/v1/sessions/not-a-uuid/recording.mcap").await;
    assert_error(r, 404, "session_not_found").await;
}

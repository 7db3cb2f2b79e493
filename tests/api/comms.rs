//! The scenario's `comms` section over HTTP: an acoustic channel out of range is refused
//! with the field and the range (or the presets) named, and an acoustic run answers with
//! the channel's summary, snapshot links and link reports in the spec's shapes, where an
//! ideal run carries none of them.

use serde_json::{Value, json};

use crate::contract::assert_matches_schema;
use crate::helpers::{TestApp, assert_error, spawn_app};
use crate::input::assert_words;
use crate::sessions::{create, get_json, id_of, paper_scenario, wait_for};

/// The paper scenario, `duration_s` long without its events, over `comms`.
async fn over(app: &TestApp, duration_s: f64, comms: Value) -> Value {
    let mut scenario = paper_scenario(app, duration_s, false).await;
    scenario["comms"] = comms;
    scenario
}

#[tokio::test]
async fn an_acoustic_channel_out_of_range_is_refused_naming_the_field_and_the_range() {
    let app = spawn_app().await;
    let preset = "evologics-s2c-18-34";
    let cases = [
        (
            json!({"model": "acoustic", "preset": preset, "bit_rate_bps": -3}),
            "scenario.comms.bit_rate_bps",
            "between 1 and 1000000 bit/s, got -3",
        ),
        (
            json!({"model": "acoustic", "preset": preset,
                   "burst": {"p_good_to_bad": 0.1, "p_bad_to_good": 0.2, "loss_bad": 1.5}}),
            "scenario.comms.burst.loss_bad",
            "between 0 and 1, got 1.5",
        ),
        (
            json!({"model": "acoustic", "preset": preset, "sound_speed_m_s": 340}),
            "scenario.comms.sound_speed_m_s",
            "between 1400 and 1600 m/s, got 340",
        ),
        (
            json!({"model": "acoustic", "preset": "benthos"}),
            "scenario.comms.preset",
            "evologics-s2c-18-34, whoi-micromodem-psk",
        ),
        (
            json!({"model": "acoustic", "preset": preset, "colour": "blue"}),
            "scenario.comms.colour",
            "unknown field",
        ),
        (
            json!({"model": "acoustic", "preset": preset,
                   "messages": {"trigger": "periodic", "period_s": 2}, "stale_s": 1.5}),
            "scenario.comms.stale_s",
            "above the longest time between two messages (2 s",
        ),
        (
            json!({"model": "acoustic", "preset": preset,
                   "messages": {"trigger": "periodic", "period_s": 0.001}}),
            "scenario.comms.messages.period_s",
            "at least the control sample ts_s",
        ),
        (
            json!({"model": "acoustic", "preset": preset, "messages": {"trigger": "gossip"}}),
            "scenario.comms.messages.trigger",
            r#""periodic", "event""#,
        ),
        (
            json!({"model": "radio"}),
            "scenario.comms.model",
            r#""ideal", "acoustic""#,
        ),
    ];
    for (comms, field, expected) in cases {
        let scenario = over(&app, 1.0, comms.clone()).await;
        let r = app
            .post_json(
                "/v1/sessions",
                &json!({"scenario": scenario, "mode": {"kind": "fast"}, "autostart": false}),
            )
            .await;
        let message = assert_error(r, 422, "invalid_input").await;
        assert_words(&message);
        assert!(
            message.contains(&format!("{field}: ")),
            "{comms}: `{field}` not named in {message}"
        );
        assert!(
            message.contains(expected),
            "{comms}: `{expected}` not in {message}"
        );
    }
    // The documented acoustic scenario is accepted: the refusals are the values, not the
    // section.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/api/scenarios/paper-acoustic.json"
    ))
    .unwrap();
    let mut fine: Value = serde_json::from_str(&text).unwrap();
    fine["duration_s"] = json!(1.0);
    fine["events"] = json!([]);
    create(
        &app,
        &json!({"scenario": fine, "mode": {"kind": "fast"}, "autostart": false}),
    )
    .await;
}

#[tokio::test]
async fn an_acoustic_run_reports_its_channel_in_the_specs_shapes_and_an_ideal_run_none() {
    let app = spawn_app().await;
    // Bursty loss long enough to outlast `stale_s` now and then: links time out and come
    // back, so the link reports are exercised as well as the counts. A period of 1 s gives
    // each of the six nodes a TDMA slot of 1/6 s, longer than a packet's 0.09 s on the water
    // (at half a second the slots overlap and every packet collides).
    let comms = json!({
        "model": "acoustic",
        "preset": "evologics-s2c-18-34",
        "burst": {"p_good_to_bad": 0.3, "p_bad_to_good": 0.2, "loss_good": 0, "loss_bad": 1},
        "messages": {"trigger": "periodic", "period_s": 1.0, "tdma": true},
        "stale_s": 2.5
    });
    let scenario = over(&app, 20.0, comms.clone()).await;
    let session = create(
        &app,
        &json!({"scenario": scenario, "seed": 7, "mode": {"kind": "fast"}}),
    )
    .await;
    let id = id_of(&session);
    let done = wait_for(&app, &id, &["finished", "failed"]).await;
    assert_eq!(done["state"], "finished", "{done}");

    let body = get_json(&app, &format!("/v1/sessions/{id}/summary")).await;
    assert_matches_schema("SummaryResponse", &body);
    let c = &body["summary"]["comms"];
    assert_eq!(c["model"], "acoustic");
    assert_eq!(c["packet_bytes"], 54);
    let delivered = c["delivered"].as_u64().unwrap();
    let sent = c["sent"].as_u64().unwrap();
    assert!(delivered > 0 && delivered < sent, "{c}");
    assert!(c["dropped"]["burst"].as_u64().unwrap() > 0, "{c}");
    // Six nodes, every one sending each second over 20 s, to five addressees each.
    assert_eq!(c["nodes"].as_array().unwrap().len(), 6, "{c}");
    assert_eq!(c["links"].as_array().unwrap().len(), 30, "{c}");
    assert!(sent >= 6 * 5 * 19, "{c}");

    let reconfigurations = body["summary"]["reconfigurations"].as_array().unwrap();
    let timeouts: Vec<&Value> = reconfigurations
        .iter()
        .filter(|r| r["cause"] == "link_timeout")
        .collect();
    assert_eq!(
        timeouts.len() as u64,
        c["link_timeouts"].as_u64().unwrap(),
        "{c}"
    );
    assert!(!timeouts.is_empty(), "no link timed out: {c}");
    for r in &timeouts {
        let links = r["links"]
            .as_array()
            .expect("a link timeout names its links");
        assert!(!links.is_empty(), "{r}");
        assert!(
            links.iter().all(|l| l["age_s"].as_f64().unwrap() >= 2.5),
            "{r}"
        );
    }

    let state = get_json(&app, &format!("/v1/sessions/{id}/state")).await;
    assert_matches_schema("StateResponse", &state);
    let links = state["state"]["comms"]["links"].as_array().unwrap();
    assert_eq!(links.len(), 15, "every pair of six nodes: {state}");

    let log = get_json(&app, &format!("/v1/sessions/{id}/events")).await;
    assert_matches_schema("EventLogResponse", &log);
    let export = get_json(&app, &format!("/v1/sessions/{id}/export")).await;
    assert_matches_schema("ExportResponse", &export);
    assert_eq!(export["replay"]["scenario"]["comms"]["stale_s"], 2.5);

    // The ideal channel: no comms anywhere, and no link causes.
    let ideal = paper_scenario(&app, 1.0, false).await;
    assert!(ideal.get("comms").is_none(), "{ideal}");
    let session = create(&app, &json!({"scenario": ideal, "mode": {"kind": "fast"}})).await;
    let id = id_of(&session);
    wait_for(&app, &id, &["finished"]).await;
    let body = get_json(&app, &format!("/v1/sessions/{id}/summary")).await;
    assert_matches_schema("SummaryResponse", &body);
    assert!(body["summary"].get("comms").is_none(), "{body}");
    let state = get_json(&app, &format!("/v1/sessions/{id}/state")).await;
    assert!(state["state"].get("comms").is_none(), "{state}");
}

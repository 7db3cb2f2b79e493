//! The session routes over a real server: the paper run in fast mode and its
//! reconfigurations, fault injection, formation changes, export and replay, the control
//! state machine, telemetry, presets, limits and metrics. Scenarios are shortened wherever
//! the assertion allows (CI has two cores).

use std::time::{Duration, Instant};

use auvswarm::config::Config;
use serde_json::{Value, json};

use crate::contract::assert_matches_schema;
use crate::helpers::{TestApp, WAIT, assert_error, spawn_app, spawn_with};

/// The paper preset with a shorter run and, optionally, no scheduled events.
pub(crate) async fn paper_scenario(app: &TestApp, duration_s: f64, keep_events: bool) -> Value {
    let r = app.get("/v1/presets/paper").await;
    assert_eq!(r.status(), 200);
    let mut body: Value = r.json().await.unwrap();
    let s = &mut body["scenario"];
    s["duration_s"] = json!(duration_s);
    if !keep_events {
        s["events"] = json!([]);
    }
    body["scenario"].clone()
}

/// POSTs `body` to `/v1/sessions`, asserts 201 and `Location`, returns the session.
pub(crate) async fn create(app: &TestApp, body: &Value) -> Value {
    let r = app.post_json("/v1/sessions", body).await;
    let status = r.status().as_u16();
    let location = r
        .headers()
        .get("location")
        .and_then(|v| v.to_str().ok())
        .map(str::to_owned);
    let body: Value = r.json().await.unwrap();
    assert_eq!(status, 201, "{body}");
    let session = body["session"].clone();
    let id = session["id"].as_str().expect("id");
    assert_eq!(location.as_deref(), Some(&*format!("/v1/sessions/{id}")));
    session
}

pub(crate) fn id_of(session: &Value) -> String {
    session["id"].as_str().unwrap().to_owned()
}

/// Polls the session until its state is one of `states`; panics past the bound.
pub(crate) async fn wait_for(app: &TestApp, id: &str, states: &[&str]) -> Value {
    let deadline = Instant::now() + 3 * WAIT;
    loop {
        let body: Value = app
            .get(&format!("/v1/sessions/{id}"))
            .await
            .json()
            .await
            .unwrap();
        let state = body["session"]["state"].as_str().unwrap_or("").to_owned();
        if states.contains(&state.as_str()) {
            return body["session"].clone();
        }
        assert!(
            Instant::now() < deadline,
            "session {id} still {state}, wanted {states:?}: {body}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

pub(crate) async fn get_json(app: &TestApp, path: &str) -> Value {
    let r = app.get(path).await;
    let status = r.status().as_u16();
    let body: Value = r.json().await.unwrap();
    assert_eq!(status, 200, "{path}: {body}");
    body
}

pub(crate) async fn post_ok(app: &TestApp, path: &str, body: &Value) -> Value {
    let r = app.post_json(path, body).await;
    let status = r.status().as_u16();
    let body: Value = r.json().await.unwrap();
    assert!((200..300).contains(&status), "{path}: {status} {body}");
    body
}

pub(crate) async fn control(app: &TestApp, id: &str, action: Value) -> reqwest::Response {
    app.post_json(&format!("/v1/sessions/{id}/control"), &action)
        .await
}

async fn telemetry_csv(app: &TestApp, id: &str) -> String {
    let r = app
        .get(&format!("/v1/sessions/{id}/telemetry?format=csv"))
        .await;
    assert_eq!(r.status(), 200);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/csv")
    );
    r.text().await.unwrap()
}

fn close(a: &Value, b: f64) -> bool {
    a.as_f64().is_some_and(|a| (a - b).abs() < 1e-9)
}

#[tokio::test]
async fn the_paper_in_fast_mode_finishes_with_the_papers_reconfigurations() {
    let app = spawn_app().await;
    let session = create(&app, &json!({"preset": "paper", "mode": {"kind": "fast"}})).await;
    assert_eq!(session["scenario"], "paper");
    assert_eq!(session["mode"], json!({"kind": "fast"}));
    let id = id_of(&session);
    let done = wait_for(&app, &id, &["finished", "failed"]).await;
    assert_eq!(done["state"], "finished", "{done}");
    assert_eq!(done["step"], 10_000);
    assert!(close(&done["progress"], 1.0), "{done}");

    assert_matches_schema("SessionInfo", &done);
    let body = get_json(&app, &format!("/v1/sessions/{id}/summary")).await;
    assert_matches_schema("SummaryResponse", &body);
    let summary = body["summary"].clone();
    assert_eq!(summary["samples"], 10_000);
    let rs = summary["reconfigurations"].as_array().unwrap();
    let loss = rs.iter().find(|r| r["cause"] == "comm_loss").unwrap();
    assert!(close(&loss["t"], 20.0), "{loss}");
    assert_eq!(loss["vehicle"], 1);
    assert_eq!(loss["parent"], json!({"2": 0, "3": 2, "5": 3, "4": 5}));
    assert!(close(&loss["tree_cost"], 19.0), "{loss}");
    let change = rs
        .iter()
        .find(|r| r["cause"] == "formation_change")
        .unwrap();
    assert!(close(&change["t"], 70.0), "{change}");
    assert_eq!(
        change["assignment"],
        json!({"2": 0, "3": 1, "4": 2, "5": 3})
    );
    assert!(close(&change["assignment_cost"], 13.0), "{change}");
    assert_eq!(change["parent"], json!({"3": 0, "2": 3, "4": 3, "5": 3}));
    assert!(close(&change["tree_cost"], 14.0), "{change}");

    // The log lists them too, with the events that caused them.
    let log = get_json(&app, &format!("/v1/sessions/{id}/events")).await;
    assert_matches_schema("EventLogResponse", &log);
    let events = log["events"].as_array().unwrap();
    assert!(events.iter().any(|e| e["event"]["kind"] == "comm_loss"));
    assert!(
        events
            .iter()
            .any(|e| e["reconfiguration"]["cause"] == "formation_change")
    );
    assert_eq!(log["pending"], json!([]));
    // A finished run cannot be started again.
    assert_error(
        control(&app, &id, json!({"action": "start"})).await,
        409,
        "conflict",
    )
    .await;
}

#[tokio::test]
async fn an_actuator_fault_injected_over_rest_shows_in_the_state() {
    let app = spawn_app().await;
    let scenario = paper_scenario(&app, 2.0, false).await;
    let id = id_of(&create(&app, &json!({"scenario": scenario, "autostart": false})).await);
    let state = get_json(&app, &format!("/v1/sessions/{id}/state")).await["state"].clone();
    let vehicle3 = |s: &Value| {
        s["vehicles"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["vehicle"] == 3)
            .unwrap()
            .clone()
    };
    assert_eq!(vehicle3(&state)["faulted"], false);

    let r = app
        .post_json(
            &format!("/v1/sessions/{id}/events"),
            &json!({"kind": "actuator_fault", "vehicle": 3, "health": [0.5, 0.5, 0.5, 0.7, 0.7, 0.7], "bias": [4, 4, 4, 4, 4, 4]}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let outcome: Value = r.json().await.unwrap();
    assert_matches_schema("InjectResponse", &outcome);
    assert_eq!(outcome["applied"], true, "{outcome}");
    assert_eq!(outcome["entries"][0]["event"]["kind"], "actuator_fault");
    assert_eq!(outcome["entries"][0]["injected"], true);

    let body = get_json(&app, &format!("/v1/sessions/{id}/state")).await;
    assert_matches_schema("StateResponse", &body);
    let state = body["state"].clone();
    assert_eq!(vehicle3(&state)["faulted"], true, "{state}");
    assert_eq!(vehicle3(&state)["comm"], true);
    assert_eq!(state["vehicles"].as_array().unwrap().len(), 5);

    // A later one waits for its time: 202, listed as pending.
    let r = app
        .post_json(
            &format!("/v1/sessions/{id}/events"),
            &json!({"kind": "clear_fault", "vehicle": 3, "at": 1.5}),
        )
        .await;
    assert_eq!(r.status(), 202);
    let outcome: Value = r.json().await.unwrap();
    assert_eq!(outcome["applied"], false);
    assert_eq!(outcome["step"], 150);
    let log = get_json(&app, &format!("/v1/sessions/{id}/events")).await;
    assert_eq!(log["pending"][0]["kind"], "clear_fault");
    assert!(close(&log["pending"][0]["at"], 1.5));
}

#[tokio::test]
async fn a_formation_change_over_assignment_returns_the_assignment_and_its_cost() {
    let app = spawn_app().await;
    let mut scenario = paper_scenario(&app, 30.0, true).await;
    // Keep the comm loss at 20 s, drop the scheduled 70 s formation change.
    scenario["events"] = json!([scenario["events"][0]]);
    let id = id_of(
        &create(
            &app,
            &json!({"scenario": scenario, "mode": {"kind": "fast"}, "autostart": false}),
        )
        .await,
    );
    let r = control(&app, &id, json!({"action": "run_until", "t": 21})).await;
    assert_eq!(r.status(), 200);
    let paused = wait_for(&app, &id, &["paused"]).await;
    assert!(paused["t"].as_f64().unwrap() >= 21.0 - 1e-9, "{paused}");

    let slots = json!([[-3, 4, 0], [0, 4, 0], [3, 4, 0], [0, 8, 0]]);
    // Planning only changes nothing.
    let plan = post_ok(
        &app,
        &format!("/v1/sessions/{id}/assignment"),
        &json!({"slots": slots}),
    )
    .await;
    assert_eq!(plan["applied"], Value::Null);
    assert!(close(&plan["assignment"]["cost"], 13.0), "{plan}");

    let out = post_ok(
        &app,
        &format!("/v1/sessions/{id}/assignment"),
        &json!({"slots": slots, "apply": true}),
    )
    .await;
    assert_eq!(
        out["assignment"]["slot_of"],
        json!({"2": 0, "3": 1, "4": 2, "5": 3})
    );
    assert!(close(&out["assignment"]["cost"], 13.0), "{out}");
    assert_matches_schema("AssignmentResponse", &out);
    assert_matches_schema("AssignmentResponse", &plan);
    assert_eq!(out["applied"]["cause"], "formation_change");
    assert!(close(&out["applied"]["tree_cost"], 14.0), "{out}");
    let topology = get_json(&app, &format!("/v1/sessions/{id}/topology")).await;
    assert_matches_schema("TopologyResponse", &topology);
    assert_eq!(
        topology["topology"]["parent"],
        json!({"3": 0, "2": 3, "4": 3, "5": 3})
    );
    assert!(close(&topology["topology"]["cost"], 14.0));

    // Prim again on the same geometry gives the same tree, logged as a recompute.
    let again = post_ok(
        &app,
        &format!("/v1/sessions/{id}/topology/recompute"),
        &json!({}),
    )
    .await;
    assert_matches_schema("ReconfigurationResponse", &again);
    assert_eq!(again["reconfiguration"]["cause"], "recompute");
    assert!(close(&again["reconfiguration"]["tree_cost"], 14.0));
}

#[tokio::test]
async fn an_export_replayed_repeats_the_run_bit_for_bit() {
    let app = spawn_app().await;
    let scenario = paper_scenario(&app, 4.0, false).await;
    let id = id_of(
        &create(
            &app,
            &json!({"scenario": scenario, "seed": 42, "mode": {"kind": "fast"}, "autostart": false}),
        )
        .await,
    );
    // Events injected at different samples, now and later, plus an on-demand recompute.
    post_ok(
        &app,
        &format!("/v1/sessions/{id}/events"),
        &json!({"kind": "actuator_fault", "vehicle": 3, "health": [0.6, 0.6, 0.6, 0.8, 0.8, 0.8]}),
    )
    .await;
    post_ok(
        &app,
        &format!("/v1/sessions/{id}/events"),
        &json!({"kind": "comm_loss", "vehicle": 2, "at": 2.5}),
    )
    .await;
    assert_eq!(
        control(&app, &id, json!({"action": "step", "steps": 120}))
            .await
            .status(),
        200
    );
    wait_for(&app, &id, &["paused"]).await;
    post_ok(
        &app,
        &format!("/v1/sessions/{id}/events"),
        &json!({"kind": "formation_change", "slots": [[-3, 4, 0], [0, 4, 0], [3, 4, 0], [0, 8, 0], [0, 12, 0]]}),
    )
    .await;
    post_ok(
        &app,
        &format!("/v1/sessions/{id}/topology/recompute"),
        &json!({}),
    )
    .await;
    assert_eq!(
        control(&app, &id, json!({"action": "resume"}))
            .await
            .status(),
        200
    );
    let done = wait_for(&app, &id, &["finished", "failed"]).await;
    assert_eq!(done["state"], "finished", "{done}");

    let export = get_json(&app, &format!("/v1/sessions/{id}/export")).await;
    assert_matches_schema("ExportResponse", &export);
    assert_eq!(export["replay"]["scenario"]["seed"], 42);
    assert!(export["replay"]["events"].as_array().unwrap().len() >= 3);
    // The export is a create body as it stands (plus the mode).
    let mut body = export.clone();
    body["mode"] = json!({"kind": "fast"});
    let replay_id = id_of(&create(&app, &body).await);
    let replayed = wait_for(&app, &replay_id, &["finished", "failed"]).await;
    assert_eq!(replayed["state"], "finished", "{replayed}");

    let original = telemetry_csv(&app, &id).await;
    let again = telemetry_csv(&app, &replay_id).await;
    assert!(original.lines().count() > 1000, "telemetry too short");
    assert!(original == again, "the replay's telemetry differs");
    let log = |id: String| {
        let app = &app;
        async move { get_json(app, &format!("/v1/sessions/{id}/events")).await["events"].clone() }
    };
    let (a, b) = (log(id).await, log(replay_id).await);
    // Same reconfigurations at the same samples (the `injected` flags differ by design).
    let reconfigs = |v: &Value| -> Vec<Value> {
        v.as_array()
            .unwrap()
            .iter()
            .filter_map(|e| e.get("reconfiguration").cloned())
            .collect()
    };
    assert_eq!(reconfigs(&a), reconfigs(&b));
}

#[tokio::test]
async fn the_control_state_machine_refuses_illegal_moves_with_409() {
    let app = spawn_app().await;
    let scenario = paper_scenario(&app, 60.0, false).await;
    let session = create(&app, &json!({"scenario": scenario, "autostart": false})).await;
    assert_eq!(session["state"], "created");
    let id = id_of(&session);
    for action in ["pause", "resume"] {
        assert_error(
            control(&app, &id, json!({"action": action})).await,
            409,
            "conflict",
        )
        .await;
    }
    let r = control(&app, &id, json!({"action": "start"})).await;
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["session"]["state"], "running", "{body}");
    for action in ["start", "resume"] {
        assert_error(
            control(&app, &id, json!({"action": action})).await,
            409,
            "conflict",
        )
        .await;
    }
    let r = control(&app, &id, json!({"action": "speed", "speed": 3})).await;
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.unwrap();
    assert_eq!(
        body["session"]["mode"],
        json!({"kind": "realtime", "speed": 3.0})
    );
    let r = control(&app, &id, json!({"action": "pause"})).await;
    assert_eq!(r.status(), 200);
    wait_for(&app, &id, &["paused"]).await;
    assert_error(
        control(&app, &id, json!({"action": "pause"})).await,
        409,
        "conflict",
    )
    .await;
    assert_eq!(
        control(&app, &id, json!({"action": "resume"}))
            .await
            .status(),
        200
    );
    // Bad values are 422, not 409.
    for bad in [
        json!({"action": "step", "steps": 0}),
        json!({"action": "step", "steps": 100_001}),
        json!({"action": "speed", "speed": -1}),
        json!({"action": "run_until", "t": -5}),
        json!({"action": "jump"}),
        json!({"action": "start", "now": true}),
    ] {
        assert_error(control(&app, &id, bad).await, 422, "invalid_input").await;
    }
    let r = app
        .client
        .delete(app.url(&format!("/v1/sessions/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    assert_error(
        app.get(&format!("/v1/sessions/{id}")).await,
        404,
        "session_not_found",
    )
    .await;
    let r = app
        .client
        .delete(app.url(&format!("/v1/sessions/{id}")))
        .send()
        .await
        .unwrap();
    assert_error(r, 404, "session_not_found").await;
}

#[tokio::test]
async fn telemetry_as_json_and_csv_with_every_window_and_vehicles() {
    let app = spawn_app().await;
    let scenario = paper_scenario(&app, 1.0, false).await;
    let id = id_of(
        &create(
            &app,
            &json!({"scenario": scenario, "mode": {"kind": "fast"}}),
        )
        .await,
    );
    wait_for(&app, &id, &["finished"]).await;

    let body = get_json(&app, &format!("/v1/sessions/{id}/telemetry?every=20")).await;
    assert_matches_schema("TelemetryResponse", &body);
    let all = get_json(&app, &format!("/v1/sessions/{id}/telemetry")).await["telemetry"].clone();
    let all = all.as_array().unwrap();
    assert_eq!(all.len(), 100 * 5, "one row per sample and follower");
    assert_eq!(all[0]["vehicle"], 1);
    assert!(all[0]["eta"].as_array().unwrap().len() == 6);

    let tenth = get_json(&app, &format!("/v1/sessions/{id}/telemetry?every=10")).await;
    assert_eq!(tenth["telemetry"].as_array().unwrap().len(), 10 * 5);

    let window = get_json(
        &app,
        &format!("/v1/sessions/{id}/telemetry?from=0.5&to=0.59&vehicles=2,3"),
    )
    .await;
    let rows = window["telemetry"].as_array().unwrap();
    assert_eq!(rows.len(), 10 * 2, "{window}");
    for r in rows {
        let t = r["t"].as_f64().unwrap();
        assert!((0.5 - 1e-9..=0.59 + 1e-9).contains(&t), "{t}");
        assert!(r["vehicle"] == 2 || r["vehicle"] == 3);
    }

    let csv = telemetry_csv(&app, &id).await;
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        auvswarm::cli::run::telemetry_header()
    );
    assert_eq!(lines.count(), all.len());
    let r = app
        .get(&format!("/v1/sessions/{id}/telemetry?format=csv&every=10"))
        .await;
    assert_eq!(r.text().await.unwrap().lines().count(), 1 + 10 * 5);
}

#[tokio::test]
async fn every_bad_input_class_is_a_4xx_with_the_envelope() {
    let app = spawn_app().await;
    // Ids: not a UUID, or a UUID nobody has.
    let nobody = "00000000-0000-4000-8000-000000000000";
    let m = assert_error(
        app.get("/v1/sessions/not-a-uuid").await,
        404,
        "session_not_found",
    )
    .await;
    assert!(m.contains("not-a-uuid"), "{m}");
    for path in [
        "",
        "/state",
        "/telemetry",
        "/summary",
        "/events",
        "/export",
        "/topology",
    ] {
        assert_error(
            app.get(&format!("/v1/sessions/{nobody}{path}")).await,
            404,
            "session_not_found",
        )
        .await;
    }
    for (path, body) in [
        ("/control", json!({"action": "start"})),
        ("/events", json!({"kind": "clear_fault", "vehicle": 1})),
        ("/assignment", json!({"slots": [[0, 4, 0]]})),
        ("/topology/recompute", json!({})),
    ] {
        assert_error(
            app.post_json(&format!("/v1/sessions/{nobody}{path}"), &body)
                .await,
            404,
            "session_not_found",
        )
        .await;
    }

    // Bodies: malformed, unsupported media type, wrong shape, unknown fields, sources.
    assert_error(
        app.post_raw("/v1/sessions", r#"{"preset": "paper""#).await,
        400,
        "malformed_json",
    )
    .await;
    let r = app
        .client
        .post(app.url("/v1/sessions"))
        .header("content-type", "text/plain")
        .body(r#"{"preset": "paper"}"#)
        .send()
        .await
        .unwrap();
    assert_error(r, 415, "unsupported_media_type").await;
    for (body, needle) in [
        (json!({}), "exactly one"),
        (json!({"preset": "paper", "replay": {"scenario": {}}}), ""),
        (json!({"preset": "paper", "scenario": null}), ""),
        (json!({"preset": "nope"}), "unknown preset"),
        (json!({"preset": "paper", "colour": "red"}), "unknown field"),
        (json!({"preset": "paper", "mode": {"kind": "warp"}}), "mode"),
        (
            json!({"preset": "paper", "mode": {"kind": "realtime", "speed": 0}}),
            "mode.speed",
        ),
        (json!({"preset": "paper", "seed": -1}), "seed"),
        (json!({"scenario": {"duration_s": 5}}), "followers"),
    ] {
        let m = assert_error(
            app.post_json("/v1/sessions", &body).await,
            422,
            "invalid_input",
        )
        .await;
        assert!(m.contains(needle), "{body}: {m}");
    }
    // Scenario errors name the field under its source.
    let mut bad = paper_scenario(&app, 5.0, false).await;
    bad["followers"][2]["id"] = json!(1);
    let m = assert_error(
        app.post_json("/v1/sessions", &json!({"scenario": bad}))
            .await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.starts_with("scenario.followers[2].id"), "{m}");

    // A session to aim at.
    let scenario = paper_scenario(&app, 3.0, false).await;
    let id = id_of(&create(&app, &json!({"scenario": scenario, "autostart": false})).await);
    let events = format!("/v1/sessions/{id}/events");
    for body in [
        json!({"kind": "comm_loss", "vehicle": 9}),
        json!({"kind": "comm_loss", "vehicle": 0}),
        json!({"kind": "comm_loss"}),
        json!({"kind": "teleport", "vehicle": 1}),
        json!({"kind": "comm_loss", "vehicle": 1, "at": -1}),
        json!({"kind": "comm_loss", "vehicle": 1, "at": "soon"}),
        json!({"kind": "actuator_fault", "vehicle": 1, "health": [0, 1, 1, 1, 1, 1]}),
        json!({"kind": "formation_change", "slots": []}),
    ] {
        assert_error(app.post_json(&events, &body).await, 422, "invalid_input").await;
    }
    let assignment = format!("/v1/sessions/{id}/assignment");
    for body in [
        json!({"slots": []}),
        json!({"slots": [[0, 1]]}),
        json!({"slots": [[0, 1, 2]], "apply": "yes"}),
        json!({"slots": [[0, 1, 2]], "extra": 1}),
    ] {
        assert_error(
            app.post_json(&assignment, &body).await,
            422,
            "invalid_input",
        )
        .await;
    }
    // Query strings are 400.
    for q in [
        "every=0",
        "every=-2",
        "format=xml",
        "from=abc",
        "from=NaN",
        "to=-1",
        "from=5&to=1",
        "vehicles=a,b",
        "vehicles=+1",
        "colour=red",
    ] {
        assert_error(
            app.get(&format!("/v1/sessions/{id}/telemetry?{q}")).await,
            400,
            "bad_request",
        )
        .await;
    }
    // An event in the past, once the run has moved on.
    assert_eq!(
        control(&app, &id, json!({"action": "step", "steps": 50}))
            .await
            .status(),
        200
    );
    wait_for(&app, &id, &["paused"]).await;
    let m = assert_error(
        app.post_json(
            &events,
            &json!({"kind": "comm_loss", "vehicle": 1, "at": 0.1}),
        )
        .await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("past"), "{m}");
    // Presets by name.
    assert_error(app.get("/v1/presets/nope").await, 404, "not_found").await;
}

#[tokio::test]
async fn limits_are_enforced_sessions_429_followers_and_duration_422_body_413() {
    let app = spawn_with(Config {
        max_sessions: 2,
        max_followers: 4,
        max_duration_s: 50.0,
        max_body_bytes: 64 * 1024,
        ..Config::default()
    })
    .await;
    let mut small = paper_scenario(&app, 5.0, false).await;
    small["followers"] = json!([small["followers"][0], small["followers"][1]]);
    small["tree"] = json!({"kind": "prim"});

    let mut many = small.clone();
    many["followers"] = paper_scenario(&app, 5.0, false).await["followers"].clone();
    let m = assert_error(
        app.post_json("/v1/sessions", &json!({"scenario": many}))
            .await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.starts_with("scenario.followers"), "{m}");
    let m = assert_error(
        app.post_json("/v1/sessions", &json!({"preset": "paper"}))
            .await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.starts_with("preset.followers"), "{m}");
    let mut long = small.clone();
    long["duration_s"] = json!(51);
    let m = assert_error(
        app.post_json("/v1/sessions", &json!({"scenario": long}))
            .await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.starts_with("scenario.duration_s"), "{m}");

    let body = json!({"scenario": small, "autostart": false});
    let first = id_of(&create(&app, &body).await);
    create(&app, &body).await;
    assert_error(
        app.post_json("/v1/sessions", &body).await,
        429,
        "too_many_requests",
    )
    .await;
    // Deleting one frees its place.
    let r = app
        .client
        .delete(app.url(&format!("/v1/sessions/{first}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    create(&app, &body).await;

    let huge = format!(
        r#"{{"preset": "paper", "pad": "{}"}}"#,
        "x".repeat(70 * 1024)
    );
    assert_error(
        app.post_raw("/v1/sessions", huge).await,
        413,
        "payload_too_large",
    )
    .await;
}

#[tokio::test]
async fn presets_list_and_fetch_and_a_fetched_preset_creates_a_session() {
    let app = spawn_app().await;
    let list = get_json(&app, "/v1/presets").await;
    assert_matches_schema("PresetListResponse", &list);
    let names: Vec<&str> = list["presets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            assert!(!p["description"].as_str().unwrap().is_empty());
            p["name"].as_str().unwrap()
        })
        .collect();
    assert_eq!(names, auvswarm::core::scenario::PRESETS);
    let mut body = get_json(&app, "/v1/presets/paper-literal").await;
    assert_matches_schema("PresetResponse", &body);
    assert_matches_schema("CreateSessionRequest", &body);
    assert_eq!(body["scenario"]["name"], "paper-literal");
    body["autostart"] = json!(false);
    let session = create(&app, &body).await;
    assert_eq!(session["scenario"], "paper-literal");
    let list = get_json(&app, "/v1/sessions").await;
    assert_matches_schema("SessionListResponse", &list);
    assert_eq!(list["sessions"][0]["id"], session["id"]);
}

#[tokio::test]
async fn the_session_example_files_are_accepted() {
    let app = spawn_app().await;
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/api/examples");
    let read = |name: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(format!("{dir}/{name}")).unwrap()).unwrap()
    };
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with("session-"))
        .collect();
    names.sort();
    let mut ids = Vec::new();
    for name in names.iter().filter(|n| n.starts_with("session-create-")) {
        let mut body = read(name);
        // Accepted as written; kept from running so the test stays light.
        body["autostart"] = json!(false);
        ids.push(id_of(&create(&app, &body).await));
    }
    assert!(ids.len() >= 3);
    // The paper session (first: "paper" sorts before "realtime" and "scenario").
    let id = &ids[0];
    for name in names.iter().filter(|n| n.starts_with("session-event-")) {
        post_ok(&app, &format!("/v1/sessions/{id}/events"), &read(name)).await;
    }
    post_ok(
        &app,
        &format!("/v1/sessions/{id}/assignment"),
        &read("session-assignment.json"),
    )
    .await;
    // The real-time one takes the control examples (`speed` is for real-time sessions).
    let realtime = &ids[1];
    for name in [
        "session-control-start.json",
        "session-control-speed.json",
        "session-control-pause.json",
        "session-control-resume.json",
        "session-control-pause.json",
        "session-control-step.json",
        "session-control-run-until.json",
    ] {
        post_ok(
            &app,
            &format!("/v1/sessions/{realtime}/control"),
            &read(name),
        )
        .await;
    }
}

#[tokio::test]
async fn metrics_export_sessions_by_state_and_rates() {
    let app = spawn_app().await;
    let scenario = paper_scenario(&app, 1.0, false).await;
    let id = id_of(
        &create(
            &app,
            &json!({"scenario": scenario, "mode": {"kind": "fast"}}),
        )
        .await,
    );
    create(
        &app,
        &json!({"scenario": paper_scenario(&app, 1.0, false).await, "autostart": false}),
    )
    .await;
    wait_for(&app, &id, &["finished"]).await;
    let text = app.get("/metrics").await.text().await.unwrap();
    assert!(
        text.contains("auvswarm_sessions{state=\"created\"} 1"),
        "{text}"
    );
    assert!(
        text.contains("auvswarm_sessions{state=\"finished\"} 1"),
        "{text}"
    );
    assert!(
        text.contains("auvswarm_sessions{state=\"failed\"} 0"),
        "{text}"
    );
    assert!(text.contains("auvswarm_session_steps_total 100"), "{text}");
    assert!(text.contains("# TYPE auvswarm_session_steps_per_second gauge"));
    assert!(text.contains("# TYPE auvswarm_session_realtime_factor gauge"));
    let r = app
        .client
        .delete(app.url(&format!("/v1/sessions/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    let text = app.get("/metrics").await.text().await.unwrap();
    assert!(
        text.contains("auvswarm_session_steps_total 100"),
        "deleted sessions keep their steps: {text}"
    );
}

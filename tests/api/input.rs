//! The API as a user meets it: one message per rule whichever way a request arrives
//! (REST, the stream socket, the session layer), errors in the spec's words with the field
//! path, what a curl user writes accepted, and nothing accepted that can never happen.

use auvswarm::config::Config;
use auvswarm::core::scenario::preset;
use auvswarm::session::{CreateSession, RunMode, SessionLimits, SessionManager};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::Message;

use crate::helpers::{TestApp, WAIT, assert_error, spawn_app, spawn_with};
use crate::sessions::{control, create, id_of, paper_scenario, wait_for};

/// A paused session of the paper preset, `duration_s` long, without scheduled events.
async fn paused_paper(app: &TestApp, duration_s: f64) -> String {
    let scenario = paper_scenario(app, duration_s, false).await;
    let s = create(
        app,
        &json!({"scenario": scenario, "mode": {"kind": "fast"}, "autostart": false}),
    )
    .await;
    id_of(&s)
}

/// Sends one frame on a fresh stream socket and returns the first error frame's message.
async fn ws_error_message(app: &TestApp, id: &str, frame: Value) -> String {
    let url = format!("ws://{}/v1/sessions/{id}/stream", app.addr);
    let (mut ws, _) = tokio::time::timeout(WAIT, tokio_tungstenite::connect_async(url))
        .await
        .unwrap()
        .unwrap();
    ws.send(Message::Text(frame.to_string().into()))
        .await
        .unwrap();
    loop {
        let m = tokio::time::timeout(WAIT, ws.next())
            .await
            .expect("a frame within the bound")
            .expect("open")
            .expect("readable");
        if let Message::Text(t) = m {
            let v: Value = serde_json::from_str(t.as_str()).unwrap();
            if v["type"] == "error" {
                return v["error"]["message"].as_str().unwrap().to_owned();
            }
        }
    }
}

/// Fails if `message` uses a Rust type name or serde's wording instead of the spec's.
pub(crate) fn assert_words(message: &str) {
    for rust in [
        "u64",
        "u32",
        "f64",
        "usize",
        "internally tagged",
        "enum ",
        "struct ",
        "Request",
        "ControlAction",
        "Failed to deserialize",
    ] {
        assert!(
            !message.contains(rust),
            "`{rust}` is not the API's word: {message}"
        );
    }
}

// §1: one validation point per rule.

#[tokio::test]
async fn a_speed_is_refused_with_one_message_over_rest_and_the_socket() {
    let app = spawn_app().await;
    let id = paused_paper(&app, 5.0).await;
    let r = app
        .post_json(
            "/v1/sessions",
            &json!({"preset": "paper", "mode": {"kind": "realtime", "speed": 0}}),
        )
        .await;
    let create_msg = assert_error(r, 422, "invalid_input").await;
    let rest = assert_error(
        control(&app, &id, json!({"action": "speed", "speed": 0})).await,
        422,
        "invalid_input",
    )
    .await;
    let ws = ws_error_message(
        &app,
        &id,
        json!({"type": "control", "action": "speed", "speed": 0}),
    )
    .await;
    assert_eq!(rest, ws);
    assert_eq!(create_msg, format!("mode.{rest}"));
}

#[tokio::test]
async fn an_event_time_is_refused_with_one_message_over_rest_and_the_socket() {
    let app = spawn_app().await;
    let id = paused_paper(&app, 5.0).await;
    let event = json!({"kind": "comm_loss", "vehicle": 2, "at": -1});
    let r = app
        .post_json(&format!("/v1/sessions/{id}/events"), &event)
        .await;
    let rest = assert_error(r, 422, "invalid_input").await;
    let mut frame = json!({"type": "inject", "event": {"kind": "comm_loss", "vehicle": 2}});
    frame["at"] = json!(-1);
    let ws = ws_error_message(&app, &id, frame).await;
    assert_eq!(rest, ws);
    assert!(rest.starts_with("at: "), "{rest}");
}

#[tokio::test]
async fn server_limits_say_the_same_through_the_api_and_the_session_layer() {
    let limits = SessionLimits {
        max_duration_s: 20.0,
        ..SessionLimits::default()
    };
    let config = Config {
        max_duration_s: 20.0,
        ..Config::default()
    };
    let manager = SessionManager::new(limits, Default::default(), Default::default(), None);
    let direct = |duration_s: f64| {
        let mut scenario = preset("paper").unwrap();
        scenario.duration_s = duration_s;
        manager
            .create(CreateSession {
                scenario,
                injected: Vec::new(),
                seed: None,
                mode: RunMode::Fast,
                autostart: false,
                commands: None,
            })
            .err()
            .expect("refused")
            .to_string()
    };
    let app = spawn_with(config).await;
    let scenario = paper_scenario(&app, 30.0, false).await;
    let r = app
        .post_json("/v1/sessions", &json!({"scenario": scenario.clone()}))
        .await;
    let over_rest = assert_error(r, 422, "invalid_input").await;
    let replay = json!({"replay": {"scenario": scenario.clone(), "events": []}});
    let over_replay = assert_error(
        app.post_json("/v1/sessions", &replay).await,
        422,
        "invalid_input",
    )
    .await;
    let d = direct(30.0);
    assert!(d.starts_with("scenario.duration_s: "), "{d}");
    assert_eq!(over_rest, d);
    assert_eq!(over_replay, format!("replay.{d}"));
}

// §2: errors say what is wrong, where, and how to fix it, in the API's words.

#[tokio::test]
async fn errors_use_the_specs_words_and_keep_the_field_path() {
    let app = spawn_app().await;
    let id = paused_paper(&app, 5.0).await;
    let cases = [
        (
            "/v1/sessions".to_owned(),
            json!({"preset": "paper", "mode": "warp"}),
            "mode",
        ),
        (
            "/v1/sessions".to_owned(),
            json!({"preset": "paper", "seed": -1}),
            "seed",
        ),
        (
            format!("/v1/sessions/{id}/control"),
            json!("pause"),
            "action",
        ),
        (
            format!("/v1/sessions/{id}/control"),
            json!({"action": "step", "steps": -1}),
            "steps",
        ),
        (
            format!("/v1/sessions/{id}/events"),
            json!({"kind": "actuator_fault", "vehicle": 1, "health": [1, 1, 1]}),
            "health",
        ),
        (
            format!("/v1/sessions/{id}/events"),
            json!({"kind": "teleport", "vehicle": 1}),
            "kind",
        ),
    ];
    for (path, body, field) in cases {
        let r = app.post_json(&path, &body).await;
        let message = assert_error(r, 422, "invalid_input").await;
        assert_words(&message);
        assert!(
            message.contains(field),
            "{body}: `{field}` not named in {message}"
        );
    }
    let r = app
        .post_json(
            "/v1/sessions",
            &json!({"preset": "paper", "mode": {"kind": "warp"}}),
        )
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(
        message.contains(r#""fast", "realtime""#),
        "the choices are listed: {message}"
    );
    let r = app
        .post_json(&format!("/v1/sessions/{id}/control"), &json!("pause"))
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(
        message.contains(r#"{"action": "#),
        "shows the form: {message}"
    );
    let r = app
        .post_json("/v1/sessions", &json!({"preset": "paper", "seed": -1}))
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(message.contains("non-negative integer"), "{message}");
}

#[tokio::test]
async fn query_errors_are_the_servers_own_and_said_once() {
    let app = spawn_app().await;
    let id = paused_paper(&app, 5.0).await;
    let r = app
        .get(&format!("/v1/sessions/{id}/telemetry?from=abc"))
        .await;
    let message = assert_error(r, 400, "bad_request").await;
    assert_words(&message);
    assert!(message.contains("from"), "{message}");
    let url = format!("ws://{}/v1/sessions/{id}/stream?rate_hz=abc", app.addr);
    let (status, body) = crate::helpers::ws_refused(url).await;
    assert_eq!(status, 400);
    let message = body["error"]["message"].as_str().unwrap();
    assert_words(message);
    assert!(message.contains("rate_hz"), "{message}");
    assert_eq!(message.matches("query").count(), 1, "{message}");
}

#[tokio::test]
async fn a_size_limit_states_the_limit_and_a_sample_limit_names_the_field() {
    let app = spawn_with(Config {
        max_body_bytes: 2048,
        ..Config::default()
    })
    .await;
    let body = json!({"preset": "paper", "pad": "x".repeat(4096)});
    let r = app.post_json("/v1/sessions", &body).await;
    let message = assert_error(r, 413, "payload_too_large").await;
    assert!(message.contains("2048"), "{message}");

    let app = spawn_app().await;
    let mut scenario = paper_scenario(&app, 100.0, false).await;
    scenario["ts_s"] = json!(1e-9);
    let r = app
        .post_json("/v1/sessions", &json!({"scenario": scenario}))
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(message.starts_with("scenario.ts_s: "), "{message}");
    assert!(
        message.contains("50000000"),
        "the limit is stated: {message}"
    );
}

#[tokio::test]
async fn what_a_curl_user_writes_is_accepted() {
    let app = spawn_app().await;
    let s = create(
        &app,
        &json!({"preset": "paper", "mode": "fast", "autostart": false}),
    )
    .await;
    assert_eq!(s["mode"], json!({"kind": "fast"}));
    let s = create(
        &app,
        &json!({"preset": "paper", "mode": "realtime", "speed": 2, "autostart": false}),
    )
    .await;
    assert_eq!(s["mode"], json!({"kind": "realtime", "speed": 2.0}));
    // A bare scenario: what `auvswarm scenario paper` prints and the files in api/scenarios.
    let bare = paper_scenario(&app, 5.0, true).await;
    let s = create(&app, &bare).await;
    assert_eq!(s["scenario"], bare["name"]);
    let file: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/api/scenarios/paper.json"
        ))
        .unwrap(),
    )
    .unwrap();
    create(&app, &file).await;
    // A bare scenario's own errors are reported where the user wrote them.
    let mut bad = bare.clone();
    bad["followers"][1]["slot"] = json!([1, 2]);
    let r = app.post_json("/v1/sessions", &bad).await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(message.contains("followers[1].slot"), "{message}");
}

#[tokio::test]
async fn json_arrays_do_not_stand_in_for_objects() {
    let app = spawn_app().await;
    let r = app
        .post_json("/v1/algorithms/hungarian", &json!([[[1, 2], [3, 4]]]))
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(message.contains("object"), "{message}");
    let r = app.post_json("/v1/sessions", &json!(["paper"])).await;
    assert_error(r, 422, "invalid_input").await;
}

// §3: nothing accepted that can never happen.

#[tokio::test]
async fn an_event_after_the_end_is_refused() {
    let app = spawn_app().await;
    let id = paused_paper(&app, 5.0).await;
    let r = app
        .post_json(
            &format!("/v1/sessions/{id}/events"),
            &json!({"kind": "comm_loss", "vehicle": 2, "at": 6.0}),
        )
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(message.starts_with("at: "), "{message}");
    assert!(message.contains('5'), "the end is named: {message}");
}

#[tokio::test]
async fn a_speed_that_never_reaches_a_sample_is_refused() {
    let app = spawn_app().await;
    let r = app
        .post_json(
            "/v1/sessions",
            &json!({"preset": "paper", "mode": {"kind": "realtime", "speed": 1e-300}}),
        )
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(message.starts_with("mode.speed: "), "{message}");
    let id = id_of(
        &create(
            &app,
            &json!({"preset": "paper", "mode": "realtime", "autostart": false}),
        )
        .await,
    );
    let r = control(&app, &id, json!({"action": "speed", "speed": 1e-300})).await;
    assert_error(r, 422, "invalid_input").await;
}

#[tokio::test]
async fn unknown_followers_are_refused_by_telemetry_as_by_the_stream() {
    let app = spawn_app().await;
    let id = paused_paper(&app, 5.0).await;
    let r = app
        .get(&format!("/v1/sessions/{id}/telemetry?vehicles=9"))
        .await;
    let rest = assert_error(r, 422, "invalid_input").await;
    let url = format!("ws://{}/v1/sessions/{id}/stream?vehicles=9", app.addr);
    let (status, body) = crate::helpers::ws_refused(url).await;
    assert_eq!(status, 422, "{body}");
    assert_eq!(body["error"]["message"], rest.as_str());
    assert!(rest.contains("1, 2, 3, 4, 5"), "the valid ids: {rest}");
}

#[tokio::test]
async fn a_current_the_sampling_cannot_follow_is_refused() {
    let app = spawn_app().await;
    let id = paused_paper(&app, 5.0).await;
    let event = json!({"kind": "current", "current": {"mu": 1e300}});
    let r = app
        .post_json(&format!("/v1/sessions/{id}/events"), &event)
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(message.contains("current.mu"), "{message}");
    let mut scenario = paper_scenario(&app, 5.0, false).await;
    scenario["current"]["mu"] = json!(1e300);
    let r = app
        .post_json("/v1/sessions", &json!({"scenario": scenario}))
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(message.starts_with("scenario.current.mu"), "{message}");
}

#[tokio::test]
async fn a_failed_run_names_the_event_that_drove_it() {
    let app = spawn_app().await;
    let id = paused_paper(&app, 5.0).await;
    let fault = json!({"kind": "actuator_fault", "vehicle": 3, "health": [1, 1, 1, 1, 1, 1],
        "bias": [1e300, 0, 0, 0, 0, 0], "at": 1.0});
    let r = app
        .post_json(&format!("/v1/sessions/{id}/events"), &fault)
        .await;
    assert_eq!(r.status(), 202);
    assert_eq!(
        control(&app, &id, json!({"action": "start"}))
            .await
            .status(),
        200
    );
    let s = wait_for(&app, &id, &["failed", "finished"]).await;
    assert_eq!(s["state"], "failed", "{s}");
    let reason = s["failure_reason"].as_str().unwrap();
    assert!(
        reason.contains("actuator_fault") && reason.contains("vehicle 3"),
        "{reason}"
    );
}

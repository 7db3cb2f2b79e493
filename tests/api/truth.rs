//! State that says the truth: the snapshot carries the session's state, and a summary of a
//! session that has run no sample says so instead of reporting zeros.

use serde_json::json;

use crate::helpers::{assert_error, spawn_app};
use crate::sessions::{control, create, get_json, id_of};

#[tokio::test]
async fn the_snapshot_carries_the_session_state() {
    let app = spawn_app().await;
    let id = id_of(&create(&app, &json!({"preset": "paper", "autostart": false})).await);
    let state = get_json(&app, &format!("/v1/sessions/{id}/state")).await;
    assert_eq!(state["state"]["session_state"], "created", "{state}");
    assert_eq!(
        control(&app, &id, json!({"action": "step", "steps": 3}))
            .await
            .status(),
        200
    );
    let state = get_json(&app, &format!("/v1/sessions/{id}/state")).await;
    assert_eq!(state["state"]["session_state"], "paused", "{state}");
    assert_eq!(state["state"]["step"], 3);
}

#[tokio::test]
async fn an_empty_summary_says_it_is_empty() {
    let app = spawn_app().await;
    let id = id_of(&create(&app, &json!({"preset": "paper", "autostart": false})).await);
    let r = app.get(&format!("/v1/sessions/{id}/summary")).await;
    let message = assert_error(r, 409, "conflict").await;
    assert!(message.contains("no sample"), "{message}");
    assert_eq!(
        control(&app, &id, json!({"action": "step"})).await.status(),
        200
    );
    let summary = get_json(&app, &format!("/v1/sessions/{id}/summary")).await;
    assert_eq!(summary["summary"]["samples"], 1);
}

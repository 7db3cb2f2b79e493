//! Replay is exact, the log included: an export replayed runs in the original's mode, keeps
//! the injected events apart from the scenario's (logged as injected), and an export of the
//! replay is the same document with the same event log and a byte-identical recording.

use serde_json::{Value, json};

use crate::helpers::{TestApp, spawn_app};
use crate::sessions::{control, create, get_json, id_of, paper_scenario, post_ok, wait_for};

async fn recording(app: &TestApp, id: &str) -> Vec<u8> {
    let r = app.get(&format!("/v1/sessions/{id}/recording.mcap")).await;
    assert_eq!(r.status(), 200);
    r.bytes().await.unwrap().to_vec()
}

#[tokio::test]
async fn export_replay_export_is_a_fixed_point() {
    let app = spawn_app().await;
    // Scheduled events of the scenario and injected ones, some at the same sample.
    let scenario = paper_scenario(&app, 12.0, true).await;
    let original = id_of(
        &create(
            &app,
            &json!({"scenario": scenario, "mode": "fast", "autostart": false}),
        )
        .await,
    );
    let events = format!("/v1/sessions/{original}/events");
    post_ok(
        &app,
        &events,
        &json!({"kind": "comm_loss", "vehicle": 4, "at": 10.0}),
    )
    .await;
    post_ok(
        &app,
        &events,
        &json!({"kind": "recompute_topology", "at": 3.0}),
    )
    .await;
    post_ok(&app, &events, &json!({"kind": "clear_fault", "vehicle": 1})).await;
    assert_eq!(
        control(&app, &original, json!({"action": "start"}))
            .await
            .status(),
        200
    );
    wait_for(&app, &original, &["finished"]).await;

    let export: Value = get_json(&app, &format!("/v1/sessions/{original}/export")).await;
    assert_eq!(
        export["replay"]["mode"],
        json!({"kind": "fast"}),
        "{export}"
    );
    // The export is posted back as is: it carries its mode, so the replay runs fast.
    let replayed = id_of(&create(&app, &export).await);
    let s = wait_for(&app, &replayed, &["finished"]).await;
    assert_eq!(s["mode"], json!({"kind": "fast"}));

    let again: Value = get_json(&app, &format!("/v1/sessions/{replayed}/export")).await;
    assert_eq!(again, export, "export → replay → export is a fixed point");
    let log = |id: String| {
        let app = &app;
        async move { get_json(app, &format!("/v1/sessions/{id}/events")).await }
    };
    let (a, b) = (log(original.clone()).await, log(replayed.clone()).await);
    assert_eq!(a, b, "same event log, injected flags included");
    let injected: Vec<&Value> = a["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["injected"] == true)
        .collect();
    assert_eq!(injected.len(), 3, "{a}");
    assert_eq!(
        get_json(&app, &format!("/v1/sessions/{original}/telemetry")).await,
        get_json(&app, &format!("/v1/sessions/{replayed}/telemetry")).await
    );
    assert!(
        recording(&app, &original).await == recording(&app, &replayed).await,
        "byte-identical recordings"
    );
}

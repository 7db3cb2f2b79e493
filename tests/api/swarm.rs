//! The swarm preset over HTTP (issue 12 §1): `POST /v1/sessions` with the swarm's
//! parameters beside `preset` creates a session that steps, `GET /v1/presets/swarm` builds
//! the scenario from its query, `/v1/presets` lists the parameters, and every bad
//! parameter is refused naming it (422 in a body, 400 in a query).

use serde_json::{Value, json};

use auvswarm::core::scenario::{PresetParams, build_preset};

use crate::contract::assert_matches_schema;
use crate::helpers::{assert_error, spawn_app};
use crate::sessions::{create, id_of};

async fn get_json(app: &crate::helpers::TestApp, path: &str) -> Value {
    let r = app.get(path).await;
    assert_eq!(r.status(), 200, "{path}");
    r.json().await.unwrap()
}

#[tokio::test]
async fn a_swarm_preset_creates_a_session_that_steps() {
    let app = spawn_app().await;
    let session = create(
        &app,
        &json!({"preset": "swarm", "followers": 20, "mode": "fast", "autostart": false}),
    )
    .await;
    assert_matches_schema("SessionInfo", &session);
    assert_eq!(session["scenario"], "swarm-grid-20");
    assert_eq!(session["state"], "created");
    let id = id_of(&session);
    let r = app
        .post_json(
            &format!("/v1/sessions/{id}/control"),
            &json!({"action": "step", "steps": 30}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let after: Value = r.json().await.unwrap();
    assert_eq!(after["session"]["step"], 30);
    assert_eq!(after["session"]["state"], "paused");
    let state = get_json(&app, &format!("/v1/sessions/{id}/state")).await;
    let vehicles = state["state"]["vehicles"].as_array().unwrap();
    assert_eq!(vehicles.len(), 20, "{}", state["state"]);
    for v in vehicles {
        for x in v["eta"].as_array().unwrap() {
            assert!(x.as_f64().unwrap().is_finite(), "{v}");
        }
    }
}

#[tokio::test]
async fn the_posted_swarm_is_the_one_the_preset_route_and_the_core_build() {
    let app = spawn_app().await;
    let session = create(
        &app,
        &json!({"preset": "swarm", "followers": 100, "layout": "ring", "spacing": 5, "seed": 3, "autostart": false}),
    )
    .await;
    assert_eq!(session["scenario"], "swarm-ring-100");
    assert_eq!(session["seed"], 3);
    let export = get_json(&app, &format!("/v1/sessions/{}/export", id_of(&session))).await;
    let fetched = get_json(
        &app,
        "/v1/presets/swarm?followers=100&layout=ring&spacing=5&seed=3",
    )
    .await;
    assert_matches_schema("PresetResponse", &fetched);
    assert_matches_schema("CreateSessionRequest", &fetched);
    let core = build_preset(
        "swarm",
        &PresetParams {
            followers: Some(100),
            layout: Some("ring".into()),
            spacing: Some(5.0),
            seed: Some(3),
        },
    )
    .unwrap();
    assert_eq!(fetched["scenario"], serde_json::to_value(&core).unwrap());
    assert_eq!(
        export["replay"]["scenario"]["followers"],
        fetched["scenario"]["followers"]
    );
    assert_eq!(export["replay"]["scenario"]["seed"], 3);
    // Parameters left out take their defaults; every preset takes a seed.
    let default = get_json(&app, "/v1/presets/swarm").await;
    assert_eq!(default["scenario"]["name"], "swarm-grid-10");
    let paper = get_json(&app, "/v1/presets/paper?seed=4").await;
    assert_eq!(paper["scenario"]["seed"], 4);
    assert_eq!(paper["scenario"]["name"], "paper");
}

#[tokio::test]
async fn the_preset_list_names_the_swarm_s_parameters() {
    let app = spawn_app().await;
    let list = get_json(&app, "/v1/presets").await;
    assert_matches_schema("PresetListResponse", &list);
    let presets = list["presets"].as_array().unwrap();
    let swarm = presets.iter().find(|p| p["name"] == "swarm").unwrap();
    assert_eq!(
        swarm["parameters"],
        json!(["followers", "layout", "spacing", "seed"])
    );
    let description = swarm["description"].as_str().unwrap();
    for word in [
        "followers",
        "layout",
        "spacing",
        "seed",
        "grid, line, wedge or ring",
    ] {
        assert!(description.contains(word), "{description}");
    }
    let paper = presets.iter().find(|p| p["name"] == "paper").unwrap();
    assert_eq!(paper["parameters"], json!(["seed"]));
}

#[tokio::test]
async fn bad_swarm_parameters_in_a_body_are_422_naming_the_parameter() {
    let app = spawn_app().await;
    for (body, message) in [
        (
            json!({"preset": "swarm", "followers": 0}),
            "followers: must be between 1 and 1000 (got 0)",
        ),
        (
            json!({"preset": "swarm", "followers": 1001}),
            "followers: must be between 1 and 1000 (got 1001)",
        ),
        // Within the core's range, beyond the server's (default 200).
        (
            json!({"preset": "swarm", "followers": 300}),
            "followers: 300 followers exceed this server's limit of 200",
        ),
        (
            json!({"preset": "swarm", "layout": "hex"}),
            r#"layout: must be one of grid, line, wedge, ring (got "hex")"#,
        ),
        (
            json!({"preset": "swarm", "spacing": 0}),
            "spacing: must be between 0.01 and 10000 m (got 0)",
        ),
        (
            json!({"preset": "paper", "followers": 3}),
            "followers: the paper preset does not take followers (it takes seed; followers is a parameter of swarm)",
        ),
        (
            json!({"preset": "swarm", "followers": -1}),
            "invalid request body at followers: invalid value: integer `-1`, expected a non-negative integer",
        ),
        (
            json!({"preset": "swarm", "followers": 2.5}),
            "invalid request body at followers: invalid type: floating point `2.5`, expected a non-negative integer",
        ),
        (
            json!({"preset": "swarm", "layout": null}),
            "invalid request body at layout: invalid type: null",
        ),
        (
            json!({"preset": "swarm", "followers": 3, "ring": true}),
            "unknown field `ring`",
        ),
        (
            json!({"scenario": {"duration_s": 1, "followers": []}, "followers": 3}),
            "invalid request body at followers: a preset's parameter, taken only beside `preset`",
        ),
        (
            json!({"layout": "ring"}),
            "invalid request body at layout: a preset's parameter",
        ),
    ] {
        let m = assert_error(
            app.post_json("/v1/sessions", &body).await,
            422,
            "invalid_input",
        )
        .await;
        assert!(m.contains(message), "{body}: {m}");
    }
    let sessions = get_json(&app, "/v1/sessions").await;
    assert_eq!(
        sessions["sessions"],
        json!([]),
        "a refused body made a session"
    );
}

#[tokio::test]
async fn bad_preset_queries_are_400_naming_the_parameter() {
    let app = spawn_app().await;
    for (path, message) in [
        (
            "/v1/presets/swarm?followers=0",
            "query parameter followers: must be between 1 and 1000 (got 0)",
        ),
        (
            "/v1/presets/swarm?layout=hex",
            r#"query parameter layout: must be one of grid, line, wedge, ring (got "hex")"#,
        ),
        (
            "/v1/presets/swarm?spacing=-2",
            "query parameter spacing: must be between 0.01 and 10000 m (got -2)",
        ),
        (
            "/v1/presets/swarm?followers=many",
            "parameter `followers`: invalid digit found in string (expected a non-negative integer)",
        ),
        (
            "/v1/presets/swarm?colour=red",
            "unknown field `colour`, expected one of `followers`, `layout`, `spacing`, `seed`",
        ),
        (
            "/v1/presets/paper?followers=3",
            "query parameter followers: the paper preset does not take followers",
        ),
        (
            "/v1/presets/paper-literal?layout=ring",
            "query parameter layout: the paper-literal preset does not take layout",
        ),
    ] {
        let m = assert_error(app.get(path).await, 400, "bad_request").await;
        assert!(m.contains(message), "{path}: {m}");
    }
    assert_error(
        app.get("/v1/presets/nope?followers=3").await,
        404,
        "not_found",
    )
    .await;
}

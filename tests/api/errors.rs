//! Every class of bad input gets a 4xx and the JSON error envelope, with a message that
//! says where.

use auvswarm::config::Config;
use serde_json::json;

use crate::helpers::{assert_error, spawn_app, spawn_with};

const HUNGARIAN: &str = "/v1/algorithms/hungarian";
const PRIM: &str = "/v1/algorithms/prim";

#[tokio::test]
async fn unknown_route_is_404() {
    let app = spawn_app().await;
    let m = assert_error(app.get("/v1/nothing/here").await, 404, "not_found").await;
    assert!(m.contains("/v1/nothing/here"), "{m}");
    let m = assert_error(
        app.post_raw("/v2/algorithms/prim", "{}").await,
        404,
        "not_found",
    )
    .await;
    assert!(m.contains("/v2/algorithms/prim"), "{m}");
}

#[tokio::test]
async fn wrong_method_is_405_with_allow() {
    let app = spawn_app().await;
    let r = app.get(PRIM).await;
    assert_eq!(r.headers()["allow"], "POST");
    let m = assert_error(r, 405, "method_not_allowed").await;
    assert!(
        m.contains("GET") && m.contains(PRIM) && m.contains("POST"),
        "{m}"
    );
    let r = app.client.delete(app.url("/healthz")).send().await.unwrap();
    assert_error(r, 405, "method_not_allowed").await;
}

#[tokio::test]
async fn malformed_json_is_400_with_position() {
    let app = spawn_app().await;
    let m = assert_error(
        app.post_raw(HUNGARIAN, r#"{"cost": [[1, 2], [3"#).await,
        400,
        "malformed_json",
    )
    .await;
    assert!(m.contains("line 1"), "{m}");
    assert_error(app.post_raw(HUNGARIAN, "").await, 400, "malformed_json").await;
    assert_error(
        app.post_raw(HUNGARIAN, r#"{"cost": [[1]]} trailing"#).await,
        400,
        "malformed_json",
    )
    .await;
    // NaN cannot be written in JSON at all; 1e999 can, and does not fit an f64.
    assert_error(
        app.post_raw(HUNGARIAN, r#"{"cost": [[NaN]]}"#).await,
        400,
        "malformed_json",
    )
    .await;
    let m = assert_error(
        app.post_raw(HUNGARIAN, r#"{"cost": [[1, 1e999]]}"#).await,
        400,
        "malformed_json",
    )
    .await;
    assert!(m.contains("cost[0][1]"), "{m}");
}

#[tokio::test]
async fn wrong_shape_and_unknown_fields_are_422_with_path() {
    let app = spawn_app().await;
    let m = assert_error(
        app.post_json(HUNGARIAN, &json!({"cost": [[1, "x"]]})).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("cost[0][1]"), "{m}");
    let m = assert_error(
        app.post_json(HUNGARIAN, &json!({"cost": 3})).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("cost"), "{m}");
    let m = assert_error(
        app.post_json(HUNGARIAN, &json!({"cost": [[1]], "maximise": true}))
            .await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("maximise"), "{m}");
    let m = assert_error(
        app.post_json(PRIM, &json!({"positions": [[0, 0]]})).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("positions[0]"), "{m}");
    assert_error(
        app.post_json(PRIM, &json!([1, 2, 3])).await,
        422,
        "invalid_input",
    )
    .await;
    assert_error(
        app.post_json(PRIM, &json!({"cost": [[0]], "colour": 1}))
            .await,
        422,
        "invalid_input",
    )
    .await;
}

#[tokio::test]
async fn bad_values_are_422_invalid_input_or_infeasible() {
    let app = spawn_app().await;
    // Ragged, asymmetric, negative: the solver names the cell.
    assert_error(
        app.post_json(PRIM, &json!({"cost": [[0, 1], [1]]})).await,
        422,
        "invalid_input",
    )
    .await;
    assert_error(
        app.post_json(PRIM, &json!({"cost": [[0, 1], [2, 0]]}))
            .await,
        422,
        "invalid_input",
    )
    .await;
    assert_error(
        app.post_json(HUNGARIAN, &json!({"cost": [[1, -1e308], [1]]}))
            .await,
        422,
        "invalid_input",
    )
    .await;
    assert_error(
        app.post_json(PRIM, &json!({"cost": [[0]], "root": 5}))
            .await,
        422,
        "invalid_input",
    )
    .await;
    assert_error(app.post_json(PRIM, &json!({})).await, 422, "invalid_input").await;
    // Well-formed but without a solution.
    assert_error(
        app.post_json(PRIM, &json!({"cost": [[0, null], [null, 0]]}))
            .await,
        422,
        "infeasible",
    )
    .await;
    assert_error(
        app.post_json(HUNGARIAN, &json!({"cost": [[null, null], [1, 2]]}))
            .await,
        422,
        "infeasible",
    )
    .await;
}

#[tokio::test]
async fn missing_content_type_is_415() {
    let app = spawn_app().await;
    let r = app
        .client
        .post(app.url(HUNGARIAN))
        .body(r#"{"cost": [[1]]}"#)
        .send()
        .await
        .unwrap();
    assert_error(r, 415, "unsupported_media_type").await;
    let r = app
        .client
        .post(app.url(HUNGARIAN))
        .header("content-type", "text/plain")
        .body(r#"{"cost": [[1]]}"#)
        .send()
        .await
        .unwrap();
    assert_error(r, 415, "unsupported_media_type").await;
}

#[tokio::test]
async fn oversized_body_is_413() {
    let app = spawn_with(Config {
        max_matrix_body_bytes: 4096,
        ..Config::default()
    })
    .await;
    let row = vec![1.0f64; 50];
    let body = json!({"cost": vec![row; 50]});
    assert!(serde_json::to_vec(&body).unwrap().len() > 4096);
    assert_error(
        app.post_json(HUNGARIAN, &body).await,
        413,
        "payload_too_large",
    )
    .await;
    // Under the limit the same route answers normally.
    let r = app.post_json(HUNGARIAN, &json!({"cost": [[1.0]]})).await;
    assert_eq!(r.status(), 200);
}

#[tokio::test]
async fn oversized_matrix_is_413_matrix_too_large() {
    let app = spawn_with(Config {
        max_matrix_dim: 3,
        max_points: 4,
        ..Config::default()
    })
    .await;
    let m = assert_error(
        app.post_json(HUNGARIAN, &json!({"cost": [[1, 2, 3, 4]]}))
            .await,
        413,
        "matrix_too_large",
    )
    .await;
    assert!(m.contains("limit is 3"), "{m}");
    assert_error(
        app.post_json(PRIM, &json!({"cost": [[0], [0], [0], [0]]}))
            .await,
        413,
        "matrix_too_large",
    )
    .await;
    let points = vec![[0.0, 0.0, 0.0]; 5];
    assert_error(
        app.post_json(PRIM, &json!({"positions": points})).await,
        413,
        "matrix_too_large",
    )
    .await;
    let points = vec![[0.0, 0.0, 1.0]; 4];
    assert_eq!(
        app.post_json(PRIM, &json!({"positions": points}))
            .await
            .status(),
        200
    );
}

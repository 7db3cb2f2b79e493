//! The optional bearer token: required on everything but the health routes.

use auvswarm::config::Config;
use serde_json::json;

use crate::helpers::{TestApp, assert_error, spawn_with};

const TOKEN: &str = "s3cret-token";

async fn app_with_token() -> TestApp {
    spawn_with(Config {
        token: Some(TOKEN.into()),
        ..Config::default()
    })
    .await
}

#[tokio::test]
async fn health_routes_need_no_token() {
    let app = app_with_token().await;
    assert_eq!(app.get("/healthz").await.status(), 200);
    assert_eq!(app.get("/readyz").await.status(), 200);
}

#[tokio::test]
async fn other_routes_need_the_token() {
    let app = app_with_token().await;
    for path in ["/metrics", "/openapi.yaml"] {
        let r = app.get(path).await;
        assert_eq!(r.headers()["www-authenticate"], "Bearer");
        assert_error(r, 401, "unauthorized").await;
        let r = app
            .client
            .get(app.url(path))
            .bearer_auth("wrong")
            .send()
            .await
            .unwrap();
        assert_error(r, 401, "unauthorized").await;
        let r = app
            .client
            .get(app.url(path))
            .bearer_auth(TOKEN)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "{path}");
    }
    let body = json!({"cost": [[1.0]]});
    let r = app.post_json("/v1/algorithms/hungarian", &body).await;
    assert_error(r, 401, "unauthorized").await;
    // The query-string form is for WebSocket upgrades only.
    let r = app
        .client
        .post(app.url(&format!("/v1/algorithms/hungarian?token={TOKEN}")))
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_error(r, 401, "unauthorized").await;
    let r = app
        .client
        .post(app.url("/v1/algorithms/hungarian"))
        .bearer_auth(TOKEN)
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
}

#[tokio::test]
async fn an_unauthenticated_oversized_body_gets_401_not_413() {
    // Auth comes first: a client without the token learns nothing about the limits.
    let app = spawn_with(Config {
        token: Some(TOKEN.into()),
        max_matrix_body_bytes: 64,
        ..Config::default()
    })
    .await;
    let body = json!({"cost": vec![vec![1.0f64; 40]; 4]});
    assert_error(
        app.post_json("/v1/algorithms/prim", &body).await,
        401,
        "unauthorized",
    )
    .await;
}

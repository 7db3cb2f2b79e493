//! The optional bearer token: required on everything but the health routes.

use auvswarm::config::Config;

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
}

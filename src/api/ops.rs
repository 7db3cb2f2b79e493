//! Operational routes: liveness, readiness, Prometheus metrics (sessions included) and the
//! OpenAPI document.

use axum::extract::State;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use super::error::{ApiError, ErrorCode};
use super::extract::ApiJson;
use super::state::AppState;

/// The OpenAPI 3.1 description of this server, embedded at build time so the served spec
/// always matches the binary.
pub const OPENAPI_YAML: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml"));

/// Body of `/healthz` and `/readyz`.
#[derive(Debug, Serialize)]
pub struct StatusResponse {
    /// `ok` (alive) or `ready` (accepting work).
    pub status: &'static str,
}

/// `GET /healthz`: the process is alive (always 200 while it can answer at all).
pub async fn healthz() -> ApiJson<StatusResponse> {
    ApiJson(StatusResponse { status: "ok" })
}

/// `GET /readyz`: 200 while accepting work, 503 `shutting_down` once shutdown began.
pub async fn readyz(State(state): State<AppState>) -> Result<ApiJson<StatusResponse>, ApiError> {
    if state.is_ready() {
        Ok(ApiJson(StatusResponse { status: "ready" }))
    } else {
        Err(ApiError::new(
            ErrorCode::ShuttingDown,
            "the server is shutting down",
        ))
    }
}

/// `GET /metrics`: Prometheus text exposition.
pub async fn metrics(State(state): State<AppState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static(super::metrics::CONTENT_TYPE),
        )],
        state.metrics().render(),
    )
        .into_response()
}

/// `GET /openapi.yaml`: the embedded spec.
pub async fn openapi() -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/yaml"),
        )],
        OPENAPI_YAML,
    )
        .into_response()
}

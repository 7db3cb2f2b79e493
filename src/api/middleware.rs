//! Cross-cutting layers: bearer-token auth, the error envelope for errors made by layers
//! (not handlers), per-route metrics, and the request span.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::extract::{MatchedPath, Query, Request, State};
use axum::http::{HeaderValue, Response, StatusCode, header};
use axum::middleware::Next;
use axum::response::IntoResponse;
use serde::Deserialize;
use tracing::Span;

use super::error::{ApiError, ErrorCode, envelope_json};
use super::extract::too_large;
use super::state::AppState;

/// Route label for requests that matched no route (keeps metric cardinality bounded).
pub const UNMATCHED_ROUTE: &str = "unmatched";

/// Requires `Authorization: Bearer <token>` when a token is configured.
pub async fn require_token(
    State(state): State<AppState>,
    req: Request,
    next: Next,
) -> Response<Body> {
    match state.config().token() {
        Some(expected) if !bearer_matches(&req, expected) => unauthorized(),
        _ => next.run(req).await,
    }
}

/// As [`require_token`], but also accepts `?token=<token>`: browsers cannot set headers on
/// a WebSocket upgrade.
pub async fn require_token_or_query(
    State(state): State<AppState>,
    req: Request,
    next: Next,
) -> Response<Body> {
    match state.config().token() {
        Some(expected) if !bearer_matches(&req, expected) && !query_matches(&req, expected) => {
            unauthorized()
        }
        _ => next.run(req).await,
    }
}

fn unauthorized() -> Response<Body> {
    ApiError::new(ErrorCode::Unauthorized, "missing or invalid bearer token").into_response()
}

fn bearer_matches(req: &Request, expected: &str) -> bool {
    req.headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| {
            let (scheme, token) = v.split_once(' ')?;
            scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
        })
        .is_some_and(|token| constant_time_eq(token.as_bytes(), expected.as_bytes()))
}

#[derive(Deserialize)]
struct TokenQuery {
    token: Option<String>,
}

fn query_matches(req: &Request, expected: &str) -> bool {
    Query::<TokenQuery>::try_from_uri(req.uri())
        .ok()
        .and_then(|Query(q)| q.token)
        .is_some_and(|token| constant_time_eq(token.as_bytes(), expected.as_bytes()))
}

/// Compares without an early exit, so response time does not reveal how many leading
/// bytes of a guess were right (the length may leak; it is not the secret).
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// What the envelope middleware needs to know of each route template, read from the route
/// table: its methods as an `Allow` value (`GET,POST`; axum adds the `Allow` header
/// outside the route's layers) and its body limit, bytes (for the 413 message).
#[derive(Debug, Default)]
pub struct RouteFacts {
    /// Route template -> allowed methods.
    pub allow: BTreeMap<&'static str, String>,
    /// Route template -> body limit, bytes.
    pub body_limit: BTreeMap<&'static str, usize>,
}

/// Gives error responses made by layers or by axum itself (405, a body-limit 413, a
/// timeout) the same JSON envelope handlers send. Handler errors already carry
/// `application/json` and pass through untouched.
pub async fn envelope_errors(
    State(facts): State<Arc<RouteFacts>>,
    req: Request,
    next: Next,
) -> Response<Body> {
    let method = req.method().clone();
    let path = req.uri().path().to_owned();
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_owned());
    let response = next.run(req).await;
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) || is_json(&response) {
        return response;
    }
    let code = ErrorCode::for_status(status);
    let message = match status {
        StatusCode::METHOD_NOT_ALLOWED => {
            let allow = route
                .as_deref()
                .and_then(|r| facts.allow.get(r))
                .map_or("", String::as_str);
            format!("method {method} not allowed on {path}; allowed: {allow}")
        }
        StatusCode::PAYLOAD_TOO_LARGE => too_large(
            route
                .as_deref()
                .and_then(|r| facts.body_limit.get(r))
                .copied(),
        ),
        StatusCode::NOT_FOUND => format!("no route for {path}"),
        StatusCode::SERVICE_UNAVAILABLE | StatusCode::REQUEST_TIMEOUT => {
            "the request ran past its time budget".to_owned()
        }
        s => s.canonical_reason().unwrap_or("error").to_ascii_lowercase(),
    };
    let (mut parts, _) = response.into_parts();
    parts.headers.remove(header::CONTENT_LENGTH);
    parts.headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    Response::from_parts(parts, Body::from(envelope_json(code, &message)))
}

fn is_json(response: &Response<Body>) -> bool {
    response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"))
}

/// Counts the request and its latency under its matched route.
pub async fn record_metrics(
    State(state): State<AppState>,
    req: Request,
    next: Next,
) -> Response<Body> {
    let start = Instant::now();
    let method = req.method().as_str().to_owned();
    let route = matched_route(&req).to_owned();
    let response = next.run(req).await;
    state
        .metrics()
        .observe_request(&method, &route, response.status().as_u16(), start.elapsed());
    response
}

fn matched_route(req: &Request) -> &str {
    req.extensions()
        .get::<MatchedPath>()
        .map_or(UNMATCHED_ROUTE, MatchedPath::as_str)
}

/// The request span: method, matched route, path (never the query, which may hold a
/// token) and request id; status is filled in by [`on_response`].
pub fn make_span(req: &Request) -> Span {
    let request_id = req
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    tracing::info_span!(
        "http.request",
        http.method = %req.method(),
        http.route = matched_route(req),
        url.path = req.uri().path(),
        request.id = request_id,
        http.status_code = tracing::field::Empty,
    )
}

/// Logs one line per response, with status and latency.
pub fn on_response(response: &Response<Body>, latency: Duration, span: &Span) {
    let status = response.status().as_u16();
    span.record("http.status_code", status);
    tracing::info!(
        http.status_code = status,
        latency_us = u64::try_from(latency.as_micros()).unwrap_or(u64::MAX),
        "response"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_time_eq_is_eq() {
        assert!(constant_time_eq(b"secret", b"secret"));
        assert!(!constant_time_eq(b"secret", b"secreT"));
        assert!(!constant_time_eq(b"secret", b"secret2"));
        assert!(constant_time_eq(b"", b""));
    }

    #[test]
    fn bearer_parsing() {
        let req = |v: &str| {
            Request::builder()
                .header(header::AUTHORIZATION, v)
                .body(Body::empty())
                .unwrap()
        };
        assert!(bearer_matches(&req("Bearer s3cret"), "s3cret"));
        assert!(bearer_matches(&req("bearer s3cret"), "s3cret"));
        assert!(!bearer_matches(&req("Basic s3cret"), "s3cret"));
        assert!(!bearer_matches(&req("Bearer"), "s3cret"));
        assert!(!bearer_matches(&req("Bearer wrong"), "s3cret"));
    }

    #[test]
    fn query_token_is_percent_decoded() {
        let req = Request::builder()
            .uri("/v1/x?rate_hz=5&token=a%2Bb")
            .body(Body::empty())
            .unwrap();
        assert!(query_matches(&req, "a+b"));
        assert!(!query_matches(&req, "a b"));
    }
}

//! `ApiError`: the one place errors become HTTP. Every error answer is the envelope
//! `{"error":{"code":"...","message":"..."}}` with a stable `code`; internal detail is
//! logged here once and never sent.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use crate::core::error::SimError;
use crate::session::SessionError;

/// Stable machine-readable error codes; clients match on these, so never rename one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorCode {
    /// 400: the body is not JSON (syntax error, truncated, number out of range).
    MalformedJson,
    /// 400: a request that is not JSON-shaped but still wrong (query string, headers).
    BadRequest,
    /// 401: missing or wrong bearer token.
    Unauthorized,
    /// 404: no such route or resource.
    NotFound,
    /// 405: the route exists, the method does not.
    MethodNotAllowed,
    /// 409: the request conflicts with the resource's state.
    Conflict,
    /// 413: the request body is larger than the limit.
    PayloadTooLarge,
    /// 413: a matrix or point set has more rows, columns or points than the limit.
    MatrixTooLarge,
    /// 415: the body is not declared as `application/json`.
    UnsupportedMediaType,
    /// 422: well-formed JSON with a wrong shape, a wrong type, an unknown field or a bad value.
    InvalidInput,
    /// 422: a well-posed problem without a solution (disconnected graph, infeasible assignment).
    Infeasible,
    /// 429: a limit on concurrent resources is reached.
    TooManyRequests,
    /// 500: a bug; the detail is in the log.
    Internal,
    /// 503: the server is shutting down.
    ShuttingDown,
    /// 503: the request ran past its time budget.
    Timeout,
    /// 404: no session has this id (or the id is not a UUID).
    SessionNotFound,
    /// 410: the session's actor has stopped; the session can no longer answer.
    SessionGone,
    /// 503: the session's command queue is full; retry shortly.
    Busy,
    /// 507: the data directory cannot be written (full, read-only); nothing was changed.
    InsufficientStorage,
}

impl ErrorCode {
    /// Every code, in the order the spec's `ErrorCode` enum lists them.
    pub const ALL: [ErrorCode; 19] = [
        ErrorCode::MalformedJson,
        ErrorCode::BadRequest,
        ErrorCode::Unauthorized,
        ErrorCode::NotFound,
        ErrorCode::MethodNotAllowed,
        ErrorCode::Conflict,
        ErrorCode::PayloadTooLarge,
        ErrorCode::MatrixTooLarge,
        ErrorCode::UnsupportedMediaType,
        ErrorCode::InvalidInput,
        ErrorCode::Infeasible,
        ErrorCode::TooManyRequests,
        ErrorCode::Internal,
        ErrorCode::ShuttingDown,
        ErrorCode::Timeout,
        ErrorCode::SessionNotFound,
        ErrorCode::SessionGone,
        ErrorCode::Busy,
        ErrorCode::InsufficientStorage,
    ];

    /// The code as sent in the envelope.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorCode::MalformedJson => "malformed_json",
            ErrorCode::BadRequest => "bad_request",
            ErrorCode::Unauthorized => "unauthorized",
            ErrorCode::NotFound => "not_found",
            ErrorCode::MethodNotAllowed => "method_not_allowed",
            ErrorCode::Conflict => "conflict",
            ErrorCode::PayloadTooLarge => "payload_too_large",
            ErrorCode::MatrixTooLarge => "matrix_too_large",
            ErrorCode::UnsupportedMediaType => "unsupported_media_type",
            ErrorCode::InvalidInput => "invalid_input",
            ErrorCode::Infeasible => "infeasible",
            ErrorCode::TooManyRequests => "too_many_requests",
            ErrorCode::Internal => "internal",
            ErrorCode::ShuttingDown => "shutting_down",
            ErrorCode::Timeout => "timeout",
            ErrorCode::SessionNotFound => "session_not_found",
            ErrorCode::SessionGone => "session_gone",
            ErrorCode::Busy => "busy",
            ErrorCode::InsufficientStorage => "insufficient_storage",
        }
    }

    /// The HTTP status that goes with the code.
    pub fn status(self) -> StatusCode {
        match self {
            ErrorCode::MalformedJson | ErrorCode::BadRequest => StatusCode::BAD_REQUEST,
            ErrorCode::Unauthorized => StatusCode::UNAUTHORIZED,
            ErrorCode::NotFound => StatusCode::NOT_FOUND,
            ErrorCode::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            ErrorCode::Conflict => StatusCode::CONFLICT,
            ErrorCode::PayloadTooLarge | ErrorCode::MatrixTooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            ErrorCode::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ErrorCode::InvalidInput | ErrorCode::Infeasible => StatusCode::UNPROCESSABLE_ENTITY,
            ErrorCode::TooManyRequests => StatusCode::TOO_MANY_REQUESTS,
            ErrorCode::Internal => StatusCode::INTERNAL_SERVER_ERROR,
            ErrorCode::ShuttingDown | ErrorCode::Timeout => StatusCode::SERVICE_UNAVAILABLE,
            ErrorCode::SessionNotFound => StatusCode::NOT_FOUND,
            ErrorCode::SessionGone => StatusCode::GONE,
            ErrorCode::Busy => StatusCode::SERVICE_UNAVAILABLE,
            ErrorCode::InsufficientStorage => StatusCode::INSUFFICIENT_STORAGE,
        }
    }

    /// The code a bare status gets when a layer (not a handler) produced the error.
    pub fn for_status(status: StatusCode) -> ErrorCode {
        match status {
            StatusCode::BAD_REQUEST => ErrorCode::BadRequest,
            StatusCode::UNAUTHORIZED => ErrorCode::Unauthorized,
            StatusCode::NOT_FOUND => ErrorCode::NotFound,
            StatusCode::METHOD_NOT_ALLOWED => ErrorCode::MethodNotAllowed,
            StatusCode::CONFLICT => ErrorCode::Conflict,
            StatusCode::PAYLOAD_TOO_LARGE => ErrorCode::PayloadTooLarge,
            StatusCode::UNSUPPORTED_MEDIA_TYPE => ErrorCode::UnsupportedMediaType,
            StatusCode::UNPROCESSABLE_ENTITY => ErrorCode::InvalidInput,
            StatusCode::TOO_MANY_REQUESTS => ErrorCode::TooManyRequests,
            StatusCode::GONE => ErrorCode::SessionGone,
            StatusCode::INSUFFICIENT_STORAGE => ErrorCode::InsufficientStorage,
            // Handlers send `shutting_down` with its own envelope; a bare 503 can only come
            // from the timeout layer.
            StatusCode::REQUEST_TIMEOUT
            | StatusCode::GATEWAY_TIMEOUT
            | StatusCode::SERVICE_UNAVAILABLE => ErrorCode::Timeout,
            s if s.is_client_error() => ErrorCode::BadRequest,
            _ => ErrorCode::Internal,
        }
    }
}

/// An error answer: a code and a message for the client.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    code: ErrorCode,
    message: String,
}

impl ApiError {
    /// An error with the given code and client-facing message.
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        ApiError {
            code,
            message: message.into(),
        }
    }

    /// A 500 whose detail is logged, not sent.
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        tracing::error!(error.detail = %detail, "internal error");
        ApiError::new(ErrorCode::Internal, "internal server error")
    }

    /// The stable code.
    pub fn code(&self) -> ErrorCode {
        self.code
    }

    /// The client-facing message.
    pub fn message(&self) -> &str {
        &self.message
    }

    /// 404 for the path that matched no route.
    pub fn route_not_found(path: &str) -> Self {
        ApiError::new(ErrorCode::NotFound, format!("no route for {path}"))
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.code.as_str(), self.message)
    }
}

impl From<SimError> for ApiError {
    fn from(e: SimError) -> Self {
        match e {
            SimError::Invalid { .. } => ApiError::new(ErrorCode::InvalidInput, e.to_string()),
            SimError::Infeasible(m) => ApiError::new(ErrorCode::Infeasible, m),
            // Numerical failures end a session; reaching a request handler means a bug.
            SimError::Singular { .. } | SimError::Diverged(_) => ApiError::internal(e),
        }
    }
}

impl From<SessionError> for ApiError {
    fn from(e: SessionError) -> Self {
        match e {
            SessionError::NotFound => ApiError::new(ErrorCode::SessionNotFound, "no such session"),
            SessionError::Conflict(m) => ApiError::new(ErrorCode::Conflict, m),
            // A run that failed numerically refuses further work on its state: a conflict
            // with the session, not a server bug.
            SessionError::Invalid(e @ (SimError::Singular { .. } | SimError::Diverged(_))) => {
                ApiError::new(ErrorCode::Conflict, format!("the run has failed: {e}"))
            }
            SessionError::Invalid(e) => e.into(),
            SessionError::LimitReached(m) => ApiError::new(ErrorCode::TooManyRequests, m),
            SessionError::Busy => ApiError::new(
                ErrorCode::Busy,
                "the session's command queue is full; retry shortly",
            ),
            SessionError::Gone => ApiError::new(
                ErrorCode::SessionGone,
                "the session has stopped and can no longer answer",
            ),
            SessionError::Rebuilding(m) => ApiError::new(ErrorCode::Busy, m),
            SessionError::Storage(m) => ApiError::new(ErrorCode::InsufficientStorage, m),
        }
    }
}

/// The envelope's wire shape.
#[derive(Serialize)]
struct Envelope<'a> {
    error: Body<'a>,
}

#[derive(Serialize)]
struct Body<'a> {
    code: &'a str,
    message: &'a str,
}

/// The envelope's JSON bytes; shared with the middleware that wraps layer-made errors.
pub(crate) fn envelope_json(code: ErrorCode, message: &str) -> Vec<u8> {
    serde_json::to_vec(&Envelope {
        error: Body {
            code: code.as_str(),
            message,
        },
    })
    .expect("the envelope serializes")
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.code.status();
        if status.is_server_error() {
            tracing::warn!(error.code = self.code.as_str(), error.message = %self.message, "request failed");
        } else {
            tracing::debug!(error.code = self.code.as_str(), error.message = %self.message, "request rejected");
        }
        let mut response = (status, envelope_json(self.code, &self.message)).into_response();
        response.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        );
        // The one place a retry is timed: a full server frees room as sessions end, a busy
        // session within moments.
        let retry_after = match self.code {
            ErrorCode::TooManyRequests => Some("5"),
            ErrorCode::Busy => Some("1"),
            _ => None,
        };
        if let Some(secs) = retry_after {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static(secs));
        }
        if self.code == ErrorCode::Unauthorized {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        response
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_round_trips_through_its_status() {
        // A layer-made error must get the same code a handler would send for that status,
        // for every code that owns its status alone.
        for code in [
            ErrorCode::Unauthorized,
            ErrorCode::NotFound,
            ErrorCode::MethodNotAllowed,
            ErrorCode::Conflict,
            ErrorCode::PayloadTooLarge,
            ErrorCode::UnsupportedMediaType,
            ErrorCode::InvalidInput,
            ErrorCode::TooManyRequests,
            ErrorCode::Internal,
            ErrorCode::Timeout,
            ErrorCode::SessionGone,
            ErrorCode::InsufficientStorage,
        ] {
            assert_eq!(ErrorCode::for_status(code.status()), code, "{code:?}");
        }
    }

    #[test]
    fn sim_errors_map_to_422() {
        let e: ApiError = SimError::invalid("cost[1][2]", "must be finite").into();
        assert_eq!(e.code(), ErrorCode::InvalidInput);
        assert_eq!(e.message(), "cost[1][2]: must be finite");
        let e: ApiError = SimError::Infeasible("row 3 has no allowed column".into()).into();
        assert_eq!(e.code(), ErrorCode::Infeasible);
        assert_eq!(e.code().status(), StatusCode::UNPROCESSABLE_ENTITY);
    }

    #[test]
    fn envelope_shape() {
        let v: serde_json::Value =
            serde_json::from_slice(&envelope_json(ErrorCode::NotFound, "no route for /x")).unwrap();
        assert_eq!(
            v,
            serde_json::json!({"error": {"code": "not_found", "message": "no route for /x"}})
        );
    }
}

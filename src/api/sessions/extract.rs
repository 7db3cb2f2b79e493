//! The extractors of the session sub-routes: the `{id}` path segment, looked up in the
//! registry, yields the session's handle (404 `session_not_found` otherwise), or its id
//! alone for the routes that must not rebuild a dormant session.

use axum::extract::FromRequestParts;
use axum::http::request::Parts;

use crate::api::error::{ApiError, ErrorCode};
use crate::api::state::AppState;
use crate::session::{SessionError, SessionHandle};
use uuid::Uuid;

/// The id the route's `{id}` names (a segment that is not a UUID is 404 `session_not_found`).
#[derive(Clone, Copy)]
pub struct PathSessionId(pub Uuid);

impl FromRequestParts<AppState> for PathSessionId {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        crate::api::extract::path_uuid(parts, state, "session", ErrorCode::SessionNotFound)
            .await
            .map(PathSessionId)
    }
}

/// How long a request waits for a recovered session's replay before it is told to retry.
const REBUILD_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// The session named by the route's `{id}`. A segment that is not a UUID names no session.
#[derive(Clone)]
pub struct PathSession(pub SessionHandle);

impl FromRequestParts<AppState> for PathSession {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        let PathSessionId(id) = PathSessionId::from_request_parts(parts, state).await?;
        let handle = state.sessions().get(id).map_err(|e| match e {
            SessionError::NotFound => {
                ApiError::new(ErrorCode::SessionNotFound, format!("no session {id}"))
            }
            other => other.into(),
        })?;
        // A session recovered from the store answers once its replay is done; a long one
        // gets a 503 to retry rather than holding the request past its budget.
        handle.wait_rebuilt(REBUILD_WAIT).await?;
        Ok(PathSession(handle))
    }
}

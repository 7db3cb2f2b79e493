//! The extractor of the session sub-routes: the `{id}` path segment, looked up in the
//! registry, yields the session's handle (404 `session_not_found` otherwise).

use axum::extract::FromRequestParts;
use axum::http::request::Parts;

use crate::api::error::{ApiError, ErrorCode};
use crate::api::state::AppState;
use crate::session::SessionHandle;

/// The session named by the route's `{id}`. A segment that is not a UUID names no session.
#[derive(Clone)]
pub struct PathSession(pub SessionHandle);

impl FromRequestParts<AppState> for PathSession {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        let id =
            crate::api::extract::path_uuid(parts, state, "session", ErrorCode::SessionNotFound)
                .await?;
        state
            .sessions()
            .get(id)
            .map(PathSession)
            .ok_or_else(|| ApiError::new(ErrorCode::SessionNotFound, format!("no session {id}")))
    }
}

//! The extractor of the session sub-routes: the `{id}` path segment, looked up in the
//! registry, yields the session's handle (404 `session_not_found` otherwise).

use axum::extract::{FromRequestParts, Path};
use axum::http::request::Parts;
use uuid::Uuid;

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
        let Path(raw) = Path::<String>::from_request_parts(parts, state)
            .await
            .map_err(|e| ApiError::new(ErrorCode::BadRequest, e.body_text()))?;
        let id = Uuid::parse_str(&raw).map_err(|_| {
            // Bounded echo: the segment is client text of any length.
            let shown: String = raw.chars().take(64).collect();
            ApiError::new(
                ErrorCode::SessionNotFound,
                format!("no session {shown:?}: session ids are UUIDs"),
            )
        })?;
        state
            .sessions()
            .get(id)
            .map(PathSession)
            .ok_or_else(|| ApiError::new(ErrorCode::SessionNotFound, format!("no session {id}")))
    }
}

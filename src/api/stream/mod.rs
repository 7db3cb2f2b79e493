//! `GET /v1/sessions/{id}/stream`: a session's live state, events and trigger instants over
//! a WebSocket, and its controls and event injection in the other direction. The protocol
//! is documented in `api/websocket.md`; this module checks the request before the upgrade
//! (query, session, subscriber limit: failures are ordinary HTTP error envelopes) and
//! hands the socket to a tracked connection task.

pub mod connection;
pub mod protocol;

use axum::extract::State;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::response::{IntoResponse, Response};
use tracing::Instrument;

use super::error::ApiError;
use super::extract::ApiQuery;
use super::sessions::PathSession;
use super::state::AppState;
use super::ws::{PreUpgrade, WsQuery, ensure_ready};
use connection::Connection;

/// `GET /v1/sessions/{id}/stream?rate_hz=&vehicles=`: upgrades to the stream protocol.
pub async fn stream_session(
    State(state): State<AppState>,
    PathSession(handle): PathSession,
    ApiQuery(query): ApiQuery<WsQuery>,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let PreUpgrade {
        handle,
        fleet,
        subscription,
        upgrade,
    } = PreUpgrade::check(handle, query, upgrade)?;
    ensure_ready(&state)?;
    // Taken before the upgrade, so a full session answers 429 with the envelope instead
    // of accepting and closing.
    let guard = handle.subscribe().map_err(ApiError::from)?;
    let max = state.config().ws_max_message_bytes;
    let span = tracing::info_span!("ws.connection", session.id = %handle.id());
    let conn = Connection {
        state: state.clone(),
        handle,
        guard,
        fleet,
        subscription,
    };
    Ok(upgrade
        .max_message_size(max)
        .max_frame_size(max)
        .on_upgrade(move |socket| {
            state
                .tasks()
                .track_future(connection::serve(socket, conn).instrument(span))
        })
        .into_response())
}

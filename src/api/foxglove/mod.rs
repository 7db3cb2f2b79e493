//! `GET /v1/sessions/{id}/foxglove`: a session's live signals over the Foxglove WebSocket
//! protocol (subprotocol `foxglove.sdk.v1`, or the older `foxglove.websocket.v1`), so the
//! Foxglove app opens a session directly. The channels are those of [`crate::signals`].
//!
//! The server subset: `serverInfo` (capability `time`), one `advertise` of every channel
//! (`json` messages, `jsonschema` schemas), client `subscribe` and `unsubscribe`, binary
//! `messageData` (opcode 0x01: u32 subscription id, u64 timestamp ns, payload) and `time`
//! (opcode 0x02: u64 ns) frames, `status` messages for what the client got wrong, close
//! 1001 when the server shuts down and 1000 when the session is deleted. Timestamps are
//! simulated time in ns, as in recordings.
//!
//! As the JSON stream, the writer pulls from the session instead of being pushed to:
//! snapshots from a `watch` (latest only) at most `rate_hz` times a second, events from the
//! session's small `broadcast` (an overrun is a warning `status`), trigger instants from
//! its bounded log, observer rows from its telemetry. A slow client gets fewer frames; one
//! that stops reading is dropped when a write times out. The simulation never waits.

pub mod connection;
pub mod protocol;

use axum::extract::State;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::response::{IntoResponse, Response};
use tracing::Instrument;

use super::error::{ApiError, ErrorCode};
use super::extract::ApiQuery;
use super::sessions::PathSession;
use super::state::AppState;
use super::ws::{PreUpgrade, WsQuery, ensure_ready};
use connection::Connection;
pub use protocol::{
    OP_MESSAGE_DATA, OP_TIME, STATUS_ERROR, STATUS_INFO, STATUS_WARNING, SUBPROTOCOLS, channel_id,
};

/// `GET /v1/sessions/{id}/foxglove?rate_hz=&vehicles=`: upgrades to the Foxglove protocol.
pub async fn foxglove_session(
    State(state): State<AppState>,
    PathSession(handle): PathSession,
    ApiQuery(query): ApiQuery<WsQuery>,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let PreUpgrade {
        handle,
        subscription: vehicles,
        upgrade,
        ..
    } = PreUpgrade::check(handle, query, upgrade)?;
    let upgrade = upgrade.protocols(SUBPROTOCOLS);
    // The protocol says the server must pick a subprotocol it speaks; without one the
    // client could not tell this from any other WebSocket, so the upgrade is refused.
    if upgrade.selected_protocol().is_none() {
        return Err(ApiError::new(
            ErrorCode::BadRequest,
            format!(
                "request the WebSocket subprotocol {} (Sec-WebSocket-Protocol)",
                SUBPROTOCOLS.join(" or ")
            ),
        ));
    }
    ensure_ready(&state)?;
    let guard = handle.subscribe().map_err(ApiError::from)?;
    // The saturation limits travel in every control message; read them once.
    let tau_max = handle.export().await?.scenario.tau_max;
    let max = state.config().ws_max_message_bytes;
    let span = tracing::info_span!("foxglove.connection", session.id = %handle.id());
    let conn = Connection {
        state: state.clone(),
        handle,
        guard,
        vehicles,
        tau_max,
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

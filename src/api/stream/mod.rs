//! `GET /v1/sessions/{id}/stream`: a session's live state, events and trigger instants over
//! a WebSocket, and its controls and event injection in the other direction. The protocol
//! is documented in `api/websocket.md`; this module checks the request before the upgrade
//! (query, session, subscriber limit: failures are ordinary HTTP error envelopes) and
//! hands the socket to a tracked connection task.

pub mod connection;
pub mod protocol;

use axum::extract::rejection::QueryRejection;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::{Path, Query, State};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use tracing::Instrument;
use uuid::Uuid;

use super::error::{ApiError, ErrorCode};
use super::state::AppState;
use crate::session::{SessionError, SessionHandle};
use connection::{Connection, Subscription};
use protocol::{DEFAULT_RATE_HZ, check_rate};

/// The query string of the upgrade request.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreamQuery {
    /// State frames per second (default 20, 0.1 to 60).
    pub rate_hz: Option<f64>,
    /// Comma-separated follower ids (default: all).
    pub vehicles: Option<String>,
    /// The bearer token, for browsers (checked by the auth layer).
    pub token: Option<String>,
}

impl StreamQuery {
    /// The `vehicles` list as follower ids; `None` when absent (every vehicle).
    pub(crate) fn vehicle_ids(&self) -> Result<Option<Vec<u32>>, ApiError> {
        let Some(list) = &self.vehicles else {
            return Ok(None);
        };
        list.split(',')
            .map(|s| s.trim().parse::<u32>())
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
            .map_err(|_| {
                ApiError::new(
                    ErrorCode::BadRequest,
                    format!(
                        "vehicles: expected comma-separated follower ids like 1,3,5, got `{list}`"
                    ),
                )
            })
    }
}

/// What every session WebSocket route checks before its upgrade, so that each refusal is an
/// ordinary error envelope: the query, the session, its follower ids, the rate and vehicle
/// subscription, and that the request is an upgrade at all.
pub(crate) struct PreUpgrade {
    /// The session.
    pub handle: SessionHandle,
    /// Its follower ids, in scenario order.
    pub fleet: Vec<u32>,
    /// The rate and vehicles asked for in the query.
    pub subscription: Subscription,
    /// The upgrade, not yet accepted.
    pub upgrade: WebSocketUpgrade,
}

impl PreUpgrade {
    /// Runs the checks shared by `/stream` and `/foxglove`.
    pub(crate) fn check(
        state: &AppState,
        id: &str,
        query: Result<Query<StreamQuery>, QueryRejection>,
        upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
    ) -> Result<PreUpgrade, ApiError> {
        let Query(query) = query.map_err(|e| {
            ApiError::new(
                ErrorCode::BadRequest,
                format!("invalid query string: {}", e.body_text()),
            )
        })?;
        let handle = Uuid::parse_str(id)
            .ok()
            .and_then(|id| state.sessions().get(id))
            .ok_or_else(|| ApiError::from(SessionError::NotFound))?;
        let fleet: Vec<u32> = handle
            .snapshots()
            .borrow()
            .vehicles
            .iter()
            .map(|v| v.id)
            .collect();
        let rate_hz = check_rate(query.rate_hz.unwrap_or(DEFAULT_RATE_HZ))
            .map_err(|m| ApiError::new(ErrorCode::BadRequest, m))?;
        let subscription = Subscription::new(&fleet, rate_hz, query.vehicle_ids()?.as_deref())
            .map_err(|m| ApiError::new(ErrorCode::BadRequest, m))?;
        let upgrade = upgrade.map_err(|e| {
            ApiError::new(
                ErrorCode::BadRequest,
                format!(
                    "this route only serves WebSocket upgrades: {}",
                    e.body_text()
                ),
            )
        })?;
        Ok(PreUpgrade {
            handle,
            fleet,
            subscription,
            upgrade,
        })
    }
}

/// 503 once shutdown has begun: no new socket may start while the old ones are closing.
pub(crate) fn ensure_ready(state: &AppState) -> Result<(), ApiError> {
    if state.is_ready() {
        Ok(())
    } else {
        Err(ApiError::new(
            ErrorCode::ShuttingDown,
            "the server is shutting down",
        ))
    }
}

/// `GET /v1/sessions/{id}/stream?rate_hz=&vehicles=`: upgrades to the stream protocol.
pub async fn stream_session(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<StreamQuery>, QueryRejection>,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let PreUpgrade {
        handle,
        fleet,
        subscription,
        upgrade,
    } = PreUpgrade::check(&state, &id, query, upgrade)?;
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

//! `GET /v1/sessions/{id}/recording.mcap`: a session's kept telemetry and its event log as
//! an MCAP recording (the layout of [`crate::signals`], written by [`crate::recording`]),
//! downloadable as a file that Foxglove opens.

use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};

use super::error::ApiError;
use super::sessions::PathSession;
use crate::recording::{self, RecordingInput};

/// Media type of the download: MCAP has no registered type, so generic bytes.
pub const RECORDING_CONTENT_TYPE: &str = "application/octet-stream";

/// `GET /v1/sessions/{id}/recording.mcap`: the session so far (a running session is
/// recorded up to its latest kept sample), as an attachment.
pub async fn get_session_recording(PathSession(handle): PathSession) -> Result<Response, ApiError> {
    let id = handle.id();
    // Telemetry first: a running session moves on between the questions, and the log is
    // cut at the last sample the telemetry holds, so the two describe the same run prefix.
    let rows = handle.telemetry(None, None, 1, None).await?;
    let replay = handle.export().await?;
    let mut log = handle.events().await?.applied;
    let ts = replay.scenario.ts_s;
    let last_step = rows.last().map_or(0, |r| (r.t / ts).round() as u64);
    log.retain(|e| e.step <= last_step);
    let name: String = replay
        .scenario
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    // Seconds of CPU for a long run: off the runtime's worker threads.
    let bytes = tokio::task::spawn_blocking(move || {
        recording::to_bytes(
            RecordingInput {
                scenario: &replay.scenario,
                injected: &replay.events,
                log: &log,
            },
            &rows,
        )
    })
    .await
    .map_err(ApiError::internal)?
    .map_err(ApiError::internal)?;
    let disposition = HeaderValue::from_str(&format!(
        "attachment; filename=\"auvswarm-{name}-{id}.mcap\""
    ))
    .map_err(|e| ApiError::internal(format!("content-disposition header: {e}")))?;
    Ok((
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(RECORDING_CONTENT_TYPE),
            ),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        bytes,
    )
        .into_response())
}

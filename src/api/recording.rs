//! `GET /v1/sessions/{id}/recording.mcap`: a session's kept telemetry and its event log as
//! an MCAP recording (the layout of [`crate::signals`], written by [`crate::recording`]),
//! downloadable as a file that Foxglove opens; an acoustic session's adds the packets it kept.

use std::io::{Seek, SeekFrom};
use std::path::PathBuf;

use axum::extract::State;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use tokio::sync::mpsc;

use super::error::{ApiError, ErrorCode};
use super::sessions::PathSession;
use super::sessions::download::{self, DownloadConnection};
use super::state::AppState;
use crate::core::sim::VehicleState;
use crate::recording::{self, RecordingInput};
use crate::session::SessionError;
use tempfile::SpooledTempFile;

/// Media type of the download: MCAP has no registered type, so generic bytes.
pub const RECORDING_CONTENT_TYPE: &str = "application/octet-stream";

/// `GET /v1/sessions/{id}/recording.mcap`: the session so far (a running session is
/// recorded up to its latest kept sample), as an attachment. The rows come from the session
/// a piece at a time into the MCAP file, assembled in memory up to [`SPOOL_IN_MEMORY`] and
/// past that in an unnamed file in scratch space (nothing is left behind), which is then
/// streamed: a download holds a bounded buffer however long the run, and a short one needs
/// no disk at all.
pub async fn get_session_recording(
    State(state): State<AppState>,
    connection: DownloadConnection,
    PathSession(handle): PathSession,
) -> Result<Response, ApiError> {
    let id = handle.id();
    // Telemetry's cut first: a running session moves on between the questions, and the log
    // is cut at the last sample the cut holds, so the two describe the same run prefix.
    let mut cursor = handle.telemetry_cursor(None, None, 1, None).await?;
    let replay = handle.export().await?;
    let mut log = handle.events().await?.applied;
    // The packets resolved by the cut's last sample (each sample resolves those due by it).
    let packets = handle
        .packets(Some(cursor.last_time().unwrap_or(0.0)))
        .await?;
    let ts = replay.scenario.ts_s;
    let last_step = cursor.last_time().map_or(0, |t| (t / ts).round() as u64);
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
    let scratch = scratch_dir(&state);
    let (rows_tx, mut rows_rx) = mpsc::channel::<Vec<VehicleState>>(2);
    // Seconds of CPU for a long run: off the runtime's worker threads, fed piece by piece.
    let writer = tokio::task::spawn_blocking(move || -> Result<SpooledTempFile, WriteFailure> {
        std::fs::create_dir_all(&scratch).map_err(WriteFailure::Io)?;
        let file = tempfile::spooled_tempfile_in(SPOOL_IN_MEMORY, &scratch);
        let rows = std::iter::from_fn(|| rows_rx.blocking_recv()).flatten();
        let sink = recording::write(
            std::io::BufWriter::new(file),
            RecordingInput {
                scenario: &replay.scenario,
                injected: &replay.events,
                log: &log,
                packets: packets.as_ref().map(|p| (&p.packets[..], p.not_kept)),
            },
            rows,
        )
        .map_err(WriteFailure::Recording)?;
        sink.into_inner()
            .map_err(|e| WriteFailure::Io(e.into_error()))
    });
    let fed = async {
        while let Some(rows) = cursor.next_rows().await? {
            if rows_tx.send(rows).await.is_err() {
                break;
            }
        }
        Ok::<_, SessionError>(())
    }
    .await;
    drop(rows_tx);
    let written = writer.await.map_err(ApiError::internal)?;
    fed?;
    let mut file = written.map_err(WriteFailure::into_api)?;
    let disposition = HeaderValue::from_str(&format!(
        "attachment; filename=\"auvswarm-{name}-{id}.mcap\""
    ))
    .map_err(|e| ApiError::internal(format!("content-disposition header: {e}")))?;
    // The writer leaves the file at its end: its length, then back to the start to send it.
    let length = file.stream_position().ok();
    file.seek(SeekFrom::Start(0))
        .map_err(|e| WriteFailure::Io(e).into_api())?;
    let mut response = (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(RECORDING_CONTENT_TYPE),
            ),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        download::file_response(&state, connection, file, "recording"),
    )
        .into_response();
    if let Some(length) = length {
        response
            .headers_mut()
            .insert(header::CONTENT_LENGTH, HeaderValue::from(length));
    }
    Ok(response)
}

/// Where downloads are assembled: the data directory's scratch space when there is a store
/// (the disk the operator sized for this), else the system's temporary directory.
fn scratch_dir(state: &AppState) -> PathBuf {
    state
        .sessions()
        .scratch_dir()
        .unwrap_or_else(std::env::temp_dir)
}

/// Bytes of a recording assembled in memory before it moves to scratch space.
const SPOOL_IN_MEMORY: usize = 8 << 20;

enum WriteFailure {
    Io(std::io::Error),
    Recording(recording::RecordingError),
}

impl WriteFailure {
    /// A full disk is the operator's to fix (507); anything else is a bug (500).
    fn into_api(self) -> ApiError {
        let full = match &self {
            WriteFailure::Io(e) => {
                e.kind() == std::io::ErrorKind::StorageFull
                    || e.kind() == std::io::ErrorKind::FileTooLarge
            }
            WriteFailure::Recording(e) => e.is_out_of_space(),
        };
        if full {
            ApiError::new(
                ErrorCode::InsufficientStorage,
                "the recording cannot be assembled: no space left for it in the data directory",
            )
        } else {
            match self {
                WriteFailure::Io(e) => ApiError::internal(e),
                WriteFailure::Recording(e) => ApiError::internal(e),
            }
        }
    }
}

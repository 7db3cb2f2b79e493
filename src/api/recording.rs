//! `GET /v1/sessions/{id}/recording.mcap`: a session's kept telemetry and its event log as
//! an MCAP recording (the layout of [`crate::signals`], written by [`crate::recording`]),
//! downloadable as a file that Foxglove opens.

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

/// Media type of the download: MCAP has no registered type, so generic bytes.
pub const RECORDING_CONTENT_TYPE: &str = "application/octet-stream";

/// `GET /v1/sessions/{id}/recording.mcap`: the session so far (a running session is
/// recorded up to its latest kept sample), as an attachment. The rows come from the session
/// a piece at a time into an MCAP file in scratch space (removed from the directory as soon
/// as it is created, so nothing is left behind), which is then streamed: the download holds
/// a bounded buffer however long the run.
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
    let writer = tokio::task::spawn_blocking(move || -> Result<std::fs::File, WriteFailure> {
        let file = scratch_file(&scratch).map_err(WriteFailure::Io)?;
        let rows = std::iter::from_fn(|| rows_rx.blocking_recv()).flatten();
        let sink = recording::write(
            std::io::BufWriter::new(file),
            RecordingInput {
                scenario: &replay.scenario,
                injected: &replay.events,
                log: &log,
            },
            rows,
        )
        .map_err(WriteFailure::Recording)?;
        let mut file = sink
            .into_inner()
            .map_err(|e| WriteFailure::Io(e.into_error()))?;
        file.seek(SeekFrom::Start(0)).map_err(WriteFailure::Io)?;
        Ok(file)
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
    let file = written.map_err(WriteFailure::into_api)?;
    let disposition = HeaderValue::from_str(&format!(
        "attachment; filename=\"auvswarm-{name}-{id}.mcap\""
    ))
    .map_err(|e| ApiError::internal(format!("content-disposition header: {e}")))?;
    let length = file.metadata().map(|m| m.len()).ok();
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

/// Where downloads are assembled: the store's directory when there is one (the disk the
/// operator sized for this), else the system's temporary directory.
fn scratch_dir(state: &AppState) -> PathBuf {
    match state.store() {
        Some(store) => store.dir().join("scratch"),
        None => std::env::temp_dir(),
    }
}

/// A new file in `dir`, already unlinked (on Unix): it lives as long as its handle.
fn scratch_file(dir: &std::path::Path) -> std::io::Result<std::fs::File> {
    std::fs::create_dir_all(dir)?;
    let path = dir.join(format!("auvswarm-recording-{}.mcap", uuid::Uuid::new_v4()));
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create_new(true)
        .open(&path)?;
    if cfg!(unix) {
        std::fs::remove_file(&path)?;
    }
    Ok(file)
}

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

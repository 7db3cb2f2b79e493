//! Downloads, streamed. Telemetry: rows come from the session a piece at a time
//! ([`TelemetryCursor`]), are encoded off the runtime's worker threads, and go to the client
//! through a channel of a few pieces, so a download holds a bounded buffer whatever its
//! size; the bytes are those of the whole-body encoding (`{"telemetry": [...]}` or the CSV
//! file), sent chunked. Files (a recording written to scratch space): read and sent a chunk
//! at a time through the same channel, with the same write timeout.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use axum::body::{Body, Bytes};
use axum::extract::{ConnectInfo, FromRequestParts};
use axum::http::request::Parts;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use tokio::sync::mpsc;

use super::wire::TelemetryFormat;
use crate::api::connection::ConnectionAbort;
use crate::api::state::AppState;
use crate::core::sim::VehicleState;
use crate::session::{SessionError, TelemetryCursor};

/// Encoded pieces queued between the producer and the connection. With the piece being
/// encoded and the one hyper is writing, a download holds about four pieces.
const QUEUED_PIECES: usize = 2;
/// Bytes of a file read and sent at once.
const FILE_CHUNK: usize = 256 << 10;

/// The drop switch of the request's connection; absent when the router is driven without
/// a server (in-process tests), where a stalled download then only ends its body.
pub struct DownloadConnection(Option<ConnectionAbort>);

impl<S: Send + Sync> FromRequestParts<S> for DownloadConnection {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(DownloadConnection(
            parts
                .extensions
                .get::<ConnectInfo<ConnectionAbort>>()
                .map(|c| c.0.clone()),
        ))
    }
}

/// The response streaming the cut `cursor` reads, in `format`.
pub(super) fn telemetry_response(
    state: &AppState,
    connection: DownloadConnection,
    cursor: TelemetryCursor,
    format: TelemetryFormat,
) -> Response {
    let (producer, body) = producer_and_body(state, connection);
    state.tasks().spawn(producer.run(cursor, format));
    let content_type = match format {
        TelemetryFormat::Json => "application/json",
        TelemetryFormat::Csv => "text/csv; charset=utf-8",
    };
    (
        [(header::CONTENT_TYPE, HeaderValue::from_static(content_type))],
        body,
    )
        .into_response()
}

/// A response streaming `file` from where it stands (the caller sets the headers), a chunk
/// at a time; `what` names the download in the log.
pub(crate) fn file_response(
    state: &AppState,
    connection: DownloadConnection,
    file: impl std::io::Read + Send + 'static,
    what: &'static str,
) -> Body {
    let (producer, body) = producer_and_body(state, connection);
    state.tasks().spawn(producer.run_file(file, what));
    body
}

fn producer_and_body(state: &AppState, connection: DownloadConnection) -> (Producer, Body) {
    let (tx, rx) = mpsc::channel::<Bytes>(QUEUED_PIECES);
    let complete = Arc::new(AtomicBool::new(false));
    let producer = Producer {
        tx,
        complete: complete.clone(),
        timeout: state.config().download_write_timeout(),
        state: state.clone(),
        connection: connection.0,
    };
    // The channel closes when the producer ends; unless it said the body was whole, the
    // body ends with an error, so hyper drops the connection instead of ending the chunked
    // body cleanly and a client never takes a cut-off download for a complete one.
    let body = futures_util::stream::unfold(Some(rx), move |rx| {
        let complete = complete.clone();
        async move {
            let mut rx = rx?;
            match rx.recv().await {
                Some(bytes) => Some((Ok(bytes), Some(rx))),
                None if complete.load(Ordering::Acquire) => None,
                None => Some((Err(std::io::Error::other("download abandoned")), None)),
            }
        }
    });
    (producer, Body::from_stream(body))
}

struct Producer {
    tx: mpsc::Sender<Bytes>,
    complete: Arc<AtomicBool>,
    timeout: Duration,
    state: AppState,
    connection: Option<ConnectionAbort>,
}

impl Producer {
    async fn run(self, mut cursor: TelemetryCursor, format: TelemetryFormat) {
        if let Err(reason) = self.stream(&mut cursor, format).await {
            self.abandon(reason, "telemetry");
        }
    }

    async fn run_file(self, file: impl std::io::Read + Send + 'static, what: &'static str) {
        if let Err(reason) = self.stream_file(file).await {
            self.abandon(reason, what);
        }
    }

    fn abandon(&self, reason: &'static str, what: &'static str) {
        // A body still in hyper's hands is ended with its connection; a body hyper
        // already dropped (client gone, or a HEAD request on a connection kept alive)
        // leaves the connection alone.
        if reason != "disconnected"
            && let Some(connection) = &self.connection
        {
            connection.abort();
        }
        self.state.metrics().download_abandoned(reason);
        tracing::info!(
            download.reason = reason,
            download.what = what,
            "download abandoned before its last byte"
        );
    }

    async fn stream_file(
        &self,
        file: impl std::io::Read + Send + 'static,
    ) -> Result<(), &'static str> {
        let mut file = Some(file);
        loop {
            let mut f = file.take().expect("the file comes back with each chunk");
            let (f, chunk) = tokio::task::spawn_blocking(move || {
                let mut buf = vec![0u8; FILE_CHUNK];
                let mut len = 0;
                while len < buf.len() {
                    match f.read(&mut buf[len..]) {
                        Ok(0) => break,
                        Ok(n) => len += n,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(e) => return (f, Err(e)),
                    }
                }
                buf.truncate(len);
                (f, Ok(buf))
            })
            .await
            .map_err(|_| "session")?;
            let chunk = chunk.map_err(|e| {
                tracing::warn!(error = %e, "reading a download's scratch file");
                "session"
            })?;
            if chunk.is_empty() {
                break;
            }
            file = Some(f);
            self.send(Bytes::from(chunk)).await?;
        }
        self.complete.store(true, Ordering::Release);
        match tokio::time::timeout(self.timeout, self.tx.reserve_many(QUEUED_PIECES)).await {
            Ok(Ok(_)) => Ok(()),
            Ok(Err(_)) => Err("disconnected"),
            Err(_) => Err("stalled"),
        }
    }

    /// Sends the whole body; the reason when it could not.
    async fn stream(
        &self,
        cursor: &mut TelemetryCursor,
        format: TelemetryFormat,
    ) -> Result<(), &'static str> {
        let head = match format {
            TelemetryFormat::Json => Bytes::from_static(b"{\"telemetry\":["),
            TelemetryFormat::Csv => {
                Bytes::from(format!("{}\n", crate::telemetry_csv::telemetry_header()))
            }
        };
        self.send(head).await?;
        let mut first = true;
        loop {
            let rows = match cursor.next_rows().await {
                Ok(Some(rows)) if rows.is_empty() => continue,
                Ok(Some(rows)) => rows,
                Ok(None) => break,
                Err(SessionError::Conflict(message)) => {
                    tracing::warn!(%message, "telemetry download cut short");
                    return Err("evicted");
                }
                Err(_) => return Err("session"),
            };
            let leading_comma = !first;
            first = false;
            // Encoding is most of a download's CPU: off the workers that serve requests.
            let piece = tokio::task::spawn_blocking(move || encode(&rows, format, leading_comma))
                .await
                .map_err(|_| "session")?;
            self.send(piece).await?;
        }
        if format == TelemetryFormat::Json {
            self.send(Bytes::from_static(b"]}")).await?;
        }
        self.complete.store(true, Ordering::Release);
        // The tail too must be read within the timeout: waits until the channel is empty.
        match tokio::time::timeout(self.timeout, self.tx.reserve_many(QUEUED_PIECES)).await {
            Ok(Ok(_)) => Ok(()),
            Ok(Err(_)) => Err("disconnected"),
            Err(_) => Err("stalled"),
        }
    }

    /// Queues `bytes`, waiting at most the write timeout for the client to take earlier ones.
    async fn send(&self, bytes: Bytes) -> Result<(), &'static str> {
        match tokio::time::timeout(self.timeout, self.tx.send(bytes)).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(_)) => Err("disconnected"),
            Err(_) => Err("stalled"),
        }
    }
}

/// `rows` as the whole-body encoding has them: JSON array elements (after a comma unless
/// they open the array), or CSV lines.
fn encode(rows: &[VehicleState], format: TelemetryFormat, leading_comma: bool) -> Bytes {
    let mut out = Vec::with_capacity(rows.len() * 1600);
    match format {
        TelemetryFormat::Json => {
            for (i, row) in rows.iter().enumerate() {
                if leading_comma || i > 0 {
                    out.push(b',');
                }
                serde_json::to_writer(&mut out, row).expect("a telemetry row serialises");
            }
        }
        TelemetryFormat::Csv => {
            crate::telemetry_csv::write_telemetry_csv_rows(&mut out, rows.iter())
                .expect("writing to memory cannot fail");
        }
    }
    Bytes::from(out)
}

//! The handle callers hold on a session: commands over a bounded queue with oneshot
//! replies, the latest snapshot and status over `watch`, events over a small `broadcast`,
//! trigger instants from a bounded log read by sequence number, and the subscriber count.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use tokio::sync::{broadcast, oneshot, watch};
use tokio_util::sync::CancellationToken;
use uuid::Uuid;

use super::controller::{ControllerLink, ControllerReply};
use super::types::{
    AssignmentOutcome, ControlAction, EventLog, InjectOutcome, PacketLog, Replay, SessionError,
    SessionInfo, TriggerBatch, TriggerRecord,
};
use crate::core::formation::Tree;
use crate::core::scenario::Event;
use crate::core::sim::{LogEntry, Reconfiguration, Snapshot, Summary, VehicleState};

/// Capacity of each session's trigger log.
pub(super) const TRIGGER_LOG_CAP: usize = 65_536;

#[derive(Debug, Default)]
pub(super) struct TriggerLog {
    records: VecDeque<TriggerRecord>,
    next_seq: u64,
}

impl TriggerLog {
    pub(super) fn push(&mut self, step: u64, t: f64, vehicle: u32, channels: [bool; 6]) {
        if self.records.len() == TRIGGER_LOG_CAP {
            self.records.pop_front();
        }
        self.records.push_back(TriggerRecord {
            seq: self.next_seq,
            step,
            t,
            vehicle,
            channels,
        });
        self.next_seq += 1;
    }

    fn since(&self, after_seq: u64) -> TriggerBatch {
        let first = self.records.front().map_or(self.next_seq, |r| r.seq);
        let lost = first.saturating_sub(after_seq);
        let start = after_seq.max(first);
        let skip = (start - first) as usize;
        TriggerBatch {
            records: self.records.iter().skip(skip).copied().collect(),
            next_seq: self.next_seq,
            lost,
        }
    }
}

pub(super) type Reply<T> = oneshot::Sender<Result<T, SessionError>>;

pub(super) enum Command {
    Control(ControlAction, Reply<SessionInfo>),
    Inject(Event, Option<f64>, Reply<InjectOutcome>),
    Snapshot(Reply<Snapshot>),
    Summary(Reply<Summary>),
    Telemetry(TelemetryQuery, Reply<Vec<VehicleState>>),
    TelemetryPiece(TelemetryRead, Reply<TelemetryPiece>),
    Events(Reply<EventLog>),
    Packets(Option<f64>, Reply<Option<PacketLog>>),
    Export(Reply<Replay>),
    Topology(Reply<Tree>),
    Recompute(Reply<Reconfiguration>),
    Assignment(Vec<[f64; 3]>, bool, Reply<AssignmentOutcome>),
    ControllerAttach(Reply<ControllerLink>),
    ControllerReply(u64, ControllerReply),
    ControllerDetach(u64),
}

#[derive(Debug, Clone)]
pub(super) struct TelemetryQuery {
    pub(super) from: Option<f64>,
    pub(super) to: Option<f64>,
    pub(super) every: u32,
    pub(super) vehicles: Option<Vec<u32>>,
}

/// Rows of one [`TelemetryCursor::next_rows`] at most: small enough that the session is
/// held for well under a millisecond and a download in flight holds about a megabyte (four
/// pieces of about 250 kB as JSON); 512 doubled the memory of four downloads at once.
pub const TELEMETRY_PIECE_ROWS: usize = 128;
/// Rows one piece looks at at most, so a narrow filter (one vehicle of hundreds) never
/// holds the session for a scan of everything kept.
pub(super) const TELEMETRY_SCAN_ROWS: usize = 32_768;

/// A request for the next piece of a download: the query, and the rows left of its cut as
/// run-long row indices `[next, end)`; `None` opens the download and takes the cut.
pub(super) struct TelemetryRead {
    pub(super) query: Arc<TelemetryQuery>,
    pub(super) range: Option<(u64, u64)>,
}

/// One piece of a download: matching rows, and the run-long indices left to look at.
pub(super) struct TelemetryPiece {
    pub(super) rows: Vec<VehicleState>,
    pub(super) next: u64,
    pub(super) end: u64,
    /// On opening: the time of the cut's last row kept (None when the cut is empty).
    pub(super) last_t: Option<f64>,
}

/// Counts one download in flight while alive: a session being stopped keeps answering the
/// downloads already begun (the shutdown drain lets them finish).
struct DownloadGuard {
    count: Arc<AtomicUsize>,
}

impl Drop for DownloadGuard {
    fn drop(&mut self) {
        self.count.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A telemetry download under way: the rows of the cut taken when it was opened, read from
/// the session a piece at a time.
pub struct TelemetryCursor {
    handle: SessionHandle,
    query: Arc<TelemetryQuery>,
    next: u64,
    end: u64,
    last_t: Option<f64>,
    _guard: DownloadGuard,
}

impl TelemetryCursor {
    /// The simulated time of the last row kept in the cut (before any filter), if any:
    /// what a recording cuts its event log at.
    pub fn last_time(&self) -> Option<f64> {
        self.last_t
    }

    /// The next matching rows (at most [`TELEMETRY_PIECE_ROWS`], possibly none while a
    /// narrow filter skips rows), or `None` once the cut is read. `Evicted` when the session,
    /// running on, dropped rows of the cut before they were read.
    pub async fn next_rows(&mut self) -> Result<Option<Vec<VehicleState>>, SessionError> {
        if self.next >= self.end {
            return Ok(None);
        }
        // A download must not fail because other callers filled the queue for a moment.
        let mut tries = 0;
        let piece = loop {
            let read = TelemetryRead {
                query: self.query.clone(),
                range: Some((self.next, self.end)),
            };
            match self.handle.ask(|r| Command::TelemetryPiece(read, r)).await {
                Err(SessionError::Busy) if tries < BUSY_RETRIES => {
                    tries += 1;
                    tokio::time::sleep(BUSY_RETRY_PAUSE).await;
                }
                other => break other?,
            }
        };
        self.next = piece.next;
        self.end = piece.end;
        Ok(Some(piece.rows))
    }
}

/// Retries of a download's piece while the session's queue is full (about a second).
const BUSY_RETRIES: u32 = 100;
const BUSY_RETRY_PAUSE: std::time::Duration = std::time::Duration::from_millis(10);

/// Commands queued per session before callers get `Busy`.
pub(super) const COMMAND_QUEUE: usize = 64;
/// Events buffered per subscriber before it lags.
pub(super) const EVENT_BUFFER: usize = 256;

/// A cheap, cloneable reference to a running session.
#[derive(Clone)]
pub struct SessionHandle {
    pub(super) id: Uuid,
    pub(super) commands: std::sync::mpsc::SyncSender<Command>,
    pub(super) info: watch::Receiver<SessionInfo>,
    pub(super) snapshot: watch::Receiver<Arc<Snapshot>>,
    pub(super) events: broadcast::Sender<Arc<LogEntry>>,
    pub(super) triggers: Arc<Mutex<TriggerLog>>,
    pub(super) subscribers: Arc<AtomicUsize>,
    pub(super) downloads: Arc<AtomicUsize>,
    pub(super) max_subscribers: usize,
    pub(super) cancel: CancellationToken,
    /// False while a session recovered from the store replays to where it was.
    pub(super) rebuilt: watch::Receiver<bool>,
}

/// Counts one WebSocket subscriber while alive.
pub struct SubscriberGuard {
    pub(super) count: Arc<AtomicUsize>,
}

impl Drop for SubscriberGuard {
    fn drop(&mut self) {
        self.count.fetch_sub(1, Ordering::AcqRel);
    }
}

impl SessionHandle {
    /// Session id.
    pub fn id(&self) -> Uuid {
        self.id
    }

    /// Waits (at most `within`) until the session stands where it was: at once for a
    /// session created here, after its replay for one recovered from the store.
    pub async fn wait_rebuilt(&self, within: std::time::Duration) -> Result<(), SessionError> {
        let mut rebuilt = self.rebuilt.clone();
        match tokio::time::timeout(within, rebuilt.wait_for(|done| *done)).await {
            Ok(Ok(_)) => Ok(()),
            Ok(Err(_)) => Err(SessionError::Gone),
            Err(_) => {
                let info = self.info();
                Err(SessionError::Rebuilding(format!(
                    "the session is being rebuilt from the store by replaying its {} samples; \
                     retry shortly",
                    info.step
                )))
            }
        }
    }

    /// The latest status (no round trip).
    pub fn info(&self) -> SessionInfo {
        self.info.borrow().clone()
    }

    /// Status changes.
    pub fn status_updates(&self) -> watch::Receiver<SessionInfo> {
        self.info.clone()
    }

    /// The latest snapshot (latest only: slow readers skip frames).
    pub fn snapshots(&self) -> watch::Receiver<Arc<Snapshot>> {
        self.snapshot.clone()
    }

    /// The snapshot last published, without a round trip to the actor: exact while the
    /// session is not running, and at most one publish period (16 ms) plus one stepping
    /// slice behind while it runs. Reads never wait for a busy simulation thread.
    pub fn latest_snapshot(&self) -> Arc<Snapshot> {
        self.snapshot.borrow().clone()
    }

    /// Applied events and reconfigurations as they happen.
    pub fn subscribe_events(&self) -> broadcast::Receiver<Arc<LogEntry>> {
        self.events.subscribe()
    }

    /// Trigger instants with `seq >= after_seq`.
    pub fn triggers_since(&self, after_seq: u64) -> TriggerBatch {
        self.triggers
            .lock()
            .expect("trigger log lock")
            .since(after_seq)
    }

    /// Registers a WebSocket subscriber (fails at the limit).
    pub fn subscribe(&self) -> Result<SubscriberGuard, SessionError> {
        let prev = self.subscribers.fetch_add(1, Ordering::AcqRel);
        if prev >= self.max_subscribers {
            self.subscribers.fetch_sub(1, Ordering::AcqRel);
            return Err(SessionError::LimitReached(format!(
                "at most {} subscribers per session",
                self.max_subscribers
            )));
        }
        Ok(SubscriberGuard {
            count: self.subscribers.clone(),
        })
    }

    /// Telemetry downloads in flight now.
    pub fn downloads_in_flight(&self) -> usize {
        self.downloads.load(Ordering::Acquire)
    }

    /// Subscribers connected now.
    pub fn subscriber_count(&self) -> usize {
        self.subscribers.load(Ordering::Acquire)
    }

    async fn ask<T>(&self, make: impl FnOnce(Reply<T>) -> Command) -> Result<T, SessionError> {
        let (tx, rx) = oneshot::channel();
        self.commands.try_send(make(tx)).map_err(|e| match e {
            std::sync::mpsc::TrySendError::Full(_) => SessionError::Busy,
            std::sync::mpsc::TrySendError::Disconnected(_) => SessionError::Gone,
        })?;
        rx.await.map_err(|_| SessionError::Gone)?
    }

    /// Takes the session's controller lease (409 while another client holds it, or when the
    /// session has no external follower or has ended).
    pub async fn attach_controller(&self) -> Result<ControllerLink, SessionError> {
        self.ask(Command::ControllerAttach).await
    }

    /// Hands a controller's decoded reply to the session; a refusal comes back as a frame on
    /// the lease. `Busy` when the session's queue is full.
    pub fn controller_reply(&self, lease: u64, reply: ControllerReply) -> Result<(), SessionError> {
        self.commands
            .try_send(Command::ControllerReply(lease, reply))
            .map_err(|e| match e {
                std::sync::mpsc::TrySendError::Full(_) => SessionError::Busy,
                std::sync::mpsc::TrySendError::Disconnected(_) => SessionError::Gone,
            })
    }

    /// Ends a controller lease (its socket closed); best effort, the session also notices.
    pub fn detach_controller(&self, lease: u64) {
        let _ = self.commands.try_send(Command::ControllerDetach(lease));
    }

    /// Start, pause, resume, step, run until, or change speed.
    pub async fn control(&self, action: ControlAction) -> Result<SessionInfo, SessionError> {
        self.ask(|r| Command::Control(action, r)).await
    }

    /// Injects an event now (`at = None`) or at a future simulated time.
    pub async fn inject(
        &self,
        event: Event,
        at: Option<f64>,
    ) -> Result<InjectOutcome, SessionError> {
        self.ask(|r| Command::Inject(event, at, r)).await
    }

    /// The current snapshot, fresh from the simulation.
    pub async fn snapshot(&self) -> Result<Snapshot, SessionError> {
        self.ask(Command::Snapshot).await
    }

    /// The run summary so far.
    pub async fn summary(&self) -> Result<Summary, SessionError> {
        self.ask(Command::Summary).await
    }

    /// Telemetry rows with `from <= t <= to`, every `every`-th sample, for `vehicles` (all when None).
    pub async fn telemetry(
        &self,
        from: Option<f64>,
        to: Option<f64>,
        every: u32,
        vehicles: Option<Vec<u32>>,
    ) -> Result<Vec<VehicleState>, SessionError> {
        let q = TelemetryQuery {
            from,
            to,
            every: every.max(1),
            vehicles,
        };
        self.ask(|r| Command::Telemetry(q, r)).await
    }

    /// Opens a download of the rows [`SessionHandle::telemetry`] would give now: the cut is
    /// the rows kept at this moment, up to the last sample recorded; rows the session
    /// records later are not part of it.
    pub async fn telemetry_cursor(
        &self,
        from: Option<f64>,
        to: Option<f64>,
        every: u32,
        vehicles: Option<Vec<u32>>,
    ) -> Result<TelemetryCursor, SessionError> {
        let query = Arc::new(TelemetryQuery {
            from,
            to,
            every: every.max(1),
            vehicles,
        });
        // Counted before the cut is taken, so a stop arriving in between still waits for it.
        self.downloads.fetch_add(1, Ordering::AcqRel);
        let guard = DownloadGuard {
            count: self.downloads.clone(),
        };
        let read = TelemetryRead {
            query: query.clone(),
            range: None,
        };
        let piece = self.ask(|r| Command::TelemetryPiece(read, r)).await?;
        Ok(TelemetryCursor {
            handle: self.clone(),
            query,
            next: piece.next,
            end: piece.end,
            last_t: piece.last_t,
            _guard: guard,
        })
    }

    /// The event log and the pending events.
    pub async fn events(&self) -> Result<EventLog, SessionError> {
        self.ask(Command::Events).await
    }

    /// The acoustic channel's kept packets resolved by `until` (all when `None`), s; `None`
    /// on the ideal channel.
    pub async fn packets(&self, until: Option<f64>) -> Result<Option<PacketLog>, SessionError> {
        self.ask(|r| Command::Packets(until, r)).await
    }

    /// Scenario + injected events: POST it back as a replay to rerun the session bit for bit.
    pub async fn export(&self) -> Result<Replay, SessionError> {
        self.ask(Command::Export).await
    }

    /// The current communication tree.
    pub async fn topology(&self) -> Result<Tree, SessionError> {
        self.ask(Command::Topology).await
    }

    /// Reruns Prim on the current geometry and applies it.
    pub async fn recompute_topology(&self) -> Result<Reconfiguration, SessionError> {
        self.ask(Command::Recompute).await
    }

    /// Hungarian over the followers in communication and `slots`; applied as a formation change when `apply`.
    pub async fn assignment(
        &self,
        slots: Vec<[f64; 3]>,
        apply: bool,
    ) -> Result<AssignmentOutcome, SessionError> {
        self.ask(|r| Command::Assignment(slots, apply, r)).await
    }

    pub(super) fn stop(&self) {
        self.cancel.cancel();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trigger_log_reports_what_was_lost() {
        let mut log = TriggerLog::default();
        for i in 0..(TRIGGER_LOG_CAP as u64 + 10) {
            log.push(i, i as f64 * 0.01, 1, [true; 6]);
        }
        let b = log.since(0);
        assert_eq!(b.lost, 10);
        assert_eq!(b.records.len(), TRIGGER_LOG_CAP);
        assert_eq!(b.records[0].seq, 10);
        let b2 = log.since(b.next_seq);
        assert!(b2.records.is_empty());
        assert_eq!(b2.lost, 0);
        let b3 = log.since(b.next_seq - 3);
        assert_eq!(b3.records.len(), 3);
    }
}

//! The session actor: one thread that owns the simulation, answers commands, steps the run
//! at its pace and publishes snapshots, status, events and trigger instants. The thread is
//! its own (not the runtime's blocking pool) and runs below the runtime's priority, so that
//! simulations soak up spare CPU but never delay a request or a socket write.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::{broadcast, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use uuid::Uuid;

use super::controller::{ControllerPort, Gate, journal};
use super::handle::{
    COMMAND_QUEUE, Command, EVENT_BUFFER, SessionHandle, TELEMETRY_PIECE_ROWS, TELEMETRY_SCAN_ROWS,
    TelemetryPiece, TelemetryQuery, TelemetryRead, TriggerLog,
};
use super::spill::Spill;
use super::store::{Store, StoreError};
use super::types::{
    AssignmentOutcome, ControlAction, EventLog, InjectOutcome, PacketLog, Replay, RunMode,
    SessionError, SessionInfo, SessionState, check_followers,
};
use crate::core::error::SimError;
use crate::core::scenario::{Event, ScheduledEvent, event_sample, validate_slots};
use crate::core::sim::{LogEntry, SimStatus, Simulation};

/// Wall time between snapshot publications while running.
const PUBLISH_EVERY: Duration = Duration::from_millis(16);
/// Longest stretch of stepping before the actor looks at its queue again.
const SLICE: Duration = Duration::from_millis(5);
/// Idle wait (cancellation is noticed within this).
const IDLE: Duration = Duration::from_millis(50);
/// Wall time between progress records of a running session in the store.
const PROGRESS_EVERY: Duration = Duration::from_secs(1);
/// Nice value of a real-time session's thread: below the runtime's I/O threads (0), above
/// fast sessions, so paced runs keep their deadlines while fast runs take what is left.
pub const REALTIME_NICE: i32 = 5;
/// Nice value of a fast session's thread: throughput work, served last.
pub const FAST_NICE: i32 = 10;

struct Actor {
    id: Uuid,
    sim: Simulation,
    mode: RunMode,
    state: SessionState,
    /// Pause when the step index reaches this (step / run_until).
    stop_at: Option<u64>,
    /// Realtime pacing anchor: (wall instant, step index) when the pace last (re)started.
    anchor: Option<(Instant, u64)>,
    /// Wall time spent stepping, s (for the summary).
    busy_s: f64,
    /// (wall, simulated time) samples over the last second, for the achieved realtime factor.
    rtf_window: std::collections::VecDeque<(Instant, f64)>,
    last_publish: Instant,
    info_tx: watch::Sender<SessionInfo>,
    snapshot_tx: watch::Sender<Arc<crate::core::sim::Snapshot>>,
    events_tx: broadcast::Sender<Arc<crate::core::sim::LogEntry>>,
    triggers: Arc<Mutex<TriggerLog>>,
    /// What drove a failed run, as far as the log tells (the last event applied before it).
    failure_cause: Option<String>,
    /// Telemetry downloads in flight (see [`Actor::run`]).
    downloads: Arc<AtomicUsize>,
    /// Where accepted events and moves are recorded (none for an ephemeral server, and none
    /// while a recovered session replays what the store already holds).
    store: Option<Arc<Store>>,
    last_progress: Instant,
    /// Whether the store lacks the session's latest status because a write failed (a full
    /// disk): retried at the progress pace until it takes, so that a session that paused or
    /// ended meanwhile is recorded so once there is room. Failures are logged once a stretch.
    unrecorded: bool,
    /// Set once the session stands where it was (at once, or after a recovery's replay).
    rebuilt_tx: watch::Sender<bool>,
    /// Where rows that leave the in-memory window go (with a store); None = they are lost.
    spill: Option<Spill>,
    /// The external controller's lease and protocol (sessions with an external follower).
    port: Option<ControllerPort>,
    /// Waiting at a control instant: until this instant (None: until a command comes).
    controller_wait: Option<Option<Instant>>,
}

/// How a session starts: fresh, or rebuilt from the store by replaying to where it was.
pub(super) struct Setup {
    pub(super) id: Uuid,
    pub(super) mode: RunMode,
    pub(super) autostart: bool,
    pub(super) max_subscribers: usize,
    pub(super) store: Option<Arc<Store>>,
    pub(super) resume: Option<Resume>,
    /// Scratch space for rows beyond the in-memory window; None drops them.
    pub(super) spill_dir: Option<std::path::PathBuf>,
}

/// A recovered session's place: replay to `target`, then stand as the store recorded it.
pub(super) struct Resume {
    /// The sample to replay to.
    pub(super) target: u64,
    /// The status last recorded (shown until the replay is done).
    pub(super) info: SessionInfo,
    /// Wall time the session had spent stepping, s.
    pub(super) busy_s: f64,
    /// Run on after the replay (a session recorded running, under `--resume-running`).
    pub(super) run_after: bool,
    /// An ended session's summary and event log as stored (JSON), to check the replay by.
    pub(super) stored_results: Option<(String, String)>,
}

/// The numerical failure says what broke; the log says what changed last before it, which
/// is what a client can act on (an event it injected, a scheduled fault).
fn last_event_before_failure(log: &[crate::core::sim::LogEntry]) -> Option<String> {
    let entry = log.iter().rev().find(|e| e.event.is_some())?;
    let event = entry.event.as_ref()?;
    let target = event
        .vehicle()
        .map(|v| format!(" on vehicle {v}"))
        .unwrap_or_default();
    let origin = if entry.injected {
        "injected"
    } else {
        "from the scenario"
    };
    Some(format!(
        "the last event applied before it: {}{target} at t = {} s ({origin})",
        event.kind(),
        entry.t
    ))
}

pub(super) fn spawn(
    setup: Setup,
    sim: Simulation,
    cancel: CancellationToken,
    tracker: &TaskTracker,
) -> Result<SessionHandle, SessionError> {
    let Setup {
        id,
        mode,
        autostart,
        max_subscribers,
        store,
        resume,
        spill_dir,
    } = setup;
    let (cmd_tx, cmd_rx) = std::sync::mpsc::sync_channel(COMMAND_QUEUE);
    // A recovered session shows its recorded status from the first moment; the replay
    // publishes the rebuilt one when it is done.
    let first_info = match &resume {
        Some(r) => r.info.clone(),
        None => placeholder_info(id, &sim, mode),
    };
    let mut sim = sim;
    let spill = spill_dir.and_then(|dir| match Spill::create(&dir) {
        Ok(spill) => {
            sim.keep_evicted_rows(true);
            Some(spill)
        }
        Err(e) => {
            tracing::warn!(session.id = %id, error = %e, "no scratch space: rows beyond the window will be dropped");
            None
        }
    });
    let mut actor = Actor {
        id,
        mode,
        state: SessionState::Created,
        stop_at: None,
        anchor: None,
        busy_s: 0.0,
        rtf_window: Default::default(),
        last_publish: Instant::now(),
        info_tx: watch::channel(first_info).0,
        snapshot_tx: watch::channel(Arc::new(sim.snapshot())).0,
        events_tx: broadcast::channel(EVENT_BUFFER).0,
        triggers: Arc::new(Mutex::new(TriggerLog::default())),
        failure_cause: None,
        downloads: Arc::new(AtomicUsize::new(0)),
        store: if resume.is_some() {
            None
        } else {
            store.clone()
        },
        last_progress: Instant::now(),
        unrecorded: false,
        rebuilt_tx: watch::channel(resume.is_none()).0,
        spill,
        port: ControllerPort::new(&sim),
        controller_wait: None,
        sim,
    };
    if resume.is_none() {
        actor.publish_info();
    }
    let handle = SessionHandle {
        id,
        commands: cmd_tx,
        info: actor.info_tx.subscribe(),
        snapshot: actor.snapshot_tx.subscribe(),
        events: actor.events_tx.clone(),
        triggers: actor.triggers.clone(),
        subscribers: Arc::new(AtomicUsize::new(0)),
        downloads: actor.downloads.clone(),
        max_subscribers,
        cancel: cancel.clone(),
        rebuilt: actor.rebuilt_tx.subscribe(),
    };
    if autostart {
        actor.set_running();
    }
    let nice = match mode {
        RunMode::Realtime { .. } => REALTIME_NICE,
        RunMode::Fast => FAST_NICE,
    };
    // The tracker waits on `done` so a graceful shutdown still waits for every session; the
    // sender drops when the thread ends, however it ends.
    let (done_tx, done_rx) = tokio::sync::oneshot::channel::<()>();
    std::thread::Builder::new()
        // Linux keeps 15 bytes of a thread name: `sim-` and the id's first 8 hex digits fit.
        .name(format!("sim-{}", &id.simple().to_string()[..8]))
        .spawn(move || {
            let _done = done_tx;
            lower_thread_priority(nice);
            // The store is handed on or dropped here, inside the body: what the closure
            // still held would drop only after `_done` told the tracker the session ended,
            // and a restart on the same data directory would find the store still open.
            match resume {
                Some(resume) => actor.catch_up(resume, store),
                None => drop(store),
            }
            actor.run(cmd_rx, cancel);
        })
        .map_err(|e| SessionError::LimitReached(format!("cannot start a session thread: {e}")))?;
    tracker.spawn(async move {
        let _ = done_rx.await;
    });
    Ok(handle)
}

/// Sets the calling thread's nice value (Linux: nice is per thread, and `who = 0` names the
/// caller). Raising it needs no privilege; failure only costs responsiveness, so it is logged.
#[cfg(target_os = "linux")]
pub(super) fn lower_thread_priority(nice: i32) {
    // SAFETY: setpriority reads only its integer arguments.
    let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) };
    if rc != 0 {
        tracing::debug!(nice, error = %std::io::Error::last_os_error(), "could not lower the session thread's priority");
    }
}

/// Elsewhere the session threads keep the default priority.
#[cfg(not(target_os = "linux"))]
pub(super) fn lower_thread_priority(_nice: i32) {}

/// What a session shows before its actor first publishes.
pub(super) fn placeholder_info(id: Uuid, sim: &Simulation, mode: RunMode) -> SessionInfo {
    SessionInfo {
        id,
        state: SessionState::Created,
        scenario: sim.scenario().name.clone(),
        seed: sim.scenario().seed,
        mode,
        t: 0.0,
        step: 0,
        total_steps: sim.total_steps(),
        controller: ControllerPort::new(sim).map(|p| p.info()),
        progress: 0.0,
        realtime_factor: None,
        failure_reason: None,
    }
}

fn forward_log(events_tx: &broadcast::Sender<Arc<LogEntry>>, entries: &[LogEntry]) {
    for e in entries {
        // No receivers is fine: nobody is subscribed.
        let _ = events_tx.send(Arc::new(e.clone()));
    }
}

/// Rows one piece reads from the spill at most (about 2.9 MB of records).
const SPILL_SCAN_ROWS: u64 = 4096;

/// The first index in `lo..hi` where `before` is false (`before` true on a prefix).
fn partition(
    mut lo: u64,
    mut hi: u64,
    mut before: impl FnMut(u64) -> Result<bool, SessionError>,
) -> Result<u64, SessionError> {
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if before(mid)? {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    Ok(lo)
}

fn spill_read_failed(e: std::io::Error) -> SessionError {
    SessionError::Storage(format!(
        "rows beyond the session's in-memory window cannot be read back from the data directory ({e})"
    ))
}

/// Whether row `r` is in the answer to `q` (`ts`: the sample time).
fn telemetry_row_matches(q: &TelemetryQuery, ts: f64, r: &crate::core::sim::VehicleState) -> bool {
    q.from.is_none_or(|f| r.t >= f - 1e-12)
        && q.to.is_none_or(|t| r.t <= t + 1e-12)
        && ((r.t / ts).round() as u64).is_multiple_of(q.every as u64)
        && q.vehicles.as_ref().is_none_or(|v| v.contains(&r.vehicle))
}

fn conflict(msg: impl Into<String>) -> SessionError {
    SessionError::Conflict(msg.into())
}

impl Actor {
    fn run(mut self, rx: Receiver<Command>, cancel: CancellationToken) {
        tracing::debug!(session.id = %self.id, "session actor started");
        loop {
            // A stopped session no longer steps or takes commands, but it answers the
            // downloads already begun until they end: the shutdown drain lets in-flight
            // downloads finish (and its deadline drops their connections, which ends them).
            let stopping = cancel.is_cancelled();
            if stopping && self.downloads.load(Ordering::Acquire) == 0 {
                break;
            }
            let wait = if stopping { IDLE } else { self.wait_time() };
            match rx.recv_timeout(wait) {
                Ok(cmd) => self.handle_or_refuse(cmd, stopping),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            while let Ok(cmd) = rx.try_recv() {
                self.handle_or_refuse(cmd, stopping);
            }
            if stopping {
                continue;
            }
            if self.state == SessionState::Running {
                self.advance();
            }
            if self.last_publish.elapsed() >= PUBLISH_EVERY {
                self.publish();
            }
            if self.last_progress.elapsed() >= PROGRESS_EVERY {
                match self.state {
                    SessionState::Running => self.record_progress(),
                    SessionState::Finished | SessionState::Failed if self.unrecorded => {
                        self.record_end();
                    }
                    _ if self.unrecorded => self.record_state(),
                    _ => {}
                }
            }
        }
        tracing::debug!(session.id = %self.id, "session actor stopped");
    }

    /// Rebuilds a recovered session: replays the scenario and journal (already scheduled)
    /// to the recorded sample, then stands as recorded — ended, paused, or running on.
    /// Commands wait in the queue meanwhile. The replay records nothing: the store holds it.
    fn catch_up(&mut self, resume: Resume, store: Option<Arc<Store>>) {
        let started = Instant::now();
        self.busy_s = resume.busy_s;
        while self.sim.step_index() < resume.target && self.step_once() {}
        self.store = store;
        let recorded = resume.info.state;
        if self.sim.is_done() {
            let before = self.store.take();
            self.end();
            // An ended session's results are in the store already; one that ends only now
            // (its last samples ran after the last progress record) is recorded here.
            self.store = before;
            if !matches!(recorded, SessionState::Finished | SessionState::Failed) {
                self.record_end();
            }
            if let Some(stored) = &resume.stored_results
                && *stored != self.results_json()
            {
                // Deterministic replay makes this impossible unless the engine changed
                // between the run and now (an upgrade): the results served are the new ones.
                tracing::error!(
                    session.id = %self.id,
                    "the replayed results differ from the stored ones: this build computes \
                     the session differently from the one that ran it"
                );
            }
        } else if resume.run_after {
            self.set_running();
        } else {
            self.state = if recorded == SessionState::Created && self.sim.step_index() == 0 {
                SessionState::Created
            } else {
                SessionState::Paused
            };
            self.publish();
            if self.state != recorded {
                self.record_state();
            }
        }
        self.rebuilt_tx.send_replace(true);
        tracing::info!(
            session.id = %self.id,
            session.step = self.sim.step_index(),
            session.state = self.state.as_str(),
            replay.s = started.elapsed().as_secs_f64(),
            "session recovered"
        );
    }

    /// Records the status after a move a client is answered for. A failure is logged, not
    /// answered: the move happened, and it is recorded later (see `unrecorded`); a session
    /// recovered before that comes back at its last record.
    fn record_state(&mut self) {
        let Some(store) = &self.store else { return };
        let r = store.record_state(&self.info_tx.borrow(), self.busy_s);
        self.recorded(r, "session status not recorded");
    }

    /// Queues the running session's progress; after a status the store could not take,
    /// records it synchronously instead, until one is taken.
    fn record_progress(&mut self) {
        let Some(store) = &self.store else {
            self.last_progress = Instant::now();
            return;
        };
        if self.unrecorded {
            let r = store.record_state(&self.info_tx.borrow(), self.busy_s);
            self.recorded(r, "session status not recorded");
        } else {
            store.queue_progress(&self.info_tx.borrow(), self.busy_s);
            self.last_progress = Instant::now();
        }
    }

    /// Notes the outcome of a status record: the next retry or progress record is due a
    /// pace from now, and a stretch of failures is logged once.
    fn recorded(&mut self, r: Result<(), StoreError>, failure: &'static str) {
        self.last_progress = Instant::now();
        match r {
            Ok(()) => {
                if self.unrecorded {
                    tracing::info!(session.id = %self.id, "session status recorded again");
                }
                self.unrecorded = false;
            }
            Err(e) => {
                if !self.unrecorded {
                    tracing::warn!(session.id = %self.id, error = %e, "{failure}");
                }
                self.unrecorded = true;
            }
        }
    }

    /// The summary (with its wall time) and the event log, as the store keeps them.
    fn results_json(&self) -> (String, String) {
        let mut summary = self.sim.summary();
        summary.wall_time_s = Some(self.busy_s);
        let events = EventLog {
            applied: self.sim.event_log().to_vec(),
            pending: self.sim.pending_events(),
        };
        (
            serde_json::to_string(&summary).expect("a summary serializes"),
            serde_json::to_string(&events).expect("an event log serializes"),
        )
    }

    fn record_end(&mut self) {
        let Some(store) = self.store.clone() else {
            return;
        };
        let (summary, events) = self.results_json();
        let r = store.record_end(&self.info_tx.borrow(), self.busy_s, &summary, &events);
        self.recorded(r, "session results not recorded");
    }

    /// Journals an accepted event before it takes effect; when the store cannot take it,
    /// nothing changes, a running session pauses (its next events could not be kept
    /// either), and the client hears why.
    fn journal(&mut self, step: u64, event: &Event) -> Result<(), SessionError> {
        let Some(store) = &self.store else {
            return Ok(());
        };
        match store.append_event(self.id, self.sim.step_index(), step, event) {
            Ok(()) => Ok(()),
            Err(e) => {
                tracing::warn!(session.id = %self.id, error = %e, "event refused: the store cannot record it");
                if self.state == SessionState::Running {
                    self.pause();
                }
                Err(SessionError::Storage(e.to_string()))
            }
        }
    }

    /// How long to block on the queue: zero while there is work to catch up on.
    /// A fast session with an external follower waits for each reply; a paced one does not.
    fn lockstep(&self) -> bool {
        self.mode == RunMode::Fast
    }

    fn wait_time(&self) -> Duration {
        if self.state != SessionState::Running {
            return IDLE;
        }
        if let Some(until) = self.controller_wait {
            return until.map_or(IDLE, |d| {
                d.saturating_duration_since(Instant::now()).min(IDLE)
            });
        }
        match (self.mode, self.anchor) {
            (RunMode::Realtime { speed }, Some((start, step0))) => {
                let next = step0
                    .saturating_add(self.target_steps(start, speed))
                    .saturating_add(1);
                let due = (next - step0) as f64 * self.sim.sample_time() / speed;
                let elapsed = start.elapsed().as_secs_f64();
                Duration::from_secs_f64((due - elapsed).clamp(0.0, 0.02))
            }
            _ => Duration::ZERO,
        }
    }

    fn target_steps(&self, start: Instant, speed: f64) -> u64 {
        (start.elapsed().as_secs_f64() * speed / self.sim.sample_time()) as u64
    }

    fn set_running(&mut self) {
        self.state = SessionState::Running;
        self.anchor = Some((Instant::now(), self.sim.step_index()));
        self.rtf_window.clear();
        self.publish_info();
        self.record_state();
    }

    fn pause(&mut self) {
        self.state = SessionState::Paused;
        self.anchor = None;
        self.stop_at = None;
        self.publish();
        self.record_state();
    }

    /// Steps for one slice of wall time (fast) or up to the pace (realtime).
    fn advance(&mut self) {
        let start = Instant::now();
        let limit = match (self.mode, self.anchor) {
            (RunMode::Realtime { speed }, Some((t0, step0))) => {
                step0.saturating_add(self.target_steps(t0, speed))
            }
            _ => u64::MAX,
        };
        self.controller_wait = None;
        let lockstep = self.lockstep();
        let mut journal = journal(self.store.clone(), self.id);
        while self.sim.step_index() < limit && start.elapsed() < SLICE {
            if self.stop_at.is_some_and(|s| self.sim.step_index() >= s) {
                break;
            }
            if let Some(port) = &mut self.port
                && let Gate::Wait(until) = port.gate(&mut self.sim, lockstep, &mut journal)
            {
                self.controller_wait = Some(until);
                break;
            }
            let stepped = Instant::now();
            let running = self.step_once();
            if let Some(port) = &mut self.port {
                port.add_compute(stepped.elapsed());
            }
            if !running {
                break;
            }
        }
        if self.port.as_ref().is_some_and(ControllerPort::is_waiting) {
            // Show the wait at once, so a client polling the status sees why nothing moves.
            if !self
                .info_tx
                .borrow()
                .controller
                .as_ref()
                .is_some_and(|c| c.waiting)
            {
                self.publish_info();
            }
        }
        self.busy_s += start.elapsed().as_secs_f64();
        if self.sim.is_done() {
            self.end();
        } else if self.stop_at.is_some_and(|s| self.sim.step_index() >= s) {
            self.pause();
        }
    }

    /// One sample; records its trigger instants, forwards its log entries and spills the
    /// rows that left the window. False when the run ended.
    fn step_once(&mut self) -> bool {
        let report = self.sim.step();
        if !report.triggers.is_empty() {
            let mut log = self.triggers.lock().expect("trigger log lock");
            for fired in report.triggers {
                log.push(report.step, report.t, fired.vehicle, fired.channels);
            }
        }
        forward_log(&self.events_tx, report.log);
        let running = report.running;
        if let Some(spill) = &mut self.spill {
            let rows = self.sim.take_evicted_rows();
            if !rows.is_empty()
                && let Err(e) = spill.append(&rows)
            {
                // From here on rows beyond the window are lost, as without a store; a
                // download of them says so.
                tracing::warn!(session.id = %self.id, error = %e, "rows beyond the window can no longer be kept on disk");
                self.spill = None;
                self.sim.keep_evicted_rows(false);
            }
        }
        running
    }

    fn end(&mut self) {
        self.state = match self.sim.status() {
            SimStatus::Failed { reason } => {
                self.failure_cause = last_event_before_failure(self.sim.event_log());
                tracing::warn!(session.id = %self.id, %reason, cause = self.failure_cause.as_deref().unwrap_or(""), "session failed");
                SessionState::Failed
            }
            _ => SessionState::Finished,
        };
        self.anchor = None;
        self.stop_at = None;
        self.controller_wait = None;
        self.publish();
        // After the status is published, so a client that reads the session on its end
        // frame sees it ended.
        if let Some(port) = &mut self.port {
            let (state, reason) = match self.sim.status() {
                SimStatus::Failed { reason } => ("failed", Some(reason.clone())),
                _ => ("finished", None),
            };
            port.ended(&self.sim, state, reason);
            self.publish_info();
        }
        self.record_end();
    }

    fn publish(&mut self) {
        self.last_publish = Instant::now();
        self.snapshot_tx.send_replace(Arc::new(self.sim.snapshot()));
        self.publish_info();
    }

    fn publish_info(&mut self) {
        let now = Instant::now();
        let t = self.sim.time();
        let mut rtf = None;
        if self.state == SessionState::Running {
            self.rtf_window.push_back((now, t));
            while self.rtf_window.len() > 2
                && now.duration_since(self.rtf_window[0].0) > Duration::from_secs(1)
            {
                self.rtf_window.pop_front();
            }
            if let (Some((w0, t0)), Some((w1, t1))) =
                (self.rtf_window.front(), self.rtf_window.back())
            {
                let dw = w1.duration_since(*w0).as_secs_f64();
                if dw > 0.05 {
                    rtf = Some((t1 - t0) / dw);
                }
            }
        }
        let total = self.sim.total_steps();
        let info = SessionInfo {
            id: self.id,
            state: self.state,
            scenario: self.sim.scenario().name.clone(),
            seed: self.sim.scenario().seed,
            mode: self.mode,
            t,
            step: self.sim.step_index(),
            total_steps: total,
            progress: self.sim.step_index() as f64 / total.max(1) as f64,
            realtime_factor: rtf.or_else(|| self.info_tx.borrow().realtime_factor),
            failure_reason: match self.sim.status() {
                SimStatus::Failed { reason } => Some(match &self.failure_cause {
                    Some(cause) => format!("{reason}; {cause}"),
                    None => reason.clone(),
                }),
                _ => None,
            },
            controller: self.port.as_ref().map(ControllerPort::info),
        };
        self.info_tx.send_replace(info);
    }

    /// While stopping, only the pieces of downloads already begun are answered; any other
    /// command's reply is dropped, which its caller sees as `Gone`.
    fn handle_or_refuse(&mut self, cmd: Command, stopping: bool) {
        match cmd {
            Command::TelemetryPiece(read, reply) if stopping && read.range.is_some() => {
                let _ = reply.send(self.telemetry_piece(read));
            }
            _ if stopping => {}
            cmd => self.handle(cmd),
        }
    }

    /// Opens a download (takes its cut) or reads its next piece. Row indices are run-long
    /// (`telemetry_dropped` + position), so a piece finds its place however many rows the
    /// `max_rows` bound dropped meanwhile, and knows when it dropped rows of the cut.
    fn telemetry_piece(&mut self, read: TelemetryRead) -> Result<TelemetryPiece, SessionError> {
        let q = &read.query;
        let rows = self.sim.telemetry();
        let dropped = self.sim.telemetry_dropped();
        // Rows before the window are readable when every one of them was spilled.
        let spilled_all = self.spill.as_ref().is_some_and(|s| s.rows() == dropped);
        let readable_from = if spilled_all { 0 } else { dropped };
        let (next, end) = match read.range {
            Some(range) => range,
            // Opening takes the cut only; the rows come with the pieces.
            None => {
                if let Some(ids) = &q.vehicles {
                    let fleet: Vec<u32> = self.sim.follower_ids().collect();
                    check_followers("vehicles", &fleet, ids)?;
                }
                // Rows are in time order: the window's ends are found by bisection over
                // the run-long indices, the same tests as the filter of `Command::Telemetry`.
                let total = dropped + rows.len() as u64;
                let mut time_of = |i: u64| -> Result<f64, SessionError> {
                    if i >= dropped {
                        Ok(rows[(i - dropped) as usize].t)
                    } else {
                        let spill = self.spill.as_mut().expect("readable only when spilled");
                        spill.time_of(i).map_err(spill_read_failed)
                    }
                };
                let first = match q.from {
                    None => readable_from,
                    Some(f) => partition(readable_from, total, |i| Ok(time_of(i)? < f - 1e-12))?,
                };
                let last = match q.to {
                    None => total,
                    Some(t) => partition(readable_from, total, |i| Ok(time_of(i)? <= t + 1e-12))?,
                };
                return Ok(TelemetryPiece {
                    rows: Vec::new(),
                    next: first,
                    end: last.max(first),
                    last_t: rows.back().map(|r| r.t),
                });
            }
        };
        if next < dropped
            && spilled_all
            && let Some(spill) = &mut self.spill
        {
            // From the spill: a smaller scan, since every row is read from disk.
            let stop = end.min(dropped).min(next + SPILL_SCAN_ROWS);
            let ts = self.sim.sample_time();
            let mut piece = Vec::new();
            let mut at = next;
            for r in spill.read(next, stop).map_err(spill_read_failed)? {
                at += 1;
                if telemetry_row_matches(q, ts, &r) {
                    piece.push(r);
                    if piece.len() == TELEMETRY_PIECE_ROWS {
                        break;
                    }
                }
            }
            return Ok(TelemetryPiece {
                rows: piece,
                next: if at >= end { end } else { at },
                end,
                last_t: None,
            });
        }
        if next < dropped {
            return Err(SessionError::Conflict(format!(
                "the session, still running, dropped rows of this download before they were \
                 sent (it keeps the last {} rows); pause it or download a later window",
                self.sim.scenario().telemetry.max_rows
            )));
        }
        let start = (next - dropped) as usize;
        let stop = ((end - dropped) as usize).min(rows.len());
        let mut piece = Vec::with_capacity(TELEMETRY_PIECE_ROWS.min(stop.saturating_sub(start)));
        let mut at = start;
        let scan_end = stop.min(start.saturating_add(TELEMETRY_SCAN_ROWS));
        let ts = self.sim.sample_time();
        while at < scan_end && piece.len() < TELEMETRY_PIECE_ROWS {
            let r = &rows[at];
            at += 1;
            if telemetry_row_matches(q, ts, r) {
                piece.push(r.clone());
            }
        }
        // Past the rows kept (none should be), the cut is over.
        let next = if at >= stop { end } else { dropped + at as u64 };
        Ok(TelemetryPiece {
            rows: piece,
            next,
            end,
            last_t: None,
        })
    }

    fn handle(&mut self, cmd: Command) {
        match cmd {
            Command::TelemetryPiece(read, reply) => {
                let _ = reply.send(self.telemetry_piece(read));
            }
            Command::Control(action, reply) => {
                let r = self.control(action).map(|_| self.info_tx.borrow().clone());
                let _ = reply.send(r);
            }
            Command::Inject(event, at, reply) => {
                let _ = reply.send(self.inject(event, at));
            }
            Command::Snapshot(reply) => {
                let _ = reply.send(Ok(self.sim.snapshot()));
            }
            Command::Summary(reply) => {
                let mut s = self.sim.summary();
                s.wall_time_s = Some(self.busy_s);
                let _ = reply.send(Ok(s));
            }
            Command::Telemetry(q, reply) => {
                if let Some(ids) = &q.vehicles {
                    let fleet: Vec<u32> = self.sim.follower_ids().collect();
                    if let Err(e) = check_followers("vehicles", &fleet, ids) {
                        let _ = reply.send(Err(e));
                        return;
                    }
                }
                let ts = self.sim.sample_time();
                let rows = self
                    .sim
                    .telemetry()
                    .iter()
                    .filter(|r| telemetry_row_matches(&q, ts, r))
                    .cloned()
                    .collect();
                let _ = reply.send(Ok(rows));
            }
            Command::Events(reply) => {
                let _ = reply.send(Ok(EventLog {
                    applied: self.sim.event_log().to_vec(),
                    pending: self.sim.pending_events(),
                }));
            }
            Command::Packets(until, reply) => {
                // Resolution order is by reception end, so the cut is a prefix.
                let log = self.sim.packets().map(|(kept, not_kept)| PacketLog {
                    packets: kept
                        .iter()
                        .take_while(|p| until.is_none_or(|u| p.at <= u))
                        .cloned()
                        .collect(),
                    not_kept,
                });
                let _ = reply.send(Ok(log));
            }
            Command::Export(reply) => {
                let ts = self.sim.sample_time();
                let events = self
                    .sim
                    .event_log()
                    .iter()
                    .filter(|e| e.injected)
                    .filter_map(|e| {
                        e.event.clone().map(|event| ScheduledEvent {
                            at: e.step as f64 * ts,
                            event,
                        })
                    })
                    .collect();
                let _ = reply.send(Ok(Replay {
                    scenario: self.sim.scenario().clone(),
                    events,
                    mode: Some(self.mode),
                    commands: self
                        .sim
                        .has_external()
                        .then(|| self.sim.recorded_commands()),
                }));
            }
            Command::Topology(reply) => {
                let _ = reply.send(Ok(self.sim.tree().clone()));
            }
            Command::Recompute(reply) => {
                let r = self.apply_now(Event::RecomputeTopology {}).map(|_| {
                    self.sim
                        .reconfigurations()
                        .last()
                        .cloned()
                        .expect("recompute logs one")
                });
                let _ = reply.send(r);
            }
            Command::Assignment(slots, apply, reply) => {
                let _ = reply.send(self.assignment(slots, apply));
            }
            Command::ControllerAttach(reply) => {
                let lockstep = self.lockstep();
                let r = match &mut self.port {
                    Some(port) => port.attach(self.id, &self.sim, self.state, lockstep),
                    None => Err(conflict(
                        "this session has no follower under an external controller (give one \"controller\": {\"kind\": \"external\"})",
                    )),
                };
                let _ = reply.send(r);
                self.publish_info();
            }
            Command::ControllerReply(lease, r) => {
                let lockstep = self.lockstep();
                if let Some(port) = &mut self.port {
                    let mut journal = journal(self.store.clone(), self.id);
                    port.reply(lease, r, &mut self.sim, lockstep, &mut journal);
                    if self.sim.is_done() && self.state == SessionState::Running {
                        self.end();
                    }
                }
            }
            Command::ControllerDetach(lease) => {
                if let Some(port) = &mut self.port {
                    port.detach(lease);
                    self.publish_info();
                }
            }
        }
    }

    fn apply_now(&mut self, event: Event) -> Result<Vec<crate::core::sim::LogEntry>, SessionError> {
        if matches!(self.state, SessionState::Finished | SessionState::Failed) {
            return Err(conflict(format!("the session has {}", self.state.as_str())));
        }
        self.sim.scenario().validate_event("event", &event)?;
        self.journal(self.sim.step_index(), &event)?;
        let r = self.sim.apply_now(event);
        if let Ok(entries) = &r {
            forward_log(&self.events_tx, entries);
        }
        if self.sim.is_done() {
            self.end();
        } else {
            self.publish();
        }
        r.map_err(SessionError::Invalid)
    }

    fn inject(&mut self, event: Event, at: Option<f64>) -> Result<InjectOutcome, SessionError> {
        // The event first, so a bad one is refused the same way in every session state.
        self.sim.scenario().validate_event("event", &event)?;
        if matches!(self.state, SessionState::Finished | SessionState::Failed) {
            return Err(conflict(format!("the session has {}", self.state.as_str())));
        }
        let ts = self.sim.sample_time();
        let now = self.sim.step_index();
        let step = match at {
            None => now,
            Some(at) => event_sample("at", at, ts, now, self.sim.total_steps())?,
        };
        if step > now {
            self.journal(step, &event)?;
            self.sim.schedule(at, event)?;
            return Ok(InjectOutcome {
                step,
                at: step as f64 * ts,
                applied: Vec::new(),
            });
        }
        let applied = self.apply_now(event)?;
        Ok(InjectOutcome {
            step: now,
            at: now as f64 * ts,
            applied,
        })
    }

    fn assignment(
        &mut self,
        slots: Vec<[f64; 3]>,
        apply: bool,
    ) -> Result<AssignmentOutcome, SessionError> {
        validate_slots("slots", &slots)?;
        let assignment = self.sim.plan_assignment(&slots)?;
        let applied = if apply {
            self.apply_now(Event::FormationChange { slots })?;
            self.sim.reconfigurations().last().cloned()
        } else {
            None
        };
        Ok(AssignmentOutcome {
            assignment,
            applied,
        })
    }

    fn control(&mut self, action: ControlAction) -> Result<(), SessionError> {
        use SessionState::*;
        action.validate()?;
        let state = self.state;
        let ended = matches!(state, Finished | Failed);
        match action {
            ControlAction::Start {} => match state {
                Created => self.set_running(),
                _ => {
                    return Err(conflict(format!(
                        "start: the session is {}, not created",
                        state.as_str()
                    )));
                }
            },
            ControlAction::Pause {} => match state {
                Running => self.pause(),
                _ => {
                    return Err(conflict(format!(
                        "pause: the session is {}, not running",
                        state.as_str()
                    )));
                }
            },
            ControlAction::Resume {} => match state {
                Paused => self.set_running(),
                _ => {
                    return Err(conflict(format!(
                        "resume: the session is {}, not paused",
                        state.as_str()
                    )));
                }
            },
            ControlAction::Step { steps } => {
                if !matches!(state, Created | Paused) {
                    return Err(conflict(format!(
                        "step: the session is {}; pause it first",
                        state.as_str()
                    )));
                }
                let start = Instant::now();
                for _ in 0..steps {
                    if !self.step_once() {
                        break;
                    }
                }
                self.busy_s += start.elapsed().as_secs_f64();
                if self.sim.is_done() {
                    self.end();
                } else {
                    self.state = Paused;
                    self.publish();
                    self.record_state();
                }
            }
            ControlAction::RunUntil { t } => {
                if ended {
                    return Err(conflict(format!(
                        "run_until: the session has {}",
                        state.as_str()
                    )));
                }
                if !t.is_finite() || t <= self.sim.time() {
                    return Err(SessionError::Invalid(SimError::invalid(
                        "t",
                        format!("must be after the current time {} s", self.sim.time()),
                    )));
                }
                let target = crate::core::sim::step_for_time(t, self.sim.sample_time())
                    .min(self.sim.total_steps());
                self.stop_at = Some(target);
                if state != Running {
                    self.set_running();
                }
            }
            ControlAction::Speed { speed } => {
                if ended {
                    return Err(conflict(format!(
                        "speed: the session has {}",
                        state.as_str()
                    )));
                }
                match self.mode {
                    RunMode::Fast => return Err(conflict("speed: the session runs in fast mode")),
                    RunMode::Realtime { .. } => {
                        self.mode = RunMode::Realtime { speed };
                        if state == Running {
                            self.anchor = Some((Instant::now(), self.sim.step_index()));
                            self.rtf_window.clear();
                        }
                        self.publish_info();
                        self.record_state();
                    }
                }
            }
        }
        Ok(())
    }
}

//! Simulation sessions: each session is an actor that owns its [`Simulation`] on a
//! blocking thread, so CPU work never stalls the runtime's I/O. Callers hold a cheap
//! [`SessionHandle`]: commands go over a bounded queue with oneshot replies, the latest
//! snapshot and status over `watch`, events over a small `broadcast`, trigger instants
//! through a bounded log read by sequence number. Wall-clock pacing lives here only.

mod actor;

pub use actor::{FAST_NICE, REALTIME_NICE};

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};

use serde::{Deserialize, Serialize};
use tokio::sync::{broadcast, oneshot, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use uuid::Uuid;

use crate::core::error::SimError;
use crate::core::formation::{SlotAssignment, Tree};
use crate::core::scenario::{Event, Scenario, ScheduledEvent};
use crate::core::sim::{LogEntry, Reconfiguration, Snapshot, Summary, TelemetryRow};

/// Limits every session obeys (documented defaults in `Default`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionLimits {
    /// Sessions alive at once (any state).
    pub max_sessions: usize,
    /// Followers per scenario.
    pub max_followers: usize,
    /// Simulated duration per scenario, s.
    pub max_duration_s: f64,
    /// Telemetry rows kept per session (oldest dropped first).
    pub max_samples_kept: usize,
    /// WebSocket subscribers per session.
    pub max_subscribers: usize,
}

impl Default for SessionLimits {
    fn default() -> Self {
        SessionLimits {
            max_sessions: 256,
            max_followers: 200,
            max_duration_s: 3600.0,
            max_samples_kept: 200_000,
            max_subscribers: 256,
        }
    }
}

/// How a session's clock runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum RunMode {
    /// Paced to wall time × `speed`.
    Realtime {
        /// Simulated seconds per wall second.
        speed: f64,
    },
    /// As fast as the CPU allows.
    Fast,
}

/// Largest `speed` a realtime session accepts.
pub const MAX_SPEED: f64 = 10_000.0;

impl RunMode {
    fn validate(&self) -> Result<(), SessionError> {
        if let RunMode::Realtime { speed } = self {
            check_speed(*speed)?;
        }
        Ok(())
    }
}

fn check_speed(speed: f64) -> Result<(), SessionError> {
    if speed.is_finite() && speed > 0.0 && speed <= MAX_SPEED {
        Ok(())
    } else {
        Err(SessionError::Invalid(SimError::invalid(
            "speed",
            format!("must be in (0, {MAX_SPEED}], got {speed}"),
        )))
    }
}

/// Lifecycle of a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionState {
    /// Built, not started.
    Created,
    /// Stepping.
    Running,
    /// Stopped by the client; can resume or step.
    Paused,
    /// Every sample has run.
    Finished,
    /// Ended on a numerical failure (see `failure_reason`).
    Failed,
}

impl SessionState {
    /// All states, for metrics.
    pub const ALL: [SessionState; 5] = [
        SessionState::Created,
        SessionState::Running,
        SessionState::Paused,
        SessionState::Finished,
        SessionState::Failed,
    ];

    /// The snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            SessionState::Created => "created",
            SessionState::Running => "running",
            SessionState::Paused => "paused",
            SessionState::Finished => "finished",
            SessionState::Failed => "failed",
        }
    }
}

/// What a client sees of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionInfo {
    /// Session id.
    pub id: Uuid,
    /// Lifecycle state.
    pub state: SessionState,
    /// Scenario name.
    pub scenario: String,
    /// Seed in use.
    pub seed: u64,
    /// Clock mode.
    pub mode: RunMode,
    /// Simulated time, s.
    pub t: f64,
    /// Samples done.
    pub step: u64,
    /// Samples in the run.
    pub total_steps: u64,
    /// step / total_steps.
    pub progress: f64,
    /// Simulated seconds per wall second over the last second of running (null before).
    pub realtime_factor: Option<f64>,
    /// Why the run failed.
    pub failure_reason: Option<String>,
}

/// A control request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControlAction {
    // Braces, not unit variants: serde checks unknown fields only on struct variants.
    /// Created → running.
    Start {},
    /// Running → paused.
    Pause {},
    /// Paused → running.
    Resume {},
    /// Created or paused: run this many samples now, then pause.
    Step {
        /// Samples (1..=MAX_STEPS_PER_CALL).
        #[serde(default = "one")]
        steps: u64,
    },
    /// Run (at the session's pace) until simulated time `t`, then pause.
    RunUntil {
        /// Target simulated time, s.
        t: f64,
    },
    /// Change the realtime speed.
    Speed {
        /// Simulated seconds per wall second.
        speed: f64,
    },
}

fn one() -> u64 {
    1
}

/// Largest `steps` of one `step` action.
pub const MAX_STEPS_PER_CALL: u64 = 100_000;

/// What a client needs to rerun a session bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Replay {
    /// The scenario as run (seed inside).
    pub scenario: Scenario,
    /// Events injected at run time, in the order they were applied; `at` is their sample time.
    pub events: Vec<ScheduledEvent>,
}

impl Replay {
    /// The scenario that reproduces the run: the injected events appended to the scenario's.
    pub fn into_scenario(self) -> Scenario {
        let mut s = self.scenario;
        s.events.extend(self.events);
        s
    }
}

/// The result of an injection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjectOutcome {
    /// The sample it applies (or applied) at.
    pub step: u64,
    /// That sample's time, s.
    pub at: f64,
    /// Log entries it produced, when applied now.
    pub applied: Vec<LogEntry>,
}

/// The result of a reassignment request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AssignmentOutcome {
    /// Hungarian's assignment of the followers in communication to the slots.
    pub assignment: SlotAssignment,
    /// The reconfiguration, when applied.
    pub applied: Option<Reconfiguration>,
}

/// Applied events plus the ones still pending.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventLog {
    /// Applied events and reconfigurations, in order.
    pub applied: Vec<LogEntry>,
    /// Scheduled, not yet applied.
    pub pending: Vec<ScheduledEvent>,
}

/// One trigger instant of one follower (any channel fired).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TriggerRecord {
    /// Sequence number (dense, increasing).
    pub seq: u64,
    /// Sample index.
    pub step: u64,
    /// Simulated time, s.
    pub t: f64,
    /// Follower id.
    pub vehicle: u32,
    /// Which channels fired.
    pub channels: [bool; 6],
}

/// Trigger records read since a sequence number.
#[derive(Debug, Clone, PartialEq)]
pub struct TriggerBatch {
    /// Records with `seq >= after_seq`, oldest first.
    pub records: Vec<TriggerRecord>,
    /// Pass this next time.
    pub next_seq: u64,
    /// Records dropped from the bounded log before they were read.
    pub lost: u64,
}

/// Capacity of each session's trigger log.
const TRIGGER_LOG_CAP: usize = 65_536;

#[derive(Debug, Default)]
struct TriggerLog {
    records: VecDeque<TriggerRecord>,
    next_seq: u64,
}

impl TriggerLog {
    fn push(&mut self, step: u64, t: f64, vehicle: u32, channels: [bool; 6]) {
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

/// Why a session request failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SessionError {
    /// No session with that id.
    #[error("no session with that id")]
    NotFound,
    /// The request is not allowed in the session's state.
    #[error("{0}")]
    Conflict(String),
    /// Bad input.
    #[error(transparent)]
    Invalid(SimError),
    /// A limit was reached (sessions, subscribers).
    #[error("{0}")]
    LimitReached(String),
    /// The session's command queue is full; retry.
    #[error("the session is busy; retry")]
    Busy,
    /// The session has stopped.
    #[error("the session has stopped")]
    Gone,
}

impl From<SimError> for SessionError {
    fn from(e: SimError) -> Self {
        SessionError::Invalid(e)
    }
}

/// A request to create a session.
#[derive(Debug, Clone)]
pub struct CreateSession {
    /// The scenario (replays: with the injected events appended).
    pub scenario: Scenario,
    /// Seed override.
    pub seed: Option<u64>,
    /// Clock mode.
    pub mode: RunMode,
    /// Start right away.
    pub autostart: bool,
}

type Reply<T> = oneshot::Sender<Result<T, SessionError>>;

enum Command {
    Control(ControlAction, Reply<SessionInfo>),
    Inject(Event, Option<f64>, Reply<InjectOutcome>),
    Snapshot(Reply<Snapshot>),
    Summary(Reply<Summary>),
    Telemetry(TelemetryQuery, Reply<Vec<TelemetryRow>>),
    Events(Reply<EventLog>),
    Export(Reply<Replay>),
    Topology(Reply<Tree>),
    Recompute(Reply<Reconfiguration>),
    Assignment(Vec<[f64; 3]>, bool, Reply<AssignmentOutcome>),
}

#[derive(Debug, Clone)]
struct TelemetryQuery {
    from: Option<f64>,
    to: Option<f64>,
    every: u32,
    vehicles: Option<Vec<u32>>,
}

/// Commands queued per session before callers get `Busy`.
const COMMAND_QUEUE: usize = 64;
/// Events buffered per subscriber before it lags.
const EVENT_BUFFER: usize = 256;

/// A cheap, cloneable reference to a running session.
#[derive(Clone)]
pub struct SessionHandle {
    id: Uuid,
    commands: std::sync::mpsc::SyncSender<Command>,
    info: watch::Receiver<SessionInfo>,
    snapshot: watch::Receiver<Arc<Snapshot>>,
    events: broadcast::Sender<Arc<LogEntry>>,
    triggers: Arc<Mutex<TriggerLog>>,
    subscribers: Arc<AtomicUsize>,
    max_subscribers: usize,
    cancel: CancellationToken,
}

/// Counts one WebSocket subscriber while alive.
pub struct SubscriberGuard {
    count: Arc<AtomicUsize>,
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
    ) -> Result<Vec<TelemetryRow>, SessionError> {
        let q = TelemetryQuery {
            from,
            to,
            every: every.max(1),
            vehicles,
        };
        self.ask(|r| Command::Telemetry(q, r)).await
    }

    /// The event log and the pending events.
    pub async fn events(&self) -> Result<EventLog, SessionError> {
        self.ask(Command::Events).await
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

    fn stop(&self) {
        self.cancel.cancel();
    }
}

/// The registry of sessions.
#[derive(Clone)]
pub struct SessionManager {
    inner: Arc<ManagerInner>,
}

struct ManagerInner {
    limits: SessionLimits,
    tracker: TaskTracker,
    cancel: CancellationToken,
    sessions: RwLock<HashMap<Uuid, (u64, SessionHandle)>>,
    next_ordinal: AtomicUsize,
}

impl SessionManager {
    /// A registry whose sessions stop when `cancel` fires; their threads are tracked by `tracker`.
    pub fn new(limits: SessionLimits, tracker: TaskTracker, cancel: CancellationToken) -> Self {
        SessionManager {
            inner: Arc::new(ManagerInner {
                limits,
                tracker,
                cancel,
                sessions: RwLock::new(HashMap::new()),
                next_ordinal: AtomicUsize::new(0),
            }),
        }
    }

    /// The limits in force.
    pub fn limits(&self) -> &SessionLimits {
        &self.inner.limits
    }

    /// Validates and starts a session (must be called inside a tokio runtime).
    pub fn create(&self, req: CreateSession) -> Result<SessionHandle, SessionError> {
        let limits = &self.inner.limits;
        req.mode.validate()?;
        if req.scenario.followers.len() > limits.max_followers {
            return Err(SessionError::Invalid(SimError::invalid(
                "scenario.followers",
                format!(
                    "{} followers exceed this server's limit of {}",
                    req.scenario.followers.len(),
                    limits.max_followers
                ),
            )));
        }
        if req.scenario.duration_s > limits.max_duration_s {
            return Err(SessionError::Invalid(SimError::invalid(
                "scenario.duration_s",
                format!(
                    "{} s exceeds this server's limit of {} s",
                    req.scenario.duration_s, limits.max_duration_s
                ),
            )));
        }
        if self.inner.sessions.read().expect("registry lock").len() >= limits.max_sessions {
            return Err(SessionError::LimitReached(format!(
                "at most {} sessions; delete finished ones",
                limits.max_sessions
            )));
        }
        let mut scenario = req.scenario;
        let keep = limits.max_samples_kept;
        if scenario.telemetry.max_rows == 0 || scenario.telemetry.max_rows > keep {
            scenario.telemetry.max_rows = keep;
        }
        let sim =
            crate::core::sim::Simulation::new(scenario, req.seed).map_err(SessionError::Invalid)?;
        let id = Uuid::new_v4();
        let cancel = self.inner.cancel.child_token();
        let handle = actor::spawn(
            id,
            sim,
            req.mode,
            req.autostart,
            limits.max_subscribers,
            cancel,
            &self.inner.tracker,
        )?;
        let ordinal = self.inner.next_ordinal.fetch_add(1, Ordering::Relaxed) as u64;
        let mut map = self.inner.sessions.write().expect("registry lock");
        if map.len() >= limits.max_sessions {
            handle.stop();
            return Err(SessionError::LimitReached(format!(
                "at most {} sessions",
                limits.max_sessions
            )));
        }
        map.insert(id, (ordinal, handle.clone()));
        Ok(handle)
    }

    /// The session with that id.
    pub fn get(&self, id: Uuid) -> Option<SessionHandle> {
        self.inner
            .sessions
            .read()
            .expect("registry lock")
            .get(&id)
            .map(|(_, h)| h.clone())
    }

    /// Every session's status, in creation order.
    pub fn list(&self) -> Vec<SessionInfo> {
        let map = self.inner.sessions.read().expect("registry lock");
        let mut v: Vec<(u64, SessionInfo)> = map.values().map(|(o, h)| (*o, h.info())).collect();
        v.sort_by_key(|(o, _)| *o);
        v.into_iter().map(|(_, i)| i).collect()
    }

    /// Removes and stops a session.
    pub fn remove(&self, id: Uuid) -> Option<SessionHandle> {
        let h = self
            .inner
            .sessions
            .write()
            .expect("registry lock")
            .remove(&id)
            .map(|(_, h)| h);
        if let Some(h) = &h {
            h.stop();
        }
        h
    }

    /// Sessions per state (every state present, zero included).
    pub fn counts_by_state(&self) -> BTreeMap<SessionState, usize> {
        let mut m: BTreeMap<SessionState, usize> =
            SessionState::ALL.iter().map(|s| (*s, 0)).collect();
        for (_, h) in self.inner.sessions.read().expect("registry lock").values() {
            *m.entry(h.info().state).or_default() += 1;
        }
        m
    }

    /// Sum of the realtime factors of the running sessions, and the subscribers connected.
    pub fn load(&self) -> (f64, usize) {
        let map = self.inner.sessions.read().expect("registry lock");
        let rtf = map
            .values()
            .filter_map(|(_, h)| {
                let i = h.info();
                (i.state == SessionState::Running).then_some(i.realtime_factor.unwrap_or(0.0))
            })
            .sum();
        let subs = map.values().map(|(_, h)| h.subscriber_count()).sum();
        (rtf, subs)
    }

    /// Stops every session (shutdown).
    pub fn stop_all(&self) {
        for (_, h) in self.inner.sessions.read().expect("registry lock").values() {
            h.stop();
        }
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

    #[test]
    fn control_actions_parse() {
        let a: ControlAction = serde_json::from_str(r#"{"action": "step"}"#).unwrap();
        assert_eq!(a, ControlAction::Step { steps: 1 });
        let a: ControlAction =
            serde_json::from_str(r#"{"action": "run_until", "t": 3.5}"#).unwrap();
        assert_eq!(a, ControlAction::RunUntil { t: 3.5 });
        assert!(serde_json::from_str::<ControlAction>(r#"{"action": "fly"}"#).is_err());
        let m: RunMode = serde_json::from_str(r#"{"kind": "realtime", "speed": 2}"#).unwrap();
        assert_eq!(m, RunMode::Realtime { speed: 2.0 });
    }
}

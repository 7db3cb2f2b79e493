//! The registry of sessions: creation against the server's limits, lookup, listing in
//! creation order, removal, and the counts `/metrics` reads. A std `RwLock`, never held
//! across an `.await`. With a store, every session is recorded there, and after a restart
//! the stored ones come back *dormant*: listed with their recorded status, rebuilt by
//! replay (in their own thread) the first time anything asks for more than that.

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, RwLock};

use serde::{Deserialize, Serialize};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use uuid::Uuid;

use super::actor::{self, Resume, Setup};
use super::handle::SessionHandle;
use super::store::{Store, StoreError, StoredSession};
use super::types::{CreateSession, SessionError, SessionInfo, SessionState};
use crate::core::error::SimError;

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

/// The registry of sessions.
#[derive(Clone)]
pub struct SessionManager {
    inner: Arc<ManagerInner>,
}

struct ManagerInner {
    limits: SessionLimits,
    tracker: TaskTracker,
    cancel: CancellationToken,
    sessions: RwLock<HashMap<Uuid, (u64, Entry)>>,
    next_ordinal: AtomicUsize,
    store: Option<Arc<Store>>,
}

/// A registered session: live (its actor runs), or dormant (in the store only, until asked for).
enum Entry {
    Live(SessionHandle),
    Dormant(Box<StoredSession>),
}

impl Entry {
    fn info(&self) -> SessionInfo {
        match self {
            Entry::Live(h) => h.info(),
            Entry::Dormant(s) => s.info.clone(),
        }
    }
}

/// What recovery found in the store.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Recovered {
    /// Sessions restored.
    pub sessions: usize,
    /// Of them, the ones that were running (back paused, or running with `resume_running`).
    pub were_running: usize,
}

impl SessionManager {
    /// A registry whose sessions stop when `cancel` fires; their threads are tracked by
    /// `tracker`. With a `store`, sessions are recorded there ([`Self::recover`] reads it back).
    pub fn new(
        limits: SessionLimits,
        tracker: TaskTracker,
        cancel: CancellationToken,
        store: Option<Arc<Store>>,
    ) -> Self {
        SessionManager {
            inner: Arc::new(ManagerInner {
                limits,
                tracker,
                cancel,
                sessions: RwLock::new(HashMap::new()),
                next_ordinal: AtomicUsize::new(0),
                store,
            }),
        }
    }

    /// Registers every session of the store, dormant, with its id and creation order. The
    /// ones recorded running are rebuilt now, in their own threads, and stand paused where
    /// they were (or run on, with `resume_running`); the others wait to be asked for.
    pub fn recover(&self, resume_running: bool) -> Result<Recovered, StoreError> {
        let Some(store) = &self.inner.store else {
            return Ok(Recovered::default());
        };
        let stored = store.load()?;
        let mut report = Recovered::default();
        let mut wake = Vec::new();
        {
            let mut map = self.inner.sessions.write().expect("registry lock");
            for s in stored {
                report.sessions += 1;
                if s.info.state == SessionState::Running {
                    report.were_running += 1;
                    wake.push(s.id);
                }
                self.inner
                    .next_ordinal
                    .fetch_max(s.ordinal as usize + 1, Ordering::Relaxed);
                map.insert(s.id, (s.ordinal, Entry::Dormant(Box::new(s))));
            }
        }
        for id in wake {
            self.wake(id, resume_running);
        }
        Ok(report)
    }

    /// Rebuilds a dormant session by replay (in its own thread); None when it is not dormant
    /// or cannot be rebuilt (logged: a scenario this build no longer accepts).
    fn wake(&self, id: Uuid, run_after: bool) -> Option<SessionHandle> {
        let mut map = self.inner.sessions.write().expect("registry lock");
        let (_, entry) = map.get_mut(&id)?;
        let stored = match entry {
            Entry::Live(h) => return Some(h.clone()),
            Entry::Dormant(s) => s,
        };
        match self.rebuild(stored, run_after) {
            Ok(handle) => {
                *entry = Entry::Live(handle.clone());
                Some(handle)
            }
            Err(e) => {
                tracing::error!(session.id = %id, error = %e, "a stored session cannot be rebuilt");
                None
            }
        }
    }

    fn rebuild(&self, s: &StoredSession, run_after: bool) -> Result<SessionHandle, SessionError> {
        let mut sim = crate::core::sim::Simulation::new(s.scenario.clone(), None)?;
        let ts = sim.sample_time();
        // In the order they were accepted: at a shared sample that is the order they applied.
        for (step, event) in &s.events {
            sim.schedule(Some(*step as f64 * ts), event.clone())?;
        }
        let run_after = run_after && s.info.state == SessionState::Running;
        // Shown until the replay is done: where it will stand, not where it was.
        let mut info = s.info.clone();
        if info.state == SessionState::Running && !run_after {
            info.state = SessionState::Paused;
        }
        let setup = Setup {
            id: s.id,
            mode: s.info.mode,
            autostart: false,
            max_subscribers: self.inner.limits.max_subscribers,
            store: self.inner.store.clone(),
            resume: Some(Resume {
                target: s.reached,
                info,
                busy_s: s.busy_s,
                run_after,
            }),
        };
        actor::spawn(
            setup,
            sim,
            self.inner.cancel.child_token(),
            &self.inner.tracker,
        )
    }

    /// Validates and starts a session (must be called inside a tokio runtime).
    pub fn create(&self, req: CreateSession) -> Result<SessionHandle, SessionError> {
        let limits = &self.inner.limits;
        req.mode.validate().map_err(|e| e.within("mode"))?;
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
        let mut sim = crate::core::sim::Simulation::new(scenario, req.seed)
            .map_err(|e| SessionError::Invalid(e).within("scenario"))?;
        // After the scenario's own events, in their order: at a shared sample they apply
        // after the scenario's, as they did live.
        let mut injected = Vec::with_capacity(req.injected.len());
        for (i, e) in req.injected.into_iter().enumerate() {
            let step = sim.schedule(Some(e.at), e.event.clone()).map_err(|err| {
                SessionError::Invalid(err)
                    .reroot("event", &format!("events[{i}]"))
                    .reroot("at", &format!("events[{i}].at"))
            })?;
            injected.push((step, e.event));
        }
        let id = Uuid::new_v4();
        let ordinal = self.inner.next_ordinal.fetch_add(1, Ordering::Relaxed) as u64;
        // Recorded before the answer and before the first step, so that the progress
        // records of a running session always find their row.
        if let Some(store) = &self.inner.store {
            let mut info = actor::placeholder_info(id, &sim, req.mode);
            if req.autostart {
                info.state = SessionState::Running;
            }
            store
                .insert_session(ordinal, sim.scenario(), &info, &injected)
                .map_err(|e| SessionError::Storage(e.to_string()))?;
        }
        let setup = Setup {
            id,
            mode: req.mode,
            autostart: req.autostart,
            max_subscribers: limits.max_subscribers,
            store: self.inner.store.clone(),
            resume: None,
        };
        let handle = actor::spawn(
            setup,
            sim,
            self.inner.cancel.child_token(),
            &self.inner.tracker,
        )
        .inspect_err(|_| self.forget_stored(id))?;
        let mut map = self.inner.sessions.write().expect("registry lock");
        if map.len() >= limits.max_sessions {
            handle.stop();
            drop(map);
            self.forget_stored(id);
            return Err(SessionError::LimitReached(format!(
                "at most {} sessions",
                limits.max_sessions
            )));
        }
        map.insert(id, (ordinal, Entry::Live(handle.clone())));
        Ok(handle)
    }

    /// Removes the record of a session that never started (best effort: the client was
    /// told it does not exist, and a leftover would only come back as a created session).
    fn forget_stored(&self, id: Uuid) {
        if let Some(store) = &self.inner.store
            && let Err(e) = store.delete(id)
        {
            tracing::warn!(session.id = %id, error = %e, "a session that never started stays in the store");
        }
    }

    /// The session with that id; a dormant one is rebuilt (its handle answers once the
    /// replay is done).
    pub fn get(&self, id: Uuid) -> Option<SessionHandle> {
        match &self
            .inner
            .sessions
            .read()
            .expect("registry lock")
            .get(&id)?
            .1
        {
            Entry::Live(h) => return Some(h.clone()),
            Entry::Dormant(_) => {}
        }
        self.wake(id, false)
    }

    /// The status of the session with that id, without rebuilding a dormant one.
    pub fn info(&self, id: Uuid) -> Option<SessionInfo> {
        let map = self.inner.sessions.read().expect("registry lock");
        map.get(&id).map(|(_, e)| e.info())
    }

    /// Every session's status, in creation order.
    pub fn list(&self) -> Vec<SessionInfo> {
        let map = self.inner.sessions.read().expect("registry lock");
        let mut v: Vec<(u64, SessionInfo)> = map.values().map(|(o, e)| (*o, e.info())).collect();
        v.sort_by_key(|(o, _)| *o);
        v.into_iter().map(|(_, i)| i).collect()
    }

    /// Removes and stops a session, and forgets it in the store first (a deleted session
    /// stays deleted after a restart). Its last status, or None when there was none.
    pub fn remove(&self, id: Uuid) -> Result<Option<SessionInfo>, SessionError> {
        let mut map = self.inner.sessions.write().expect("registry lock");
        if !map.contains_key(&id) {
            return Ok(None);
        }
        if let Some(store) = &self.inner.store {
            store
                .delete(id)
                .map_err(|e| SessionError::Storage(e.to_string()))?;
        }
        let (_, entry) = map.remove(&id).expect("checked above");
        drop(map);
        if let Entry::Live(h) = &entry {
            h.stop();
        }
        Ok(Some(entry.info()))
    }

    /// Sessions per state (every state present, zero included).
    pub fn counts_by_state(&self) -> BTreeMap<SessionState, usize> {
        let mut m: BTreeMap<SessionState, usize> =
            SessionState::ALL.iter().map(|s| (*s, 0)).collect();
        for (_, e) in self.inner.sessions.read().expect("registry lock").values() {
            *m.entry(e.info().state).or_default() += 1;
        }
        m
    }

    /// Stops every session (shutdown).
    pub fn stop_all(&self) {
        for (_, e) in self.inner.sessions.read().expect("registry lock").values() {
            if let Entry::Live(h) = e {
                h.stop();
            }
        }
    }
}

//! The registry of sessions: creation against the server's limits, lookup, listing in
//! creation order, removal, and the counts `/metrics` reads. A std `RwLock`, never held
//! across an `.await`.

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, RwLock};

use serde::{Deserialize, Serialize};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use uuid::Uuid;

use super::actor;
use super::handle::SessionHandle;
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
        let sim = crate::core::sim::Simulation::new(scenario, req.seed)
            .map_err(|e| SessionError::Invalid(e).within("scenario"))?;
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

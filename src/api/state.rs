//! `AppState`: what every handler shares — configuration, readiness, the shutdown token,
//! the task tracker for work that must be drained on shutdown, metrics, the permits
//! that bound concurrent CPU-heavy solves, and the session and sweep registries.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

use super::error::{ApiError, ErrorCode};
use super::metrics::Metrics;
use super::session_metrics::{AtScrape, SessionMetrics};
use crate::config::Config;
use crate::session::{Recovered, SessionManager, Store, StoreError, SweepManager};

/// How often ended sessions are checked for retention and idleness.
const HOUSEKEEPING_EVERY: std::time::Duration = std::time::Duration::from_secs(5);

/// Shared, cheaply cloned server state.
#[derive(Clone)]
pub struct AppState {
    inner: Arc<Inner>,
}

struct Inner {
    config: Config,
    ready: Arc<AtomicBool>,
    shutdown: CancellationToken,
    tasks: TaskTracker,
    metrics: Metrics,
    solve_permits: Arc<Semaphore>,
    sessions: SessionManager,
    sweeps: SweepManager,
    session_metrics: SessionMetrics,
}

impl AppState {
    /// State for `config`: ready, no tasks; unless `ephemeral`, the store in `data_dir` is
    /// opened and its sessions recovered. Fails when the store cannot be opened (locked by
    /// another server, damaged, from a newer version): it is never wiped.
    pub fn open(config: Config) -> Result<Self, StoreError> {
        let store = if config.ephemeral {
            None
        } else {
            Some(Arc::new(Store::open(&config.data_dir)?))
        };
        let dir = store.as_ref().map(|s| s.dir().display().to_string());
        let state = Self::with_store(config, store);
        state.sessions().spawn_housekeeping(HOUSEKEEPING_EVERY);
        let started = std::time::Instant::now();
        let Recovered {
            sessions,
            were_running,
        } = state.sessions().recover(state.config().resume_running)?;
        if let Some(dir) = dir {
            tracing::info!(
                store.dir = %dir,
                sessions,
                were_running,
                recovery.s = started.elapsed().as_secs_f64(),
                "store open"
            );
        }
        Ok(state)
    }

    /// Fresh in-memory state for an `ephemeral` config (what tests build).
    ///
    /// # Panics
    /// When `config` asks for a store that cannot be opened; use [`AppState::open`] to handle that.
    pub fn new(config: Config) -> Self {
        Self::open(config).unwrap_or_else(|e| panic!("{e}"))
    }

    fn with_store(config: Config, store: Option<Arc<Store>>) -> Self {
        let permits = config.max_concurrent_solves.max(1);
        let shutdown = CancellationToken::new();
        let tasks = TaskTracker::new();
        // Sessions run as tracked tasks under the shutdown token: cancelling it stops
        // them all, and shutdown waits (bounded) for the tracker.
        let sessions = SessionManager::new(
            config.session_limits(),
            tasks.clone(),
            shutdown.clone(),
            store,
        );
        let sweeps = SweepManager::new(config.sweep_limits(), tasks.clone(), shutdown.clone());
        let ready = Arc::new(AtomicBool::new(true));
        let solve_permits = Arc::new(Semaphore::new(permits));
        let session_metrics = SessionMetrics::default();
        let metrics = Metrics::new(AtScrape {
            ready: ready.clone(),
            solve_permits: (solve_permits.clone(), permits),
            sessions: sessions.clone(),
            sweeps: sweeps.clone(),
            retired: session_metrics.clone(),
        });
        AppState {
            inner: Arc::new(Inner {
                config,
                ready,
                shutdown,
                tasks,
                metrics,
                solve_permits,
                sessions,
                sweeps,
                session_metrics,
            }),
        }
    }

    /// The configuration the server was started with.
    pub fn config(&self) -> &Config {
        &self.inner.config
    }

    /// Whether `/readyz` answers 200.
    pub fn is_ready(&self) -> bool {
        self.inner.ready.load(Ordering::Acquire)
    }

    /// Turns readiness off (first step of shutdown); it never comes back on.
    pub fn set_not_ready(&self) {
        self.inner.ready.store(false, Ordering::Release);
    }

    /// Cancelled when the server stops: sessions and sockets watch it.
    pub fn shutdown_token(&self) -> &CancellationToken {
        &self.inner.shutdown
    }

    /// Tracks long-lived tasks (sessions, sockets) so shutdown can wait for them.
    pub fn tasks(&self) -> &TaskTracker {
        &self.inner.tasks
    }

    /// The session registry.
    pub fn sessions(&self) -> &SessionManager {
        &self.inner.sessions
    }

    /// The sweep registry.
    pub fn sweeps(&self) -> &SweepManager {
        &self.inner.sweeps
    }

    /// The metrics registry.
    pub fn metrics(&self) -> &Metrics {
        &self.inner.metrics
    }

    /// Permits bounding concurrent large solves.
    pub fn solve_permits(&self) -> &Arc<Semaphore> {
        &self.inner.solve_permits
    }

    /// Session counters that outlive deleted sessions.
    pub fn session_metrics(&self) -> &SessionMetrics {
        &self.inner.session_metrics
    }
}

/// Runs `f` on the blocking pool once a solve permit is free (the bound on concurrent CPU work
/// of requests: algorithm solves, sweep expansion and reports); `shutting_down` once the
/// server drains.
pub async fn on_solve_pool<T, F>(state: &AppState, f: F) -> Result<T, ApiError>
where
    T: Send + 'static,
    F: FnOnce() -> Result<T, ApiError> + Send + 'static,
{
    let permit = tokio::select! {
        permit = state.solve_permits().clone().acquire_owned() => permit.map_err(ApiError::internal)?,
        () = state.shutdown_token().cancelled() => {
            return Err(ApiError::new(ErrorCode::ShuttingDown, "the server is shutting down"));
        }
    };
    tokio::task::spawn_blocking(move || {
        // Held for the work itself: a request that timed out still occupies its permit until
        // the work ends, so the bound on concurrent CPU work holds.
        let _permit = permit;
        f()
    })
    .await
    .map_err(ApiError::internal)?
}

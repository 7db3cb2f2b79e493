//! Sweeps on the server: the registry of sweeps, the server's limits on them, and the bounded
//! pool of threads that runs them below the sessions' priority. Expanding a spec, running one
//! run and the report are `crate::sweep`'s; this module only checks limits, schedules, counts
//! and cancels. Sweeps live in memory, like sessions: a restart loses them.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, OnceLock, RwLock};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use uuid::Uuid;

use crate::sweep::figures::{self, FigureSpec};
use crate::sweep::record::RunRecord;
use crate::sweep::report::{self, Report};
use crate::sweep::runner;
use crate::sweep::{Plan, SweepSpec, sample};

/// Nice value of the sweep threads: below fast sessions ([`super::FAST_NICE`]), so a sweep
/// takes only the CPU that sessions leave.
pub const SWEEP_NICE: i32 = 15;
/// How long an idle sweep thread waits before looking at the shutdown token again.
const IDLE: Duration = Duration::from_millis(100);

/// The server's limits on sweeps (documented defaults in `Default`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepLimits {
    /// Runs one sweep may expand to.
    pub max_runs: u64,
    /// Sweeps queued or running at once.
    pub max_active: usize,
    /// Finished (done, cancelled or failed) sweeps kept; the oldest is forgotten first.
    pub max_kept: usize,
    /// Control samples times followers, summed over a sweep's runs: the bound on the work
    /// one sweep may ask for.
    pub max_follower_samples: u64,
    /// Followers per run (the sessions' limit).
    pub max_followers: usize,
    /// Simulated duration per run, s (the sessions' limit).
    pub max_duration_s: f64,
    /// Threads of the sweep pool; 0 = one per core.
    pub workers: usize,
}

impl Default for SweepLimits {
    fn default() -> Self {
        let sessions = super::SessionLimits::default();
        SweepLimits {
            max_runs: 100_000,
            max_active: 4,
            max_kept: 16,
            // 100 000 runs of the paper scenario: 5 followers × 10 000 samples each.
            max_follower_samples: 5_000_000_000,
            max_followers: sessions.max_followers,
            max_duration_s: sessions.max_duration_s,
            workers: 0,
        }
    }
}

/// Lifecycle of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SweepState {
    /// Accepted, no run started yet.
    Queued,
    /// Some run has started and some run is not finished.
    Running,
    /// Every run finished (a failed run is a finished run with outcome `failed`).
    Done,
    /// Stopped by `DELETE` before every run finished.
    Cancelled,
    /// Stopped by a fault outside the runs (logged); the runs finished so far stay.
    Failed,
}

impl SweepState {
    /// All states, for metrics.
    pub const ALL: [SweepState; 5] = [
        SweepState::Queued,
        SweepState::Running,
        SweepState::Done,
        SweepState::Cancelled,
        SweepState::Failed,
    ];

    /// The snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            SweepState::Queued => "queued",
            SweepState::Running => "running",
            SweepState::Done => "done",
            SweepState::Cancelled => "cancelled",
            SweepState::Failed => "failed",
        }
    }

    /// Queued or running: counts against `max_active`.
    pub fn is_active(&self) -> bool {
        matches!(self, SweepState::Queued | SweepState::Running)
    }
}

/// A sweep's run counts.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunCounts {
    /// Runs in the sweep.
    pub total: u64,
    /// Runs finished, failed ones included.
    pub done: u64,
    /// Of those, runs whose outcome is `failed`.
    pub failed: u64,
}

/// What a client sees of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepInfo {
    /// Sweep id.
    pub id: Uuid,
    /// The spec's name.
    pub name: Option<String>,
    /// Lifecycle state.
    pub state: SweepState,
    /// SHA-256 of the spec's canonical form (as in a sweep directory's `sweep.json`).
    pub spec_sha256: String,
    /// Run counts.
    pub runs: RunCounts,
    /// Points (parameter combinations).
    pub points: u64,
    /// Controller labels, in the spec's order.
    pub controllers: Vec<String>,
    /// Swept parameters' pointers, in the spec's order.
    pub parameters: Vec<String>,
    /// Wall time since the first run started, s (0 while queued; frozen once it ends).
    pub elapsed_s: f64,
    /// Estimated wall time to the last run, s: elapsed / done × remaining; null unless
    /// running with a run done.
    pub eta_s: Option<f64>,
}

/// Why a sweep was refused or not found.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepError {
    /// The spec, or one of its runs, is invalid or over a limit; the message names the
    /// field, or the run and the pointer.
    Invalid(String),
    /// Too many sweeps at once.
    LimitReached(String),
    /// No sweep has this id.
    NotFound,
}

impl std::fmt::Display for SweepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SweepError::Invalid(m) | SweepError::LimitReached(m) => f.write_str(m),
            SweepError::NotFound => f.write_str("no such sweep"),
        }
    }
}

#[derive(Debug)]
struct Status {
    state: SweepState,
    started: Option<Instant>,
    ended: Option<Instant>,
}

/// One sweep: its plan, the records of its finished runs and its progress.
pub struct Sweep {
    id: Uuid,
    ordinal: u64,
    plan: Plan,
    /// Next run index to hand to a thread.
    next: AtomicU64,
    done: AtomicU64,
    failed: AtomicU64,
    cancelled: AtomicBool,
    status: Mutex<Status>,
    /// Finished runs by index, without the engine's whole summary (a sweep of 100 000 runs
    /// keeps its rows, not 100 000 summaries).
    records: Mutex<BTreeMap<u64, RunRecord>>,
    /// The report, once every run is done (it cannot change after).
    report: OnceLock<Arc<Report>>,
    /// Every figure's SVG by name, once every run is done.
    figures: OnceLock<Arc<BTreeMap<String, String>>>,
}

impl std::fmt::Debug for Sweep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sweep")
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

impl Sweep {
    /// Sweep id.
    pub fn id(&self) -> Uuid {
        self.id
    }

    /// The expanded spec.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The sweep's state.
    pub fn state(&self) -> SweepState {
        self.status.lock().expect("sweep status").state
    }

    /// What a client sees.
    pub fn info(&self) -> SweepInfo {
        let status = self.status.lock().expect("sweep status");
        let total = self.plan.runs();
        let done = self.done.load(Ordering::Acquire);
        let elapsed = match (status.started, status.ended) {
            (Some(s), Some(e)) => e.saturating_duration_since(s).as_secs_f64(),
            (Some(s), None) => s.elapsed().as_secs_f64(),
            _ => 0.0,
        };
        let eta_s = (status.state == SweepState::Running && done > 0)
            .then(|| elapsed / done as f64 * total.saturating_sub(done) as f64);
        SweepInfo {
            id: self.id,
            name: self.plan.spec().name.clone(),
            state: status.state,
            spec_sha256: self.plan.hash().to_owned(),
            runs: RunCounts {
                total,
                done,
                failed: self.failed.load(Ordering::Acquire),
            },
            points: self.plan.points(),
            controllers: self
                .plan
                .controller_labels()
                .into_iter()
                .map(str::to_owned)
                .collect(),
            parameters: self
                .plan
                .pointers()
                .into_iter()
                .map(str::to_owned)
                .collect(),
            elapsed_s: elapsed,
            eta_s,
        }
    }

    /// Up to `limit` finished runs with index >= `from`, in run order, and the index of the
    /// next finished run beyond them (where the next page starts).
    pub fn records(&self, from: u64, limit: u64) -> (Vec<RunRecord>, Option<u64>) {
        let records = self.records.lock().expect("sweep records");
        let mut out = Vec::new();
        let mut next = None;
        for (i, r) in records.range(from..) {
            if out.len() as u64 >= limit {
                next = Some(*i);
                break;
            }
            out.push(r.clone());
        }
        (out, next)
    }

    /// The records of the runs finished so far, in run order.
    fn finished_records(&self) -> Vec<RunRecord> {
        let records = self.records.lock().expect("sweep records");
        records.values().cloned().collect()
    }

    /// The report of the runs finished so far (of all of them once done).
    pub fn report(&self) -> Arc<Report> {
        if let Some(r) = self.report.get() {
            return r.clone();
        }
        let complete = self.state() == SweepState::Done;
        let built = Arc::new(report::build(&self.plan, &self.finished_records()));
        if complete {
            let _ = self.report.set(built.clone());
        }
        built
    }

    /// The figures this sweep has ([`figures::catalogue`]): known from its spec, before any
    /// run finishes.
    pub fn figure_list(&self) -> Vec<FigureSpec> {
        figures::catalogue(&self.plan)
    }

    /// The SVG of the figure called `name`, drawn from the runs finished so far (from all of
    /// them once done, and then drawn once); `None` for a name the sweep has no figure of.
    pub fn figure(&self, name: &str) -> Option<String> {
        if let Some(all) = self.figures.get() {
            return all.get(name).cloned();
        }
        let list = self.figure_list();
        let wanted = list.iter().find(|f| f.name == name)?;
        let complete = self.state() == SweepState::Done;
        let records = self.finished_records();
        if !complete {
            // The report of the same records the figure draws, not a second snapshot.
            let report = report::build(&self.plan, &records);
            return Some(figures::render(&self.plan, &records, &report, wanted));
        }
        let report = self.report();
        let all: BTreeMap<String, String> = list
            .iter()
            .map(|f| {
                (
                    f.name.clone(),
                    figures::render(&self.plan, &records, &report, f),
                )
            })
            .collect();
        let svg = all.get(name).cloned();
        let _ = self.figures.set(Arc::new(all));
        svg
    }

    /// Marks the sweep cancelled (if still queued or running): no run starts after this,
    /// and running runs stop at their next sample. True if it was active.
    fn cancel(&self) -> bool {
        self.cancelled.store(true, Ordering::Release);
        let mut status = self.status.lock().expect("sweep status");
        if status.state.is_active() {
            status.state = SweepState::Cancelled;
            status.ended = Some(Instant::now());
            true
        } else {
            false
        }
    }

    fn should_stop(&self) -> bool {
        self.cancelled.load(Ordering::Acquire)
    }

    fn started_run(&self) {
        let mut status = self.status.lock().expect("sweep status");
        if status.state == SweepState::Queued {
            status.state = SweepState::Running;
            status.started = Some(Instant::now());
        }
    }

    fn finished_run(&self, mut record: RunRecord) {
        record.summary = None;
        let failed = record.outcome == "failed";
        self.records
            .lock()
            .expect("sweep records")
            .insert(record.index, record);
        self.failed.fetch_add(u64::from(failed), Ordering::AcqRel);
        let done = self.done.fetch_add(1, Ordering::AcqRel) + 1;
        if done == self.plan.runs() {
            let mut status = self.status.lock().expect("sweep status");
            if status.state == SweepState::Running {
                status.state = SweepState::Done;
                status.ended = Some(Instant::now());
            }
        }
    }

    fn fail(&self, why: &str) {
        tracing::error!(sweep.id = %self.id, error.detail = why, "sweep failed outside its runs");
        self.cancelled.store(true, Ordering::Release);
        let mut status = self.status.lock().expect("sweep status");
        if status.state.is_active() {
            status.state = SweepState::Failed;
            status.ended = Some(Instant::now());
        }
    }
}

/// The queue the pool's threads take runs from: active sweeps in creation order, the first
/// one's runs first.
struct Pool {
    queue: Mutex<VecDeque<Arc<Sweep>>>,
    wake: Condvar,
    started: std::sync::Once,
    threads: AtomicUsize,
}

/// The registry of sweeps and their pool.
#[derive(Clone)]
pub struct SweepManager {
    inner: Arc<ManagerInner>,
}

struct ManagerInner {
    limits: SweepLimits,
    tracker: TaskTracker,
    cancel: CancellationToken,
    sweeps: RwLock<HashMap<Uuid, Arc<Sweep>>>,
    next_ordinal: AtomicU64,
    pool: Arc<Pool>,
}

impl SweepManager {
    /// A registry whose pool stops when `cancel` fires; its threads are tracked by `tracker`.
    pub fn new(limits: SweepLimits, tracker: TaskTracker, cancel: CancellationToken) -> Self {
        SweepManager {
            inner: Arc::new(ManagerInner {
                limits,
                tracker,
                cancel,
                sweeps: RwLock::new(HashMap::new()),
                next_ordinal: AtomicU64::new(0),
                pool: Arc::new(Pool {
                    queue: Mutex::new(VecDeque::new()),
                    wake: Condvar::new(),
                    started: std::sync::Once::new(),
                    threads: AtomicUsize::new(0),
                }),
            }),
        }
    }

    /// The limits.
    pub fn limits(&self) -> &SweepLimits {
        &self.inner.limits
    }

    /// Threads of the pool once started (0 before the first sweep).
    pub fn threads(&self) -> usize {
        self.inner.pool.threads.load(Ordering::Acquire)
    }

    fn active(&self) -> usize {
        self.inner
            .sweeps
            .read()
            .expect("sweep registry")
            .values()
            .filter(|s| s.state().is_active())
            .count()
    }

    /// 429's error when `max_active` sweeps are queued or running.
    pub fn check_room(&self) -> Result<(), SweepError> {
        let max = self.inner.limits.max_active;
        if self.active() >= max {
            return Err(SweepError::LimitReached(format!(
                "at most {max} sweeps queued or running at once; wait for one to finish or cancel one (DELETE)"
            )));
        }
        Ok(())
    }

    /// Refuses a spec whose runs are over `max_runs`, counted without expanding it: before
    /// [`Plan::new`] takes memory in proportion to the points.
    pub fn check_spec(&self, spec: &SweepSpec) -> Result<(), SweepError> {
        let max = self.inner.limits.max_runs;
        let runs = sample::point_count(spec).and_then(|p| {
            p.checked_mul(spec.seeds.len())?
                .checked_mul(spec.controllers.len().max(1) as u64)
        });
        match runs {
            Some(n) if n > max => Err(SweepError::Invalid(format!(
                "the sweep has {n} runs; this server runs at most {max} per sweep"
            ))),
            None if sample::point_count(spec).is_some() => Err(SweepError::Invalid(format!(
                "the sweep has more runs than this server's limit of {max} per sweep"
            ))),
            _ => Ok(()),
        }
    }

    /// Checks a plan against the server's limits, building and validating every run's
    /// scenario (as `Plan::validate`) on the way: CPU work in proportion to the runs, for a
    /// blocking thread. The error names the run and the pointer.
    pub fn check(&self, plan: &Plan) -> Result<(), SweepError> {
        let limits = &self.inner.limits;
        if !plan.spec().keep.is_empty() {
            return Err(SweepError::Invalid(
                "keep: the server keeps no per-run telemetry; run the sweep with `auvswarm sweep run` to keep it".into(),
            ));
        }
        if plan.runs() > limits.max_runs {
            return Err(SweepError::Invalid(format!(
                "the sweep has {} runs ({} points × {} seeds × {} controllers); this server runs at most {} per sweep",
                plan.runs(),
                plan.points(),
                plan.spec().seeds.len(),
                plan.controller_labels().len(),
                limits.max_runs
            )));
        }
        let mut work: u64 = 0;
        for i in 0..plan.runs() {
            let (_, scenario) = plan
                .build(i)
                .map_err(|e| SweepError::Invalid(e.to_string()))?;
            let followers = scenario.followers.len();
            if followers > limits.max_followers {
                return Err(SweepError::Invalid(format!(
                    "run {i}: /followers: {followers} followers exceed this server's limit of {}",
                    limits.max_followers
                )));
            }
            if scenario.duration_s > limits.max_duration_s {
                return Err(SweepError::Invalid(format!(
                    "run {i}: /duration_s: {} s exceeds this server's limit of {} s",
                    scenario.duration_s, limits.max_duration_s
                )));
            }
            work = work.saturating_add(scenario.samples().saturating_mul(followers as u64));
            if work > limits.max_follower_samples {
                return Err(SweepError::Invalid(format!(
                    "the sweep's runs ask for more than {} follower-samples (control samples × followers, summed over runs; over it at run {i} of {}): fewer runs or seeds, or a shorter /duration_s",
                    limits.max_follower_samples,
                    plan.runs()
                )));
            }
        }
        Ok(())
    }

    /// Registers a checked plan and queues its runs (must be called inside a tokio runtime:
    /// the pool's threads are tracked by the server's task tracker). The info is the sweep's
    /// as accepted, before any thread can take a run.
    pub fn create(&self, plan: Plan) -> Result<(Arc<Sweep>, SweepInfo), SweepError> {
        let limits = &self.inner.limits;
        let sweep = Arc::new(Sweep {
            id: Uuid::new_v4(),
            ordinal: self.inner.next_ordinal.fetch_add(1, Ordering::Relaxed),
            next: AtomicU64::new(0),
            done: AtomicU64::new(0),
            failed: AtomicU64::new(0),
            cancelled: AtomicBool::new(false),
            status: Mutex::new(Status {
                state: SweepState::Queued,
                started: None,
                ended: None,
            }),
            records: Mutex::new(BTreeMap::new()),
            report: OnceLock::new(),
            figures: OnceLock::new(),
            plan,
        });
        {
            let mut map = self.inner.sweeps.write().expect("sweep registry");
            let active = map.values().filter(|s| s.state().is_active()).count();
            if active >= limits.max_active {
                return Err(SweepError::LimitReached(format!(
                    "at most {} sweeps queued or running at once; wait for one to finish or cancel one (DELETE)",
                    limits.max_active
                )));
            }
            // Forget the oldest finished sweeps beyond the number kept (counted when a sweep
            // is created: `max_kept` finished ones stay past each creation).
            let mut finished: Vec<(u64, Uuid)> = map
                .values()
                .filter(|s| !s.state().is_active())
                .map(|s| (s.ordinal, s.id))
                .collect();
            finished.sort_unstable();
            let excess = finished.len().saturating_sub(limits.max_kept);
            for (_, id) in finished.into_iter().take(excess) {
                map.remove(&id);
            }
            map.insert(sweep.id, sweep.clone());
        }
        let info = sweep.info();
        self.start_pool();
        let pool = &self.inner.pool;
        pool.queue
            .lock()
            .expect("sweep queue")
            .push_back(sweep.clone());
        pool.wake.notify_all();
        Ok((sweep, info))
    }

    /// The sweep with that id.
    pub fn get(&self, id: Uuid) -> Option<Arc<Sweep>> {
        self.inner
            .sweeps
            .read()
            .expect("sweep registry")
            .get(&id)
            .cloned()
    }

    /// Every sweep, in creation order.
    pub fn list(&self) -> Vec<SweepInfo> {
        let map = self.inner.sweeps.read().expect("sweep registry");
        let mut v: Vec<&Arc<Sweep>> = map.values().collect();
        v.sort_by_key(|s| s.ordinal);
        v.into_iter().map(|s| s.info()).collect()
    }

    /// Cancels a queued or running sweep (it stays, `cancelled`); forgets a finished one.
    pub fn delete(&self, id: Uuid) -> Result<(), SweepError> {
        let sweep = self.get(id).ok_or(SweepError::NotFound)?;
        if sweep.cancel() {
            tracing::info!(sweep.id = %id, "sweep cancelled");
        } else {
            self.inner
                .sweeps
                .write()
                .expect("sweep registry")
                .remove(&id);
            tracing::info!(sweep.id = %id, "sweep forgotten");
        }
        Ok(())
    }

    /// Sweeps per state (every state present, zero included).
    pub fn counts_by_state(&self) -> std::collections::BTreeMap<SweepState, usize> {
        let mut m: std::collections::BTreeMap<SweepState, usize> =
            SweepState::ALL.iter().map(|s| (*s, 0)).collect();
        for s in self.inner.sweeps.read().expect("sweep registry").values() {
            *m.entry(s.state()).or_default() += 1;
        }
        m
    }

    /// Starts the pool's threads, once.
    fn start_pool(&self) {
        let inner = &self.inner;
        inner.pool.started.call_once(|| {
            let n = match inner.limits.workers {
                0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
                n => n,
            };
            let mut started = 0;
            for k in 0..n {
                let (pool, cancel) = (inner.pool.clone(), inner.cancel.clone());
                let (done_tx, done_rx) = tokio::sync::oneshot::channel::<()>();
                let spawned = std::thread::Builder::new()
                    .name(format!("sweep-{k}"))
                    .spawn(move || {
                        let _done = done_tx;
                        super::actor::lower_thread_priority(SWEEP_NICE);
                        work(&pool, &cancel);
                    });
                match spawned {
                    Ok(_) => {
                        started += 1;
                        inner.tracker.spawn(async move {
                            let _ = done_rx.await;
                        });
                    }
                    Err(e) => tracing::warn!(error = %e, "could not start a sweep thread"),
                }
            }
            inner.pool.threads.store(started, Ordering::Release);
        });
    }
}

/// The next (sweep, run index) to run, waiting while there is none; `None` on shutdown.
fn take(pool: &Pool, cancel: &CancellationToken) -> Option<(Arc<Sweep>, u64)> {
    let mut queue = pool.queue.lock().expect("sweep queue");
    loop {
        if cancel.is_cancelled() {
            return None;
        }
        // Sweeps cancelled or with every run handed out leave the queue.
        while let Some(front) = queue.front() {
            if front.should_stop() || front.next.load(Ordering::Acquire) >= front.plan.runs() {
                queue.pop_front();
            } else {
                break;
            }
        }
        if let Some(sweep) = queue.front() {
            // Under the queue's lock: no two threads take one index, and none overshoots.
            let index = sweep.next.fetch_add(1, Ordering::AcqRel);
            return Some((sweep.clone(), index));
        }
        queue = pool.wake.wait_timeout(queue, IDLE).expect("sweep queue").0;
    }
}

/// A pool thread: runs runs until shutdown.
fn work(pool: &Pool, cancel: &CancellationToken) {
    while let Some((sweep, index)) = take(pool, cancel) {
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            sweep.started_run();
            let stop = || sweep.should_stop() || cancel.is_cancelled();
            // No directory: the server keeps no per-run files (`keep` is refused).
            if let Some(record) =
                runner::run_one_until(&sweep.plan, index, Path::new(""), false, &stop)
            {
                sweep.finished_run(record);
            }
        }));
        if let Err(panic) = outcome {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown".into());
            sweep.fail(&format!("run {index}: {what}"));
        }
    }
}

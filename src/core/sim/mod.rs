//! The simulation engine (MODEL §7): a fixed control sample Ts, n_sub RK4 sub-steps
//! of plant and observer together, the leader reference, scheduled and injected
//! events applied at sample boundaries, telemetry and the run summary.
//!
//! `Simulation::step` takes no hidden input: everything it uses is in the
//! scenario, the seed and the event log, so a run repeats bit for bit.
//!
//! One file per stage, as rapier's `pipeline/`; [`Simulation::step`] calls them in order:
//! * [`setup`]: the checked scenario turned into followers, tree and event queue;
//! * [`events`]: events due at the sample boundary, and the reconfigurations they cause;
//! * [`stepping`]: control in tree order, then plant and observer integrated together;
//! * [`statistics`]: the telemetry row and statistics of the sample, and the summary;
//! * [`output`]: the types a run hands out.

use std::collections::{BTreeMap, VecDeque};

use crate::core::control::{ControlDiagnostics, Controller};
use crate::core::error::SimError;
use crate::core::formation::Tree;
use crate::core::math::{Matrix6, Vector6};
use crate::core::observer::{EsoParams, EsoPowers, EsoState};
use crate::core::rng::SimRng;
use crate::core::scenario::{Event, LeaderReference, Scenario, Warning};
use crate::core::vehicle::current::Current;
use crate::core::vehicle::kinematics::Pose;
use crate::core::vehicle::params::VehicleModel;
use crate::core::vehicle::{Plant, PlantState};

mod comms;
mod events;
mod external;
mod multirate;
mod output;
mod setup;
mod statistics;
mod stepping;

pub use crate::core::scenario::step_for_time;
pub use comms::{
    CommsState, CommsSummary, DELIVERY_RATIO_SMOOTHING, FollowerComms, LinkView, PACKET_LOG_CAP,
    PacketRecord,
};
pub use external::{Estimate, ExternalCommand, Faults, Observation, ParentState, Reference};
pub use output::*;
pub use stepping::PARALLEL_FOLLOWERS;

use statistics::Stats;

/// Runs `work` on a thread of the pool, handed over once and waited for (at once when called
/// on one): the parallel stretches of the samples it steps then start from a pool thread that
/// takes its share, instead of each being handed to the pool and waited for (a 100-follower
/// run took 23 % less time so). A run whose samples are not shared ([`Simulation::shares_samples`])
/// loses by it: its serial work ran about 10 % slower on a pool thread than on the caller's.
/// The work runs at the pool's priority, not the caller's.
pub fn on_pool_thread<R: Send>(work: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| work())
}

/// One follower's plant, observer, controller and statistics.
struct Follower {
    id: u32,
    /// The true vehicle: model, actuators and external force.
    plant: Plant,
    nominal: VehicleModel,
    state: PlantState,
    /// The trigonometry of `state.eta` at the sample being run, computed once by the control
    /// stage and used by the statistics and the integration.
    pose: Pose,
    /// Why `pose` could not be computed at this sample (the control stage reports it).
    pose_error: Option<SimError>,
    /// The nominal `F(x1, x2_hat)` and `G(x1)` at this sample.
    model_f: Vector6,
    model_g: Matrix6,
    eso: EsoState,
    eso_t0: f64,
    controller: Box<dyn Controller>,
    slot: Option<[f64; 3]>,
    comm: bool,
    /// The leader reaches it through links up (always on the ideal channel).
    linked: bool,
    tau_cmd: Vector6,
    tau_sat: Vector6,
    tau_act: Vector6,
    u: Vector6,
    diag: Option<ControlDiagnostics>,
    /// Age of the parent message the last control used, s (over the acoustic channel only).
    message_age: Option<f64>,
    z1: Option<Vector6>,
    accel_est: Vector6,
    triggered: [bool; 6],
    /// Its state and estimates at the last sample run (the integration has moved `state` on).
    sampled: Sampled,
    /// The ρ∞ band of the follower's own controller, that settling is measured against.
    band: Vector6,
    stats: Stats,
}

impl Follower {
    fn active(&self) -> bool {
        self.comm && self.linked && self.slot.is_some()
    }

    /// [`Follower::prepare_control`] compiled for AVX2 (`core::wide`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn prepare_control_avx2(&mut self) {
        self.prepare_control()
    }

    /// The pose of the sample and the nominal model there: what control needs of the
    /// follower's own state alone.
    #[inline(always)]
    fn prepare_control(&mut self) {
        match Pose::new(&self.state.eta) {
            Ok(pose) => {
                self.pose = pose;
                self.pose_error = None;
                self.model_f = self.nominal.earth_f_pose(&pose, &self.eso.x2_hat);
                self.model_g = self.nominal.earth_g_pose(&pose);
            }
            Err(e) => self.pose_error = Some(e),
        }
    }
}

/// A follower's state, observer estimates, true lumped disturbance and saturated channels at
/// one sample.
#[derive(Debug, Clone, Copy, Default)]
struct Sampled {
    eta: [f64; 6],
    v: [f64; 6],
    x2_hat: [f64; 6],
    dl_hat: [f64; 6],
    dl_true: [f64; 6],
    saturated: [bool; 6],
}

/// A running simulation of one scenario.
pub struct Simulation {
    scenario: Scenario,
    ts: f64,
    h: f64,
    total_steps: u64,
    step: u64,
    leader: LeaderReference,
    followers: Vec<Follower>,
    index_of: BTreeMap<u32, usize>,
    tree: Tree,
    order: Vec<usize>,
    /// Each follower's parent by index, `None` for the leader (or out of the tree): kept with
    /// `tree`, so control does not look the parent up twice by id for every follower and sample.
    parent_index: Vec<Option<usize>>,
    /// The levels of the tree in `order`, for control level by level.
    levels: Vec<stepping::TreeLevel>,
    current: Current,
    current_rng: SimRng,
    eso_params: EsoParams,
    /// The coupled scheme's observer powers, prepared once (the multirate grid prepares its
    /// own with the rest of its grid).
    eso_powers: EsoPowers,
    /// The multirate scheme's grid, prepared once; `None` integrates coupled.
    multirate: Option<multirate::Multirate>,
    pending: BTreeMap<(u64, u64), (Event, bool)>,
    next_seq: u64,
    log: Vec<LogEntry>,
    reconfigurations: Vec<Reconfiguration>,
    telemetry: VecDeque<VehicleState>,
    /// Rows dropped from the front of `telemetry` so far (`max_rows`), so a row keeps one
    /// index over the run: `telemetry_dropped() + position`.
    telemetry_dropped: u64,
    /// Rows dropped from `telemetry` and not yet taken by [`Simulation::take_evicted_rows`],
    /// when a caller keeps them elsewhere (a server spills them to disk); None = discarded.
    evicted: Option<Vec<VehicleState>>,
    /// Time and current velocity of the last sample run (what the snapshot shows).
    sample_t: f64,
    sample_vc: [f64; 3],
    /// Trigger firings of the sample being stepped (reused, so a step does not allocate).
    fired: Vec<TriggerFiring>,
    warnings: Vec<Warning>,
    status: SimStatus,
    /// The follower a failed run failed on, if the failure was one follower's.
    failed_follower: Option<u32>,
    /// Commands given to external followers so far, in the order they applied.
    commands: Vec<ExternalCommand>,
    /// Recorded commands still to apply (a replay's), in sample order.
    scheduled_commands: VecDeque<ExternalCommand>,
    /// The commands come from a record, not a client.
    replaying: bool,
    /// The acoustic channel; `None` on the ideal one.
    comms: Option<Box<comms::Comms>>,
}

fn arr6(v: &Vector6) -> [f64; 6] {
    [v[0], v[1], v[2], v[3], v[4], v[5]]
}

/// Why a stage of a sample failed, and the follower it failed on, if one.
struct Failure {
    follower: Option<u32>,
    error: SimError,
}

impl From<SimError> for Failure {
    fn from(error: SimError) -> Self {
        Failure {
            follower: None,
            error,
        }
    }
}

fn follower_error(id: u32, e: SimError) -> Failure {
    let error = match e {
        SimError::Diverged(m) => SimError::Diverged(format!("follower {id}: {m}")),
        SimError::Singular { theta, cos_theta } => SimError::Diverged(format!(
            "follower {id}: Euler-angle singularity (theta = {theta:.4} rad, |cos theta| = {cos_theta:.1e})"
        )),
        other => SimError::Diverged(format!("follower {id}: {other}")),
    };
    Failure {
        follower: Some(id),
        error,
    }
}

impl Simulation {
    /// The scenario this run was built from (seed included).
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    /// Simulated time of the next sample, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.ts
    }
    /// Samples done.
    pub fn step_index(&self) -> u64 {
        self.step
    }
    /// Samples in the run.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }
    /// Control sample Ts, s.
    pub fn sample_time(&self) -> f64 {
        self.ts
    }
    /// Run status.
    pub fn status(&self) -> &SimStatus {
        &self.status
    }
    /// True once finished or failed.
    pub fn is_done(&self) -> bool {
        self.status != SimStatus::Running
    }
    /// The event log so far (applied events and reconfigurations).
    pub fn event_log(&self) -> &[LogEntry] {
        &self.log
    }
    /// Every reconfiguration so far, the initial tree first.
    pub fn reconfigurations(&self) -> &[Reconfiguration] {
        &self.reconfigurations
    }
    /// The telemetry rows kept (oldest first).
    pub fn telemetry(&self) -> &VecDeque<VehicleState> {
        &self.telemetry
    }
    /// Telemetry rows dropped so far from the front of [`Simulation::telemetry`] (its
    /// `max_rows` bound): the run-long index of the first row kept.
    pub fn telemetry_dropped(&self) -> u64 {
        self.telemetry_dropped
    }
    /// From now on, rows the `max_rows` bound drops are kept for [`Self::take_evicted_rows`]
    /// (`keep = true`) or discarded (`false`, the default).
    pub fn keep_evicted_rows(&mut self, keep: bool) {
        self.evicted = keep.then(Vec::new);
    }
    /// The rows dropped since the last call, oldest first (run-long indices continue from
    /// those taken before); empty unless [`Self::keep_evicted_rows`] is on.
    pub fn take_evicted_rows(&mut self) -> Vec<VehicleState> {
        self.evicted
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }
    /// The current communication tree.
    pub fn tree(&self) -> &Tree {
        &self.tree
    }
    /// Follower ids in scenario order.
    pub fn follower_ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.followers.iter().map(|f| f.id)
    }
    /// True when a sample's work is shared among the thread pool's threads (from
    /// [`PARALLEL_FOLLOWERS`] followers on): a caller that steps many samples at once does best
    /// to step them from a pool thread, by [`on_pool_thread`].
    pub fn shares_samples(&self) -> bool {
        self.followers.len() >= PARALLEL_FOLLOWERS
    }
    /// Runs one control sample and reports what happened in it. A numerical failure ends the
    /// run as `Failed`, never a panic.
    pub fn step(&mut self) -> StepReport<'_> {
        let log_before = self.log.len();
        self.fired.clear();
        let k = self.step;
        let t = self.time();
        if self.status == SimStatus::Running {
            if k >= self.total_steps {
                self.finish();
            } else if let Err(e) = self.advance() {
                self.status = SimStatus::Failed {
                    reason: format!("t = {t:.3} s: {}", e.error),
                };
                self.failed_follower = e.follower;
            } else if self.step >= self.total_steps {
                self.finish();
            }
        }
        StepReport {
            step: k,
            t,
            triggers: &self.fired,
            log: &self.log[log_before..],
            running: self.status == SimStatus::Running,
        }
    }

    /// Runs until the end (or failure); returns the final status.
    pub fn run_to_end(&mut self) -> &SimStatus {
        while self.step().running {}
        &self.status
    }

    fn finish(&mut self) {
        self.status = SimStatus::Finished;
    }

    /// The stages of one sample, in order: events due now, control (parents first), the
    /// sample's telemetry and statistics, then plant and observer over [t, t + Ts).
    fn advance(&mut self) -> Result<(), Failure> {
        let k = self.step;
        let t = self.time();
        self.apply_due_events(k, t)?;
        self.apply_scheduled_commands(k)?;
        self.receive_and_check_links(t, k)?;
        let vc = self.current.velocity_ned();
        self.control(t)?;
        self.transmit(k, t)?;
        self.record(k, t, &vc)?;
        self.integrate(t, &vc)?;
        self.current.step(&mut self.current_rng, self.ts);
        self.step += 1;
        Ok(())
    }

    /// Every vehicle at the last sample run, built as its telemetry row would be.
    pub fn snapshot(&self) -> Snapshot {
        let t = self.sample_t;
        let (eta_d, _, _) = self.leader.evaluate(t);
        Snapshot {
            t,
            step: self.step,
            total_steps: self.total_steps,
            status: self.status.clone(),
            leader: arr6(&eta_d),
            current: self.sample_vc,
            vehicles: self
                .followers
                .iter()
                .map(|f| self.vehicle_state(f))
                .collect(),
            comms: self.comms_state(),
        }
    }
}

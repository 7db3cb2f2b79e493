//! What a run hands out: its status, the report of one step, telemetry rows, the event log
//! and its reconfigurations, snapshots and the summary.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::core::comms::DropCounts;
use crate::core::scenario::Event;

use super::comms::{CommsState, CommsSummary};

/// Where a run stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum SimStatus {
    /// More samples to go.
    Running,
    /// Every sample has run.
    Finished,
    /// The run stopped on a numerical failure.
    Failed {
        /// What went wrong, where and when.
        reason: String,
    },
}

/// What one call of [`Simulation::step`](super::Simulation::step) did, as rapier's step reports
/// its events: the trigger instants of the sample and the event-log entries it appended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport<'a> {
    /// Index of the sample that ran (or would have run).
    pub step: u64,
    /// Its simulated time, s.
    pub t: f64,
    /// Followers whose event trigger fired at this sample, in scenario order.
    pub triggers: &'a [TriggerFiring],
    /// Event-log entries this step appended, in order: each applied event, then the
    /// reconfiguration it caused.
    pub log: &'a [LogEntry],
    /// Whether the run goes on.
    pub running: bool,
}

impl<'a> StepReport<'a> {
    /// The events applied at this sample.
    pub fn applied_events(&self) -> impl Iterator<Item = &'a Event> + 'a {
        self.log.iter().filter_map(|e| e.event.as_ref())
    }

    /// The reconfigurations made at this sample.
    pub fn reconfigurations(&self) -> impl Iterator<Item = &'a Reconfiguration> + 'a {
        self.log.iter().filter_map(|e| e.reconfiguration.as_ref())
    }
}

/// The channels of one follower whose event trigger fired at a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TriggerFiring {
    /// Follower id.
    pub vehicle: u32,
    /// Which channels fired.
    pub channels: [bool; 6],
}

/// One follower at one sample (earth frame unless said): the one vehicle-state type, used for
/// telemetry rows, the snapshot's vehicles, the Foxglove signals and the recordings. A value
/// that does not apply at the sample is `None` (null in JSON, an empty CSV cell).
///
/// State (`eta`, `v`), observer and control quantities belong to the same sample `t`: the
/// command is the one computed from that state and held over `[t, t + Ts)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// Simulated time of the sample, s.
    pub t: f64,
    /// Follower id.
    pub vehicle: u32,
    /// Pose η (m, rad).
    pub eta: [f64; 6],
    /// Body velocity ν (m/s, rad/s).
    pub v: [f64; 6],
    /// Observer estimate x̂₂ of η̇.
    pub x2_hat: [f64; 6],
    /// True lumped disturbance Dl.
    pub dl_true: [f64; 6],
    /// Observer estimate of Dl.
    pub dl_hat: [f64; 6],
    /// Formation error z₁ (None while out of formation).
    pub z1: Option<[f64; 6]>,
    /// Performance function ρ (None before the first control or while out of formation).
    pub rho: Option<[f64; 6]>,
    /// Lower bound −c_l ρ: the bound z₁ was checked against at this sample (on a violating
    /// sample, the one crossed; a restarted bound shows from the next sample).
    pub lower: Option<[f64; 6]>,
    /// Upper bound c_u ρ of the same check.
    pub upper: Option<[f64; 6]>,
    /// z₁ was outside `(lower, upper)` at this sample (active followers only).
    pub bound_violation: bool,
    /// Sliding variable s.
    pub s: Option<[f64; 6]>,
    /// Continuous control demand u, body frame.
    pub u: [f64; 6],
    /// Held (event-triggered) command τ before saturation, body frame.
    pub tau_cmd: [f64; 6],
    /// Actuator output τ_act at the sample (saturation and fault applied), body frame.
    pub tau_act: [f64; 6],
    /// Channels whose held command is at or past its limit
    /// ([`saturated`](crate::core::vehicle::actuator::saturated)).
    pub saturated: [bool; 6],
    /// Channels whose event trigger fired at this sample.
    pub triggered: [bool; 6],
    /// Parent id in the tree (0 = leader), None when out of the tree.
    pub parent: Option<u32>,
    /// In communication.
    pub comm: bool,
    /// In communication and holding a slot.
    pub active: bool,
    /// Slot offset relative to the leader, m, NED; None when unassigned.
    pub slot: Option<[f64; 3]>,
    /// An actuator fault has begun (its onset is at or before `t`).
    pub faulted: bool,
    /// Current velocity, m/s, NED.
    pub vc: [f64; 3],
    /// Age of the parent's message the command was computed from, s: over the acoustic
    /// channel, while in formation (None on the ideal channel, where it is always 0).
    #[serde(default)]
    pub message_age_s: Option<f64>,
}

impl VehicleState {
    /// The trigger channels as bits (bit k for channel k), as the CSV and figures count them.
    pub fn trigger_bits(&self) -> u8 {
        self.triggered
            .iter()
            .enumerate()
            .fold(0, |bits, (k, &on)| bits | (u8::from(on) << k))
    }
}

/// An entry of the event log: an applied event, or a reconfiguration it caused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogEntry {
    /// Simulated time it took effect, s.
    pub t: f64,
    /// Sample index it took effect at.
    pub step: u64,
    /// The event, for applied events.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub event: Option<Event>,
    /// The reconfiguration, for topology or formation changes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reconfiguration: Option<Reconfiguration>,
    /// True for events injected at run time (not in the scenario).
    pub injected: bool,
}

/// A change of the communication tree (and, for formation changes, of the slots).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reconfiguration {
    /// Simulated time, s.
    pub t: f64,
    /// Why the tree changed.
    pub cause: ReconfigurationCause,
    /// The vehicle concerned, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<u32>,
    /// follower id → parent id (0 = leader).
    pub parent: BTreeMap<u32, u32>,
    /// Tree cost under the scenario's metric, m.
    pub tree_cost: f64,
    /// follower id → slot index (formation changes only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub assignment: Option<BTreeMap<u32, usize>>,
    /// Hungarian cost, m (formation changes only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub assignment_cost: Option<f64>,
    /// Followers left without a slot.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub unassigned: Vec<u32>,
    /// The links whose loss (`link_timeout`) or return (`link_restored`) caused it.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub links: Vec<LinkReport>,
}

/// A link at the reconfiguration it caused, as the two nodes measured it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    /// The parent's side (0 = leader).
    pub from: u32,
    /// The child's side.
    pub to: u32,
    /// Time since the quieter direction last carried a packet, s.
    pub age_s: f64,
    /// The lower of the two ends' delivery ratios as they measure them, from gaps in the
    /// sequence numbers of the packets that did arrive (what ETX weights use).
    pub measured_ratio: f64,
    /// `from → to`, then `to → from`: what each direction carried over the run so far.
    pub directions: [LinkDirection; 2],
}

/// One direction of a link: the channel's record of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkDirection {
    /// Sender.
    pub from: u32,
    /// Receiver.
    pub to: u32,
    /// Time since a packet last arrived this way, s.
    pub silent_s: f64,
    /// Packets offered.
    pub sent: u64,
    /// Of them, received.
    pub delivered: u64,
    /// Of them, lost, by reason.
    pub dropped: DropCounts,
    /// `delivered / (delivered + dropped)`, if any was resolved.
    pub delivery_ratio: Option<f64>,
}

/// Why a reconfiguration happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReconfigurationCause {
    /// The tree the run starts with.
    Initial,
    /// A follower stopped communicating.
    CommLoss,
    /// A follower communicates again.
    CommRestore,
    /// New slots were assigned.
    FormationChange,
    /// Prim was rerun on demand.
    Recompute,
    /// A tree link carried no packet, one way or the other, for `stale_s` (acoustic channel).
    LinkTimeout,
    /// A follower the channel had left out can be reached again.
    LinkRestored,
}

impl ReconfigurationCause {
    /// The snake_case name, as serialised.
    pub fn as_str(self) -> &'static str {
        match self {
            ReconfigurationCause::Initial => "initial",
            ReconfigurationCause::CommLoss => "comm_loss",
            ReconfigurationCause::CommRestore => "comm_restore",
            ReconfigurationCause::FormationChange => "formation_change",
            ReconfigurationCause::Recompute => "recompute",
            ReconfigurationCause::LinkTimeout => "link_timeout",
            ReconfigurationCause::LinkRestored => "link_restored",
        }
    }
}

impl std::fmt::Display for ReconfigurationCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

/// Every vehicle at the last sample run, for dashboards and the REST state endpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Simulated time of the state shown (the last sample run; 0 before the first), s.
    pub t: f64,
    /// Samples done.
    pub step: u64,
    /// Samples in the run.
    pub total_steps: u64,
    /// Run status.
    pub status: SimStatus,
    /// Leader pose η_d at `t`.
    pub leader: [f64; 6],
    /// Current velocity at `t`, m/s, NED.
    pub current: [f64; 3],
    /// One entry per follower, in scenario order, all at `t`.
    pub vehicles: Vec<VehicleState>,
    /// The acoustic channel's links (absent on the ideal channel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub comms: Option<CommsState>,
}

/// Per-follower results (issue 4's `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowerSummary {
    /// Follower id.
    pub id: u32,
    /// First time the follower left the formation (comm loss, or left without a slot by a
    /// formation change), s; null if it never left.
    pub active_until_s: Option<f64>,
    /// Times the error left its bound: samples outside it after one inside (the PPFNTSMC
    /// restarts its bound at each, so there every sample outside is an exit).
    pub bound_exits: u64,
    /// Samples in formation at which the error was outside the bound in force.
    pub samples_outside_bound: u64,
    /// Max |z₁| over the final window, per channel (null if inactive then).
    pub max_abs_error_last_10s: Option<[f64; 6]>,
    /// Time after the start of the final formation phase at which every channel was last back inside the ρ∞ band, s.
    pub settling_time_s: Option<f64>,
    /// Why the final phase never settled (null when it did).
    pub unsettled_reason: Option<UnsettledReason>,
    /// What happened to this follower, in one word a sweep can count.
    pub outcome: Outcome,
    /// Every formation phase this follower took part in.
    pub phases: Vec<PhaseSummary>,
    /// Max |sat(τ)| per channel.
    pub max_abs_tau: [f64; 6],
    /// Fraction of active samples at which channel k was saturated (|τ_cmd,k| ≥ τ_max,k).
    pub saturated_fraction: [f64; 6],
    /// Trigger count per channel (active samples).
    pub triggers: [u64; 6],
    /// Triggers / active samples per channel.
    pub trigger_ratio: [f64; 6],
    /// Shortest interval between two triggers of one channel, s.
    pub min_inter_event_s: Option<f64>,
    /// Longest interval between two triggers of one channel, s.
    pub max_inter_event_s: Option<f64>,
    /// Observer RMS errors after `observer_settle_s`.
    pub observer_rms_error: ObserverRms,
    /// RMS of the true lumped disturbance over the same samples (scale for the error).
    pub disturbance_rms: [f64; 6],
}

/// Observer RMS errors per channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObserverRms {
    /// x̂₂ − η̇.
    pub velocity: [f64; 6],
    /// D̂l − Dl.
    pub disturbance: [f64; 6],
}

/// One formation phase of one follower (between reconfigurations).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseSummary {
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// Time from the start until every channel stayed inside the ρ∞ band, s (null if the phase
    /// ended with some channel outside).
    pub settling_time_s: Option<f64>,
    /// Why the phase never settled (null when it did).
    pub unsettled_reason: Option<UnsettledReason>,
    /// Largest overshoot past zero relative to the channel's error at the start, % (channels that started outside the band).
    pub overshoot_percent: f64,
}

/// The verdict on a follower or a run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "verdict", rename_all = "snake_case")]
pub enum Outcome {
    /// No bound violation, and every formation phase settled.
    Held,
    /// The error left its bound at least once.
    Violated,
    /// No violation, but some phase ended with the error outside the ρ∞ band.
    Unsettled,
    /// The run stopped on a numerical failure (of this follower, for a follower's verdict).
    Failed {
        /// What went wrong, where and when (the status's reason).
        reason: String,
    },
}

impl Outcome {
    /// The verdict's snake_case name, as serialised.
    pub fn verdict(&self) -> &'static str {
        match self {
            Outcome::Held => "held",
            Outcome::Violated => "violated",
            Outcome::Unsettled => "unsettled",
            Outcome::Failed { .. } => "failed",
        }
    }
}

impl UnsettledReason {
    /// The snake_case name, as serialised.
    pub fn as_str(self) -> &'static str {
        match self {
            UnsettledReason::LeftFormation => "left_formation",
            UnsettledReason::Reconfigured => "reconfigured",
            UnsettledReason::RunEnded => "run_ended",
            UnsettledReason::RunFailed => "run_failed",
            UnsettledReason::InProgress => "in_progress",
        }
    }
}

/// Why a formation phase ended with the error outside the ρ∞ band.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnsettledReason {
    /// The follower left the formation first (comm loss, or no slot after a formation change).
    LeftFormation,
    /// A reconfiguration restarted its performance function first.
    Reconfigured,
    /// The run ended first.
    RunEnded,
    /// The run stopped on a numerical failure first.
    RunFailed,
    /// The run goes on (a summary taken mid-run).
    InProgress,
}

/// The run summary (issue 4's `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// Seed.
    pub seed: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Samples run.
    pub samples: u64,
    /// Wall time of the simulation alone, s (filled by the caller that timed it).
    pub wall_time_s: Option<f64>,
    /// Final status.
    pub status: SimStatus,
    /// What happened in the run, in one word a sweep can count.
    pub outcome: Outcome,
    /// Per follower.
    pub followers: Vec<FollowerSummary>,
    /// Every tree or formation change, the initial tree first.
    pub reconfigurations: Vec<Reconfiguration>,
    /// What the acoustic channel carried and cost (absent on the ideal channel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub comms: Option<CommsSummary>,
}

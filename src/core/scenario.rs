//! Scenario description: serde types, validation with field-naming errors, and the
//! built-in presets (`paper`, `paper-literal`; MODEL §6, §9).
//!
//! Every choice the paper leaves open is a field here (see `docs/deviations.md`).
//!
//! Longer than 600 lines on purpose: each field's type, default, range check and preset value
//! sit in this one file, so a new scenario field is added (and reviewed) in one place.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use crate::core::control::ControllerConfig;
use crate::core::error::SimError;
use crate::core::formation::{self, InitialFormation, InitialMember};
use crate::core::math::Vector6;
use crate::core::observer::EsoParams;
use crate::core::vehicle::ExternalForce;
use crate::core::vehicle::actuator::ActuatorFault;
use crate::core::vehicle::current::{CurrentDiscretisation, CurrentParams};
use crate::core::vehicle::params::VehicleParams;

pub use crate::core::formation::CostMetric;

/// Names of the built-in presets, in the order `auvswarm scenario` lists them.
pub const PRESETS: &[&str] = &["paper", "paper-literal"];

/// Largest number of followers a scenario may have.
pub const MAX_FOLLOWERS: usize = 1000;
/// Largest number of control samples a scenario may ask for.
pub const MAX_SAMPLES: u64 = 50_000_000;

/// A complete, self-contained simulation scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Free-form name, echoed in the summary.
    #[serde(default = "default_name")]
    pub name: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Control sample Ts, s (MODEL §7: 0.01).
    #[serde(default = "default_ts")]
    pub ts_s: f64,
    /// RK4 sub-steps per control sample for plant and observer (h = Ts / n_sub; MODEL §7: 10).
    #[serde(default = "default_n_sub")]
    pub n_sub: u32,
    /// Seed of every random stream (current noise).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The true vehicle (every follower unless it overrides it).
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// Nominal model used by observer and controller = true model scaled by this (MODEL §1: 0.7).
    #[serde(default = "default_nominal_scale")]
    pub nominal_scale: f64,
    /// Actuator limits per channel, N (1-3) and N·m (4-6), body frame.
    #[serde(default = "default_tau_max")]
    pub tau_max: [f64; 6],
    /// The ocean current shared by the swarm.
    #[serde(default)]
    pub current: CurrentParams,
    /// Optional extra external force d(t), body frame.
    #[serde(default)]
    pub external_force: Option<ExternalForce>,
    /// The virtual leader's reference trajectory.
    #[serde(default)]
    pub leader: LeaderReference,
    /// The followers, with the paper's ids (1..N).
    pub followers: Vec<FollowerSpec>,
    /// The initial communication tree.
    #[serde(default)]
    pub tree: TreeSpec,
    /// How topology and formation changes are computed and what a lost vehicle does.
    #[serde(default)]
    pub reconfiguration: ReconfigurationParams,
    /// The formation controller and its gains.
    #[serde(default)]
    pub controller: ControllerConfig,
    /// The fixed-time extended state observer.
    #[serde(default)]
    pub observer: EsoParams,
    /// Events applied at sample boundaries.
    #[serde(default)]
    pub events: Vec<ScheduledEvent>,
    /// Telemetry and summary options.
    #[serde(default)]
    pub telemetry: TelemetryParams,
}

fn default_name() -> String {
    "custom".into()
}
fn default_ts() -> f64 {
    0.01
}
fn default_n_sub() -> u32 {
    10
}
fn default_seed() -> u64 {
    1
}
fn default_nominal_scale() -> f64 {
    0.7
}
fn default_tau_max() -> [f64; 6] {
    [300.0; 6]
}

/// One follower AUV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FollowerSpec {
    /// Vehicle id (>= 1; 0 is the leader).
    pub id: u32,
    /// Desired position relative to the leader, m, NED (x, y, z).
    pub slot: [f64; 3],
    /// Initial state.
    #[serde(default)]
    pub initial: InitialState,
    /// Performance-function start value ρ0 (MODEL §4), m or rad, all channels.
    #[serde(default = "default_rho0")]
    pub rho0: f64,
    /// Performance time Tp, s (MODEL §4).
    #[serde(default = "default_tp")]
    pub tp_s: f64,
    /// Actuator fault from the start (onset inside).
    #[serde(default)]
    pub fault: Option<ActuatorFault>,
    /// Per-vehicle override of the scenario's `vehicle`.
    #[serde(default)]
    pub vehicle: Option<VehicleParams>,
    /// Per-vehicle override of the scenario's `controller` (e.g. `{"kind": "open_loop", "tau": [...]}`).
    #[serde(default)]
    pub controller: Option<ControllerConfig>,
}

fn default_rho0() -> f64 {
    10.0
}
fn default_tp() -> f64 {
    10.0
}

/// Initial pose and velocity of a vehicle.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// Pose η: x, y, z (m, NED) and φ, θ, ψ (rad).
    #[serde(default)]
    pub eta: [f64; 6],
    /// Body velocity ν: u, v, w (m/s) and p, q, r (rad/s).
    #[serde(default)]
    pub v: [f64; 6],
}

/// Per-channel leader reference `a0 + a1·t + A·sin(ω·t + φ)` (MODEL §6 generalised).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LeaderReference {
    /// a0 per channel (m or rad).
    pub offset: [f64; 6],
    /// a1 per channel (m/s or rad/s).
    pub rate: [f64; 6],
    /// A per channel (m or rad).
    pub amplitude: [f64; 6],
    /// ω per channel, rad/s.
    pub omega: [f64; 6],
    /// φ per channel, rad.
    pub phase: [f64; 6],
}

impl Default for LeaderReference {
    /// The paper's leader: η_d = (6 sin 0.1t + 5, 5 cos 0.1t + 1, 0.5144 t, 0.2, 0, 0).
    fn default() -> Self {
        let half_pi = std::f64::consts::FRAC_PI_2;
        LeaderReference {
            offset: [5.0, 1.0, 0.0, 0.2, 0.0, 0.0],
            rate: [0.0, 0.0, 0.5144, 0.0, 0.0, 0.0],
            amplitude: [6.0, 5.0, 0.0, 0.0, 0.0, 0.0],
            omega: [0.1, 0.1, 0.0, 0.0, 0.0, 0.0],
            phase: [0.0, half_pi, 0.0, 0.0, 0.0, 0.0],
        }
    }
}

impl LeaderReference {
    /// η_d(t), its first and second time derivatives (earth frame).
    pub fn evaluate(&self, t: f64) -> (Vector6, Vector6, Vector6) {
        let mut pose = Vector6::zeros();
        let mut rate = Vector6::zeros();
        let mut accel = Vector6::zeros();
        for k in 0..6 {
            let arg = self.omega[k] * t + self.phase[k];
            let (s, c) = arg.sin_cos();
            let a = self.amplitude[k];
            let w = self.omega[k];
            pose[k] = self.offset[k] + self.rate[k] * t + a * s;
            rate[k] = self.rate[k] + a * w * c;
            accel[k] = -a * w * w * s;
        }
        (pose, rate, accel)
    }
}

/// The initial communication tree.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TreeSpec {
    /// Prim over the initial geometry (with the scenario's metric).
    #[default]
    Prim,
    /// Each follower's parent id (0 = leader).
    Explicit {
        /// follower id → parent id.
        #[serde(deserialize_with = "id_keyed_map")]
        parents: BTreeMap<u32, u32>,
    },
}

/// JSON object keys are strings; an internally tagged enum buffers them, so parse the ids here.
fn id_keyed_map<'de, D: serde::Deserializer<'de>>(d: D) -> Result<BTreeMap<u32, u32>, D::Error> {
    use serde::de::Error;
    let raw = BTreeMap::<String, u32>::deserialize(d)?;
    raw.into_iter()
        .map(|(k, v)| {
            k.trim().parse::<u32>().map(|k| (k, v)).map_err(|_| {
                D::Error::custom(format!("tree.parents: key {k:?} is not a vehicle id"))
            })
        })
        .collect()
}

/// What a follower does while out of communication (MODEL §6 [choice]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LostBehaviour {
    /// Zero thrust: the vehicle coasts with the current (passive, never diverges by itself).
    #[default]
    Drift,
    /// Keep applying the last command it received.
    HoldCommand,
}

/// Reconfiguration options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReconfigurationParams {
    /// Cost metric for Prim and Hungarian.
    pub metric: CostMetric,
    /// Behaviour of a vehicle that lost communication.
    pub lost_behaviour: LostBehaviour,
    /// Rebuild the tree with Prim on comm loss/restore (false: keep the tree, orphans go to the leader).
    pub rebuild_tree: bool,
}

impl Default for ReconfigurationParams {
    fn default() -> Self {
        ReconfigurationParams {
            metric: CostMetric::Slots,
            lost_behaviour: LostBehaviour::Drift,
            rebuild_tree: true,
        }
    }
}

/// Telemetry and summary options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TelemetryParams {
    /// Record one telemetry row per follower every this many samples (>= 1).
    pub every: u32,
    /// Observer errors enter the summary's RMS only after this time, s.
    pub observer_settle_s: f64,
    /// Window at the end of the run for `max_abs_error_last_10s`, s.
    pub final_window_s: f64,
    /// Keep at most this many telemetry rows in memory (oldest dropped first); 0 = no limit.
    pub max_rows: usize,
}

impl Default for TelemetryParams {
    fn default() -> Self {
        TelemetryParams {
            every: 1,
            observer_settle_s: 5.0,
            final_window_s: 10.0,
            max_rows: 0,
        }
    }
}

/// An event and the simulated time it takes effect (rounded up to the next sample boundary).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScheduledEvent {
    /// Simulated time, s.
    pub at: f64,
    /// What happens.
    #[serde(flatten)]
    pub event: Event,
}

impl<'de> Deserialize<'de> for ScheduledEvent {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        // `at` sits beside the tagged event fields; pull it out so the event itself
        // can keep deny_unknown_fields (serde's flatten cannot).
        let mut map = serde_json::Map::deserialize(d)?;
        let at = match map.remove("at") {
            None => return Err(D::Error::missing_field("at")),
            Some(v) => v
                .as_f64()
                .ok_or_else(|| D::Error::custom("at: must be a number of seconds"))?,
        };
        let event = Event::deserialize(serde_json::Value::Object(map)).map_err(D::Error::custom)?;
        Ok(ScheduledEvent { at, event })
    }
}

/// Something that happens to the swarm during a run.
// Deserialize by hand (below), so that an error inside an event keeps its field path.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// The vehicle stops communicating: it leaves the tree.
    CommLoss {
        /// Follower id.
        vehicle: u32,
    },
    /// The vehicle communicates again: it rejoins the tree.
    CommRestore {
        /// Follower id.
        vehicle: u32,
    },
    /// An actuator fault starts at the event time (replaces any earlier one).
    ActuatorFault {
        /// Follower id.
        vehicle: u32,
        /// Health e_k in (0, 1] per channel.
        health: [f64; 6],
        /// Bias τ̄ per channel, N or N·m.
        #[serde(default)]
        bias: [f64; 6],
        /// Severity af_k per channel, 1/s.
        #[serde(default = "default_severity")]
        severity: [f64; 6],
    },
    /// The vehicle's actuators are healthy again.
    ClearFault {
        /// Follower id.
        vehicle: u32,
    },
    /// New slots: Hungarian assigns followers to them, then Prim rebuilds the tree.
    FormationChange {
        /// Slots relative to the leader, m, NED.
        slots: Vec<[f64; 3]>,
    },
    /// New ocean-current parameters.
    Current {
        /// The new parameters.
        current: CurrentParams,
    },
    /// Rerun Prim over the current geometry (an on-demand rebuild, logged so replays repeat it).
    // Braces, not a unit variant: serde checks unknown fields only on struct variants.
    RecomputeTopology {},
}

fn default_severity() -> [f64; 6] {
    [1.0; 6]
}

/// Every event kind, as the `kind` tag names it.
pub const EVENT_KINDS: [&str; 7] = [
    "comm_loss",
    "comm_restore",
    "actuator_fault",
    "clear_fault",
    "formation_change",
    "current",
    "recompute_topology",
];

impl<'de> Deserialize<'de> for Event {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use crate::core::de::{fields, take_tag};
        use serde::de::Error;

        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Vehicle {
            vehicle: u32,
        }
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Fault {
            vehicle: u32,
            health: [f64; 6],
            #[serde(default)]
            bias: [f64; 6],
            #[serde(default = "default_severity")]
            severity: [f64; 6],
        }
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Slots {
            slots: Vec<[f64; 3]>,
        }
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct NewCurrent {
            current: CurrentParams,
        }
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Nothing {}

        let mut map = match serde_json::Value::deserialize(d)? {
            serde_json::Value::Object(map) => map,
            _ => {
                return Err(D::Error::custom(format!(
                    "an event is an object like {{\"kind\": \"comm_loss\", \"vehicle\": 2}}; kind is one of {}",
                    EVENT_KINDS.join(", ")
                )));
            }
        };
        let kind = take_tag(&mut map, "kind", &EVENT_KINDS).map_err(D::Error::custom)?;
        let event = match kind.as_str() {
            "comm_loss" => fields::<Vehicle>(map).map(|f| Event::CommLoss { vehicle: f.vehicle }),
            "comm_restore" => {
                fields::<Vehicle>(map).map(|f| Event::CommRestore { vehicle: f.vehicle })
            }
            "clear_fault" => {
                fields::<Vehicle>(map).map(|f| Event::ClearFault { vehicle: f.vehicle })
            }
            "actuator_fault" => fields::<Fault>(map).map(|f| Event::ActuatorFault {
                vehicle: f.vehicle,
                health: f.health,
                bias: f.bias,
                severity: f.severity,
            }),
            "formation_change" => {
                fields::<Slots>(map).map(|f| Event::FormationChange { slots: f.slots })
            }
            "current" => fields::<NewCurrent>(map).map(|f| Event::Current { current: f.current }),
            _ => fields::<Nothing>(map).map(|Nothing {}| Event::RecomputeTopology {}),
        };
        event.map_err(D::Error::custom)
    }
}

impl Event {
    /// The snake_case kind name.
    pub fn kind(&self) -> &'static str {
        match self {
            Event::CommLoss { .. } => "comm_loss",
            Event::CommRestore { .. } => "comm_restore",
            Event::ActuatorFault { .. } => "actuator_fault",
            Event::ClearFault { .. } => "clear_fault",
            Event::FormationChange { .. } => "formation_change",
            Event::Current { .. } => "current",
            Event::RecomputeTopology {} => "recompute_topology",
        }
    }

    /// The follower the event concerns, if any.
    pub fn vehicle(&self) -> Option<u32> {
        match self {
            Event::CommLoss { vehicle }
            | Event::CommRestore { vehicle }
            | Event::ActuatorFault { vehicle, .. }
            | Event::ClearFault { vehicle } => Some(*vehicle),
            _ => None,
        }
    }

    /// Checks what depends on the control sample `ts`, s: a new current must keep its discrete
    /// recursion stable (`mu Ts < 2`); `field` names the event in errors.
    pub fn validate_sample_time(&self, field: &str, ts: f64) -> Result<(), SimError> {
        match self {
            Event::Current { current } => {
                current.validate_sample_time(&format!("{field}.current.mu"), ts)
            }
            _ => Ok(()),
        }
    }

    /// Checks the event against the scenario's followers; `field` names it in errors.
    pub fn validate(&self, field: &str, follower_ids: &BTreeSet<u32>) -> Result<(), SimError> {
        if let Some(v) = self.vehicle()
            && !follower_ids.contains(&v)
        {
            return Err(SimError::invalid(
                format!("{field}.vehicle"),
                format!("no follower has id {v}"),
            ));
        }
        match self {
            Event::ActuatorFault {
                health,
                bias,
                severity,
                ..
            } => {
                for k in 0..6 {
                    if !(health[k].is_finite() && health[k] > 0.0 && health[k] <= 1.0) {
                        return Err(SimError::invalid(
                            format!("{field}.health[{k}]"),
                            format!("must be in (0, 1], got {}", health[k]),
                        ));
                    }
                    check_finite(&format!("{field}.bias[{k}]"), bias[k])?;
                    if !(severity[k].is_finite() && severity[k] > 0.0) {
                        return Err(SimError::invalid(
                            format!("{field}.severity[{k}]"),
                            format!("must be a positive rate in 1/s, got {}", severity[k]),
                        ));
                    }
                }
            }
            Event::FormationChange { slots } => validate_slots(&format!("{field}.slots"), slots)?,
            Event::Current { current } => current.validate(&format!("{field}.current"))?,
            _ => {}
        }
        Ok(())
    }
}

/// Checks a formation's slots (relative to the leader, m, NED); `field` names the list.
pub fn validate_slots(field: &str, slots: &[[f64; 3]]) -> Result<(), SimError> {
    if slots.is_empty() {
        return Err(SimError::invalid(
            field,
            "a formation needs at least one slot",
        ));
    }
    if slots.len() > MAX_FOLLOWERS {
        return Err(SimError::invalid(
            field,
            format!("at most {MAX_FOLLOWERS} slots"),
        ));
    }
    for (j, s) in slots.iter().enumerate() {
        for (c, x) in s.iter().enumerate() {
            check_finite(&format!("{field}[{j}][{c}]"), *x)?;
        }
        check_slot_place(
            &format!("{field}[{j}]"),
            s,
            slots[..j].iter().enumerate(),
            field,
        )?;
    }
    Ok(())
}

/// Closer than this, m, two slots (or a slot and the leader) are one point.
pub const SLOT_SEPARATION_M: f64 = 1e-6;

/// A slot must not be the leader's position (the origin of the slot frame) nor another
/// slot's: two vehicles ordered onto one point would collide, and the formation error
/// could not tell them apart. `earlier` are the slots before it, named under `list`.
fn check_slot_place<'a>(
    field: &str,
    slot: &[f64; 3],
    earlier: impl Iterator<Item = (usize, &'a [f64; 3])>,
    list: &str,
) -> Result<(), SimError> {
    let apart = |a: &[f64; 3], b: &[f64; 3]| {
        let d2: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
        d2.sqrt() >= SLOT_SEPARATION_M
    };
    if !apart(slot, &[0.0; 3]) {
        return Err(SimError::invalid(
            field,
            "[0, 0, 0] is the leader's own position (slots are offsets from the leader): give the follower an offset",
        ));
    }
    for (i, other) in earlier {
        if !apart(slot, other) {
            return Err(SimError::invalid(
                field,
                format!("the same point as {list}[{i}]: two vehicles cannot hold one slot"),
            ));
        }
    }
    Ok(())
}

/// The step index at which an event at time `at` takes effect: the first sample boundary at or after it.
pub fn step_for_time(at: f64, ts: f64) -> u64 {
    // The tolerance makes `k·Ts` map back to k despite rounding (replays rely on it).
    (at / ts - 1e-9).ceil().max(0.0) as u64
}

/// The sample at which an event given for simulated time `at` applies in a run of
/// `total_steps` samples of `ts` s that has done `now` samples: the first sample boundary
/// at or after `at`. Refused when `at` is not a time, is in the past, or falls at or after
/// the end (the event could never apply); `field` names `at` in the error.
pub fn event_sample(
    field: &str,
    at: f64,
    ts: f64,
    now: u64,
    total_steps: u64,
) -> Result<u64, SimError> {
    if !(at.is_finite() && at >= 0.0) {
        return Err(SimError::invalid(
            field,
            format!("must be a simulated time >= 0 s, got {at}"),
        ));
    }
    let step = step_for_time(at, ts);
    if step < now {
        return Err(SimError::invalid(
            field,
            format!(
                "{at} s is in the past (simulated time is {} s)",
                now as f64 * ts
            ),
        ));
    }
    if step >= total_steps {
        return Err(SimError::invalid(
            field,
            format!(
                "{at} s is not before the end of the run at {} s, so the event could never apply",
                total_steps as f64 * ts
            ),
        ));
    }
    Ok(step)
}

/// Errors unless `x` is finite.
pub fn check_finite(field: &str, x: f64) -> Result<(), SimError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(SimError::invalid(field, format!("must be finite, got {x}")))
    }
}

fn check_positive(field: &str, x: f64) -> Result<(), SimError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(
            field,
            format!("must be positive, got {x}"),
        ))
    }
}

/// A non-fatal remark from validation (for example a likely-infeasible ρ0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    /// Where.
    pub field: String,
    /// What.
    pub message: String,
}

impl Scenario {
    /// Number of control samples in the run.
    pub fn samples(&self) -> u64 {
        (self.duration_s / self.ts_s).round() as u64
    }

    /// Checks an event against this scenario (its followers); `field` names it in errors.
    /// Scheduled and injected events alike go through here.
    pub fn validate_event(&self, field: &str, event: &Event) -> Result<(), SimError> {
        let ids: BTreeSet<u32> = self.followers.iter().map(|f| f.id).collect();
        event.validate(field, &ids)?;
        event.validate_sample_time(field, self.ts_s)
    }

    /// Validates every field; returns warnings for legal but doubtful settings.
    pub fn validate(&self) -> Result<Vec<Warning>, SimError> {
        self.check().map(|c| c.warnings)
    }

    /// Validates every field and builds the initial formation once, for the engine to start
    /// from (so Prim over the initial geometry runs once per run).
    pub fn check(&self) -> Result<Checked, SimError> {
        self.check_fields()?;
        let formation = self.initial_formation()?;
        let mut warnings = Vec::new();
        // MODEL §4 feasibility rule: the funnel must start comfortably wider than the error.
        for (i, (f, z)) in self.followers.iter().zip(&formation.errors).enumerate() {
            let max_err = z.amax();
            if f.rho0 < 1.4 * max_err {
                warnings.push(Warning {
                    field: format!("followers[{i}].rho0"),
                    message: format!(
                        "rho0 = {} is below 1.4 × max|z1(0)| = {:.2}: the bound may close faster than the vehicle can follow",
                        f.rho0,
                        1.4 * max_err
                    ),
                });
            }
        }
        Ok(Checked {
            warnings,
            formation,
        })
    }

    /// The initial tree and the initial errors z₁(0) under it.
    pub fn initial_formation(&self) -> Result<InitialFormation, SimError> {
        let (eta_d, _, _) = self.leader.evaluate(0.0);
        let members: Vec<InitialMember> = self
            .followers
            .iter()
            .map(|f| InitialMember {
                id: f.id,
                eta: Vector6::from(f.initial.eta),
                slot: f.slot,
            })
            .collect();
        let explicit = match &self.tree {
            TreeSpec::Prim => None,
            TreeSpec::Explicit { parents } => Some(parents),
        };
        formation::initial_formation(self.reconfiguration.metric, &eta_d, &members, explicit)
    }

    fn check_fields(&self) -> Result<(), SimError> {
        check_positive("duration_s", self.duration_s)?;
        check_positive("ts_s", self.ts_s)?;
        if self.n_sub == 0 || self.n_sub > 1000 {
            return Err(SimError::invalid("n_sub", "must be between 1 and 1000"));
        }
        let samples = self.duration_s / self.ts_s;
        if samples > MAX_SAMPLES as f64 {
            // The field at fault: a sample time below the default is the one to raise if
            // the duration fits at the default sample time.
            let field = if self.ts_s < default_ts()
                && self.duration_s / default_ts() <= MAX_SAMPLES as f64
            {
                "ts_s"
            } else {
                "duration_s"
            };
            return Err(SimError::invalid(
                field,
                format!(
                    "duration_s / ts_s = {} s / {} s = {samples:.0} samples; a run has at most {MAX_SAMPLES}",
                    self.duration_s, self.ts_s
                ),
            ));
        }
        if samples < 1.0 {
            return Err(SimError::invalid("duration_s", "shorter than one sample"));
        }
        if !(self.nominal_scale.is_finite()
            && self.nominal_scale > 0.0
            && self.nominal_scale <= 10.0)
        {
            return Err(SimError::invalid("nominal_scale", "must be in (0, 10]"));
        }
        self.vehicle.validate("vehicle")?;
        for (k, t) in self.tau_max.iter().enumerate() {
            check_positive(&format!("tau_max[{k}]"), *t)?;
        }
        self.current.validate("current")?;
        if self.current.enabled {
            self.current.validate_sample_time("current.mu", self.ts_s)?;
        }
        if let Some(ext) = &self.external_force {
            ext.validate("external_force")?;
        }
        for (name, arr) in [
            ("offset", &self.leader.offset),
            ("rate", &self.leader.rate),
            ("amplitude", &self.leader.amplitude),
            ("omega", &self.leader.omega),
            ("phase", &self.leader.phase),
        ] {
            for (k, x) in arr.iter().enumerate() {
                check_finite(&format!("leader.{name}[{k}]"), *x)?;
            }
        }
        if self.followers.is_empty() {
            return Err(SimError::invalid(
                "followers",
                "at least one follower is needed",
            ));
        }
        if self.followers.len() > MAX_FOLLOWERS {
            return Err(SimError::invalid(
                "followers",
                format!(
                    "{} followers exceed the limit of {MAX_FOLLOWERS}",
                    self.followers.len()
                ),
            ));
        }
        let mut ids = BTreeSet::new();
        for (i, f) in self.followers.iter().enumerate() {
            let field = format!("followers[{i}]");
            if f.id == 0 {
                return Err(SimError::invalid(
                    format!("{field}.id"),
                    "0 is the leader's id",
                ));
            }
            if !ids.insert(f.id) {
                return Err(SimError::invalid(
                    format!("{field}.id"),
                    format!("id {} is used twice", f.id),
                ));
            }
            for (c, x) in f.slot.iter().enumerate() {
                check_finite(&format!("{field}.slot[{c}]"), *x)?;
            }
            // An open-loop follower holds no slot (its command ignores the formation).
            let holds_slot = |g: &FollowerSpec| {
                !matches!(
                    g.controller.as_ref().unwrap_or(&self.controller),
                    ControllerConfig::OpenLoop { .. }
                )
            };
            if holds_slot(f) {
                check_slot_place(
                    &format!("{field}.slot"),
                    &f.slot,
                    self.followers[..i]
                        .iter()
                        .enumerate()
                        .filter(|(_, g)| holds_slot(g))
                        .map(|(j, g)| (j, &g.slot)),
                    "followers",
                )?;
            }
            for k in 0..6 {
                check_finite(&format!("{field}.initial.eta[{k}]"), f.initial.eta[k])?;
                check_finite(&format!("{field}.initial.v[{k}]"), f.initial.v[k])?;
            }
            if f.initial.eta[4].cos().abs() < 1e-3 {
                return Err(SimError::invalid(
                    format!("{field}.initial.eta[4]"),
                    "pitch too close to ±90°: the Euler-angle kinematics are singular",
                ));
            }
            check_positive(&format!("{field}.rho0"), f.rho0)?;
            check_positive(&format!("{field}.tp_s"), f.tp_s)?;
            if let Some(fault) = &f.fault {
                fault.validate(&format!("{field}.fault"))?;
            }
            if let Some(v) = &f.vehicle {
                v.validate(&format!("{field}.vehicle"))?;
            }
            if let Some(c) = &f.controller {
                c.validate(&format!("{field}.controller"))?;
            }
        }
        self.controller.validate("controller")?;
        for (i, f) in self.followers.iter().enumerate() {
            let controller = f.controller.as_ref().unwrap_or(&self.controller);
            controller.validate_instance(f.rho0, f.tp_s, &format!("followers[{i}]"))?;
        }
        if let TreeSpec::Explicit { parents } = &self.tree {
            validate_explicit_tree(parents, &ids)?;
        }
        if self.telemetry.every == 0 {
            return Err(SimError::invalid("telemetry.every", "must be at least 1"));
        }
        check_finite(
            "telemetry.observer_settle_s",
            self.telemetry.observer_settle_s,
        )?;
        check_finite("telemetry.final_window_s", self.telemetry.final_window_s)?;
        self.observer.validate("observer")?;
        for (i, e) in self.events.iter().enumerate() {
            let field = format!("events[{i}]");
            // Scheduled before the run: only the time rule, not the end (a shortened copy
            // of a scenario keeps its later events; they stay pending).
            event_sample(&format!("{field}.at"), e.at, self.ts_s, 0, u64::MAX)?;
            self.validate_event(&field, &e.event)?;
        }
        Ok(())
    }
}

/// A scenario that passed validation, with what validation had to compute anyway.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    /// Legal but doubtful settings.
    pub warnings: Vec<Warning>,
    /// The initial tree and errors.
    pub formation: InitialFormation,
}

fn validate_explicit_tree(
    parents: &BTreeMap<u32, u32>,
    ids: &BTreeSet<u32>,
) -> Result<(), SimError> {
    for (child, parent) in parents {
        if !ids.contains(child) {
            return Err(SimError::invalid(
                format!("tree.parents.{child}"),
                format!("no follower has id {child}"),
            ));
        }
        if *parent != 0 && !ids.contains(parent) {
            return Err(SimError::invalid(
                format!("tree.parents.{child}"),
                format!("parent {parent} is neither the leader (0) nor a follower"),
            ));
        }
        if parent == child {
            return Err(SimError::invalid(
                format!("tree.parents.{child}"),
                "a vehicle cannot be its own parent",
            ));
        }
    }
    for id in ids {
        if !parents.contains_key(id) {
            return Err(SimError::invalid(
                "tree.parents",
                format!("follower {id} has no parent"),
            ));
        }
        // Walk up: a tree reaches the leader in at most |ids| steps.
        let mut cur = *id;
        for _ in 0..=ids.len() {
            cur = parents[&cur];
            if cur == 0 {
                break;
            }
        }
        if cur != 0 {
            return Err(SimError::invalid(
                "tree.parents",
                format!("follower {id} does not reach the leader: the parents form a cycle"),
            ));
        }
    }
    Ok(())
}

/// One line per preset, for `auvswarm scenario` and `GET /v1/presets`.
pub fn preset_description(name: &str) -> Option<&'static str> {
    match name {
        "paper" => Some(
            "The paper's five AUVs (sec. 4.1): actuator faults from 10 s and 50 s, AUV-1 loses communication at 20 s, a new four-slot formation at 70 s; 100 s.",
        ),
        "paper-literal" => Some(
            "The paper scenario with the printed gains, rho0 and trigger; expected to break its bounds.",
        ),
        _ => None,
    }
}

/// Looks a preset up by name.
pub fn preset(name: &str) -> Option<Scenario> {
    match name {
        "paper" => Some(paper()),
        "paper-literal" => Some(paper_literal()),
        _ => None,
    }
}

/// The paper's scenario (sec. 4.1, MODEL §6) with every [choice] and [deviation] of MODEL.md.
pub fn paper() -> Scenario {
    let xs = [10.0, 1.0, 0.0, 1.0, 6.0];
    let ys = [8.0, 5.0, 2.0, 1.0, 2.0];
    let zs = [7.0, 5.0, 2.0, 5.0, 5.0];
    let angles = [0.1, 0.0, 0.005, 0.01, 0.005];
    let us = [0.1, 0.2, 0.1, 0.2, 0.2];
    let vs = [0.1, 0.3, 0.3, 0.1, 0.1];
    let ws = [0.1, 0.0, 0.2, 0.2, 0.2];
    let pqr = [0.1, 0.1, 0.0, 0.1, 0.1];
    let slots = [
        [3.0, 4.0, 0.0],
        [-3.0, 4.0, 0.0],
        [-3.0, 8.0, 0.0],
        [3.0, 8.0, 0.0],
        [0.0, 12.0, 0.0],
    ];
    // rho0_4 = 16 instead of 12 (MODEL §4 deviation: 12 is violated at 0.44 s).
    let rho0 = [10.0, 10.0, 14.0, 16.0, 14.0];
    let tp = [8.0, 8.0, 10.0, 10.0, 11.0];
    let faults = [
        Some(ActuatorFault {
            onset_s: 10.0,
            severity: [1.0; 6],
            health: [0.5, 0.5, 0.5, 0.7, 0.7, 0.7],
            bias: [4.0; 6],
        }),
        Some(ActuatorFault {
            onset_s: 10.0,
            severity: [1.0; 6],
            health: [0.9; 6],
            bias: [10.0, 10.0, 10.0, 4.0, 4.0, 4.0],
        }),
        None,
        Some(ActuatorFault {
            onset_s: 50.0,
            severity: [1.0; 6],
            health: [0.7; 6],
            bias: [4.0; 6],
        }),
        None,
    ];
    let followers = (0..5)
        .map(|i| FollowerSpec {
            id: i as u32 + 1,
            slot: slots[i],
            initial: InitialState {
                eta: [xs[i], ys[i], zs[i], angles[i], angles[i], angles[i]],
                v: [us[i], vs[i], ws[i], pqr[i], pqr[i], pqr[i]],
            },
            rho0: rho0[i],
            tp_s: tp[i],
            fault: faults[i].clone(),
            vehicle: None,
            controller: None,
        })
        .collect();
    let parents = BTreeMap::from([(1, 0), (2, 1), (3, 2), (5, 3), (4, 1)]);
    Scenario {
        name: "paper".into(),
        duration_s: 100.0,
        ts_s: 0.01,
        n_sub: 10,
        seed: 1,
        vehicle: VehicleParams::default(),
        nominal_scale: 0.7,
        tau_max: [300.0; 6],
        // The white-noise reading of sec. 4.1 (docs/table5.md): only it reaches Table 5's counts.
        current: CurrentParams {
            discretisation: CurrentDiscretisation::Continuous,
            ..CurrentParams::default()
        },
        external_force: None,
        leader: LeaderReference::default(),
        followers,
        tree: TreeSpec::Explicit { parents },
        reconfiguration: ReconfigurationParams::default(),
        controller: ControllerConfig::default(),
        observer: EsoParams::default(),
        events: vec![
            ScheduledEvent {
                at: 20.0,
                event: Event::CommLoss { vehicle: 1 },
            },
            ScheduledEvent {
                at: 70.0,
                event: Event::FormationChange {
                    slots: vec![
                        [-3.0, 4.0, 0.0],
                        [0.0, 4.0, 0.0],
                        [3.0, 4.0, 0.0],
                        [0.0, 8.0, 0.0],
                    ],
                },
            },
        ],
        telemetry: TelemetryParams::default(),
    }
}

/// A generated swarm of `n` followers on a square lattice behind the leader (4 m spacing),
/// each starting 1 m off its slot, with the paper's vehicle, controller and current and a
/// Prim tree; for scaling studies.
pub fn swarm(n: usize) -> Scenario {
    let mut s = paper();
    s.name = format!("swarm-{n}");
    s.events.clear();
    s.tree = TreeSpec::Prim;
    let side = (n as f64).sqrt().ceil() as usize;
    let (eta_d, _, _) = LeaderReference::default().evaluate(0.0);
    s.followers = (0..n)
        .map(|i| {
            let slot = [
                4.0 * (i % side) as f64 - 2.0 * (side - 1) as f64,
                4.0 * (1 + i / side) as f64,
                0.0,
            ];
            let mut eta = [0.0; 6];
            for c in 0..3 {
                eta[c] = eta_d[c] + slot[c] + if c == i % 3 { 1.0 } else { 0.0 };
            }
            eta[3] = eta_d[3];
            FollowerSpec {
                id: i as u32 + 1,
                slot,
                initial: InitialState { eta, v: [0.0; 6] },
                rho0: 3.0,
                tp_s: 8.0,
                fault: None,
                vehicle: None,
                controller: None,
            }
        })
        .collect();
    s
}

/// The paper's scenario with the printed gains, ρ0 and trigger (expected to break its bounds; MODEL §9).
pub fn paper_literal() -> Scenario {
    let mut s = paper();
    s.name = "paper-literal".into();
    s.followers[3].rho0 = 12.0;
    s.controller = ControllerConfig::paper_literal();
    s.observer = EsoParams::paper_literal();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recompute_topology_refuses_unknown_fields() {
        let ok: ScheduledEvent =
            serde_json::from_value(serde_json::json!({"at": 3.0, "kind": "recompute_topology"}))
                .unwrap();
        assert_eq!(ok.event, Event::RecomputeTopology {});
        assert_eq!(
            serde_json::to_value(&ok.event).unwrap(),
            serde_json::json!({"kind": "recompute_topology"})
        );
        let bad = serde_json::from_value::<ScheduledEvent>(
            serde_json::json!({"at": 3.0, "kind": "recompute_topology", "vehicle": 2}),
        );
        assert!(bad.unwrap_err().to_string().contains("vehicle"));
    }

    #[test]
    fn presets_validate_and_round_trip() {
        for name in PRESETS {
            assert!(
                preset_description(name).is_some(),
                "{name} has no description"
            );
            let s = preset(name).unwrap();
            s.validate().unwrap();
            let text = serde_json::to_string(&s).unwrap();
            let back: Scenario = serde_json::from_str(&text).unwrap();
            assert_eq!(back, s, "{name} round-trips through JSON");
        }
    }

    #[test]
    fn generated_swarm_is_valid() {
        let s = swarm(10);
        assert_eq!(s.followers.len(), 10);
        assert!(s.validate().unwrap().is_empty());
    }

    #[test]
    fn literal_preset_warns_about_rho0_of_auv4() {
        // MODEL §4: |z1(0)| = 11 for AUV-4 against rho0 = 12.
        let w = paper_literal().validate().unwrap();
        assert!(w.iter().any(|w| w.field == "followers[3].rho0"), "{w:?}");
        assert!(
            paper()
                .validate()
                .unwrap()
                .iter()
                .all(|w| w.field != "followers[3].rho0")
        );
    }

    #[test]
    fn leader_matches_the_paper_formula() {
        let t = 3.7;
        let (p, v, a) = LeaderReference::default().evaluate(t);
        assert!((p[0] - (6.0 * (0.1 * t).sin() + 5.0)).abs() < 1e-12);
        assert!((p[1] - (5.0 * (0.1 * t).cos() + 1.0)).abs() < 1e-12);
        assert!((p[2] - 0.5144 * t).abs() < 1e-12);
        assert!((v[1] + 0.5 * (0.1 * t).sin()).abs() < 1e-12);
        assert!((a[0] + 0.06 * (0.1 * t).sin()).abs() < 1e-12);
    }

    #[test]
    fn events_parse_flat_with_at() {
        let e: ScheduledEvent =
            serde_json::from_str(r#"{"at": 5, "kind": "comm_loss", "vehicle": 2}"#).unwrap();
        assert_eq!(e.event, Event::CommLoss { vehicle: 2 });
        let bad = serde_json::from_str::<ScheduledEvent>(
            r#"{"at": 5, "kind": "comm_loss", "vehicle": 2, "x": 1}"#,
        );
        assert!(bad.unwrap_err().to_string().contains("unknown field"));
        assert!(
            serde_json::from_str::<ScheduledEvent>(r#"{"kind": "comm_loss", "vehicle": 2}"#)
                .is_err()
        );
    }

    #[test]
    fn validation_names_the_field() {
        let mut s = paper();
        s.followers[2].slot[1] = f64::INFINITY;
        let err = s.validate().unwrap_err().to_string();
        assert!(err.starts_with("followers[2].slot[1]"), "{err}");

        let mut s = paper();
        s.events.push(ScheduledEvent {
            at: 3.0,
            event: Event::CommLoss { vehicle: 9 },
        });
        let err = s.validate().unwrap_err().to_string();
        assert!(err.starts_with("events[2].vehicle"), "{err}");

        let mut s = paper();
        if let TreeSpec::Explicit { parents } = &mut s.tree {
            parents.insert(1, 5);
        }
        let err = s.validate().unwrap_err().to_string();
        assert!(err.contains("cycle"), "{err}");
    }
}

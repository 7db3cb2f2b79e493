//! Scenario description: serde types, validation with field-naming errors, and the
//! built-in presets (`paper`, `paper-literal`; MODEL §6, §9; the generated `swarm`).
//!
//! Every choice the paper leaves open is a field here (see `docs/deviations.md`).
//!
//! Where things live: this file holds the [`Scenario`] itself, its defaults and the size
//! limits; `parts` the types a scenario is made of (followers, leader, tree, reconfiguration,
//! telemetry); `events` the events of a run, their checks, the slot-place rule and the sample
//! an event applies at; `validate` the field checks, warnings and the initial formation;
//! `presets` the built-in scenarios, their parameters and the one builder from them;
//! `swarm` the generated swarm's layouts and parameter checks. A new scenario field touches
//! its type (here or in `parts`), its check in `validate` and its preset value in `presets`.

use serde::{Deserialize, Serialize};

use crate::core::comms::CommsParams;
use crate::core::control::ControllerConfig;
use crate::core::observer::EsoParams;
use crate::core::vehicle::ExternalForce;
use crate::core::vehicle::current::CurrentParams;
use crate::core::vehicle::params::VehicleParams;

pub use crate::core::formation::CostMetric;

mod events;
mod parts;
mod presets;
mod swarm;
mod validate;

pub use events::{
    EVENT_KINDS, Event, SLOT_SEPARATION_M, ScheduledEvent, event_sample, step_for_time,
    validate_slots,
};
pub use parts::{
    FollowerSpec, InitialState, IntegrationParams, IntegrationScheme, LeaderReference,
    LostBehaviour, ObserverMethod, ReconfigurationParams, TelemetryParams, TreeSpec,
};
pub use presets::{
    PRESET_PARAMETERS, PRESETS, PresetParams, build_preset, paper, paper_literal, preset,
    preset_description, preset_parameters,
};
pub use swarm::{
    DEFAULT_SWARM_FOLLOWERS, DEFAULT_SWARM_SPACING_M, MAX_SWARM_SPACING_M,
    MAX_SWARM_START_OFFSET_M, MIN_SWARM_SPACING_M, SwarmLayout, SwarmParams, swarm, swarm_slots,
};
pub use validate::{Checked, Warning, check_finite};

/// Largest number of followers a scenario may have.
pub const MAX_FOLLOWERS: usize = 1000;
/// Largest number of followers on an acoustic channel: every node broadcasts to every
/// other, so its work per message round grows as the square of the swarm.
pub const MAX_ACOUSTIC_FOLLOWERS: usize = 100;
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
    /// How plant and observer are integrated over a sample (MODEL §7, `docs/integration.md`).
    #[serde(default)]
    pub integration: IntegrationParams,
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
    /// The communication channel between the vehicles (default ideal: the paper's instant,
    /// lossless links; docs/comms.md).
    #[serde(default, skip_serializing_if = "CommsParams::is_ideal")]
    pub comms: CommsParams,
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

impl Scenario {
    /// Number of control samples in the run.
    pub fn samples(&self) -> u64 {
        (self.duration_s / self.ts_s).round() as u64
    }

    /// True when some follower's command comes from outside the engine (`kind: external`).
    pub fn has_external_controller(&self) -> bool {
        self.followers.iter().any(|f| {
            matches!(
                f.controller.as_ref().unwrap_or(&self.controller),
                ControllerConfig::External(_)
            )
        })
    }
}

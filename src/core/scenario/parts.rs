//! The scenario's component types: followers and their initial state, the leader's
//! reference, the initial tree, reconfiguration and telemetry options.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::core::control::ControllerConfig;
use crate::core::math::Vector6;
use crate::core::vehicle::actuator::ActuatorFault;
use crate::core::vehicle::params::VehicleParams;

use super::CostMetric;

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

#[cfg(test)]
mod tests {
    use super::*;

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
}

/// How plant and observer are integrated over one control sample (MODEL §7,
/// `docs/integration.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegrationParams {
    /// The scheme; `coupled` is the one every result before it was computed with.
    pub scheme: IntegrationScheme,
    /// `multirate` only: RK4 steps of the plant per sample (the observer takes `n_sub`, a
    /// multiple of this).
    pub plant_steps: u32,
    /// `multirate` only: the observer's Runge-Kutta method over each of its `n_sub` steps.
    pub observer_method: ObserverMethod,
}

impl Default for IntegrationParams {
    fn default() -> Self {
        IntegrationParams {
            scheme: IntegrationScheme::Coupled,
            plant_steps: 1,
            observer_method: ObserverMethod::Rk4,
        }
    }
}

/// The observer's Runge-Kutta method in the multirate scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObserverMethod {
    /// Classical fourth-order Runge-Kutta, four evaluations per step.
    Rk4,
    /// Kutta's third-order method, three evaluations per step.
    Rk3,
}

/// The integration schemes of [`IntegrationParams`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegrationScheme {
    /// Plant and observer as one state: `n_sub` RK4 steps of `h = Ts / n_sub` (MODEL §7).
    Coupled,
    /// The plant in `plant_steps` RK4 steps per sample; the observer in `n_sub` RK4 steps
    /// against the plant's pose interpolated (cubic Hermite) over each plant step, with its
    /// model term `F + G sat(τ)` evaluated once per observer step.
    Multirate,
}

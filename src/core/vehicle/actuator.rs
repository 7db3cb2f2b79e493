//! Actuators (MODEL §1, paper eq. 3-5): per-channel saturation `sat(τ)` and the additive fault
//! `τ_F = B(t) ((E − I) sat(τ) + τ̄)` with `b_k(t) = 1 − exp(−af_k (t − Tf))` after the onset, so the
//! output applied to the plant is `τ_act = sat(τ) + τ_F` (not saturated again).

use serde::{Deserialize, Serialize};

use crate::core::error::SimError;
use crate::core::math::Vector6;

/// Above this exponent `1 − exp(−x)` rounds to exactly 1.0 in f64 (e^{−37.5} is below half an
/// ulp of 1), so skipping `exp` there changes no bit of the result.
const EXP_SATURATED: f64 = 40.0;

/// One actuator fault (paper eq. 4-5): onset time, severity, health and bias per channel
/// `[surge, sway, heave, roll, pitch, yaw]`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActuatorFault {
    /// Onset time Tf, s of simulated time; the fault has no effect before it.
    pub onset_s: f64,
    /// Fault severity af_k > 0, 1/s: the rate of `b_k(t) = 1 − exp(−af_k (t − Tf))`.
    pub severity: [f64; 6],
    /// Actuator health e_k in (0, 1] (diagonal of E); 1 is a healthy channel.
    pub health: [f64; 6],
    /// Additive bias τ̄_k, N (channels 1-3) or N·m (channels 4-6), body frame.
    pub bias: [f64; 6],
}

impl ActuatorFault {
    /// Checks every value; the error names the field under `field`, e.g. `faults[0].health[3]`.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        if !self.onset_s.is_finite() || self.onset_s < 0.0 {
            return Err(SimError::invalid(
                format!("{field}.onset_s"),
                format!("must be finite and >= 0 (got {})", self.onset_s),
            ));
        }
        for k in 0..6 {
            let af = self.severity[k];
            if !(af.is_finite() && af > 0.0) {
                return Err(SimError::invalid(
                    format!("{field}.severity[{k}]"),
                    format!("must be finite and > 0, 1/s (got {af})"),
                ));
            }
            let e = self.health[k];
            if !(e > 0.0 && e <= 1.0) {
                return Err(SimError::invalid(
                    format!("{field}.health[{k}]"),
                    format!("must be in (0, 1] (got {e})"),
                ));
            }
            if !self.bias[k].is_finite() {
                return Err(SimError::invalid(
                    format!("{field}.bias[{k}]"),
                    format!("must be finite (got {})", self.bias[k]),
                ));
            }
        }
        Ok(())
    }

    /// `b_k(t)`: 0 before the onset, `1 − exp(−af_k (t − Tf))` from it on (paper eq. 5).
    #[inline]
    pub fn profile(&self, t: f64) -> Vector6 {
        let mut b = Vector6::zeros();
        if t < self.onset_s {
            return b;
        }
        let dt = t - self.onset_s;
        // Channels usually share one severity: reuse the previous exp instead of recomputing it.
        let mut last_af = f64::NAN;
        let mut last_b = 0.0;
        for k in 0..6 {
            let af = self.severity[k];
            if af != last_af {
                let x = af * dt;
                last_b = if x > EXP_SATURATED {
                    1.0
                } else {
                    1.0 - (-x).exp()
                };
                last_af = af;
            }
            b[k] = last_b;
        }
        b
    }
}

/// Which channels are saturated: the held command reaches its limit, `|τ_cmd,k| ≥ τ_max,k`, so
/// `sat(τ)` delivers the limit instead of the command (paper eq. 3). The one definition of
/// "saturated" that the summary, recordings and the live stream use; a fault's effect on the
/// output does not enter it.
pub fn saturated(tau_cmd: &[f64; 6], tau_max: &[f64; 6]) -> [bool; 6] {
    std::array::from_fn(|k| tau_cmd[k].abs() >= tau_max[k])
}

/// The thrusters of one vehicle: saturation limits and an optional (scheduled) fault.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Actuators {
    /// Saturation limit τ_max,k > 0 per channel, N (1-3) or N·m (4-6), body frame.
    pub tau_max: Vector6,
    /// The fault, if any; set or replace it at any time (its `onset_s` schedules it).
    pub fault: Option<ActuatorFault>,
}

impl Default for Actuators {
    /// The paper's limits, τ_max = 300 N and 300 N·m on every channel (MODEL §1), no fault.
    fn default() -> Self {
        Actuators {
            tau_max: Vector6::repeat(300.0),
            fault: None,
        }
    }
}

impl Actuators {
    /// Checks τ_max > 0 on every channel and the fault; errors name the field under `field`.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        for k in 0..6 {
            let m = self.tau_max[k];
            if m.is_nan() || m <= 0.0 {
                return Err(SimError::invalid(
                    format!("{field}.tau_max[{k}]"),
                    format!("must be > 0 (got {m})"),
                ));
            }
        }
        if let Some(f) = &self.fault {
            f.validate(&format!("{field}.fault"))?;
        }
        Ok(())
    }

    /// `sat(τ)_k = sign(τ_k) τ_max,k` if |τ_k| ≥ τ_max,k, else τ_k (paper eq. 3), per channel.
    #[inline]
    pub fn saturate(&self, tau: &Vector6) -> Vector6 {
        // Written out rather than `clamp`, which panics on a NaN or negative limit.
        tau.zip_map(&self.tau_max, |x, m| {
            if x >= m {
                m
            } else if x <= -m {
                -m
            } else {
                x
            }
        })
    }

    /// [`saturated`] for the held command `tau_cmd` under these limits.
    #[inline]
    pub fn saturated(&self, tau_cmd: &Vector6) -> [bool; 6] {
        let arr = |v: &Vector6| std::array::from_fn(|k| v[k]);
        saturated(&arr(tau_cmd), &arr(&self.tau_max))
    }

    /// A fault is set and its onset is at or before `t` (what `faulted` reports).
    #[inline]
    pub fn faulted_at(&self, t: f64) -> bool {
        self.fault.as_ref().is_some_and(|f| f.onset_s <= t)
    }

    /// The fault-time distribution `b_k(t)` (paper eq. 5); zero without a fault.
    #[inline]
    pub fn fault_profile(&self, t: f64) -> Vector6 {
        match &self.fault {
            Some(f) => f.profile(t),
            None => Vector6::zeros(),
        }
    }

    /// Applied output `τ_act = sat(τ) + B(t) ((E − I) sat(τ) + τ̄)` at time `t`, s (paper eq. 3-4).
    #[inline]
    pub fn output(&self, tau_sat: &Vector6, t: f64) -> Vector6 {
        let Some(f) = &self.fault else {
            return *tau_sat;
        };
        if t < f.onset_s {
            return *tau_sat;
        }
        let b = f.profile(t);
        let mut out = *tau_sat;
        for k in 0..6 {
            out[k] += b[k] * ((f.health[k] - 1.0) * tau_sat[k] + f.bias[k]);
        }
        out
    }
}

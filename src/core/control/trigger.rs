//! The per-channel event trigger (paper eq. 44-46, MODEL §5).
//!
//! The actuator holds `tau_k = u(t_k)` until the channel fires again; at every
//! control sample the measurement error `de = u(t_k) - u(t)` is checked per
//! channel against one of three policies:
//!
//! * `paper` (eq. 46 as printed): fire when
//!   `0.5 a_id lmax(G) lmax(B) (s_k² + de_k²) - delta (sigma1 |eps1_k| + sigma2 |eps2_k|) |s_k| - sigma3 e^(-gamma t) >= 0`;
//! * `relative` (Xing et al., IEEE TAC 2017): fire when `|de_k| >= m |u_k| + d0`;
//! * `periodic`: fire at every sample.
//!
//! The first sample always fires (`t_0` of eq. 45).

use crate::core::error::SimError;
use crate::core::math::Vector6;
use serde::{Deserialize, Serialize};

/// The trigger policy and its constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "policy", rename_all = "snake_case", deny_unknown_fields)]
pub enum TriggerParams {
    /// Eq. 46 as printed.
    Paper {
        /// `sigma3`, the decaying threshold amplitude.
        #[serde(default = "default_sigma3")]
        sigma3: f64,
        /// `gamma`, its decay rate, 1/s.
        #[serde(default = "default_gamma")]
        gamma: f64,
    },
    /// Relative threshold `|de| >= m |u| + d0`.
    Relative {
        /// Relative part `m` (dimensionless).
        #[serde(default = "default_m")]
        m: f64,
        /// Absolute part `d0`, N (forces) or N·m (torques).
        #[serde(default = "default_d0")]
        d0: f64,
    },
    /// Fire at every sample (time-triggered).
    Periodic,
}

fn default_sigma3() -> f64 {
    1.25
}
fn default_gamma() -> f64 {
    2.0
}
fn default_m() -> f64 {
    0.05
}
fn default_d0() -> f64 {
    1.0
}

impl Default for TriggerParams {
    /// The preset `paper`: the MODEL §5 deviation `relative`, m = 0.05, d0 = 1 N.
    fn default() -> Self {
        TriggerParams::Relative {
            m: default_m(),
            d0: default_d0(),
        }
    }
}

impl TriggerParams {
    /// The printed trigger: eq. 46 with sigma3 = 1.25, gamma = 2.
    pub fn paper_literal() -> Self {
        TriggerParams::Paper {
            sigma3: default_sigma3(),
            gamma: default_gamma(),
        }
    }

    /// Range checks; `field` prefixes the reported location.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        let check = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(SimError::invalid(
                    format!("{field}.{name}"),
                    "must be finite and >= 0",
                ))
            }
        };
        match *self {
            TriggerParams::Paper { sigma3, gamma } => {
                check("sigma3", sigma3)?;
                check("gamma", gamma)
            }
            TriggerParams::Relative { m, d0 } => {
                check("m", m)?;
                check("d0", d0)
            }
            TriggerParams::Periodic => Ok(()),
        }
    }
}

/// The quantities of one sample that eq. 46 needs besides `u` and the held command.
#[derive(Debug, Clone, Copy)]
pub struct TriggerInputs<'a> {
    /// Time since the controller started, s (the `t` of `e^(-gamma t)`).
    pub t: f64,
    /// In-degree weight `a_id`.
    pub a_id: f64,
    /// Spectral norm of G; only read when [`EventTrigger::needs_lmax_g`].
    pub lmax_g: f64,
    /// `lmax(B) = max_k B_kk`.
    pub lmax_b: f64,
    /// Sliding variable `s`.
    pub s: &'a Vector6,
    /// Transformed error `eps1`.
    pub eps1: &'a Vector6,
    /// Transformed error rate `eps2`.
    pub eps2: &'a Vector6,
    /// `delta` of the law.
    pub delta: f64,
    /// `sigma1` of the law.
    pub sigma1: f64,
    /// `sigma2` of the law.
    pub sigma2: f64,
}

/// The event trigger's state: the held command and whether a command exists.
#[derive(Debug, Clone, PartialEq)]
pub struct EventTrigger {
    params: TriggerParams,
    held: Vector6,
    started: bool,
}

impl EventTrigger {
    /// A trigger with no command yet (its first update fires every channel).
    pub fn new(params: &TriggerParams) -> Self {
        Self {
            params: params.clone(),
            held: Vector6::zeros(),
            started: false,
        }
    }

    /// True when the policy reads `lmax(G)` (so the caller computes it only then).
    pub fn needs_lmax_g(&self) -> bool {
        matches!(self.params, TriggerParams::Paper { .. })
    }

    /// The held command `u(t_k)`.
    pub fn held(&self) -> &Vector6 {
        &self.held
    }

    /// Decide per channel from the new demand `u`; fired channels take `u_k`.
    /// Returns the fired flags; the held command is updated in place.
    pub fn update(&mut self, u: &Vector6, inp: &TriggerInputs<'_>) -> [bool; 6] {
        let mut fired = [true; 6];
        if self.started {
            match self.params {
                TriggerParams::Periodic => {}
                TriggerParams::Relative { m, d0 } => {
                    for k in 0..6 {
                        let de = self.held[k] - u[k];
                        fired[k] = relative_fires(de, u[k], m, d0);
                    }
                }
                TriggerParams::Paper { sigma3, gamma } => {
                    let coef = 0.5 * inp.a_id * inp.lmax_g * inp.lmax_b;
                    let decay = sigma3 * (-gamma * inp.t).exp();
                    for k in 0..6 {
                        let de = self.held[k] - u[k];
                        let f = paper_condition(
                            coef,
                            inp.s[k],
                            de,
                            inp.delta
                                * (inp.sigma1 * inp.eps1[k].abs() + inp.sigma2 * inp.eps2[k].abs()),
                            decay,
                        );
                        fired[k] = f >= 0.0;
                    }
                }
            }
        }
        self.started = true;
        for k in 0..6 {
            if fired[k] {
                self.held[k] = u[k];
            }
        }
        fired
    }
}

/// `|de| >= m |u| + d0` (the relative-threshold rule).
#[inline]
pub fn relative_fires(de: f64, u: f64, m: f64, d0: f64) -> bool {
    de.abs() >= m * u.abs() + d0
}

/// `f = coef (s² + de²) - robust |s| - decay` (eq. 46 for one channel), with
/// `coef = 0.5 a_id lmax(G) lmax(B)`, `robust = delta (sigma1 |eps1| + sigma2 |eps2|)`,
/// `decay = sigma3 e^(-gamma t)`.
#[inline]
pub fn paper_condition(coef: f64, s: f64, de: f64, robust: f64, decay: f64) -> f64 {
    coef * (s * s + de * de) - robust * s.abs() - decay
}

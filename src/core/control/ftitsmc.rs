//! The comparison controller FTITSMC (paper sec. 4.2, ref. [24]; MODEL §8).
//!
//! ```text
//! s     = z2 + ∫ (k1 G1(z1) + k2 G2(z2)) dt,   Gj(x) = sig^alpha(x) + sig^beta(x)
//! u     = G^-1 ( -F + (x2_dot_p - k1 G1(z1) - k2 G2(z2) - g1 sig^r1(s) - g2 sign(s)) / a_id ) - G^-1 Dl_hat
//! ```
//!
//! which gives `s_dot = -g1 sig^r1(s) - g2 sign(s)` on the nominal model.
//! The integral is a trapezoid over the control samples and resets on every
//! restart [choice]; the controller is time-triggered (every sample fires).
//! It keeps a performance function only to report `rho` and bound exits for
//! comparison plots (Fig. 17); the bound does not enter the law and is not
//! restarted on an exit.

use super::performance::{PerformanceFunction, PerformanceParams};
use super::{
    ControlDiagnostics, ControlOutput, Controller, FollowerSignals, check_signals, finite6,
    solve6_pair,
};
use crate::core::error::SimError;
use crate::core::math::{Vector6, sig, sig6};
use crate::core::wide;
use serde::{Deserialize, Serialize};

/// Gains of FTITSMC (paper sec. 4.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FtitsmcParams {
    /// Gain `k1` on `G1(z1)`.
    pub k1: f64,
    /// Gain `k2` on `G2(z2)`.
    pub k2: f64,
    /// Exponent `alpha` in (0, 1).
    pub alpha: f64,
    /// Exponent `beta` > 1.
    pub beta: f64,
    /// Reaching gain `gamma1` on `sig^r1(s)`.
    pub gamma1: f64,
    /// Reaching gain `gamma2` on `sign(s)`.
    pub gamma2: f64,
    /// Reaching exponent `r1` in (0, 1) [choice: not printed].
    pub r1: f64,
    /// The performance function reported for comparison only.
    pub performance: PerformanceParams,
}

impl Default for FtitsmcParams {
    /// Paper sec. 4.2: k1 = k2 = 1.2, alpha 0.95, beta 1.05, gamma1 = gamma2 = 1.2; r1 = 0.5 [choice].
    fn default() -> Self {
        Self {
            k1: 1.2,
            k2: 1.2,
            alpha: 0.95,
            beta: 1.05,
            gamma1: 1.2,
            gamma2: 1.2,
            r1: 0.5,
            performance: PerformanceParams::default(),
        }
    }
}

impl FtitsmcParams {
    /// Range checks; `field` prefixes the reported location.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        let f = |name: &str| format!("{field}.{name}");
        for (name, v) in [
            ("k1", self.k1),
            ("k2", self.k2),
            ("alpha", self.alpha),
            ("beta", self.beta),
            ("gamma1", self.gamma1),
            ("gamma2", self.gamma2),
            ("r1", self.r1),
        ] {
            if !v.is_finite() {
                return Err(SimError::invalid(f(name), "must be finite"));
            }
        }
        for (name, v) in [("k1", self.k1), ("k2", self.k2), ("gamma1", self.gamma1)] {
            if v <= 0.0 {
                return Err(SimError::invalid(f(name), "must be > 0"));
            }
        }
        if self.gamma2 < 0.0 {
            return Err(SimError::invalid(f("gamma2"), "must be >= 0"));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(SimError::invalid(f("alpha"), "must be in (0, 1)"));
        }
        if self.beta <= 1.0 {
            return Err(SimError::invalid(f("beta"), "must be > 1"));
        }
        if !(self.r1 > 0.0 && self.r1 < 1.0) {
            return Err(SimError::invalid(f("r1"), "must be in (0, 1)"));
        }
        self.performance.validate(&f("performance"))
    }

    fn g_of(&self, x: &Vector6) -> Vector6 {
        sig6(x, self.alpha) + sig6(x, self.beta)
    }
}

/// FTITSMC for one follower.
#[derive(Debug, Clone)]
pub struct Ftitsmc {
    p: FtitsmcParams,
    perf: PerformanceFunction,
    /// The integral term of the surface.
    integral: Vector6,
    /// Integrand at the previous sample (None right after a (re)start).
    prev_integrand: Option<Vector6>,
}

impl Ftitsmc {
    /// A controller starting at `t0`; `rho0`, `tp`, `z1_0` set up the reported bound only.
    pub fn new(
        p: &FtitsmcParams,
        rho0: f64,
        tp: f64,
        t0: f64,
        z1_0: &Vector6,
        _tau_max: &Vector6,
    ) -> Self {
        Self {
            p: p.clone(),
            perf: PerformanceFunction::new(&p.performance, rho0, tp, t0, z1_0),
            integral: Vector6::zeros(),
            prev_integrand: None,
        }
    }
}

impl Ftitsmc {
    /// [`Controller::compute`] compiled for AVX2 (`core::wide`): the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn compute_avx2(&mut self, sg: &FollowerSignals, ts: f64) -> Result<ControlOutput, SimError> {
        self.compute_now(sg, ts)
    }

    /// [`Controller::compute`], inlined into both of its copies.
    #[inline(always)]
    fn compute_now(&mut self, sg: &FollowerSignals, ts: f64) -> Result<ControlOutput, SimError> {
        check_signals("ftitsmc", sg)?;
        let p = &self.p;
        let g1 = p.g_of(&sg.z1) * p.k1;
        let g2 = p.g_of(&sg.z2) * p.k2;
        let integrand = g1 + g2;
        if let Some(prev) = self.prev_integrand {
            self.integral += (prev + integrand) * (0.5 * ts);
        }
        self.prev_integrand = Some(integrand);
        let s = sg.z2 + self.integral;
        let reach = Vector6::from_fn(|k, _| {
            -p.gamma1 * sig(s[k], p.r1) - p.gamma2 * crate::core::math::sign(s[k])
        });
        let rhs = -sg.f + (sg.parent_accel - g1 - g2 + reach) / sg.a_id - sg.dl_hat;
        let (u, _) = solve6_pair(&sg.g, &rhs, &Vector6::zeros()).ok_or_else(|| {
            SimError::Diverged(format!(
                "ftitsmc: nominal G(x1) is singular at t = {}",
                sg.t
            ))
        })?;
        if !finite6(&u) || !finite6(&s) {
            return Err(SimError::Diverged(format!(
                "ftitsmc: demand u not finite at t = {}",
                sg.t
            )));
        }
        let pv = self.perf.eval(sg.t);
        let violation = self.perf.violated(&pv.rho, &sg.z1);
        let (lower, upper) = self.perf.bounds(&pv.rho);
        Ok(ControlOutput {
            tau_cmd: u,
            u,
            triggered: [true; 6],
            diag: ControlDiagnostics {
                s,
                rho: pv.rho,
                lower,
                upper,
                bound_violation: violation,
                ..ControlDiagnostics::zeros()
            },
        })
    }
}

impl Controller for Ftitsmc {
    fn compute(&mut self, sg: &FollowerSignals, ts: f64) -> Result<ControlOutput, SimError> {
        #[cfg(target_arch = "x86_64")]
        if wide::available() {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.compute_avx2(sg, ts) };
        }
        self.compute_now(sg, ts)
    }

    fn restart(&mut self, t: f64, z1: &Vector6) {
        self.perf.restart(t, z1);
        self.integral = Vector6::zeros();
        self.prev_integrand = None;
    }

    fn name(&self) -> &'static str {
        "ftitsmc"
    }
}

//! The controllers and their parts (paper sec. 3.3-3.4, MODEL §4-§5, §8).
//!
//! * [`performance`]: the prescribed-performance function and error transform (eq. 18-33);
//! * [`ppfntsmc`]: the paper's nonsingular terminal sliding-mode law (eq. 34-43);
//! * [`aux`]: the auxiliary saturation system (eq. 36-37);
//! * [`trigger`]: the per-channel event trigger (eq. 44-46);
//! * [`ftitsmc`]: the comparison controller of ref. [24] (sec. 4.2);
//! * [`open_loop`]: a constant command;
//! * [`external`]: a command given from outside the engine (a client's controller).
//!
//! Every controller implements [`Controller`]: the engine hands it a
//! [`FollowerSignals`] per follower and control sample (parents first) and
//! receives the held body-frame command before saturation.

pub mod aux;
pub mod external;
pub mod ftitsmc;
pub mod open_loop;
pub mod performance;
pub mod ppfntsmc;
pub mod trigger;

pub use aux::{AuxMode, AuxParams};
pub use external::{External, ExternalParams, TimeoutPolicy};
pub use ftitsmc::{Ftitsmc, FtitsmcParams};
pub use open_loop::OpenLoop;
pub use performance::{PerformanceFunction, PerformanceParams};
pub use ppfntsmc::{Ppfntsmc, PpfntsmcParams};
pub use trigger::TriggerParams;

use crate::core::error::SimError;
use crate::core::math::{Matrix6, Vector6};
use serde::{Deserialize, Serialize};

/// Everything the engine measures or estimates for one follower at a control sample (earth frame unless said).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerSignals {
    /// Simulated time, s.
    pub t: f64,
    /// Formation error `z1 = x1_i - x1_p - x_ip` (eq. 15), m and rad.
    pub z1: Vector6,
    /// Velocity error `z2 = x2_hat_i - x2_hat_p` (or `- eta_d_dot`, eq. 16), m/s and rad/s.
    pub z2: Vector6,
    /// Nominal `F(x1_i, x2_hat_i)` (eq. 11), m/s² and rad/s².
    pub f: Vector6,
    /// Nominal `G(x1_i) = J M^-1`; the input is the body-frame `tau`.
    pub g: Matrix6,
    /// The follower's lumped-disturbance estimate `Dl_hat`, m/s² and rad/s².
    pub dl_hat: Vector6,
    /// Parent's `x2_dot`: the leader's analytic one, or the parent's `F + G sat(tau_p) + Dl_hat_p`.
    pub parent_accel: Vector6,
    /// In-degree weight `a_id` (1 in a tree), > 0.
    pub a_id: f64,
}

/// What a controller returns for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Held body-frame command after the event trigger, before saturation, N and N·m.
    pub tau_cmd: Vector6,
    /// The continuous demand `u` at this sample, N and N·m.
    pub u: Vector6,
    /// Which channels fired (took the new demand) at this sample.
    pub triggered: [bool; 6],
    /// Internal signals for telemetry.
    pub diag: ControlDiagnostics,
}

/// Internal signals of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlDiagnostics {
    /// Sliding variable `s` (eq. 34, or FTITSMC's surface).
    pub s: Vector6,
    /// Performance function `rho` per channel that `z1` was checked against at this sample (on a
    /// violation, the one crossed; a restarted bound applies from the next sample).
    pub rho: Vector6,
    /// Lower bound `-cl rho` of that check.
    pub lower: Vector6,
    /// Upper bound `cu rho` of that check.
    pub upper: Vector6,
    /// Auxiliary saturation state `vs` (eq. 36).
    pub aux_state: Vector6,
    /// `z1` was not strictly inside `(lower, upper)` at this sample.
    pub bound_violation: bool,
    /// The controller restarted its performance function from `z1` at this sample, so the error
    /// is inside the bound it uses from now on (the PPFNTSMC on a violation, MODEL §4).
    pub bound_restarted: bool,
}

impl ControlDiagnostics {
    /// All-zero diagnostics.
    pub fn zeros() -> Self {
        Self {
            s: Vector6::zeros(),
            rho: Vector6::zeros(),
            lower: Vector6::zeros(),
            upper: Vector6::zeros(),
            aux_state: Vector6::zeros(),
            bound_violation: false,
            bound_restarted: false,
        }
    }
}

/// A formation controller for one follower.
pub trait Controller: Send {
    /// One control sample; `ts` is the interval since the previous call (the hold time of the previous command).
    fn compute(&mut self, s: &FollowerSignals, ts: f64) -> Result<ControlOutput, SimError>;
    /// Restart after a topology or formation change at `t` with the new error `z1` (MODEL §4; FTITSMC resets its integral).
    fn restart(&mut self, t: f64, z1: &Vector6);
    /// Short name: `"ppfntsmc"`, `"ftitsmc"`, `"open_loop"` or `"external"`.
    fn name(&self) -> &'static str;
    /// The controller as an external one, whose command is given from outside.
    fn as_external(&mut self) -> Option<&mut External> {
        None
    }
    /// Read-only [`Self::as_external`].
    fn external(&self) -> Option<&External> {
        None
    }
}

/// Which controller a scenario runs, with its gains.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerConfig {
    /// The paper's prescribed-performance nonsingular terminal sliding-mode controller.
    Ppfntsmc(PpfntsmcParams),
    /// The comparison controller FTITSMC (ref. [24]).
    Ftitsmc(FtitsmcParams),
    /// A constant body-frame command, N and N·m.
    OpenLoop {
        /// The command.
        tau: [f64; 6],
    },
    /// A command given from outside the engine at each control instant (`docs/api/controller.md`).
    External(ExternalParams),
}

impl Default for ControllerConfig {
    /// The preset `paper`: PPFNTSMC with the MODEL deviations.
    fn default() -> Self {
        ControllerConfig::Ppfntsmc(PpfntsmcParams::default())
    }
}

impl ControllerConfig {
    /// The printed gains and trigger (preset `paper-literal`).
    pub fn paper_literal() -> Self {
        ControllerConfig::Ppfntsmc(PpfntsmcParams::paper_literal())
    }

    /// Range checks; `field` prefixes the reported location (e.g. `controller`).
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        match self {
            ControllerConfig::Ppfntsmc(p) => p.validate(field),
            ControllerConfig::Ftitsmc(p) => p.validate(field),
            ControllerConfig::External(p) => p.validate(field),
            ControllerConfig::OpenLoop { tau } => {
                for (k, v) in tau.iter().enumerate() {
                    if !v.is_finite() {
                        return Err(SimError::invalid(
                            format!("{field}.tau[{k}]"),
                            "must be finite",
                        ));
                    }
                }
                Ok(())
            }
        }
    }

    /// Checks the per-follower values passed to [`Self::build`]: `rho0 > rho_inf` on every channel,
    /// `tp > 0`; `field` names the follower (e.g. `followers[2]`, errors at `.rho0`, `.tp_s`).
    pub fn validate_instance(&self, rho0: f64, tp: f64, field: &str) -> Result<(), SimError> {
        let perf = match self {
            ControllerConfig::Ppfntsmc(p) => &p.performance,
            ControllerConfig::Ftitsmc(p) => &p.performance,
            ControllerConfig::External(p) => &p.performance,
            ControllerConfig::OpenLoop { .. } => return Ok(()),
        };
        let rinf = perf.rho_inf.iter().cloned().fold(0.0, f64::max);
        if !(rho0.is_finite() && rho0 > rinf) {
            return Err(SimError::invalid(
                format!("{field}.rho0"),
                format!("must be finite and > rho_inf ({rinf})"),
            ));
        }
        if !(tp.is_finite() && tp > 0.0) {
            return Err(SimError::invalid(
                format!("{field}.tp_s"),
                "must be finite and > 0",
            ));
        }
        Ok(())
    }

    /// A per-follower instance: `rho0`, `tp` per follower (MODEL §4), `t0` the start time,
    /// `z1_0` the initial error (picks `cl, cu`), `tau_max` the saturation limits.
    pub fn build(
        &self,
        rho0: f64,
        tp: f64,
        t0: f64,
        z1_0: &Vector6,
        tau_max: &Vector6,
    ) -> Box<dyn Controller> {
        match self {
            ControllerConfig::Ppfntsmc(p) => {
                Box::new(Ppfntsmc::new(p, rho0, tp, t0, z1_0, tau_max))
            }
            ControllerConfig::Ftitsmc(p) => Box::new(Ftitsmc::new(p, rho0, tp, t0, z1_0, tau_max)),
            ControllerConfig::OpenLoop { tau } => {
                Box::new(OpenLoop::new(Vector6::from_column_slice(tau)))
            }
            ControllerConfig::External(p) => Box::new(External::new(p, rho0, tp, t0, z1_0)),
        }
    }
}

/// `sat(tau)` per channel (eq. 3): `sign(tau_k) tau_max_k` when `|tau_k| >= tau_max_k`.
#[inline]
pub fn saturate(tau: &Vector6, tau_max: &Vector6) -> Vector6 {
    Vector6::from_fn(|k, _| tau[k].clamp(-tau_max[k], tau_max[k]))
}

/// Spectral norm `lmax(G) = sqrt(lambda_max(G^T G))` (G is not symmetric).
/// Power iteration on `G^T G`, warm-started from `warm` (updated to the
/// dominant right singular vector), stopped when the residual
/// `|G^T G v - lambda v| <= 1e-10 lambda`; after 100 iterations without
/// convergence (a near-repeated top eigenvalue) it falls back to the
/// symmetric eigen-decomposition.
pub fn spectral_norm(g: &Matrix6, warm: &mut Vector6) -> f64 {
    let gtg = g.transpose() * g;
    let mut v = if warm.norm() > 0.0 && warm.iter().all(|x| x.is_finite()) {
        warm.normalize()
    } else {
        Vector6::repeat(1.0 / 6f64.sqrt())
    };
    for _ in 0..100 {
        let w = gtg * v;
        let lam = v.dot(&w);
        if (w - v * lam).norm() <= 1e-10 * lam.abs() {
            *warm = v;
            return lam.max(0.0).sqrt();
        }
        let n = w.norm();
        if n.is_nan() || n <= 0.0 {
            *warm = Vector6::zeros();
            return 0.0;
        }
        v = w / n;
    }
    *warm = v;
    gtg.symmetric_eigenvalues().max().max(0.0).sqrt()
}

/// Solves `G x = b1` and `G x = b2` by Gaussian elimination with partial
/// pivoting on a stack copy (about 4x cheaper than a general LU for 6×6).
/// `None` when a pivot is zero or non-finite (G singular).
#[inline(always)]
pub fn solve6_pair(g: &Matrix6, b1: &Vector6, b2: &Vector6) -> Option<(Vector6, Vector6)> {
    let mut a = [[0.0f64; 8]; 6];
    for (i, row) in a.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().take(6).enumerate() {
            *v = g[(i, j)];
        }
        row[6] = b1[i];
        row[7] = b2[i];
    }
    for c in 0..6 {
        let mut piv = c;
        for r in c + 1..6 {
            if a[r][c].abs() > a[piv][c].abs() {
                piv = r;
            }
        }
        let p = a[piv][c];
        if p == 0.0 || !p.is_finite() {
            return None;
        }
        a.swap(c, piv);
        let inv = 1.0 / p;
        let pivot_row = a[c];
        for row in a.iter_mut().skip(c + 1) {
            let f = row[c] * inv;
            if f != 0.0 {
                for (x, pv) in row.iter_mut().zip(pivot_row.iter()).skip(c) {
                    *x -= f * pv;
                }
            }
        }
    }
    let mut x1 = Vector6::zeros();
    let mut x2 = Vector6::zeros();
    for i in (0..6).rev() {
        let mut s1 = a[i][6];
        let mut s2 = a[i][7];
        for j in i + 1..6 {
            s1 -= a[i][j] * x1[j];
            s2 -= a[i][j] * x2[j];
        }
        x1[i] = s1 / a[i][i];
        x2[i] = s2 / a[i][i];
    }
    Some((x1, x2))
}

/// True when every component is finite.
#[inline]
pub(crate) fn finite6(v: &Vector6) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Rejects non-finite or inadmissible signals with a `Diverged` naming the signal.
#[inline(always)]
pub(crate) fn check_signals(who: &str, s: &FollowerSignals) -> Result<(), SimError> {
    // The common case in one branch: x * 0 is ±0 for every finite x and NaN otherwise.
    let mut probe = s.t * 0.0;
    for v in [&s.z1, &s.z2, &s.f, &s.dl_hat, &s.parent_accel] {
        for x in v.iter() {
            probe += x * 0.0;
        }
    }
    for x in s.g.iter() {
        probe += x * 0.0;
    }
    if probe == 0.0 && s.a_id.is_finite() && s.a_id > 0.0 {
        return Ok(());
    }
    signal_error(who, s)
}

/// What [`check_signals`] found wrong, the first signal in its order.
#[cold]
fn signal_error(who: &str, s: &FollowerSignals) -> Result<(), SimError> {
    let bad = |what: &str| {
        Err(SimError::Diverged(format!(
            "{who}: input {what} is not finite"
        )))
    };
    if !s.t.is_finite() {
        return bad("t");
    }
    if !finite6(&s.z1) {
        return bad("z1");
    }
    if !finite6(&s.z2) {
        return bad("z2");
    }
    if !finite6(&s.f) {
        return bad("F");
    }
    if !s.g.iter().all(|x| x.is_finite()) {
        return bad("G");
    }
    if !finite6(&s.dl_hat) {
        return bad("Dl_hat");
    }
    if !finite6(&s.parent_accel) {
        return bad("parent_accel");
    }
    if !(s.a_id.is_finite() && s.a_id > 0.0) {
        return Err(SimError::Diverged(format!(
            "{who}: a_id must be finite and > 0, got {}",
            s.a_id
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// lmax(G) is the largest singular value; compare with nalgebra's SVD on a non-symmetric matrix.
    #[test]
    fn spectral_norm_matches_svd() {
        let g = Matrix6::from_fn(|i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 1.7 + if i == j { 3.0 } else { 0.0 }
        });
        let svd = g.svd(false, false);
        let smax = svd.singular_values.max();
        let mut warm = Vector6::zeros();
        let a = spectral_norm(&g, &mut warm);
        assert!((a - smax).abs() < 1e-6 * smax, "{a} vs {smax}");
        // Warm start converges to the same value.
        let b = spectral_norm(&g, &mut warm);
        assert!((b - smax).abs() < 1e-6 * smax);
    }

    /// The pair solver agrees with nalgebra's LU and flags a singular matrix.
    #[test]
    fn solve6_pair_matches_lu() {
        let g = Matrix6::from_fn(|i, j| {
            ((i * 5 + j * 11) % 7) as f64 * 0.01 - 0.02 + if i == j { 0.05 } else { 0.0 }
        });
        let b1 = Vector6::new(1.0, -2.0, 3.0, 0.5, -0.25, 4.0);
        let b2 = Vector6::repeat(0.3);
        let (x1, x2) = solve6_pair(&g, &b1, &b2).unwrap();
        let lu = g.lu();
        assert!((x1 - lu.solve(&b1).unwrap()).norm() < 1e-9 * x1.norm());
        assert!((x2 - lu.solve(&b2).unwrap()).norm() < 1e-9 * x2.norm());
        assert!((g * x1 - b1).norm() < 1e-10);
        assert!(solve6_pair(&Matrix6::zeros(), &b1, &b2).is_none());
    }

    #[test]
    fn saturate_clamps_per_channel() {
        let t = Vector6::new(400.0, -400.0, 10.0, -10.0, 300.0, -300.0);
        let m = Vector6::repeat(300.0);
        assert_eq!(
            saturate(&t, &m),
            Vector6::new(300.0, -300.0, 10.0, -10.0, 300.0, -300.0)
        );
    }
}

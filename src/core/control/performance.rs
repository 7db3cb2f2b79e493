//! The prescribed-performance function and the error transformation
//! (paper eq. 18-33, MODEL §4).
//!
//! ```text
//! rho(t)  = (rho0 - rho_inf) (1 - t/Tp)^mu + rho_inf   (t < Tp),  rho_inf after   (eq. 18)
//! -cl rho < z1 < cu rho,  (cl, cu) = (nu, 1) if z1(0) >= 0 else (1, nu)           (eq. 22-23)
//! eps1    = ln( cu (y + cl) / (cl (cu - y)) ),  y = z1 / rho                       (eq. 28, 31)
//! theta   = 1/(y + cl) + 1/(cu - y),  B = theta / rho,  A = -rho_dot / rho          (eq. 30-31)
//! eps2    = eps1_dot = B (z2 + A z1)                                                (eq. 32)
//! ```
//!
//! Everything is per channel (B and A are diagonal), so channels are handled
//! as scalars. The exact `eps2_dot` keeps `B_dot` (eq. 33 drops it):
//! `y_dot = (z2 rho - z1 rho_dot)/rho² = w/rho` with `w = z2 + A z1`, so
//! `B_dot = theta'(y) w / rho² + A B` and `A_dot = -rho_ddot/rho + A²`,
//! and no derivative of `z2` is needed to evaluate `B_dot`.

use crate::core::error::SimError;
use crate::core::math::Vector6;
use serde::{Deserialize, Deserializer, Serialize};

/// Parameters of the performance function shared by all followers (MODEL §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerformanceParams {
    /// Exponent `mu` of eq. 18 (> 1 for a C¹ join at Tp; the paper asks > 2).
    pub mu: f64,
    /// Steady bound `rho_inf` per channel, m (x, y, z) and rad (angles); a scalar sets all six.
    #[serde(deserialize_with = "scalar_or_six")]
    pub rho_inf: [f64; 6],
    /// Overshoot constant `nu` in (0, 1] of eq. 23.
    pub nu: f64,
    /// Restart: `rho0_new = max(restart_gain * max|z1|, restart_floor * rho_inf)` (MODEL §4).
    pub restart_gain: f64,
    /// Restart floor as a multiple of `rho_inf` (keeps rho decreasing).
    pub restart_floor: f64,
    /// Restart each channel from its own `|z1_k|` instead of the max over channels.
    pub restart_per_channel: bool,
}

impl Default for PerformanceParams {
    /// The preset `paper`: mu 2.01, rho_inf 0.1, nu 1, restart 1.5 / 2.
    fn default() -> Self {
        Self {
            mu: 2.01,
            rho_inf: [0.1; 6],
            nu: 1.0,
            restart_gain: 1.5,
            restart_floor: 2.0,
            restart_per_channel: false,
        }
    }
}

fn scalar_or_six<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 6], D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        One(f64),
        Six([f64; 6]),
    }
    Ok(match Either::deserialize(d)? {
        Either::One(v) => [v; 6],
        Either::Six(a) => a,
    })
}

impl PerformanceParams {
    /// Range checks; `field` prefixes the reported location.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        let f = |name: &str| format!("{field}.{name}");
        if !(self.mu.is_finite() && self.mu > 1.0) {
            return Err(SimError::invalid(f("mu"), "must be finite and > 1"));
        }
        for (k, r) in self.rho_inf.iter().enumerate() {
            if !(r.is_finite() && *r > 0.0) {
                return Err(SimError::invalid(
                    format!("{field}.rho_inf[{k}]"),
                    "must be finite and > 0",
                ));
            }
        }
        if !(self.nu > 0.0 && self.nu <= 1.0) {
            return Err(SimError::invalid(f("nu"), "must be in (0, 1]"));
        }
        if !(self.restart_gain.is_finite() && self.restart_gain > 1.0) {
            return Err(SimError::invalid(
                f("restart_gain"),
                "must be > 1 (the restarted bound must contain the error)",
            ));
        }
        if !(self.restart_floor.is_finite() && self.restart_floor >= 1.0) {
            return Err(SimError::invalid(f("restart_floor"), "must be >= 1"));
        }
        Ok(())
    }
}

/// `rho`, `rho_dot`, `rho_ddot` per channel at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerfValue {
    /// `rho(t)`.
    pub rho: Vector6,
    /// `rho_dot(t)`, eq. 19.
    pub rho_dot: Vector6,
    /// `rho_ddot(t)` (needed for `A_dot`).
    pub rho_ddot: Vector6,
}

/// One follower's performance function, restartable (MODEL §4).
#[derive(Debug, Clone, PartialEq)]
pub struct PerformanceFunction {
    params: PerformanceParams,
    /// Initial value `rho0` per channel of the current phase.
    pub rho0: Vector6,
    /// Performance time `Tp`, s.
    pub tp: f64,
    /// Start time of the current phase, s.
    pub t_start: f64,
    /// Lower-bound factors `cl` (bound `-cl rho`).
    pub cl: Vector6,
    /// Upper-bound factors `cu` (bound `cu rho`).
    pub cu: Vector6,
}

impl PerformanceFunction {
    /// A performance function starting at `t0` from a scalar `rho0`; `z1_0` picks `(cl, cu)` (eq. 23).
    pub fn new(params: &PerformanceParams, rho0: f64, tp: f64, t0: f64, z1_0: &Vector6) -> Self {
        let mut pf = Self {
            params: params.clone(),
            rho0: Vector6::repeat(rho0),
            tp,
            t_start: t0,
            cl: Vector6::repeat(1.0),
            cu: Vector6::repeat(1.0),
        };
        pf.pick_factors(z1_0);
        pf
    }

    fn pick_factors(&mut self, z1: &Vector6) {
        let nu = self.params.nu;
        for k in 0..6 {
            if z1[k] >= 0.0 {
                self.cl[k] = nu;
                self.cu[k] = 1.0;
            } else {
                self.cl[k] = 1.0;
                self.cu[k] = nu;
            }
        }
    }

    /// `rho`, `rho_dot`, `rho_ddot` at absolute time `t` (eq. 18-19; before the phase start the initial value holds).
    pub fn eval(&self, t: f64) -> PerfValue {
        let tau = (t - self.t_start).max(0.0);
        let mu = self.params.mu;
        let mut v = PerfValue {
            rho: Vector6::zeros(),
            rho_dot: Vector6::zeros(),
            rho_ddot: Vector6::zeros(),
        };
        // (1 - t/Tp)^mu is common to all channels: one powf, the lower powers by division.
        let r = 1.0 - tau / self.tp;
        let (r_mu, r_mu1, r_mu2) = if tau < self.tp {
            let rm = r.powf(mu);
            (rm, rm / r, rm / (r * r))
        } else {
            (0.0, 0.0, 0.0)
        };
        for k in 0..6 {
            let rinf = self.params.rho_inf[k];
            let d = self.rho0[k] - rinf;
            if tau < self.tp {
                v.rho[k] = d * r_mu + rinf;
                v.rho_dot[k] = -mu / self.tp * d * r_mu1;
                v.rho_ddot[k] = mu * (mu - 1.0) / (self.tp * self.tp) * d * r_mu2;
            } else {
                v.rho[k] = rinf;
            }
        }
        v
    }

    /// The bounds `(-cl rho, cu rho)` for a given `rho`.
    pub fn bounds(&self, rho: &Vector6) -> (Vector6, Vector6) {
        (-self.cl.component_mul(rho), self.cu.component_mul(rho))
    }

    /// True when some channel of `z1` is not strictly inside its bound at `rho`.
    pub fn violated(&self, rho: &Vector6, z1: &Vector6) -> bool {
        (0..6).any(|k| {
            let y = z1[k] / rho[k];
            !(y > -self.cl[k] && y < self.cu[k])
        })
    }

    /// Restart at `t` from the error `z1`: `rho0 = max(gain max|z1|, floor rho_inf)` (MODEL §4 [choice]).
    pub fn restart(&mut self, t: f64, z1: &Vector6) {
        let p = &self.params;
        let zmax = z1.amax();
        for k in 0..6 {
            let m = if p.restart_per_channel {
                z1[k].abs()
            } else {
                zmax
            };
            self.rho0[k] = (p.restart_gain * m).max(p.restart_floor * p.rho_inf[k]);
        }
        self.t_start = t;
        self.pick_factors(z1);
    }
}

/// The transformed error of one channel and the terms of its derivatives (eq. 28-33).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelTransform {
    /// Normalised error `y = z1 / rho`.
    pub y: f64,
    /// `eps1 = xi^-1(y)`, eq. 28.
    pub eps1: f64,
    /// `eps2 = B (z2 + A z1)`, eq. 32.
    pub eps2: f64,
    /// `B = theta(y) / rho`, eq. 30.
    pub b: f64,
    /// `A = -rho_dot / rho`.
    pub a: f64,
    /// `B_dot = theta'(y) w / rho² + A B`.
    pub b_dot: f64,
    /// `A_dot = -rho_ddot / rho + A²`.
    pub a_dot: f64,
    /// `w = z2 + A z1` (so `eps2 = B w`).
    pub w: f64,
}

/// `xi(x) = cl cu (e^x - 1) / (cl e^x + cu)` (eq. 23 with the signed lower factor `-cl`): maps R onto `(-cl, cu)`.
pub fn xi(x: f64, cl: f64, cu: f64) -> f64 {
    // Written in terms of e^-x for large x so it saturates at cu instead of inf/inf.
    if x > 0.0 {
        let em = (-x).exp();
        cl * cu * (1.0 - em) / (cl + cu * em)
    } else {
        let ep = x.exp();
        cl * cu * (ep - 1.0) / (cl * ep + cu)
    }
}

/// `xi^-1(y) = ln(cu (y + cl) / (cl (cu - y)))` (eq. 28); finite only for `-cl < y < cu`.
pub fn xi_inv(y: f64, cl: f64, cu: f64) -> f64 {
    (cu * (y + cl) / (cl * (cu - y))).ln()
}

/// `theta(y) = d xi^-1 / dy = 1/(y + cl) + 1/(cu - y)` (eq. 31).
pub fn theta(y: f64, cl: f64, cu: f64) -> f64 {
    1.0 / (y + cl) + 1.0 / (cu - y)
}

/// `theta'(y) = -1/(y + cl)² + 1/(cu - y)²`.
pub fn theta_prime(y: f64, cl: f64, cu: f64) -> f64 {
    let a = y + cl;
    let b = cu - y;
    -1.0 / (a * a) + 1.0 / (b * b)
}

/// The transform of one channel from `z1`, `z2` and the performance values;
/// the caller guarantees `-cl < z1/rho < cu`.
pub fn channel_transform(
    z1: f64,
    z2: f64,
    rho: f64,
    rho_dot: f64,
    rho_ddot: f64,
    cl: f64,
    cu: f64,
) -> ChannelTransform {
    let y = z1 / rho;
    let th = theta(y, cl, cu);
    let b = th / rho;
    let a = -rho_dot / rho;
    let w = z2 + a * z1;
    ChannelTransform {
        y,
        eps1: xi_inv(y, cl, cu),
        eps2: b * w,
        b,
        a,
        b_dot: theta_prime(y, cl, cu) * w / (rho * rho) + a * b,
        a_dot: -rho_ddot / rho + a * a,
        w,
    }
}

impl ChannelTransform {
    /// The exact `eps2_dot = B_dot w + B (z2_dot + A_dot z1 + A z2)` for a given `z2_dot`.
    pub fn eps2_dot(&self, z1: f64, z2: f64, z2_dot: f64) -> f64 {
        self.b_dot * self.w + self.b * (z2_dot + self.a_dot * z1 + self.a * z2)
    }

    /// The `z2_dot` that realises a desired `eps2_dot` (the inverse of [`Self::eps2_dot`]);
    /// with `exact = false` the `B_dot` term is dropped as in the paper's eq. 33.
    pub fn z2_dot_for(&self, z1: f64, z2: f64, eps2_dot: f64, exact: bool) -> f64 {
        let bdot_w = if exact { self.b_dot * self.w } else { 0.0 };
        (eps2_dot - bdot_w) / self.b - self.a_dot * z1 - self.a * z2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xi_and_inverse_agree() {
        for (cl, cu) in [(1.0, 1.0), (0.5, 1.0), (1.0, 0.3)] {
            for y in [-0.99 * cl, -0.3 * cl, 0.0, 0.4 * cu, 0.999 * cu] {
                let x = xi_inv(y, cl, cu);
                assert!((xi(x, cl, cu) - y).abs() < 1e-12, "{cl} {cu} {y}");
            }
            assert!(xi(800.0, cl, cu) <= cu && xi(-800.0, cl, cu) >= -cl);
        }
    }
}

//! The paper's controller: prescribed performance + nonsingular terminal
//! sliding mode + auxiliary saturation system + event trigger
//! (paper eq. 14-46, MODEL §4-§5).
//!
//! With `iota = eps2 + k1 sig^a1s(eps1)` (a1s, a2s are the surface exponents
//! `a1`, `a2` of eq. 34, renamed to avoid the observer's `a1`):
//!
//! ```text
//! s      = sig^a1s(eps1) + k2 a2s/(2 a2s - 1) sig^((2 a2s - 1)/a2s)(iota)          (eq. 34)
//! Gamma  = k2 diag(|iota|^(1 - 1/a2s))                                               (A16)
//! Lambda = sig^(1/a2s)(iota)/(k1 k2) + a2s/(2 a2s - 1) iota                          (eq. 42, A14)
//! reach  = -g1 sig^p(s) - g2 sig^q(s) - delta (sigma1 |eps1| + sigma2 |eps2|) sign(s)
//! eps2_dot_des = reach - k1 a1s |eps1|^(a1s - 1) (eps2 + Lambda)
//! ```
//!
//! Since `s_dot = a1s |eps1|^(a1s-1) eps2 + Gamma iota_dot` and
//! `k1 Gamma Lambda = eps2 + k1 s`, this gives the closed loop
//! `s_dot = -k1 a1s |eps1|^(a1s-1) s + Gamma reach` (A15) with no division by
//! `iota`. The demand follows from the exact
//! `eps2_dot = B_dot w + B (z2_dot + A_dot z1 + A z2)` (see [`super::performance`]),
//! `z2_dot = a_id x2_dot_i - x2_dot_p`, `x2_dot_i = F + G u + Dl_hat`:
//!
//! ```text
//! u1 = G^-1 [ (z2_dot_des + x2_dot_p)/a_id - F ]        (eq. 39)
//! u2 = -G^-1 Dl_hat                                     (eq. 40)
//! u3 = +G^-1 B^-1 k_vs vs / a_id                        (eq. 41, sign per MODEL §5)
//! ```

use super::aux::{AuxInputs, AuxMode, AuxParams, AuxSystem};
use super::performance::{PerformanceFunction, PerformanceParams, channel_transform};
use super::trigger::{EventTrigger, TriggerInputs, TriggerParams};
use super::{
    ControlDiagnostics, ControlOutput, Controller, FollowerSignals, check_signals, finite6,
    saturate, solve6_pair, spectral_norm,
};
use crate::core::error::SimError;
use crate::core::math::{Vector6, pow_abs, sign};
use crate::core::wide;
use serde::{Deserialize, Serialize};

/// Gains of the PPFNTSMC (paper sec. 4.1; MODEL §5) and its parts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpfntsmcParams {
    /// Surface exponent `a1` of eq. 34, in (1, 2 - 1/a2s].
    pub a1s: f64,
    /// Surface exponent `a2` of eq. 34, > 1.
    pub a2s: f64,
    /// Surface gain `k1` (> 0).
    pub k1: f64,
    /// Surface gain `k2` (> 0).
    pub k2: f64,
    /// Reaching gain `gamma1` on `sig^p(s)`.
    pub gamma1: f64,
    /// Reaching gain `gamma2` on `sig^q(s)`.
    pub gamma2: f64,
    /// Reaching exponent `p` (> 1).
    pub p: f64,
    /// Reaching exponent `q` in (0, 1).
    pub q: f64,
    /// Robust gain `delta`.
    pub delta: f64,
    /// Robust weight `sigma1` on `|eps1|`.
    pub sigma1: f64,
    /// Robust weight `sigma2` on `|eps2|`.
    pub sigma2: f64,
    /// Keep `B_dot` in `eps2_dot` (exact); `false` drops it as the paper's eq. 33 does.
    pub exact_eps2_dot: bool,
    /// Auxiliary saturation system.
    pub aux: AuxParams,
    /// Event trigger.
    pub trigger: TriggerParams,
    /// Performance function.
    pub performance: PerformanceParams,
}

impl Default for PpfntsmcParams {
    /// The preset `paper`: the printed gains with the MODEL §5 trigger deviation.
    fn default() -> Self {
        Self {
            a1s: 1.5,
            a2s: 2.0,
            k1: 1.2,
            k2: 1.2,
            gamma1: 1.2,
            gamma2: 1.2,
            p: 1.1,
            q: 0.7,
            delta: 0.01,
            sigma1: 5.0,
            sigma2: 5.0,
            exact_eps2_dot: true,
            aux: AuxParams::default(),
            trigger: TriggerParams::default(),
            performance: PerformanceParams::default(),
        }
    }
}

impl PpfntsmcParams {
    /// The printed values throughout, including the eq. 46 trigger.
    pub fn paper_literal() -> Self {
        Self {
            trigger: TriggerParams::paper_literal(),
            ..Self::default()
        }
    }

    /// Range checks; `field` prefixes the reported location.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        let f = |name: &str| format!("{field}.{name}");
        for (name, v) in [
            ("a1s", self.a1s),
            ("a2s", self.a2s),
            ("k1", self.k1),
            ("k2", self.k2),
            ("gamma1", self.gamma1),
            ("gamma2", self.gamma2),
            ("p", self.p),
            ("q", self.q),
            ("delta", self.delta),
            ("sigma1", self.sigma1),
            ("sigma2", self.sigma2),
        ] {
            if !v.is_finite() {
                return Err(SimError::invalid(f(name), "must be finite"));
            }
        }
        if self.a2s <= 1.0 {
            return Err(SimError::invalid(
                f("a2s"),
                "must be > 1 (Gamma = k2 |iota|^(1-1/a2s) must stay nonsingular)",
            ));
        }
        // Theorem 2 (A5-A7): on s = 0, eps2 = -k1 sig^a1s - k2' sig^(a1s a2s/(2 a2s - 1));
        // fixed-time needs a1s > 1 and a1s a2s/(2 a2s - 1) <= 1.
        let upper = (2.0 * self.a2s - 1.0) / self.a2s;
        if !(self.a1s > 1.0 && self.a1s <= upper + 1e-12) {
            return Err(SimError::invalid(
                f("a1s"),
                format!("must be in (1, 2 - 1/a2s] = (1, {upper}]"),
            ));
        }
        for (name, v) in [
            ("k1", self.k1),
            ("k2", self.k2),
            ("gamma1", self.gamma1),
            ("gamma2", self.gamma2),
        ] {
            if v <= 0.0 {
                return Err(SimError::invalid(f(name), "must be > 0"));
            }
        }
        if self.p <= 1.0 {
            return Err(SimError::invalid(f("p"), "must be > 1"));
        }
        if !(self.q > 0.0 && self.q < 1.0) {
            return Err(SimError::invalid(f("q"), "must be in (0, 1)"));
        }
        for (name, v) in [
            ("delta", self.delta),
            ("sigma1", self.sigma1),
            ("sigma2", self.sigma2),
        ] {
            if v < 0.0 {
                return Err(SimError::invalid(f(name), "must be >= 0"));
            }
        }
        self.aux.validate(&f("aux"))?;
        self.trigger.validate(&f("trigger"))?;
        self.performance.validate(&f("performance"))
    }
}

/// The sliding surface and the law of one channel (eq. 34-43).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceTerms {
    /// `iota = eps2 + k1 sig^a1s(eps1)`.
    pub iota: f64,
    /// `s`, eq. 34.
    pub s: f64,
    /// `Gamma = k2 |iota|^(1 - 1/a2s)`.
    pub gamma: f64,
    /// `Lambda`, eq. 42.
    pub lambda: f64,
    /// The reaching term `-g1 sig^p(s) - g2 sig^q(s) - delta (sigma1 |eps1| + sigma2 |eps2|) sign(s)`.
    pub reach: f64,
    /// `eps2_dot_des = reach - k1 a1s |eps1|^(a1s - 1) (eps2 + Lambda)`.
    pub eps2_dot_des: f64,
}

/// Evaluates the surface and the law for one channel.
#[inline(always)]
pub fn surface_law(p: &PpfntsmcParams, eps1: f64, eps2: f64) -> SurfaceTerms {
    let c = p.a2s / (2.0 * p.a2s - 1.0);
    // Powers are shared: |eps1|^(a1s-1) gives sig^a1s(eps1); |iota|^(1/a2s) gives
    // |iota|^(1-1/a2s) = |iota| / |iota|^(1/a2s) and |iota|^((2a2s-1)/a2s).
    let m1 = eps1.abs();
    let e1_pow = pow_abs(m1, p.a1s - 1.0); // |eps1|^(a1s-1)
    let se = eps1 * e1_pow; // sig^a1s(eps1)
    let iota = eps2 + p.k1 * se;
    let mi = iota.abs();
    let i_root = pow_abs(mi, 1.0 / p.a2s); // |iota|^(1/a2s)
    let i_gam = if mi > 0.0 { mi / i_root } else { 0.0 }; // |iota|^(1-1/a2s)
    let s = se + p.k2 * c * iota * i_gam; // iota |iota|^(1-1/a2s) = sig^((2a2s-1)/a2s)(iota)
    let gamma = p.k2 * i_gam;
    let lambda = i_root.copysign(iota) / (p.k1 * p.k2) + c * iota;
    let ms = s.abs();
    let reach = if ms > 0.0 {
        (-p.gamma1 * pow_abs(ms, p.p)
            - p.gamma2 * pow_abs(ms, p.q)
            - p.delta * (p.sigma1 * m1 + p.sigma2 * eps2.abs()))
            * sign(s)
    } else {
        0.0
    };
    let eps2_dot_des = reach - p.k1 * p.a1s * e1_pow * (eps2 + lambda);
    SurfaceTerms {
        iota,
        s,
        gamma,
        lambda,
        reach,
        eps2_dot_des,
    }
}

/// The PPFNTSMC for one follower.
#[derive(Debug, Clone)]
pub struct Ppfntsmc {
    p: PpfntsmcParams,
    perf: PerformanceFunction,
    aux: AuxSystem,
    trig: EventTrigger,
    tau_max: Vector6,
    t0: f64,
    /// Inputs of the auxiliary system held since the previous sample.
    aux_in: Option<AuxInputs>,
    /// Warm start of the power iteration for `lmax(G)`.
    lmax_vec: Vector6,
}

impl Ppfntsmc {
    /// A controller starting at `t0` (see [`super::ControllerConfig::build`]).
    pub fn new(
        p: &PpfntsmcParams,
        rho0: f64,
        tp: f64,
        t0: f64,
        z1_0: &Vector6,
        tau_max: &Vector6,
    ) -> Self {
        Self {
            p: p.clone(),
            perf: PerformanceFunction::new(&p.performance, rho0, tp, t0, z1_0),
            aux: AuxSystem::new(&p.aux),
            trig: EventTrigger::new(&p.trigger),
            tau_max: *tau_max,
            t0,
            aux_in: None,
            lmax_vec: Vector6::zeros(),
        }
    }
}

impl Ppfntsmc {
    /// [`Controller::compute`] compiled for AVX2 (`core::wide`): the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn compute_avx2(&mut self, sg: &FollowerSignals, ts: f64) -> Result<ControlOutput, SimError> {
        self.compute_now(sg, ts)
    }

    /// [`Controller::compute`], inlined into both of its copies.
    #[inline(always)]
    fn compute_now(&mut self, sg: &FollowerSignals, ts: f64) -> Result<ControlOutput, SimError> {
        check_signals("ppfntsmc", sg)?;
        let t = sg.t;
        let mut pv = self.perf.eval(t);
        // The bound the error is checked against; on a violation it is the one crossed.
        let checked_rho = pv.rho;
        let (lower, upper) = self.perf.bounds(&pv.rho);
        let violation = self.perf.violated(&pv.rho, &sg.z1);
        if violation {
            // MODEL §4 [choice]: report it and restart from the current error, so the
            // logarithm never sees |y| >= 1.
            self.perf.restart(t, &sg.z1);
            pv = self.perf.eval(t);
        }

        // Error transform and law, per channel (B and A are diagonal).
        let mut eps1 = Vector6::zeros();
        let mut eps2 = Vector6::zeros();
        let mut s = Vector6::zeros();
        let mut b = Vector6::zeros();
        let mut gamma = Vector6::zeros();
        let mut z2_dot_des = Vector6::zeros();
        for k in 0..6 {
            let tr = channel_transform(
                sg.z1[k],
                sg.z2[k],
                pv.rho[k],
                pv.rho_dot[k],
                pv.rho_ddot[k],
                self.perf.cl[k],
                self.perf.cu[k],
            );
            let law = surface_law(&self.p, tr.eps1, tr.eps2);
            eps1[k] = tr.eps1;
            eps2[k] = tr.eps2;
            s[k] = law.s;
            b[k] = tr.b;
            gamma[k] = law.gamma;
            z2_dot_des[k] =
                tr.z2_dot_for(sg.z1[k], sg.z2[k], law.eps2_dot_des, self.p.exact_eps2_dot);
        }
        if !(finite6(&eps1) && finite6(&eps2) && finite6(&s) && finite6(&z2_dot_des)) {
            return Err(SimError::Diverged(format!(
                "ppfntsmc: transformed error not finite at t = {t} (z1 = {:?}, rho = {:?})",
                sg.z1.as_slice(),
                pv.rho.as_slice()
            )));
        }

        // The auxiliary system runs over the interval just ended with the inputs held then.
        if let Some(inp) = self.aux_in {
            self.aux.advance(ts, &inp)?;
        }
        let vs = self.aux.vs;

        // G u = (z2_dot_des + x2_dot_p)/a_id - F - Dl_hat + B^-1 k_vs vs / a_id
        let a_id = sg.a_id;
        let rhs12 = (z2_dot_des + sg.parent_accel) / a_id - sg.f - sg.dl_hat;
        let rhs3 = if self.aux.mode() == AuxMode::Off {
            Vector6::zeros()
        } else {
            (vs * self.p.aux.k_vs).component_div(&b) / a_id
        };
        let Some((u12, u3)) = solve6_pair(&sg.g, &rhs12, &rhs3) else {
            return Err(SimError::Diverged(format!(
                "ppfntsmc: nominal G(x1) is singular at t = {t}"
            )));
        };
        let u = u12 + u3;
        if !finite6(&u) {
            return Err(SimError::Diverged(format!(
                "ppfntsmc: demand u not finite at t = {t}"
            )));
        }

        // Event trigger (eq. 44-46).
        let lmax_b = b.max();
        let lmax_g = if self.trig.needs_lmax_g() {
            spectral_norm(&sg.g, &mut self.lmax_vec)
        } else {
            0.0
        };
        let triggered = self.trig.update(
            &u,
            &TriggerInputs {
                t: t - self.t0,
                a_id,
                lmax_g,
                lmax_b,
                s: &s,
                eps1: &eps1,
                eps2: &eps2,
                delta: self.p.delta,
                sigma1: self.p.sigma1,
                sigma2: self.p.sigma2,
            },
        );
        let tau_cmd = *self.trig.held();
        let dtau = saturate(&tau_cmd, &self.tau_max) - tau_cmd;
        self.aux_in = Some(AuxInputs {
            g_dtau: sg.g * dtau * a_id,
            norm_s: s.norm(),
            lmax_b,
            lmax_gamma: gamma.max(),
            a_id,
        });

        Ok(ControlOutput {
            tau_cmd,
            u,
            triggered,
            diag: ControlDiagnostics {
                s,
                rho: checked_rho,
                lower,
                upper,
                aux_state: vs,
                bound_violation: violation,
                bound_restarted: violation,
            },
        })
    }
}

impl Controller for Ppfntsmc {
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
    }

    fn name(&self) -> &'static str {
        "ppfntsmc"
    }
}

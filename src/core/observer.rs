//! The fixed-time extended state observer (paper eq. 12-13, MODEL §3).
//!
//! One observer per follower estimates the earth-frame velocity `x2 = J v`
//! and the lumped disturbance `Dl` of the model `x1_dot = x2`,
//! `x2_dot = F + G sat(tau) + Dl` (eq. 11) from the measured pose `x1 = eta`:
//!
//! ```text
//! e          = x1 - x1_hat
//! x1_hat_dot = x2_hat + c1 [T sig^a1(e) + (1-T) sig^b1(e)]
//! x2_hat_dot = F(x1, x2_hat) + G sat(tau) + Dl_hat + c2 [T sig^a2(e) + (1-T) sig^b2(e)]
//! Dl_hat_dot = c3 [T sig^a3(e) + (1-T) sig^b3(e)] + Dv sign(e)
//! a2 = 2 a1 - 1, a3 = 3 a1 - 2, b2 = 2 b1 - 1, b3 = 3 b1 - 2,  T = [t > Tu]
//! ```
//!
//! The printed text has `x2` in the first line; only `x2_hat` is available to
//! an observer (MODEL §3). Negative exponents (the printed `a1 = 0.6` gives
//! `a3 = -0.2`) are guarded: for `a < 0` the magnitude `|e|` is floored at
//! `e_min`, and `sig^a(0) = 0`, so the right-hand side is always finite.
//! The state is integrated by the caller together with the plant (it
//! implements `Add` and `Mul<f64>`).

use crate::core::error::SimError;
use crate::core::math::{Vector6, sign};
use crate::core::power::FixedPow;
use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul};

/// Gains of the fixed-time ESO (paper eq. 12, MODEL §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EsoParams {
    /// Gain on the pose-error injection into `x1_hat`, 1/s.
    pub c1: f64,
    /// Gain on the injection into `x2_hat`, 1/s².
    pub c2: f64,
    /// Gain on the injection into `Dl_hat`, 1/s³.
    pub c3: f64,
    /// Exponent `alpha1` used after the switching time, in (0, 1).
    pub a1: f64,
    /// Exponent `beta1` used before the switching time, > 1.
    pub b1: f64,
    /// Switching time `Tu`, s since the observer (re)started.
    pub switch_time_s: f64,
    /// Gain `Dv` of the discontinuous `sign(e)` term in `Dl_hat_dot`.
    pub dv: f64,
    /// Floor on `|e|` inside `sig^a(e)` when `a < 0` (guard, not in the paper).
    pub e_min: f64,
}

impl Default for EsoParams {
    /// The preset `paper`: the MODEL §3 deviation (a1 0.9, b1 1.1, c = 500, 10100, 50000).
    fn default() -> Self {
        Self {
            c1: 500.0,
            c2: 10100.0,
            c3: 50000.0,
            a1: 0.9,
            b1: 1.1,
            switch_time_s: 1.0,
            dv: 1.0,
            e_min: 1e-6,
        }
    }
}

/// Observer state `(x1_hat, x2_hat, Dl_hat)`, earth frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EsoState {
    /// Pose estimate, m and rad.
    pub x1_hat: Vector6,
    /// Earth-frame velocity estimate `J v`, m/s and rad/s.
    pub x2_hat: Vector6,
    /// Lumped-disturbance estimate, m/s² and rad/s².
    pub dl_hat: Vector6,
}

impl EsoState {
    /// The MODEL §3 initial state: `x1_hat = x1`, `x2_hat = x2`, `Dl_hat = 0`.
    pub fn new(x1: Vector6, x2: Vector6) -> Self {
        Self {
            x1_hat: x1,
            x2_hat: x2,
            dl_hat: Vector6::zeros(),
        }
    }

    /// The all-zero state (a derivative's additive identity).
    pub fn zeros() -> Self {
        Self {
            x1_hat: Vector6::zeros(),
            x2_hat: Vector6::zeros(),
            dl_hat: Vector6::zeros(),
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x1_hat.iter().all(|v| v.is_finite())
            && self.x2_hat.iter().all(|v| v.is_finite())
            && self.dl_hat.iter().all(|v| v.is_finite())
    }
}

impl Add for EsoState {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self {
            x1_hat: self.x1_hat + o.x1_hat,
            x2_hat: self.x2_hat + o.x2_hat,
            dl_hat: self.dl_hat + o.dl_hat,
        }
    }
}

impl Mul<f64> for EsoState {
    type Output = Self;
    #[inline]
    fn mul(self, k: f64) -> Self {
        Self {
            x1_hat: self.x1_hat * k,
            x2_hat: self.x2_hat * k,
            dl_hat: self.dl_hat * k,
        }
    }
}

/// `sig^a(e)` with the negative-exponent guard: for `a < 0` the magnitude is
/// `max(|e|, e_min)^a`, so the value is bounded by `e_min^a`; `sig^a(0) = 0`.
#[inline]
pub fn sig_guarded(e: f64, a: f64, e_min: f64) -> f64 {
    if e == 0.0 {
        0.0
    } else if a < 0.0 {
        e.abs().max(e_min).powf(a).copysign(e)
    } else {
        e.abs().powf(a).copysign(e)
    }
}

/// `(sig^a(e), sig^(2a-1)(e), sig^(3a-2)(e))` with one `powf`: with `m = |e|`,
/// `P = m^a` and `r = P/m = m^(a-1)`, the three magnitudes are `P`, `P r`,
/// `P r²` (the ratio form avoids underflow of `P²` for tiny `m`). A negative
/// exponent uses the guard of [`sig_guarded`] below `e_min`.
#[inline]
fn sig_triple(e: f64, a1: f64, a2: f64, a3: f64, e_min: f64) -> (f64, f64, f64) {
    if e == 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let m = e.abs();
    if m < e_min && (a2 < 0.0 || a3 < 0.0) {
        return (
            sig_guarded(e, a1, e_min),
            sig_guarded(e, a2, e_min),
            sig_guarded(e, a3, e_min),
        );
    }
    let p = m.powf(a1);
    let r = p / m;
    let p2 = p * r;
    let p3 = p2 * r;
    (p.copysign(e), p2.copysign(e), p3.copysign(e))
}

impl EsoParams {
    /// The gains as printed in the paper (sec. 4.1): c = (500, 50, 2000), a1 = 0.6, b1 = 1.4.
    pub fn paper_literal() -> Self {
        Self {
            c1: 500.0,
            c2: 50.0,
            c3: 2000.0,
            a1: 0.6,
            b1: 1.4,
            ..Self::default()
        }
    }

    /// The derived exponents `(a2, a3, b2, b3)` of eq. 12.
    pub fn exponents(&self) -> (f64, f64, f64, f64) {
        (
            2.0 * self.a1 - 1.0,
            3.0 * self.a1 - 2.0,
            2.0 * self.b1 - 1.0,
            3.0 * self.b1 - 2.0,
        )
    }

    /// Checks ranges (paper eq. 12-13) and that the coefficient matrix `P` is
    /// Hurwitz: `s³ + c1 s² + c2 s + c3` needs `c1, c2, c3 > 0` and `c1 c2 > c3`
    /// (Routh-Hurwitz). `field` prefixes the reported location.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        let f = |name: &str| format!("{field}.{name}");
        for (name, v) in [
            ("c1", self.c1),
            ("c2", self.c2),
            ("c3", self.c3),
            ("a1", self.a1),
            ("b1", self.b1),
            ("switch_time_s", self.switch_time_s),
            ("dv", self.dv),
            ("e_min", self.e_min),
        ] {
            if !v.is_finite() {
                return Err(SimError::invalid(f(name), "must be finite"));
            }
        }
        for (name, v) in [("c1", self.c1), ("c2", self.c2), ("c3", self.c3)] {
            if v <= 0.0 {
                return Err(SimError::invalid(f(name), "must be > 0"));
            }
        }
        if self.c1 * self.c2 <= self.c3 {
            return Err(SimError::invalid(
                f("c3"),
                format!(
                    "observer matrix P is not Hurwitz: need c1*c2 > c3, got {} <= {}",
                    self.c1 * self.c2,
                    self.c3
                ),
            ));
        }
        if !(self.a1 > 0.0 && self.a1 < 1.0) {
            return Err(SimError::invalid(f("a1"), "must be in (0, 1)"));
        }
        if self.b1 <= 1.0 {
            return Err(SimError::invalid(f("b1"), "must be > 1"));
        }
        if self.switch_time_s < 0.0 {
            return Err(SimError::invalid(f("switch_time_s"), "must be >= 0"));
        }
        if self.dv < 0.0 {
            return Err(SimError::invalid(f("dv"), "must be >= 0"));
        }
        if self.e_min <= 0.0 {
            return Err(SimError::invalid(f("e_min"), "must be > 0"));
        }
        Ok(())
    }

    /// Derivative of the observer state (eq. 12) with libm's `powf`, the form the equation
    /// reads as; `t_local` = time since the observer (re)started (drives the switch `T`),
    /// `x1` = measured pose, `f_hat` = nominal `F(x1, x2_hat)`, `g_tau` = nominal
    /// `G(x1) sat(tau)`. The integration schemes use [`Self::derivative_fixed`], which the
    /// tests hold to this one.
    pub fn derivative(
        &self,
        t_local: f64,
        x1: &Vector6,
        st: &EsoState,
        f_hat: &Vector6,
        g_tau: &Vector6,
    ) -> EsoState {
        let (a2, a3, b2, b3) = self.exponents();
        // T(t) = 0 for t <= Tu (the b exponents > 1 act far from zero), 1 after.
        let (x1e, x2e, x3e) = if t_local > self.switch_time_s {
            (self.a1, a2, a3)
        } else {
            (self.b1, b2, b3)
        };
        let mut d = EsoState::zeros();
        for k in 0..6 {
            let e = x1[k] - st.x1_hat[k];
            let (s1, s2, s3) = sig_triple(e, x1e, x2e, x3e, self.e_min);
            d.x1_hat[k] = st.x2_hat[k] + self.c1 * s1;
            d.x2_hat[k] = f_hat[k] + g_tau[k] + st.dl_hat[k] + self.c2 * s2;
            d.dl_hat[k] = self.c3 * s3 + self.dv * sign(e);
        }
        d
    }

    /// [`Self::derivative`] with the model term `F + G sat(τ)` given whole (the multirate
    /// scheme holds it over an observer step) and the fractional powers from `powers`
    /// (machine-independent, six channels in one call; `docs/integration.md`): the coupled
    /// scheme's observer, and one observer's form of [`Self::derivative_lanes`], which gives
    /// its bits lane by lane.
    // Inlined so that each integration's AVX2 copy has its own (`sim::stepping`,
    // `sim::multirate`).
    #[inline(always)]
    pub fn derivative_fixed(
        &self,
        powers: &EsoPowers,
        t_local: f64,
        x1: &Vector6,
        st: &EsoState,
        model: &Vector6,
    ) -> EsoState {
        // T(t) = 0 for t <= Tu (the b exponents > 1 act far from zero), 1 after.
        let set = if t_local > self.switch_time_s {
            &powers.after
        } else {
            &powers.before
        };
        let mut e = [0.0; 6];
        // Unused lanes and zero errors get base 1 so that every lane stays on the vector path.
        let mut m = [1.0; 8];
        let mut nonzero = [0.0f64; 6];
        for k in 0..6 {
            e[k] = x1[k] - st.x1_hat[k];
            let a = e[k].abs();
            let nz = a > 0.0;
            m[k] = if nz { a } else { 1.0 };
            nonzero[k] = if nz { 1.0 } else { 0.0 };
        }
        if (set[1].exponent() < 0.0 || set[2].exponent() < 0.0)
            && m[..6].iter().any(|&mk| mk < self.e_min)
        {
            return self.derivative_fixed_guarded(set, &e, st, model);
        }
        let p = set[0].pow8(&m);
        let (mut d1, mut d2, mut d3) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        for k in 0..6 {
            (d1[k], d2[k], d3[k]) = self.channel_derivative(
                p[k],
                m[k],
                nonzero[k].copysign(e[k]),
                st.x2_hat[k],
                st.dl_hat[k],
                model[k],
            );
        }
        EsoState {
            x1_hat: Vector6::from(d1),
            x2_hat: Vector6::from(d2),
            dl_hat: Vector6::from(d3),
        }
    }

    /// Eq. 12 of one channel from `p = m^a1` of its error's magnitude `m` and `sgn`, the sign of
    /// the error (±1, or 0 for a zero error): the ratio form of `sig_triple` (`r = p / m`, then
    /// `p r` and `p r²`). The one-observer and the side-by-side forms both call it, so their
    /// bits cannot drift apart.
    #[inline(always)]
    fn channel_derivative(
        &self,
        p: f64,
        m: f64,
        sgn: f64,
        x2_hat: f64,
        dl_hat: f64,
        model: f64,
    ) -> (f64, f64, f64) {
        let r = p / m;
        let p2 = p * r;
        let p3 = p2 * r;
        (
            x2_hat + self.c1 * (p * sgn),
            model + dl_hat + self.c2 * (p2 * sgn),
            self.c3 * (p3 * sgn) + self.dv * sgn,
        )
    }

    /// [`Self::derivative_fixed`] when a negative exponent meets an error below `e_min`
    /// (the printed gains only): the guard of [`sig_guarded`], one channel at a time.
    #[cold]
    fn derivative_fixed_guarded(
        &self,
        set: &[FixedPow; 3],
        e: &[f64; 6],
        st: &EsoState,
        model: &Vector6,
    ) -> EsoState {
        let mut d = EsoState::zeros();
        for k in 0..6 {
            let m = e[k].abs();
            let g = |pw: &FixedPow| {
                if e[k] == 0.0 {
                    return 0.0;
                }
                let base = if pw.exponent() < 0.0 {
                    m.max(self.e_min)
                } else {
                    m
                };
                pw.pow(base).copysign(e[k])
            };
            let (s1, s2, s3) = (g(&set[0]), g(&set[1]), g(&set[2]));
            d.x1_hat[k] = st.x2_hat[k] + self.c1 * s1;
            d.x2_hat[k] = model[k] + st.dl_hat[k] + self.c2 * s2;
            d.dl_hat[k] = self.c3 * s3 + self.dv * sign(e[k]);
        }
        d
    }

    /// The fixed powers of [`Self::derivative_fixed`] for these exponents.
    pub fn powers(&self) -> EsoPowers {
        let (a2, a3, b2, b3) = self.exponents();
        EsoPowers {
            after: [self.a1, a2, a3].map(FixedPow::new),
            before: [self.b1, b2, b3].map(FixedPow::new),
        }
    }
}

/// The most observers [`EsoLanes`] steps side by side.
pub const LANE_OBSERVERS: usize = 8;
/// Lanes of [`EsoLanes`]: lane `6 i + k` is axis `k` of observer `i`.
pub const LANES: usize = 6 * LANE_OBSERVERS;

/// The states of up to [`LANE_OBSERVERS`] observers channel by channel (structure of arrays),
/// so that eq. 12, which acts on each channel alone, runs over all their channels in one pass
/// and eight fractional powers at a time carry no unused lane.
#[derive(Debug, Clone, Copy)]
pub struct EsoLanes {
    /// `x1_hat` of every channel.
    pub x1_hat: [f64; LANES],
    /// `x2_hat` of every channel.
    pub x2_hat: [f64; LANES],
    /// `Dl_hat` of every channel.
    pub dl_hat: [f64; LANES],
}

impl EsoLanes {
    /// Every lane zero.
    pub fn zeros() -> Self {
        Self {
            x1_hat: [0.0; LANES],
            x2_hat: [0.0; LANES],
            dl_hat: [0.0; LANES],
        }
    }

    /// Observer `i`'s state into its lanes.
    #[inline(always)]
    pub fn set(&mut self, i: usize, st: &EsoState) {
        for k in 0..6 {
            self.x1_hat[6 * i + k] = st.x1_hat[k];
            self.x2_hat[6 * i + k] = st.x2_hat[k];
            self.dl_hat[6 * i + k] = st.dl_hat[k];
        }
    }

    /// Observer `i`'s state from its lanes.
    #[inline(always)]
    pub fn get(&self, i: usize) -> EsoState {
        let at = |a: &[f64; LANES]| Vector6::from_fn(|k, _| a[6 * i + k]);
        EsoState {
            x1_hat: at(&self.x1_hat),
            x2_hat: at(&self.x2_hat),
            dl_hat: at(&self.dl_hat),
        }
    }

    /// Observer `i`'s `x2_hat`.
    #[inline(always)]
    pub fn x2_hat(&self, i: usize) -> Vector6 {
        Vector6::from_fn(|k, _| self.x2_hat[6 * i + k])
    }

    /// `out = self + d k` in the first `n` lanes, the operations of `EsoState`'s `+` and `*`.
    #[inline(always)]
    pub fn plus_scaled(&self, d: &EsoLanes, k: f64, n: usize, out: &mut EsoLanes) {
        for (o, (a, b)) in out
            .parts_mut()
            .into_iter()
            .zip(self.parts().into_iter().zip(d.parts()))
        {
            for ((o, a), b) in o[..n].iter_mut().zip(&a[..n]).zip(&b[..n]) {
                *o = a + b * k;
            }
        }
    }

    /// `self += d k` in the first `n` lanes, the operations of `EsoState`'s `+` and `*`.
    #[inline(always)]
    pub fn add_scaled(&mut self, d: &EsoLanes, k: f64, n: usize) {
        for (o, b) in self.parts_mut().into_iter().zip(d.parts()) {
            for (o, b) in o[..n].iter_mut().zip(&b[..n]) {
                *o += b * k;
            }
        }
    }

    /// Kutta's third-order step end `self += (d1 + 4 d2 + d3) h/6` in the first `n` lanes, the
    /// operations of `EsoState`'s `+` and `*` in their order.
    #[inline(always)]
    pub fn add_rk3_end(&mut self, d: [&EsoLanes; 3], h: f64, n: usize) {
        let s = h / 6.0;
        let [d1, d2, d3] = d.map(EsoLanes::parts);
        for (c, o) in self.parts_mut().into_iter().enumerate() {
            let (d1, d2, d3) = (&d1[c][..n], &d2[c][..n], &d3[c][..n]);
            for (l, o) in o[..n].iter_mut().enumerate() {
                *o += (d1[l] + d2[l] * 4.0 + d3[l]) * s;
            }
        }
    }

    /// The classical Runge-Kutta step end `self += (d1 + 2 (d2 + d3) + d4) h/6` in the first
    /// `n` lanes, the operations of `EsoState`'s `+` and `*` in their order.
    #[inline(always)]
    pub fn add_rk4_end(&mut self, d: [&EsoLanes; 4], h: f64, n: usize) {
        let s = h / 6.0;
        let [d1, d2, d3, d4] = d.map(EsoLanes::parts);
        for (c, o) in self.parts_mut().into_iter().enumerate() {
            let (d1, d2, d3, d4) = (&d1[c][..n], &d2[c][..n], &d3[c][..n], &d4[c][..n]);
            for (l, o) in o[..n].iter_mut().enumerate() {
                *o += (d1[l] + (d2[l] + d3[l]) * 2.0 + d4[l]) * s;
            }
        }
    }

    #[inline(always)]
    fn parts(&self) -> [&[f64; LANES]; 3] {
        [&self.x1_hat, &self.x2_hat, &self.dl_hat]
    }

    #[inline(always)]
    fn parts_mut(&mut self) -> [&mut [f64; LANES]; 3] {
        [&mut self.x1_hat, &mut self.x2_hat, &mut self.dl_hat]
    }
}

impl EsoParams {
    /// [`Self::derivative_fixed`] of `n_obs` observers in their lanes, bit for bit: observer
    /// `i` at time `t_local[i]` since it (re)started, measuring `x1` against model terms
    /// `model`, into `d`. `lanes_used` (a multiple of 8, at least `6 n_obs`) is the number of
    /// lanes computed.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn derivative_lanes(
        &self,
        powers: &EsoPowers,
        n_obs: usize,
        lanes_used: usize,
        t_local: &[f64; LANE_OBSERVERS],
        x1: &[f64; LANES],
        st: &EsoLanes,
        model: &[f64; LANES],
        d: &mut EsoLanes,
    ) {
        debug_assert!(
            lanes_used.is_multiple_of(8) && 6 * n_obs <= lanes_used && lanes_used <= LANES
        );
        // Tells the compiler the loops stay inside the lanes (no bounds checks: they vectorise).
        let n = lanes_used.min(LANES);
        let after: [bool; LANE_OBSERVERS] =
            std::array::from_fn(|i| t_local[i] > self.switch_time_s);
        // Unused lanes go with the last observer.
        let is_after = |i: usize| after[i.min(n_obs - 1)];
        let exponents_of = |i: usize| {
            if is_after(i) {
                &powers.after
            } else {
                &powers.before
            }
        };
        let mut e = [0.0; LANES];
        // Zero errors (and the unused lanes) get base 1 so that every lane stays on the vector path.
        let mut m = [1.0; LANES];
        let mut nonzero = [0.0f64; LANES];
        for l in 0..n {
            e[l] = x1[l] - st.x1_hat[l];
            let a = e[l].abs();
            let nz = a > 0.0;
            m[l] = if nz { a } else { 1.0 };
            nonzero[l] = if nz { 1.0 } else { 0.0 };
        }
        let mut p = [0.0; LANES];
        for c in (0..n).step_by(8) {
            let chunk: &[f64; 8] = m[c..c + 8].try_into().expect("eight lanes");
            let (first, last) = (c / 6, (c + 7) / 6);
            let out: &mut [f64; 8] = (&mut p[c..c + 8]).try_into().expect("eight lanes");
            if is_after(first) == is_after(last) {
                *out = exponents_of(first)[0].pow8(chunk);
            } else {
                // Observers on both sides of their switching time share these eight lanes.
                let (pa, pb) = (powers.after[0].pow8(chunk), powers.before[0].pow8(chunk));
                for (k, o) in out.iter_mut().enumerate() {
                    *o = if is_after((c + k) / 6) { pa[k] } else { pb[k] };
                }
            }
        }
        for l in 0..n {
            let sgn = nonzero[l].copysign(e[l]);
            (d.x1_hat[l], d.x2_hat[l], d.dl_hat[l]) =
                self.channel_derivative(p[l], m[l], sgn, st.x2_hat[l], st.dl_hat[l], model[l]);
        }
        for i in 0..n_obs {
            let s = exponents_of(i);
            if (s[1].exponent() < 0.0 || s[2].exponent() < 0.0)
                && m[6 * i..6 * i + 6].iter().any(|&mk| mk < self.e_min)
            {
                let ei: [f64; 6] = e[6 * i..6 * i + 6].try_into().expect("six lanes");
                let model_i = Vector6::from_fn(|k, _| model[6 * i + k]);
                let g = self.derivative_fixed_guarded(s, &ei, &st.get(i), &model_i);
                d.set(i, &g);
            }
        }
    }
}

/// The observer's exponents prepared for [`FixedPow`]: `(a1, a2, a3)` after the switching
/// time and `(b1, b2, b3)` before it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EsoPowers {
    after: [FixedPow; 3],
    before: [FixedPow; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    /// MODEL §3: the printed a1 = 0.6 gives a3 = -0.2; the guard keeps it finite.
    #[test]
    fn literal_gains_are_finite_at_zero_and_tiny_error() {
        let p = EsoParams::paper_literal();
        let (_, a3, _, _) = p.exponents();
        assert!((a3 + 0.2).abs() < 1e-12);
        let x1 = Vector6::repeat(1.0);
        for e in [0.0, 1e-300, -1e-300, 1e-12, 5e-7, 1.0] {
            let st = EsoState::new(x1 - Vector6::repeat(e), Vector6::zeros());
            let d = p.derivative(2.0, &x1, &st, &Vector6::zeros(), &Vector6::zeros());
            assert!(d.is_finite(), "e = {e}");
            assert!(d.dl_hat[0].abs() <= p.c3 * p.e_min.powf(a3) + p.dv + 1e-9);
        }
    }

    /// The one-powf evaluation agrees with three separate powers.
    #[test]
    fn sig_triple_matches_separate_powers() {
        for (a1, emin) in [(0.9, 1e-6), (0.6, 1e-6), (1.1, 1e-6), (1.4, 1e-6)] {
            let (a2, a3) = (2.0 * a1 - 1.0, 3.0 * a1 - 2.0);
            for e in [1e-300, -1e-12, 3e-7, -0.02, 1.0, 7.5, -1e5] {
                let (s1, s2, s3) = sig_triple(e, a1, a2, a3, emin);
                for (got, a) in [(s1, a1), (s2, a2), (s3, a3)] {
                    let want = sig_guarded(e, a, emin);
                    assert!(
                        (got - want).abs() <= 1e-13 * want.abs(),
                        "{e} {a}: {got} vs {want}"
                    );
                }
            }
        }
    }

    /// The schemes' `derivative_fixed` is eq. 12 as `derivative` computes it with libm's `powf`,
    /// to a few units in the last place: both presets' exponents, before and after the switch,
    /// errors from zero and subnormal through below `e_min` (the printed gains' guard) to large.
    #[test]
    fn fixed_powers_agree_with_libm() {
        let errors = [0.0, 1e-300, -3e-9, 5e-7, -2e-4, 0.03, -1.5, 40.0];
        let model = Vector6::new(-1.0, 0.5, 2.0, -0.25, 0.125, 3.0);
        for p in [EsoParams::default(), EsoParams::paper_literal()] {
            let powers = p.powers();
            for t_local in [0.5 * p.switch_time_s, 2.0 * p.switch_time_s] {
                for shift in 0..errors.len() {
                    let e = Vector6::from_fn(|k, _| errors[(k + shift) % errors.len()]);
                    let x1 = Vector6::new(1.0, -2.0, 3.0, 0.1, -0.2, 0.3);
                    let mut st = EsoState::new(x1 - e, Vector6::repeat(0.5));
                    st.dl_hat = Vector6::repeat(-0.25);
                    let fixed = p.derivative_fixed(&powers, t_local, &x1, &st, &model);
                    let libm = p.derivative(t_local, &x1, &st, &model, &Vector6::zeros());
                    for (a, b) in [
                        (fixed.x1_hat, libm.x1_hat),
                        (fixed.x2_hat, libm.x2_hat),
                        (fixed.dl_hat, libm.dl_hat),
                    ] {
                        for k in 0..6 {
                            let tol = 1e-14 * b[k].abs().max(1e-300);
                            assert!((a[k] - b[k]).abs() <= tol, "{e:?} {k}: {a} vs {b}");
                        }
                    }
                }
            }
        }
    }

    /// Eq. 12 of observers side by side gives each one's `derivative_fixed` bits: errors from
    /// zero and subnormal through below `e_min` to large, observers on both sides of their
    /// switching time in the same eight lanes, the printed gains' guard among them.
    #[test]
    fn lanes_give_each_observers_bits() {
        let errors = [0.0, 1e-300, -3e-9, 5e-7, -2e-4, 0.03, -1.5, 40.0];
        for p in [EsoParams::default(), EsoParams::paper_literal()] {
            let powers = p.powers();
            for n_obs in [1usize, 5, 8] {
                let n = (6 * n_obs).div_ceil(8) * 8;
                let t_local: [f64; LANE_OBSERVERS] = std::array::from_fn(|i| {
                    p.switch_time_s + if i % 3 == 1 { -0.01 } else { 0.02 }
                });
                let (mut x1, mut model, mut st) = ([0.0; LANES], [0.0; LANES], EsoLanes::zeros());
                let mut singles = Vec::new();
                for i in 0..n_obs {
                    let mut one = EsoState::zeros();
                    let (mut x1_i, mut model_i) = (Vector6::zeros(), Vector6::zeros());
                    for k in 0..6 {
                        let l = 6 * i + k;
                        x1_i[k] = 0.5 * l as f64 - 3.0;
                        one.x1_hat[k] = x1_i[k] - errors[(i + 3 * k) % errors.len()];
                        one.x2_hat[k] = 0.1 * k as f64 - 0.2 * i as f64;
                        one.dl_hat[k] = 0.01 * (l as f64).sin();
                        model_i[k] = 1.0 / (1.0 + l as f64);
                        (x1[l], model[l]) = (x1_i[k], model_i[k]);
                    }
                    st.set(i, &one);
                    singles.push(p.derivative_fixed(&powers, t_local[i], &x1_i, &one, &model_i));
                }
                let mut d = EsoLanes::zeros();
                p.derivative_lanes(&powers, n_obs, n, &t_local, &x1, &st, &model, &mut d);
                for (i, want) in singles.iter().enumerate() {
                    let got = d.get(i);
                    for (a, b) in [
                        (got.x1_hat, want.x1_hat),
                        (got.x2_hat, want.x2_hat),
                        (got.dl_hat, want.dl_hat),
                    ] {
                        assert_eq!(
                            a.map(f64::to_bits),
                            b.map(f64::to_bits),
                            "observer {i} of {n_obs}"
                        );
                    }
                }
            }
        }
    }

    /// Eq. 12 at e = 0: no injection, the model part only.
    #[test]
    fn zero_error_gives_model_derivative() {
        let p = EsoParams::default();
        let x1 = Vector6::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3);
        let mut st = EsoState::new(x1, Vector6::repeat(0.5));
        st.dl_hat = Vector6::repeat(0.25);
        let f = Vector6::repeat(-1.0);
        let g = Vector6::repeat(2.0);
        let d = p.derivative(0.5, &x1, &st, &f, &g);
        assert_eq!(d.x1_hat, st.x2_hat);
        assert_eq!(d.x2_hat, f + g + st.dl_hat);
        assert_eq!(d.dl_hat, Vector6::zeros());
    }

    /// Eq. 13: before Tu the b exponents act, after it the a exponents.
    #[test]
    fn switch_selects_exponents() {
        let p = EsoParams::default();
        let x1 = Vector6::repeat(4.0);
        let st = EsoState::new(Vector6::zeros(), Vector6::zeros());
        let z = Vector6::zeros();
        let before = p.derivative(p.switch_time_s, &x1, &st, &z, &z);
        let after = p.derivative(p.switch_time_s + 1e-9, &x1, &st, &z, &z);
        assert!((before.x1_hat[0] - p.c1 * 4f64.powf(p.b1)).abs() < 1e-9);
        assert!((after.x1_hat[0] - p.c1 * 4f64.powf(p.a1)).abs() < 1e-9);
    }

    #[test]
    fn validation_names_the_field() {
        let p = EsoParams {
            c3: 1e9,
            ..EsoParams::default()
        };
        match p.validate("observer") {
            Err(SimError::Invalid { field, .. }) => assert_eq!(field, "observer.c3"),
            other => panic!("{other:?}"),
        }
        let p = EsoParams {
            a1: 1.2,
            ..EsoParams::default()
        };
        assert!(matches!(p.validate("o"), Err(SimError::Invalid { field, .. }) if field == "o.a1"));
        assert!(EsoParams::default().validate("o").is_ok());
        assert!(EsoParams::paper_literal().validate("o").is_ok());
    }
}

//! The auxiliary saturation system (paper eq. 36-37, MODEL §5).
//!
//! ```text
//! dtau   = sat(tau) - tau
//! vs_dot = 0                                                       if |vs| < zeta
//! vs_dot = -l1 sig^p(vs) - l2 sig^q(vs) - h(vs, s, dtau) + a_id G dtau   otherwise
//! h      = ((|s| + |vs|) lmax(B) a_id kappa + k_vs lmax(Gamma) |s| |vs|) / |vs|² * vs
//! u3     = +G^-1 B^-1 k_vs vs / a_id
//! ```
//!
//! Norms are Euclidean over the six channels, `sig` is element-wise. Three
//! modes: `paper` (as above), `filtered` (no dead zone and no `h`:
//! `vs_dot = -l1 sig^p(vs) - l2 sig^q(vs) + a_id G dtau`) and `off` (`vs = 0`).
//!
//! In `paper` mode `h` grows like `1/|vs|` and drives `vs` into the dead zone
//! in well under a microsecond; an explicit step would overshoot through the
//! origin. The sub-steps are explicit Euler segments and the entry is handled
//! analytically: when a segment `vs + theta h vs_dot` meets the ball
//! `|vs| = zeta` (the smaller root of the quadratic in theta lies in [0, 1]),
//! the state lands just inside at that point and then stays frozen
//! (`vs_dot = 0` inside). A segment that passes the origin's hyperplane
//! without meeting the ball is halved. The `filtered` mode is smooth away
//! from zero and uses RK4 sub-steps.
//!
//! The sign of `u3` was lost in the extraction; `+` is the stable reading
//! (MODEL §5: `-` gives positive feedback with `filtered`).

use crate::core::error::SimError;
use crate::core::math::{Vector6, sig6};
use serde::{Deserialize, Serialize};

/// Which auxiliary system runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AuxMode {
    /// Eq. 36-37 as printed (dead zone and `h`).
    #[default]
    Paper,
    /// Without dead zone and `h`.
    Filtered,
    /// No compensation (`u3 = 0`).
    Off,
}

/// Parameters of the auxiliary saturation system (sec. 4.1 values by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AuxParams {
    /// Which system runs.
    pub mode: AuxMode,
    /// `l1` (> 0).
    pub l1: f64,
    /// `l2` (> 0).
    pub l2: f64,
    /// `p` (> 1).
    pub p: f64,
    /// `q` in (0, 1).
    pub q: f64,
    /// `k_vs` (written `k_zeta` in the paper), gain of `u3` and of the `h` cross term.
    pub k_vs: f64,
    /// `kappa`, the bound on `|G dtau|` of Assumption 4.
    pub kappa: f64,
    /// Initial state `vs(0)`, every channel.
    pub vs0: f64,
    /// Dead-zone radius `zeta` (> 0).
    pub zeta: f64,
    /// Sub-steps per control sample for this system's own integration.
    pub substeps: u32,
}

impl Default for AuxParams {
    /// Paper sec. 4.1: l1 = l2 = 1.2, p 1.1, q 0.7, k_vs 0.01, kappa 1000, vs0 0.01, zeta 0.001.
    fn default() -> Self {
        Self {
            mode: AuxMode::Paper,
            l1: 1.2,
            l2: 1.2,
            p: 1.1,
            q: 0.7,
            k_vs: 0.01,
            kappa: 1000.0,
            vs0: 0.01,
            zeta: 0.001,
            substeps: 10,
        }
    }
}

impl AuxParams {
    /// Range checks; `field` prefixes the reported location.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        let f = |name: &str| format!("{field}.{name}");
        for (name, v) in [
            ("l1", self.l1),
            ("l2", self.l2),
            ("p", self.p),
            ("q", self.q),
            ("k_vs", self.k_vs),
            ("kappa", self.kappa),
            ("vs0", self.vs0),
            ("zeta", self.zeta),
        ] {
            if !v.is_finite() {
                return Err(SimError::invalid(f(name), "must be finite"));
            }
        }
        if self.l1 <= 0.0 {
            return Err(SimError::invalid(f("l1"), "must be > 0"));
        }
        if self.l2 <= 0.0 {
            return Err(SimError::invalid(f("l2"), "must be > 0"));
        }
        if self.p <= 1.0 {
            return Err(SimError::invalid(f("p"), "must be > 1"));
        }
        if !(self.q > 0.0 && self.q < 1.0) {
            return Err(SimError::invalid(f("q"), "must be in (0, 1)"));
        }
        if self.k_vs < 0.0 {
            return Err(SimError::invalid(f("k_vs"), "must be >= 0"));
        }
        if self.kappa < 0.0 {
            return Err(SimError::invalid(f("kappa"), "must be >= 0"));
        }
        if self.zeta <= 0.0 {
            return Err(SimError::invalid(f("zeta"), "must be > 0"));
        }
        if self.substeps == 0 || self.substeps > 10_000 {
            return Err(SimError::invalid(f("substeps"), "must be in 1..=10000"));
        }
        Ok(())
    }
}

/// The inputs held over one control interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuxInputs {
    /// `a_id G dtau`, the saturation excess mapped to earth-frame acceleration.
    pub g_dtau: Vector6,
    /// `|s|`, Euclidean norm of the sliding variable.
    pub norm_s: f64,
    /// `lmax(B)`.
    pub lmax_b: f64,
    /// `lmax(Gamma)`.
    pub lmax_gamma: f64,
    /// In-degree weight `a_id`.
    pub a_id: f64,
}

/// The auxiliary system's state `vs` and its integrator.
#[derive(Debug, Clone, PartialEq)]
pub struct AuxSystem {
    params: AuxParams,
    /// The state `vs` (the paper's `varsigma`).
    pub vs: Vector6,
}

impl AuxSystem {
    /// A system at its initial state (`vs0`, or zero when `off`).
    pub fn new(params: &AuxParams) -> Self {
        let vs = match params.mode {
            AuxMode::Off => Vector6::zeros(),
            _ => Vector6::repeat(params.vs0),
        };
        Self {
            params: params.clone(),
            vs,
        }
    }

    /// The mode in use.
    pub fn mode(&self) -> AuxMode {
        self.params.mode
    }

    /// True when `|vs| < zeta` (the paper mode's frozen region).
    pub fn in_dead_zone(&self) -> bool {
        self.vs.norm() < self.params.zeta
    }

    /// The right-hand side of eq. 36 (`paper`) or its filtered form at `vs`.
    pub fn derivative(&self, vs: &Vector6, inp: &AuxInputs) -> Vector6 {
        let p = &self.params;
        let base = -sig6(vs, p.p) * p.l1 - sig6(vs, p.q) * p.l2 + inp.g_dtau;
        match p.mode {
            AuxMode::Off => Vector6::zeros(),
            AuxMode::Filtered => base,
            AuxMode::Paper => {
                let n = vs.norm();
                if n < p.zeta {
                    return Vector6::zeros();
                }
                // eq. 37
                let num = (inp.norm_s + n) * inp.lmax_b * inp.a_id * p.kappa
                    + p.k_vs * inp.lmax_gamma * inp.norm_s * n;
                base - vs * (num / (n * n))
            }
        }
    }

    /// Advance the state over a control interval `ts` with the inputs held.
    pub fn advance(&mut self, ts: f64, inp: &AuxInputs) -> Result<(), SimError> {
        if ts <= 0.0 {
            return Ok(());
        }
        let n = self.params.substeps.max(1);
        let h = ts / f64::from(n);
        match self.params.mode {
            AuxMode::Off => {}
            AuxMode::Filtered => {
                for _ in 0..n {
                    let v = self.vs;
                    let k1 = self.derivative(&v, inp);
                    let k2 = self.derivative(&(v + k1 * (0.5 * h)), inp);
                    let k3 = self.derivative(&(v + k2 * (0.5 * h)), inp);
                    let k4 = self.derivative(&(v + k3 * h), inp);
                    self.vs = v + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
                }
            }
            AuxMode::Paper => {
                for _ in 0..n {
                    if self.in_dead_zone() {
                        break;
                    }
                    self.paper_segment(h, inp, 0);
                }
            }
        }
        if self.vs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SimError::Diverged(
                "auxiliary saturation state vs is not finite".into(),
            ))
        }
    }

    fn paper_segment(&mut self, h: f64, inp: &AuxInputs, depth: u32) {
        if self.in_dead_zone() {
            return;
        }
        let zeta = self.params.zeta;
        let vs = self.vs;
        let step = self.derivative(&vs, inp) * h;
        // Smaller root of |vs + theta step|² = zeta² (c >= 0 outside the ball).
        let qa = step.norm_squared();
        let qb = 2.0 * vs.dot(&step);
        let qc = vs.norm_squared() - zeta * zeta;
        let disc = qb * qb - 4.0 * qa * qc;
        if qa > 0.0 && disc >= 0.0 {
            let th = (-qb - disc.sqrt()) / (2.0 * qa);
            if (0.0..=1.0).contains(&th) {
                // Land just inside the dead zone where the segment meets it.
                self.vs = (vs + step * th) * (1.0 - 1e-9);
                return;
            }
        }
        let cand = vs + step;
        if cand.dot(&vs) <= 0.0 {
            if depth < 30 {
                self.paper_segment(0.5 * h, inp, depth + 1);
                self.paper_segment(0.5 * h, inp, depth + 1);
            } else {
                self.vs = vs * (zeta * (1.0 - 1e-9) / vs.norm());
            }
            return;
        }
        self.vs = cand;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(g: f64) -> AuxInputs {
        AuxInputs {
            g_dtau: Vector6::repeat(g),
            norm_s: 3.0,
            lmax_b: 0.2,
            lmax_gamma: 1.0,
            a_id: 1.0,
        }
    }

    /// MODEL §5: with the printed gains `h` collapses vs into the dead zone at once,
    /// landing just inside (never overshooting through zero), and it then stays.
    #[test]
    fn paper_mode_enters_dead_zone_and_freezes() {
        let p = AuxParams::default();
        let mut a = AuxSystem::new(&p);
        assert!(!a.in_dead_zone());
        a.advance(0.01, &inputs(0.5)).unwrap();
        assert!(a.in_dead_zone());
        let n = a.vs.norm();
        assert!(n > 0.99 * p.zeta && n < p.zeta, "|vs| = {n}");
        // Same direction as the start (all channels positive): landed, not crossed.
        assert!(a.vs.iter().all(|v| *v > 0.0));
        let before = a.vs;
        a.advance(0.01, &inputs(50.0)).unwrap();
        assert_eq!(a.vs, before);
    }

    /// Filtered mode is a stable filter of `a_id G dtau`: for a constant input it
    /// settles where `l1 sig^p(vs) + l2 sig^q(vs) = g`.
    #[test]
    fn filtered_mode_settles_to_balance() {
        let p = AuxParams {
            mode: AuxMode::Filtered,
            ..AuxParams::default()
        };
        let mut a = AuxSystem::new(&p);
        let inp = inputs(2.0);
        for _ in 0..2000 {
            a.advance(0.01, &inp).unwrap();
        }
        let v = a.vs[0];
        let bal = p.l1 * v.powf(p.p) + p.l2 * v.powf(p.q);
        assert!((bal - 2.0).abs() < 1e-6, "{v} {bal}");
    }

    #[test]
    fn off_mode_is_zero() {
        let p = AuxParams {
            mode: AuxMode::Off,
            ..AuxParams::default()
        };
        let mut a = AuxSystem::new(&p);
        a.advance(0.01, &inputs(100.0)).unwrap();
        assert_eq!(a.vs, Vector6::zeros());
    }
}

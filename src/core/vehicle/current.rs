//! The environment (MODEL §1, paper sec. 4.1): the first-order Gauss–Markov ocean-current speed
//! `V̇c + μ Vc = w`, flowing horizontally toward a fixed heading, driven by a seeded portable RNG;
//! and the optional extra external force `d(t)`, a sinusoid per body channel.

use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::core::error::SimError;
use crate::core::math::{Vector3, Vector6};
use crate::core::rng::SimRng;

/// How the Gauss–Markov equation is discretised once per control sample Ts.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum CurrentDiscretisation {
    /// `Vc(k+1) = Vc(k) + Ts (w_k − μ Vc(k))`, `w_k ~ N(mean, variance)`: the paper's w read as a
    /// per-sample Gaussian (stationary spread ≈ 0.04 m/s for the paper at Ts = 10 ms; shrinks
    /// with √Ts, so it describes the control step rather than the sea).
    Sample,
    /// Euler–Maruyama of the SDE with white noise of intensity `variance`:
    /// `Vc(k+1) = Vc(k) + Ts (mean − μ Vc(k)) + √Ts σ ξ_k`, `ξ_k ~ N(0, 1)` (spread ≈ 0.41 m/s).
    /// The default and the paper preset's reading (docs/table5.md, docs/deviations.md row 12).
    #[default]
    Continuous,
}

/// Parameters of the ocean current (paper sec. 4.1); the default is the paper's current.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CurrentParams {
    /// Inverse time constant μ > 0, 1/s.
    pub mu: f64,
    /// Mean of the driving noise w, m/s².
    pub noise_mean: f64,
    /// Variance of the driving noise w, (m/s²)² (per sample, or intensity for `continuous`).
    pub noise_variance: f64,
    /// Direction the current flows toward, degrees clockwise from north (NED, horizontal).
    pub heading_deg: f64,
    /// Initial speed Vc(0), m/s; `None` means the stationary mean `noise_mean / mu`.
    pub initial_speed: Option<f64>,
    /// Discretisation of the Gauss–Markov equation.
    pub discretisation: CurrentDiscretisation,
    /// `false` turns the current off (zero velocity, no random draws).
    pub enabled: bool,
}

impl Default for CurrentParams {
    /// μ = 3, w white noise of mean 1 and unit intensity, toward 30°, Vc(0) = 1/μ: the paper
    /// preset's current (the continuous-time reading, docs/table5.md).
    fn default() -> Self {
        CurrentParams {
            mu: 3.0,
            noise_mean: 1.0,
            noise_variance: 1.0,
            heading_deg: 30.0,
            initial_speed: None,
            discretisation: CurrentDiscretisation::Continuous,
            enabled: true,
        }
    }
}

impl CurrentParams {
    /// Checks every value; the error names the field under `field`, e.g. `current.mu`.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        if !(self.mu.is_finite() && self.mu > 0.0) {
            return Err(SimError::invalid(
                format!("{field}.mu"),
                format!("must be finite and > 0, 1/s (got {})", self.mu),
            ));
        }
        if !self.noise_mean.is_finite() {
            return Err(SimError::invalid(
                format!("{field}.noise_mean"),
                "must be finite",
            ));
        }
        if !(self.noise_variance.is_finite() && self.noise_variance >= 0.0) {
            return Err(SimError::invalid(
                format!("{field}.noise_variance"),
                format!("must be finite and >= 0 (got {})", self.noise_variance),
            ));
        }
        if !self.heading_deg.is_finite() {
            return Err(SimError::invalid(
                format!("{field}.heading_deg"),
                "must be finite",
            ));
        }
        if let Some(v) = self.initial_speed
            && !v.is_finite()
        {
            return Err(SimError::invalid(
                format!("{field}.initial_speed"),
                "must be finite",
            ));
        }
        Ok(())
    }

    /// Checks that the sample time `ts`, s, keeps the discrete recursion stable (`0 < μ Ts < 2`).
    pub fn validate_sample_time(&self, field: &str, ts: f64) -> Result<(), SimError> {
        let a = self.mu * ts;
        if !(ts > 0.0 && a < 2.0) {
            return Err(SimError::invalid(
                field,
                format!(
                    "{} 1/s with the sample time ts_s = {ts} s makes the current's recursion unstable: need 0 < mu * ts_s < 2, so mu < {} 1/s",
                    self.mu,
                    2.0 / ts
                ),
            ));
        }
        Ok(())
    }

    /// The stationary mean of Vc, m/s: `noise_mean / mu` (both discretisations).
    pub fn stationary_mean(&self) -> f64 {
        self.noise_mean / self.mu
    }

    /// The exact stationary variance of the discrete recursion at sample time `ts`, (m/s)²:
    /// `Ts² σ² / (1 − (1 − μTs)²)` (`sample`) or `Ts σ² / (1 − (1 − μTs)²)` (`continuous`).
    pub fn stationary_variance(&self, ts: f64) -> f64 {
        let phi = 1.0 - self.mu * ts;
        let gain = match self.discretisation {
            CurrentDiscretisation::Sample => ts * ts,
            CurrentDiscretisation::Continuous => ts,
        };
        gain * self.noise_variance / (1.0 - phi * phi)
    }
}

/// The swarm-wide ocean current: the Gauss–Markov speed and its fixed horizontal direction.
#[derive(Clone, Debug, PartialEq)]
pub struct Current {
    params: CurrentParams,
    speed: f64,
    /// Unit flow direction, NED.
    dir: Vector3,
    sigma: f64,
}

impl Current {
    /// A current at its initial speed (`initial_speed`, or the stationary mean).
    pub fn new(p: &CurrentParams) -> Self {
        let mut c = Current {
            params: p.clone(),
            speed: p.initial_speed.unwrap_or_else(|| p.stationary_mean()),
            dir: Vector3::zeros(),
            sigma: 0.0,
        };
        c.derive();
        c
    }

    fn derive(&mut self) {
        let h = self.params.heading_deg.to_radians();
        self.dir = Vector3::new(h.cos(), h.sin(), 0.0);
        self.sigma = self.params.noise_variance.sqrt();
    }

    /// Replaces the parameters, keeping the present speed (a change of regime, not a restart).
    pub fn set_params(&mut self, p: &CurrentParams) {
        self.params = p.clone();
        self.derive();
    }

    /// Advances the speed by one control sample `ts`, s, drawing one standard normal from `rng`
    /// (nothing is drawn while disabled).
    pub fn step(&mut self, rng: &mut SimRng, ts: f64) {
        if !self.params.enabled {
            return;
        }
        let xi: f64 = StandardNormal.sample(rng);
        let p = &self.params;
        self.speed += match p.discretisation {
            CurrentDiscretisation::Sample => {
                ts * (p.noise_mean + self.sigma * xi - p.mu * self.speed)
            }
            CurrentDiscretisation::Continuous => {
                ts * (p.noise_mean - p.mu * self.speed) + ts.sqrt() * self.sigma * xi
            }
        };
    }

    /// Current speed Vc, m/s (signed: the process is not clipped).
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Current velocity `vc_n = Vc (cos h, sin h, 0)`, m/s, NED; zero while disabled.
    pub fn velocity_ned(&self) -> Vector3 {
        if self.params.enabled {
            self.dir * self.speed
        } else {
            Vector3::zeros()
        }
    }
}

/// Extra external force `d(t)_k = offset_k + amplitude_k sin(ω_k t + phase_k)`, body frame,
/// N (channels 1-3) or N·m (4-6) (MODEL §1, optional; the default is zero).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ExternalForce {
    /// Amplitude per channel, N or N·m.
    pub amplitude: [f64; 6],
    /// Angular frequency per channel, rad/s.
    pub omega: [f64; 6],
    /// Phase per channel, rad.
    pub phase: [f64; 6],
    /// Constant part per channel, N or N·m.
    pub offset: [f64; 6],
}

impl ExternalForce {
    /// Checks that every value is finite; errors name the field under `field`.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        for (name, arr) in [
            ("amplitude", &self.amplitude),
            ("omega", &self.omega),
            ("phase", &self.phase),
            ("offset", &self.offset),
        ] {
            for (k, x) in arr.iter().enumerate() {
                if !x.is_finite() {
                    return Err(SimError::invalid(
                        format!("{field}.{name}[{k}]"),
                        "must be finite",
                    ));
                }
            }
        }
        Ok(())
    }

    /// `true` when d(t) is identically zero.
    pub fn is_zero(&self) -> bool {
        self.amplitude.iter().all(|&a| a == 0.0) && self.offset.iter().all(|&o| o == 0.0)
    }

    /// `d(t)` at time `t`, s; body frame.
    #[inline]
    pub fn at(&self, t: f64) -> Vector6 {
        let mut d = Vector6::from(self.offset);
        for k in 0..6 {
            // Skipping silent channels saves a sine per channel per RK4 stage.
            if self.amplitude[k] != 0.0 {
                d[k] += self.amplitude[k] * (self.omega[k] * t + self.phase[k]).sin();
            }
        }
        d
    }
}

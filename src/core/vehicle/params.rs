//! Vehicle parameters as serde structs: the paper's vehicle (Tables 1-2, MODEL §1) as the default,
//! validation that names the bad field, and the scaled nominal copy used by the observer and the
//! controllers (paper sec. 4.1: 70 % of the true model).
//!
//! [`VehicleModel`] (the precomputed matrices) lives in `dynamics` and is re-exported here.

use serde::{Deserialize, Serialize};

use crate::core::error::SimError;

pub use super::dynamics::VehicleModel;
pub use super::earth::lumped_disturbance;

/// Physical parameters of one vehicle. Body axes are Fossen's (x forward, y starboard, z down),
/// with the body origin CO as reference point; channel order is `[surge, sway, heave, roll, pitch, yaw]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Rigid-body mass m, kg.
    pub mass: f64,
    /// Principal moments of inertia about the centre of gravity `(Ix, Iy, Iz)`, kg·m², body axes;
    /// products of inertia are zero (paper Table 1).
    pub inertia: [f64; 3],
    /// Diagonal of the added-mass matrix `M_A`, kg (surge, sway, heave) and kg·m² (roll, pitch, yaw).
    pub added_mass: [f64; 6],
    /// Diagonal of the linear damping `D_L`, kg/s (translation) and kg·m²/s (rotation).
    pub damping_linear: [f64; 6],
    /// Diagonal of the quadratic damping `D_Q` (multiplied by |v_r|), kg/m (translation) and kg·m² (rotation).
    pub damping_quadratic: [f64; 6],
    /// Centre of gravity r_g relative to the body origin, m, body frame.
    pub r_g: [f64; 3],
    /// Centre of buoyancy r_b relative to the body origin, m, body frame (z down: negative is above).
    pub r_b: [f64; 3],
    /// Gravitational acceleration g, m/s².
    pub gravity: f64,
    /// Weight W, N; `None` means `m·g`.
    pub weight: Option<f64>,
    /// Buoyancy B, N; `None` means `m·g` (neutrally buoyant).
    pub buoyancy: Option<f64>,
}

impl Default for VehicleParams {
    /// The paper's vehicle (Tables 1-2 as decoded in MODEL §1): m = 92 kg, I = (49, 84, 79) kg·m²,
    /// r_g = 0, centre of buoyancy 0.05 m above the CG, W = B = m·9.81.
    fn default() -> Self {
        VehicleParams {
            mass: 92.0,
            inertia: [49.0, 84.0, 79.0],
            added_mass: [40.6, 82.3, 114.6, 55.7, 76.5, 59.1],
            damping_linear: [21.9, 47.4, 53.5, 71.9, 97.3, 86.9],
            damping_quadratic: [24.5, 34.7, 40.2, 42.1, 48.3, 39.3],
            r_g: [0.0, 0.0, 0.0],
            r_b: [0.0, 0.0, -0.05],
            gravity: 9.81,
            weight: None,
            buoyancy: None,
        }
    }
}

impl VehicleParams {
    /// Weight W, N (`weight` or `m·g`).
    pub fn weight_n(&self) -> f64 {
        self.weight.unwrap_or(self.mass * self.gravity)
    }

    /// Buoyancy B, N (`buoyancy` or `m·g`).
    pub fn buoyancy_n(&self) -> f64 {
        self.buoyancy.unwrap_or(self.mass * self.gravity)
    }

    /// The nominal model of paper sec. 4.1: m, inertias, M_A, D_L and D_Q scaled by `scale`, and an
    /// explicit W or B scaled too (so by default W_nom = B_nom = scale·m·g); r_g, r_b and g unchanged.
    pub fn nominal(&self, scale: f64) -> VehicleParams {
        let s6 = |a: [f64; 6]| a.map(|x| x * scale);
        VehicleParams {
            mass: self.mass * scale,
            inertia: self.inertia.map(|x| x * scale),
            added_mass: s6(self.added_mass),
            damping_linear: s6(self.damping_linear),
            damping_quadratic: s6(self.damping_quadratic),
            r_g: self.r_g,
            r_b: self.r_b,
            gravity: self.gravity,
            weight: self.weight.map(|w| w * scale),
            buoyancy: self.buoyancy.map(|b| b * scale),
        }
    }

    /// Checks every value; the error names the field under `field`, e.g.
    /// `vehicle.added_mass[2]: must be >= 0`.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        positive(field, "mass", self.mass)?;
        for (k, &x) in self.inertia.iter().enumerate() {
            positive(field, &format!("inertia[{k}]"), x)?;
        }
        for (name, arr) in [
            ("added_mass", &self.added_mass),
            ("damping_linear", &self.damping_linear),
            ("damping_quadratic", &self.damping_quadratic),
        ] {
            for (k, &x) in arr.iter().enumerate() {
                non_negative(field, &format!("{name}[{k}]"), x)?;
            }
        }
        for (name, arr) in [("r_g", &self.r_g), ("r_b", &self.r_b)] {
            for (k, &x) in arr.iter().enumerate() {
                if !x.is_finite() {
                    return Err(SimError::invalid(
                        format!("{field}.{name}[{k}]"),
                        "must be finite",
                    ));
                }
            }
        }
        non_negative(field, "gravity", self.gravity)?;
        if let Some(w) = self.weight {
            non_negative(field, "weight", w)?;
        }
        if let Some(b) = self.buoyancy {
            non_negative(field, "buoyancy", b)?;
        }
        Ok(())
    }
}

fn positive(field: &str, name: &str, x: f64) -> Result<(), SimError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(
            format!("{field}.{name}"),
            format!("must be finite and > 0 (got {x})"),
        ))
    }
}

fn non_negative(field: &str, name: &str, x: f64) -> Result<(), SimError> {
    if !x.is_finite() {
        Err(SimError::invalid(
            format!("{field}.{name}"),
            format!("must be finite (got {x})"),
        ))
    } else if x < 0.0 {
        Err(SimError::invalid(
            format!("{field}.{name}"),
            format!("must be >= 0 (got {x})"),
        ))
    } else {
        Ok(())
    }
}

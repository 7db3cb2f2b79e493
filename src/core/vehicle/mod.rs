//! The vehicle plant (MODEL §1-2, paper eq. 1-5): parameters, kinematics, kinetics, actuators,
//! ocean current and the earth-frame form; [`PlantState`], the 12-state `[η; v]`; and [`Plant`],
//! one vehicle's true model, actuators and external force stepped with RK4 under a held input.

use std::ops::{Add, Mul, Sub};

use serde::{Deserialize, Serialize};

use crate::core::error::SimError;
use crate::core::integrate::rk4_step;
use crate::core::math::{Vector3, Vector6};
use crate::core::vehicle::kinematics::Pose;

pub mod actuator;
pub mod current;
pub mod dynamics;
pub mod earth;
pub mod kinematics;
pub mod params;

pub use actuator::{ActuatorFault, Actuators};
pub use current::{Current, CurrentDiscretisation, CurrentParams, ExternalForce};
pub use dynamics::VehicleModel;
pub use earth::{lumped_disturbance, lumped_disturbance_pose};
pub use params::VehicleParams;

/// The 12-state of one vehicle: pose η in NED and velocity v in the body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantState {
    /// `[x, y, z, φ, θ, ψ]`: position m (NED, z down) and Euler angles rad (not wrapped).
    pub eta: Vector6,
    /// `[u, v, w, p, q, r]`: linear velocity m/s and angular velocity rad/s, body frame.
    pub v: Vector6,
}

impl PlantState {
    /// A state from pose and velocity.
    pub fn new(eta: Vector6, v: Vector6) -> Self {
        PlantState { eta, v }
    }

    /// `true` when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.eta.iter().chain(self.v.iter()).all(|x| x.is_finite())
    }

    /// `Err(Diverged)` unless every component is finite.
    pub fn check_finite(&self) -> Result<(), SimError> {
        if self.is_finite() {
            Ok(())
        } else {
            Err(SimError::Diverged(format!(
                "plant state is not finite: eta = {:?}, v = {:?}",
                self.eta.as_slice(),
                self.v.as_slice()
            )))
        }
    }

    /// The state as one 12-vector `[η; v]`.
    pub fn to_vector(&self) -> nalgebra::SVector<f64, 12> {
        let mut y = nalgebra::SVector::<f64, 12>::zeros();
        y.fixed_rows_mut::<6>(0).copy_from(&self.eta);
        y.fixed_rows_mut::<6>(6).copy_from(&self.v);
        y
    }
}

impl Add for PlantState {
    type Output = PlantState;
    #[inline]
    fn add(self, o: PlantState) -> PlantState {
        PlantState {
            eta: self.eta + o.eta,
            v: self.v + o.v,
        }
    }
}

impl Sub for PlantState {
    type Output = PlantState;
    #[inline]
    fn sub(self, o: PlantState) -> PlantState {
        PlantState {
            eta: self.eta - o.eta,
            v: self.v - o.v,
        }
    }
}

impl Mul<f64> for PlantState {
    type Output = PlantState;
    #[inline]
    fn mul(self, s: f64) -> PlantState {
        PlantState {
            eta: self.eta * s,
            v: self.v * s,
        }
    }
}

/// One vehicle's true plant: model, actuators (saturation limits and fault) and external force d(t).
/// The engine integrates every follower through [`Plant::derivative_at`], the path the plant
/// benchmarks and tests time and check.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    /// The true vehicle model.
    pub model: VehicleModel,
    /// Saturation limits and the scheduled fault.
    pub actuators: Actuators,
    /// Extra external force d(t), body frame; `None` is d = 0 without evaluating it.
    pub external: Option<ExternalForce>,
}

impl Plant {
    /// A plant without fault or external force, with the paper's saturation limits.
    pub fn new(model: VehicleModel) -> Self {
        Plant {
            model,
            actuators: Actuators::default(),
            external: None,
        }
    }

    /// The extra external force `d(t)` at time `t`, s, body frame.
    #[inline]
    pub fn external_force(&self, t: f64) -> Vector6 {
        self.external
            .as_ref()
            .map_or_else(Vector6::zeros, |e| e.at(t))
    }

    /// The applied actuator output `τ_act(t)` for the held `tau_sat` (paper eq. 3-4).
    #[inline]
    pub fn actuator_output(&self, tau_sat: &Vector6, t: f64) -> Vector6 {
        self.actuators.output(tau_sat, t)
    }

    /// `[η̇; v̇]` at time `t`, s, with `τ_act(t)` and `d(t)` evaluated at `t` and the held
    /// `tau_sat` and `vc_ned` (m/s, NED); `Err(Singular)` at |cos θ| < 1e-9.
    #[inline]
    pub fn derivative(
        &self,
        t: f64,
        x: &PlantState,
        tau_sat: &Vector6,
        vc_ned: &Vector3,
    ) -> Result<PlantState, SimError> {
        Ok(self.derivative_at(t, &Pose::new(&x.eta)?, x, tau_sat, vc_ned))
    }

    /// [`Self::derivative`] at a pose already computed from `x.eta` (the engine shares one per
    /// RK4 stage between plant and observer).
    #[inline(always)]
    pub fn derivative_at(
        &self,
        t: f64,
        pose: &Pose,
        x: &PlantState,
        tau_sat: &Vector6,
        vc_ned: &Vector3,
    ) -> PlantState {
        let tau_act = self.actuators.output(tau_sat, t);
        let d = self.external_force(t);
        self.model
            .state_derivative_at(pose, x, &tau_act, vc_ned, &d)
    }

    /// One RK4 step of length `h`, s, from time `t = k·h` with zero-order-hold `tau_sat` and
    /// `vc_ned` (MODEL §7); on error `x` is left unchanged.
    #[inline]
    pub fn step(
        &self,
        t: f64,
        h: f64,
        x: &mut PlantState,
        tau_sat: &Vector6,
        vc_ned: &Vector3,
    ) -> Result<(), SimError> {
        rk4_step(|ts, y| self.derivative(ts, y, tau_sat, vc_ned), t, h, x)
    }
}

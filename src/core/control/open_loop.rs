//! A constant body-frame command (for plant checks and open-loop runs).
//!
//! The command is "sent" once: the first sample reports every channel as
//! triggered, later samples none (the command never changes).

use super::{ControlDiagnostics, ControlOutput, Controller, FollowerSignals};
use crate::core::error::SimError;
use crate::core::math::Vector6;

/// Returns a fixed `tau`, N and N·m, body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenLoop {
    tau: Vector6,
    started: bool,
}

impl OpenLoop {
    /// A controller that always returns `tau`.
    pub fn new(tau: Vector6) -> Self {
        Self {
            tau,
            started: false,
        }
    }
}

impl Controller for OpenLoop {
    fn compute(&mut self, _s: &FollowerSignals, _ts: f64) -> Result<ControlOutput, SimError> {
        let first = !self.started;
        self.started = true;
        Ok(ControlOutput {
            tau_cmd: self.tau,
            u: self.tau,
            triggered: [first; 6],
            diag: ControlDiagnostics::zeros(),
        })
    }

    fn restart(&mut self, _t: f64, _z1: &Vector6) {}

    fn name(&self) -> &'static str {
        "open_loop"
    }
}

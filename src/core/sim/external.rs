//! Followers under an external controller (`docs/api/controller.md`): what they are shown at a
//! control instant, the commands they are given, and the record of those commands that lets a
//! run repeat bit for bit without the client.
//!
//! The order within a sample is fixed: events due at the sample, then its commands, then
//! control in tree order. A live client and a replay of its commands therefore run the same
//! sample the same way.

use serde::{Deserialize, Serialize};

use super::{Failure, Simulation, arr6};
use crate::core::control::{ExternalParams, TimeoutPolicy};
use crate::core::error::SimError;
use crate::core::formation::formation_error;
use crate::core::math::Vector6;
use crate::core::scenario::check_finite;

/// A command given to an external follower, as recorded for a replay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalCommand {
    /// The sample it applies at.
    pub step: u64,
    /// Follower id.
    pub vehicle: u32,
    /// The body-frame command, N and N·m; absent when the command was missed under
    /// `on_timeout: "fail"`, which ends the run at that sample.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau: Option<[f64; 6]>,
}

/// An external follower as its controller sees it at a control instant (earth frame unless said).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observation {
    /// Follower id.
    pub id: u32,
    /// Pose η: x, y, z (m), φ, θ, ψ (rad).
    pub eta: [f64; 6],
    /// Body-frame velocity ν.
    pub nu: [f64; 6],
    /// Where its slot wants it: pose, rate and acceleration.
    pub reference: Reference,
    /// Its parent in the tree (0 = the virtual leader).
    pub parent: ParentState,
    /// Formation error z₁ (eq. 15).
    pub z1: [f64; 6],
    /// Velocity error z₂ = x̂₂ − x₂ of the parent (eq. 16).
    pub z2: [f64; 6],
    /// The prescribed-performance bound ρ the next check uses, and the bounds on z₁ (eq. 23).
    pub rho: [f64; 6],
    /// Lower bound −c_l ρ.
    pub lower: [f64; 6],
    /// Upper bound c_u ρ.
    pub upper: [f64; 6],
    /// The observer's estimates.
    pub estimate: Estimate,
    /// The actuator fault last applied to it (health 1 and bias 0 when healthy).
    pub faults: Faults,
    /// Saturation limits, body frame.
    pub tau_max: [f64; 6],
    /// The command now held, body frame.
    pub tau_held: [f64; 6],
}

/// The slot's desired pose η_d + offset, its rate and acceleration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reference {
    /// Desired pose.
    pub eta: [f64; 6],
    /// Desired rate (the parent's estimated rate).
    pub eta_dot: [f64; 6],
    /// Desired acceleration (the parent's estimate as of its last command; exact for the leader).
    pub eta_ddot: [f64; 6],
}

/// The parent's state as the follower's formation error uses it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParentState {
    /// Parent id, 0 = the virtual leader.
    pub id: u32,
    /// Its pose.
    pub eta: [f64; 6],
    /// Its earth-frame rate (the observer's estimate for a follower).
    pub eta_dot: [f64; 6],
    /// Over the acoustic channel, the age of the message these come from, s (absent on the
    /// ideal channel, where they are the parent's own).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message_age_s: Option<f64>,
}

/// Observer estimates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Earth-frame rate x̂₂.
    pub x2_hat: [f64; 6],
    /// Lumped disturbance D̂_l.
    pub dl_hat: [f64; 6],
}

/// Actuator health and bias.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Faults {
    /// Health e_k in (0, 1].
    pub health: [f64; 6],
    /// Bias τ̄_k, N or N·m.
    pub bias: [f64; 6],
}

impl Simulation {
    /// Ids and parameters of the followers under an external controller, in scenario order.
    pub fn external_followers(&self) -> Vec<(u32, ExternalParams, [f64; 6])> {
        self.followers
            .iter()
            .filter_map(|f| {
                f.controller
                    .external()
                    .map(|e| (f.id, e.params().clone(), arr6(&f.plant.actuators.tau_max)))
            })
            .collect()
    }

    /// True when some follower is under an external controller.
    pub fn has_external(&self) -> bool {
        self.followers
            .iter()
            .any(|f| f.controller.external().is_some())
    }

    /// Applies the events due at the current sample now (what [`Simulation::step`] does first),
    /// so that what a controller is shown includes them. A failure ends the run.
    pub fn apply_due(&mut self) {
        if self.is_done() || self.step >= self.total_steps {
            return;
        }
        let (k, t) = (self.step, self.time());
        // The channel's deliveries and link checks too, so the observation sees the tree
        // the sample controls under; `step` finds nothing left to do at this sample.
        let due = self
            .apply_due_events(k, t)
            .and_then(|()| self.receive_and_check_links(t, k));
        if let Err(e) = due {
            self.status = super::SimStatus::Failed {
                reason: format!("t = {t:.3} s: {e}"),
            };
        }
    }

    /// Fills `due` with the external followers in formation whose control instant is the
    /// current sample, as (id, `timeout_ms`, `on_timeout`) in scenario order; empty once the
    /// run has ended. The caller keeps the buffer, so that asking every sample allocates not.
    pub fn external_due(&self, due: &mut Vec<(u32, u32, TimeoutPolicy)>) {
        due.clear();
        if self.is_done() || self.step >= self.total_steps {
            return;
        }
        let k = self.step;
        due.extend(
            self.followers
                .iter()
                .filter(|f| f.active())
                .filter_map(|f| {
                    let p = f.controller.external()?.params();
                    p.due(k).then_some((f.id, p.timeout_ms, p.on_timeout))
                }),
        );
    }

    /// What the external followers `ids` see at the current sample.
    pub fn observe(&self, ids: &[u32]) -> Result<Vec<Observation>, SimError> {
        let t = self.time();
        let leader = self.leader.evaluate(t);
        ids.iter()
            .map(|id| {
                let i = *self
                    .index_of
                    .get(id)
                    .ok_or_else(|| SimError::invalid("vehicle", format!("no follower {id}")))?;
                let f = &self.followers[i];
                let ext = f.controller.external().ok_or_else(|| {
                    SimError::invalid(
                        "vehicle",
                        format!("follower {id} is not under an external controller"),
                    )
                })?;
                let r = self.parent_reference(i, t, &leader);
                let (parent, x1_p, x2_p, acc_p, off_p, message_age_s) =
                    (r.parent, r.eta, r.rate, r.accel, r.slot, r.age);
                let slot = f.slot.unwrap_or([0.0; 3]);
                let z1 = formation_error(&f.state.eta, &slot, &x1_p, &off_p);
                let (rho, lower, upper) = ext.bound_at(t);
                let (health, bias) = match &f.plant.actuators.fault {
                    Some(fault) if fault.onset_s <= t => (fault.health, fault.bias),
                    _ => ([1.0; 6], [0.0; 6]),
                };
                Ok(Observation {
                    id: f.id,
                    eta: arr6(&f.state.eta),
                    nu: arr6(&f.state.v),
                    reference: Reference {
                        eta: arr6(&(f.state.eta - z1)),
                        eta_dot: arr6(&x2_p),
                        eta_ddot: arr6(&acc_p),
                    },
                    parent: ParentState {
                        id: parent,
                        eta: arr6(&x1_p),
                        eta_dot: arr6(&x2_p),
                        message_age_s,
                    },
                    z1: arr6(&z1),
                    z2: arr6(&(f.eso.x2_hat - x2_p)),
                    rho: arr6(&rho),
                    lower: arr6(&lower),
                    upper: arr6(&upper),
                    estimate: Estimate {
                        x2_hat: arr6(&f.eso.x2_hat),
                        dl_hat: arr6(&f.eso.dl_hat),
                    },
                    faults: Faults { health, bias },
                    tau_max: arr6(&f.plant.actuators.tau_max),
                    tau_held: arr6(&ext.command()),
                })
            })
            .collect()
    }

    /// Checks a command for follower `vehicle` without applying it; `field` names it in errors
    /// (e.g. `tau.2`).
    pub fn check_command(&self, field: &str, vehicle: u32, tau: &[f64]) -> Result<(), SimError> {
        let i = self
            .index_of
            .get(&vehicle)
            .ok_or_else(|| SimError::invalid(field, format!("there is no follower {vehicle}")))?;
        if self.followers[*i].controller.external().is_none() {
            return Err(SimError::invalid(
                field,
                format!("follower {vehicle} is not under an external controller"),
            ));
        }
        if tau.len() != 6 {
            return Err(SimError::invalid(
                field,
                format!(
                    "must be 6 numbers (surge, sway, heave forces in N; roll, pitch, yaw moments in N·m), got {}",
                    tau.len()
                ),
            ));
        }
        for (k, v) in tau.iter().enumerate() {
            check_finite(&format!("{field}[{k}]"), *v)?;
        }
        Ok(())
    }

    /// Gives follower `vehicle` the command `tau` from the current sample on, and records it.
    pub fn command(&mut self, vehicle: u32, tau: [f64; 6]) -> Result<(), SimError> {
        self.check_command("tau", vehicle, &tau)?;
        if self.is_done() || self.step >= self.total_steps {
            return Err(SimError::invalid("tau", "the run has ended"));
        }
        self.set_external(vehicle, &tau);
        self.commands.push(ExternalCommand {
            step: self.step,
            vehicle,
            tau: Some(tau),
        });
        Ok(())
    }

    /// Follower `vehicle` missed its command at the current sample under `on_timeout: "fail"`:
    /// the run ends `failed` here, and the miss is recorded.
    pub fn miss_command(&mut self, vehicle: u32) {
        if self.is_done() {
            return;
        }
        self.commands.push(ExternalCommand {
            step: self.step,
            vehicle,
            tau: None,
        });
        self.fail_missed(vehicle);
    }

    /// The commands given so far, in the order they applied.
    pub fn commands(&self) -> &[ExternalCommand] {
        &self.commands
    }

    /// Every command of the run as far as it is known: those given so far, then the recorded
    /// ones still to apply (a replay's), for an export that replays the whole run.
    pub fn recorded_commands(&self) -> Vec<ExternalCommand> {
        self.commands
            .iter()
            .chain(&self.scheduled_commands)
            .cloned()
            .collect()
    }

    /// Queues recorded commands (a replay's), each applied at its sample as it was given.
    /// Checks each; `field` names the list (e.g. `replay.commands`).
    pub fn schedule_commands(
        &mut self,
        field: &str,
        commands: &[ExternalCommand],
    ) -> Result<(), SimError> {
        let mut last = self.step;
        for (n, c) in commands.iter().enumerate() {
            let at = format!("{field}[{n}]");
            if c.step < last {
                return Err(SimError::invalid(
                    format!("{at}.step"),
                    format!(
                        "must not be before the previous command's sample or the current one ({last}), got {}",
                        c.step
                    ),
                ));
            }
            if c.step >= self.total_steps {
                return Err(SimError::invalid(
                    format!("{at}.step"),
                    format!(
                        "must be below the run's {} samples, got {}",
                        self.total_steps, c.step
                    ),
                ));
            }
            match &c.tau {
                Some(tau) => self.check_command(&format!("{at}.tau"), c.vehicle, tau)?,
                None => self.check_command(&format!("{at}.vehicle"), c.vehicle, &[0.0; 6])?,
            }
            last = c.step;
        }
        self.scheduled_commands.extend(commands.iter().cloned());
        Ok(())
    }

    /// True while recorded commands wait to apply (a replay, which needs no client).
    pub fn replays_commands(&self) -> bool {
        self.replaying
    }

    /// Marks this run as a replay of recorded commands: no client is waited for.
    pub fn set_replaying(&mut self) {
        self.replaying = true;
    }

    /// Applies the recorded commands due at sample `k` (after its events, before control).
    pub(super) fn apply_scheduled_commands(&mut self, k: u64) -> Result<(), Failure> {
        while self.scheduled_commands.front().is_some_and(|c| c.step <= k) {
            let c = self
                .scheduled_commands
                .pop_front()
                .expect("a front command");
            match c.tau {
                Some(tau) => self.set_external(c.vehicle, &tau),
                None => {
                    self.commands.push(c.clone());
                    return Err(self.missed_failure(c.vehicle));
                }
            }
            self.commands.push(c);
        }
        Ok(())
    }

    fn set_external(&mut self, vehicle: u32, tau: &[f64; 6]) {
        let i = self.index_of[&vehicle];
        if let Some(e) = self.followers[i].controller.as_external() {
            e.set_command(&Vector6::from(*tau));
        }
    }

    fn missed_failure(&self, vehicle: u32) -> Failure {
        Failure {
            follower: Some(vehicle),
            error: SimError::Infeasible(format!(
                "follower {vehicle}: its external controller gave no command in time (on_timeout: fail)"
            )),
        }
    }

    fn fail_missed(&mut self, vehicle: u32) {
        let t = self.time();
        let e = self.missed_failure(vehicle);
        self.status = super::SimStatus::Failed {
            reason: format!("t = {t:.3} s: {}", e.error),
        };
        self.failed_follower = e.follower;
    }
}

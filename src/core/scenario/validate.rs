//! Scenario validation: every field checked with an error naming it, warnings for legal
//! but doubtful settings, and the initial formation validation builds anyway.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use crate::core::control::ControllerConfig;
use crate::core::error::SimError;
use crate::core::formation::{self, InitialFormation, InitialMember};
use crate::core::math::Vector6;

use super::events::{check_slot_place, event_sample};
use super::{
    Event, FollowerSpec, IntegrationParams, IntegrationScheme, MAX_ACOUSTIC_FOLLOWERS,
    MAX_FOLLOWERS, MAX_SAMPLES, Scenario, TreeSpec, default_ts,
};

/// Errors unless `x` is finite.
pub fn check_finite(field: &str, x: f64) -> Result<(), SimError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(SimError::invalid(field, format!("must be finite, got {x}")))
    }
}

fn check_positive(field: &str, x: f64) -> Result<(), SimError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(
            field,
            format!("must be positive, got {x}"),
        ))
    }
}

/// A non-fatal remark from validation (for example a likely-infeasible ρ0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    /// Where.
    pub field: String,
    /// What.
    pub message: String,
}

impl IntegrationParams {
    /// `plant_steps` in 1..=n_sub and dividing it, so that observer steps nest in plant steps.
    fn validate(&self, n_sub: u32) -> Result<(), SimError> {
        if self.scheme == IntegrationScheme::Coupled {
            return Ok(());
        }
        let p = self.plant_steps;
        if p == 0 || p > n_sub || !n_sub.is_multiple_of(p) {
            return Err(SimError::invalid(
                "integration.plant_steps",
                format!(
                    "must divide n_sub = {n_sub} (observer steps nest in plant steps), got {p}"
                ),
            ));
        }
        Ok(())
    }
}

impl Scenario {
    /// Checks an event against this scenario (its followers); `field` names it in errors.
    /// Scheduled and injected events alike go through here.
    pub fn validate_event(&self, field: &str, event: &Event) -> Result<(), SimError> {
        let ids: BTreeSet<u32> = self.followers.iter().map(|f| f.id).collect();
        event.validate(field, &ids)?;
        event.validate_sample_time(field, self.ts_s)
    }

    /// Validates every field; returns warnings for legal but doubtful settings.
    pub fn validate(&self) -> Result<Vec<Warning>, SimError> {
        self.check().map(|c| c.warnings)
    }

    /// Validates every field and builds the initial formation once, for the engine to start
    /// from (so Prim over the initial geometry runs once per run).
    pub fn check(&self) -> Result<Checked, SimError> {
        self.check_fields()?;
        let formation = self.initial_formation()?;
        let mut warnings = Vec::new();
        // MODEL §4 feasibility rule: the funnel must start comfortably wider than the error.
        for (i, (f, z)) in self.followers.iter().zip(&formation.errors).enumerate() {
            let max_err = z.amax();
            if f.rho0 < 1.4 * max_err {
                warnings.push(Warning {
                    field: format!("followers[{i}].rho0"),
                    message: format!(
                        "rho0 = {} is below 1.4 × max|z1(0)| = {:.2}: the bound may close faster than the vehicle can follow",
                        f.rho0,
                        1.4 * max_err
                    ),
                });
            }
        }
        if let Some(w) = self.comms_warning() {
            warnings.push(w);
        }
        Ok(Checked {
            warnings,
            formation,
        })
    }

    /// TDMA slots too short for one packet: the broadcasts overlap, and half duplex and
    /// collisions lose most of them (legal, to study it, but rarely meant).
    fn comms_warning(&self) -> Option<Warning> {
        let crate::core::comms::CommsParams::Acoustic(a) = &self.comms else {
            return None;
        };
        let resolved = a.resolve("comms").ok()?;
        let packet_s =
            crate::core::comms::physics::transmit_s(resolved.packet_bytes, resolved.bit_rate_bps);
        let nodes = self.followers.len() + 1;
        let frame = a.messages.tdma_frame_s()?;
        let slot = frame / nodes as f64;
        (slot < packet_s).then(|| Warning {
            field: "comms.messages".into(),
            message: format!(
                "a TDMA slot is {slot:.3} s ({frame} s over {nodes} nodes), shorter than one packet ({packet_s:.3} s): broadcasts overlap and most are lost; a frame of at least {:.2} s gives every node room",
                packet_s * nodes as f64
            ),
        })
    }

    /// The initial tree and the initial errors z₁(0) under it.
    pub fn initial_formation(&self) -> Result<InitialFormation, SimError> {
        let (eta_d, _, _) = self.leader.evaluate(0.0);
        let members: Vec<InitialMember> = self
            .followers
            .iter()
            .map(|f| InitialMember {
                id: f.id,
                eta: Vector6::from(f.initial.eta),
                slot: f.slot,
            })
            .collect();
        let explicit = match &self.tree {
            TreeSpec::Prim => None,
            TreeSpec::Explicit { parents } => Some(parents),
        };
        formation::initial_formation(self.reconfiguration.metric, &eta_d, &members, explicit)
    }

    fn check_fields(&self) -> Result<(), SimError> {
        check_positive("duration_s", self.duration_s)?;
        check_positive("ts_s", self.ts_s)?;
        if self.n_sub == 0 || self.n_sub > 1000 {
            return Err(SimError::invalid("n_sub", "must be between 1 and 1000"));
        }
        self.integration.validate(self.n_sub)?;
        let samples = self.duration_s / self.ts_s;
        if samples > MAX_SAMPLES as f64 {
            // The field at fault: a sample time below the default is the one to raise if
            // the duration fits at the default sample time.
            let field = if self.ts_s < default_ts()
                && self.duration_s / default_ts() <= MAX_SAMPLES as f64
            {
                "ts_s"
            } else {
                "duration_s"
            };
            return Err(SimError::invalid(
                field,
                format!(
                    "duration_s / ts_s = {} s / {} s = {samples:.0} samples; a run has at most {MAX_SAMPLES}",
                    self.duration_s, self.ts_s
                ),
            ));
        }
        if samples < 1.0 {
            return Err(SimError::invalid("duration_s", "shorter than one sample"));
        }
        if !(self.nominal_scale.is_finite()
            && self.nominal_scale > 0.0
            && self.nominal_scale <= 10.0)
        {
            return Err(SimError::invalid("nominal_scale", "must be in (0, 10]"));
        }
        self.vehicle.validate("vehicle")?;
        for (k, t) in self.tau_max.iter().enumerate() {
            check_positive(&format!("tau_max[{k}]"), *t)?;
        }
        self.current.validate("current")?;
        if self.current.enabled {
            self.current.validate_sample_time("current.mu", self.ts_s)?;
        }
        if let Some(ext) = &self.external_force {
            ext.validate("external_force")?;
        }
        for (name, arr) in [
            ("offset", &self.leader.offset),
            ("rate", &self.leader.rate),
            ("amplitude", &self.leader.amplitude),
            ("omega", &self.leader.omega),
            ("phase", &self.leader.phase),
        ] {
            for (k, x) in arr.iter().enumerate() {
                check_finite(&format!("leader.{name}[{k}]"), *x)?;
            }
        }
        if self.followers.is_empty() {
            return Err(SimError::invalid(
                "followers",
                "at least one follower is needed",
            ));
        }
        if self.followers.len() > MAX_FOLLOWERS {
            return Err(SimError::invalid(
                "followers",
                format!(
                    "{} followers exceed the limit of {MAX_FOLLOWERS}",
                    self.followers.len()
                ),
            ));
        }
        let mut ids = BTreeSet::new();
        for (i, f) in self.followers.iter().enumerate() {
            let field = format!("followers[{i}]");
            if f.id == 0 {
                return Err(SimError::invalid(
                    format!("{field}.id"),
                    "0 is the leader's id",
                ));
            }
            if !ids.insert(f.id) {
                return Err(SimError::invalid(
                    format!("{field}.id"),
                    format!("id {} is used twice", f.id),
                ));
            }
            for (c, x) in f.slot.iter().enumerate() {
                check_finite(&format!("{field}.slot[{c}]"), *x)?;
            }
            // An open-loop follower holds no slot (its command ignores the formation).
            let holds_slot = |g: &FollowerSpec| {
                !matches!(
                    g.controller.as_ref().unwrap_or(&self.controller),
                    ControllerConfig::OpenLoop { .. }
                )
            };
            if holds_slot(f) {
                check_slot_place(
                    &format!("{field}.slot"),
                    &f.slot,
                    self.followers[..i]
                        .iter()
                        .enumerate()
                        .filter(|(_, g)| holds_slot(g))
                        .map(|(j, g)| (j, &g.slot)),
                    "followers",
                )?;
            }
            for k in 0..6 {
                check_finite(&format!("{field}.initial.eta[{k}]"), f.initial.eta[k])?;
                check_finite(&format!("{field}.initial.v[{k}]"), f.initial.v[k])?;
            }
            if f.initial.eta[4].cos().abs() < 1e-3 {
                return Err(SimError::invalid(
                    format!("{field}.initial.eta[4]"),
                    "pitch too close to ±90°: the Euler-angle kinematics are singular",
                ));
            }
            check_positive(&format!("{field}.rho0"), f.rho0)?;
            check_positive(&format!("{field}.tp_s"), f.tp_s)?;
            if let Some(fault) = &f.fault {
                fault.validate(&format!("{field}.fault"))?;
            }
            if let Some(v) = &f.vehicle {
                v.validate(&format!("{field}.vehicle"))?;
            }
            if let Some(c) = &f.controller {
                c.validate(&format!("{field}.controller"))?;
            }
        }
        self.controller.validate("controller")?;
        for (i, f) in self.followers.iter().enumerate() {
            let controller = f.controller.as_ref().unwrap_or(&self.controller);
            controller.validate_instance(f.rho0, f.tp_s, &format!("followers[{i}]"))?;
        }
        if let TreeSpec::Explicit { parents } = &self.tree {
            validate_explicit_tree(parents, &ids)?;
        }
        if self.telemetry.every == 0 {
            return Err(SimError::invalid("telemetry.every", "must be at least 1"));
        }
        check_finite(
            "telemetry.observer_settle_s",
            self.telemetry.observer_settle_s,
        )?;
        check_finite("telemetry.final_window_s", self.telemetry.final_window_s)?;
        self.observer.validate("observer")?;
        self.comms.validate("comms", self.ts_s)?;
        if !self.comms.is_ideal() && self.followers.len() > MAX_ACOUSTIC_FOLLOWERS {
            return Err(SimError::invalid(
                "comms",
                format!(
                    "the acoustic channel takes at most {MAX_ACOUSTIC_FOLLOWERS} followers (every node broadcasts to every other), got {}; use {{\"model\": \"ideal\"}} for larger swarms",
                    self.followers.len()
                ),
            ));
        }
        if !self.comms.is_ideal()
            && let Some(f) = self
                .followers
                .iter()
                .find(|f| f.id > crate::core::comms::MAX_NODE_ID)
        {
            return Err(SimError::invalid(
                "comms",
                format!(
                    "the acoustic channel takes follower ids up to {}, got {}",
                    crate::core::comms::MAX_NODE_ID,
                    f.id
                ),
            ));
        }
        for (i, e) in self.events.iter().enumerate() {
            let field = format!("events[{i}]");
            // Scheduled before the run: only the time rule, not the end (a shortened copy
            // of a scenario keeps its later events; they stay pending).
            event_sample(&format!("{field}.at"), e.at, self.ts_s, 0, u64::MAX)?;
            self.validate_event(&field, &e.event)?;
        }
        Ok(())
    }
}

/// A scenario that passed validation, with what validation had to compute anyway.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    /// Legal but doubtful settings.
    pub warnings: Vec<Warning>,
    /// The initial tree and errors.
    pub formation: InitialFormation,
}

fn validate_explicit_tree(
    parents: &BTreeMap<u32, u32>,
    ids: &BTreeSet<u32>,
) -> Result<(), SimError> {
    for (child, parent) in parents {
        if !ids.contains(child) {
            return Err(SimError::invalid(
                format!("tree.parents.{child}"),
                format!("no follower has id {child}"),
            ));
        }
        if *parent != 0 && !ids.contains(parent) {
            return Err(SimError::invalid(
                format!("tree.parents.{child}"),
                format!("parent {parent} is neither the leader (0) nor a follower"),
            ));
        }
        if parent == child {
            return Err(SimError::invalid(
                format!("tree.parents.{child}"),
                "a vehicle cannot be its own parent",
            ));
        }
    }
    for id in ids {
        if !parents.contains_key(id) {
            return Err(SimError::invalid(
                "tree.parents",
                format!("follower {id} has no parent"),
            ));
        }
        // Walk up: a tree reaches the leader in at most |ids| steps.
        let mut cur = *id;
        for _ in 0..=ids.len() {
            cur = parents[&cur];
            if cur == 0 {
                break;
            }
        }
        if cur != 0 {
            return Err(SimError::invalid(
                "tree.parents",
                format!("follower {id} does not reach the leader: the parents form a cycle"),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::scenario::{ScheduledEvent, paper, paper_literal};

    #[test]
    fn literal_preset_warns_about_rho0_of_auv4() {
        // MODEL §4: |z1(0)| = 11 for AUV-4 against rho0 = 12.
        let w = paper_literal().validate().unwrap();
        assert!(w.iter().any(|w| w.field == "followers[3].rho0"), "{w:?}");
        assert!(
            paper()
                .validate()
                .unwrap()
                .iter()
                .all(|w| w.field != "followers[3].rho0")
        );
    }

    #[test]
    fn validation_names_the_field() {
        let mut s = paper();
        s.followers[2].slot[1] = f64::INFINITY;
        let err = s.validate().unwrap_err().to_string();
        assert!(err.starts_with("followers[2].slot[1]"), "{err}");

        let mut s = paper();
        s.events.push(ScheduledEvent {
            at: 3.0,
            event: Event::CommLoss { vehicle: 9 },
        });
        let err = s.validate().unwrap_err().to_string();
        assert!(err.starts_with("events[2].vehicle"), "{err}");

        let mut s = paper();
        if let TreeSpec::Explicit { parents } = &mut s.tree {
            parents.insert(1, 5);
        }
        let err = s.validate().unwrap_err().to_string();
        assert!(err.contains("cycle"), "{err}");
    }
}

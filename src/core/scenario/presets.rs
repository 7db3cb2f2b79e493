//! The built-in presets (`paper`, `paper-literal`; MODEL §6, §9; the generated `swarm`),
//! the parameters each takes and the one place that builds a preset from them.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::core::comms::CommsParams;
use crate::core::control::ControllerConfig;
use crate::core::error::SimError;
use crate::core::observer::EsoParams;
use crate::core::vehicle::actuator::ActuatorFault;
use crate::core::vehicle::current::{CurrentDiscretisation, CurrentParams};
use crate::core::vehicle::params::VehicleParams;

use super::swarm::{SwarmLayout, SwarmParams, check_followers, swarm};
use super::{
    Event, FollowerSpec, InitialState, IntegrationParams, LeaderReference, ReconfigurationParams,
    Scenario, ScheduledEvent, TelemetryParams, TreeSpec,
};

/// Names of the built-in presets, in the order `auvswarm scenario` lists them.
pub const PRESETS: &[&str] = &["paper", "paper-literal", "swarm"];

/// One line per preset, for `auvswarm scenario` and `GET /v1/presets`.
pub fn preset_description(name: &str) -> Option<&'static str> {
    match name {
        "paper" => Some(
            "The paper's five AUVs (sec. 4.1): actuator faults from 10 s and 50 s, AUV-1 loses communication at 20 s, a new four-slot formation at 70 s; 100 s.",
        ),
        "paper-literal" => Some(
            "The paper scenario with the printed gains, rho0 and trigger; expected to break its bounds.",
        ),
        "swarm" => Some(
            "A generated swarm with the paper's vehicle, controller and observer, no events and a Prim tree, each follower starting off its slot; 100 s. Parameters: followers (1 to 1000, default 10), layout (grid, line, wedge or ring; default grid), spacing (m between neighbouring slots, 0.01 to 10000, default 4), seed (default 1).",
        ),
        _ => None,
    }
}

/// Every preset parameter a surface may give, in [`PresetParams`]' order.
pub const PRESET_PARAMETERS: [&str; 4] = ["followers", "layout", "spacing", "seed"];

/// The parameters `name` takes (every preset takes `seed`, the scenario's seed).
pub fn preset_parameters(name: &str) -> &'static [&'static str] {
    match name {
        "swarm" => &PRESET_PARAMETERS,
        _ => &["seed"],
    }
}

/// Looks a preset up by name, with its parameters at their defaults.
pub fn preset(name: &str) -> Option<Scenario> {
    match name {
        "paper" => Some(paper()),
        "paper-literal" => Some(paper_literal()),
        "swarm" => Some(swarm(SwarmParams::default().followers)),
        _ => None,
    }
}

/// A preset's parameters as a surface gives them (CLI flags, a query string, beside
/// `preset` in a request body); each left out is the preset's default.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetParams {
    /// Number of followers (`swarm`).
    #[serde(default)]
    pub followers: Option<u64>,
    /// Layout name: grid, line, wedge or ring (`swarm`).
    #[serde(default)]
    pub layout: Option<String>,
    /// Distance between neighbouring slots, m (`swarm`).
    #[serde(default)]
    pub spacing: Option<f64>,
    /// The scenario's seed (every preset).
    #[serde(default)]
    pub seed: Option<u64>,
}

impl PresetParams {
    /// The names of the parameters given, in the order the struct declares them.
    pub fn given(&self) -> Vec<&'static str> {
        let given = [
            self.followers.is_some(),
            self.layout.is_some(),
            self.spacing.is_some(),
            self.seed.is_some(),
        ];
        PRESET_PARAMETERS
            .into_iter()
            .zip(given)
            .filter_map(|(name, given)| given.then_some(name))
            .collect()
    }
}

/// Builds preset `name` with `params`: the one place that says which preset takes which
/// parameter and checks their values. Errors name the parameter (`followers`, `layout`,
/// `spacing`) or, for an unknown name, `preset`.
pub fn build_preset(name: &str, params: &PresetParams) -> Result<Scenario, SimError> {
    let unknown = || {
        let shown: String = name.chars().take(64).collect();
        SimError::invalid(
            "preset",
            format!("unknown preset {shown:?} (known: {})", PRESETS.join(", ")),
        )
    };
    if !PRESETS.contains(&name) {
        return Err(unknown());
    }
    let takes = preset_parameters(name);
    if let Some(p) = params.given().into_iter().find(|p| !takes.contains(p)) {
        let owners: Vec<&str> = PRESETS
            .iter()
            .copied()
            .filter(|other| preset_parameters(other).contains(&p))
            .collect();
        return Err(SimError::invalid(
            p,
            format!(
                "the {name} preset does not take {p} (it takes {}; {p} is a parameter of {})",
                takes.join(", "),
                owners.join(", ")
            ),
        ));
    }
    if name == "swarm" {
        let defaults = SwarmParams::default();
        let followers = match params.followers {
            Some(n) => {
                check_followers(n)?;
                n as usize
            }
            None => defaults.followers,
        };
        let layout = match &params.layout {
            Some(text) => SwarmLayout::parse(text)?,
            None => defaults.layout,
        };
        return SwarmParams {
            followers,
            layout,
            spacing_m: params.spacing.unwrap_or(defaults.spacing_m),
            seed: params.seed.unwrap_or(defaults.seed),
        }
        .scenario();
    }
    let mut scenario = preset(name).ok_or_else(unknown)?;
    if let Some(seed) = params.seed {
        scenario.seed = seed;
    }
    Ok(scenario)
}

/// The paper's scenario (sec. 4.1, MODEL §6) with every [choice] and [deviation] of MODEL.md.
pub fn paper() -> Scenario {
    let xs = [10.0, 1.0, 0.0, 1.0, 6.0];
    let ys = [8.0, 5.0, 2.0, 1.0, 2.0];
    let zs = [7.0, 5.0, 2.0, 5.0, 5.0];
    let angles = [0.1, 0.0, 0.005, 0.01, 0.005];
    let us = [0.1, 0.2, 0.1, 0.2, 0.2];
    let vs = [0.1, 0.3, 0.3, 0.1, 0.1];
    let ws = [0.1, 0.0, 0.2, 0.2, 0.2];
    let pqr = [0.1, 0.1, 0.0, 0.1, 0.1];
    let slots = [
        [3.0, 4.0, 0.0],
        [-3.0, 4.0, 0.0],
        [-3.0, 8.0, 0.0],
        [3.0, 8.0, 0.0],
        [0.0, 12.0, 0.0],
    ];
    // rho0_4 = 16 instead of 12 (MODEL §4 deviation: 12 is violated at 0.44 s).
    let rho0 = [10.0, 10.0, 14.0, 16.0, 14.0];
    let tp = [8.0, 8.0, 10.0, 10.0, 11.0];
    let faults = [
        Some(ActuatorFault {
            onset_s: 10.0,
            severity: [1.0; 6],
            health: [0.5, 0.5, 0.5, 0.7, 0.7, 0.7],
            bias: [4.0; 6],
        }),
        Some(ActuatorFault {
            onset_s: 10.0,
            severity: [1.0; 6],
            health: [0.9; 6],
            bias: [10.0, 10.0, 10.0, 4.0, 4.0, 4.0],
        }),
        None,
        Some(ActuatorFault {
            onset_s: 50.0,
            severity: [1.0; 6],
            health: [0.7; 6],
            bias: [4.0; 6],
        }),
        None,
    ];
    let followers = (0..5)
        .map(|i| FollowerSpec {
            id: i as u32 + 1,
            slot: slots[i],
            initial: InitialState {
                eta: [xs[i], ys[i], zs[i], angles[i], angles[i], angles[i]],
                v: [us[i], vs[i], ws[i], pqr[i], pqr[i], pqr[i]],
            },
            rho0: rho0[i],
            tp_s: tp[i],
            fault: faults[i].clone(),
            vehicle: None,
            controller: None,
        })
        .collect();
    let parents = BTreeMap::from([(1, 0), (2, 1), (3, 2), (5, 3), (4, 1)]);
    Scenario {
        name: "paper".into(),
        duration_s: 100.0,
        ts_s: 0.01,
        n_sub: 10,
        integration: IntegrationParams::default(),
        seed: 1,
        vehicle: VehicleParams::default(),
        nominal_scale: 0.7,
        tau_max: [300.0; 6],
        // The white-noise reading of sec. 4.1 (docs/table5.md): only it reaches Table 5's counts.
        current: CurrentParams {
            discretisation: CurrentDiscretisation::Continuous,
            ..CurrentParams::default()
        },
        external_force: None,
        leader: LeaderReference::default(),
        followers,
        tree: TreeSpec::Explicit { parents },
        reconfiguration: ReconfigurationParams::default(),
        controller: ControllerConfig::default(),
        observer: EsoParams::default(),
        events: vec![
            ScheduledEvent {
                at: 20.0,
                event: Event::CommLoss { vehicle: 1 },
            },
            ScheduledEvent {
                at: 70.0,
                event: Event::FormationChange {
                    slots: vec![
                        [-3.0, 4.0, 0.0],
                        [0.0, 4.0, 0.0],
                        [3.0, 4.0, 0.0],
                        [0.0, 8.0, 0.0],
                    ],
                },
            },
        ],
        telemetry: TelemetryParams::default(),
        comms: CommsParams::default(),
    }
}

/// The paper's scenario with the printed gains, ρ0 and trigger (expected to break its bounds; MODEL §9).
pub fn paper_literal() -> Scenario {
    let mut s = paper();
    s.name = "paper-literal".into();
    s.followers[3].rho0 = 12.0;
    s.controller = ControllerConfig::paper_literal();
    s.observer = EsoParams::paper_literal();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_round_trip() {
        for name in PRESETS {
            assert!(
                preset_description(name).is_some(),
                "{name} has no description"
            );
            let s = preset(name).unwrap();
            s.validate().unwrap();
            let text = serde_json::to_string(&s).unwrap();
            let back: Scenario = serde_json::from_str(&text).unwrap();
            assert_eq!(back, s, "{name} round-trips through JSON");
        }
    }

    #[test]
    fn generated_swarm_is_valid() {
        let s = swarm(10);
        assert_eq!(s.followers.len(), 10);
        assert!(s.validate().unwrap().is_empty());
    }
}

//! Setting a run up: the scenario validated once (the initial tree and errors come with it),
//! every follower's plant, observer and controller, the event queue and the initial tree.

use std::collections::{BTreeMap, VecDeque};

use super::statistics::{Phase, Stats};
use super::{
    Follower, LogEntry, Reconfiguration, ReconfigurationCause, Sampled, SimStatus, Simulation,
    arr6, step_for_time,
};
use crate::core::control::ControllerConfig;
use crate::core::error::SimError;
use crate::core::formation::Tree;
use crate::core::math::{Matrix6, Vector6};
use crate::core::observer::EsoState;
use crate::core::rng;
use crate::core::scenario::{Scenario, Warning};
use crate::core::vehicle::actuator::Actuators;
use crate::core::vehicle::current::Current;
use crate::core::vehicle::kinematics::{Pose, jacobian};
use crate::core::vehicle::params::VehicleModel;
use crate::core::vehicle::{Plant, PlantState};

impl Simulation {
    /// Validates the scenario and sets the run up at t = 0 (the seed overrides the scenario's).
    pub fn new(mut scenario: Scenario, seed: Option<u64>) -> Result<Simulation, SimError> {
        if let Some(seed) = seed {
            scenario.seed = seed;
        }
        let checked = scenario.check()?;
        let ts = scenario.ts_s;
        let h = ts / scenario.n_sub as f64;
        let z1_0 = checked.formation.errors;
        let tree = checked.formation.tree;
        let tau_max = Vector6::from(scenario.tau_max);
        let mut followers = Vec::with_capacity(scenario.followers.len());
        for (i, spec) in scenario.followers.iter().enumerate() {
            let params = spec
                .vehicle
                .clone()
                .unwrap_or_else(|| scenario.vehicle.clone());
            let truth = VehicleModel::new(&params)?;
            let nominal = VehicleModel::new(&params.nominal(scenario.nominal_scale))?;
            let state = PlantState {
                eta: Vector6::from(spec.initial.eta),
                v: Vector6::from(spec.initial.v),
            };
            let x2 = jacobian(&state.eta)? * state.v;
            // MODEL §3 [choice]: the observer starts at the measured pose and true rate, Dl_hat = 0.
            let eso = EsoState {
                x1_hat: state.eta,
                x2_hat: x2,
                dl_hat: Vector6::zeros(),
            };
            let cfg = spec.controller.as_ref().unwrap_or(&scenario.controller);
            let controller = cfg.build(spec.rho0, spec.tp_s, 0.0, &z1_0[i], &tau_max);
            // Before the first sample the snapshot shows the initial state; the true
            // disturbance is first evaluated at that sample.
            let sampled = Sampled {
                eta: arr6(&state.eta),
                v: arr6(&state.v),
                x2_hat: arr6(&eso.x2_hat),
                dl_hat: arr6(&eso.dl_hat),
                dl_true: [0.0; 6],
                saturated: [false; 6],
            };
            followers.push(Follower {
                id: spec.id,
                plant: Plant {
                    model: truth,
                    actuators: Actuators {
                        tau_max,
                        fault: spec.fault.clone(),
                    },
                    external: scenario.external_force.clone(),
                },
                nominal,
                pose: Pose::new(&state.eta)?,
                pose_error: None,
                model_f: Vector6::zeros(),
                model_g: Matrix6::zeros(),
                state,
                eso,
                eso_t0: 0.0,
                controller,
                slot: Some(spec.slot),
                comm: true,
                linked: true,
                tau_cmd: Vector6::zeros(),
                tau_sat: Vector6::zeros(),
                tau_act: Vector6::zeros(),
                u: Vector6::zeros(),
                diag: None,
                message_age: None,
                z1: Some(z1_0[i]),
                accel_est: Vector6::zeros(),
                triggered: [false; 6],
                sampled,
                band: settle_band(cfg),
                stats: Stats {
                    phases: vec![Phase::new(0.0, &z1_0[i])],
                    ..Stats::default()
                },
            });
        }
        let index_of = followers
            .iter()
            .enumerate()
            .map(|(i, f)| (f.id, i))
            .collect();
        let mut pending = BTreeMap::new();
        let mut next_seq = 0;
        for e in &scenario.events {
            pending.insert(
                (step_for_time(e.at, ts), next_seq),
                (e.event.clone(), false),
            );
            next_seq += 1;
        }
        let mut sim = Simulation {
            ts,
            h,
            total_steps: scenario.samples(),
            step: 0,
            leader: scenario.leader.clone(),
            index_of,
            order: Vec::new(),
            parent_index: Vec::new(),
            levels: Vec::new(),
            current: Current::new(&scenario.current),
            current_rng: rng::stream(scenario.seed, rng::CURRENT_STREAM),
            eso_params: scenario.observer.clone(),
            eso_powers: scenario.observer.powers(),
            multirate: super::multirate::Multirate::of(&scenario),
            pending,
            next_seq,
            log: Vec::new(),
            reconfigurations: Vec::new(),
            telemetry: VecDeque::new(),
            telemetry_dropped: 0,
            evicted: None,
            fired: Vec::new(),
            sample_t: 0.0,
            sample_vc: [0.0; 3],
            warnings: checked.warnings,
            status: SimStatus::Running,
            failed_follower: None,
            commands: Vec::new(),
            scheduled_commands: std::collections::VecDeque::new(),
            replaying: false,
            comms: None,
            followers,
            tree: Tree::default(),
            scenario,
        };
        sim.set_tree(tree);
        sim.start_comms()?;
        let vc = sim.current.velocity_ned();
        sim.sample_vc = [vc[0], vc[1], vc[2]];
        let initial = Reconfiguration {
            t: 0.0,
            cause: ReconfigurationCause::Initial,
            vehicle: None,
            parent: sim.tree.parent.clone(),
            tree_cost: sim.tree.cost,
            assignment: None,
            assignment_cost: None,
            unassigned: Vec::new(),
            links: Vec::new(),
        };
        sim.reconfigurations.push(initial.clone());
        sim.log.push(LogEntry {
            t: 0.0,
            step: 0,
            event: None,
            reconfiguration: Some(initial),
            injected: false,
        });
        Ok(sim)
    }

    /// Legal but doubtful settings found while validating the scenario.
    pub fn warnings(&self) -> &[Warning] {
        &self.warnings
    }
}

/// The ρ∞ band that settling is measured against (0.1 m / 0.1 rad for open loop).
fn settle_band(c: &ControllerConfig) -> Vector6 {
    match c {
        ControllerConfig::Ppfntsmc(p) => Vector6::from(p.performance.rho_inf),
        ControllerConfig::Ftitsmc(p) => Vector6::from(p.performance.rho_inf),
        ControllerConfig::External(p) => Vector6::from(p.performance.rho_inf),
        ControllerConfig::OpenLoop { .. } => Vector6::repeat(0.1),
    }
}

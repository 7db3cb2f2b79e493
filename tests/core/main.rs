//! The core layer's tests in one binary (plant, control, graph, engine): one link instead of twelve.

mod control_closed_loop;
mod control_config;
mod control_performance;
mod engine_comms;
mod engine_convergence;
mod engine_integration;
mod engine_paper;
mod engine_parallel;
mod engine_report;
mod golden;
mod graph_hungarian;
mod graph_paper;
mod graph_prim;
mod plant_dynamics;
mod plant_earth;
mod plant_environment;
mod plant_kinematics;
mod scenario_swarm;
mod summary_honest;
mod vehicle_state;

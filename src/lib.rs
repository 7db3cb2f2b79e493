//! auvswarm: simulation of AUV swarms under fixed-time event-triggered
//! fault-tolerant formation control (Wang et al., J. Mar. Sci. Eng. 2025, 13, 2249).
//!
//! `core` holds the deterministic science (plant, observer, controllers, graph
//! algorithms, engine); `cli` the headless command line on top of it; `signals` the topic
//! layout shared by MCAP recordings (`recording`) and the Foxglove live stream.

pub mod algorithms;
pub mod api;
pub mod cli;
pub mod config;
pub mod core;
pub mod figure_style;
pub mod recording;
pub mod server;
pub mod session;
pub mod signals;
pub mod sweep;
pub mod telemetry;
pub mod telemetry_csv;

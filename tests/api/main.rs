//! The server's integration tests: one binary, a real server per test on 127.0.0.1:0,
//! driven over HTTP with reqwest. Every loop is bounded and every wait has a timeout.

mod helpers;

mod algorithms;
mod auth;
mod comms;
mod contract;
mod controller;
mod dashboard;
mod download;
mod errors;
mod foxglove;
mod hardening;
mod input;
mod ops;
mod readme;
mod recording;
mod replay;
mod sessions;
mod shutdown;
mod store;
mod stream;
mod swarm;
mod sweep_figures;
mod sweeps;
mod truth;

//! The deterministic simulation core: pure, synchronous, no I/O, no wall clock.

pub mod comms;
pub mod control;
pub mod de;
pub mod error;
pub mod formation;
pub mod graph;
pub mod integrate;
pub mod math;
pub mod observer;
pub mod power;
pub mod rng;
pub mod scenario;
pub mod sim;
pub mod vehicle;
pub mod wide;

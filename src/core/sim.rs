//! The simulation engine: sampling, events, telemetry and summary.

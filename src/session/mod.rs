//! Simulation sessions: each session is an actor that owns its `Simulation` on a thread of
//! its own, so CPU work never stalls the runtime's I/O. Callers hold a cheap
//! [`SessionHandle`]; the [`SessionManager`] is the registry and enforces the server's
//! limits. Wall-clock pacing lives here only. The server's sweeps live here too ([`SweepManager`]):
//! the same kind of registry, with its own pool of threads below the sessions' priority.

mod actor;
mod controller;
mod handle;
mod manager;
mod spill;
mod store;
mod sweeps;
mod types;

pub use actor::{FAST_NICE, REALTIME_NICE};
pub use controller::{
    CONTROLLER_BUFFER, CommandSource, ControllerFrame, ControllerInfo, ControllerLink,
    ControllerReply, EndFrame, ExternalFollower, Hello, MAX_HOLD_STEPS, ObservationFrame,
};
pub use handle::{SessionHandle, SubscriberGuard, TELEMETRY_PIECE_ROWS, TelemetryCursor};
pub use manager::{
    BudgetUsage, Recovered, Retention, SessionLimits, SessionManager, TELEMETRY_ROW_BYTES,
};
pub use store::{DATABASE_FILE, SCHEMA_VERSION, Store, StoreError};
pub use sweeps::{
    RunCounts, SWEEP_NICE, Sweep, SweepError, SweepInfo, SweepLimits, SweepManager, SweepState,
};
pub use types::{
    AssignmentOutcome, CONTROL_ACTIONS, ControlAction, CreateSession, DEFAULT_SPEED, EventLog,
    InjectOutcome, MAX_SPEED, MAX_STEPS_PER_CALL, MIN_SPEED, PacketLog, Replay, RunMode,
    SessionError, SessionInfo, SessionState, TriggerBatch, TriggerRecord, check_followers,
};

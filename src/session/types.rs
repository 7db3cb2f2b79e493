//! The session layer's vocabulary: lifecycle states, what a client sees of a session, the
//! control actions, run modes, the replay document, the outcomes of requests and the
//! session error.

use serde::{Deserialize, Serialize};
use uuid::Uuid;

use crate::core::de::{fields, no_fields, object, take_tag};
use crate::core::error::SimError;
use crate::core::formation::SlotAssignment;
use crate::core::scenario::{Scenario, ScheduledEvent};
use crate::core::sim::{LogEntry, PacketRecord, Reconfiguration};

/// How a session's clock runs. Written `{"kind": "realtime", "speed": 2}` or
/// `{"kind": "fast"}`; read also as the bare names `"realtime"` (speed 1) and `"fast"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RunMode {
    /// Paced to wall time × `speed`.
    Realtime {
        /// Simulated seconds per wall second.
        speed: f64,
    },
    /// As fast as the CPU allows.
    Fast,
}

/// Largest `speed` a realtime session accepts.
pub const MAX_SPEED: f64 = 10_000.0;
/// Smallest `speed` a realtime session accepts: a 10 ms sample every 10 s of wall time.
/// Slower would leave the session at its current sample for ever, to any observer.
pub const MIN_SPEED: f64 = 0.001;
/// Speed of a real-time session that does not say: one simulated second per wall second.
pub const DEFAULT_SPEED: f64 = 1.0;

const MODE_FORMS: &str = r#"must be "fast", "realtime" or an object {"kind": "fast"} or {"kind": "realtime", "speed": 2}"#;

impl<'de> Deserialize<'de> for RunMode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        use serde_json::Value;

        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Realtime {
            #[serde(default = "default_speed")]
            speed: f64,
        }

        let mut map = match Value::deserialize(d)? {
            Value::String(name) if name == "fast" => return Ok(RunMode::Fast),
            Value::String(name) if name == "realtime" => {
                return Ok(RunMode::Realtime {
                    speed: DEFAULT_SPEED,
                });
            }
            Value::Object(map) => map,
            _ => return Err(D::Error::custom(MODE_FORMS)),
        };
        let kind = take_tag(&mut map, "kind", &["fast", "realtime"]).map_err(D::Error::custom)?;
        let mode = if kind == "fast" {
            no_fields(map).map(|()| RunMode::Fast)
        } else {
            fields::<Realtime>(map).map(|r| RunMode::Realtime { speed: r.speed })
        };
        mode.map_err(D::Error::custom)
    }
}

fn default_speed() -> f64 {
    DEFAULT_SPEED
}

impl RunMode {
    /// Checks the mode's numbers; errors name the field within the mode (`speed`).
    pub fn validate(&self) -> Result<(), SessionError> {
        if let RunMode::Realtime { speed } = self {
            check_speed("speed", *speed)?;
        }
        Ok(())
    }
}

/// The one rule for a real-time speed.
fn check_speed(field: &str, speed: f64) -> Result<(), SessionError> {
    if speed.is_finite() && (MIN_SPEED..=MAX_SPEED).contains(&speed) {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!(
                "must be between {MIN_SPEED} and {MAX_SPEED} simulated seconds per wall second, got {speed}"
            ),
        ))
    }
}

pub(super) fn invalid(field: &str, message: impl Into<String>) -> SessionError {
    SessionError::Invalid(SimError::invalid(field, message))
}

/// Lifecycle of a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionState {
    /// Built, not started.
    Created,
    /// Stepping.
    Running,
    /// Stopped by the client; can resume or step.
    Paused,
    /// Every sample has run.
    Finished,
    /// Ended on a numerical failure (see `failure_reason`).
    Failed,
}

impl SessionState {
    /// All states, for metrics.
    pub const ALL: [SessionState; 5] = [
        SessionState::Created,
        SessionState::Running,
        SessionState::Paused,
        SessionState::Finished,
        SessionState::Failed,
    ];

    /// The snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            SessionState::Created => "created",
            SessionState::Running => "running",
            SessionState::Paused => "paused",
            SessionState::Finished => "finished",
            SessionState::Failed => "failed",
        }
    }
}

/// What a client sees of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionInfo {
    /// Session id.
    pub id: Uuid,
    /// Lifecycle state.
    pub state: SessionState,
    /// Scenario name.
    pub scenario: String,
    /// Seed in use.
    pub seed: u64,
    /// Clock mode.
    pub mode: RunMode,
    /// Simulated time, s.
    pub t: f64,
    /// Samples done.
    pub step: u64,
    /// Samples in the run.
    pub total_steps: u64,
    /// step / total_steps.
    pub progress: f64,
    /// Simulated seconds per wall second over the last second of running (null before).
    pub realtime_factor: Option<f64>,
    /// Why the run failed.
    pub failure_reason: Option<String>,
    /// The external controller, for sessions with an external follower.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<super::controller::ControllerInfo>,
}

/// A control request. Deserialized by hand (below), so an error inside keeps its field.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum ControlAction {
    // Braces, not unit variants: serde checks unknown fields only on struct variants.
    /// Created → running.
    Start {},
    /// Running → paused.
    Pause {},
    /// Paused → running.
    Resume {},
    /// Created or paused: run this many samples now, then pause.
    Step {
        /// Samples (1..=MAX_STEPS_PER_CALL).
        #[serde(default = "one")]
        steps: u64,
    },
    /// Run (at the session's pace) until simulated time `t`, then pause.
    RunUntil {
        /// Target simulated time, s.
        t: f64,
    },
    /// Change the realtime speed.
    Speed {
        /// Simulated seconds per wall second.
        speed: f64,
    },
}

fn one() -> u64 {
    1
}

/// Every control action, as the `action` tag names it.
pub const CONTROL_ACTIONS: [&str; 6] = ["start", "pause", "resume", "step", "run_until", "speed"];

impl<'de> Deserialize<'de> for ControlAction {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        use serde_json::Value;

        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Step {
            #[serde(default = "one")]
            steps: u64,
        }
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct RunUntil {
            t: f64,
        }
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Speed {
            speed: f64,
        }

        let mut map = object(Value::deserialize(d)?, |other| {
            let hint = match other.as_str() {
                Some(name) if CONTROL_ACTIONS.contains(&name) => {
                    format!(r#" (for "{name}" send {{"action": "{name}"}})"#)
                }
                _ => String::new(),
            };
            format!(
                r#"a control is an object like {{"action": "pause"}}; action is one of {}{hint}"#,
                CONTROL_ACTIONS.join(", ")
            )
        })
        .map_err(D::Error::custom)?;
        let action = take_tag(&mut map, "action", &CONTROL_ACTIONS).map_err(D::Error::custom)?;
        let parsed = match action.as_str() {
            "start" => no_fields(map).map(|()| ControlAction::Start {}),
            "pause" => no_fields(map).map(|()| ControlAction::Pause {}),
            "resume" => no_fields(map).map(|()| ControlAction::Resume {}),
            "step" => fields::<Step>(map).map(|f| ControlAction::Step { steps: f.steps }),
            "run_until" => fields::<RunUntil>(map).map(|f| ControlAction::RunUntil { t: f.t }),
            _ => fields::<Speed>(map).map(|f| ControlAction::Speed { speed: f.speed }),
        };
        parsed.map_err(D::Error::custom)
    }
}

/// Largest `steps` of one `step` action.
pub const MAX_STEPS_PER_CALL: u64 = 100_000;

impl ControlAction {
    /// Checks the action's own numbers (what needs the session's state is checked by the
    /// session), so a bad action is refused the same way in every session state.
    pub fn validate(&self) -> Result<(), SessionError> {
        match *self {
            ControlAction::Step { steps } if steps == 0 || steps > MAX_STEPS_PER_CALL => {
                Err(invalid(
                    "steps",
                    format!("must be 1..={MAX_STEPS_PER_CALL}; use run_until for longer runs"),
                ))
            }
            ControlAction::RunUntil { t } if !(t.is_finite() && t >= 0.0) => Err(invalid(
                "t",
                format!("must be a simulated time >= 0 s, got {t}"),
            )),
            ControlAction::Speed { speed } => check_speed("speed", speed),
            _ => Ok(()),
        }
    }
}

/// What a client needs to rerun a session bit for bit: the export, which
/// `POST /v1/sessions` takes back as `{"replay": ...}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Replay {
    /// The scenario as run (seed inside), without the injected events.
    pub scenario: Scenario,
    /// Events injected at run time, in the order they were applied; `at` is their sample
    /// time. A replay injects them again (logged `injected`, as they were).
    #[serde(default)]
    pub events: Vec<ScheduledEvent>,
    /// How the session was paced when exported; a replay runs the same way unless the
    /// request says otherwise (absent in exports written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<RunMode>,
    /// The commands external controllers gave, in the order they applied (sessions with an
    /// external follower only): a replay applies them instead of waiting for a client.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub commands: Option<Vec<crate::core::sim::ExternalCommand>>,
}

/// The result of an injection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjectOutcome {
    /// The sample it applies (or applied) at.
    pub step: u64,
    /// That sample's time, s.
    pub at: f64,
    /// Log entries it produced, when applied now.
    pub applied: Vec<LogEntry>,
}

/// The result of a reassignment request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AssignmentOutcome {
    /// Hungarian's assignment of the followers in communication to the slots.
    pub assignment: SlotAssignment,
    /// The reconfiguration, when applied.
    pub applied: Option<Reconfiguration>,
}

/// Applied events plus the ones still pending.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventLog {
    /// Applied events and reconfigurations, in order.
    pub applied: Vec<LogEntry>,
    /// Scheduled, not yet applied.
    pub pending: Vec<ScheduledEvent>,
}

/// The acoustic channel's resolved packets a session kept, up to a time.
#[derive(Debug, Clone, PartialEq)]
pub struct PacketLog {
    /// In resolution order (by the end of reception).
    pub packets: Vec<PacketRecord>,
    /// Resolved packets older than those kept, which the session no longer has.
    pub not_kept: u64,
}

/// One trigger instant of one follower (any channel fired).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TriggerRecord {
    /// Sequence number (dense, increasing).
    pub seq: u64,
    /// Sample index.
    pub step: u64,
    /// Simulated time, s.
    pub t: f64,
    /// Follower id.
    pub vehicle: u32,
    /// Which channels fired.
    pub channels: [bool; 6],
}

/// Trigger records read since a sequence number.
#[derive(Debug, Clone, PartialEq)]
pub struct TriggerBatch {
    /// Records with `seq >= after_seq`, oldest first.
    pub records: Vec<TriggerRecord>,
    /// Pass this next time.
    pub next_seq: u64,
    /// Records dropped from the bounded log before they were read.
    pub lost: u64,
}

/// Why a session request failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SessionError {
    /// No session with that id.
    #[error("no session with that id")]
    NotFound,
    /// The request is not allowed in the session's state.
    #[error("{0}")]
    Conflict(String),
    /// Bad input.
    #[error(transparent)]
    Invalid(SimError),
    /// A limit was reached (sessions, subscribers).
    #[error("{0}")]
    LimitReached(String),
    /// The session's command queue is full; retry.
    #[error("the session is busy; retry")]
    Busy,
    /// The session has stopped.
    #[error("the session has stopped")]
    Gone,
    /// A session recovered from the store is still replaying; retry.
    #[error("{0}")]
    Rebuilding(String),
    /// The store could not record the request, so it was not applied.
    #[error("{0}")]
    Storage(String),
}

/// The one rule for naming followers (telemetry filters, stream subscriptions): every id
/// must be one of the session's `fleet`; the error lists them.
pub fn check_followers(field: &str, fleet: &[u32], ids: &[u32]) -> Result<(), SessionError> {
    match ids.iter().find(|id| !fleet.contains(id)) {
        None => Ok(()),
        Some(bad) => {
            let known: Vec<String> = fleet.iter().map(u32::to_string).collect();
            Err(invalid(
                field,
                format!(
                    "no follower {bad} in this session (followers: {})",
                    known.join(", ")
                ),
            ))
        }
    }
}

impl SessionError {
    /// The error with its field placed under `prefix` (`speed` → `mode.speed`): validation
    /// names fields relative to what it checked, the caller knows where that sat.
    pub fn within(self, prefix: &str) -> SessionError {
        self.reroot("", prefix)
    }

    /// The error with the leading path `from` of its field replaced by `to` (either may be
    /// empty): `scenario.followers[1]` → `replay.scenario.followers[1]`, or → `followers[1]`.
    pub fn reroot(self, from: &str, to: &str) -> SessionError {
        let SessionError::Invalid(SimError::Invalid { field, message }) = self else {
            return self;
        };
        let rest = if from.is_empty() {
            Some(field.as_str())
        } else {
            field
                .strip_prefix(from)
                .filter(|r| r.is_empty() || r.starts_with('.') || r.starts_with('['))
        };
        let field = match rest {
            None => field.clone(),
            Some(rest) => {
                let rest = rest.strip_prefix('.').unwrap_or(rest);
                match (to.is_empty(), rest.is_empty() || rest.starts_with('[')) {
                    (true, _) => rest.to_owned(),
                    (false, true) => format!("{to}{rest}"),
                    (false, false) => format!("{to}.{rest}"),
                }
            }
        };
        SessionError::Invalid(SimError::Invalid { field, message })
    }
}

impl From<SimError> for SessionError {
    fn from(e: SimError) -> Self {
        SessionError::Invalid(e)
    }
}

/// A request to create a session.
#[derive(Debug, Clone)]
pub struct CreateSession {
    /// The scenario.
    pub scenario: Scenario,
    /// Events injected before the start, as a replay does (logged `injected`); errors name
    /// them `events[i]`.
    pub injected: Vec<ScheduledEvent>,
    /// Seed override.
    pub seed: Option<u64>,
    /// Clock mode.
    pub mode: RunMode,
    /// Start right away.
    pub autostart: bool,
    /// Recorded commands of external followers (a replay's): applied at their samples, and no
    /// controller is waited for. None: a client gives them.
    pub commands: Option<Vec<crate::core::sim::ExternalCommand>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_rerooted_at_path_boundaries() {
        let e = |field: &str| SessionError::Invalid(SimError::invalid(field, "bad"));
        let field = |e: SessionError| match e {
            SessionError::Invalid(SimError::Invalid { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(field(e("speed").within("mode")), "mode.speed");
        assert_eq!(
            field(e("followers[1]").within("scenario")),
            "scenario.followers[1]"
        );
        assert_eq!(
            field(e("scenario.ts_s").reroot("scenario", "replay.scenario")),
            "replay.scenario.ts_s"
        );
        assert_eq!(
            field(e("scenario.followers[0].id").reroot("scenario", "")),
            "followers[0].id"
        );
        assert_eq!(
            field(e("scenarios.x").reroot("scenario", "")),
            "scenarios.x"
        );
        assert_eq!(
            field(e("events[2].at").reroot("events", "replay.events")),
            "replay.events[2].at"
        );
    }

    #[test]
    fn control_actions_parse() {
        let a: ControlAction = serde_json::from_str(r#"{"action": "step"}"#).unwrap();
        assert_eq!(a, ControlAction::Step { steps: 1 });
        let a: ControlAction =
            serde_json::from_str(r#"{"action": "run_until", "t": 3.5}"#).unwrap();
        assert_eq!(a, ControlAction::RunUntil { t: 3.5 });
        assert!(serde_json::from_str::<ControlAction>(r#"{"action": "fly"}"#).is_err());
        let m: RunMode = serde_json::from_str(r#"{"kind": "realtime", "speed": 2}"#).unwrap();
        assert_eq!(m, RunMode::Realtime { speed: 2.0 });
    }
}

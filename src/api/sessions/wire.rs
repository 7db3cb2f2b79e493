//! The session routes' wire types: what `POST /v1/sessions` and the session sub-routes
//! take (they reject unknown fields) and what they answer. Handlers convert them to the
//! session layer's types.

use std::sync::Arc;

use serde::{Deserialize, Deserializer, Serialize};

use crate::core::de::from_value;
use crate::core::formation::{SlotAssignment, Tree};
use crate::core::scenario::{Event, PresetParams, Scenario, ScheduledEvent};
use crate::core::sim::{LogEntry, Reconfiguration, Snapshot, Summary, VehicleState};
use crate::session::{Replay, SessionInfo, SessionState};

/// `POST /v1/sessions`: exactly one of `scenario`, `preset` or `replay` with run options,
/// or a bare scenario (what `auvswarm scenario NAME` prints) with none.
#[derive(Debug, Clone)]
pub struct CreateSessionRequest {
    /// What to run.
    pub source: Source,
    /// Seed of the random streams, overriding the scenario's (not allowed with `replay`).
    pub seed: Option<u64>,
    /// How the session is paced: `mode` as sent (`"fast"`, `"realtime"` or an object).
    pub mode: Option<serde_json::Value>,
    /// A real-time speed beside `"mode": "realtime"` (or without a mode).
    pub speed: Option<f64>,
    /// Start running at once (default true); false leaves the session `created`.
    pub autostart: bool,
}

/// Where a new session's scenario comes from.
#[derive(Debug, Clone)]
pub enum Source {
    /// `{"scenario": {...}}`.
    Scenario(Box<Scenario>),
    /// A bare scenario as the whole body.
    Bare(Box<Scenario>),
    /// `{"preset": "paper"}`, with the preset's parameters beside it
    /// (`{"preset": "swarm", "followers": 20}`); the seed is the request's `seed`.
    Preset {
        /// The preset's name.
        name: String,
        /// Its parameters as sent, for the core to check.
        params: PresetParams,
    },
    /// `{"replay": {...}}` from an export.
    Replay(Box<Replay>),
}

impl Source {
    /// Where the scenario sits in the request, for error paths (empty for a bare one).
    pub fn prefix(&self) -> &'static str {
        match self {
            Source::Scenario(_) => "scenario",
            Source::Bare(_) => "",
            Source::Preset { .. } => "preset",
            Source::Replay(_) => "replay.scenario",
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Wrapped {
    #[serde(default, deserialize_with = "present")]
    scenario: Option<Box<Scenario>>,
    #[serde(default, deserialize_with = "present")]
    preset: Option<String>,
    #[serde(default, deserialize_with = "present")]
    replay: Option<Box<Replay>>,
    #[serde(default, deserialize_with = "present")]
    seed: Option<u64>,
    #[serde(default, deserialize_with = "present")]
    mode: Option<serde_json::Value>,
    #[serde(default, deserialize_with = "present")]
    speed: Option<f64>,
    #[serde(default = "default_true")]
    autostart: bool,
    #[serde(default, deserialize_with = "present")]
    followers: Option<u64>,
    #[serde(default, deserialize_with = "present")]
    layout: Option<String>,
    #[serde(default, deserialize_with = "present")]
    spacing: Option<f64>,
}

/// The keys that make a body the wrapped form.
const SOURCES: [&str; 3] = ["scenario", "preset", "replay"];

impl<'de> Deserialize<'de> for CreateSessionRequest {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let map = serde_json::Map::deserialize(d)?;
        // A body with none of the wrapped keys but a scenario's required one is a bare
        // scenario, as `auvswarm scenario paper > my.json` writes it.
        if !SOURCES.iter().any(|k| map.contains_key(*k)) && map.contains_key("duration_s") {
            let scenario: Scenario =
                from_value(serde_json::Value::Object(map)).map_err(D::Error::custom)?;
            return Ok(CreateSessionRequest {
                source: Source::Bare(Box::new(scenario)),
                seed: None,
                mode: None,
                speed: None,
                autostart: true,
            });
        }
        let w: Wrapped = from_value(serde_json::Value::Object(map)).map_err(D::Error::custom)?;
        // The seed stays the request's override, the same for every source.
        let params = PresetParams {
            followers: w.followers,
            layout: w.layout,
            spacing: w.spacing,
            seed: None,
        };
        if w.preset.is_none()
            && let Some(p) = params.given().first()
        {
            return Err(D::Error::custom(format!(
                r#"{p}: a preset's parameter, taken only beside `preset` ({{"preset": "swarm", "{p}": ...}}), not with `scenario` or `replay`"#
            )));
        }
        let source = match (w.scenario, w.preset, w.replay) {
            (Some(s), None, None) => Source::Scenario(s),
            (None, Some(name), None) => Source::Preset { name, params },
            (None, None, Some(r)) => Source::Replay(r),
            _ => {
                return Err(D::Error::custom(
                    "give exactly one of `scenario`, `preset` or `replay` (or post a bare scenario, without them)",
                ));
            }
        };
        Ok(CreateSessionRequest {
            source,
            seed: w.seed,
            mode: w.mode,
            speed: w.speed,
            autostart: w.autostart,
        })
    }
}

fn default_true() -> bool {
    true
}

/// Optional fields may be left out but not sent as `null`, so the spec can say `type:
/// object` (not `[object, "null"]`) and still be exactly what the server accepts.
fn present<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}

/// `POST /v1/sessions/{id}/events`: an event (`{"kind": ..., ...}`) and an optional
/// simulated time `at`; without `at` it applies at the current sample.
#[derive(Debug, Clone, PartialEq)]
pub struct InjectRequest {
    /// When, s of simulated time; `None` = now.
    pub at: Option<f64>,
    /// What.
    pub event: Event,
}

impl<'de> Deserialize<'de> for InjectRequest {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        // `at` sits beside the tagged event's fields; take it out so the event keeps its
        // unknown-field check (as `ScheduledEvent` does, but optional here).
        let mut map = serde_json::Map::deserialize(d)?;
        let at = match map.remove("at") {
            None => None,
            Some(v) => Some(
                v.as_f64()
                    .ok_or_else(|| D::Error::custom("at: must be a number of seconds"))?,
            ),
        };
        let event = Event::deserialize(serde_json::Value::Object(map)).map_err(D::Error::custom)?;
        Ok(InjectRequest { at, event })
    }
}

/// `POST /v1/sessions/{id}/assignment`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AssignmentRequest {
    /// New slots relative to the leader, m, NED.
    pub slots: Vec<[f64; 3]>,
    /// Apply the assignment (a `formation_change` at the current sample); default false.
    #[serde(default)]
    pub apply: bool,
}

/// Query of `GET /v1/sessions/{id}/telemetry`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetryQuery {
    /// First simulated time, s (inclusive).
    pub from: Option<f64>,
    /// Last simulated time, s (inclusive).
    pub to: Option<f64>,
    /// Keep every n-th recorded sample (default 1).
    pub every: Option<u32>,
    /// `json` (default) or `csv`.
    pub format: Option<TelemetryFormat>,
    /// Comma-separated follower ids; all when absent.
    pub vehicles: Option<String>,
}

/// Telemetry response format.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TelemetryFormat {
    /// `{"telemetry": [row, ...]}`.
    #[default]
    Json,
    /// The CLI's `telemetry.csv` columns.
    Csv,
}

/// One session.
#[derive(Debug, Serialize)]
pub struct SessionResponse {
    /// The session.
    pub session: SessionInfo,
}

/// Every session, in creation order.
#[derive(Debug, Serialize)]
pub struct SessionListResponse {
    /// The sessions.
    pub sessions: Vec<SessionInfo>,
}

/// The latest snapshot of a session.
#[derive(Debug, Serialize)]
pub struct StateResponse {
    /// Every vehicle's state, and the session's.
    pub state: SessionSnapshot,
}

/// A snapshot with the session's lifecycle state beside the simulation's `status` (which
/// says only whether samples remain: `running` for a session that is paused or not yet
/// started).
#[derive(Debug, Serialize)]
pub struct SessionSnapshot {
    /// Created, running, paused, finished or failed: what the session is doing.
    pub session_state: SessionState,
    /// The snapshot.
    #[serde(flatten)]
    pub snapshot: Arc<Snapshot>,
}

/// Telemetry rows as JSON.
#[derive(Debug, Serialize)]
pub struct TelemetryResponse {
    /// One row per recorded sample and follower, oldest first.
    pub telemetry: Vec<VehicleState>,
}

/// The run summary.
#[derive(Debug, Serialize)]
pub struct SummaryResponse {
    /// The same summary as the CLI's `summary.json`.
    pub summary: Summary,
}

/// The event log.
#[derive(Debug, Serialize)]
pub struct EventLogResponse {
    /// Applied events and the reconfigurations they caused, in order.
    pub events: Vec<LogEntry>,
    /// Events scheduled but not yet applied, in the order they will apply.
    pub pending: Vec<ScheduledEvent>,
}

/// What an injection did.
#[derive(Debug, Serialize)]
pub struct InjectResponse {
    /// The sample it applies (or applied) at.
    pub step: u64,
    /// Its simulated time, s.
    pub at: f64,
    /// True when it was applied at once; false when it waits for `at`.
    pub applied: bool,
    /// The log entries it produced when applied at once (the event, any reconfiguration).
    pub entries: Vec<LogEntry>,
}

/// A session's export, ready to be posted back to `POST /v1/sessions` as is.
#[derive(Debug, Serialize)]
pub struct ExportResponse {
    /// Scenario (seed inside) and every injected event.
    pub replay: Replay,
}

/// The current communication tree.
#[derive(Debug, Serialize)]
pub struct TopologyResponse {
    /// follower id → parent id, and the tree cost.
    pub topology: Tree,
}

/// The tree a recompute applied.
#[derive(Debug, Serialize)]
pub struct ReconfigurationResponse {
    /// The reconfiguration, as logged.
    pub reconfiguration: Reconfiguration,
}

/// A slot assignment and, when applied, the reconfiguration it caused.
#[derive(Debug, Serialize)]
pub struct AssignmentResponse {
    /// follower id → slot index, unassigned followers and the Hungarian cost.
    pub assignment: SlotAssignment,
    /// The reconfiguration, when `apply` was true.
    pub applied: Option<Reconfiguration>,
}

/// A built-in preset.
#[derive(Debug, Serialize)]
pub struct PresetInfo {
    /// Name, as `POST /v1/sessions` takes it in `preset`.
    pub name: &'static str,
    /// One line saying what it is, its parameters' ranges and defaults included.
    pub description: &'static str,
    /// The parameters it takes, beside `preset` in `POST /v1/sessions` or in the query of
    /// `GET /v1/presets/{name}`.
    pub parameters: &'static [&'static str],
}

/// The built-in presets.
#[derive(Debug, Serialize)]
pub struct PresetListResponse {
    /// In the order `auvswarm scenario` lists them.
    pub presets: Vec<PresetInfo>,
}

/// A preset's scenario, ready to be posted to `POST /v1/sessions` as is.
#[derive(Debug, Serialize)]
pub struct PresetResponse {
    /// The scenario.
    pub scenario: Scenario,
}

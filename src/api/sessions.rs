//! The session routes: create, list, inspect, control and delete simulation sessions, and
//! each session's state, telemetry, summary, events, export, topology and slot assignment.
//! The wire types here are the API's own (they reject unknown fields); handlers convert them
//! to the session layer's types and reach every session through its `SessionHandle`.

use std::collections::BTreeSet;
use std::sync::Arc;

use axum::extract::{FromRequestParts, Path, Query, State};
use axum::http::request::Parts;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Deserializer, Serialize};
use uuid::Uuid;

use super::error::{ApiError, ErrorCode};
use super::extract::ApiJson;
use super::state::AppState;
use crate::core::error::SimError;
use crate::core::formation::{SlotAssignment, Tree};
use crate::core::scenario::{self, Event, MAX_FOLLOWERS, Scenario, ScheduledEvent};
use crate::core::sim::{LogEntry, Reconfiguration, Snapshot, Summary, TelemetryRow};
use crate::session::{
    ControlAction, CreateSession, MAX_SPEED, MAX_STEPS_PER_CALL, Replay, RunMode, SessionError,
    SessionHandle, SessionInfo,
};

/// Default speed of a real-time session: one simulated second per wall second.
pub const DEFAULT_SPEED: f64 = 1.0;

// ---------------------------------------------------------------------------------------
// Wire types
// ---------------------------------------------------------------------------------------

/// `POST /v1/sessions`: exactly one of `scenario`, `preset` or `replay`, plus run options.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CreateSessionRequest {
    /// A complete scenario.
    #[serde(default, deserialize_with = "present")]
    pub scenario: Option<Scenario>,
    /// The name of a built-in preset (`GET /v1/presets`).
    #[serde(default, deserialize_with = "present")]
    pub preset: Option<String>,
    /// The `replay` of an earlier session's export: reproduces that run bit for bit.
    #[serde(default, deserialize_with = "present")]
    pub replay: Option<ReplayRequest>,
    /// Seed of the random streams, overriding the scenario's (not allowed with `replay`).
    #[serde(default, deserialize_with = "present")]
    pub seed: Option<u64>,
    /// How the session is paced; default real time at speed 1.
    #[serde(default, deserialize_with = "present")]
    pub mode: Option<ModeRequest>,
    /// Start running at once (default true); false leaves the session `created`.
    #[serde(default = "default_true")]
    pub autostart: bool,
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

/// The `replay` document of `GET /v1/sessions/{id}/export`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayRequest {
    /// The scenario as the session was created (seed inside).
    pub scenario: Scenario,
    /// Events injected at run time, in the order they applied, `at` = their sample time.
    #[serde(default)]
    pub events: Vec<ScheduledEvent>,
}

/// How a session is paced: `{"kind": "realtime", "speed": 2}` or `{"kind": "fast"}`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ModeRequest {
    /// Paced against the wall clock, `speed` simulated seconds per wall second.
    Realtime {
        /// Simulated seconds per wall second (default 1).
        #[serde(default = "default_speed")]
        speed: f64,
    },
    /// As fast as the CPU allows.
    // Braces, not a unit variant: serde checks unknown fields only on struct variants.
    Fast {},
}

fn default_speed() -> f64 {
    DEFAULT_SPEED
}

impl ModeRequest {
    fn into_mode(self, field: &str) -> Result<RunMode, ApiError> {
        match self {
            ModeRequest::Realtime { speed } => {
                check_speed(&format!("{field}.speed"), speed)?;
                Ok(RunMode::Realtime { speed })
            }
            ModeRequest::Fast {} => Ok(RunMode::Fast),
        }
    }
}

fn check_speed(field: &str, speed: f64) -> Result<(), ApiError> {
    if speed.is_finite() && speed > 0.0 && speed <= MAX_SPEED {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be in (0, {MAX_SPEED}] simulated seconds per wall second, got {speed}"),
        ))
    }
}

/// Checks a control action's numbers before asking the session, so bad input is 422 in any
/// session state.
fn check_action(action: ControlAction) -> Result<ControlAction, ApiError> {
    match action {
        ControlAction::Step { steps } if steps == 0 || steps > MAX_STEPS_PER_CALL => Err(invalid(
            "steps",
            format!("must be 1..={MAX_STEPS_PER_CALL}; use run_until for longer runs"),
        )),
        ControlAction::RunUntil { t } if !(t.is_finite() && t >= 0.0) => {
            Err(invalid("t", format!("must be a time >= 0 s, got {t}")))
        }
        ControlAction::Speed { speed } => check_speed("speed", speed).map(|_| action),
        _ => Ok(action),
    }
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
        // deny_unknown_fields (as `ScheduledEvent` does, but optional here).
        let mut map = serde_json::Map::deserialize(d)?;
        let at = match map.remove("at") {
            None => None,
            Some(v) => Some(
                v.as_f64()
                    .ok_or_else(|| D::Error::custom("`at` must be a number of seconds"))?,
            ),
        };
        let event =
            Event::deserialize(serde_json::Value::Object(map.clone())).map_err(D::Error::custom)?;
        // serde skips the unknown-field check on unit variants (`recompute_topology`), so
        // compare with what the event writes back: every field sent must be one it has.
        if let Ok(serde_json::Value::Object(known)) = serde_json::to_value(&event)
            && let Some(extra) = map.keys().find(|k| !known.contains_key(*k))
        {
            return Err(D::Error::custom(format!(
                "unknown field `{extra}` for a `{}` event",
                event.kind()
            )));
        }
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
    /// Every vehicle's state.
    pub state: Arc<Snapshot>,
}

/// Telemetry rows as JSON.
#[derive(Debug, Serialize)]
pub struct TelemetryResponse {
    /// One row per recorded sample and follower, oldest first.
    pub telemetry: Vec<TelemetryRow>,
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
    /// One line saying what it is.
    pub description: &'static str,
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

// ---------------------------------------------------------------------------------------
// Extractors and helpers
// ---------------------------------------------------------------------------------------

/// The `{id}` of a session route. A segment that is not a UUID names no session: 404.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SessionId(pub Uuid);

impl<S: Send + Sync> FromRequestParts<S> for SessionId {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        let Path(raw) = Path::<String>::from_request_parts(parts, state)
            .await
            .map_err(|e| ApiError::new(ErrorCode::BadRequest, e.body_text()))?;
        Uuid::parse_str(&raw).map(SessionId).map_err(|_| {
            // Bounded echo: the segment is client text of any length.
            let shown: String = raw.chars().take(64).collect();
            ApiError::new(
                ErrorCode::SessionNotFound,
                format!("no session {shown:?}: session ids are UUIDs"),
            )
        })
    }
}

/// A query string deserialized with our envelope: 400 `bad_request` naming the problem.
#[derive(Debug, Clone)]
pub struct ApiQuery<T>(pub T);

impl<T, S> FromRequestParts<S> for ApiQuery<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        Query::<T>::try_from_uri(&parts.uri)
            .map(|Query(q)| ApiQuery(q))
            .map_err(|e| ApiError::new(ErrorCode::BadRequest, e.body_text()))
    }
}

fn invalid(field: &str, message: impl Into<String>) -> ApiError {
    ApiError::from(SimError::invalid(field, message))
}

fn bad_query(field: &str, message: impl std::fmt::Display) -> ApiError {
    ApiError::new(
        ErrorCode::BadRequest,
        format!("query parameter {field}: {message}"),
    )
}

fn session(state: &AppState, SessionId(id): SessionId) -> Result<SessionHandle, ApiError> {
    state
        .sessions()
        .get(id)
        .ok_or_else(|| ApiError::new(ErrorCode::SessionNotFound, format!("no session {id}")))
}

/// Where a session lives.
pub fn session_location(id: Uuid) -> String {
    format!("/v1/sessions/{id}")
}

/// One line per preset; a test checks every name in `PRESETS` has one.
pub fn preset_description(name: &str) -> Option<&'static str> {
    match name {
        "paper" => Some(
            "The paper's five AUVs (sec. 4.1): actuator faults from 10 s and 50 s, AUV-1 loses communication at 20 s, a new four-slot formation at 70 s; 100 s.",
        ),
        "paper-literal" => Some(
            "The paper scenario with the printed gains, rho0 and trigger; expected to break its bounds.",
        ),
        _ => None,
    }
}

/// Prefixes a scenario validation error with where the scenario came from, so the client
/// sees `scenario.followers[2].slot[1]`, not a field it never wrote at the top level.
fn within(prefix: &str, e: SessionError) -> SessionError {
    match e {
        SessionError::Invalid(SimError::Invalid { field, message }) => {
            SessionError::Invalid(SimError::Invalid {
                field: format!("{prefix}.{field}"),
                message,
            })
        }
        other => other,
    }
}

/// The limits a scenario must meet before a session is made for it; 422 naming the field.
fn check_limits(state: &AppState, prefix: &str, s: &Scenario) -> Result<(), ApiError> {
    let limits = state.sessions().limits();
    if s.followers.len() > limits.max_followers {
        return Err(invalid(
            &format!("{prefix}.followers"),
            format!(
                "{} followers exceed the limit of {} per session",
                s.followers.len(),
                limits.max_followers
            ),
        ));
    }
    if s.duration_s.is_finite() && s.duration_s > limits.max_duration_s {
        return Err(invalid(
            &format!("{prefix}.duration_s"),
            format!(
                "{} s exceeds the limit of {} s per session",
                s.duration_s, limits.max_duration_s
            ),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Handlers
// ---------------------------------------------------------------------------------------

/// `POST /v1/sessions`: 201, `Location` and the session.
pub async fn create_session(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<CreateSessionRequest>,
) -> Result<Response, ApiError> {
    if state.shutdown_token().is_cancelled() {
        return Err(ApiError::new(
            ErrorCode::ShuttingDown,
            "the server is shutting down",
        ));
    }
    let (prefix, scenario) = match (req.scenario, req.preset, req.replay) {
        (Some(s), None, None) => ("scenario", s),
        (None, Some(name), None) => {
            let s = scenario::preset(&name).ok_or_else(|| {
                invalid(
                    "preset",
                    format!(
                        "unknown preset {name:?} (known: {})",
                        scenario::PRESETS.join(", ")
                    ),
                )
            })?;
            ("preset", s)
        }
        (None, None, Some(replay)) => {
            if req.seed.is_some() {
                return Err(invalid(
                    "seed",
                    "a replay carries its own seed; leave `seed` out",
                ));
            }
            // The engine orders same-sample events by insertion: appended after the
            // scenario's own, the injected events apply in the order they did live.
            let mut s = replay.scenario;
            s.events.extend(replay.events);
            ("replay.scenario", s)
        }
        _ => {
            return Err(ApiError::new(
                ErrorCode::InvalidInput,
                "give exactly one of `scenario`, `preset` or `replay`",
            ));
        }
    };
    check_limits(&state, prefix, &scenario)?;
    let mode = match req.mode {
        Some(m) => m.into_mode("mode")?,
        None => RunMode::Realtime {
            speed: DEFAULT_SPEED,
        },
    };
    let handle = state
        .sessions()
        .create(CreateSession {
            scenario,
            seed: req.seed,
            mode,
            autostart: req.autostart,
        })
        .map_err(|e| ApiError::from(within(prefix, e)))?;
    let info = handle.info();
    tracing::info!(session.id = %info.id, session.scenario = %info.scenario, "session created");
    let location = HeaderValue::from_str(&session_location(info.id))
        .map_err(|e| ApiError::internal(format!("location header: {e}")))?;
    let mut response = (
        StatusCode::CREATED,
        ApiJson(SessionResponse { session: info }),
    )
        .into_response();
    response.headers_mut().insert(header::LOCATION, location);
    Ok(response)
}

/// `GET /v1/sessions`: every session, in creation order.
pub async fn list_sessions(State(state): State<AppState>) -> ApiJson<SessionListResponse> {
    ApiJson(SessionListResponse {
        sessions: state.sessions().list(),
    })
}

/// `GET /v1/sessions/{id}`.
pub async fn get_session(
    State(state): State<AppState>,
    id: SessionId,
) -> Result<ApiJson<SessionResponse>, ApiError> {
    let handle = session(&state, id)?;
    Ok(ApiJson(SessionResponse {
        session: handle.info(),
    }))
}

/// `DELETE /v1/sessions/{id}`: stops the session and forgets it; 204.
pub async fn delete_session(
    State(state): State<AppState>,
    SessionId(id): SessionId,
) -> Result<StatusCode, ApiError> {
    let handle = state
        .sessions()
        .remove(id)
        .ok_or_else(|| ApiError::new(ErrorCode::SessionNotFound, format!("no session {id}")))?;
    // The steps it ran stay in the steps counter after the session is gone.
    state.session_metrics().retire(handle.info().step);
    tracing::info!(session.id = %id, "session deleted");
    Ok(StatusCode::NO_CONTENT)
}

/// `POST /v1/sessions/{id}/control`: the session after the move; 409 when illegal.
pub async fn control_session(
    State(state): State<AppState>,
    id: SessionId,
    ApiJson(action): ApiJson<ControlAction>,
) -> Result<ApiJson<SessionResponse>, ApiError> {
    let handle = session(&state, id)?;
    let action = check_action(action)?;
    let info = handle.control(action).await?;
    Ok(ApiJson(SessionResponse { session: info }))
}

/// `GET /v1/sessions/{id}/state`: the latest snapshot of every vehicle.
pub async fn get_session_state(
    State(state): State<AppState>,
    id: SessionId,
) -> Result<ApiJson<StateResponse>, ApiError> {
    let handle = session(&state, id)?;
    // The published snapshot, not a round trip: a read must not queue behind the session's
    // own CPU work (or behind other sessions' threads competing for the cores).
    Ok(ApiJson(StateResponse {
        state: handle.latest_snapshot(),
    }))
}

/// `GET /v1/sessions/{id}/telemetry?from=&to=&every=&format=&vehicles=`.
pub async fn get_session_telemetry(
    State(state): State<AppState>,
    id: SessionId,
    ApiQuery(q): ApiQuery<TelemetryQuery>,
) -> Result<Response, ApiError> {
    for (name, value) in [("from", q.from), ("to", q.to)] {
        if let Some(v) = value
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(bad_query(name, format!("must be a time >= 0 s, got {v}")));
        }
    }
    if let (Some(from), Some(to)) = (q.from, q.to)
        && from > to
    {
        return Err(bad_query("from", format!("{from} s is after to = {to} s")));
    }
    let every = q.every.unwrap_or(1);
    if every == 0 {
        return Err(bad_query("every", "must be at least 1"));
    }
    let vehicles = match &q.vehicles {
        None => None,
        Some(list) => Some(
            list.split(',')
                .map(|s| {
                    // Digits only: `parse` alone would also take `+1`, which the spec's
                    // pattern does not allow.
                    s.bytes()
                        .all(|b| b.is_ascii_digit())
                        .then(|| s.parse::<u32>().ok())
                        .flatten()
                        .ok_or_else(|| bad_query("vehicles", format!("{s:?} is not a follower id")))
                })
                .collect::<Result<Vec<u32>, ApiError>>()?,
        ),
    };
    let handle = session(&state, id)?;
    let rows = handle.telemetry(q.from, q.to, every, vehicles).await?;
    match q.format.unwrap_or_default() {
        TelemetryFormat::Json => Ok(ApiJson(TelemetryResponse { telemetry: rows }).into_response()),
        TelemetryFormat::Csv => {
            let mut csv = Vec::with_capacity(64 + rows.len() * 1024);
            crate::cli::run::write_telemetry_csv(&mut csv, rows.iter())
                .map_err(ApiError::internal)?;
            Ok((
                [(
                    header::CONTENT_TYPE,
                    HeaderValue::from_static("text/csv; charset=utf-8"),
                )],
                csv,
            )
                .into_response())
        }
    }
}

/// `GET /v1/sessions/{id}/summary`: the CLI's summary, so far or final.
pub async fn get_session_summary(
    State(state): State<AppState>,
    id: SessionId,
) -> Result<ApiJson<SummaryResponse>, ApiError> {
    let handle = session(&state, id)?;
    Ok(ApiJson(SummaryResponse {
        summary: handle.summary().await?,
    }))
}

/// `POST /v1/sessions/{id}/events`: 200 when applied now, 202 when scheduled for `at`.
pub async fn inject_session_event(
    State(state): State<AppState>,
    id: SessionId,
    ApiJson(req): ApiJson<InjectRequest>,
) -> Result<Response, ApiError> {
    if let Some(at) = req.at
        && !(at.is_finite() && at >= 0.0)
    {
        return Err(invalid("at", format!("must be a time >= 0 s, got {at}")));
    }
    // Everything but the vehicle id is checked here, before the session is asked, so a bad
    // event is 422 whatever state the session is in (the session checks the id).
    if req.event.vehicle() == Some(0) {
        return Err(invalid(
            "event.vehicle",
            "0 is the leader's id, not a follower's",
        ));
    }
    let own: BTreeSet<u32> = req.event.vehicle().into_iter().collect();
    req.event.validate("event", &own)?;
    let handle = session(&state, id)?;
    let outcome = handle.inject(req.event, req.at).await?;
    let applied = !outcome.applied.is_empty();
    let status = if applied {
        StatusCode::OK
    } else {
        StatusCode::ACCEPTED
    };
    Ok((
        status,
        ApiJson(InjectResponse {
            step: outcome.step,
            at: outcome.at,
            applied,
            entries: outcome.applied,
        }),
    )
        .into_response())
}

/// `GET /v1/sessions/{id}/events`: the log (automatic reconfigurations included) and
/// what is still pending.
pub async fn list_session_events(
    State(state): State<AppState>,
    id: SessionId,
) -> Result<ApiJson<EventLogResponse>, ApiError> {
    let handle = session(&state, id)?;
    let log = handle.events().await?;
    Ok(ApiJson(EventLogResponse {
        events: log.applied,
        pending: log.pending,
    }))
}

/// `GET /v1/sessions/{id}/export`: `{"replay": ...}`, which `POST /v1/sessions` takes back.
pub async fn export_session(
    State(state): State<AppState>,
    id: SessionId,
) -> Result<ApiJson<ExportResponse>, ApiError> {
    let handle = session(&state, id)?;
    Ok(ApiJson(ExportResponse {
        replay: handle.export().await?,
    }))
}

/// `GET /v1/sessions/{id}/topology`: the current tree.
pub async fn get_session_topology(
    State(state): State<AppState>,
    id: SessionId,
) -> Result<ApiJson<TopologyResponse>, ApiError> {
    let handle = session(&state, id)?;
    Ok(ApiJson(TopologyResponse {
        topology: handle.topology().await?,
    }))
}

/// `POST /v1/sessions/{id}/topology/recompute`: Prim over the current geometry, applied.
pub async fn recompute_session_topology(
    State(state): State<AppState>,
    id: SessionId,
) -> Result<ApiJson<ReconfigurationResponse>, ApiError> {
    let handle = session(&state, id)?;
    Ok(ApiJson(ReconfigurationResponse {
        reconfiguration: handle.recompute_topology().await?,
    }))
}

/// `POST /v1/sessions/{id}/assignment`: Hungarian onto new slots, applied when asked.
pub async fn assign_session_slots(
    State(state): State<AppState>,
    id: SessionId,
    ApiJson(req): ApiJson<AssignmentRequest>,
) -> Result<ApiJson<AssignmentResponse>, ApiError> {
    if req.slots.is_empty() {
        return Err(invalid("slots", "a formation needs at least one slot"));
    }
    if req.slots.len() > MAX_FOLLOWERS {
        return Err(invalid(
            "slots",
            format!(
                "{} slots exceed the limit of {MAX_FOLLOWERS}",
                req.slots.len()
            ),
        ));
    }
    for (i, slot) in req.slots.iter().enumerate() {
        for (c, x) in slot.iter().enumerate() {
            if !x.is_finite() {
                return Err(invalid(&format!("slots[{i}][{c}]"), "must be finite"));
            }
        }
    }
    let handle = session(&state, id)?;
    let outcome = handle.assignment(req.slots, req.apply).await?;
    Ok(ApiJson(AssignmentResponse {
        assignment: outcome.assignment,
        applied: outcome.applied,
    }))
}

/// `GET /v1/presets`: the built-in presets with a line each.
pub async fn list_presets() -> ApiJson<PresetListResponse> {
    ApiJson(PresetListResponse {
        presets: scenario::PRESETS
            .iter()
            .map(|name| PresetInfo {
                name,
                description: preset_description(name).unwrap_or(""),
            })
            .collect(),
    })
}

/// `GET /v1/presets/{name}`: `{"scenario": ...}`, which `POST /v1/sessions` takes as is.
pub async fn get_preset(Path(name): Path<String>) -> Result<ApiJson<PresetResponse>, ApiError> {
    scenario::preset(&name)
        .map(|scenario| ApiJson(PresetResponse { scenario }))
        .ok_or_else(|| {
            let shown: String = name.chars().take(64).collect();
            ApiError::new(
                ErrorCode::NotFound,
                format!(
                    "no preset {shown:?} (known: {})",
                    scenario::PRESETS.join(", ")
                ),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::extract::parse;

    #[test]
    fn every_preset_has_a_description() {
        for name in scenario::PRESETS {
            assert!(preset_description(name).is_some(), "{name}");
        }
    }

    #[test]
    fn modes_and_actions_reject_unknown_fields_even_without_payload() {
        assert_eq!(
            parse::<ModeRequest>(br#"{"kind": "fast"}"#).unwrap(),
            ModeRequest::Fast {}
        );
        assert_eq!(
            parse::<ModeRequest>(br#"{"kind": "realtime"}"#).unwrap(),
            ModeRequest::Realtime { speed: 1.0 }
        );
        assert!(parse::<ModeRequest>(br#"{"kind": "fast", "speed": 2}"#).is_err());
        assert!(parse::<ControlAction>(br#"{"action": "start", "steps": 2}"#).is_err());
        assert_eq!(
            parse::<ControlAction>(br#"{"action": "step"}"#).unwrap(),
            ControlAction::Step { steps: 1 }
        );
    }

    #[test]
    fn create_rejects_null_for_optional_fields() {
        let e =
            parse::<CreateSessionRequest>(br#"{"preset": "paper", "scenario": null}"#).unwrap_err();
        assert_eq!(e.code(), ErrorCode::InvalidInput);
        assert!(
            parse::<CreateSessionRequest>(br#"{"preset": "paper", "autostart": false}"#).is_ok()
        );
    }

    #[test]
    fn inject_takes_an_optional_at_beside_the_event() {
        let r: InjectRequest = parse(br#"{"kind": "comm_loss", "vehicle": 2, "at": 3.5}"#).unwrap();
        assert_eq!(r.at, Some(3.5));
        assert_eq!(r.event, Event::CommLoss { vehicle: 2 });
        let r: InjectRequest = parse(br#"{"kind": "clear_fault", "vehicle": 1}"#).unwrap();
        assert_eq!(r.at, None);
        let e =
            parse::<InjectRequest>(br#"{"kind": "comm_loss", "vehicle": 2, "x": 1}"#).unwrap_err();
        assert!(e.message().contains("unknown field"), "{}", e.message());
        assert!(
            parse::<InjectRequest>(br#"{"kind": "comm_loss", "vehicle": 2, "at": null}"#).is_err()
        );
        let e = parse::<InjectRequest>(br#"{"kind": "recompute_topology", "x": 1}"#).unwrap_err();
        assert!(e.message().contains("unknown field `x`"), "{}", e.message());
        let r: InjectRequest = parse(br#"{"kind": "recompute_topology", "at": 2}"#).unwrap();
        assert_eq!(r.event, Event::RecomputeTopology {});
    }
}

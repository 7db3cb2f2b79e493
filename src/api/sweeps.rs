//! The sweep routes: submit a sweep spec, list and inspect sweeps, page through their runs
//! (JSON, or the CLI's `runs.csv` or `runs.parquet`), read the report and the figures, cancel.
//! The spec is decoded here and handed to `crate::sweep` (expansion, validation) and the sweep
//! registry (limits, the pool); nothing about sweeps is decided in this module.

use std::collections::BTreeMap;
use std::sync::Arc;

use axum::extract::{FromRequestParts, Path, State};
use axum::http::request::Parts;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use uuid::Uuid;

use super::error::{ApiError, ErrorCode};
use super::extract::{ApiJson, ApiQuery};
use super::state::AppState;
use super::ws::ensure_ready;
use crate::session::{Sweep, SweepError, SweepInfo};
use crate::sweep::record::{Metrics, RunRecord};
use crate::sweep::{Plan, SweepSpec};

/// One sweep.
#[derive(Debug, Serialize)]
pub struct SweepResponse {
    /// The sweep.
    pub sweep: SweepInfo,
}

/// Every sweep.
#[derive(Debug, Serialize)]
pub struct SweepListResponse {
    /// The sweeps, in creation order.
    pub sweeps: Vec<SweepInfo>,
}

/// One finished run, as a row of `runs.csv` with its wall time.
#[derive(Debug, Serialize)]
pub struct RunRow {
    /// Run index.
    pub index: u64,
    /// Point index.
    pub point: u64,
    /// Seed.
    pub seed: u64,
    /// Controller label.
    pub controller: String,
    /// The swept parameters' values, by pointer.
    pub parameters: BTreeMap<String, Value>,
    /// `held`, `violated`, `unsettled` or `failed`.
    pub outcome: String,
    /// Why, for every outcome but `held`.
    pub reason: Option<String>,
    /// The numbers a sweep compares.
    pub metrics: Metrics,
    /// Wall time of the run, s.
    pub wall_time_s: f64,
}

/// A page of a sweep's finished runs.
#[derive(Debug, Serialize)]
pub struct SweepRunsResponse {
    /// The runs, in run order.
    pub runs: Vec<RunRow>,
    /// Where the next page starts (`from`), or null when no finished run lies beyond.
    pub next: Option<u64>,
    /// Runs finished so far.
    pub done: u64,
    /// Runs in the sweep.
    pub total: u64,
}

/// One figure of a sweep.
#[derive(Debug, Serialize)]
pub struct FigureEntry {
    /// File name, as under `figures/` of `sweep run`'s directory.
    pub name: String,
    /// What it shows.
    pub title: String,
    /// Where to get it (`image/svg+xml`).
    pub url: String,
}

/// A sweep's figures.
#[derive(Debug, Serialize)]
pub struct SweepFiguresResponse {
    /// Every figure the sweep has, in a fixed order.
    pub figures: Vec<FigureEntry>,
    /// Runs the figures are drawn from (those finished so far).
    pub done: u64,
    /// Runs in the sweep: the figures are final once `done` equals it.
    pub total: u64,
}

/// Format of `GET /v1/sweeps/{id}/runs`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunsFormat {
    /// `{"runs": [...], ...}`.
    #[default]
    Json,
    /// The CLI's `runs.csv`.
    Csv,
    /// The CLI's `runs.parquet`.
    Parquet,
}

/// Query of `GET /v1/sweeps/{id}/runs`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunsQuery {
    /// `json` (default), `csv` or `parquet`.
    pub format: Option<RunsFormat>,
    /// First run index (default 0).
    pub from: Option<u64>,
    /// Most runs to return (default all).
    pub limit: Option<u64>,
}

/// Format of `GET /v1/sweeps/{id}/report`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReportFormat {
    /// `report.json`.
    #[default]
    Json,
    /// `report.md`.
    Md,
}

/// Query of `GET /v1/sweeps/{id}/report`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportQuery {
    /// `json` (default) or `md`.
    pub format: Option<ReportFormat>,
}

impl From<SweepError> for ApiError {
    fn from(e: SweepError) -> Self {
        match e {
            SweepError::Invalid(m) => ApiError::new(ErrorCode::InvalidInput, m),
            SweepError::LimitReached(m) => ApiError::new(ErrorCode::TooManyRequests, m),
            SweepError::NotFound => ApiError::new(ErrorCode::NotFound, "no such sweep"),
        }
    }
}

/// Where a sweep lives.
pub fn sweep_location(id: Uuid) -> String {
    format!("/v1/sweeps/{id}")
}

/// The sweep named by the route's `{id}` (404 `not_found` otherwise).
pub struct PathSweep(pub Arc<Sweep>);

impl FromRequestParts<AppState> for PathSweep {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        let id = crate::api::extract::path_uuid(parts, state, "sweep", ErrorCode::NotFound).await?;
        state
            .sweeps()
            .get(id)
            .map(PathSweep)
            .ok_or_else(|| ApiError::new(ErrorCode::NotFound, format!("no sweep {id}")))
    }
}

/// The sweep and the figure name of `/v1/sweeps/{id}/figures/{name}` (404 `not_found` for
/// an unknown sweep).
pub struct PathSweepFigure(pub Arc<Sweep>, pub String);

impl FromRequestParts<AppState> for PathSweepFigure {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        let Path((raw, name)) = Path::<(String, String)>::from_request_parts(parts, state)
            .await
            .map_err(|e| ApiError::new(ErrorCode::BadRequest, e.body_text()))?;
        let id = crate::api::extract::parse_uuid(&raw, "sweep", ErrorCode::NotFound)?;
        let sweep = state
            .sweeps()
            .get(id)
            .ok_or_else(|| ApiError::new(ErrorCode::NotFound, format!("no sweep {id}")))?;
        Ok(PathSweepFigure(sweep, name))
    }
}

/// `POST /v1/sweeps`: every run expanded and validated, then queued; 201, `Location` and
/// the sweep.
pub async fn create_sweep(
    State(state): State<AppState>,
    ApiJson(spec): ApiJson<SweepSpec>,
) -> Result<Response, ApiError> {
    ensure_ready(&state)?;
    // Cheap refusal first: no expansion for a sweep that could not be queued anyway.
    state.sweeps().check_room()?;
    let sweeps = state.sweeps().clone();
    let plan = super::state::on_solve_pool(&state, move || {
        sweeps.check_spec(&spec)?;
        let plan = Plan::new(spec).map_err(|m| ApiError::new(ErrorCode::InvalidInput, m))?;
        sweeps.check(&plan)?;
        Ok(plan)
    })
    .await?;
    let (_, info) = state.sweeps().create(plan)?;
    tracing::info!(sweep.id = %info.id, sweep.runs = info.runs.total, "sweep created");
    let location = HeaderValue::from_str(&sweep_location(info.id))
        .map_err(|e| ApiError::internal(format!("location header: {e}")))?;
    let mut response =
        (StatusCode::CREATED, ApiJson(SweepResponse { sweep: info })).into_response();
    response.headers_mut().insert(header::LOCATION, location);
    Ok(response)
}

/// `GET /v1/sweeps`: every sweep, in creation order.
pub async fn list_sweeps(State(state): State<AppState>) -> ApiJson<SweepListResponse> {
    ApiJson(SweepListResponse {
        sweeps: state.sweeps().list(),
    })
}

/// `GET /v1/sweeps/{id}`: state, run counts, ETA.
pub async fn get_sweep(PathSweep(sweep): PathSweep) -> ApiJson<SweepResponse> {
    ApiJson(SweepResponse {
        sweep: sweep.info(),
    })
}

/// `DELETE /v1/sweeps/{id}`: cancels a queued or running sweep (it stays, `cancelled`);
/// forgets a finished one. 204.
pub async fn delete_sweep(
    State(state): State<AppState>,
    PathSweep(sweep): PathSweep,
) -> Result<StatusCode, ApiError> {
    state.sweeps().delete(sweep.id())?;
    Ok(StatusCode::NO_CONTENT)
}

fn row(plan: &Plan, r: RunRecord) -> RunRow {
    RunRow {
        index: r.index,
        point: r.point,
        seed: r.seed,
        controller: r.controller,
        parameters: plan
            .pointers()
            .iter()
            .map(|p| p.to_string())
            .zip(r.values)
            .collect(),
        outcome: r.outcome,
        reason: r.reason,
        metrics: r.metrics,
        wall_time_s: r.wall_time_s,
    }
}

/// `GET /v1/sweeps/{id}/runs?format=&from=&limit=`: the finished runs from run `from`, in
/// run order; `csv` is `runs.csv` and `parquet` `runs.parquet` (the whole sweep's, byte for
/// byte, once it is done).
pub async fn get_sweep_runs(
    State(state): State<AppState>,
    PathSweep(sweep): PathSweep,
    ApiQuery(q): ApiQuery<RunsQuery>,
) -> Result<Response, ApiError> {
    if q.limit == Some(0) {
        return Err(ApiError::new(
            ErrorCode::BadRequest,
            "query parameter limit: must be at least 1",
        ));
    }
    let (records, next) = sweep.records(q.from.unwrap_or(0), q.limit.unwrap_or(u64::MAX));
    let plan = sweep.plan();
    match q.format.unwrap_or_default() {
        RunsFormat::Csv => {
            let csv = crate::sweep::record::runs_csv(plan, &records);
            Ok((
                [(
                    header::CONTENT_TYPE,
                    HeaderValue::from_static("text/csv; charset=utf-8"),
                )],
                csv,
            )
                .into_response())
        }
        RunsFormat::Parquet => {
            // Encoding and compressing every column is CPU work in proportion to the runs.
            let bytes = super::state::on_solve_pool(&state, move || {
                crate::sweep::parquet::runs_parquet(sweep.plan(), &records)
                    .map_err(|e| ApiError::internal(format!("encoding runs.parquet: {e}")))
            })
            .await?;
            Ok((
                [(
                    header::CONTENT_TYPE,
                    HeaderValue::from_static("application/vnd.apache.parquet"),
                )],
                bytes,
            )
                .into_response())
        }
        RunsFormat::Json => {
            let info = sweep.info();
            Ok(ApiJson(SweepRunsResponse {
                runs: records.into_iter().map(|r| row(plan, r)).collect(),
                next,
                done: info.runs.done,
                total: info.runs.total,
            })
            .into_response())
        }
    }
}

/// `GET /v1/sweeps/{id}/report?format=`: `report.json` (or `report.md`) of the runs finished
/// so far; of the whole sweep once it is done.
pub async fn get_sweep_report(
    State(state): State<AppState>,
    PathSweep(sweep): PathSweep,
    ApiQuery(q): ApiQuery<ReportQuery>,
) -> Result<Response, ApiError> {
    let format = q.format.unwrap_or_default();
    let report = super::state::on_solve_pool(&state, move || Ok(sweep.report())).await?;
    Ok(match format {
        // The bytes of the CLI's report.json.
        ReportFormat::Json => (
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            )],
            serde_json::to_string_pretty(&*report).map_err(ApiError::internal)? + "\n",
        )
            .into_response(),
        ReportFormat::Md => (
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("text/markdown; charset=utf-8"),
            )],
            crate::sweep::report::markdown(&report),
        )
            .into_response(),
    })
}

/// `GET /v1/sweeps/{id}/figures`: the names and URLs of the sweep's figures (known from its
/// spec, so listed from the start), and the runs they are drawn from.
pub async fn list_sweep_figures(PathSweep(sweep): PathSweep) -> ApiJson<SweepFiguresResponse> {
    let base = sweep_location(sweep.id());
    let info = sweep.info();
    ApiJson(SweepFiguresResponse {
        figures: sweep
            .figure_list()
            .into_iter()
            .map(|f| FigureEntry {
                url: format!("{base}/figures/{}", f.name),
                name: f.name,
                title: f.title,
            })
            .collect(),
        done: info.runs.done,
        total: info.runs.total,
    })
}

/// `GET /v1/sweeps/{id}/figures/{name}`: the figure's SVG over the runs finished so far; once
/// the sweep is done, the bytes `sweep run` writes to `figures/NAME`.
pub async fn get_sweep_figure(
    State(state): State<AppState>,
    PathSweepFigure(sweep, name): PathSweepFigure,
) -> Result<Response, ApiError> {
    let svg = super::state::on_solve_pool(&state, move || {
        sweep.figure(&name).ok_or_else(|| {
            let names: Vec<String> = sweep.figure_list().into_iter().map(|f| f.name).collect();
            let shown: String = name.chars().take(64).collect();
            ApiError::new(
                ErrorCode::NotFound,
                format!(
                    "no figure {shown:?} in this sweep; its figures are {}",
                    names.join(", ")
                ),
            )
        })
    })
    .await?;
    Ok((
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("image/svg+xml"),
        )],
        svg,
    )
        .into_response())
}

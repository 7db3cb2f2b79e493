//! The standalone graph algorithms over HTTP: `POST /v1/algorithms/prim` and
//! `POST /v1/algorithms/hungarian`, with the same request and response bodies as the
//! `auvswarm prim` / `auvswarm hungarian` commands. Large problems are solved on the
//! blocking pool under a permit, so the runtime's I/O threads never run an O(n^3) solve.

use axum::extract::State;

use super::error::{ApiError, ErrorCode};
use super::extract::ApiJson;
use super::state::AppState;
use crate::algorithms::{
    HungarianRequest, HungarianResponse, PrimRequest, PrimResponse, solve_hungarian, solve_prim,
};
use crate::core::error::SimError;

/// Problems up to this many elementary operations are solved inline: below it a solve
/// takes well under a millisecond, less than a hop to the blocking pool costs in latency.
const INLINE_WORK: u64 = 100_000;

/// `POST /v1/algorithms/prim`: minimum spanning tree from a cost matrix or positions.
pub async fn prim(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<PrimRequest>,
) -> Result<ApiJson<PrimResponse>, ApiError> {
    let n = prim_size(&state, &request)?;
    let work = n.saturating_mul(n);
    let response = solve(&state, work, move || solve_prim(&request)).await?;
    state.metrics().observe_solve("prim", response.solve_ms);
    Ok(ApiJson(response))
}

/// `POST /v1/algorithms/hungarian`: minimum- (or maximum-) cost assignment.
pub async fn hungarian(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<HungarianRequest>,
) -> Result<ApiJson<HungarianResponse>, ApiError> {
    let (rows, cols) = matrix_size(&state, "cost", &request.cost)?;
    // Shortest augmenting paths: O(n^2 m) with n = min(rows, cols).
    let work = rows.min(cols).saturating_mul(rows).saturating_mul(cols);
    let response = solve(&state, work, move || solve_hungarian(&request)).await?;
    state
        .metrics()
        .observe_solve("hungarian", response.solve_ms);
    Ok(ApiJson(response))
}

/// The vertex count of a Prim request, refusing sizes over the limits before any work.
/// Shape errors (both inputs, neither, ragged rows) are left to the solver, which names them.
fn prim_size(state: &AppState, request: &PrimRequest) -> Result<u64, ApiError> {
    let config = state.config();
    if let Some(positions) = &request.positions {
        if positions.len() > config.max_points {
            return Err(ApiError::new(
                ErrorCode::MatrixTooLarge,
                format!(
                    "positions has {} points; the limit is {}",
                    positions.len(),
                    config.max_points
                ),
            ));
        }
        return Ok(positions.len() as u64);
    }
    match &request.cost {
        Some(cost) => Ok(matrix_size(state, "cost", cost)?.0),
        None => Ok(0),
    }
}

/// (rows, longest row) of a matrix, refusing either over `max_matrix_dim`.
fn matrix_size(
    state: &AppState,
    field: &str,
    m: &[Vec<Option<f64>>],
) -> Result<(u64, u64), ApiError> {
    let limit = state.config().max_matrix_dim;
    let cols = m.iter().map(Vec::len).max().unwrap_or(0);
    if m.len() > limit || cols > limit {
        return Err(ApiError::new(
            ErrorCode::MatrixTooLarge,
            format!(
                "{field} is {} x {cols}; the limit is {limit} rows and {limit} columns",
                m.len()
            ),
        ));
    }
    Ok((m.len() as u64, cols as u64))
}

/// Runs `f` inline when small, else on the blocking pool once a permit is free.
async fn solve<T, F>(state: &AppState, work: u64, f: F) -> Result<T, ApiError>
where
    T: Send + 'static,
    F: FnOnce() -> Result<T, SimError> + Send + 'static,
{
    if work <= INLINE_WORK {
        return f().map_err(ApiError::from);
    }
    super::state::on_solve_pool(state, move || f().map_err(ApiError::from)).await
}

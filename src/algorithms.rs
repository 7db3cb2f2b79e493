//! Request and response bodies of the standalone Prim and Hungarian solvers, shared by the
//! command line and the HTTP endpoints, plus the solver timing they report.
//!
//! This module sits above `core`: it owns the wall clock (`solve_ms`, the time of the
//! algorithm alone: parsing, validation and the Hungarian's copy of the input into its
//! solver layout are excluded, so users can compare solvers), the size limits a service needs,
//! and the mapping of JSON parse errors to [`SimError::Invalid`] with a location.

use std::time::Instant;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::core::error::SimError;
use crate::core::graph::{hungarian, prim};

/// Largest accepted side of a cost matrix (Prim vertices, Hungarian rows or columns).
///
/// A 4096×4096 matrix is already some 200 MB of JSON; larger problems belong in the library.
pub const MAX_MATRIX_DIM: usize = 4096;

/// Largest accepted number of positions for Prim (about 2·10⁸ distance evaluations).
pub const MAX_POSITIONS: usize = 20_000;

/// `POST` body of the Prim solver: exactly one of `cost` and `positions`, optional `root`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrimRequest {
    /// Symmetric n×n link costs; `null` marks a missing link.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost: Option<Vec<Vec<Option<f64>>>>,
    /// Vertex positions `[x, y, z]`, m; edge weights are Euclidean distances.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub positions: Option<Vec<[f64; 3]>>,
    /// Root vertex of the tree (the leader); 0 when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root: Option<usize>,
}

/// One tree edge in a response: parent `from`, child `to`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EdgeDto {
    /// Parent vertex.
    pub from: usize,
    /// Child vertex.
    pub to: usize,
    /// Edge weight.
    pub weight: f64,
}

/// Response of the Prim solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrimResponse {
    /// Parent of each vertex; `null` for the root.
    pub parent: Vec<Option<usize>>,
    /// Tree edges in the order Prim adds them.
    pub edges: Vec<EdgeDto>,
    /// Sum of the edge weights.
    pub total: f64,
    /// Wall time of the algorithm alone (parsing and validation excluded), ms.
    pub solve_ms: f64,
}

/// `POST` body of the Hungarian solver.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HungarianRequest {
    /// Rows × columns costs; `null` marks a forbidden pair.
    pub cost: Vec<Vec<Option<f64>>>,
    /// Maximize the total instead of minimizing it.
    #[serde(default)]
    pub maximize: bool,
}

/// Response of the Hungarian solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HungarianResponse {
    /// Column assigned to each row; `null` for rows left over when rows outnumber columns.
    pub assignment: Vec<Option<usize>>,
    /// Sum of the assigned costs.
    pub total: f64,
    /// Wall time of the algorithm alone (parsing, validation and the copy into the
    /// solver's layout excluded), ms.
    pub solve_ms: f64,
}

/// Validates a Prim request, solves it and times the solve.
pub fn solve_prim(req: &PrimRequest) -> Result<PrimResponse, SimError> {
    let root = req.root.unwrap_or(0);
    let (mst, solve_ms) = match (&req.cost, &req.positions) {
        (Some(cost), None) => {
            check_dim("cost", "rows", cost.len())?;
            prim::validate_matrix(cost, root)?;
            timed(|| prim::prim_matrix_unchecked(cost, root))
        }
        (None, Some(positions)) => {
            if positions.len() > MAX_POSITIONS {
                return Err(SimError::invalid(
                    "positions",
                    format!(
                        "{} positions exceed the limit of {MAX_POSITIONS}",
                        positions.len()
                    ),
                ));
            }
            prim::validate_positions(positions, root)?;
            timed(|| prim::prim_positions_unchecked(positions, root))
        }
        (Some(_), Some(_)) => {
            return Err(SimError::invalid(
                "request",
                "give either `cost` or `positions`, not both",
            ));
        }
        (None, None) => {
            return Err(SimError::invalid(
                "request",
                "missing `cost` or `positions`",
            ));
        }
    };
    let mst = mst?;
    Ok(PrimResponse {
        parent: mst.parent,
        edges: mst
            .edges
            .iter()
            .map(|e| EdgeDto {
                from: e.from,
                to: e.to,
                weight: e.weight,
            })
            .collect(),
        total: mst.total,
        solve_ms,
    })
}

/// Validates a Hungarian request, solves it and times the solve.
pub fn solve_hungarian(req: &HungarianRequest) -> Result<HungarianResponse, SimError> {
    check_dim("cost", "rows", req.cost.len())?;
    if let Some(first) = req.cost.first() {
        check_dim("cost", "columns", first.len())?;
    }
    let problem = hungarian::Problem::new(&req.cost, req.maximize)?;
    let (assignment, solve_ms) = timed(|| problem.solve());
    let assignment = assignment?;
    Ok(HungarianResponse {
        assignment: assignment.row_to_col,
        total: assignment.total,
        solve_ms,
    })
}

/// Parses a JSON request body; errors become [`SimError::Invalid`] at the JSON path of the
/// offending value (`cost[1][2]`, or `request` for the document as a whole), with the
/// line and column in the message.
pub fn parse_json<T: DeserializeOwned>(text: &str) -> Result<T, SimError> {
    serde_json::from_str(text).map_err(|err| {
        let (line, column) = (err.line(), err.column());
        let full = err.to_string();
        let suffix = format!(" at line {line} column {column}");
        let message = full.strip_suffix(&suffix).unwrap_or(&full);
        let path = json_path_at(text, line, column);
        let field = if path.is_empty() {
            "request".to_owned()
        } else {
            path
        };
        SimError::invalid(field, format!("{message} (line {line}, column {column})"))
    })
}

fn check_dim(field: &str, what: &str, count: usize) -> Result<(), SimError> {
    if count > MAX_MATRIX_DIM {
        return Err(SimError::invalid(
            field,
            format!("{count} {what} exceed the limit of {MAX_MATRIX_DIM}"),
        ));
    }
    Ok(())
}

/// Runs `solve` and returns its result with its wall time in milliseconds, rounded to the
/// nanosecond so responses do not carry binary-to-decimal noise.
fn timed<T>(solve: impl FnOnce() -> T) -> (T, f64) {
    let start = Instant::now();
    let result = solve();
    let nanos = start.elapsed().as_nanos() as f64;
    (result, nanos / 1e6)
}

/// One open container while scanning JSON text.
enum Frame {
    /// An array and the index of its current element.
    Array(usize),
    /// An object, the key of its current member, and whether a key comes next.
    Object(Option<String>, bool),
}

/// The path (`cost[1][2]`, `root`) of the value at `line`/`column` (serde_json's 1-based
/// line, 0-based byte column) in `text`; empty at the top level.
///
/// serde_json reports only where a parse failed; this lexes the text up to that point,
/// tracking open containers, to say which value it was. The text before an error position
/// is valid JSON, so the scanner needs only brackets, commas, colons and strings.
fn json_path_at(text: &str, line: usize, column: usize) -> String {
    let bytes = text.as_bytes();
    let line_start = if line <= 1 {
        0
    } else {
        bytes
            .iter()
            .enumerate()
            .filter(|&(_, &b)| b == b'\n')
            .nth(line - 2)
            .map_or(bytes.len(), |(at, _)| at + 1)
    };
    let end = (line_start + column).min(bytes.len());
    let mut stack: Vec<Frame> = Vec::new();
    let mut at = 0;
    while at < end {
        match bytes[at] {
            b'[' => stack.push(Frame::Array(0)),
            b'{' => stack.push(Frame::Object(None, true)),
            b']' | b'}' => {
                stack.pop();
            }
            b',' => match stack.last_mut() {
                Some(Frame::Array(index)) => *index += 1,
                Some(Frame::Object(key, expect_key)) => {
                    *key = None;
                    *expect_key = true;
                }
                None => {}
            },
            b':' => {
                if let Some(Frame::Object(_, expect_key)) = stack.last_mut() {
                    *expect_key = false;
                }
            }
            b'"' => {
                let start = at + 1;
                at = start;
                while at < bytes.len() && bytes[at] != b'"' {
                    at += if bytes[at] == b'\\' { 2 } else { 1 };
                }
                if let Some(Frame::Object(key, true)) = stack.last_mut() {
                    *key = Some(text[start..at.min(bytes.len())].to_owned());
                }
            }
            _ => {}
        }
        at += 1;
    }
    let mut path = String::new();
    // Requests are objects; inside any other document there is no field to name.
    if !matches!(stack.first(), Some(Frame::Object(..))) {
        return path;
    }
    for frame in &stack {
        match frame {
            Frame::Array(index) => path.push_str(&format!("[{index}]")),
            Frame::Object(Some(key), _) => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(key);
            }
            Frame::Object(None, _) => break,
        }
    }
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(text: &str) -> String {
        match parse_json::<PrimRequest>(text) {
            Err(SimError::Invalid { field, .. }) => field,
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn parse_errors_name_the_value() {
        assert_eq!(field_of(r#"{"cost": [[0, 1], [1, "x"]]}"#), "cost[1][1]");
        assert_eq!(
            field_of("{\n  \"positions\": [[1, 2, 3],\n [4, 5]]\n}"),
            "positions[1]"
        );
        assert_eq!(field_of(r#"{"root": -1, "cost": [[0]]}"#), "root");
        assert_eq!(field_of(r#"{"cost": [[0]], "rooot": 1}"#), "rooot");
        assert_eq!(field_of(r#"{"cost": [[0, 1e999]]}"#), "cost[0][1]");
        assert_eq!(field_of(r#"{"cost": [[0, 1], [1, 0]"#), "cost[1]");
        assert_eq!(field_of(""), "request");
        assert_eq!(field_of("[1]"), "request");
    }

    #[test]
    fn keys_with_escapes_and_brackets_do_not_confuse_the_scanner() {
        assert_eq!(field_of(r#"{"a\"[": 1}"#), r#"a\"["#);
    }

    #[test]
    fn timing_is_reported() {
        let req = PrimRequest {
            positions: Some(vec![[0.0; 3], [1.0, 0.0, 0.0]]),
            ..PrimRequest::default()
        };
        let resp = solve_prim(&req).unwrap();
        assert!(resp.solve_ms >= 0.0);
        assert_eq!(resp.total, 1.0);
    }
}

//! Exact minimum-cost assignment (paper Algorithm 2, MODEL.md §6), square or rectangular.
//!
//! The paper describes the textbook Hungarian method (reduce, cover zeros, adjust). We solve
//! the same problem with the shortest-augmenting-path family, which is exact and much
//! faster: Jonker–Volgenant's initialisation (column reduction, reduction transfer and two
//! passes of augmenting row reduction) followed by Dijkstra-style augmentations in the form
//! of Crouse (2016), the variant behind `scipy.optimize.linear_sum_assignment`.
//!
//! * Rectangular problems are transposed internally so that rows ≤ columns; every row is
//!   then matched. For rectangular problems the column duals of unmatched columns must stay
//!   zero (LP complementary slackness), so the column-reduction step, which would make them
//!   non-zero, is used only for square problems.
//! * `maximize` negates the costs; forbidden pairs (`None`) are `+∞` internally. A
//!   Dijkstra search that runs out of finite edges proves infeasibility (Hall's condition
//!   fails for the rows it reached), so an infeasible problem is an error, never a hang.
//! * All work arrays are allocated once per solve; an augmentation allocates nothing.
//! * Deterministic: every scan runs in a fixed index order and every tie has a fixed rule
//!   (the lowest index; in a search an unmatched column wins a tie, as it ends the search),
//!   so equal inputs give equal outputs.
//!
//! About 620 lines before its tests, on purpose: the initialisation and the augmentations
//! share the work arrays and the dual invariants above, which read best next to each other.
//!
//! Cost O(n²m) in the worst case for n rows ≤ m columns, far less on typical inputs.

use super::{MAX_MAGNITUDE, check_value, counted};
use crate::core::error::SimError;

/// The optimal assignment: one column (or none) per row of the input, and its cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// `row_to_col[i]`: the column assigned to row `i`; `None` only when rows outnumber columns.
    pub row_to_col: Vec<Option<usize>>,
    /// Sum of the input costs of the assigned pairs (not negated when maximizing).
    pub total: f64,
}

/// Solves the assignment problem on `cost` (rows × columns, `None` = forbidden pair).
///
/// Matches min(rows, columns) pairs, minimizing the total cost (maximizing it when
/// `maximize`). Errors: empty or ragged matrix, NaN, infinite or oversized cost
/// ([`SimError::Invalid`], naming row and column), and no complete assignment because of
/// forbidden pairs ([`SimError::Infeasible`], naming the rows and columns that conflict).
pub fn hungarian(cost: &[Vec<Option<f64>>], maximize: bool) -> Result<Assignment, SimError> {
    Problem::new(cost, maximize)?.solve()
}

/// A validated problem in the solver's orientation (rows ≤ columns, minimization, `+∞` forbidden).
pub(crate) struct Problem<'a> {
    cost: &'a [Vec<Option<f64>>],
    /// Whether internal rows are the input's columns.
    transposed: bool,
    /// Internal row count (the smaller side).
    n: usize,
    /// Internal column count.
    m: usize,
    /// Internal costs, row-major n×m.
    c: Vec<f64>,
}

/// Marks "no row" / "no column" in the solver's index arrays.
const NONE: usize = usize::MAX;

/// The `cols × rows` transpose of a row-major `rows × cols` matrix, in cache-sized tiles.
fn transpose(a: &[f64], rows: usize, cols: usize) -> Vec<f64> {
    const TILE: usize = 32;
    let mut t = vec![0.0; a.len()];
    for i0 in (0..rows).step_by(TILE) {
        for j0 in (0..cols).step_by(TILE) {
            for i in i0..(i0 + TILE).min(rows) {
                for j in j0..(j0 + TILE).min(cols) {
                    t[j * rows + i] = a[i * cols + j];
                }
            }
        }
    }
    t
}

impl<'a> Problem<'a> {
    /// Validates `cost` and lays it out for the solver; everything but the solve itself.
    pub(crate) fn new(cost: &'a [Vec<Option<f64>>], maximize: bool) -> Result<Self, SimError> {
        let rows = cost.len();
        if rows == 0 {
            return Err(SimError::invalid(
                "cost",
                "the matrix is empty (give one row per agent)",
            ));
        }
        let cols = cost[0].len();
        if cols == 0 {
            return Err(SimError::invalid(
                "cost",
                format!("the matrix has {rows} rows but no columns"),
            ));
        }
        if let Some((i, row)) = cost.iter().enumerate().find(|(_, r)| r.len() != cols) {
            return Err(SimError::invalid(
                "cost",
                format!("row {i} has {} entries, expected {cols}", row.len()),
            ));
        }
        let transposed = rows > cols;
        let sign = if maximize { -1.0 } else { 1.0 };
        // One tight pass per row converts it; validity is accumulated and only a row that
        // fails is searched again for the entry to report.
        let mut c = Vec::with_capacity(rows * cols);
        for (i, row) in cost.iter().enumerate() {
            let mut ok = true;
            c.extend(row.iter().map(|entry| match *entry {
                // One comparison accepts every ordinary cost (it fails for NaN and ±inf).
                Some(x) => {
                    ok &= x.abs() <= MAX_MAGNITUDE;
                    sign * x
                }
                None => f64::INFINITY,
            }));
            if !ok {
                let (j, message) = row
                    .iter()
                    .enumerate()
                    .find_map(|(j, e)| {
                        e.and_then(|x| check_value(x, "cost", false).err().map(|m| (j, m)))
                    })
                    .unwrap_or_default();
                return Err(SimError::invalid(format!("cost[{i}][{j}]"), message));
            }
        }
        let (n, m, c) = if transposed {
            (cols, rows, transpose(&c, rows, cols))
        } else {
            (rows, cols, c)
        };
        let problem = Problem {
            cost,
            transposed,
            n,
            m,
            c,
        };
        // Every line of the smaller side needs an allowed cell, and in a square problem
        // every line of both; saying so up front is the plainest message for that case
        // (and column reduction needs a finite minimum in every column).
        let (line, other) = problem.names();
        let internal_rows = problem.c.chunks_exact(m);
        if let Some(r) = internal_rows
            .clone()
            .position(|r| r.iter().all(|x| x.is_infinite()))
        {
            return Err(SimError::Infeasible(format!(
                "no complete assignment exists: {line} {r} has no allowed {other} (every entry is null)"
            )));
        }
        if n == m {
            let mut allowed = vec![false; m];
            for r in internal_rows {
                for (ok, &x) in allowed.iter_mut().zip(r) {
                    *ok |= x < f64::INFINITY;
                }
            }
            if let Some(k) = allowed.iter().position(|&ok| !ok) {
                return Err(SimError::Infeasible(format!(
                    "no complete assignment exists: {other} {k} has no allowed {line} (every entry is null)"
                )));
            }
        }
        Ok(problem)
    }

    /// What internal rows and columns are called in the input: ("row", "column") or swapped.
    fn names(&self) -> (&'static str, &'static str) {
        if self.transposed {
            ("column", "row")
        } else {
            ("row", "column")
        }
    }

    /// Runs the solver and maps its matching back to the input's orientation.
    pub(crate) fn solve(&self) -> Result<Assignment, SimError> {
        let mut lap = Lap::new(&self.c, self.n, self.m);
        lap.run().map_err(|conflict| self.infeasible(conflict))?;
        let rows = self.cost.len();
        let mut row_to_col = vec![None; rows];
        for (r, &k) in lap.col4row.iter().enumerate() {
            if self.transposed {
                row_to_col[k] = Some(r);
            } else {
                row_to_col[r] = Some(k);
            }
        }
        let total = row_to_col
            .iter()
            .enumerate()
            .filter_map(|(i, j)| j.and_then(|j| self.cost[i][j]))
            .sum();
        Ok(Assignment { row_to_col, total })
    }

    fn infeasible(&self, conflict: Conflict) -> SimError {
        let (line, other) = self.names();
        let (mut lines, mut others) = (conflict.rows, conflict.cols);
        lines.sort_unstable();
        others.sort_unstable();
        let plural = |word: &str, count: usize| {
            if count == 1 {
                word.to_owned()
            } else {
                format!("{word}s")
            }
        };
        let detail = if others.is_empty() {
            format!("has no allowed {other}")
        } else {
            format!(
                "have allowed cells only in {} ({} {} for {} {})",
                counted(other, &plural(other, 2), &others),
                lines.len(),
                plural(line, lines.len()),
                others.len(),
                plural(other, others.len()),
            )
        };
        SimError::Infeasible(format!(
            "no complete assignment exists: {} {detail}",
            counted(line, &plural(line, 2), &lines)
        ))
    }
}

/// A Hall violator found by a failed search: these rows can use only these columns, and
/// there are fewer columns than rows.
struct Conflict {
    rows: Vec<usize>,
    cols: Vec<usize>,
}

/// Solver state for an n×m problem, n ≤ m.
///
/// Dual feasibility `c[i][j] - u[i] - v[j] >= 0` holds for every matched row and every
/// column, with equality on matched pairs; in a rectangular problem `v[j] <= 0`, and
/// `v[j] = 0` for every unmatched column. A complete matching with such duals is optimal.
struct Lap<'a> {
    c: &'a [f64],
    n: usize,
    m: usize,
    u: Vec<f64>,
    v: Vec<f64>,
    col4row: Vec<usize>,
    row4col: Vec<usize>,
    /// Rows still unmatched, processed in order.
    free: Vec<usize>,
    /// Rows reached by the current search, in the order reached.
    scanned_rows: Vec<usize>,
    /// Search state, indexed by column and rewritten by every scanned row: the search
    /// reads `label`/`pred` and writes `label_next`/`pred_next`, then swaps them, so every
    /// store is unconditional and the pass vectorises. Predecessor rows are kept as `f64`
    /// (exact below 2⁵³) so the whole pass is floating-point arithmetic.
    label: Vec<f64>,
    pred: Vec<f64>,
    label_next: Vec<f64>,
    pred_next: Vec<f64>,
    /// Column duals as the search sees them: `-∞` once a column is scanned, which makes
    /// every later offer to it `+∞`, so no mask is needed to skip it.
    search_v: Vec<f64>,
    /// Final label of each scanned column (its shortest-path distance).
    dist: Vec<f64>,
    /// Columns scanned by the current search, in order.
    scanned_cols: Vec<usize>,
    /// `j`, plus [`MATCHED`] once column `j` is matched: the tie order of the search.
    tie_key: Vec<f64>,
}

/// Augmenting row reduction steps allowed per row of a pass before displaced rows stop
/// being reprocessed at once. Unbounded, rows competing for the same columns can bid the
/// duals down for many rounds (a price war); measured on uniform random problems, about
/// eight steps per row balance this phase against the shortest-path phase it shortens.
const ARR_STEPS_PER_ROW: usize = 8;

impl<'a> Lap<'a> {
    fn new(c: &'a [f64], n: usize, m: usize) -> Self {
        Lap {
            c,
            n,
            m,
            u: vec![0.0; n],
            v: vec![0.0; m],
            col4row: vec![NONE; n],
            row4col: vec![NONE; m],
            free: Vec::with_capacity(n),
            scanned_rows: Vec::with_capacity(n),
            label: vec![f64::INFINITY; m],
            pred: vec![0.0; m],
            label_next: vec![f64::INFINITY; m],
            pred_next: vec![0.0; m],
            search_v: vec![0.0; m],
            dist: vec![0.0; m],
            scanned_cols: Vec::with_capacity(m),
            tie_key: vec![0.0; m],
        }
    }

    fn row(&self, i: usize) -> &'a [f64] {
        &self.c[i * self.m..(i + 1) * self.m]
    }

    fn run(&mut self) -> Result<(), Conflict> {
        if self.n == self.m {
            self.column_reduction();
        } else {
            self.free.extend(0..self.n);
        }
        for _ in 0..2 {
            if self.free.is_empty() {
                break;
            }
            self.augmenting_row_reduction();
        }
        // Matched rows sit at a minimum of their reduced row; make that their dual.
        for i in 0..self.n {
            let j = self.col4row[i];
            if j != NONE {
                self.u[i] = self.row(i)[j] - self.v[j];
            }
        }
        for (j, key) in self.tie_key.iter_mut().enumerate() {
            let offset = if self.row4col[j] == NONE {
                0.0
            } else {
                MATCHED
            };
            *key = j as f64 + offset;
        }
        let free = std::mem::take(&mut self.free);
        for &row in &free {
            self.augment(row)?;
        }
        Ok(())
    }

    /// Jonker–Volgenant column reduction and reduction transfer (square problems only).
    ///
    /// `v[j]` becomes the column minimum; each column offers itself to its minimum row
    /// (last column first, as JV do) and a row takes the first offer. A row matched once
    /// then passes its slack to its column, lowering `v`, which later searches exploit.
    fn column_reduction(&mut self) {
        let (n, m) = (self.n, self.m);
        let mut argmin = vec![0usize; m];
        self.v.fill(f64::INFINITY);
        for i in 0..n {
            let row = self.row(i);
            for ((vj, best), &x) in self.v.iter_mut().zip(argmin.iter_mut()).zip(row) {
                if x < *vj {
                    *vj = x;
                    *best = i;
                }
            }
        }
        let mut unique = vec![true; n];
        for j in (0..m).rev() {
            let i = argmin[j];
            if self.col4row[i] == NONE {
                self.col4row[i] = j;
                self.row4col[j] = i;
            } else {
                unique[i] = false;
            }
        }
        for (i, &once) in unique.iter().enumerate() {
            let j = self.col4row[i];
            if j == NONE {
                self.free.push(i);
            } else if once {
                let row = self.row(i);
                let slack = (0..m)
                    .filter(|&k| k != j)
                    .map(|k| row[k] - self.v[k])
                    .fold(f64::INFINITY, f64::min);
                // A row with a single allowed cell has no finite slack to pass on.
                if slack.is_finite() {
                    self.v[j] -= slack;
                }
            }
        }
    }

    /// One pass of Jonker–Volgenant augmenting row reduction over `self.free`.
    ///
    /// A free row takes the column of its smallest reduced cost `v1`; if the second smallest
    /// `v2` is larger, that column's dual drops by `v2 - v1` so the row stays tight there,
    /// and the row it displaces is reprocessed at once (within the step budget). Rows
    /// displaced otherwise wait for the next pass or the shortest-path phase. Every matched
    /// row stays at a minimum of its reduced row, so dual feasibility is kept throughout;
    /// only matched columns are lowered, so unmatched ones keep `v = 0` in rectangular problems.
    fn augmenting_row_reduction(&mut self) {
        let mut list = std::mem::take(&mut self.free);
        let count = list.len();
        let budget = ARR_STEPS_PER_ROW * count;
        let mut next = Vec::with_capacity(count);
        let mut current = 0;
        let mut steps = 0usize;
        while current < count {
            steps += 1;
            let i = list[current];
            current += 1;
            let row = self.row(i);
            let (mut j1, mut v1, mut j2, mut v2) = (NONE, f64::INFINITY, NONE, f64::INFINITY);
            for (j, (&x, &vj)) in row.iter().zip(&self.v).enumerate() {
                let r = x - vj;
                if r < v2 {
                    if r >= v1 {
                        (v2, j2) = (r, j);
                    } else {
                        (v2, j2, v1, j1) = (v1, j1, r, j);
                    }
                }
            }
            // The row has an allowed cell (checked up front), so `v1` is finite.
            let mut i0 = self.row4col[j1];
            let lowered = self.v[j1] - (v2 - v1);
            // Round-off can swallow a tiny drop; then the row just takes its minimum column.
            let lowers = v2.is_finite() && lowered < self.v[j1];
            let reprocess = lowers && steps < budget;
            if reprocess {
                self.v[j1] = lowered;
            } else if i0 != NONE && j2 != NONE && v2 == v1 {
                // Exact tie: take the other minimum column instead of displacing a row.
                j1 = j2;
                i0 = self.row4col[j2];
            }
            if i0 != NONE {
                self.col4row[i0] = NONE;
                if reprocess {
                    current -= 1;
                    list[current] = i0;
                } else {
                    next.push(i0);
                }
            }
            self.col4row[i] = j1;
            self.row4col[j1] = i;
        }
        self.free = next;
    }

    /// Finds a shortest augmenting path from free row `cur` and flips it (Crouse 2016, alg. 1).
    ///
    /// Each scanned row is relaxed against every column in index order: the cost row is
    /// then read sequentially and the pass vectorises. Scanned columns need no skipping
    /// (see `search_v`); in the typical search only a few percent of the columns are
    /// scanned, so visiting them anyway costs little.
    fn augment(&mut self, cur: usize) -> Result<(), Conflict> {
        self.label.fill(f64::INFINITY);
        self.search_v.copy_from_slice(&self.v);
        self.scanned_rows.clear();
        self.scanned_cols.clear();
        self.u[cur] = 0.0;
        let mut min_val = 0.0;
        let mut i = cur;
        let sink = loop {
            self.scanned_rows.push(i);
            let lowest = self.relax_row(i, min_val);
            if lowest == f64::INFINITY {
                // Every column the reached rows may use is matched to one of them.
                return Err(Conflict {
                    rows: self.scanned_rows.clone(),
                    cols: self.scanned_cols.clone(),
                });
            }
            min_val = lowest;
            let j = self.cheapest_column(lowest);
            self.dist[j] = lowest;
            self.label[j] = f64::INFINITY;
            self.search_v[j] = f64::NEG_INFINITY;
            self.scanned_cols.push(j);
            if self.row4col[j] == NONE {
                break j;
            }
            i = self.row4col[j];
        };
        // Dual update (Crouse eq. 12-13): keeps every reduced cost non-negative and makes
        // the new path tight. Unscanned columns keep their duals.
        self.u[cur] += min_val;
        for &r in &self.scanned_rows[1..] {
            self.u[r] += min_val - self.dist[self.col4row[r]];
        }
        for &j in &self.scanned_cols {
            self.v[j] -= min_val - self.dist[j];
        }
        // The sink is the only column that becomes matched.
        self.tie_key[sink] = sink as f64 + MATCHED;
        let mut j = sink;
        loop {
            let r = self.pred[j] as usize;
            self.row4col[j] = r;
            std::mem::swap(&mut self.col4row[r], &mut j);
            if r == cur {
                break;
            }
        }
        Ok(())
    }

    /// Offers row `i`, reached at distance `min_val`, to every unscanned column; returns the
    /// smallest label left.
    ///
    /// Two passes over fixed-size chunks made only of arithmetic and selects, so that both
    /// vectorise (fused, the compiler falls back to branches): the relaxation, then the
    /// minimum label with one accumulator per lane.
    fn relax_row(&mut self, i: usize, min_val: f64) -> f64 {
        let m = self.m;
        relax_pass(
            min_val - self.u[i],
            i as f64,
            self.row(i),
            &self.search_v[..m],
            &self.label[..m],
            &self.pred[..m],
            &mut self.label_next[..m],
            &mut self.pred_next[..m],
        );
        std::mem::swap(&mut self.label, &mut self.label_next);
        std::mem::swap(&mut self.pred, &mut self.pred_next);
        let (label, label_tail) = self.label[..m].as_chunks::<LANES>();
        let mut lowest = [f64::INFINITY; LANES];
        for l4 in label {
            for lane in 0..LANES {
                lowest[lane] = smaller(l4[lane], lowest[lane]);
            }
        }
        for &l in label_tail {
            lowest[0] = smaller(l, lowest[0]);
        }
        lowest.iter().fold(f64::INFINITY, |a, &b| smaller(a, b))
    }

    /// The column to scan next among those labelled `lowest`: the first unmatched one if
    /// any (it ends the search), else the first. One vectorised pass: the minimum of
    /// `tie_key` over the columns holding `lowest`.
    fn cheapest_column(&self, lowest: f64) -> usize {
        let m = self.m;
        let (label, label_tail) = self.label[..m].as_chunks::<LANES>();
        let (key, key_tail) = self.tie_key[..m].as_chunks::<LANES>();
        let mut best = [f64::INFINITY; LANES];
        for (l4, k4) in label.iter().zip(key) {
            for lane in 0..LANES {
                let candidate = if l4[lane] == lowest {
                    k4[lane]
                } else {
                    f64::INFINITY
                };
                best[lane] = smaller(candidate, best[lane]);
            }
        }
        for (&l, &k) in label_tail.iter().zip(key_tail) {
            let candidate = if l == lowest { k } else { f64::INFINITY };
            best[0] = smaller(candidate, best[0]);
        }
        let best = best.iter().fold(f64::INFINITY, |a, &b| smaller(a, b));
        let index = if best >= MATCHED {
            best - MATCHED
        } else {
            best
        };
        index as usize
    }
}

/// One row's relaxation: `label_next[j] = min(label[j], base + cost[j] - v[j])`, with the
/// predecessor `pred_next[j]` set to `row` where the new value wins.
///
/// A free function so that its slices are distinct arguments the compiler knows cannot
/// overlap (as a method on the solver it could not tell, and kept the loop scalar); kept
/// out of line because inlined it measured slower. The predecessor update is arithmetic,
/// `p + (row - p)·[improves]` (exact on small integers), since a select there compiles to
/// a branch that blocks vectorisation.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn relax_pass(
    base: f64,
    row: f64,
    cost: &[f64],
    v: &[f64],
    label: &[f64],
    pred: &[f64],
    label_next: &mut [f64],
    pred_next: &mut [f64],
) {
    let (cost, cost_tail) = cost.as_chunks::<LANES>();
    let (v, v_tail) = v.as_chunks::<LANES>();
    let (label, label_tail) = label.as_chunks::<LANES>();
    let (pred, pred_tail) = pred.as_chunks::<LANES>();
    let (label_next, label_next_tail) = label_next.as_chunks_mut::<LANES>();
    let (pred_next, pred_next_tail) = pred_next.as_chunks_mut::<LANES>();
    let inputs = cost.iter().zip(v).zip(label).zip(pred);
    let outputs = label_next.iter_mut().zip(pred_next.iter_mut());
    for ((((c4, v4), l4), p4), (ln, pn)) in inputs.zip(outputs) {
        for lane in 0..LANES {
            let r = base + c4[lane] - v4[lane];
            let better = f64::from(u8::from(r < l4[lane]));
            pn[lane] = p4[lane] + (row - p4[lane]) * better;
            ln[lane] = smaller(r, l4[lane]);
        }
    }
    let inputs = cost_tail.iter().zip(v_tail).zip(label_tail).zip(pred_tail);
    let outputs = label_next_tail.iter_mut().zip(pred_next_tail.iter_mut());
    for ((((&c, &vj), &l0), &p0), (ln, pn)) in inputs.zip(outputs) {
        let r = base + c - vj;
        *pn = if r < l0 { row } else { p0 };
        *ln = smaller(r, l0);
    }
}

/// Chunk width of the vectorised search passes (two SSE2 registers of `f64`).
const LANES: usize = 4;

/// Added to a matched column's `tie_key` so that unmatched columns win ties (exact: both
/// the offset and any column index are far below 2⁵³).
const MATCHED: f64 = (1u64 << 40) as f64;

/// `min` for NaN-free inputs, as one instruction (`f64::min` also handles NaN).
#[inline(always)]
fn smaller(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(rows: &[&[f64]]) -> Vec<Vec<Option<f64>>> {
        rows.iter()
            .map(|r| r.iter().map(|&x| Some(x)).collect())
            .collect()
    }

    #[test]
    fn one_by_one() {
        let a = hungarian(&m(&[&[4.0]]), false).unwrap();
        assert_eq!(a.row_to_col, vec![Some(0)]);
        assert_eq!(a.total, 4.0);
    }

    #[test]
    fn textbook_three_by_three() {
        // Classic example: optimum 5 = 1 + 2 + 2 on the anti-diagonal-ish pattern.
        let cost = m(&[&[4.0, 1.0, 3.0], &[2.0, 0.0, 5.0], &[3.0, 2.0, 2.0]]);
        let a = hungarian(&cost, false).unwrap();
        assert_eq!(a.row_to_col, vec![Some(1), Some(0), Some(2)]);
        assert_eq!(a.total, 5.0);
        let b = hungarian(&cost, true).unwrap();
        assert_eq!(b.total, 11.0);
    }

    #[test]
    fn tall_matrix_leaves_rows_unassigned() {
        let cost = m(&[&[1.0], &[0.5], &[2.0]]);
        let a = hungarian(&cost, false).unwrap();
        assert_eq!(a.row_to_col, vec![None, Some(0), None]);
        assert_eq!(a.total, 0.5);
    }
}

//! Prim's minimum spanning tree rooted at a chosen vertex (paper Algorithm 1, MODEL.md §6).
//!
//! Dense O(n²) Prim: every round relaxes the vertices still outside the tree against the
//! vertex just added, then takes the cheapest cut edge. The outside vertices are kept in a
//! compact frontier (swap-removal), so round k touches only n − k of them and the whole run
//! makes n(n − 1)/2 weight evaluations with O(n) extra memory; from positions the distances
//! are computed on the fly and no n×n matrix ever exists.
//!
//! Determinism: each round adds the cut edge that is smallest by (weight, child index,
//! parent index), so equal weights are resolved by lowest index, independently of the
//! frontier's internal order.

use super::{MAX_MAGNITUDE, check_value, counted};
use crate::core::error::SimError;

/// One tree edge: `from` is the parent (already in the tree), `to` the child it attaches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MstEdge {
    /// Parent vertex, already in the tree when the edge is added.
    pub from: usize,
    /// Child vertex attached by this edge.
    pub to: usize,
    /// Edge weight (the matrix entry, or the Euclidean distance for positions).
    pub weight: f64,
}

/// A minimum spanning tree rooted at the requested vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct Mst {
    /// `parent[v]`: the vertex `v` is attached to; `None` for the root.
    pub parent: Vec<Option<usize>>,
    /// The n − 1 edges in the order Prim adds them.
    pub edges: Vec<MstEdge>,
    /// Sum of the edge weights, accumulated in insertion order.
    pub total: f64,
}

/// Minimum spanning tree of a dense symmetric cost matrix, rooted at `root`.
///
/// `cost[i][j] = None` is a missing link. The diagonal is validated but never used. Errors:
/// empty, ragged or non-square matrix, root out of range, NaN, infinite, negative or
/// oversized weight, asymmetry ([`SimError::Invalid`], naming the entry), and vertices the
/// root cannot reach ([`SimError::Infeasible`], naming them).
pub fn prim_matrix(cost: &[Vec<Option<f64>>], root: usize) -> Result<Mst, SimError> {
    validate_matrix(cost, root)?;
    prim_matrix_unchecked(cost, root)
}

/// Minimum spanning tree of the complete graph on 3-D points (Euclidean distances), rooted at `root`.
///
/// Distances are computed on the fly; no n×n matrix is built. Errors: no positions, root out
/// of range, NaN, infinite or oversized coordinate.
pub fn prim_positions(positions: &[[f64; 3]], root: usize) -> Result<Mst, SimError> {
    validate_positions(positions, root)?;
    prim_positions_unchecked(positions, root)
}

/// Checks a cost matrix for [`prim_matrix`]: shape, root, every entry, then symmetry.
pub(crate) fn validate_matrix(cost: &[Vec<Option<f64>>], root: usize) -> Result<(), SimError> {
    let n = cost.len();
    if n == 0 {
        return Err(SimError::invalid(
            "cost",
            "the matrix is empty (give one row per vertex)",
        ));
    }
    if let Some((i, row)) = cost.iter().enumerate().find(|(_, row)| row.len() != n) {
        let m = row.len();
        return Err(if cost.iter().all(|r| r.len() == m) {
            SimError::invalid(
                "cost",
                format!(
                    "the matrix is {n}×{m}, expected a square matrix (one row and one column per vertex)"
                ),
            )
        } else {
            SimError::invalid("cost", format!("row {i} has {m} entries, expected {n}"))
        });
    }
    check_root(root, n)?;
    for (i, row) in cost.iter().enumerate() {
        for (j, entry) in row.iter().enumerate() {
            if let Some(w) = *entry
                // One comparison accepts every ordinary weight (false for NaN, ±inf, < 0).
                && !(0.0..=MAX_MAGNITUDE).contains(&w)
            {
                let message = check_value(w, "weight", true).err().unwrap_or_default();
                return Err(SimError::invalid(format!("cost[{i}][{j}]"), message));
            }
        }
    }
    if !symmetric_by_tiles(cost) {
        // Rare path: rescan in row order so the report names the first asymmetric entry.
        for (i, row) in cost.iter().enumerate() {
            for (j, &entry) in row.iter().enumerate().skip(i + 1) {
                if entry != cost[j][i] {
                    return Err(SimError::invalid(
                        format!("cost[{i}][{j}]"),
                        format!(
                            "{} but cost[{j}][{i}] = {}: the matrix is not symmetric",
                            show(entry),
                            show(cost[j][i])
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Whether `cost` equals its transpose, compared tile by tile so both sides of each
/// comparison stay in cache (a plain column walk touches a new row per entry).
fn symmetric_by_tiles(cost: &[Vec<Option<f64>>]) -> bool {
    const TILE: usize = 32;
    let n = cost.len();
    for i0 in (0..n).step_by(TILE) {
        for j0 in (i0..n).step_by(TILE) {
            for (i, row) in cost.iter().enumerate().take((i0 + TILE).min(n)).skip(i0) {
                for j in j0.max(i + 1)..(j0 + TILE).min(n) {
                    if row[j] != cost[j][i] {
                        return false;
                    }
                }
            }
        }
    }
    true
}

/// Checks the points for [`prim_positions`]: non-empty, root in range, finite coordinates.
pub(crate) fn validate_positions(positions: &[[f64; 3]], root: usize) -> Result<(), SimError> {
    if positions.is_empty() {
        return Err(SimError::invalid(
            "positions",
            "no positions (give one [x, y, z] per vertex)",
        ));
    }
    check_root(root, positions.len())?;
    for (i, point) in positions.iter().enumerate() {
        for (k, &x) in point.iter().enumerate() {
            check_value(x, "coordinate", false)
                .map_err(|message| SimError::invalid(format!("positions[{i}][{k}]"), message))?;
        }
    }
    Ok(())
}

/// [`prim_matrix`] without validation; the caller must have run [`validate_matrix`].
pub(crate) fn prim_matrix_unchecked(
    cost: &[Vec<Option<f64>>],
    root: usize,
) -> Result<Mst, SimError> {
    let scratch = vec![0.0; cost.len() - 1];
    grow(cost.len(), root, MatrixFrontier { cost, scratch })
}

/// [`prim_positions`] without validation; the caller must have run [`validate_positions`].
pub(crate) fn prim_positions_unchecked(
    positions: &[[f64; 3]],
    root: usize,
) -> Result<Mst, SimError> {
    grow(positions.len(), root, PointFrontier::new(positions, root))
}

fn check_root(root: usize, n: usize) -> Result<(), SimError> {
    if root >= n {
        let noun = if n == 1 { "vertex" } else { "vertices" };
        return Err(SimError::invalid(
            "root",
            format!("{root} is out of range for {n} {noun}"),
        ));
    }
    Ok(())
}

fn show(entry: Option<f64>) -> String {
    entry.map_or_else(|| "null".to_owned(), |w| w.to_string())
}

/// The vertices outside the tree, in slots `0..len`, with the best known link of each.
///
/// Vertex and parent indices are also kept as `f64` (exact below 2⁵³): every comparison of
/// the better-link and tie rules is then a floating-point comparison, and the relaxation
/// pass vectorises with plain SSE2 (which has no 64-bit integer comparison).
struct Slots {
    vertex: Vec<usize>,
    vertex_f: Vec<f64>,
    key: Vec<f64>,
    parent_f: Vec<f64>,
    /// Second buffers for `key` and `parent_f`: a relaxation reads one pair and writes the
    /// other, then swaps them. Updated in place, the stores become conditional (an
    /// unchanged slot needs none) and the pass stops vectorising.
    key_next: Vec<f64>,
    parent_next: Vec<f64>,
}

impl Slots {
    fn new(outside: Vec<usize>) -> Self {
        let len = outside.len();
        Slots {
            vertex_f: outside.iter().map(|&u| u as f64).collect(),
            vertex: outside,
            key: vec![f64::INFINITY; len],
            parent_f: vec![f64::INFINITY; len],
            key_next: vec![f64::INFINITY; len],
            parent_next: vec![f64::INFINITY; len],
        }
    }

    fn swap_remove(&mut self, k: usize) {
        self.vertex.swap_remove(k);
        self.vertex_f.swap_remove(k);
        self.key.swap_remove(k);
        self.parent_f.swap_remove(k);
        // Only the length matters: the next relaxation overwrites every slot.
        self.key_next.pop();
        self.parent_next.pop();
    }
}

/// How the weights are obtained: from a matrix row, or from coordinates.
trait Frontier {
    /// Lowers the key of every outside vertex that `v` (just added) offers a better link
    /// to, and returns the smallest key with the lowest vertex holding it.
    fn relax(&mut self, v: usize, slots: &mut Slots) -> (f64, f64);
    /// Mirrors `Slots`' swap-removal of slot `k` in any per-slot data the frontier keeps.
    fn swap_remove(&mut self, k: usize);
    /// Turns a key into the reported edge weight.
    fn weight(&self, key: f64) -> f64;
}

/// Slots per chunk in the relaxation passes; the minima keep one accumulator per lane,
/// which breaks their loop-carried dependency so the passes vectorise.
const LANES: usize = 4;

/// `a < b`, or equal and `ia < ib`: the lexicographic order behind every tie rule here.
/// Non-short-circuit `&` and `|` keep it free of branches, since the outcome is unpredictable.
#[inline(always)]
fn before(a: f64, ia: f64, b: f64, ib: f64) -> bool {
    (a < b) | ((a == b) & (ia < ib))
}

/// Relaxes every slot with the weight `w[slot]` offered by new tree vertex `v`: a link
/// replaces the current one if it is lighter, or as light from a lower-index parent.
/// Returns the smallest key and the lowest vertex holding it.
///
/// Three passes over fixed-size chunks, each made of selects and minima only, so that the
/// compiler vectorises all of them (fused, it falls back to branches): the relaxation, the
/// minimum key, then the lowest vertex among the slots holding that minimum.
fn relax_all(v: usize, slots: &mut Slots, w: &[f64]) -> (f64, f64) {
    let vf = v as f64;
    let len = slots.key.len();
    let (key, key_tail) = slots.key[..len].as_chunks::<LANES>();
    let (parent, parent_tail) = slots.parent_f[..len].as_chunks::<LANES>();
    let (key_next, key_next_tail) = slots.key_next[..len].as_chunks_mut::<LANES>();
    let (parent_next, parent_next_tail) = slots.parent_next[..len].as_chunks_mut::<LANES>();
    let (weight, weight_tail) = w[..len].as_chunks::<LANES>();
    let chunks = key.iter().zip(parent).zip(weight);
    for (((k4, p4), w4), (kn, pn)) in chunks.zip(key_next.iter_mut().zip(parent_next.iter_mut())) {
        for lane in 0..LANES {
            let better = before(w4[lane], vf, k4[lane], p4[lane]);
            pn[lane] = if better { vf } else { p4[lane] };
            kn[lane] = if better { w4[lane] } else { k4[lane] };
        }
    }
    let tail = key_tail.iter().zip(parent_tail).zip(weight_tail);
    for (((&k, &p), &w), (kn, pn)) in tail.zip(key_next_tail.iter_mut().zip(parent_next_tail)) {
        let better = before(w, vf, k, p);
        *pn = if better { vf } else { p };
        *kn = if better { w } else { k };
    }
    std::mem::swap(&mut slots.key, &mut slots.key_next);
    std::mem::swap(&mut slots.parent_f, &mut slots.parent_next);
    let (key, key_tail) = slots.key[..len].as_chunks::<LANES>();
    let mut lowest = [f64::INFINITY; LANES];
    for k4 in key {
        for lane in 0..LANES {
            lowest[lane] = smaller(k4[lane], lowest[lane]);
        }
    }
    for &k in key_tail {
        lowest[0] = smaller(k, lowest[0]);
    }
    let min = lowest.iter().fold(f64::INFINITY, |a, &b| smaller(a, b));
    let (vertex, vertex_tail) = slots.vertex_f[..len].as_chunks::<LANES>();
    let mut first = [f64::INFINITY; LANES];
    let holder = |key: f64, u: f64, first: &mut f64| {
        *first = smaller(if key == min { u } else { f64::INFINITY }, *first);
    };
    for (k4, u4) in key.iter().zip(vertex) {
        for lane in 0..LANES {
            holder(k4[lane], u4[lane], &mut first[lane]);
        }
    }
    for (&k, &u) in key_tail.iter().zip(vertex_tail) {
        holder(k, u, &mut first[0]);
    }
    (min, first.iter().fold(f64::INFINITY, |a, &b| smaller(a, b)))
}

/// `min` for NaN-free inputs, as one instruction (`f64::min` also handles NaN).
#[inline(always)]
fn smaller(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// Weights from a matrix row; `scratch` holds them for [`relax_all`].
struct MatrixFrontier<'a> {
    cost: &'a [Vec<Option<f64>>],
    scratch: Vec<f64>,
}

impl Frontier for MatrixFrontier<'_> {
    #[inline]
    fn relax(&mut self, v: usize, slots: &mut Slots) -> (f64, f64) {
        let row = &self.cost[v];
        let len = slots.vertex.len();
        // A missing link is an infinite weight: it never lowers a key. (On an infinite key
        // it may record a parent, but a vertex is only taken once its key is finite, and
        // the finite link that made it so set the parent.)
        for (w, &u) in self.scratch[..len].iter_mut().zip(&slots.vertex) {
            *w = row[u].unwrap_or(f64::INFINITY);
        }
        relax_all(v, slots, &self.scratch)
    }

    fn swap_remove(&mut self, _k: usize) {}

    fn weight(&self, key: f64) -> f64 {
        key
    }
}

/// Coordinates of the outside vertices stored per slot (structure of arrays), so a round is
/// one contiguous pass; keys are squared distances and only the n − 1 tree edges take a root.
struct PointFrontier<'a> {
    positions: &'a [[f64; 3]],
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// Squared distances from the newest tree vertex, per slot.
    scratch: Vec<f64>,
}

impl<'a> PointFrontier<'a> {
    fn new(positions: &'a [[f64; 3]], root: usize) -> Self {
        let outside = || {
            positions
                .iter()
                .enumerate()
                .filter(move |&(u, _)| u != root)
        };
        PointFrontier {
            positions,
            x: outside().map(|(_, p)| p[0]).collect(),
            y: outside().map(|(_, p)| p[1]).collect(),
            z: outside().map(|(_, p)| p[2]).collect(),
            scratch: vec![0.0; positions.len() - 1],
        }
    }
}

impl Frontier for PointFrontier<'_> {
    #[inline]
    fn relax(&mut self, v: usize, slots: &mut Slots) -> (f64, f64) {
        let [px, py, pz] = self.positions[v];
        let len = slots.key.len();
        let coordinates = self.x[..len].iter().zip(&self.y[..len]).zip(&self.z[..len]);
        for (d2, ((&x, &y), &z)) in self.scratch[..len].iter_mut().zip(coordinates) {
            let (dx, dy, dz) = (x - px, y - py, z - pz);
            *d2 = dx * dx + dy * dy + dz * dz;
        }
        relax_all(v, slots, &self.scratch)
    }

    fn swap_remove(&mut self, k: usize) {
        self.x.swap_remove(k);
        self.y.swap_remove(k);
        self.z.swap_remove(k);
    }

    fn weight(&self, key: f64) -> f64 {
        key.sqrt()
    }
}

/// Prim's loop over `n` vertices from `root`, generic in where the weights come from.
fn grow(n: usize, root: usize, mut frontier: impl Frontier) -> Result<Mst, SimError> {
    let outside: Vec<usize> = (0..n).filter(|&u| u != root).collect();
    // slot_of[u]: the slot holding outside vertex u, kept up to date across swap-removals.
    let mut slot_of = vec![usize::MAX; n];
    for (k, &u) in outside.iter().enumerate() {
        slot_of[u] = k;
    }
    let mut slots = Slots::new(outside);
    let mut parent = vec![None; n];
    let mut edges = Vec::with_capacity(n - 1);
    let mut total = 0.0;
    let mut newest = root;
    while !slots.vertex.is_empty() {
        let (lowest, to_f) = frontier.relax(newest, &mut slots);
        if lowest == f64::INFINITY {
            // No cut edge left: the frontier is exactly what the root cannot reach.
            let mut unreachable = slots.vertex.clone();
            unreachable.sort_unstable();
            let verb = if unreachable.len() == 1 { "is" } else { "are" };
            return Err(SimError::Infeasible(format!(
                "{} {verb} not reachable from root {root}",
                counted("vertex", "vertices", &unreachable)
            )));
        }
        let to = to_f as usize;
        let best = slot_of[to];
        let from = slots.parent_f[best] as usize;
        let weight = frontier.weight(lowest);
        parent[to] = Some(from);
        edges.push(MstEdge { from, to, weight });
        total += weight;
        slots.swap_remove(best);
        frontier.swap_remove(best);
        if let Some(&moved) = slots.vertex.get(best) {
            slot_of[moved] = best;
        }
        newest = to;
    }
    Ok(Mst {
        parent,
        edges,
        total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_vertex_is_its_own_tree() {
        let mst = prim_matrix(&[vec![None]], 0).unwrap();
        assert_eq!(mst.parent, vec![None]);
        assert!(mst.edges.is_empty());
        assert_eq!(mst.total, 0.0);
        assert_eq!(prim_positions(&[[1.0, 2.0, 3.0]], 0).unwrap(), mst);
    }

    #[test]
    fn path_graph_from_the_middle() {
        // 0 - 1 - 2 with weights 1 and 2, rooted at 1: both edges hang off the root.
        let cost = vec![
            vec![Some(0.0), Some(1.0), None],
            vec![Some(1.0), Some(0.0), Some(2.0)],
            vec![None, Some(2.0), Some(0.0)],
        ];
        let mst = prim_matrix(&cost, 1).unwrap();
        assert_eq!(mst.parent, vec![Some(1), None, Some(1)]);
        assert_eq!(mst.total, 3.0);
        assert_eq!((mst.edges[0].from, mst.edges[0].to), (1, 0));
    }
}

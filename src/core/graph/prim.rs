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

use super::{check_value, counted};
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
    check_root(root, n, "the matrix has")?;
    for (i, row) in cost.iter().enumerate() {
        for (j, entry) in row.iter().enumerate() {
            if let Some(w) = *entry {
                check_value(w, "weight", true)
                    .map_err(|message| SimError::invalid(format!("cost[{i}][{j}]"), message))?;
            }
        }
    }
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
    Ok(())
}

/// Checks the points for [`prim_positions`]: non-empty, root in range, finite coordinates.
pub(crate) fn validate_positions(positions: &[[f64; 3]], root: usize) -> Result<(), SimError> {
    if positions.is_empty() {
        return Err(SimError::invalid(
            "positions",
            "no positions (give one [x, y, z] per vertex)",
        ));
    }
    check_root(root, positions.len(), "there are")?;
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
    grow(cost.len(), root, MatrixFrontier { cost })
}

/// [`prim_positions`] without validation; the caller must have run [`validate_positions`].
pub(crate) fn prim_positions_unchecked(
    positions: &[[f64; 3]],
    root: usize,
) -> Result<Mst, SimError> {
    grow(positions.len(), root, PointFrontier::new(positions, root))
}

fn check_root(root: usize, n: usize, have: &str) -> Result<(), SimError> {
    if root >= n {
        let plural = if n == 1 { "vertex" } else { "vertices" };
        return Err(SimError::invalid(
            "root",
            format!("{root} is out of range: {have} {n} {plural}"),
        ));
    }
    Ok(())
}

fn show(entry: Option<f64>) -> String {
    entry.map_or_else(|| "null".to_owned(), |w| w.to_string())
}

/// Marks "no parent yet" in the frontier; never a valid vertex index.
const NO_PARENT: usize = usize::MAX;

/// The vertices outside the tree, in slots `0..len`, with the best known link of each.
struct Slots {
    vertex: Vec<usize>,
    key: Vec<f64>,
    parent: Vec<usize>,
}

/// How the weights are obtained: from a matrix row, or from coordinates.
trait Frontier {
    /// Lowers the key of every outside vertex that `v` (just added) offers a better link to.
    fn relax(&mut self, v: usize, slots: &mut Slots);
    /// Mirrors `Slots`' swap-removal of slot `k` in any per-slot data the frontier keeps.
    fn swap_remove(&mut self, k: usize);
    /// Turns a key into the reported edge weight.
    fn weight(&self, key: f64) -> f64;
}

/// The better-link rule shared by both frontiers: smaller weight, then lower parent index.
#[inline(always)]
fn improves(w: f64, v: usize, key: f64, parent: usize) -> bool {
    w < key || (w == key && v < parent)
}

struct MatrixFrontier<'a> {
    cost: &'a [Vec<Option<f64>>],
}

impl Frontier for MatrixFrontier<'_> {
    #[inline]
    fn relax(&mut self, v: usize, slots: &mut Slots) {
        let row = &self.cost[v];
        for ((&u, key), parent) in slots
            .vertex
            .iter()
            .zip(slots.key.iter_mut())
            .zip(slots.parent.iter_mut())
        {
            if let Some(w) = row[u]
                && improves(w, v, *key, *parent)
            {
                *key = w;
                *parent = v;
            }
        }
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
        }
    }
}

impl Frontier for PointFrontier<'_> {
    #[inline]
    fn relax(&mut self, v: usize, slots: &mut Slots) {
        let [px, py, pz] = self.positions[v];
        let len = slots.key.len();
        let (x, y, z) = (&self.x[..len], &self.y[..len], &self.z[..len]);
        let (key, parent) = (&mut slots.key[..len], &mut slots.parent[..len]);
        for k in 0..len {
            let (dx, dy, dz) = (x[k] - px, y[k] - py, z[k] - pz);
            let d2 = dx * dx + dy * dy + dz * dz;
            if improves(d2, v, key[k], parent[k]) {
                key[k] = d2;
                parent[k] = v;
            }
        }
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
    let mut slots = Slots {
        vertex: (0..n).filter(|&u| u != root).collect(),
        key: vec![f64::INFINITY; n - 1],
        parent: vec![NO_PARENT; n - 1],
    };
    let mut parent = vec![None; n];
    let mut edges = Vec::with_capacity(n - 1);
    let mut total = 0.0;
    let mut newest = root;
    while !slots.vertex.is_empty() {
        frontier.relax(newest, &mut slots);
        let best = cheapest(&slots);
        if slots.key[best] == f64::INFINITY {
            // No cut edge left: the frontier is exactly what the root cannot reach.
            let mut unreachable = slots.vertex.clone();
            unreachable.sort_unstable();
            let verb = if unreachable.len() == 1 { "is" } else { "are" };
            return Err(SimError::Infeasible(format!(
                "{} {verb} not reachable from root {root}",
                counted("vertex", "vertices", &unreachable)
            )));
        }
        let (to, from) = (slots.vertex[best], slots.parent[best]);
        let weight = frontier.weight(slots.key[best]);
        parent[to] = Some(from);
        edges.push(MstEdge { from, to, weight });
        total += weight;
        slots.vertex.swap_remove(best);
        slots.key.swap_remove(best);
        slots.parent.swap_remove(best);
        frontier.swap_remove(best);
        newest = to;
    }
    Ok(Mst {
        parent,
        edges,
        total,
    })
}

/// Slot of the smallest key; equal keys go to the lower vertex index (each vertex holds one
/// slot, and its parent already follows the lowest-index rule of [`improves`]).
#[inline]
fn cheapest(slots: &Slots) -> usize {
    let mut best = 0;
    for k in 1..slots.key.len() {
        let (kk, kb) = (slots.key[k], slots.key[best]);
        if kk < kb || (kk == kb && slots.vertex[k] < slots.vertex[best]) {
            best = k;
        }
    }
    best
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

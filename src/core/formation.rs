//! Formation geometry (paper sec. 3.1, eq. 15, Algorithms 1-2; MODEL §6): the formation error
//! z₁, the points Prim and Hungarian measure distances between under each cost metric, the
//! initial tree and errors, the directed communication tree and slot reassignment. The engine
//! and scenario validation both come here, so each formula is written once.
//!
//! Vehicles are named by id: 0 is the leader, followers keep the scenario's ids.
//! Everything is ordered by id so results are deterministic.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::core::error::SimError;
use crate::core::graph::hungarian::hungarian;
use crate::core::graph::prim::prim_positions;
use crate::core::math::Vector6;

/// Id of the (virtual) leader.
pub const LEADER: u32 = 0;

/// A directed spanning tree rooted at the leader: each member follower's parent.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Tree {
    /// follower id → parent id (0 = leader).
    pub parent: BTreeMap<u32, u32>,
    /// Sum of the edge weights under the metric that built it, m.
    pub cost: f64,
}

impl Tree {
    /// Followers in an order where every parent comes before its children
    /// (breadth first from the leader, children by id), so control laws that
    /// need the parent's acceleration have it.
    pub fn order(&self) -> Vec<u32> {
        let mut children: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        for (c, p) in &self.parent {
            children.entry(*p).or_default().push(*c);
        }
        let mut out = Vec::with_capacity(self.parent.len());
        let mut queue = std::collections::VecDeque::from([LEADER]);
        while let Some(v) = queue.pop_front() {
            if let Some(cs) = children.get(&v) {
                for c in cs {
                    out.push(*c);
                    queue.push_back(*c);
                }
            }
        }
        out
    }

    /// Parent of `id`, if `id` is in the tree.
    pub fn parent_of(&self, id: u32) -> Option<u32> {
        self.parent.get(&id).copied()
    }
}

/// Distances used by Prim and Hungarian at a reconfiguration (MODEL §6).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostMetric {
    /// The desired geometry (slot offsets), as the paper's matrices.
    #[default]
    Slots,
    /// The vehicles' current measured positions.
    Measured,
}

/// The 6-vector desired offset `x_ip = off_i − off_p` (angles zero), m.
pub fn slot_offset(off_i: &[f64; 3], off_p: &[f64; 3]) -> Vector6 {
    Vector6::new(
        off_i[0] - off_p[0],
        off_i[1] - off_p[1],
        off_i[2] - off_p[2],
        0.0,
        0.0,
        0.0,
    )
}

/// Formation error `z1 = x1_i − x1_p − x_ip` (eq. 15) of a follower at pose `x1_i` with slot
/// `slot_i` under a parent at `x1_p` with slot `slot_p` (the leader: η_d and the origin).
pub fn formation_error(
    x1_i: &Vector6,
    slot_i: &[f64; 3],
    x1_p: &Vector6,
    slot_p: &[f64; 3],
) -> Vector6 {
    x1_i - x1_p - slot_offset(slot_i, slot_p)
}

/// Where Prim places the leader under `metric`: the origin of the slot frame, or η_d's position.
pub fn prim_leader_point(metric: CostMetric, eta_d: &Vector6) -> [f64; 3] {
    match metric {
        CostMetric::Slots => [0.0; 3],
        CostMetric::Measured => [eta_d[0], eta_d[1], eta_d[2]],
    }
}

/// Where Prim places a follower with pose `eta` and slot `slot` under `metric`, m, NED.
pub fn prim_point(metric: CostMetric, eta: &Vector6, slot: &[f64; 3]) -> [f64; 3] {
    match metric {
        CostMetric::Slots => *slot,
        CostMetric::Measured => [eta[0], eta[1], eta[2]],
    }
}

/// Where Prim places a follower when the tree is rebuilt for new slots (a formation change):
/// where its slot puts it, `η_d + slot` under the measured metric (the measured positions still
/// show the formation being left), the slot itself under the slot metric.
pub fn prim_target_point(metric: CostMetric, eta_d: &Vector6, slot: &[f64; 3]) -> [f64; 3] {
    match metric {
        CostMetric::Slots => *slot,
        CostMetric::Measured => [eta_d[0] + slot[0], eta_d[1] + slot[1], eta_d[2] + slot[2]],
    }
}

/// Where Hungarian places a follower, relative to the leader at `eta_d`: its measured offset,
/// or under the slot metric its slot (a follower without one is costed from where it is).
pub fn assignment_point(
    metric: CostMetric,
    eta: &Vector6,
    eta_d: &Vector6,
    slot: Option<[f64; 3]>,
) -> [f64; 3] {
    let measured = || [eta[0] - eta_d[0], eta[1] - eta_d[1], eta[2] - eta_d[2]];
    match (metric, slot) {
        (CostMetric::Slots, Some(slot)) => slot,
        _ => measured(),
    }
}

/// A follower at t = 0 as the initial tree sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialMember {
    /// Follower id.
    pub id: u32,
    /// Initial pose η(0), m and rad.
    pub eta: Vector6,
    /// Slot relative to the leader, m, NED.
    pub slot: [f64; 3],
}

/// The formation at t = 0: the tree and every follower's error under it.
#[derive(Debug, Clone, PartialEq)]
pub struct InitialFormation {
    /// The initial communication tree.
    pub tree: Tree,
    /// z₁(0) per follower, in the members' order.
    pub errors: Vec<Vector6>,
}

/// The initial tree (Prim under `metric`, or the given `explicit` parents costed under it) and
/// the initial errors, for the leader at `eta_d` = η_d(0) and `members` in scenario order.
pub fn initial_formation(
    metric: CostMetric,
    eta_d: &Vector6,
    members: &[InitialMember],
    explicit: Option<&BTreeMap<u32, u32>>,
) -> Result<InitialFormation, SimError> {
    let leader_pos = prim_leader_point(metric, eta_d);
    let points: Vec<(u32, [f64; 3])> = members
        .iter()
        .map(|m| (m.id, prim_point(metric, &m.eta, &m.slot)))
        .collect();
    let tree = match explicit {
        None => prim_tree(leader_pos, &points)?,
        Some(parents) => {
            let by_id: BTreeMap<u32, [f64; 3]> = points.into_iter().collect();
            let cost = tree_cost(
                parents,
                |id| if id == LEADER { leader_pos } else { by_id[&id] },
            );
            Tree {
                parent: parents.clone(),
                cost,
            }
        }
    };
    let by_id: BTreeMap<u32, &InitialMember> = members.iter().map(|m| (m.id, m)).collect();
    let errors = members
        .iter()
        .map(|m| match tree.parent_of(m.id).unwrap_or(LEADER) {
            LEADER => formation_error(&m.eta, &m.slot, eta_d, &[0.0; 3]),
            p => {
                let parent = by_id[&p];
                formation_error(&m.eta, &m.slot, &parent.eta, &parent.slot)
            }
        })
        .collect();
    Ok(InitialFormation { tree, errors })
}

/// Euclidean distance between two points, m.
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    (dx * dx + dy * dy + dz * dz).sqrt()
}

/// Prim (Algorithm 1) over the leader at `leader` and `members` (id, position):
/// the minimum spanning tree rooted at the leader, oriented away from it.
pub fn prim_tree(leader: [f64; 3], members: &[(u32, [f64; 3])]) -> Result<Tree, SimError> {
    let mut points = Vec::with_capacity(members.len() + 1);
    points.push(leader);
    points.extend(members.iter().map(|(_, p)| *p));
    let mst = prim_positions(&points, 0)?;
    let id_of = |v: usize| if v == 0 { LEADER } else { members[v - 1].0 };
    let parent = (1..points.len())
        .map(|v| {
            let p = mst.parent[v].expect("Prim gives every non-root vertex a parent");
            (id_of(v), id_of(p))
        })
        .collect();
    Ok(Tree {
        parent,
        cost: mst.total,
    })
}

/// The cost of a given tree under the positions `pos(id)` (leader included).
pub fn tree_cost(parent: &BTreeMap<u32, u32>, pos: impl Fn(u32) -> [f64; 3]) -> f64 {
    parent
        .iter()
        .map(|(c, p)| distance(&pos(*c), &pos(*p)))
        .sum()
}

/// Result of a slot reassignment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlotAssignment {
    /// follower id → index of its new slot (0-based, in the order the slots were listed).
    pub slot_of: BTreeMap<u32, usize>,
    /// Followers that got no slot (more followers than slots).
    pub unassigned: Vec<u32>,
    /// Total distance, m.
    pub cost: f64,
}

/// Hungarian (Algorithm 2): assigns `members` (id, position relative to the leader)
/// to `slots` minimising the summed distance; rectangular problems leave followers
/// or slots free.
pub fn assign_slots(
    members: &[(u32, [f64; 3])],
    slots: &[[f64; 3]],
) -> Result<SlotAssignment, SimError> {
    if members.is_empty() {
        return Ok(SlotAssignment {
            slot_of: BTreeMap::new(),
            unassigned: Vec::new(),
            cost: 0.0,
        });
    }
    let cost: Vec<Vec<Option<f64>>> = members
        .iter()
        .map(|(_, p)| slots.iter().map(|s| Some(distance(p, s))).collect())
        .collect();
    let a = hungarian(&cost, false)?;
    let mut slot_of = BTreeMap::new();
    let mut unassigned = Vec::new();
    for (row, col) in a.row_to_col.iter().enumerate() {
        match col {
            Some(c) => {
                slot_of.insert(members[row].0, *c);
            }
            None => unassigned.push(members[row].0),
        }
    }
    Ok(SlotAssignment {
        slot_of,
        unassigned,
        cost: a.total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_hexagon() -> Vec<(u32, [f64; 3])> {
        vec![
            (2, [-3.0, 4.0, 0.0]),
            (3, [-3.0, 8.0, 0.0]),
            (4, [3.0, 8.0, 0.0]),
            (5, [0.0, 12.0, 0.0]),
        ]
    }

    #[test]
    fn paper_comm_loss_tree() {
        // MODEL §6: after AUV-1 is lost, 0→2, 2→3, 3→5, 5→4, total 19.
        let t = prim_tree([0.0; 3], &paper_hexagon()).unwrap();
        assert_eq!(t.parent, BTreeMap::from([(2, 0), (3, 2), (5, 3), (4, 5)]));
        assert!((t.cost - 19.0).abs() < 1e-9);
        assert_eq!(t.order(), vec![2, 3, 5, 4]);
    }

    #[test]
    fn paper_formation_change() {
        // MODEL §6: AUV-2→①, AUV-3→②, AUV-4→③, AUV-5→④, cost 13; star tree at ②, cost 14.
        let slots = [
            [-3.0, 4.0, 0.0],
            [0.0, 4.0, 0.0],
            [3.0, 4.0, 0.0],
            [0.0, 8.0, 0.0],
        ];
        let a = assign_slots(&paper_hexagon(), &slots).unwrap();
        assert_eq!(a.slot_of, BTreeMap::from([(2, 0), (3, 1), (4, 2), (5, 3)]));
        assert!((a.cost - 13.0).abs() < 1e-9);
        let members: Vec<_> = a.slot_of.iter().map(|(id, s)| (*id, slots[*s])).collect();
        let t = prim_tree([0.0; 3], &members).unwrap();
        assert_eq!(t.parent, BTreeMap::from([(3, 0), (2, 3), (4, 3), (5, 3)]));
        assert!((t.cost - 14.0).abs() < 1e-9);
    }

    #[test]
    fn more_followers_than_slots_leaves_the_farthest_out() {
        let a = assign_slots(&paper_hexagon(), &[[-3.0, 4.0, 0.0], [-3.0, 8.0, 0.0]]).unwrap();
        assert_eq!(a.unassigned, vec![4, 5]);
        assert!((a.cost - 0.0).abs() < 1e-12);
    }

    #[test]
    fn explicit_paper_tree_cost() {
        // Initial tree 0→1, 1→2, 2→3, 3→5, 1→4 over the hexagon: 5 + 6 + 4 + 5 + 4 = 24.
        let slots = BTreeMap::from([
            (0, [0.0, 0.0, 0.0]),
            (1, [3.0, 4.0, 0.0]),
            (2, [-3.0, 4.0, 0.0]),
            (3, [-3.0, 8.0, 0.0]),
            (4, [3.0, 8.0, 0.0]),
            (5, [0.0, 12.0, 0.0]),
        ]);
        let parent = BTreeMap::from([(1, 0), (2, 1), (3, 2), (5, 3), (4, 1)]);
        assert!((tree_cost(&parent, |id| slots[&id]) - 24.0).abs() < 1e-9);
    }
}

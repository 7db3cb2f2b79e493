//! The generated swarm (the `swarm` preset): any number of followers on a grid, a line, a
//! wedge or a ring around the leader, with the paper's vehicle, controller, observer and
//! current, no events and a Prim tree. Its parameters are checked here, once, for every
//! surface that takes them (CLI flags, query string, request body).
//!
//! Slots lie in the leader's horizontal plane (z = 0, NED offsets from the leader), on the
//! +y side as the paper's formation is. `spacing` is the distance between neighbouring
//! slots; no two slots are closer than it, in every layout:
//! * grid: a square lattice, rows of ⌈√n⌉ centred on the leader's x, the first row at
//!   y = spacing; nearest neighbours are `spacing` apart along both axes.
//! * line: one row abreast at y = spacing, centred on the leader's x.
//! * wedge: a V with the leader at its apex, arms at 45° to +y, filled on the +x and −x
//!   arms in turn; neighbours along an arm, and the leader and each arm's first slot, are
//!   `spacing` apart (the two first slots are √2 · spacing apart).
//! * ring: a circle about the leader, evenly spaced, radius the larger of `spacing` and the
//!   radius at which neighbours are `spacing` apart; so neighbours are `spacing` apart from
//!   six followers on, and further apart below (no follower nearer the leader than `spacing`).

use std::f64::consts::{FRAC_1_SQRT_2, PI};

use serde::{Deserialize, Serialize};

use crate::core::error::SimError;

use super::{FollowerSpec, InitialState, LeaderReference, MAX_FOLLOWERS, Scenario, TreeSpec};

/// Followers of a swarm that does not say.
pub const DEFAULT_SWARM_FOLLOWERS: usize = 10;
/// Distance between neighbouring slots of a swarm that does not say, m.
pub const DEFAULT_SWARM_SPACING_M: f64 = 4.0;
/// Smallest spacing, m: well above the slot rule's 1e-6 m, so rounding never merges slots.
pub const MIN_SWARM_SPACING_M: f64 = 0.01;
/// Largest spacing, m: keeps a 1000-follower ring's radius (about 1600 km) in range.
pub const MAX_SWARM_SPACING_M: f64 = 10_000.0;
/// Largest distance a follower starts from its slot, m (a quarter of the spacing below 4 m,
/// so every follower starts nearer its own slot than any other).
pub const MAX_SWARM_START_OFFSET_M: f64 = 1.0;

/// How a swarm's slots are arranged around the leader (see the module's doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwarmLayout {
    /// A square lattice on the leader's +y side.
    #[default]
    Grid,
    /// One row along x on the leader's +y side.
    Line,
    /// A V with the leader at its apex.
    Wedge,
    /// A circle about the leader.
    Ring,
}

impl SwarmLayout {
    /// Every layout, in the order errors and descriptions list them.
    pub const ALL: [SwarmLayout; 4] = [
        SwarmLayout::Grid,
        SwarmLayout::Line,
        SwarmLayout::Wedge,
        SwarmLayout::Ring,
    ];

    /// The name as the parameter `layout` takes it.
    pub fn as_str(self) -> &'static str {
        match self {
            SwarmLayout::Grid => "grid",
            SwarmLayout::Line => "line",
            SwarmLayout::Wedge => "wedge",
            SwarmLayout::Ring => "ring",
        }
    }

    /// The layout named `text`; the error names the parameter `layout` and the names allowed.
    pub fn parse(text: &str) -> Result<SwarmLayout, SimError> {
        SwarmLayout::ALL
            .into_iter()
            .find(|l| l.as_str() == text)
            .ok_or_else(|| {
                // Bounded echo: the text may come from a client.
                let shown: String = text.chars().take(64).collect();
                SimError::invalid(
                    "layout",
                    format!("must be one of grid, line, wedge, ring (got {shown:?})"),
                )
            })
    }
}

/// The parameters of a generated swarm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwarmParams {
    /// Number of followers, 1..=MAX_FOLLOWERS.
    pub followers: usize,
    /// How the slots are arranged.
    pub layout: SwarmLayout,
    /// Distance between neighbouring slots, m.
    pub spacing_m: f64,
    /// The scenario's seed.
    pub seed: u64,
}

impl Default for SwarmParams {
    fn default() -> Self {
        SwarmParams {
            followers: DEFAULT_SWARM_FOLLOWERS,
            layout: SwarmLayout::Grid,
            spacing_m: DEFAULT_SWARM_SPACING_M,
            seed: 1,
        }
    }
}

impl SwarmParams {
    /// Checks every parameter; errors name it and its valid range.
    pub fn validate(&self) -> Result<(), SimError> {
        check_followers(self.followers as u64)?;
        let s = self.spacing_m;
        if !(s.is_finite() && (MIN_SWARM_SPACING_M..=MAX_SWARM_SPACING_M).contains(&s)) {
            return Err(SimError::invalid(
                "spacing",
                format!(
                    "must be between {MIN_SWARM_SPACING_M} and {MAX_SWARM_SPACING_M} m (got {s})"
                ),
            ));
        }
        Ok(())
    }

    /// The swarm's scenario, after checking the parameters.
    pub fn scenario(&self) -> Result<Scenario, SimError> {
        self.validate()?;
        Ok(build(self))
    }
}

/// The one rule for a swarm's follower count (given as sent, so a huge count is reported as is).
pub(super) fn check_followers(n: u64) -> Result<(), SimError> {
    if (1..=MAX_FOLLOWERS as u64).contains(&n) {
        Ok(())
    } else {
        Err(SimError::invalid(
            "followers",
            format!("must be between 1 and {MAX_FOLLOWERS} (got {n})"),
        ))
    }
}

/// The slots of `n` followers in `layout`, `spacing` m apart (offsets from the leader, m, NED).
pub fn swarm_slots(layout: SwarmLayout, n: usize, spacing: f64) -> Vec<[f64; 3]> {
    match layout {
        SwarmLayout::Grid => {
            let side = (n as f64).sqrt().ceil().max(1.0) as usize;
            let half = (side - 1) as f64 / 2.0;
            (0..n)
                .map(|i| {
                    [
                        spacing * ((i % side) as f64 - half),
                        spacing * (1 + i / side) as f64,
                        0.0,
                    ]
                })
                .collect()
        }
        SwarmLayout::Line => {
            let half = n.saturating_sub(1) as f64 / 2.0;
            (0..n)
                .map(|i| [spacing * (i as f64 - half), spacing, 0.0])
                .collect()
        }
        SwarmLayout::Wedge => (0..n)
            .map(|i| {
                let rank = (i / 2 + 1) as f64;
                let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                let along = spacing * rank * FRAC_1_SQRT_2;
                [side * along, along, 0.0]
            })
            .collect(),
        SwarmLayout::Ring => {
            // Chord between neighbours on a circle of radius r: 2 r sin(π/n).
            let chord_radius = if n > 1 {
                spacing / (2.0 * (PI / n as f64).sin())
            } else {
                0.0
            };
            let radius = chord_radius.max(spacing);
            (0..n)
                .map(|i| {
                    let (s, c) = (2.0 * PI * i as f64 / n as f64).sin_cos();
                    [radius * s, radius * c, 0.0]
                })
                .collect()
        }
    }
}

/// The swarm's scenario without checking the parameters (the engine's validation still runs).
fn build(p: &SwarmParams) -> Scenario {
    let mut s = super::paper();
    s.name = format!("swarm-{}-{}", p.layout.as_str(), p.followers);
    s.seed = p.seed;
    s.events.clear();
    s.tree = TreeSpec::Prim;
    let (eta_d, _, _) = LeaderReference::default().evaluate(0.0);
    let offset = (p.spacing_m / 4.0).min(MAX_SWARM_START_OFFSET_M);
    s.followers = swarm_slots(p.layout, p.followers, p.spacing_m)
        .into_iter()
        .enumerate()
        .map(|(i, slot)| {
            // Off the slot along x, y or z in turn: a formation error to converge from,
            // the same for every run of the scenario.
            let mut eta = [0.0; 6];
            for c in 0..3 {
                eta[c] = eta_d[c] + slot[c] + if c == i % 3 { offset } else { 0.0 };
            }
            eta[3] = eta_d[3];
            FollowerSpec {
                id: i as u32 + 1,
                slot,
                initial: InitialState { eta, v: [0.0; 6] },
                rho0: 3.0,
                tp_s: 8.0,
                fault: None,
                vehicle: None,
                controller: None,
            }
        })
        .collect();
    s
}

/// A generated swarm of `n` followers on a square lattice on the leader's +y side (4 m spacing),
/// each starting 1 m off its slot, with the paper's vehicle, controller and current and a
/// Prim tree; for scaling studies. Any `n` is built (0 and more than the core allows give a
/// scenario validation refuses).
pub fn swarm(n: usize) -> Scenario {
    build(&SwarmParams {
        followers: n,
        ..SwarmParams::default()
    })
}

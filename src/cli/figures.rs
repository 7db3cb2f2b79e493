//! Turns a finished simulation's telemetry into the plot module's series and writes
//! the paper-style figures (Figs. 8-17).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::cli::plots::{self, FollowerSeries, PlotInput};
use crate::core::math::{Vector3, Vector6};
use crate::core::sim::{Simulation, VehicleState};
use crate::core::vehicle::kinematics::Pose;

/// One series per follower, in id order: each follower's on its own task of the thread pool,
/// its vectors reserved once (the rows are a run's whole telemetry, after the run).
pub fn follower_series(sim: &Simulation) -> Vec<FollowerSeries> {
    use rayon::prelude::*;
    // One pass sorts the rows by follower (ids in order), so a swarm's rows are not scanned
    // once per follower.
    let mut by_id: BTreeMap<u32, Vec<&VehicleState>> = BTreeMap::new();
    for r in sim.telemetry() {
        by_id.entry(r.vehicle).or_default().push(r);
    }
    let rows: Vec<(u32, Vec<&VehicleState>)> = by_id.into_iter().collect();
    rows.par_iter()
        .map(|(id, rows)| {
            let (id, n) = (*id, rows.len());
            let mut s = FollowerSeries {
                id,
                t: Vec::with_capacity(n),
                eta: Vec::with_capacity(n),
                x2_true: Vec::with_capacity(n),
                x2_hat: Vec::with_capacity(n),
                dl_true: Vec::with_capacity(n),
                dl_hat: Vec::with_capacity(n),
                z1: Vec::with_capacity(n),
                lower: Vec::with_capacity(n),
                upper: Vec::with_capacity(n),
                violation: Vec::with_capacity(n),
                tau: Vec::with_capacity(n),
                triggered: Vec::with_capacity(n),
                active: Vec::with_capacity(n),
            };
            for r in rows {
                push_row(&mut s, r);
            }
            s
        })
        .collect()
}

/// Appends one telemetry row to its follower's series.
fn push_row(s: &mut FollowerSeries, r: &VehicleState) {
    let eta = Vector6::from(r.eta);
    // x2 = J(η) v = [R v_lin; T ω], without forming the 6×6 J.
    let x2 = Pose::new(&eta).map_or([f64::NAN; 6], |pose| {
        let lin = pose.r * Vector3::new(r.v[0], r.v[1], r.v[2]);
        let ang = pose.t * Vector3::new(r.v[3], r.v[4], r.v[5]);
        [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
    });
    s.t.push(r.t);
    s.eta.push(r.eta);
    s.x2_true.push(x2);
    s.x2_hat.push(r.x2_hat);
    s.dl_true.push(r.dl_true);
    s.dl_hat.push(r.dl_hat);
    // The plots draw NaN as a gap: out of formation, or before the first bound.
    let gap = |x: Option<[f64; 6]>| x.unwrap_or([f64::NAN; 6]);
    s.z1.push(gap(r.z1));
    s.lower.push(gap(r.lower));
    s.upper.push(gap(r.upper));
    s.violation.push(r.bound_violation);
    s.tau.push(r.tau_act);
    s.triggered.push(r.trigger_bits());
    s.active.push(r.active);
}

fn event_markers(sim: &Simulation) -> Vec<(f64, String)> {
    sim.event_log()
        .iter()
        .filter_map(|e| {
            let ev = e.event.as_ref()?;
            let label = match ev.vehicle() {
                Some(v) => format!("{} AUV-{v}", ev.kind()),
                None => ev.kind().to_string(),
            };
            Some((e.t, label))
        })
        .collect()
}

/// The follower the single-vehicle figures show: AUV-2 as in the paper when present.
fn focus(sim: &Simulation) -> u32 {
    let ids: Vec<u32> = sim.follower_ids().collect();
    if ids.contains(&2) { 2 } else { ids[0] }
}

/// Writes every run figure into `dir`.
pub fn write_run_figures(dir: &Path, sim: &Simulation) -> anyhow::Result<Vec<PathBuf>> {
    let followers = follower_series(sim);
    let leader_ref = &sim.scenario().leader;
    let mut times: Vec<f64> = followers.first().map(|f| f.t.clone()).unwrap_or_default();
    times.dedup();
    let leader: Vec<(f64, [f64; 6])> = times
        .iter()
        .map(|t| {
            let (p, _, _) = leader_ref.evaluate(*t);
            (*t, [p[0], p[1], p[2], p[3], p[4], p[5]])
        })
        .collect();
    let title = format!(
        "{} — {}, seed {}",
        sim.scenario().name,
        sim.summary().controller,
        sim.scenario().seed
    );
    let events = event_markers(sim);
    let input = PlotInput {
        title: &title,
        leader: &leader,
        followers: &followers,
        tau_max: sim.scenario().tau_max,
        focus: focus(sim),
        trigger_window: (
            20.0_f64.min(sim.scenario().duration_s * 0.2),
            30.0_f64.min(sim.scenario().duration_s * 0.3),
        ),
        events: &events,
    };
    plots::write_figures(dir, &input)
}

/// Fig. 17: the two controllers' errors overlaid.
pub fn write_comparison(dir: &Path, a: &Simulation, b: &Simulation) -> anyhow::Result<PathBuf> {
    let sa = follower_series(a);
    let sb = follower_series(b);
    let na = a.summary().controller;
    let nb = b.summary().controller;
    plots::write_comparison(dir, (&na, &sa), (&nb, &sb), focus(a), &event_markers(a))
}

//! SVG figures of a finished run, laid out like the paper's Figures 8-17.
//!
//! The caller converts the engine's telemetry into [`PlotInput`] (one
//! [`FollowerSeries`] per follower) and calls [`write_figures`]; the
//! controller comparison of Fig. 17 takes two runs and goes through
//! [`write_comparison`]. Everything here is presentation: no figure changes
//! the data it is given.
//!
//! Rules every figure follows:
//! * non-finite samples (NaN, ±inf) break a line into separate segments, so a
//!   gap is drawn as a gap and never as a line to zero;
//! * long series are decimated to at most [`MAX_POINTS_PER_LINE`] points per
//!   line, keeping the minimum and maximum of each bucket so spikes survive;
//! * missing data (no followers, an unknown focus id, an all-NaN channel,
//!   series of unequal length) never panics and never fails: the affected
//!   panel says "no data" and the other figures are still written. Only I/O
//!   errors are returned.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;

use crate::figure_style::{FONT, finite_range, pad};

/// One follower's time series, all Vecs the same length (one entry per recorded sample).
pub struct FollowerSeries {
    /// Follower id as in the scenario (the paper's 1..5).
    pub id: u32,
    /// Sample time, s.
    pub t: Vec<f64>,
    /// Pose η: x, y, z in m (NED earth frame); φ, θ, ψ in rad.
    pub eta: Vec<[f64; 6]>,
    /// True earth-frame rate x₂ = η̇ (m/s, rad/s).
    pub x2_true: Vec<[f64; 6]>,
    /// Observer estimate x̂₂ of the earth-frame rate (m/s, rad/s).
    pub x2_hat: Vec<[f64; 6]>,
    /// True lumped disturbance Dl, earth-frame acceleration (m/s², rad/s²).
    pub dl_true: Vec<[f64; 6]>,
    /// Observer estimate of the lumped disturbance (m/s², rad/s²).
    pub dl_hat: Vec<[f64; 6]>,
    /// Formation error z₁ (m, rad), NaN while out of formation.
    pub z1: Vec<[f64; 6]>,
    /// Lower performance bound (m, rad), NaN when not applicable; on a violating sample the
    /// bound that was crossed.
    pub lower: Vec<[f64; 6]>,
    /// Upper performance bound (m, rad), NaN when not applicable.
    pub upper: Vec<[f64; 6]>,
    /// The error was outside its bound at this sample.
    pub violation: Vec<bool>,
    /// Applied actuator output τ (N for channels 1-3, N·m for 4-6).
    pub tau: Vec<[f64; 6]>,
    /// Bit k set: channel k's event trigger fired at this sample.
    pub triggered: Vec<u8>,
    /// Whether the follower is in the formation at this sample.
    pub active: Vec<bool>,
}

/// Everything [`write_figures`] draws.
pub struct PlotInput<'a> {
    /// Shown under every figure's name, e.g. "paper — ppfntsmc, seed 1".
    pub title: &'a str,
    /// Leader reference as (t s, η_d).
    pub leader: &'a [(f64, [f64; 6])],
    /// Every follower, in the order their colours are assigned.
    pub followers: &'a [FollowerSeries],
    /// Actuator limits (N, N·m), drawn as dashed lines in Fig. 14.
    pub tau_max: [f64; 6],
    /// Follower id for the single-vehicle figures (the paper uses AUV-2).
    pub focus: u32,
    /// Time window (s) of the trigger figures (the paper's Fig. 15-16: 20-30 s).
    pub trigger_window: (f64, f64),
    /// Vertical markers as (t s, label), e.g. a comm loss at 20 s.
    pub events: &'a [(f64, String)],
}

/// Upper bound on the points drawn for one line; min/max bucketing keeps spikes.
pub const MAX_POINTS_PER_LINE: usize = 2000;

const CHANNEL: [&str; 6] = ["x", "y", "z", "φ", "θ", "ψ"];
/// Paper-style colours: blue for true values and bounds, red for estimates.
const TRUE_BLUE: RGBColor = RGBColor(31, 119, 180);
const EST_RED: RGBColor = RGBColor(214, 39, 40);
const ERR_GREEN: RGBColor = RGBColor(44, 160, 44);
const EVENT_GREY: RGBColor = RGBColor(110, 110, 110);
/// Distinct colours for up to ten followers, then they repeat (the shared palette).
const PALETTE: [RGBColor; 10] = {
    let mut out = [RGBColor(0, 0, 0); 10];
    let mut k = 0;
    while k < 10 {
        let (r, g, b) = crate::figure_style::PALETTE[k];
        out[k] = RGBColor(r, g, b);
        k += 1;
    }
    out
};
/// Time buckets across an event plot's window: one event kept per bucket, so
/// an event plot costs at most three polyline points per bucket.
const EVENT_BUCKETS: f64 = 600.0;
/// Stems get a dot on top only while there are few enough to tell apart.
const MAX_DOTS: usize = 150;
/// Size of a six-panel (3 rows x 2 columns) figure, px.
const SIX_PANEL: (u32, u32) = (1400, 1050);

type Seg = Vec<(f64, f64)>;

#[derive(Clone, Copy)]
enum Style {
    /// A polyline of the given stroke width.
    Solid(u32),
    /// A dashed polyline: only for short lines (each dash is its own element).
    Dashed,
    /// A vertical stem from zero to each point, with a dot on top.
    Stems,
    /// A vertical tick of the given half-height at each point (raster plots).
    Ticks(f64),
}

struct Line {
    label: Option<String>,
    color: RGBColor,
    style: Style,
    segs: Vec<Seg>,
}

impl Line {
    fn new(label: Option<String>, color: RGBColor, style: Style, segs: Vec<Seg>) -> Self {
        Self {
            label,
            color,
            style,
            segs,
        }
    }
}

#[derive(Default)]
struct Panel {
    title: String,
    x_desc: String,
    y_desc: String,
    lines: Vec<Line>,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    /// Label rows 1..=6 as τ1..τ6 instead of numbers (Fig. 15 raster).
    channel_rows: bool,
    /// Shown in the middle of the panel instead of "no data" when it has none.
    note: Option<String>,
    /// Axes in metres, not time: event markers do not apply.
    spatial: bool,
    /// Set for a 3-D panel: its paths as (label, colour, segments of (x, y, z)).
    paths3d: Option<Vec<Path3>>,
}

/// A 3-D path: label, colour, stroke width and its segments of (x, y, z) in m, NED.
type Path3 = (Option<String>, RGBColor, u32, Vec<Vec<(f64, f64, f64)>>);

/// Writes every figure into `dir`; returns the paths written.
pub fn write_figures(dir: &Path, input: &PlotInput) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let focus = input.followers.iter().find(|f| f.id == input.focus);
    let missing = format!("AUV-{} not in the data", input.focus);
    let span = time_span(input);
    let focus_title = |what: &str| format!("{what} of AUV-{}", input.focus);
    let missing = missing.as_str();
    // (file, size, title, grid, panels): built and drawn on the thread pool, one figure each.
    let figures: Vec<Figure> = vec![
        (
            "fig08_trajectory.svg",
            (1400, 1150),
            "Fig. 8 trajectories".into(),
            (2, 2),
            Box::new(|| trajectory_panels(input)),
        ),
        (
            "fig09_positions.svg",
            (1200, 1050),
            "Fig. 9 positions".into(),
            (3, 1),
            Box::new(move || all_vehicle_panels(input, 0, "m", span)),
        ),
        (
            "fig10_angles.svg",
            (1200, 1050),
            "Fig. 10 angles".into(),
            (3, 1),
            Box::new(move || all_vehicle_panels(input, 3, "rad", span)),
        ),
        (
            "fig11_disturbance.svg",
            SIX_PANEL,
            focus_title("Fig. 11 lumped disturbance and ESO estimate"),
            (3, 2),
            Box::new(move || {
                truth_and_estimate(
                    focus,
                    missing,
                    (|f| &f.dl_true, "true Dl"),
                    |f| &f.dl_hat,
                    &|k| format!("Dl_{} ({})", CHANNEL[k], unit_of(k, "m/s²", "rad/s²")),
                )
            }),
        ),
        (
            "fig12_velocity.svg",
            SIX_PANEL,
            focus_title("Fig. 12 earth-frame velocity and ESO estimate"),
            (3, 2),
            Box::new(move || {
                truth_and_estimate(
                    focus,
                    missing,
                    (|f| &f.x2_true, "true"),
                    |f| &f.x2_hat,
                    &|k| format!("d{}/dt ({})", CHANNEL[k], unit_of(k, "m/s", "rad/s")),
                )
            }),
        ),
        (
            "fig13_error_bounds.svg",
            SIX_PANEL,
            focus_title("Fig. 13 formation error and performance bounds"),
            (3, 2),
            Box::new(move || {
                six_panels(focus, missing, &error_with_bounds, &|k| {
                    format!("z1_{} ({})", CHANNEL[k], unit_of(k, "m", "rad"))
                })
            }),
        ),
        (
            "fig14_control.svg",
            SIX_PANEL,
            focus_title("Fig. 14 control force and torque"),
            (3, 2),
            Box::new(move || control_panels(focus, missing, input.tau_max)),
        ),
        (
            "fig15_trigger_instants.svg",
            (1300, 620),
            focus_title("Fig. 15 event-trigger instants"),
            (1, 1),
            Box::new(move || vec![trigger_raster(focus, missing, input.trigger_window)]),
        ),
        (
            "fig16_trigger_intervals.svg",
            SIX_PANEL,
            focus_title("Fig. 16 inter-event intervals"),
            (3, 2),
            Box::new(move || interval_panels(focus, missing, input.trigger_window)),
        ),
        (
            "errors_all_followers.svg",
            SIX_PANEL,
            "Formation error of every follower".into(),
            (3, 2),
            Box::new(|| error_overview(input.followers)),
        ),
    ];
    figures
        .par_iter()
        .map(|(name, size, fig_title, grid, panels)| {
            let path = dir.join(name);
            let title = format!("{fig_title} — {}", input.title);
            render(&path, *size, &title, *grid, &panels(), input.events)?;
            Ok(path)
        })
        .collect()
}

/// A series of a follower's, one array per sample.
type SeriesOf = fn(&FollowerSeries) -> &[[f64; 6]];

/// Six panels of a true signal (thick blue, labelled) and the observer's estimate of it (red).
fn truth_and_estimate(
    focus: Option<&FollowerSeries>,
    missing: &str,
    (truth, truth_label): (SeriesOf, &str),
    estimate: SeriesOf,
    y_desc: &dyn Fn(usize) -> String,
) -> Vec<Panel> {
    six_panels(
        focus,
        missing,
        &|f, k| {
            vec![
                channel_line(f, truth(f), k, truth_label, TRUE_BLUE, Style::Solid(2)),
                channel_line(f, estimate(f), k, "estimate", EST_RED, Style::Solid(1)),
            ]
        },
        y_desc,
    )
}

/// The panels of one figure, built when it is drawn.
type Panels<'p> = Box<dyn Fn() -> Vec<Panel> + Sync + 'p>;

/// One figure of [`write_figures`]: file name, size in pixels, title, grid, panels.
type Figure<'p> = (&'static str, (u32, u32), String, (usize, usize), Panels<'p>);

/// Fig. 17: the formation error of the focus follower under two controllers overlaid, with the bounds of the first.
pub fn write_comparison(
    dir: &Path,
    a: (&str, &[FollowerSeries]),
    b: (&str, &[FollowerSeries]),
    focus: u32,
    events: &[(f64, String)],
) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let fa = a.1.iter().find(|f| f.id == focus);
    let fb = b.1.iter().find(|f| f.id == focus);
    let mut panels = Vec::with_capacity(6);
    for k in panel_channels() {
        let mut lines = Vec::new();
        if let Some(f) = fa {
            lines.push(channel_line(
                f,
                &f.upper,
                k,
                &format!("bounds ({})", a.0),
                BLACK,
                Style::Solid(1),
            ));
            lines.push(channel_line(f, &f.lower, k, "", BLACK, Style::Solid(1)));
        }
        // The first controller is drawn last, on top, where the two coincide.
        if let Some(f) = fb {
            lines.push(channel_line(f, &f.z1, k, b.0, TRUE_BLUE, Style::Solid(2)));
        }
        if let Some(f) = fa {
            lines.push(channel_line(f, &f.z1, k, a.0, EST_RED, Style::Solid(2)));
        }
        panels.push(Panel {
            title: format!("channel {}", CHANNEL[k]),
            x_desc: "t (s)".into(),
            y_desc: format!("z1_{} ({})", CHANNEL[k], unit_of(k, "m", "rad")),
            lines,
            note: (fa.is_none() && fb.is_none()).then(|| format!("AUV-{focus} not in the data")),
            ..Panel::default()
        });
    }
    let path = dir.join("fig17_comparison.svg");
    let title = format!("Fig. 17 formation error of AUV-{focus}: {} vs {}", a.0, b.0);
    render(&path, SIX_PANEL, &title, (3, 2), &panels, events)?;
    Ok(path)
}

// ---------------------------------------------------------------- figures

/// Channel drawn in each cell of a 3x2 grid: forces/translations on the left,
/// torques/rotations on the right, as the paper lays out its six-panel figures.
fn panel_channels() -> [usize; 6] {
    [0, 3, 1, 4, 2, 5]
}

fn unit_of<'u>(k: usize, linear: &'u str, angular: &'u str) -> &'u str {
    if k < 3 { linear } else { angular }
}

fn six_panels(
    focus: Option<&FollowerSeries>,
    missing: &str,
    lines: &dyn Fn(&FollowerSeries, usize) -> Vec<Line>,
    y_desc: &dyn Fn(usize) -> String,
) -> Vec<Panel> {
    panel_channels()
        .into_iter()
        .map(|k| Panel {
            title: format!("channel {}", CHANNEL[k]),
            x_desc: "t (s)".into(),
            y_desc: y_desc(k),
            lines: focus.map(|f| lines(f, k)).unwrap_or_default(),
            note: focus.is_none().then(|| missing.to_string()),
            ..Panel::default()
        })
        .collect()
}

fn error_with_bounds(f: &FollowerSeries, k: usize) -> Vec<Line> {
    let mut lines = vec![
        channel_line(f, &f.upper, k, "bounds", TRUE_BLUE, Style::Solid(1)),
        channel_line(f, &f.lower, k, "", TRUE_BLUE, Style::Solid(1)),
        channel_line(f, &f.z1, k, "error z1", ERR_GREEN, Style::Solid(2)),
    ];
    let crossed = crossings(f, k);
    if !crossed.is_empty() {
        // Zero-height ticks are markers: one dot per crossing, on top of the error line.
        lines.push(Line::new(
            Some("bound crossed".into()),
            EST_RED,
            Style::Ticks(0.0),
            vec![crossed],
        ));
    }
    lines
}

/// Where channel `k`'s error was outside the bound it was checked against, as (t, z1): at most
/// one per time bucket, so a long excursion does not cost an SVG element per sample.
fn crossings(f: &FollowerSeries, k: usize) -> Seg {
    let n = [
        f.t.len(),
        f.z1.len(),
        f.lower.len(),
        f.upper.len(),
        f.violation.len(),
    ]
    .into_iter()
    .min()
    .unwrap_or(0);
    let span = finite_range(f.t.iter().copied()).map_or(1.0, |(a, b)| (b - a).max(1e-9));
    let bucket = span / EVENT_BUCKETS;
    let mut last = f64::NEG_INFINITY;
    let mut pts = Vec::new();
    for i in 0..n {
        let (t, z) = (f.t[i], f.z1[i][k]);
        let outside = !(z > f.lower[i][k] && z < f.upper[i][k]);
        if f.violation[i] && outside && t.is_finite() && z.is_finite() && t - last >= bucket {
            pts.push((t, z));
            last = t;
        }
    }
    pts
}

fn control_panels(focus: Option<&FollowerSeries>, missing: &str, tau_max: [f64; 6]) -> Vec<Panel> {
    let mut panels = six_panels(
        focus,
        missing,
        &|f, k| {
            vec![channel_line(
                f,
                &f.tau,
                k,
                "applied τ",
                TRUE_BLUE,
                Style::Solid(1),
            )]
        },
        &|k| format!("τ_{} ({})", CHANNEL[k], unit_of(k, "N", "N·m")),
    );
    let Some(f) = focus else { return panels };
    let (t0, t1) = finite_range(f.t.iter().copied()).unwrap_or((0.0, 1.0));
    for (panel, k) in panels.iter_mut().zip(panel_channels()) {
        let m = tau_max[k];
        if !m.is_finite() {
            continue;
        }
        panel.lines.push(Line::new(
            Some("±τ_max".into()),
            EST_RED,
            Style::Dashed,
            vec![vec![(t0, m), (t1, m)], vec![(t0, -m), (t1, -m)]],
        ));
        // Keep the limits visible with some air even when τ never reaches them.
        let (lo, hi) = finite_range(
            panel
                .lines
                .iter()
                .flat_map(|l| l.segs.iter().flatten().map(|p| p.1)),
        )
        .unwrap_or((-m, m));
        panel.y_range = Some(pad(lo.min(-m), hi.max(m)));
    }
    panels
}

/// Positions (first = 0) or angles (first = 3) of the leader and every follower.
fn all_vehicle_panels(
    input: &PlotInput,
    first: usize,
    unit: &str,
    span: Option<(f64, f64)>,
) -> Vec<Panel> {
    (first..first + 3)
        .map(|k| {
            let mut lines = vec![Line::new(
                Some("leader".into()),
                BLACK,
                Style::Solid(2),
                segments(
                    input.leader.len(),
                    |i| input.leader[i].0,
                    |i| input.leader[i].1[k],
                    |_| true,
                ),
            )];
            for (n, f) in input.followers.iter().enumerate() {
                lines.extend(follower_lines(f, n, |i| f.eta[i][k], f.eta.len()));
            }
            Panel {
                title: format!("{} of every vehicle", CHANNEL[k]),
                x_desc: "t (s)".into(),
                y_desc: format!("{} ({unit})", CHANNEL[k]),
                lines,
                x_range: span,
                ..Panel::default()
            }
        })
        .collect()
}

/// A follower's line in its colour while active, and lighter while out of the formation.
fn follower_lines(
    f: &FollowerSeries,
    n: usize,
    y: impl Fn(usize) -> f64 + Copy,
    len: usize,
) -> Vec<Line> {
    let color = PALETTE[n % PALETTE.len()];
    let len = len.min(f.t.len());
    let active = |i: usize| f.active.get(i).copied().unwrap_or(true);
    let inactive = segments(len, |i| f.t[i], y, |i| !active(i));
    let mut lines = vec![Line::new(
        Some(format!("AUV-{}", f.id)),
        color,
        Style::Solid(1),
        segments(len, |i| f.t[i], y, active),
    )];
    if !inactive.is_empty() {
        lines.push(Line::new(
            Some(format!("AUV-{} (out of formation)", f.id)),
            lighten(color),
            Style::Solid(1),
            inactive,
        ));
    }
    lines
}

fn error_overview(followers: &[FollowerSeries]) -> Vec<Panel> {
    panel_channels()
        .into_iter()
        .map(|k| Panel {
            title: format!("channel {}", CHANNEL[k]),
            x_desc: "t (s)".into(),
            y_desc: format!("z1_{} ({})", CHANNEL[k], unit_of(k, "m", "rad")),
            lines: followers
                .iter()
                .enumerate()
                .map(|(n, f)| {
                    let color = PALETTE[n % PALETTE.len()];
                    channel_line(
                        f,
                        &f.z1,
                        k,
                        &format!("AUV-{}", f.id),
                        color,
                        Style::Solid(1),
                    )
                })
                .collect(),
            ..Panel::default()
        })
        .collect()
}

/// Trajectory projections (Fig. 8): 3-D view, top view x-y, side views x-z and y-z,
/// with every vehicle marked at 10 %, 40 % and 85 % of the run (the paper's 10, 40 and 85 s).
fn trajectory_panels(input: &PlotInput) -> Vec<Panel> {
    let views: [(usize, usize, &str); 3] = [
        (0, 1, "top view"),
        (0, 2, "side view x-z"),
        (1, 2, "side view y-z"),
    ];
    let span = time_span(input);
    let instants: Vec<f64> = span
        .map(|(t0, t1)| {
            [0.10, 0.40, 0.85]
                .iter()
                .map(|q| t0 + q * (t1 - t0))
                .collect()
        })
        .unwrap_or_default();
    let mut panels = vec![trajectory_3d(input, &instants)];
    for (a, b, name) in views {
        let mut lines = vec![Line::new(
            Some("leader".into()),
            BLACK,
            Style::Solid(2),
            path_segments(
                input.leader.len(),
                |i| (input.leader[i].1[a], input.leader[i].1[b]),
                |_| true,
            ),
        )];
        for (n, f) in input.followers.iter().enumerate() {
            let color = PALETTE[n % PALETTE.len()];
            let len = f.eta.len();
            let active = |i: usize| f.active.get(i).copied().unwrap_or(true);
            lines.push(Line::new(
                Some(format!("AUV-{}", f.id)),
                color,
                Style::Solid(1),
                path_segments(len, |i| (f.eta[i][a], f.eta[i][b]), active),
            ));
            let out = path_segments(len, |i| (f.eta[i][a], f.eta[i][b]), |i| !active(i));
            if !out.is_empty() {
                lines.push(Line::new(None, lighten(color), Style::Solid(1), out));
            }
        }
        // Formation snapshots: the vehicles in formation at each instant, joined
        // around their centroid so the formation's shape reads at a glance.
        for &t in &instants {
            let mut pts = Vec::new();
            if let Some(i) = nearest(input.leader.len(), |i| input.leader[i].0, t) {
                pts.push((input.leader[i].1[a], input.leader[i].1[b]));
            }
            for f in input.followers {
                let Some(i) = nearest(f.t.len().min(f.eta.len()), |i| f.t[i], t) else {
                    continue;
                };
                if f.active.get(i).copied().unwrap_or(true) {
                    pts.push((f.eta[i][a], f.eta[i][b]));
                }
            }
            pts.retain(|p| p.0.is_finite() && p.1.is_finite());
            if a == 0 && b == 1 && pts.len() > 2 {
                lines.push(Line::new(
                    None,
                    EVENT_GREY,
                    Style::Solid(1),
                    vec![closed_polygon(&pts)],
                ));
            }
            lines.push(Line::new(None, BLACK, Style::Ticks(0.0), vec![pts]));
        }
        panels.push(Panel {
            title: format!("{name} (markers at t = {})", fmt_list(&instants)),
            x_desc: format!("{} (m)", CHANNEL[a]),
            y_desc: if b == 2 {
                "z (m, NED: + down)".into()
            } else {
                format!("{} (m)", CHANNEL[b])
            },
            lines,
            spatial: true,
            ..Panel::default()
        });
    }
    panels
}

fn trigger_times(f: &FollowerSeries, k: usize) -> Vec<f64> {
    let n = f.t.len().min(f.triggered.len());
    (0..n)
        .filter(|&i| f.triggered[i] & (1 << k) != 0 && f.t[i].is_finite())
        .map(|i| f.t[i])
        .collect()
}

fn trigger_raster(focus: Option<&FollowerSeries>, missing: &str, window: (f64, f64)) -> Panel {
    let (w0, w1) = window_or_default(window);
    let mut lines = Vec::new();
    let mut counts = Vec::new();
    if let Some(f) = focus {
        for (k, &color) in PALETTE.iter().enumerate().take(6) {
            let times: Vec<f64> = trigger_times(f, k)
                .into_iter()
                .filter(|t| *t >= w0 && *t <= w1)
                .collect();
            counts.push(times.len().to_string());
            // Triggers closer than a couple of pixels draw the same tick; keep one per bucket.
            let bucket = (w1 - w0) / EVENT_BUCKETS;
            let mut last = f64::NEG_INFINITY;
            let mut pts = Vec::new();
            for t in times {
                if t - last >= bucket {
                    pts.push((t, (k + 1) as f64));
                    last = t;
                }
            }
            lines.push(Line::new(None, color, Style::Ticks(0.35), vec![pts]));
        }
    }
    Panel {
        title: if counts.is_empty() {
            format!("trigger instants, {w0}-{w1} s")
        } else {
            format!(
                "trigger instants, {w0}-{w1} s (count τ1..τ6: {})",
                counts.join(", ")
            )
        },
        x_desc: "t (s)".into(),
        y_desc: "channel".into(),
        lines,
        x_range: Some((w0, w1)),
        y_range: Some((0.4, 6.6)),
        channel_rows: true,
        note: focus.is_none().then(|| missing.to_string()),
        spatial: false,
        paths3d: None,
    }
}

fn interval_panels(
    focus: Option<&FollowerSeries>,
    missing: &str,
    window: (f64, f64),
) -> Vec<Panel> {
    let (w0, w1) = window_or_default(window);
    panel_channels()
        .into_iter()
        .map(|k| {
            let mut title = format!("τ{}", k + 1);
            let mut lines = Vec::new();
            if let Some(f) = focus {
                // An interval belongs to the window when its closing trigger does;
                // the trigger before the window still opens the first one.
                let pts: Seg = trigger_times(f, k)
                    .windows(2)
                    .filter(|w| w[1] >= w0 && w[1] <= w1)
                    .map(|w| (w[1], w[1] - w[0]))
                    .collect();
                // The title's statistics come from every interval, the stems from
                // the longest interval per time bucket (what a reader looks for).
                if let Some((lo, hi)) = finite_range(pts.iter().map(|p| p.1)) {
                    title = format!(
                        "τ{}: {} intervals, min {lo:.3} s, max {hi:.3} s",
                        k + 1,
                        pts.len()
                    );
                }
                let bucket = |t: f64| ((t - w0) / (w1 - w0) * EVENT_BUCKETS).floor();
                let mut kept: Seg = Vec::new();
                for p in pts {
                    match kept.last_mut() {
                        Some(last) if bucket(p.0) == bucket(last.0) => {
                            if p.1 > last.1 {
                                *last = p;
                            }
                        }
                        _ => kept.push(p),
                    }
                }
                lines.push(Line::new(None, PALETTE[k], Style::Stems, vec![kept]));
            }
            let top = finite_range(
                lines
                    .iter()
                    .flat_map(|l| l.segs.iter().flatten().map(|p| p.1)),
            )
            .map_or(1.0, |r| r.1);
            Panel {
                title,
                x_desc: "t (s)".into(),
                y_desc: "interval (s)".into(),
                lines,
                x_range: Some((w0, w1)),
                y_range: Some((0.0, top * 1.1)),
                note: focus.is_none().then(|| missing.to_string()),
                ..Panel::default()
            }
        })
        .collect()
}

// ---------------------------------------------------------------- data shaping

/// One channel of a follower's series against its time, decimated, split at gaps.
fn channel_line(
    f: &FollowerSeries,
    v: &[[f64; 6]],
    k: usize,
    label: &str,
    color: RGBColor,
    style: Style,
) -> Line {
    let n = f.t.len().min(v.len());
    let label = (!label.is_empty()).then(|| label.to_string());
    Line::new(
        label,
        color,
        style,
        segments(n, |i| f.t[i], |i| v[i][k], |_| true),
    )
}

/// Splits samples `0..n` into runs of finite, kept points and decimates each run:
/// the index range is cut into buckets of equal width and each bucket keeps its
/// minimum and maximum (in sample order), so no run exceeds the line's budget
/// and a one-sample spike is still drawn.
fn segments(
    n: usize,
    x: impl Fn(usize) -> f64,
    y: impl Fn(usize) -> f64,
    keep: impl Fn(usize) -> bool,
) -> Vec<Seg> {
    let bucket = (2 * n).div_ceil(MAX_POINTS_PER_LINE).max(1);
    let mut segs = Vec::new();
    let mut cur: Seg = Vec::new();
    let mut lo: Option<(usize, f64, f64)> = None;
    let mut hi: Option<(usize, f64, f64)> = None;
    let flush =
        |cur: &mut Seg, lo: &mut Option<(usize, f64, f64)>, hi: &mut Option<(usize, f64, f64)>| {
            match (lo.take(), hi.take()) {
                (Some(a), Some(b)) if a.0 != b.0 => {
                    let (p, q) = if a.0 < b.0 { (a, b) } else { (b, a) };
                    cur.push((p.1, p.2));
                    cur.push((q.1, q.2));
                }
                (Some(a), _) => cur.push((a.1, a.2)),
                _ => {}
            }
        };
    for i in 0..n {
        if i % bucket == 0 {
            flush(&mut cur, &mut lo, &mut hi);
        }
        let (xi, yi) = (x(i), y(i));
        if !(keep(i) && xi.is_finite() && yi.is_finite()) {
            flush(&mut cur, &mut lo, &mut hi);
            if !cur.is_empty() {
                segs.push(std::mem::take(&mut cur));
            }
            continue;
        }
        if lo.is_none_or(|l| yi < l.2) {
            lo = Some((i, xi, yi));
        }
        if hi.is_none_or(|h| yi > h.2) {
            hi = Some((i, xi, yi));
        }
    }
    flush(&mut cur, &mut lo, &mut hi);
    if !cur.is_empty() {
        segs.push(cur);
    }
    segs
}

/// Like [`segments`] for a parametric path (x-y projections), where min/max
/// per bucket means nothing: keeps every k-th point and each run's last point.
fn path_segments(
    n: usize,
    p: impl Fn(usize) -> (f64, f64),
    keep: impl Fn(usize) -> bool,
) -> Vec<Seg> {
    let valid = |i: usize| {
        let q = p(i);
        keep(i) && q.0.is_finite() && q.1.is_finite()
    };
    strided_runs(n, valid)
        .into_iter()
        .map(|run| run.into_iter().map(&p).collect())
        .collect()
}

/// Indices of the runs of valid samples in `0..n`, each thinned to every k-th
/// sample plus its last, so that all runs together stay within the line budget.
fn strided_runs(n: usize, valid: impl Fn(usize) -> bool) -> Vec<Vec<usize>> {
    let stride = n.div_ceil(MAX_POINTS_PER_LINE).max(1);
    let mut runs = Vec::new();
    let mut cur: Vec<usize> = Vec::new();
    let mut pending = None;
    for i in 0..n {
        if !valid(i) {
            cur.extend(pending.take());
            if !cur.is_empty() {
                runs.push(std::mem::take(&mut cur));
            }
        } else if i % stride == 0 || cur.is_empty() {
            cur.push(i);
            pending = None;
        } else {
            pending = Some(i);
        }
    }
    cur.extend(pending);
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

/// Index of the sample closest to `t`, for time stamps in increasing order.
fn nearest(n: usize, time: impl Fn(usize) -> f64, t: f64) -> Option<usize> {
    if n == 0 {
        return None;
    }
    let (mut lo, mut hi) = (0, n);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if time(mid) < t {
            lo = mid + 1
        } else {
            hi = mid
        }
    }
    let i = lo.min(n - 1);
    Some(if i > 0 && (time(i - 1) - t).abs() < (time(i) - t).abs() {
        i - 1
    } else {
        i
    })
}

/// The points sorted by angle around their centroid and closed: a readable outline.
fn closed_polygon(pts: &[(f64, f64)]) -> Seg {
    let n = pts.len() as f64;
    let cx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let cy = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let mut out = pts.to_vec();
    out.sort_by(|p, q| {
        (p.1 - cy)
            .atan2(p.0 - cx)
            .total_cmp(&(q.1 - cy).atan2(q.0 - cx))
    });
    out.push(out[0]);
    out
}

fn time_span(input: &PlotInput) -> Option<(f64, f64)> {
    let leader = input.leader.iter().map(|s| s.0);
    let followers = input.followers.iter().flat_map(|f| f.t.iter().copied());
    finite_range(leader.chain(followers))
}

fn window_or_default((w0, w1): (f64, f64)) -> (f64, f64) {
    if w0.is_finite() && w1.is_finite() && w1 > w0 {
        (w0, w1)
    } else {
        (0.0, 1.0)
    }
}

fn lighten(c: RGBColor) -> RGBColor {
    let l = |v: u8| ((v as u16 + 2 * 255) / 3) as u8;
    RGBColor(l(c.0), l(c.1), l(c.2))
}

fn fmt_list(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|t| format!("{t:.0} s")).collect();
    if parts.is_empty() {
        "-".into()
    } else {
        parts.join(", ")
    }
}

// ---------------------------------------------------------------- drawing

fn render(
    path: &Path,
    size: (u32, u32),
    title: &str,
    grid: (usize, usize),
    panels: &[Panel],
    events: &[(f64, String)],
) -> Result<()> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled(title, (FONT, 22))?;
        for (i, (area, panel)) in body.split_evenly(grid).iter().zip(panels).enumerate() {
            draw_panel(area, panel, events, i < grid.1)?;
        }
        root.present()?;
    }
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}

fn draw_panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    p: &Panel,
    events: &[(f64, String)],
    label_events: bool,
) -> Result<()> {
    if let Some(paths) = &p.paths3d {
        return draw_3d(area, &p.title, paths);
    }
    let xs = p
        .lines
        .iter()
        .flat_map(|l| l.segs.iter().flatten().map(|q| q.0));
    let ys = p
        .lines
        .iter()
        .flat_map(|l| l.segs.iter().flatten().map(|q| q.1));
    let (x0, x1) = p
        .x_range
        .or_else(|| finite_range(xs).map(|r| pad(r.0, r.1)))
        .unwrap_or((0.0, 1.0));
    let (y0, y1) = p
        .y_range
        .or_else(|| finite_range(ys).map(|r| pad(r.0, r.1)))
        .unwrap_or((-1.0, 1.0));
    let (x0, x1) = if x1 > x0 { (x0, x1) } else { pad(x0, x0) };
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, 16))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let rows = |v: &f64| {
        let r = v.round();
        if (v - r).abs() < 1e-6 && (1.0..=6.0).contains(&r) {
            format!("τ{r}")
        } else {
            String::new()
        }
    };
    let mut mesh = chart.configure_mesh();
    // Light grid lines would multiply the file size for little reading value.
    mesh.max_light_lines(0)
        .bold_line_style(RGBColor(225, 225, 225))
        .x_desc(p.x_desc.as_str())
        .y_desc(p.y_desc.as_str())
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 14));
    if p.channel_rows {
        mesh.y_labels(13).y_label_formatter(&rows);
    }
    mesh.draw()?;

    let events = if p.spatial { &[][..] } else { events };
    for (t, label) in events.iter().filter(|e| e.0 >= x0 && e.0 <= x1) {
        chart.draw_series(DashedLineSeries::new(
            [(*t, y0), (*t, y1)],
            6,
            4,
            EVENT_GREY.stroke_width(1),
        ))?;
        if label_events {
            chart.plotting_area().draw(
                &(EmptyElement::at((*t, y1))
                    + Text::new(
                        label.clone(),
                        (4, 4),
                        (FONT, 12).into_font().color(&EVENT_GREY),
                    )),
            )?;
        }
    }

    let mut any_data = false;
    let mut any_label = false;
    for line in &p.lines {
        let color = line.color;
        let mut labelled = line.label.is_none();
        for seg in line.segs.iter().filter(|s| !s.is_empty()) {
            any_data = true;
            let anno = match line.style {
                Style::Solid(w) => chart
                    .draw_series(LineSeries::new(seg.iter().copied(), color.stroke_width(w)))?,
                Style::Dashed => chart.draw_series(DashedLineSeries::new(
                    seg.iter().copied(),
                    8,
                    5,
                    color.stroke_width(1),
                ))?,
                // Stems and ticks go out as one comb-shaped polyline per line:
                // a few bytes per event instead of an SVG element each.
                Style::Stems => {
                    let comb = seg.iter().flat_map(|&(x, y)| [(x, 0.0), (x, y), (x, 0.0)]);
                    if seg.len() <= MAX_DOTS {
                        chart.draw_series(
                            seg.iter()
                                .map(|&(x, y)| Circle::new((x, y), 2, color.filled())),
                        )?;
                    }
                    chart.draw_series(LineSeries::new(comb, color.stroke_width(1)))?
                }
                Style::Ticks(h) if h > 0.0 => {
                    let comb = seg
                        .iter()
                        .flat_map(|&(x, y)| [(x, y - h), (x, y + h), (x, y - h)]);
                    chart.draw_series(LineSeries::new(comb, color.stroke_width(2)))?
                }
                // Zero height: a marker at each point (trajectory snapshots).
                Style::Ticks(_) => {
                    chart.draw_series(seg.iter().map(|&p| Circle::new(p, 3, color.filled())))?
                }
            };
            if !labelled {
                let label = line.label.clone().unwrap_or_default();
                anno.label(label).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                });
                labelled = true;
                any_label = true;
            }
        }
    }
    if any_label {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(RGBColor(180, 180, 180))
            .label_font((FONT, 12))
            .draw()?;
    }
    if !any_data || p.note.is_some() {
        let note = p.note.clone().unwrap_or_else(|| "no data".into());
        let (w, h) = chart.plotting_area().dim_in_pixel();
        let style = TextStyle::from((FONT, 16).into_font())
            .color(&EVENT_GREY)
            .pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Center,
            ));
        chart.plotting_area().strip_coord_spec().draw(&Text::new(
            note,
            (w as i32 / 2, h as i32 / 2),
            style,
        ))?;
    }
    Ok(())
}

/// 3-D trajectories of every vehicle; plotters' vertical axis is its y, so
/// the NED pose maps to (north, up = −z, east).
fn trajectory_3d(input: &PlotInput, instants: &[f64]) -> Panel {
    let leader = input.leader;
    let mut paths: Vec<Path3> = vec![(
        Some("leader".into()),
        BLACK,
        2,
        path3(leader.len(), |i| leader[i].1, |_| true),
    )];
    for (n, f) in input.followers.iter().enumerate() {
        let active = |i: usize| f.active.get(i).copied().unwrap_or(true);
        let color = PALETTE[n % PALETTE.len()];
        paths.push((
            Some(format!("AUV-{}", f.id)),
            color,
            1,
            path3(f.eta.len(), |i| f.eta[i], active),
        ));
        paths.push((
            None,
            lighten(color),
            1,
            path3(f.eta.len(), |i| f.eta[i], |i| !active(i)),
        ));
    }
    // Snapshot markers as one-point paths: drawn as dots by draw_3d.
    for &t in instants {
        if let Some(i) = nearest(leader.len(), |i| leader[i].0, t) {
            paths.push((None, BLACK, 0, path3(1, |_| leader[i].1, |_| true)));
        }
        for f in input.followers {
            let n = f.t.len().min(f.eta.len());
            if let Some(i) =
                nearest(n, |i| f.t[i], t).filter(|&i| f.active.get(i).copied().unwrap_or(true))
            {
                paths.push((None, BLACK, 0, path3(1, |_| f.eta[i], |_| true)));
            }
        }
    }
    Panel {
        title: "3-D view (x north, y east, up = −z)".into(),
        paths3d: Some(paths),
        ..Panel::default()
    }
}

fn path3(
    n: usize,
    eta: impl Fn(usize) -> [f64; 6],
    keep: impl Fn(usize) -> bool,
) -> Vec<Vec<(f64, f64, f64)>> {
    let valid = |i: usize| keep(i) && eta(i)[..3].iter().all(|v| v.is_finite());
    strided_runs(n, valid)
        .into_iter()
        .map(|run| {
            run.into_iter()
                .map(|i| (eta(i)[0], -eta(i)[2], eta(i)[1]))
                .collect()
        })
        .collect()
}

fn draw_3d(area: &DrawingArea<SVGBackend<'_>, Shift>, title: &str, paths: &[Path3]) -> Result<()> {
    let all = || paths.iter().flat_map(|p| p.3.iter().flatten());
    let range = |f: fn(&(f64, f64, f64)) -> f64| {
        finite_range(all().map(f)).map_or((-1.0, 1.0), |r| pad(r.0, r.1))
    };
    let (x, up, east) = (range(|p| p.0), range(|p| p.1), range(|p| p.2));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 16))
        .margin(10)
        .build_cartesian_3d(x.0..x.1, up.0..up.1, east.0..east.1)?;
    chart.with_projection(|mut pb| {
        pb.yaw = 0.6;
        pb.pitch = 0.35;
        pb.scale = 0.8;
        pb.into_matrix()
    });
    chart
        .configure_axes()
        .light_grid_style(RGBColor(235, 235, 235))
        .max_light_lines(0)
        .label_style((FONT, 11))
        .draw()?;
    let mut any_label = false;
    for (label, color, width, segs) in paths {
        let color = *color;
        let mut labelled = label.is_none();
        for seg in segs.iter().filter(|s| !s.is_empty()) {
            let anno = if *width == 0 {
                chart.draw_series(seg.iter().map(|&p| Circle::new(p, 3, color.filled())))?
            } else {
                chart.draw_series(LineSeries::new(
                    seg.iter().copied(),
                    color.stroke_width(*width),
                ))?
            };
            if !labelled {
                anno.label(label.clone().unwrap_or_default())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                labelled = true;
                any_label = true;
            }
        }
    }
    if any_label {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(RGBColor(180, 180, 180))
            .label_font((FONT, 12))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_split_at_gaps_and_respect_the_budget() {
        let n = 50_000;
        let segs = segments(
            n,
            |i| i as f64,
            |i| {
                if (20_000..20_010).contains(&i) {
                    f64::NAN
                } else {
                    (i as f64).sin()
                }
            },
            |_| true,
        );
        assert_eq!(segs.len(), 2);
        assert!(segs.iter().map(Vec::len).sum::<usize>() <= MAX_POINTS_PER_LINE + 2);
        assert!(segs[0].last().unwrap().0 < 20_000.0 && segs[1][0].0 >= 20_010.0);
        // Short series pass through untouched.
        let short = segments(10, |i| i as f64, |i| i as f64, |_| true);
        assert_eq!(
            short,
            vec![(0..10).map(|i| (i as f64, i as f64)).collect::<Vec<_>>()]
        );
        assert!(segments(5, |_| f64::NAN, |_| 1.0, |_| true).is_empty());
    }

    #[test]
    fn strided_runs_keep_each_runs_last_sample() {
        let runs = strided_runs(10_000, |i| i != 5_000);
        assert_eq!(runs.len(), 2);
        assert_eq!(*runs[0].last().unwrap(), 4_999);
        assert_eq!(*runs[1].last().unwrap(), 9_999);
        assert!(runs.iter().map(Vec::len).sum::<usize>() <= MAX_POINTS_PER_LINE + 4);
    }

    #[test]
    fn nearest_finds_the_closest_sample() {
        let t = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(nearest(4, |i| t[i], 1.4), Some(1));
        assert_eq!(nearest(4, |i| t[i], 1.6), Some(2));
        assert_eq!(nearest(4, |i| t[i], 9.0), Some(3));
        assert_eq!(nearest(4, |i| t[i], -9.0), Some(0));
        assert_eq!(nearest(0, |i| t[i], 1.0), None);
    }
}

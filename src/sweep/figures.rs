//! The sweep's figures, as SVG written by hand: box plots of every metric per controller;
//! every metric against each swept parameter (median per value with its bootstrap 95 %
//! interval, one line per controller); and, for a two-parameter grid, the success rate of
//! every cell per controller with its Wilson interval in the cell's tooltip.
//!
//! Which figures a sweep has is a function of its spec alone ([`catalogue`]), so their names
//! are known before any run finishes; what they show is a function of the records and the
//! report, and the same records give the same bytes (numbers are printed at fixed precision,
//! groups iterate in run order). Nothing here panics on missing data: an empty group, a
//! metric no run has, a single run or a parameter given as JSON objects draws a note where
//! the data would be.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;
use statrs::statistics::{Data, OrderStatistics};

use crate::core::rng;
use crate::figure_style::{FONT, PALETTE, finite_range, pad};

use super::plan::Plan;
use super::record::{METRICS, RunRecord};
use super::report::Report;
use super::spec::Combine;
use super::stats::{self, Described};

/// Stream ids of the bootstrap of values pooled over several points (apart from the
/// report's, which are below `1 << 50`).
const FIGURE_STREAMS: u64 = 1 << 50;
/// Panels per row of a small-multiples figure.
const COLUMNS: usize = 4;
/// One panel, px.
const PANEL_W: f64 = 330.0;
const PANEL_H: f64 = 250.0;
/// Inside a panel: room for the axis labels and the title, px.
const LEFT: f64 = 62.0;
const RIGHT: f64 = 14.0;
const TOP: f64 = 30.0;
const BOTTOM: f64 = 46.0;
/// Above the panels: the figure's title, subtitle and legend, px.
const HEADER: f64 = 78.0;
/// Outliers closer than this on the y axis are drawn once, px: a box of 100 000 runs stays
/// a few hundred elements.
const OUTLIER_RESOLUTION: f64 = 0.5;
/// Whisker reach in interquartile ranges (Tukey 1977).
const WHISKER_IQR: f64 = 1.5;

/// What a figure draws.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// Every metric's box plot per controller, all points together.
    BoxPlots,
    /// Every metric against the swept parameter of that index.
    AgainstParameter(usize),
    /// The success rate over a two-parameter grid, one panel per controller.
    SuccessHeatMap,
}

/// One figure of a sweep: its file name, what it shows and how it is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureSpec {
    /// File name under `figures/`, e.g. `boxplots.svg`.
    pub name: String,
    /// One line saying what it shows.
    pub title: String,
    /// What it draws.
    pub kind: Kind,
}

/// The figures a sweep of this plan has, in a fixed order: the box plots, one figure per
/// swept parameter, and the heat map when the spec is a grid of exactly two parameters.
pub fn catalogue(plan: &Plan) -> Vec<FigureSpec> {
    let mut out = vec![FigureSpec {
        name: "boxplots.svg".into(),
        title: "each metric per controller (box plots over every run)".into(),
        kind: Kind::BoxPlots,
    }];
    let pointers = plan.pointers();
    let mut taken: Vec<String> = vec!["boxplots".into(), "success-heatmap".into()];
    for (k, p) in pointers.iter().enumerate() {
        let mut stem = format!("vs-{}", slug(p));
        if taken.contains(&stem) {
            stem = format!("{stem}-{k}");
        }
        taken.push(stem.clone());
        out.push(FigureSpec {
            name: format!("{stem}.svg"),
            title: format!("each metric against {p} (median and 95 % interval per value)"),
            kind: Kind::AgainstParameter(k),
        });
    }
    if pointers.len() == 2 && plan.spec().combine == Combine::Grid {
        out.push(FigureSpec {
            name: "success-heatmap.svg".into(),
            title: format!(
                "success rate over {} × {} per controller",
                pointers[0], pointers[1]
            ),
            kind: Kind::SuccessHeatMap,
        });
    }
    out
}

/// A pointer as a file-name stem: `/current/mu` is `current-mu`.
fn slug(pointer: &str) -> String {
    let s: String = pointer
        .trim_start_matches('/')
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    if s.is_empty() { "root".into() } else { s }
}

/// The SVG of one figure of the catalogue, drawn from `records` (any subset of the plan's
/// runs, in run order) and their `report`.
pub fn render(plan: &Plan, records: &[RunRecord], report: &Report, figure: &FigureSpec) -> String {
    match figure.kind {
        Kind::BoxPlots => box_plots(plan, records, figure),
        Kind::AgainstParameter(k) => against_parameter(plan, records, report, figure, k),
        Kind::SuccessHeatMap => heat_map(plan, report, figure),
    }
}

/// Writes every figure of the catalogue into `dir/figures/`, each atomically.
pub fn write(
    dir: &Path,
    plan: &Plan,
    records: &[RunRecord],
    report: &Report,
) -> anyhow::Result<()> {
    let figures = dir.join("figures");
    std::fs::create_dir_all(&figures)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", figures.display()))?;
    for f in catalogue(plan) {
        let path = figures.join(&f.name);
        super::runner::write_atomic(&path, render(plan, records, report, &f).as_bytes())
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    }
    Ok(())
}

// ---------------------------------------------------------------- the three figures

fn box_plots(plan: &Plan, records: &[RunRecord], figure: &FigureSpec) -> String {
    let labels = plan.controller_labels();
    let mut svg = Svg::figure(
        plan,
        figure,
        METRICS.len(),
        &format!(
            "{} runs. Box: quartiles (Hyndman-Fan type 8) and median; whiskers: the most extreme runs within {WHISKER_IQR} × IQR of the box; dots: runs beyond (Tukey).",
            records.len()
        ),
        &labels,
    );
    for (m, metric) in METRICS.iter().enumerate() {
        let values: Vec<Vec<f64>> = labels
            .iter()
            .map(|l| {
                records
                    .iter()
                    .filter(|r| r.controller == *l)
                    .filter_map(|r| r.metrics.get(metric))
                    .filter(|x| x.is_finite())
                    .collect()
            })
            .collect();
        let panel = svg.panel(m, metric, "controller", metric);
        let Some((lo, hi)) = finite_range(values.iter().flatten().copied()) else {
            svg.note(&panel, &format!("no run has {metric}"));
            continue;
        };
        let y = Axis::new(pad(lo, hi), (panel.bottom(), panel.top()));
        svg.y_axis(&panel, &y);
        let slot = panel.width() / labels.len().max(1) as f64;
        for (c, (label, xs)) in labels.iter().zip(&values).enumerate() {
            let centre = panel.left() + slot * (c as f64 + 0.5);
            svg.x_label(&panel, centre, label);
            let colour = &colour(c);
            if xs.is_empty() {
                svg.text(
                    centre,
                    panel.bottom() - 12.0,
                    11.0,
                    "middle",
                    "#666",
                    "no values",
                );
                continue;
            }
            let b = Tukey::of(xs);
            let half = (slot * 0.3).min(40.0);
            let tip = format!(
                "{label}: n = {}, median {}, quartiles [{}, {}], whiskers [{}, {}], {} beyond",
                xs.len(),
                num(b.q2),
                num(b.q1),
                num(b.q3),
                num(b.low),
                num(b.high),
                b.outliers.len()
            );
            svg.open_titled(&tip);
            svg.line(centre, y.at(b.low), centre, y.at(b.q1), colour, 1.2);
            svg.line(centre, y.at(b.q3), centre, y.at(b.high), colour, 1.2);
            for w in [b.low, b.high] {
                svg.line(
                    centre - half / 2.0,
                    y.at(w),
                    centre + half / 2.0,
                    y.at(w),
                    colour,
                    1.2,
                );
            }
            svg.rect(
                centre - half,
                y.at(b.q3),
                2.0 * half,
                (y.at(b.q1) - y.at(b.q3)).max(0.5),
                &lighten(c),
                Some(colour),
            );
            svg.line(
                centre - half,
                y.at(b.q2),
                centre + half,
                y.at(b.q2),
                colour,
                2.4,
            );
            svg.close_group();
            let mut last: Option<f64> = None;
            for o in &b.outliers {
                let py = y.at(*o);
                if last.is_some_and(|l| (l - py).abs() < OUTLIER_RESOLUTION) {
                    continue;
                }
                last = Some(py);
                svg.circle(centre, py, 2.2, "none", Some(colour));
            }
            svg.text(
                centre,
                panel.bottom() + 30.0,
                10.0,
                "middle",
                "#444",
                &format!("n = {}", xs.len()),
            );
        }
    }
    svg.finish()
}

/// A box plot's numbers (Tukey 1977; quartiles as the report's quantiles).
struct Tukey {
    q1: f64,
    q2: f64,
    q3: f64,
    /// Whisker ends: the most extreme values within 1.5 IQR of the box.
    low: f64,
    high: f64,
    /// Values beyond the whiskers, ascending.
    outliers: Vec<f64>,
}

impl Tukey {
    /// `xs` non-empty and finite.
    fn of(xs: &[f64]) -> Tukey {
        let mut sorted = xs.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mut data = Data::new(sorted.clone());
        let (q1, q2, q3) = (data.quantile(0.25), data.quantile(0.5), data.quantile(0.75));
        let reach = WHISKER_IQR * (q3 - q1);
        let inside = |x: &&f64| **x >= q1 - reach && **x <= q3 + reach;
        let low = sorted.iter().find(inside).copied().unwrap_or(q1).min(q1);
        let high = sorted
            .iter()
            .rev()
            .find(inside)
            .copied()
            .unwrap_or(q3)
            .max(q3);
        let outliers = sorted
            .iter()
            .filter(|x| **x < low || **x > high)
            .copied()
            .collect();
        Tukey {
            q1,
            q2,
            q3,
            low,
            high,
            outliers,
        }
    }
}

/// A parameter's value as a number, if it is one.
fn numeric(v: &Value) -> Option<f64> {
    v.as_f64().filter(|x| x.is_finite())
}

/// One controller's line in one panel: per parameter value, the median and its interval.
struct Band {
    x: f64,
    median: f64,
    ci: (f64, f64),
    n: usize,
}

fn against_parameter(
    plan: &Plan,
    records: &[RunRecord],
    report: &Report,
    figure: &FigureSpec,
    k: usize,
) -> String {
    let labels = plan.controller_labels();
    let pointer = plan.pointers()[k];
    let skipped = records
        .iter()
        .filter(|r| r.values.get(k).and_then(numeric).is_none())
        .count();
    let mut subtitle = format!(
        "{} runs. Line: median per value of {pointer}; band: percentile-bootstrap 95 % interval of that median ({} resamples).",
        records.len(),
        stats::BOOTSTRAP_RESAMPLES
    );
    if skipped > 0 {
        let _ = write!(
            subtitle,
            " Left out: {skipped} runs whose {pointer} is not a number."
        );
    }
    let mut svg = Svg::figure(plan, figure, METRICS.len(), &subtitle, &labels);
    // Runs by controller and value, values in ascending order; a value's runs are one report
    // group when they share one point, and that group's interval is the report's.
    let mut cells: Vec<BTreeMap<u64, Vec<&RunRecord>>> = vec![BTreeMap::new(); labels.len()];
    for r in records {
        let (Some(c), Some(x)) = (
            labels.iter().position(|l| *l == r.controller),
            r.values.get(k).and_then(numeric),
        ) else {
            continue;
        };
        cells[c].entry(order_key(x)).or_default().push(r);
    }
    let xs_all = finite_range(
        cells
            .iter()
            .flat_map(|m| m.keys().map(|k| from_order_key(*k))),
    );
    for (m, metric) in METRICS.iter().enumerate() {
        let panel = svg.panel(m, metric, pointer, metric);
        let bands: Vec<Vec<Band>> = cells
            .iter()
            .enumerate()
            .map(|(c, by_x)| {
                by_x.iter()
                    .enumerate()
                    .filter_map(|(v, (key, runs))| {
                        let d = described(plan, report, runs, metric, (c, v, m))?;
                        Some(Band {
                            x: from_order_key(*key),
                            median: d.p50,
                            ci: d.median_ci95,
                            n: d.n,
                        })
                    })
                    .collect()
            })
            .collect();
        let (Some(xr), Some(yr)) = (
            xs_all,
            finite_range(
                bands
                    .iter()
                    .flatten()
                    .flat_map(|b| [b.ci.0, b.ci.1, b.median]),
            ),
        ) else {
            let why = if xs_all.is_none() {
                format!("no run with a numeric {pointer}")
            } else {
                format!("no run has {metric}")
            };
            svg.note(&panel, &why);
            continue;
        };
        let x = Axis::new(pad(xr.0, xr.1), (panel.left(), panel.right()));
        let y = Axis::new(pad(yr.0, yr.1), (panel.bottom(), panel.top()));
        svg.y_axis(&panel, &y);
        svg.x_axis(&panel, &x);
        for (c, line) in bands.iter().enumerate() {
            if line.is_empty() {
                continue;
            }
            let colour = &colour(c);
            let mut outline: Vec<(f64, f64)> =
                line.iter().map(|b| (x.at(b.x), y.at(b.ci.1))).collect();
            outline.extend(line.iter().rev().map(|b| (x.at(b.x), y.at(b.ci.0))));
            svg.polygon(&outline, colour, 0.18);
            let centre: Vec<(f64, f64)> =
                line.iter().map(|b| (x.at(b.x), y.at(b.median))).collect();
            svg.polyline(&centre, colour, 1.8);
            for b in line {
                svg.open_titled(&format!(
                    "{}: {pointer} = {}, median {} [{}, {}], n = {}",
                    labels[c],
                    num(b.x),
                    num(b.median),
                    num(b.ci.0),
                    num(b.ci.1),
                    b.n
                ));
                svg.line(
                    x.at(b.x),
                    y.at(b.ci.0),
                    x.at(b.x),
                    y.at(b.ci.1),
                    colour,
                    1.0,
                );
                svg.circle(x.at(b.x), y.at(b.median), 3.0, colour, None);
                svg.close_group();
            }
        }
    }
    svg.finish()
}

/// The median and its interval of `metric` over `runs`: the report's when the runs are one
/// report group (one point), else a seeded bootstrap of the pooled runs.
fn described(
    plan: &Plan,
    report: &Report,
    runs: &[&RunRecord],
    metric: &str,
    (c, v, m): (usize, usize, usize),
) -> Option<Described> {
    let point = runs[0].point;
    if runs.iter().all(|r| r.point == point) {
        let group = report.groups.iter().find(|g| {
            g.point == point && g.controller == runs[0].controller && g.runs == runs.len() as u64
        });
        if let Some(g) = group {
            return g.metrics.get(metric).cloned().flatten();
        }
    }
    let xs: Vec<f64> = runs.iter().filter_map(|r| r.metrics.get(metric)).collect();
    let id = FIGURE_STREAMS + ((c as u64) << 32) + ((v as u64) << 8) + m as u64;
    stats::describe(&xs, &mut rng::stream(plan.spec().seed, id))
}

/// A finite f64 as a key that sorts like the number (IEEE 754 total order on its bits).
fn order_key(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 { !b } else { b | 1 << 63 }
}

fn from_order_key(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// A parameter value as an axis label: numbers in full, anything else as its JSON.
fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(_) => numeric(v).map_or_else(|| v.to_string(), num),
        other => other.to_string(),
    }
}

fn heat_map(plan: &Plan, report: &Report, figure: &FigureSpec) -> String {
    let labels = plan.controller_labels();
    let pointers = plan.pointers();
    let mut svg = Svg::figure(
        plan,
        figure,
        labels.len(),
        &format!(
            "{} runs. Cell: fraction of runs that held their bounds and settled; hover for its Wilson 95 % interval.",
            report.runs
        ),
        &[],
    );
    // The colour scale, in tenths.
    for k in 0..=10 {
        let (fill, _) = sequential(k as f64 / 10.0);
        svg.rect(40.0 + 16.0 * k as f64, 56.0, 16.0, 10.0, &fill, None);
    }
    svg.text(34.0, 65.0, 11.0, "end", "#222", "0");
    svg.text(
        222.0,
        65.0,
        11.0,
        "start",
        "#222",
        "1 = every run held and settled",
    );
    // Each axis: the distinct values in the order the points first take them (the grid's).
    let mut axes: [Vec<Value>; 2] = [Vec::new(), Vec::new()];
    for g in &report.groups {
        for (a, p) in pointers.iter().enumerate() {
            if let Some(v) = g.parameters.get(*p)
                && !axes[a].contains(v)
            {
                axes[a].push(v.clone());
            }
        }
    }
    let z = stats::z95();
    for (c, label) in labels.iter().enumerate() {
        let panel = svg.panel(c, label, pointers[0], pointers[1]);
        if axes[0].is_empty() || axes[1].is_empty() {
            svg.note(&panel, "no runs finished yet");
            continue;
        }
        let w = panel.width() / axes[0].len() as f64;
        let h = panel.height() / axes[1].len() as f64;
        for (i, vx) in axes[0].iter().enumerate() {
            let cx = panel.left() + w * (i as f64 + 0.5);
            svg.x_label(&panel, cx, &value_text(vx));
            for (j, vy) in axes[1].iter().enumerate() {
                let (held, runs) = report
                    .groups
                    .iter()
                    .filter(|g| {
                        g.controller == *label
                            && g.parameters.get(pointers[0]) == Some(vx)
                            && g.parameters.get(pointers[1]) == Some(vy)
                    })
                    .fold((0, 0), |(h, n), g| (h + g.outcomes["held"], n + g.runs));
                let top = panel.bottom() - h * (j as f64 + 1.0);
                let place = format!(
                    "{label}, {} = {}, {} = {}",
                    pointers[0],
                    value_text(vx),
                    pointers[1],
                    value_text(vy)
                );
                match stats::wilson(held, runs, z) {
                    Some((lo, hi)) => {
                        let rate = held as f64 / runs as f64;
                        svg.open_titled(&format!(
                            "{place}: {held} of {runs} held, success rate {rate:.3}, Wilson 95 % [{lo:.3}, {hi:.3}]"
                        ));
                        let (fill, ink) = sequential(rate);
                        svg.rect(cx - w / 2.0, top, w, h, &fill, Some("#ffffff"));
                        svg.text(
                            cx,
                            top + h / 2.0 + 4.0,
                            12.0,
                            "middle",
                            ink,
                            &format!("{rate:.2}"),
                        );
                        svg.close_group();
                    }
                    None => {
                        svg.open_titled(&format!("{place}: no runs"));
                        svg.rect(cx - w / 2.0, top, w, h, "#eeeeee", Some("#ffffff"));
                        svg.text(cx, top + h / 2.0 + 4.0, 12.0, "middle", "#666", "—");
                        svg.close_group();
                    }
                }
            }
        }
        for (j, vy) in axes[1].iter().enumerate() {
            let cy = panel.bottom() - h * (j as f64 + 0.5);
            svg.text(
                panel.left() - 6.0,
                cy + 4.0,
                11.0,
                "end",
                "#222",
                &value_text(vy),
            );
        }
    }
    svg.finish()
}

/// A success rate's cell colour (light yellow at 0 to dark violet at 1, viridis-like, so the
/// order survives grey-scale printing) and the ink that reads on it.
fn sequential(rate: f64) -> (String, &'static str) {
    const STOPS: [(f64, f64, f64); 5] = [
        (253.0, 231.0, 37.0),
        (94.0, 201.0, 98.0),
        (33.0, 145.0, 140.0),
        (59.0, 82.0, 139.0),
        (68.0, 1.0, 84.0),
    ];
    let t = rate.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let k = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - k as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let fill = format!(
        "#{:02x}{:02x}{:02x}",
        mix(a.0, b.0),
        mix(a.1, b.1),
        mix(a.2, b.2)
    );
    (fill, if rate > 0.45 { "#ffffff" } else { "#111111" })
}

// ---------------------------------------------------------------- SVG writing

/// Controller `c`'s colour, as the run figures give follower `c`.
fn colour(c: usize) -> String {
    let (r, g, b) = PALETTE[c % PALETTE.len()];
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// The palette colour a third of the way to white (the run figures' `lighten`).
fn lighten(c: usize) -> String {
    let (r, g, b) = PALETTE[c % PALETTE.len()];
    let l = |v: u8| ((v as u16 + 2 * 255) / 3) as u8;
    format!("#{:02x}{:02x}{:02x}", l(r), l(g), l(b))
}

/// A number as the figures print it in labels and tooltips: four significant digits, no
/// trailing zeros, an exponent outside 0.001 to 999 999.
pub fn num(x: f64) -> String {
    if !x.is_finite() {
        return "—".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor();
    if !(-3.0..6.0).contains(&mag) {
        return format!("{x:.3e}");
    }
    let decimals = (3.0 - mag).max(0.0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// A tick's label with as many decimals as the tick step needs, so neighbouring ticks never
/// print alike (11.002 and 11.004, not 11 and 11).
fn tick_label(t: f64, step: f64) -> String {
    let decimals = -step.log10().floor();
    if !(0.0..=6.0).contains(&decimals) && decimals > 0.0 || t.abs() >= 1e7 {
        return num(t);
    }
    let decimals = decimals.max(0.0) as usize;
    let s = format!("{t:.decimals$}");
    // No "-0" for a tick at zero reached from below.
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_owned()
    } else {
        s
    }
}

/// Text with `& < > "` escaped, for an element or an attribute.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            // Not allowed in XML 1.0 at all.
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// A coordinate, px, at a fixed precision (the bytes must not depend on the platform).
fn px(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.1}")
    } else {
        "0".into()
    }
}

/// A linear map from data to px.
struct Axis {
    data: (f64, f64),
    px: (f64, f64),
}

impl Axis {
    fn new(data: (f64, f64), px: (f64, f64)) -> Axis {
        Axis { data, px }
    }

    fn at(&self, v: f64) -> f64 {
        let (d0, d1) = self.data;
        let t = if d1 > d0 { (v - d0) / (d1 - d0) } else { 0.5 };
        self.px.0 + t * (self.px.1 - self.px.0)
    }

    /// The distance between round ticks (1, 2 or 5 × 10ⁿ), about five across the range; 0
    /// for an empty range.
    fn step(&self) -> f64 {
        let span = self.data.1 - self.data.0;
        if !(span.is_finite() && span > 0.0) {
            return 0.0;
        }
        let raw = span / 5.0;
        let base = 10f64.powf(raw.log10().floor());
        [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * base)
            .find(|s| *s >= raw)
            .unwrap_or(10.0 * base)
    }

    /// The round ticks inside the range.
    fn ticks(&self) -> Vec<f64> {
        let (lo, hi) = self.data;
        let step = self.step();
        if step <= 0.0 {
            return vec![];
        }
        let first = (lo / step).ceil() as i64;
        let last = (hi / step).floor() as i64;
        (first..=last.min(first + 20))
            .map(|k| k as f64 * step)
            .collect()
    }
}

/// Where one panel sits, px.
struct Panel {
    x0: f64,
    y0: f64,
}

impl Panel {
    fn left(&self) -> f64 {
        self.x0 + LEFT
    }
    fn right(&self) -> f64 {
        self.x0 + PANEL_W - RIGHT
    }
    fn top(&self) -> f64 {
        self.y0 + TOP
    }
    fn bottom(&self) -> f64 {
        self.y0 + PANEL_H - BOTTOM
    }
    fn width(&self) -> f64 {
        self.right() - self.left()
    }
    fn height(&self) -> f64 {
        self.bottom() - self.top()
    }
}

/// A figure being written.
struct Svg {
    out: String,
}

impl Svg {
    /// The document, its title, subtitle and legend, for `panels` panels.
    fn figure(
        plan: &Plan,
        figure: &FigureSpec,
        panels: usize,
        subtitle: &str,
        legend: &[&str],
    ) -> Svg {
        let columns = panels.clamp(1, COLUMNS);
        let rows = panels.max(1).div_ceil(COLUMNS);
        let name = plan.spec().name.as_deref().unwrap_or("sweep");
        let heading = format!("{name} — {}", figure.title);
        // Wide enough for the heading and subtitle too (long pointers name the parameters),
        // at about 0.56 em per character.
        let text_width = (heading.chars().count() as f64 * 18.0 * 0.56)
            .max(subtitle.chars().count() as f64 * 11.0 * 0.56)
            + 24.0;
        let width = (PANEL_W * columns as f64).max(text_width.ceil());
        let height = HEADER + PANEL_H * rows as f64;
        let mut out = String::new();
        let _ = write!(
            out,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"{FONT}\">\n",
            w = px(width),
            h = px(height)
        );
        let _ = writeln!(
            out,
            "<title>{}</title>",
            escape(&format!("{name}: {}", figure.title))
        );
        let _ = writeln!(
            out,
            "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>"
        );
        let mut svg = Svg { out };
        svg.text(12.0, 24.0, 18.0, "start", "#111", &heading);
        svg.text(12.0, 44.0, 11.0, "start", "#444", subtitle);
        let mut x = 12.0;
        for (c, label) in legend.iter().enumerate() {
            svg.rect(x, 56.0, 14.0, 10.0, &colour(c), None);
            svg.text(x + 19.0, 65.0, 12.0, "start", "#222", label);
            x += 30.0 + 7.0 * label.chars().count() as f64;
        }
        svg
    }

    /// Panel `k`'s frame, title and axis names.
    fn panel(&mut self, k: usize, title: &str, x_name: &str, y_name: &str) -> Panel {
        let p = Panel {
            x0: PANEL_W * (k % COLUMNS) as f64,
            y0: HEADER + PANEL_H * (k / COLUMNS) as f64,
        };
        let _ = writeln!(
            self.out,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999999\"/>",
            px(p.left()),
            px(p.top()),
            px(p.width()),
            px(p.height())
        );
        self.text(
            (p.left() + p.right()) / 2.0,
            p.y0 + 20.0,
            13.0,
            "middle",
            "#111",
            title,
        );
        self.text(
            (p.left() + p.right()) / 2.0,
            p.bottom() + 42.0,
            11.0,
            "middle",
            "#444",
            x_name,
        );
        let (yx, yy) = (p.x0 + 12.0, (p.top() + p.bottom()) / 2.0);
        let _ = writeln!(
            self.out,
            "<text x=\"{x}\" y=\"{y}\" font-size=\"11\" text-anchor=\"middle\" fill=\"#444\" transform=\"rotate(-90 {x} {y})\">{}</text>",
            escape(y_name),
            x = px(yx),
            y = px(yy)
        );
        p
    }

    fn note(&mut self, p: &Panel, text: &str) {
        self.text(
            (p.left() + p.right()) / 2.0,
            (p.top() + p.bottom()) / 2.0,
            12.0,
            "middle",
            "#666",
            text,
        );
    }

    fn y_axis(&mut self, p: &Panel, y: &Axis) {
        let step = y.step();
        for t in y.ticks() {
            let py = y.at(t);
            self.line(p.left() - 4.0, py, p.right(), py, "#e3e3e3", 0.8);
            self.text(
                p.left() - 6.0,
                py + 4.0,
                10.0,
                "end",
                "#333",
                &tick_label(t, step),
            );
        }
    }

    fn x_axis(&mut self, p: &Panel, x: &Axis) {
        let step = x.step();
        for t in x.ticks() {
            let pxv = x.at(t);
            self.line(pxv, p.top(), pxv, p.bottom() + 4.0, "#e3e3e3", 0.8);
            self.text(
                pxv,
                p.bottom() + 16.0,
                10.0,
                "middle",
                "#333",
                &tick_label(t, step),
            );
        }
    }

    fn x_label(&mut self, p: &Panel, x: f64, text: &str) {
        self.text(x, p.bottom() + 16.0, 11.0, "middle", "#222", text);
    }

    fn text(&mut self, x: f64, y: f64, size: f64, anchor: &str, fill: &str, text: &str) {
        let _ = writeln!(
            self.out,
            "<text x=\"{}\" y=\"{}\" font-size=\"{size}\" text-anchor=\"{anchor}\" fill=\"{fill}\">{}</text>",
            px(x),
            px(y),
            escape(text)
        );
    }

    fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, stroke: &str, width: f64) {
        let _ = writeln!(
            self.out,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{stroke}\" stroke-width=\"{width}\"/>",
            px(x1),
            px(y1),
            px(x2),
            px(y2)
        );
    }

    fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, stroke: Option<&str>) {
        let stroke = stroke.map_or(String::new(), |s| format!(" stroke=\"{s}\""));
        let _ = writeln!(
            self.out,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{fill}\"{stroke}/>",
            px(x),
            px(y),
            px(w),
            px(h)
        );
    }

    fn circle(&mut self, x: f64, y: f64, r: f64, fill: &str, stroke: Option<&str>) {
        let stroke = stroke.map_or(String::new(), |s| format!(" stroke=\"{s}\""));
        let _ = writeln!(
            self.out,
            "<circle cx=\"{}\" cy=\"{}\" r=\"{r}\" fill=\"{fill}\"{stroke}/>",
            px(x),
            px(y)
        );
    }

    fn points(pts: &[(f64, f64)]) -> String {
        pts.iter()
            .map(|(x, y)| format!("{},{}", px(*x), px(*y)))
            .collect::<Vec<_>>()
            .join(" ")
    }

    fn polyline(&mut self, pts: &[(f64, f64)], stroke: &str, width: f64) {
        let _ = writeln!(
            self.out,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{stroke}\" stroke-width=\"{width}\"/>",
            Svg::points(pts)
        );
    }

    fn polygon(&mut self, pts: &[(f64, f64)], fill: &str, opacity: f64) {
        let _ = writeln!(
            self.out,
            "<polygon points=\"{}\" fill=\"{fill}\" fill-opacity=\"{opacity}\" stroke=\"none\"/>",
            Svg::points(pts)
        );
    }

    /// A group whose tooltip (its `<title>`) is `tip`; closed by [`Svg::close_group`].
    fn open_titled(&mut self, tip: &str) {
        let _ = writeln!(self.out, "<g><title>{}</title>", escape(tip));
    }

    fn close_group(&mut self) {
        self.out.push_str("</g>\n");
    }

    fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_keys_sort_like_numbers_and_invert() {
        let xs = [-3.5, -0.0, 0.0, 1e-9, 2.0, 1e300];
        for w in xs.windows(2) {
            assert!(order_key(w[0]) <= order_key(w[1]), "{w:?}");
        }
        for x in xs {
            assert_eq!(from_order_key(order_key(x)).to_bits(), x.to_bits());
        }
    }

    #[test]
    fn tukey_whiskers_stop_at_the_last_run_inside_the_fences() {
        // 1..=9 and 30: type-8 quartiles of ten values are 2.9167 and 8.0833 (h = 2.9167 and
        // 8.0833), IQR 5.1667, upper fence 15.83: 9 is the whisker, 30 the outlier.
        let mut xs: Vec<f64> = (1..=9).map(f64::from).collect();
        xs.push(30.0);
        let b = Tukey::of(&xs);
        assert!((b.q1 - 35.0 / 12.0).abs() < 1e-9, "{}", b.q1);
        assert_eq!((b.low, b.high), (1.0, 9.0));
        assert_eq!(b.outliers, vec![30.0]);
        let one = Tukey::of(&[4.0]);
        assert_eq!(
            (one.q1, one.q2, one.q3, one.low, one.high),
            (4.0, 4.0, 4.0, 4.0, 4.0)
        );
        assert!(one.outliers.is_empty());
    }

    #[test]
    fn numbers_and_text_print_safely() {
        assert_eq!(num(1.5), "1.5");
        assert_eq!(num(20.0), "20");
        assert_eq!(num(0.012345), "0.01235");
        assert_eq!(num(1234567.0), "1.235e6");
        assert_eq!(tick_label(11.002, 0.002), "11.002");
        assert_eq!(tick_label(-0.0000001, 0.5), "0.0");
        assert_eq!(tick_label(4000.0, 2000.0), "4000");
        assert_eq!(escape("a < b & \"c\""), "a &lt; b &amp; &quot;c&quot;");
        assert_eq!(slug("/followers/2/rho0"), "followers-2-rho0");
        assert_eq!(sequential(0.0).0, "#fde725");
        assert_eq!(sequential(1.0).0, "#440154");
    }
}

//! The run figures (`auvswarm::cli::plots`): every file is written and well formed,
//! long series are decimated, NaN gaps stay gaps, and missing data degrades to
//! placeholder text instead of an error.

use std::f64::consts::PI;
use std::path::Path;

use auvswarm::cli::plots::{
    FollowerSeries, MAX_POINTS_PER_LINE, PlotInput, write_comparison, write_figures,
};

const TITLE: &str = "synthetic — ppfntsmc, seed 1";
/// stroke colour of the formation error in Fig. 13 and of the true values in Fig. 11.
const ERR_GREEN: &str = "#2CA02C";
const TRUE_BLUE: &str = "#1F77B4";
/// fill colour of the markers where the error crossed its bound in Fig. 13.
const EST_RED: &str = "#D62728";

/// Sinusoids for every channel of follower `id`, `n` samples over 100 s; when
/// `gap`, the follower leaves the formation from 40 % to 55 % of the run (z1 NaN).
fn follower(id: u32, n: usize, gap: bool) -> FollowerSeries {
    let dt = 100.0 / n as f64;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let six = |f: &dyn Fn(f64, usize) -> f64| -> Vec<[f64; 6]> {
        t.iter()
            .map(|&t| std::array::from_fn(|k| f(t, k)))
            .collect()
    };
    let off = id as f64;
    let out = |t: f64| gap && (40.0..55.0).contains(&t);
    let rho = |t: f64| 10.0 * (-t / 8.0).exp() + 0.1;
    FollowerSeries {
        id,
        // The leader's path plus a slot offset and a decaying transient.
        eta: six(&|t, k| {
            let slot = [
                -3.0 * (off / 2.0).ceil(),
                4.0 * if id.is_multiple_of(2) { 1.0 } else { -1.0 },
                0.5 * off,
                0.0,
                0.0,
                0.0,
            ][k];
            let lead = [0.5 * t, (0.1 * t).sin(), 1.0, 0.0, 0.0, 0.1 * t][k];
            lead + slot + (2.0 + off) * (-t / 6.0).exp() * (0.5 * t + k as f64).cos()
        }),
        x2_true: six(&|t, k| (0.3 * t + k as f64).cos()),
        x2_hat: six(&|t, k| (0.3 * t + k as f64).cos() + 0.05 * (5.0 * t).sin()),
        dl_true: six(&|t, k| 2.0 * (0.5 * t + k as f64).sin()),
        dl_hat: six(&|t, k| 2.0 * (0.5 * t + k as f64).sin() + 0.1 * (7.0 * t).cos()),
        z1: six(&|t, k| {
            if out(t) {
                f64::NAN
            } else {
                0.8 * rho(t) * (t + k as f64).sin()
            }
        }),
        lower: six(&|t, _| if out(t) { f64::NAN } else { -rho(t) }),
        upper: six(&|t, _| if out(t) { f64::NAN } else { rho(t) }),
        tau: six(&|t, k| {
            (400.0 * (-t / 5.0).exp() * (2.0 * PI * t / 7.0 + k as f64).sin()).clamp(-300.0, 300.0)
        }),
        // Channel k fires every k + 2 samples, so each has its own rhythm.
        triggered: (0..n)
            .map(|i| {
                (0..6)
                    .filter(|k| i.is_multiple_of(k + 2))
                    .fold(0u8, |b, k| b | (1 << k))
            })
            .collect(),
        active: t.iter().map(|&t| !out(t)).collect(),
        violation: vec![false; n],
        t,
    }
}

fn leader(n: usize) -> Vec<(f64, [f64; 6])> {
    let dt = 100.0 / n as f64;
    (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            (t, [0.5 * t, (0.1 * t).sin(), 1.0, 0.0, 0.0, 0.1 * t])
        })
        .collect()
}

fn events() -> Vec<(f64, String)> {
    vec![
        (20.0, "comm loss AUV-1".into()),
        (70.0, "formation change".into()),
    ]
}

fn input<'a>(
    leader: &'a [(f64, [f64; 6])],
    followers: &'a [FollowerSeries],
    events: &'a [(f64, String)],
) -> PlotInput<'a> {
    PlotInput {
        title: TITLE,
        leader,
        followers,
        tau_max: [300.0; 6],
        focus: 2,
        trigger_window: (20.0, 30.0),
        events,
    }
}

/// Tags open and close in order; the document is one `<svg>` element.
fn assert_well_formed(path: &Path, svg: &str) {
    assert!(
        svg.starts_with("<svg"),
        "{}: does not start with <svg",
        path.display()
    );
    let mut stack: Vec<&str> = Vec::new();
    let mut rest = svg;
    while let Some(start) = rest.find('<') {
        let end = rest[start..]
            .find('>')
            .unwrap_or_else(|| panic!("{}: unclosed '<'", path.display()))
            + start;
        let tag = &rest[start + 1..end];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop(),
                Some(name.trim()),
                "{}: mismatched </{name}>",
                path.display()
            );
        } else if !tag.ends_with('/') && !tag.starts_with('?') && !tag.starts_with('!') {
            stack.push(tag.split_whitespace().next().unwrap_or(""));
        }
        rest = &rest[end + 1..];
    }
    assert!(
        stack.is_empty(),
        "{}: unclosed tags {stack:?}",
        path.display()
    );
    assert!(svg.trim_end().ends_with("</svg>"));
}

/// The pixel points of every polyline drawn in `color`.
fn polylines(svg: &str, color: &str) -> Vec<Vec<(i32, i32)>> {
    svg.lines()
        .filter(|l| l.starts_with("<polyline") && l.contains(&format!("stroke=\"{color}\"")))
        .map(|l| {
            let pts = l
                .split("points=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            pts.split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

const EXPECTED: [(&str, &[&str]); 10] = [
    (
        "fig08_trajectory.svg",
        &[
            "Fig. 8 trajectories",
            "top view",
            "side view x-z",
            "3-D view",
            "leader",
            "AUV-5",
        ],
    ),
    (
        "fig09_positions.svg",
        &[
            "Fig. 9 positions",
            "x (m)",
            "t (s)",
            "AUV-1 (out of formation)",
        ],
    ),
    ("fig10_angles.svg", &["Fig. 10 angles", "ψ (rad)"]),
    (
        "fig11_disturbance.svg",
        &[
            "Fig. 11 lumped disturbance",
            "AUV-2",
            "true Dl",
            "estimate",
            "m/s²",
            "rad/s²",
        ],
    ),
    (
        "fig12_velocity.svg",
        &["Fig. 12 earth-frame velocity", "estimate", "m/s"],
    ),
    (
        "fig13_error_bounds.svg",
        &["Fig. 13 formation error", "bounds", "error z1"],
    ),
    (
        "fig14_control.svg",
        &["Fig. 14 control force and torque", "±τ_max", "(N)", "(N·m)"],
    ),
    (
        "fig15_trigger_instants.svg",
        &["Fig. 15 event-trigger instants", "20-30 s", "τ1", "τ6"],
    ),
    (
        "fig16_trigger_intervals.svg",
        &[
            "Fig. 16 inter-event intervals",
            "interval (s)",
            "max 0.350 s",
        ],
    ),
    (
        "errors_all_followers.svg",
        &["Formation error of every follower", "AUV-3"],
    ),
];

#[test]
fn every_figure_is_written_well_formed_and_labelled() {
    let dir = tempfile::tempdir().unwrap();
    let leader = leader(2000);
    let followers: Vec<_> = (1..=5).map(|id| follower(id, 2000, id == 1)).collect();
    let events = events();
    let written = write_figures(dir.path(), &input(&leader, &followers, &events)).unwrap();
    let names: Vec<_> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_str().unwrap().to_string())
        .collect();
    assert_eq!(names, EXPECTED.map(|e| e.0.to_string()));
    for (path, (_, labels)) in written.iter().zip(EXPECTED) {
        let svg = std::fs::read_to_string(path).unwrap();
        assert_well_formed(path, &svg);
        assert!(svg.contains(TITLE), "{}: no run title", path.display());
        for label in labels {
            assert!(svg.contains(label), "{}: missing {label:?}", path.display());
        }
    }
    // Event markers are labelled on the time-series figures.
    let positions = std::fs::read_to_string(dir.path().join("fig09_positions.svg")).unwrap();
    assert!(positions.contains("comm loss AUV-1") && positions.contains("formation change"));
}

#[test]
fn long_series_are_decimated_and_stay_small() {
    let n = 100_000;
    let dir = tempfile::tempdir().unwrap();
    let leader = leader(n);
    let followers: Vec<_> = (1..=5).map(|id| follower(id, n, id == 1)).collect();
    let written = write_figures(dir.path(), &input(&leader, &followers, &[])).unwrap();
    for path in &written {
        let svg = std::fs::read_to_string(path).unwrap();
        // Undecimated, one 100k-sample line alone is about 1 MB of points.
        assert!(
            svg.len() < 1_000_000,
            "{}: {} bytes",
            path.display(),
            svg.len()
        );
        for line in svg.lines().filter(|l| l.starts_with("<polyline")) {
            let points = line
                .split("points=\"")
                .nth(1)
                .unwrap()
                .split_whitespace()
                .count();
            assert!(
                points <= MAX_POINTS_PER_LINE + 2,
                "{}: polyline of {points} points",
                path.display()
            );
        }
    }
}

#[test]
fn decimation_keeps_a_one_sample_spike() {
    let n = 100_000;
    let dir = tempfile::tempdir().unwrap();
    let mut f = follower(2, n, false);
    for d in &mut f.dl_true {
        *d = [0.0; 6];
    }
    f.dl_true[n / 2 + 17][0] = 1000.0;
    let followers = [f];
    write_figures(dir.path(), &input(&[], &followers, &[])).unwrap();
    let svg = std::fs::read_to_string(dir.path().join("fig11_disturbance.svg")).unwrap();
    // Channel x is the first panel: its true line is the first long blue polyline.
    let line = polylines(&svg, TRUE_BLUE)
        .into_iter()
        .find(|p| p.len() > 100)
        .unwrap();
    let ys: Vec<i32> = line.iter().map(|p| p.1).collect();
    let spread = ys.iter().max().unwrap() - ys.iter().min().unwrap();
    assert!(spread > 100, "spike lost: y spread {spread} px");
}

#[test]
fn nan_gaps_split_lines_instead_of_drawing_to_zero() {
    let dir = tempfile::tempdir().unwrap();
    let followers = [follower(2, 5000, true)];
    write_figures(dir.path(), &input(&[], &followers, &[])).unwrap();
    let svg = std::fs::read_to_string(dir.path().join("fig13_error_bounds.svg")).unwrap();
    // Legend samples are two-point polylines; the data lines are long.
    let lines: Vec<_> = polylines(&svg, ERR_GREEN)
        .into_iter()
        .filter(|p| p.len() > 2)
        .collect();
    assert_eq!(
        lines.len(),
        12,
        "six channels, each split in two by the gap"
    );
    for pair in lines.chunks(2) {
        let (before, after) = (&pair[0], &pair[1]);
        let end = before.iter().map(|p| p.0).max().unwrap();
        let start = after.iter().map(|p| p.0).min().unwrap();
        // 15 % of a ~600 px wide panel: the gap is drawn as a gap.
        assert!(start - end > 50, "gap of {} px", start - end);
        // A NaN cast to a pixel lands at the panel's corner, far outside the data's x.
        assert!(
            before.iter().chain(after).all(|p| p.0 > 50),
            "a point at the origin"
        );
    }
}

#[test]
fn comparison_overlays_both_controllers_with_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let a: Vec<_> = (1..=3).map(|id| follower(id, 3000, false)).collect();
    let b: Vec<_> = (1..=3).map(|id| follower(id, 3000, true)).collect();
    let events = events();
    let path =
        write_comparison(dir.path(), ("PPFNFTSMC", &a), ("FTITSMC", &b), 2, &events).unwrap();
    assert_eq!(path.file_name().unwrap(), "fig17_comparison.svg");
    let svg = std::fs::read_to_string(&path).unwrap();
    assert_well_formed(&path, &svg);
    for label in [
        "Fig. 17",
        "AUV-2",
        "PPFNFTSMC",
        "FTITSMC",
        "bounds (PPFNFTSMC)",
        "comm loss AUV-1",
        "z1_ψ (rad)",
    ] {
        assert!(svg.contains(label), "missing {label:?}");
    }
}

/// Documented choice: missing data is not an error; every file is still
/// written and the empty panels say why.
#[test]
fn empty_or_unknown_data_writes_placeholders() {
    let dir = tempfile::tempdir().unwrap();
    let written = write_figures(dir.path(), &input(&[], &[], &[])).unwrap();
    assert_eq!(written.len(), EXPECTED.len());
    for path in &written {
        let svg = std::fs::read_to_string(path).unwrap();
        assert_well_formed(path, &svg);
        assert!(
            svg.contains("no data") || svg.contains("AUV-2 not in the data"),
            "{}",
            path.display()
        );
    }
    let path = write_comparison(dir.path(), ("a", &[]), ("b", &[]), 2, &[]).unwrap();
    assert!(
        std::fs::read_to_string(path)
            .unwrap()
            .contains("AUV-2 not in the data")
    );
}

#[test]
fn all_nan_and_ragged_series_do_not_panic() {
    let dir = tempfile::tempdir().unwrap();
    let mut f = follower(2, 500, false);
    for v in [&mut f.z1, &mut f.lower, &mut f.upper, &mut f.dl_hat] {
        v.iter_mut().for_each(|s| *s = [f64::NAN; 6]);
    }
    f.tau.truncate(10);
    f.triggered.clear();
    f.active.truncate(3);
    f.eta[7] = [f64::INFINITY; 6];
    let followers = [f, follower(4, 1, false)];
    let bad_window = PlotInput {
        trigger_window: (30.0, 20.0),
        tau_max: [f64::NAN; 6],
        ..input(&[], &followers, &[])
    };
    let written = write_figures(dir.path(), &bad_window).unwrap();
    for path in &written {
        assert_well_formed(path, &std::fs::read_to_string(path).unwrap());
    }
}

#[test]
#[ignore = "writes the figures of a 100k-sample run to PLOTS_DIR for viewing"]
fn render_for_viewing() {
    let dir = std::env::var("PLOTS_DIR").unwrap();
    let n = 10_000;
    let leader = leader(n);
    let mut followers: Vec<_> = (1..=5).map(|id| follower(id, n, id == 1)).collect();
    // Irregular triggers, as an event trigger gives: a fixed hash of (sample, channel).
    for f in &mut followers {
        for (i, b) in f.triggered.iter_mut().enumerate() {
            *b = (0..6)
                .filter(|&k| (i as u64 * 2_654_435_761 + k * 40_503) % 1000 < 150 + 60 * k)
                .fold(0, |b, k| b | (1 << k));
        }
    }
    let events = events();
    for p in write_figures(Path::new(&dir), &input(&leader, &followers, &events)).unwrap() {
        println!("{} {}", p.display(), std::fs::metadata(&p).unwrap().len());
    }
    write_comparison(
        Path::new(&dir),
        ("PPFNFTSMC", &followers),
        ("FTITSMC", &followers[1..]),
        2,
        &events,
    )
    .unwrap();
}

/// The red markers (circles) of an SVG.
fn red_circles(svg: &str) -> usize {
    svg.lines()
        .filter(|l| l.starts_with("<circle") && l.contains(&format!("fill=\"{EST_RED}\"")))
        .count()
}

#[test]
fn fig13_marks_where_the_error_crossed_its_bound() {
    let leader = leader(2000);
    let events = events();
    let mut followers = vec![follower(2, 2000, false)];
    let dir = tempfile::tempdir().unwrap();
    write_figures(dir.path(), &input(&leader, &followers, &events)).unwrap();
    let clean = std::fs::read_to_string(dir.path().join("fig13_error_bounds.svg")).unwrap();
    assert_eq!(red_circles(&clean), 0);
    assert!(!clean.contains("bound crossed"));

    // One sample past the upper bound on x, flagged as the engine flags it.
    let f = &mut followers[0];
    f.z1[500][0] = 1.5 * f.upper[500][0];
    f.violation[500] = true;
    write_figures(dir.path(), &input(&leader, &followers, &events)).unwrap();
    let svg = std::fs::read_to_string(dir.path().join("fig13_error_bounds.svg")).unwrap();
    assert!(svg.contains("bound crossed"), "legend names the marker");
    // On channel x only: the other five panels show no crossing.
    assert_eq!(red_circles(&svg), 1);
}

//! The paper's Table 5 (event-trigger counts per follower and channel, 10,000 samples) against the
//! `paper` preset run with each reading of the ocean current (`current.discretisation`: `sample`
//! and `continuous`), plus a summary over seeds: trigger ratios, bound violations, the smallest
//! bound margin, the current's spread, the lumped disturbance of AUV-2 (the paper's Fig. 11) and
//! AUV-2's inter-event intervals over 20-30 s (Fig. 15-16).
//!
//! `cargo run --release --example table5 [-- --seeds N]` (100 seeds unless told) prints markdown
//! on stdout and progress on stderr; `docs/table5.md` quotes its output.
//!
//! Only the scenario's JSON form, `Simulation`, its summary and its telemetry rows are used, so
//! the program follows the engine through internal changes.

use auvswarm::core::scenario::{self, Scenario};
use auvswarm::core::sim::{SimStatus, Simulation, VehicleState};

/// The paper's Table 5: trigger counts of AUV-2..5 (columns) for τ1..τ6 (rows), of 10,000 samples.
const PAPER_TABLE5: [[u64; 4]; 6] = [
    [5092, 5484, 4158, 2269],
    [3436, 4918, 2894, 3862],
    [3510, 5390, 1762, 4093],
    [3263, 3968, 4099, 4229],
    [2473, 3812, 5287, 2758],
    [4077, 5051, 4797, 4670],
];
/// The followers of Table 5 (AUV-1 loses communication at 20 s and is left out of it).
const TABLE5_IDS: [u32; 4] = [2, 3, 4, 5];
const PAPER_SAMPLES: f64 = 10_000.0;
const READINGS: [&str; 2] = ["sample", "continuous"];
/// The follower of Fig. 11 and the events its text mentions (topology change, formation change).
const FIG11_ID: u32 = 2;
const FIG11_EVENTS_S: [f64; 2] = [20.0, 70.0];
/// A time with no event nearby (after the 20 s rebuild has settled, before AUV-4's 50 s fault).
const QUIET_S: f64 = 40.0;
/// The window of the paper's Fig. 15-16 (AUV-2's triggering instants and intervals), s.
const FIG15_FROM_S: f64 = 20.0;
const FIG15_TO_S: f64 = 30.0;
/// Window after an instant over which the swing of Dl is measured, s.
const SWING_WINDOW_S: f64 = 3.0;

/// What one run contributes.
struct RunResult {
    status: SimStatus,
    /// Trigger counts of AUV-2..5, [follower][channel].
    triggers: [[u64; 6]; 4],
    /// Trigger ratio of AUV-2..5 (triggers over active samples), [follower][channel].
    ratio: [[f64; 6]; 4],
    /// AUV-1's counts and ratios over its active samples (it is lost at 20 s).
    auv1: Option<([u64; 6], [f64; 6])>,
    /// Bound exits per follower id.
    violations: Vec<(u32, u64)>,
    /// Smallest `min(upper − z1, z1 − lower) / ρ` over active samples and channels (1 − |z1|/ρ
    /// for the symmetric funnel; negative = outside).
    min_margin: f64,
    /// Follower and time of the smallest margin.
    min_margin_at: (u32, f64),
    /// Mean and standard deviation of the current speed Vc, m/s.
    vc_mean: f64,
    vc_std: f64,
    /// AUV-2's Dl per channel.
    fig11: Fig11,
    /// AUV-2's triggers per channel over 20-30 s (the paper's Fig. 15-16): count and longest gap, s.
    fig15: [(u64, f64); 6],
}

/// The lumped disturbance of AUV-2 (m/s² for channels 1-3, rad/s² for 4-6, earth frame).
#[derive(Clone, Copy)]
struct Fig11 {
    /// RMS of Dl over t ≥ 5 s.
    rms: [f64; 6],
    /// Largest |Dl| over t ≥ 5 s.
    peak: [f64; 6],
    /// Sample-to-sample noise: RMS of the first difference over 30-60 s, divided by √2.
    noise: [f64; 6],
    /// Largest |Dl(t) − mean of Dl over the second before| within 3 s of 20 s, 70 s, 40 s (quiet).
    swing: [[f64; 6]; 3],
    /// RMS of the estimate error D̂l − Dl over t ≥ 5 s.
    err_rms: [f64; 6],
    /// Largest |D̂l − Dl| within 3 s of 20 s, 70 s, 40 s (quiet).
    err_swing: [[f64; 6]; 3],
}

fn scenario_with(reading: &str) -> Scenario {
    // Through the scenario's JSON form (the documented file format), not the engine's types.
    let mut v = serde_json::to_value(scenario::paper()).expect("the preset serialises");
    v["current"]["discretisation"] = serde_json::Value::from(reading);
    serde_json::from_value(v).expect("the preset with either reading is a valid scenario")
}

fn run(reading: &str, seed: u64) -> RunResult {
    let mut sim = Simulation::new(scenario_with(reading), Some(seed)).expect("valid scenario");
    sim.run_to_end();
    let summary = sim.summary();
    let mut triggers = [[0u64; 6]; 4];
    let mut ratio = [[0.0; 6]; 4];
    let mut auv1 = None;
    for f in &summary.followers {
        if let Some(j) = TABLE5_IDS.iter().position(|&id| id == f.id) {
            triggers[j] = f.triggers;
            ratio[j] = f.trigger_ratio;
        } else if f.id == 1 {
            auv1 = Some((f.triggers, f.trigger_ratio));
        }
    }
    let violations = summary
        .followers
        .iter()
        .map(|f| (f.id, f.bound_exits))
        .collect();
    let rows: Vec<&VehicleState> = sim.telemetry().iter().collect();
    let (min_margin, min_margin_at) = smallest_margin(&rows);
    let (vc_mean, vc_std) = current_speed(&rows);
    RunResult {
        status: summary.status,
        triggers,
        ratio,
        auv1,
        violations,
        min_margin,
        min_margin_at,
        vc_mean,
        vc_std,
        fig11: fig11(&rows),
        fig15: fig15(&rows),
    }
}

fn smallest_margin(rows: &[&VehicleState]) -> (f64, (u32, f64)) {
    let mut best = (f64::INFINITY, (0, 0.0));
    for r in rows.iter().filter(|r| r.active) {
        let (Some(z1), Some(lower), Some(upper), Some(rho)) = (r.z1, r.lower, r.upper, r.rho)
        else {
            continue;
        };
        for k in 0..6 {
            let (z, lo, hi, rho) = (z1[k], lower[k], upper[k], rho[k]);
            if !(z.is_finite() && rho > 0.0) {
                continue;
            }
            let m = (hi - z).min(z - lo) / rho;
            if m < best.0 {
                best = (m, (r.vehicle, r.t));
            }
        }
    }
    best
}

fn current_speed(rows: &[&VehicleState]) -> (f64, f64) {
    // The current is one field for the swarm: one follower's rows give every sample once. The
    // preset's current flows toward 30° (north component positive), so the sign of x is Vc's.
    let first = rows.first().map_or(0, |r| r.vehicle);
    let vc: Vec<f64> = rows
        .iter()
        .filter(|r| r.vehicle == first)
        .map(|r| r.vc[0].hypot(r.vc[1]) * r.vc[0].signum())
        .collect();
    mean_std(&vc)
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

fn fig11(rows: &[&VehicleState]) -> Fig11 {
    let auv: Vec<&VehicleState> = rows
        .iter()
        .copied()
        .filter(|r| r.vehicle == FIG11_ID)
        .collect();
    let mut out = Fig11 {
        rms: [0.0; 6],
        peak: [0.0; 6],
        noise: [0.0; 6],
        swing: [[0.0; 6]; 3],
        err_rms: [0.0; 6],
        err_swing: [[0.0; 6]; 3],
    };
    let settled: Vec<&VehicleState> = auv.iter().copied().filter(|r| r.t >= 5.0).collect();
    let n = settled.len().max(1) as f64;
    let quiet: Vec<&VehicleState> = auv
        .iter()
        .copied()
        .filter(|r| (30.0..60.0).contains(&r.t))
        .collect();
    for k in 0..6 {
        out.rms[k] = (settled.iter().map(|r| r.dl_true[k].powi(2)).sum::<f64>() / n).sqrt();
        out.peak[k] = settled
            .iter()
            .map(|r| r.dl_true[k].abs())
            .fold(0.0, f64::max);
        out.err_rms[k] = (settled
            .iter()
            .map(|r| (r.dl_hat[k] - r.dl_true[k]).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let d: Vec<f64> = quiet
            .windows(2)
            .map(|w| w[1].dl_true[k] - w[0].dl_true[k])
            .collect();
        let nd = d.len().max(1) as f64;
        out.noise[k] = (d.iter().map(|x| x * x).sum::<f64>() / nd / 2.0).sqrt();
        for (j, &te) in FIG11_EVENTS_S.iter().chain([QUIET_S].iter()).enumerate() {
            let before: Vec<f64> = auv
                .iter()
                .filter(|r| r.t >= te - 1.0 && r.t < te - 1e-9)
                .map(|r| r.dl_true[k])
                .collect();
            let reference = mean_std(&before).0;
            let window = || {
                auv.iter()
                    .filter(move |r| r.t >= te - 1e-9 && r.t <= te + SWING_WINDOW_S)
            };
            out.swing[j][k] = window()
                .map(|r| (r.dl_true[k] - reference).abs())
                .fold(0.0, f64::max);
            out.err_swing[j][k] = window()
                .map(|r| (r.dl_hat[k] - r.dl_true[k]).abs())
                .fold(0.0, f64::max);
        }
    }
    out
}

fn fig15(rows: &[&VehicleState]) -> [(u64, f64); 6] {
    let mut out = [(0u64, 0.0f64); 6];
    let mut last: [Option<f64>; 6] = [None; 6];
    let window = rows.iter().filter(|r| {
        r.vehicle == FIG11_ID && r.t >= FIG15_FROM_S - 1e-9 && r.t <= FIG15_TO_S + 1e-9
    });
    for r in window {
        for k in 0..6 {
            if r.triggered[k] {
                out[k].0 += 1;
                if let Some(prev) = last[k] {
                    out[k].1 = out[k].1.max(r.t - prev);
                }
                last[k] = Some(r.t);
            }
        }
    }
    out
}

fn parse_seeds() -> u64 {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.as_slice() {
        [] => 100,
        [flag, n] if flag == "--seeds" => match n.parse::<u64>() {
            Ok(n) if n >= 1 => n,
            _ => usage(&format!("--seeds wants a whole number >= 1, got {n:?}")),
        },
        _ => usage(&format!("unexpected arguments {args:?}")),
    }
}

fn usage(msg: &str) -> ! {
    eprintln!("table5: {msg}\nusage: cargo run --release --example table5 [-- --seeds N]");
    std::process::exit(2)
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

fn margin(x: f64) -> String {
    if x.abs() < 1e-3 {
        format!("{x:.1e}")
    } else {
        format!("{x:.4}")
    }
}

fn g3(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 100.0 {
        format!("{x:.0}")
    } else if x.abs() >= 1.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.3}")
    }
}

fn main() {
    let seeds = parse_seeds();
    let mut results: Vec<Vec<RunResult>> = Vec::new();
    for reading in READINGS {
        let mut per_seed = Vec::new();
        for seed in 1..=seeds {
            eprintln!("table5: {reading} seed {seed}/{seeds}");
            per_seed.push(run(reading, seed));
        }
        results.push(per_seed);
    }

    let preset_reading = serde_json::to_value(scenario::paper()).expect("the preset serialises")
        ["current"]["discretisation"]
        .as_str()
        .unwrap_or("?")
        .to_string();
    println!("## Table 5 against the `paper` preset, seed 1\n");
    println!("The `paper` preset uses `current.discretisation` = `{preset_reading}`.\n");
    println!(
        "Trigger counts per channel over the 10,000 samples of the run (100 s at Ts = 10 ms); \
         the paper's count, then ours with `current.discretisation` = `sample` and = `continuous`.\n"
    );
    println!("| follower | channel | paper | `sample` | `continuous` |");
    println!("|---|---|---:|---:|---:|");
    for (j, id) in TABLE5_IDS.iter().enumerate() {
        for (k, paper_row) in PAPER_TABLE5.iter().enumerate() {
            let ours: Vec<String> = results
                .iter()
                .map(|r| {
                    let c = r[0].triggers[j][k];
                    format!("{c} ({})", pct(r[0].ratio[j][k]))
                })
                .collect();
            let p = paper_row[j];
            println!(
                "| AUV-{id} | τ{} | {p} ({}) | {} | {} |",
                k + 1,
                pct(p as f64 / PAPER_SAMPLES),
                ours[0],
                ours[1]
            );
        }
    }
    let paper_all: Vec<u64> = PAPER_TABLE5.iter().flatten().copied().collect();
    let (plo, phi) = (
        *paper_all.iter().min().unwrap(),
        *paper_all.iter().max().unwrap(),
    );
    let (rlo, rhi) = (plo as f64 / PAPER_SAMPLES, phi as f64 / PAPER_SAMPLES);
    println!(
        "\nThe paper's counts run {plo}–{phi} ({}–{}).",
        pct(rlo),
        pct(rhi)
    );
    for (i, reading) in READINGS.iter().enumerate() {
        if let Some((c, r)) = results[i][0].auv1 {
            let r: Vec<String> = r.iter().map(|x| pct(*x)).collect();
            println!(
                "AUV-1 (not in Table 5; in communication until 20 s), `{reading}`: {c:?} ({}).",
                r.join(", ")
            );
        }
    }

    println!("\n## Over seeds 1–{seeds}\n");
    println!(
        "Ratios are triggers over active samples for AUV-2..5 (24 channels per seed); \
         \"in Table 5's range\" counts channels within {}–{}. The margin is \
         min(upper − z₁, z₁ − lower)/ρ over every active follower, sample and channel \
         (1 − |z₁|/ρ for the symmetric funnel; 0 = on the bound).\n",
        pct(rlo),
        pct(rhi)
    );
    println!("| | `sample` | `continuous` |");
    println!("|---|---|---|");
    let col = |f: &dyn Fn(&[RunResult]) -> String| -> Vec<String> {
        results.iter().map(|r| f(r)).collect()
    };
    let row = |name: &str, v: Vec<String>| println!("| {name} | {} | {} |", v[0], v[1]);
    row(
        "runs finished",
        col(&|r| {
            let ok = r.iter().filter(|x| x.status == SimStatus::Finished).count();
            format!("{ok} of {}", r.len())
        }),
    );
    row(
        "trigger ratio, all channels",
        col(&|r| {
            let all: Vec<f64> = r
                .iter()
                .flat_map(|x| x.ratio.iter().flatten())
                .copied()
                .collect();
            let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = all.iter().copied().fold(0.0, f64::max);
            format!("{}–{}", pct(lo), pct(hi))
        }),
    );
    row(
        "busiest channel of a seed",
        col(&|r| {
            let m: Vec<f64> = r
                .iter()
                .map(|x| x.ratio.iter().flatten().copied().fold(0.0, f64::max))
                .collect();
            let lo = m.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = m.iter().copied().fold(0.0, f64::max);
            format!("{}–{}", pct(lo), pct(hi))
        }),
    );
    row(
        "median ratio of a seed (median over seeds)",
        col(&|r| {
            let mut med: Vec<f64> = r
                .iter()
                .map(|x| {
                    let mut v: Vec<f64> = x.ratio.iter().flatten().copied().collect();
                    v.sort_by(f64::total_cmp);
                    (v[11] + v[12]) / 2.0
                })
                .collect();
            med.sort_by(f64::total_cmp);
            pct(med[med.len() / 2])
        }),
    );
    row(
        "channels in Table 5's range",
        col(&|r| {
            let all: Vec<f64> = r
                .iter()
                .flat_map(|x| x.ratio.iter().flatten())
                .copied()
                .collect();
            let inside = all.iter().filter(|x| **x >= rlo && **x <= rhi).count();
            format!("{inside} of {}", all.len())
        }),
    );
    row(
        "seeds with a bound violation",
        col(&|r| {
            let bad: Vec<String> = r
                .iter()
                .enumerate()
                .filter_map(|(i, x)| {
                    let v: Vec<String> = x
                        .violations
                        .iter()
                        .filter(|(_, n)| *n > 0)
                        .map(|(id, n)| format!("AUV-{id} ×{n}"))
                        .collect();
                    let (id, t) = x.min_margin_at;
                    (!v.is_empty()).then(|| {
                        format!(
                            "{}: {}, closest approach AUV-{id} at {t:.2} s",
                            i + 1,
                            v.join(", ")
                        )
                    })
                })
                .collect();
            if bad.is_empty() {
                format!("0 of {}", r.len())
            } else {
                format!("{} of {} (seed {})", bad.len(), r.len(), bad.join("; "))
            }
        }),
    );
    row(
        "bound violations on seed 1",
        col(&|r| {
            r[0].violations
                .iter()
                .map(|(_, n)| n)
                .sum::<u64>()
                .to_string()
        }),
    );
    row(
        "smallest margin, seed 1",
        col(&|r| {
            let (id, t) = r[0].min_margin_at;
            format!("{} (AUV-{id}, t = {t:.2} s)", margin(r[0].min_margin))
        }),
    );
    row(
        "smallest margin of a seed, range",
        col(&|r| {
            let m: Vec<f64> = r.iter().map(|x| x.min_margin).collect();
            let lo = m.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = m.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            format!("{}–{}", margin(lo), margin(hi))
        }),
    );
    row(
        "smallest margin over seeds without a violation",
        col(&|r| {
            let clean = r
                .iter()
                .enumerate()
                .filter(|(_, x)| x.violations.iter().all(|(_, n)| *n == 0))
                .min_by(|a, b| a.1.min_margin.total_cmp(&b.1.min_margin));
            match clean {
                Some((i, x)) => {
                    let (id, t) = x.min_margin_at;
                    let m = margin(x.min_margin);
                    format!("{m} (seed {}, AUV-{id}, t = {t:.2} s)", i + 1)
                }
                None => "none".into(),
            }
        }),
    );
    row(
        "current speed Vc: mean, spread (std), seed 1",
        col(&|r| format!("{:.3} m/s, {:.3} m/s", r[0].vc_mean, r[0].vc_std)),
    );
    row(
        "current spread, range over seeds",
        col(&|r| {
            let m: Vec<f64> = r.iter().map(|x| x.vc_std).collect();
            let lo = m.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = m.iter().copied().fold(0.0, f64::max);
            format!("{lo:.3}–{hi:.3} m/s")
        }),
    );

    println!("\n## AUV-2's lumped disturbance (the paper's Fig. 11), seed 1\n");
    println!(
        "True Dl of AUV-2, earth frame, m/s² (x, y, z) and rad/s² (φ, θ, ψ). RMS and peak over \
         t ≥ 5 s; noise = RMS of the sample-to-sample change over 30–60 s divided by √2; swing at \
         t₀ = the largest |Dl − (mean over the second before t₀)| within {SWING_WINDOW_S} s after \
         t₀, at the two instants Fig. 11's text names (20 s, 70 s) and at a quiet {QUIET_S} s; \
         estimate error = RMS of D̂l − Dl over t ≥ 5 s, and its largest value within \
         {SWING_WINDOW_S} s after each instant.\n"
    );
    println!(
        "| reading | channel | RMS | peak | noise | swing 20 s | swing 70 s | swing {QUIET_S} s | \
         estimate error | error 20 s | error 70 s | error {QUIET_S} s |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let names = ["x", "y", "z", "φ", "θ", "ψ"];
    for (i, reading) in READINGS.iter().enumerate() {
        let f = &results[i][0].fig11;
        for (k, name) in names.iter().enumerate() {
            println!(
                "| `{reading}` | {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                g3(f.rms[k]),
                g3(f.peak[k]),
                g3(f.noise[k]),
                g3(f.swing[0][k]),
                g3(f.swing[1][k]),
                g3(f.swing[2][k]),
                g3(f.err_rms[k]),
                g3(f.err_swing[0][k]),
                g3(f.err_swing[1][k]),
                g3(f.err_swing[2][k])
            );
        }
    }
    println!("\nOver seeds 1–{seeds}, AUV-2, linear channels (x, y, z):\n");
    println!("| | `sample` | `continuous` |");
    println!("|---|---|---|");
    let span = |v: Vec<f64>| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        format!("{}–{}", g3(lo), g3(hi))
    };
    let over = |g: &dyn Fn(&Fig11) -> f64| -> Vec<String> {
        results
            .iter()
            .map(|r| span(r.iter().map(|x| g(&x.fig11)).collect()))
            .collect()
    };
    let max3 = |a: &[f64; 6]| a[..3].iter().copied().fold(0.0, f64::max);
    row("largest RMS of Dl, m/s²", over(&|f| max3(&f.rms)));
    row("largest noise of Dl, m/s²", over(&|f| max3(&f.noise)));
    row(
        "largest swing at 20 s / at the quiet 40 s",
        over(&|f| max3(&f.swing[0]) / max3(&f.swing[2])),
    );
    row(
        "largest swing at 70 s / at the quiet 40 s",
        over(&|f| max3(&f.swing[1]) / max3(&f.swing[2])),
    );
    row(
        "largest estimate error at 20 s / at the quiet 40 s",
        over(&|f| max3(&f.err_swing[0]) / max3(&f.err_swing[2])),
    );
    row(
        "largest estimate error at 70 s / at the quiet 40 s",
        over(&|f| max3(&f.err_swing[1]) / max3(&f.err_swing[2])),
    );
    row(
        "estimate error RMS / Dl RMS (norm over x, y, z)",
        over(&|f| {
            let n = |a: &[f64; 6]| a[..3].iter().map(|x| x * x).sum::<f64>().sqrt();
            n(&f.err_rms) / n(&f.rms)
        }),
    );

    println!("\n## AUV-2's triggers over 20–30 s (the paper's Fig. 15–16), seed 1\n");
    println!(
        "The paper: the instants are non-uniform and the longest interval (over τ1–τ6) exceeds \
         1.5 s. Ours: triggers per channel in the window, and the longest interval between two of \
         them.\n"
    );
    println!("| reading | τ1 | τ2 | τ3 | τ4 | τ5 | τ6 |");
    println!("|---|---|---|---|---|---|---|");
    for (i, reading) in READINGS.iter().enumerate() {
        let cells: Vec<String> = results[i][0]
            .fig15
            .iter()
            .map(|(n, gap)| format!("{n}, {gap:.2} s"))
            .collect();
        println!("| `{reading}` | {} |", cells.join(" | "));
    }
    println!("\nOver seeds 1–{seeds}, the longest interval over τ1–τ6 in the window:\n");
    println!("| | `sample` | `continuous` |");
    println!("|---|---|---|");
    row(
        "longest interval, s",
        results
            .iter()
            .map(|r| {
                let m: Vec<f64> = r
                    .iter()
                    .map(|x| x.fig15.iter().map(|c| c.1).fold(0.0, f64::max))
                    .collect();
                let lo = m.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = m.iter().copied().fold(0.0, f64::max);
                format!("{lo:.2}–{hi:.2}")
            })
            .collect(),
    );
}

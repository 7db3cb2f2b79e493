//! `auvswarm run` and `auvswarm scenario`: headless runs that write telemetry, events,
//! a summary and figures, and the built-in presets as JSON.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};

use crate::core::control::ControllerConfig;
use crate::core::scenario::{
    self, IntegrationParams, IntegrationScheme, ObserverMethod, PresetParams, Scenario,
};
use crate::core::sim::{Simulation, Summary, VehicleState, on_pool_thread};
use crate::telemetry_csv::write_telemetry_csv_rows;
pub use crate::telemetry_csv::{
    telemetry_header, write_telemetry_csv, write_telemetry_csv_parallel,
};

/// Options of `auvswarm run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// A preset name or a scenario file.
    pub scenario: String,
    /// The preset's parameters (a file takes none; the seed is `seed` below).
    pub preset: PresetParams,
    /// Output directory (created if missing).
    pub out: PathBuf,
    /// Replace the scenario's controller by this one's defaults (`ppfntsmc`, `ftitsmc`).
    pub controller: Option<String>,
    /// Override the seed.
    pub seed: Option<u64>,
    /// Also run the comparison controller and write the Fig. 17 overlay.
    pub compare: bool,
    /// No progress bar.
    pub quiet: bool,
    /// Also write the run as an MCAP recording to this file.
    pub mcap: Option<PathBuf>,
    /// Replace the scenario's integration scheme (`coupled`, `multirate`, `multirate-rk3`).
    pub integration: Option<String>,
}

/// Loads a scenario from a preset name (built with `params`) or a JSON file (which takes none).
pub fn load_scenario(name_or_path: &str, params: &PresetParams) -> anyhow::Result<Scenario> {
    if scenario::PRESETS.contains(&name_or_path) {
        return scenario::build_preset(name_or_path, params).map_err(super::flag_error);
    }
    if let Some(flag) = params.given().first() {
        bail!("--{flag}: {name_or_path} is not a preset, and only a preset takes --{flag}");
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        bail!(
            "{name_or_path}: neither a preset ({}) nor a file",
            scenario::PRESETS.join(", ")
        );
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let s: Scenario =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(s)
}

/// The controller defaults selected by `--controller NAME`.
pub fn controller_by_name(name: &str) -> anyhow::Result<ControllerConfig> {
    let json = format!(r#"{{"kind": "{name}"}}"#);
    serde_json::from_str(&json).map_err(|_| {
        anyhow::anyhow!("--controller: unknown controller {name:?} (ppfntsmc, ftitsmc)")
    })
}

/// The names `--integration` takes, in the order the docs compare them.
pub const INTEGRATION_NAMES: [&str; 3] = ["coupled", "multirate", "multirate-rk3"];

/// The integration selected by `--integration NAME` (`docs/integration.md`).
pub fn integration_by_name(name: &str) -> anyhow::Result<IntegrationParams> {
    let (scheme, observer_method) = match name {
        "coupled" => (IntegrationScheme::Coupled, ObserverMethod::Rk4),
        "multirate" => (IntegrationScheme::Multirate, ObserverMethod::Rk4),
        "multirate-rk3" => (IntegrationScheme::Multirate, ObserverMethod::Rk3),
        _ => bail!(
            "--integration: unknown scheme {name:?} ({})",
            INTEGRATION_NAMES.join(", ")
        ),
    };
    Ok(IntegrationParams {
        scheme,
        observer_method,
        ..IntegrationParams::default()
    })
}

/// The line naming a scheme other than the default, under the summary table: results of
/// different schemes differ in their last bits and should not be compared unawares.
fn integration_line(p: &IntegrationParams) -> Option<String> {
    match (p.scheme, p.observer_method) {
        (IntegrationScheme::Coupled, _) => None,
        (IntegrationScheme::Multirate, method) => Some(format!(
            "integration multirate: plant {} RK4 step(s) per sample, observer {} (docs/integration.md)",
            p.plant_steps,
            match method {
                ObserverMethod::Rk4 => "RK4",
                ObserverMethod::Rk3 => "RK3",
            }
        )),
    }
}

/// Validates a scenario and sets its run up (the seed overrides the scenario's).
pub fn prepare(scenario: Scenario, seed: Option<u64>) -> anyhow::Result<Simulation> {
    Simulation::new(scenario, seed).map_err(|e| anyhow::anyhow!("scenario: {e}"))
}

/// Runs a simulation to the end with an optional progress bar; returns it and the wall time of the stepping alone.
pub fn simulate(sim: Simulation, quiet: bool) -> (Simulation, f64) {
    simulate_with(sim, quiet, |_| {})
}

/// [`simulate`], calling `between` after every stretch of samples, outside the timed stepping.
fn simulate_with(
    mut sim: Simulation,
    quiet: bool,
    mut between: impl FnMut(&Simulation),
) -> (Simulation, f64) {
    let total = sim.total_steps();
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} samples ({per_sec}) {msg}",
            )
            .expect("static template"),
        );
        b
    };
    let chunk = (total / 200).max(1);
    let on_pool = sim.shares_samples();
    let mut wall = 0.0;
    loop {
        let start = Instant::now();
        let mut running = true;
        let mut stretch = || {
            for _ in 0..chunk {
                running = sim.step().running;
                if !running {
                    break;
                }
            }
        };
        if on_pool {
            on_pool_thread(stretch);
        } else {
            stretch();
        }
        wall += start.elapsed().as_secs_f64();
        between(&sim);
        bar.set_position(sim.step_index());
        bar.set_message(format!("t = {:.1} s", sim.time()));
        if !running {
            break;
        }
    }
    bar.finish_and_clear();
    (sim, wall)
}

/// Batches of rows the stream holds at most before the simulation waits for the writer.
const STREAM_BATCHES: usize = 16;

/// `telemetry.csv` written while the run goes on: the rows the simulation has kept since the
/// last look are copied and formatted on a thread of their own, so that formatting (most of
/// the cost of `run --out`) overlaps the stepping. The file is the same bytes as one written
/// after the run; if the run's `max_rows` bound dropped rows already sent, it is written again
/// from the rows kept.
struct CsvStream {
    sender: Option<std::sync::mpsc::SyncSender<Vec<VehicleState>>>,
    writer: std::thread::JoinHandle<std::io::Result<()>>,
    /// The run-long index of the next row to send.
    sent: u64,
    /// A row was dropped before it was sent.
    missed: bool,
}

impl CsvStream {
    /// Starts the writer on a file beside `path`, renamed to it by [`CsvStream::join`], so that
    /// a run cut off leaves no partial telemetry.csv.
    fn start(path: &Path) -> anyhow::Result<CsvStream> {
        let partial = partial_path(path);
        let file = std::fs::File::create(&partial)
            .with_context(|| format!("creating {}", partial.display()))?;
        let (sender, batches) = std::sync::mpsc::sync_channel::<Vec<VehicleState>>(STREAM_BATCHES);
        let previous = path.to_path_buf();
        let writer = std::thread::spawn(move || -> std::io::Result<()> {
            // A previous run's file goes now, beside the stepping, so that the rename at the end
            // replaces nothing (`remove_previous`).
            remove_previous(&previous)?;
            let mut csv = std::io::BufWriter::new(file);
            writeln!(csv, "{}", telemetry_header())?;
            for batch in batches {
                write_telemetry_csv_rows(&mut csv, batch.iter())?;
            }
            csv.flush()
        });
        Ok(CsvStream {
            sender: Some(sender),
            writer,
            sent: 0,
            missed: false,
        })
    }

    /// Sends the rows kept since the last call. The run only appends rows and drops them from
    /// the front (`max_rows`), so the rows not sent yet are the newest `kept − (sent − dropped)`.
    fn feed(&mut self, sim: &Simulation) {
        let dropped = sim.telemetry_dropped();
        if self.missed || dropped > self.sent {
            // Rows went before they were sent: the file is written again at the end, so the
            // writer can stop now.
            self.missed = true;
            self.sender = None;
            return;
        }
        let from = (self.sent - dropped) as usize;
        let rows: Vec<VehicleState> = sim.telemetry().range(from..).cloned().collect();
        if rows.is_empty() {
            return;
        }
        self.sent += rows.len() as u64;
        if let Some(sender) = &self.sender
            && sender.send(rows).is_err()
        {
            // The writer stopped on an error, which `join` reports.
            self.sender = None;
        }
    }

    /// Sends the last rows: the writer finishes on its own while the caller goes on.
    fn close(&mut self, sim: &Simulation) {
        self.feed(sim);
        drop(self.sender.take());
    }

    /// Waits for the writer and puts its file in place; writes the file afresh from the rows
    /// kept instead if rows were dropped after they were sent, or before.
    fn join(self, path: &Path, sim: &Simulation) -> anyhow::Result<()> {
        let partial = partial_path(path);
        let written = self
            .writer
            .join()
            .unwrap_or_else(|_| Err(std::io::Error::other("the telemetry writer panicked")));
        if !self.missed && sim.telemetry_dropped() == 0 {
            written.with_context(|| format!("writing {}", path.display()))?;
            return std::fs::rename(&partial, path)
                .with_context(|| format!("renaming {} to {}", partial.display(), path.display()));
        }
        let _ = std::fs::remove_file(&partial);
        write_telemetry_file(path, sim.telemetry())
    }
}

/// Where [`CsvStream`] writes until the run is over.
fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Whether `run --out` writes telemetry.csv during the run: when the stepping leaves a core
/// free (the integration takes every core once samples are shared) and the `max_rows` bound
/// will not drop rows already written (it would have to be written again).
fn streams_telemetry(sim: &Simulation) -> bool {
    let t = &sim.scenario().telemetry;
    let rows = sim.follower_ids().count() as u64 * sim.total_steps().div_ceil(t.every as u64);
    !sim.shares_samples() && (t.max_rows == 0 || rows <= t.max_rows as u64)
}

/// Removes a previous run's file at `path`, if any. Replacing a large file costs more than
/// writing a new one: on ext4 (`auto_da_alloc`), truncating it or renaming over it makes the
/// kernel allocate and start writing back the new file's blocks at once, in the writer's time
/// (README, Speed: `run paper --out` under multirate-rk3 into the previous run's directory took
/// 0.64 to 0.73 s replacing its 69 MB telemetry.csv, 0.43 to 0.60 s removing it first).
/// A failure names the removal, for both of its callers.
fn remove_previous(path: &Path) -> std::io::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(std::io::Error::new(
            e.kind(),
            format!("removing the previous {}: {e}", path.display()),
        )),
        _ => Ok(()),
    }
}

/// `telemetry.csv` of the rows kept, after the run.
fn write_telemetry_file(
    path: &Path,
    rows: &std::collections::VecDeque<VehicleState>,
) -> anyhow::Result<()> {
    remove_previous(path)?;
    let mut csv = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    write_telemetry_csv_parallel(&mut csv, rows)?;
    csv.flush()?;
    Ok(())
}

/// `auvswarm run`: returns the process exit status.
pub fn run_command(opts: &RunOptions) -> anyhow::Result<i32> {
    let mut scenario = load_scenario(&opts.scenario, &opts.preset)?;
    if let Some(name) = &opts.controller {
        scenario.controller = controller_by_name(name)?;
    }
    if let Some(name) = &opts.integration {
        scenario.integration = integration_by_name(name)?;
    }
    let sim = prepare(scenario.clone(), opts.seed)?;
    for w in sim.warnings() {
        eprintln!("warning: {}: {}", w.field, w.message);
    }
    if scenario.has_external_controller() {
        eprintln!(
            "warning: controller: followers under an external controller get their commands from a client of the server's /v1/sessions/{{id}}/controller (api/controller.md); run here, their command stays zero"
        );
    }
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let csv_path = opts.out.join("telemetry.csv");
    let (sim, summary) = if streams_telemetry(&sim) {
        let mut stream = CsvStream::start(&csv_path)?;
        let (sim, wall) = simulate_with(sim, opts.quiet, |sim| stream.feed(sim));
        stream.close(&sim);
        let mut summary = sim.summary();
        summary.wall_time_s = Some(wall);
        // The figures and the JSON files while the writer formats its last rows.
        let rest = write_outputs_besides_telemetry(&opts.out, &sim, &summary);
        stream.join(&csv_path, &sim).and(rest)?;
        (sim, summary)
    } else {
        let (sim, wall) = simulate(sim, opts.quiet);
        let mut summary = sim.summary();
        summary.wall_time_s = Some(wall);
        write_outputs(&opts.out, &sim, &summary)?;
        (sim, summary)
    };
    if let Some(path) = &opts.mcap {
        crate::recording::write_file(path, &sim)?;
    }
    print!("{}", summary_table(&summary, sim.sample_time()));
    if let Some(line) = integration_line(&sim.scenario().integration) {
        println!("{line}");
    }
    if opts.compare {
        let other = match scenario.controller {
            ControllerConfig::Ftitsmc(_) => "ppfntsmc",
            _ => "ftitsmc",
        };
        let mut alt = scenario.clone();
        alt.controller = controller_by_name(other)?;
        let (alt_sim, alt_wall) = simulate(prepare(alt, opts.seed)?, opts.quiet);
        let mut alt_summary = alt_sim.summary();
        alt_summary.wall_time_s = Some(alt_wall);
        let dir = opts.out.join(other);
        std::fs::create_dir_all(&dir)?;
        write_outputs(&dir, &alt_sim, &alt_summary)?;
        println!(
            "\ncomparison controller ({other}), outputs in {}:",
            dir.display()
        );
        print!("{}", summary_table(&alt_summary, alt_sim.sample_time()));
        crate::cli::figures::write_comparison(&opts.out, &sim, &alt_sim)?;
    }
    Ok(match summary.status {
        crate::core::sim::SimStatus::Failed { .. } => 1,
        _ => 0,
    })
}

/// Writes telemetry.csv, events.json, summary.json, scenario.json, the figures and, over the
/// acoustic channel, comms.csv into `dir`.
pub fn write_outputs(dir: &Path, sim: &Simulation, summary: &Summary) -> anyhow::Result<()> {
    // The CSV (rows formatted on the thread pool) and the rest are independent and each
    // CPU-bound: side by side.
    let telemetry = sim.telemetry();
    std::thread::scope(|scope| {
        let csv = scope.spawn(|| write_telemetry_file(&dir.join("telemetry.csv"), telemetry));
        let rest = write_outputs_besides_telemetry(dir, sim, summary);
        let csv = csv
            .join()
            .unwrap_or_else(|_| Err(anyhow::anyhow!("writing telemetry.csv panicked")));
        csv.and(rest)
    })
}

/// [`write_outputs`] but telemetry.csv.
fn write_outputs_besides_telemetry(
    dir: &Path,
    sim: &Simulation,
    summary: &Summary,
) -> anyhow::Result<()> {
    std::fs::write(
        dir.join("events.json"),
        serde_json::to_string_pretty(sim.event_log())?,
    )?;
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(summary)?,
    )?;
    std::fs::write(
        dir.join("scenario.json"),
        serde_json::to_string_pretty(sim.scenario())?,
    )?;
    crate::cli::figures::write_run_figures(dir, sim)?;
    let dropped = write_comms_csv(dir, sim)?;
    if dropped > 0 {
        eprintln!(
            "warning: comms.csv holds the newest {} packets; {dropped} older ones were not kept",
            crate::core::sim::PACKET_LOG_CAP
        );
    }
    Ok(())
}

fn fmt6(v: &[f64; 6], prec: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.prec$}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A readable summary table for the terminal.
pub fn summary_table(s: &Summary, ts: f64) -> String {
    let mut out = String::new();
    let wall = s.wall_time_s.unwrap_or(f64::NAN);
    let _ = writeln!(
        out,
        "scenario {} | controller {} | seed {} | {} samples ({} s) | wall {:.3} s | {:.0}x real time",
        s.scenario,
        s.controller,
        s.seed,
        s.samples,
        s.duration_s,
        wall,
        s.samples as f64 * ts / wall
    );
    let _ = writeln!(
        out,
        "status: {:?} | outcome: {}",
        s.status,
        s.outcome.verdict()
    );
    let _ = writeln!(
        out,
        "{:>3} {:<9} {:>8} {:>6} {:>8} {:>7}  {:<41} {:<29}",
        "id",
        "outcome",
        "lost_at",
        "exits",
        "outside",
        "sat%",
        "max|z1| last window",
        "trigger ratio"
    );
    for f in &s.followers {
        let sat = f.saturated_fraction.iter().cloned().fold(0.0, f64::max) * 100.0;
        let _ = writeln!(
            out,
            "{:>3} {:<9} {:>8} {:>6} {:>8} {:>6.1}%  {:<41} {:<29}",
            f.id,
            f.outcome.verdict(),
            f.active_until_s.map_or("-".into(), |t| format!("{t:.2}")),
            f.bound_exits,
            f.samples_outside_bound,
            sat,
            f.max_abs_error_last_10s.map_or("-".into(), |m| fmt6(&m, 4)),
            fmt6(&f.trigger_ratio, 2),
        );
    }
    let _ = writeln!(
        out,
        "formation phases (settling into the follower's rho_inf band; overshoot past zero relative to the error at the phase start):"
    );
    let _ = writeln!(
        out,
        "{:>3} {:>8} {:>8} {:>9} {:>9}  unsettled",
        "id", "start_s", "end_s", "settle_s", "overshoot"
    );
    for f in &s.followers {
        for ph in &f.phases {
            let line = format!(
                "{:>3} {:>8.2} {:>8.2} {:>9} {:>8.1}%  {}",
                f.id,
                ph.start_s,
                ph.end_s,
                ph.settling_time_s.map_or("-".into(), |t| format!("{t:.2}")),
                ph.overshoot_percent,
                ph.unsettled_reason.map_or("", |r| r.as_str()),
            );
            let _ = writeln!(out, "{}", line.trim_end());
        }
    }
    for r in &s.reconfigurations {
        let parents: Vec<String> = r.parent.iter().map(|(c, p)| format!("{p}→{c}")).collect();
        let _ = write!(
            out,
            "t = {:>6.2} s {:<16} tree [{}] cost {:.3}",
            r.t,
            r.cause,
            parents.join(", "),
            r.tree_cost
        );
        if let (Some(a), Some(c)) = (&r.assignment, r.assignment_cost) {
            let slots: Vec<String> = a
                .iter()
                .map(|(v, s)| format!("{v}→slot {}", s + 1))
                .collect();
            let _ = write!(out, "; assignment [{}] cost {c:.3}", slots.join(", "));
        }
        for l in &r.links {
            let [ab, ba] = &l.directions;
            let _ = write!(
                out,
                "; link {}↔{} silent {:.2} s (delivered {}→{} {}/{}, {}→{} {}/{})",
                l.from,
                l.to,
                l.age_s,
                ab.from,
                ab.to,
                ab.delivered,
                ab.sent,
                ba.from,
                ba.to,
                ba.delivered,
                ba.sent
            );
        }
        out.push('\n');
    }
    if let Some(c) = &s.comms {
        let _ = writeln!(
            out,
            "channel: {} packets offered, {} delivered ({}), lost: range {}, half duplex {}, collision {}, burst {}, bit errors {}, busy {}",
            c.sent,
            c.delivered,
            c.delivery_ratio
                .map_or("-".into(), |r| format!("{:.1} %", 100.0 * r)),
            c.dropped.range,
            c.dropped.half_duplex,
            c.dropped.collision,
            c.dropped.burst,
            c.dropped.bit_errors,
            c.dropped.busy
        );
        let ages: Vec<String> = c
            .followers
            .iter()
            .map(|f| {
                f.message_age_mean_s
                    .map_or(format!("{} -", f.id), |a| format!("{} {a:.2} s", f.id))
            })
            .collect();
        let _ = writeln!(
            out,
            "channel: {} broadcasts of {} bytes ({:.3} s each), mean occupancy {:.1} %, link timeouts {}, restores {}; parent message age (mean): {}",
            c.transmissions,
            c.packet_bytes,
            c.transmit_s,
            100.0 * c.mean_occupancy,
            c.link_timeouts,
            c.link_restores,
            ages.join(", ")
        );
    }
    out
}

/// Writes the run's resolved packets as `comms.csv`, one row each in resolution order
/// (nothing when the channel is ideal); returns how many older packets the run had to drop.
fn write_comms_csv(dir: &Path, sim: &Simulation) -> anyhow::Result<u64> {
    let Some((packets, dropped)) = sim.packets() else {
        return Ok(0);
    };
    let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join("comms.csv"))?);
    writeln!(w, "sent_at,at,from,to,distance_m,delay_s,outcome")?;
    for p in packets {
        writeln!(
            w,
            "{},{},{},{},{},{},{}",
            p.sent_at,
            p.at,
            p.from,
            p.to,
            p.distance_m,
            p.at - p.sent_at,
            p.lost.map_or("delivered", |r| r.as_str())
        )?;
    }
    w.flush()?;
    Ok(dropped)
}

/// `auvswarm scenario [NAME]`: prints a preset built with `params` as JSON (or, without a
/// name and parameters, lists the presets).
pub fn scenario_command(name: Option<&str>, params: &PresetParams) -> i32 {
    match name {
        None => {
            if let Some(flag) = params.given().first() {
                eprintln!(
                    "scenario: --{flag} needs a preset name (auvswarm scenario swarm --{flag} ...)"
                );
                return super::EXIT_BAD_INPUT;
            }
            let width = scenario::PRESETS.iter().map(|p| p.len()).max().unwrap_or(0);
            for p in scenario::PRESETS {
                let description = scenario::preset_description(p).unwrap_or("");
                println!("{p:width$}  {description}");
            }
            0
        }
        Some(n) if !scenario::PRESETS.contains(&n) => {
            eprintln!(
                "scenario: unknown preset {n:?} (known: {})",
                scenario::PRESETS.join(", ")
            );
            super::EXIT_BAD_INPUT
        }
        Some(n) => match scenario::build_preset(n, params) {
            Ok(s) => {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&s).expect("scenarios serialise")
                );
                0
            }
            Err(e) => {
                eprintln!("scenario: {}", super::flag_error(e));
                super::EXIT_BAD_INPUT
            }
        },
    }
}

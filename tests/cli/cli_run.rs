//! The `auvswarm run` and `auvswarm scenario` commands end to end (issues 3 and 4):
//! output files, their columns and field names, determinism, and bad input.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_auvswarm"))
}

fn repo(path: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(path)
        .display()
        .to_string()
}

fn run_to(scenario: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let o = bin()
        .args(["run", scenario, "--quiet", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("binary runs");
    assert!(
        o.status.success(),
        "run failed: {}\n{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
    o
}

#[test]
fn open_loop_scenario_writes_the_telemetry_columns_of_issue_3() {
    let dir = tempfile::tempdir().unwrap();
    run_to(&repo("api/scenarios/open-loop.json"), dir.path(), &[]);
    let csv = std::fs::read_to_string(dir.path().join("telemetry.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "t",
        "vehicle",
        "x",
        "y",
        "z",
        "phi",
        "theta",
        "psi",
        "u",
        "v",
        "w",
        "p",
        "q",
        "r",
        "tau_act_1",
        "tau_act_6",
        "vc_n",
        "vc_e",
        "vc_d",
        "bound_violation",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    // 30 s at 10 ms, two vehicles.
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 3000 * 2);
    for r in &rows {
        assert_eq!(r.split(',').count(), header.len());
    }
    // Vehicle 1 pushes 20 N forward from rest: it moves forward (x grows).
    let x_col = header.iter().position(|c| *c == "x").unwrap();
    let last_v1 = rows
        .iter()
        .rev()
        .find(|r| r.split(',').nth(1) == Some("1"))
        .unwrap();
    let x: f64 = last_v1.split(',').nth(x_col).unwrap().parse().unwrap();
    assert!(x > 5.0, "x = {x}");
}

#[test]
fn two_runs_are_bit_identical() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    run_to(&repo("api/scenarios/open-loop.json"), a.path(), &[]);
    run_to(&repo("api/scenarios/open-loop.json"), b.path(), &[]);
    let read = |d: &Path| std::fs::read(d.join("telemetry.csv")).unwrap();
    assert!(
        read(a.path()) == read(b.path()),
        "telemetry differs between identical runs"
    );
}

#[test]
fn summary_json_has_the_documented_names() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = auvswarm::core::scenario::paper();
    s.duration_s = 3.0;
    let file = dir.path().join("short.json");
    std::fs::write(&file, serde_json::to_string(&s).unwrap()).unwrap();
    let out = dir.path().join("out");
    let o = run_to(file.to_str().unwrap(), &out, &["--seed", "4"]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("controller ppfntsmc"), "{table}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "controller",
        "seed",
        "duration_s",
        "samples",
        "wall_time_s",
        "followers",
        "reconfigurations",
    ] {
        assert!(v.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(v["seed"], 4);
    let f = &v["followers"][0];
    for key in [
        "id",
        "active_until_s",
        "bound_exits",
        "samples_outside_bound",
        "max_abs_error_last_10s",
        "settling_time_s",
        "max_abs_tau",
        "saturated_fraction",
        "triggers",
        "trigger_ratio",
        "min_inter_event_s",
        "max_inter_event_s",
        "observer_rms_error",
    ] {
        assert!(f.get(key).is_some(), "follower summary lacks {key}");
    }
    assert_eq!(
        f["observer_rms_error"]["velocity"]
            .as_array()
            .unwrap()
            .len(),
        6
    );
    let r = &v["reconfigurations"][0];
    for key in ["t", "cause", "parent", "tree_cost"] {
        assert!(r.get(key).is_some(), "reconfiguration lacks {key}");
    }
    assert!(out.join("events.json").exists());
    let svgs = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "svg")
        })
        .count();
    assert!(svgs >= 8, "only {svgs} figures");
}

#[test]
fn scenario_command_prints_the_committed_paper_json() {
    let o = bin().args(["scenario", "paper"]).output().unwrap();
    assert!(o.status.success());
    let printed: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let committed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(repo("api/scenarios/paper.json")).unwrap())
            .unwrap();
    assert_eq!(
        printed, committed,
        "api/scenarios/paper.json is stale: regenerate with `auvswarm scenario paper`"
    );
}

#[test]
fn bad_scenarios_fail_with_a_message_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let mut s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo("api/scenarios/open-loop.json")).unwrap(),
    )
    .unwrap();
    s["followers"][1]["initial"]["eta"][4] = serde_json::json!(std::f64::consts::FRAC_PI_2);
    let file = dir.path().join("bad.json");
    std::fs::write(&file, s.to_string()).unwrap();
    let o = bin()
        .args(["run", file.to_str().unwrap(), "-q", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("followers[1].initial.eta[4]"), "{err}");

    let o = bin()
        .args(["run", "no-such-preset", "-q"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("neither a preset"));
}

#[test]
fn the_summary_table_reports_settling_and_overshoot_per_phase() {
    // Follower 2 has three phases (0 s, the comm loss at 20 s, the formation change at 70 s);
    // the table must not show the last phase's settling beside the worst phase's overshoot.
    let mut s = auvswarm::core::scenario::paper();
    s.duration_s = 25.0;
    s.telemetry.every = 100;
    let mut sim = auvswarm::core::sim::Simulation::new(s, None).unwrap();
    sim.run_to_end();
    let summary = sim.summary();
    let table = auvswarm::cli::run::summary_table(&summary, sim.sample_time());
    let header = table
        .lines()
        .position(|l| l.contains("start_s") && l.contains("settle_s") && l.contains("overshoot"))
        .unwrap_or_else(|| panic!("no per-phase section:\n{table}"));
    let rows: Vec<Vec<&str>> = table
        .lines()
        .skip(header + 1)
        .map(|l| l.split_whitespace().collect())
        .collect();
    for f in &summary.followers {
        for ph in &f.phases {
            let settle = ph
                .settling_time_s
                .map_or("-".to_string(), |t| format!("{t:.2}"));
            let overshoot = format!("{:.1}%", ph.overshoot_percent);
            let start = format!("{:.2}", ph.start_s);
            assert!(
                rows.iter().any(|r| r.len() >= 5
                    && r[0] == f.id.to_string()
                    && r[1] == start
                    && r[3] == settle
                    && r[4] == overshoot),
                "follower {} phase at {start}: settle {settle}, overshoot {overshoot} not in\n{table}",
                f.id
            );
        }
    }
}

/// Issue 11 §6: `auvswarm scenario` lists every preset with the description `/v1/presets` has.
#[test]
fn scenario_command_lists_presets_with_their_descriptions() {
    let o = bin().arg("scenario").output().expect("binary runs");
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    for name in auvswarm::core::scenario::PRESETS {
        let description = auvswarm::core::scenario::preset_description(name).unwrap();
        let line = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("{name} not listed in {text}"));
        assert!(line.ends_with(description), "{line}");
    }
}

/// telemetry.csv carries every bit: each cell parses back to the very f64 of the row (an empty
/// cell where the value does not apply), and flags read 0/1.
#[test]
fn telemetry_csv_round_trips_every_number_bit_for_bit() {
    let mut s = auvswarm::core::scenario::paper();
    s.duration_s = 0.5;
    let mut sim = auvswarm::core::sim::Simulation::new(s, None).unwrap();
    sim.run_to_end();
    let mut out = Vec::new();
    auvswarm::cli::run::write_telemetry_csv(&mut out, sim.telemetry().iter()).unwrap();
    let text = String::from_utf8(out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<_> = sim.telemetry().iter().collect();
    let mut cells_checked = 0;
    for (line, r) in lines.zip(&rows) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len());
        let cell = |name: &str| cells[header.iter().position(|h| *h == name).unwrap()];
        let same = |name: &str, x: Option<f64>| match x {
            Some(x) => assert_eq!(
                cell(name).parse::<f64>().unwrap().to_bits(),
                x.to_bits(),
                "{name}"
            ),
            None => assert_eq!(cell(name), "", "{name}"),
        };
        same("t", Some(r.t));
        for k in 0..6 {
            same(["x", "y", "z", "phi", "theta", "psi"][k], Some(r.eta[k]));
            same(&format!("dl_hat_{}", k + 1), Some(r.dl_hat[k]));
            same(&format!("z1_{}", k + 1), r.z1.map(|z| z[k]));
            same(&format!("rho_{}", k + 1), r.rho.map(|z| z[k]));
            same(&format!("tau_cmd_{}", k + 1), Some(r.tau_cmd[k]));
            assert_eq!(
                cell(&format!("trig_{}", k + 1)),
                if r.triggered[k] { "1" } else { "0" }
            );
            assert_eq!(
                cell(&format!("sat_{}", k + 1)),
                if r.saturated[k] { "1" } else { "0" }
            );
            cells_checked += 7;
        }
        assert_eq!(cell("faulted"), if r.faulted { "1" } else { "0" });
    }
    assert_eq!(text.lines().count(), rows.len() + 1);
    assert!(cells_checked > 1000);
}

/// `run --out` formats telemetry.csv while the run goes on when the followers are few; the file
/// is the bytes written from the kept rows after the run, also when the `max_rows` bound drops
/// rows and for a swarm (both written after the run), each over a previous run's longer file.
#[test]
fn the_telemetry_written_during_the_run_is_the_file_of_the_kept_rows() {
    let dir = tempfile::tempdir().unwrap();
    let mut paper = auvswarm::core::scenario::paper();
    paper.duration_s = 3.0;
    let mut bounded = paper.clone();
    bounded.telemetry.max_rows = 1001;
    let mut swarm = auvswarm::core::scenario::swarm(40);
    swarm.duration_s = 0.3;
    for (name, s) in [("paper", paper), ("bounded", bounded), ("swarm", swarm)] {
        let file = dir.path().join(format!("{name}.json"));
        std::fs::write(&file, serde_json::to_string(&s).unwrap()).unwrap();
        let out = dir.path().join(name);
        // A previous run's longer file in the way: removed, not mixed in.
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("telemetry.csv"), vec![b'x'; 4 << 20]).unwrap();
        run_to(file.to_str().unwrap(), &out, &[]);
        assert!(!out.join("telemetry.csv.partial").exists(), "{name}");
        let mut sim = auvswarm::core::sim::Simulation::new(s, None).unwrap();
        sim.run_to_end();
        let mut want = Vec::new();
        auvswarm::cli::run::write_telemetry_csv(&mut want, sim.telemetry().iter()).unwrap();
        let got = std::fs::read(out.join("telemetry.csv")).unwrap();
        assert!(
            got == want,
            "{name}: {} bytes, want {}",
            got.len(),
            want.len()
        );
        if name == "bounded" {
            assert!(sim.telemetry_dropped() > 0);
            assert_eq!(sim.telemetry().len(), 1001);
        }
    }
}

/// `--integration` picks the scheme (docs/integration.md): a multirate run is deterministic,
/// differs from the coupled one, and an unknown name is exit 2 naming the flag and the choices.
#[test]
fn integration_flag_selects_the_scheme() {
    let dir = tempfile::tempdir().unwrap();
    let ol = repo("api/scenarios/open-loop.json");
    let read = |d: &str| std::fs::read(dir.path().join(d).join("telemetry.csv")).unwrap();
    let coupled = run_to(&ol, &dir.path().join("c"), &[]);
    assert!(!String::from_utf8_lossy(&coupled.stdout).contains("integration"));
    let m1 = run_to(&ol, &dir.path().join("m1"), &["--integration", "multirate"]);
    let table = String::from_utf8_lossy(&m1.stdout);
    assert!(
        table.contains("integration multirate: plant 1 RK4 step(s) per sample, observer RK4"),
        "{table}"
    );
    run_to(&ol, &dir.path().join("m2"), &["--integration", "multirate"]);
    assert_eq!(read("m1"), read("m2"));
    assert_ne!(read("c"), read("m1"));
    let o = bin()
        .args(["run", "paper", "-q", "--integration", "euler", "--out"])
        .arg(dir.path().join("x"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--integration") && err.contains("multirate-rk3"),
        "{err}"
    );
}

#[test]
fn a_scenario_with_an_external_controller_runs_and_warns_that_its_command_stays_zero() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo("api/scenarios/paper.json")).unwrap();
    let mut s: serde_json::Value = serde_json::from_str(&text).unwrap();
    s["controller"] = serde_json::json!({"kind": "external"});
    s["duration_s"] = serde_json::json!(0.5);
    s["events"] = serde_json::json!([]);
    let path = dir.path().join("external.json");
    std::fs::write(&path, s.to_string()).unwrap();
    let o = run_to(path.to_str().unwrap(), &dir.path().join("out"), &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("external controller") && stderr.contains("stays zero"),
        "{stderr}"
    );
}

/// Issue 16's command: over the acoustic channel the run prints what the channel cost and the
/// links behind each rebuild, and writes every packet to comms.csv; the drift example loses
/// AUV-5 to range.
#[test]
fn an_acoustic_run_prints_the_channel_and_writes_every_packet() {
    let dir = tempfile::tempdir().unwrap();
    let o = run_to(&repo("api/scenarios/acoustic-drift.json"), dir.path(), &[]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let timeout = stdout
        .lines()
        .find(|l| l.contains("link_timeout"))
        .unwrap_or_else(|| panic!("no link_timeout line in\n{stdout}"));
    assert!(timeout.contains("link 3↔5 silent"), "{timeout}");
    let channel: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("channel:"))
        .collect();
    assert_eq!(channel.len(), 2, "{stdout}");
    assert!(channel[1].contains("link timeouts 1"), "{}", channel[1]);

    let csv = std::fs::read_to_string(dir.path().join("comms.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("sent_at,at,from,to,distance_m,delay_s,outcome")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let comms = &summary["comms"];
    let count = |outcome: &str| rows.iter().filter(|r| r[6] == outcome).count() as u64;
    assert_eq!(rows.len() as u64, comms["sent"].as_u64().unwrap());
    assert_eq!(count("delivered"), comms["delivered"].as_u64().unwrap());
    assert_eq!(count("range"), comms["dropped"]["range"].as_u64().unwrap());
    assert!(count("range") > 0);
    // A packet lost beyond the range model's 30 m was sent over more than 30 m.
    assert!(
        rows.iter()
            .filter(|r| r[6] == "range")
            .all(|r| r[4].parse::<f64>().unwrap() >= 30.0)
    );
}

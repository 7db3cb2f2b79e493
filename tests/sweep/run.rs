//! The local runner (issue 13 §2): runs.csv the same for any --jobs, resuming skips done
//! runs, another spec's directory is refused, a failed run is a row, telemetry only on ask.

use std::path::Path;
use std::process::Command;

use auvswarm::sweep::runner::{Progress, RunOptions, run_sweep, write_outputs};
use auvswarm::sweep::{Plan, SweepSpec};
use serde_json::{Value, json};

fn small() -> Plan {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("api/sweeps/small.json");
    auvswarm::cli::sweep::load_plan(&path).unwrap()
}

fn opts(jobs: usize) -> RunOptions {
    RunOptions {
        jobs,
        progress: Progress::Quiet,
        only: None,
        write_telemetry: false,
    }
}

fn run_into(plan: &Plan, dir: &Path, jobs: usize) -> auvswarm::sweep::runner::RunReport {
    let report = run_sweep(plan, dir, &opts(jobs)).unwrap();
    write_outputs(dir, plan, &report.records).unwrap();
    report
}

/// A one-follower open-loop scenario whose second run's pitch moment makes it diverge.
fn diverging() -> Plan {
    let spec = json!({
        "base": {"scenario": {"duration_s": 2,
            "followers": [{"id": 1, "slot": [0, 0, 0], "initial": {"eta": [0, 0, 0, 0, 0, 0], "v": [0, 0, 0, 0, 0, 0]}, "rho0": 10, "tp_s": 8}],
            "controller": {"kind": "open_loop", "tau": [0, 0, 0, 0, 0, 0]}}},
        "seeds": [1], "combine": "zip",
        "parameters": [
            {"pointer": "/controller/tau/4", "values": [0, 100000, 0]},
            {"pointer": "/tau_max/4", "values": [300, 200000, 300]}
        ],
        "keep": ["telemetry"], "keep_runs": [2]
    });
    Plan::new(SweepSpec::from_json(&spec.to_string()).unwrap()).unwrap()
}

#[test]
fn runs_csv_and_parquet_are_byte_identical_for_one_and_two_threads() {
    let plan = small();
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let one = run_into(&plan, a.path(), 1);
    let two = run_into(&plan, b.path(), 2);
    assert_eq!((one.ran, two.ran), (12, 12));
    let csv_a = std::fs::read(a.path().join("runs.csv")).unwrap();
    let csv_b = std::fs::read(b.path().join("runs.csv")).unwrap();
    assert_eq!(csv_a, csv_b);
    assert_eq!(
        std::fs::read(a.path().join("runs.parquet")).unwrap(),
        std::fs::read(b.path().join("runs.parquet")).unwrap()
    );
    let text = String::from_utf8(csv_a).unwrap();
    assert_eq!(text.lines().count(), 13);
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "run",
            "point",
            "seed",
            "controller",
            "/duration_s",
            "/current/mu",
            "outcome",
            "reason",
            "settling_time_s",
            "bound_exits",
            "samples_outside_bound",
            "max_final_error",
            "trigger_ratio",
            "saturated_fraction",
            "observer_rms_velocity",
            "observer_rms_disturbance",
            "reconfigurations",
            "final_tree_cost_m",
            "total_assignment_cost_m",
            "max_assignment_cost_m",
            "settling_time_s.f1",
            "settling_time_s.f2",
            "settling_time_s.f3",
            "settling_time_s.f4",
            "settling_time_s.f5"
        ]
    );
    // Row k is run k, its seed and controller as the plan says.
    for (k, line) in text.lines().skip(1).enumerate() {
        let run = plan.run(k as u64).unwrap();
        let prefix = format!("{k},{},{},{},", run.point, run.seed, run.controller);
        assert!(line.starts_with(&prefix), "{line}");
    }
    let timings = std::fs::read_to_string(a.path().join("timings.csv")).unwrap();
    assert_eq!(timings.lines().count(), 13);
}

#[test]
fn a_run_matches_the_same_scenario_run_alone() {
    let plan = small();
    let dir = tempfile::tempdir().unwrap();
    let report = run_into(&plan, dir.path(), 2);
    let (_, scenario) = plan.build(7).unwrap();
    let mut sim = auvswarm::core::sim::Simulation::new(scenario, None).unwrap();
    sim.run_to_end();
    let alone = sim.summary();
    let swept = report.records[7].summary.clone().unwrap();
    assert_eq!(swept.followers, alone.followers);
    assert_eq!(swept.outcome, alone.outcome);
    assert_eq!(report.records[7].outcome, alone.outcome.verdict());
}

#[test]
fn a_rerun_resumes_and_redoes_only_the_runs_cut_off() {
    let plan = small();
    let dir = tempfile::tempdir().unwrap();
    run_into(&plan, dir.path(), 2);
    let full = std::fs::read(dir.path().join("runs.csv")).unwrap();
    // Cut off: two records gone, one half-written temporary file left behind.
    for k in [3, 8] {
        std::fs::remove_file(auvswarm::sweep::runner::record_path(dir.path(), k)).unwrap();
    }
    std::fs::write(dir.path().join("runs/.00000003.json.999.tmp"), "{\"ind").unwrap();
    std::fs::write(
        auvswarm::sweep::runner::record_path(dir.path(), 5),
        "{\"index\": 5, tru",
    )
    .unwrap();
    std::fs::remove_file(dir.path().join("runs.csv")).unwrap();
    let again = run_into(&plan, dir.path(), 2);
    assert_eq!((again.ran, again.skipped), (3, 9));
    assert_eq!(std::fs::read(dir.path().join("runs.csv")).unwrap(), full);
    let third = run_into(&plan, dir.path(), 2);
    assert_eq!((third.ran, third.skipped), (0, 12));
}

#[test]
fn another_spec_in_the_same_directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let plan = diverging();
    run_into(&plan, dir.path(), 1);
    let other = small();
    let e = run_sweep(&other, dir.path(), &opts(1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("holds a sweep of another spec"), "{e}");
    assert!(e.contains(plan.hash()) && e.contains(other.hash()), "{e}");
}

#[test]
fn a_diverging_run_is_a_failed_row_and_the_sweep_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let plan = diverging();
    let report = run_sweep(
        &plan,
        dir.path(),
        &RunOptions {
            write_telemetry: true,
            ..opts(2)
        },
    )
    .unwrap();
    assert_eq!(report.failed, 1);
    let outcomes: Vec<&str> = report.records.iter().map(|r| r.outcome.as_str()).collect();
    assert_eq!(outcomes, ["unsettled", "failed", "unsettled"]);
    let reason = report.records[1].reason.as_deref().unwrap();
    assert!(reason.contains("follower 1"), "{reason}");
    // Telemetry only for the run asked for, every sample of it.
    let kept = std::fs::read_to_string(dir.path().join("telemetry/00000002.csv")).unwrap();
    assert_eq!(kept.lines().count(), 1 + 200);
    assert!(!dir.path().join("telemetry/00000000.csv").exists());
    let record: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("runs/00000001.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(record["outcome"], "failed");
}

#[test]
fn sweep_run_on_the_command_line_writes_the_tables_and_refuses_another_spec_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("api/sweeps/small.json");
    let o = Command::new(env!("CARGO_BIN_EXE_auvswarm"))
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .args(["sweep", "run"])
        .arg(&spec)
        .arg("--out")
        .arg(&out)
        .args(["--jobs", "2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert!(
        stdout.starts_with("12 runs (12 run now, 0 done before), 0 failed"),
        "{stdout}"
    );
    // Not a terminal: plain progress lines, the last one complete.
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert!(
        stderr.contains("sweep: 12/12 runs done, 0 failed"),
        "{stderr}"
    );
    for f in ["runs.csv", "runs.parquet", "timings.csv", "sweep.json"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let other = dir.path().join("other.json");
    std::fs::write(&other, json!({"base": {"preset": "paper"}, "seeds": [1], "parameters": [{"pointer": "/duration_s", "values": [1]}]}).to_string()).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_auvswarm"))
        .args(["sweep", "run"])
        .arg(&other)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds a sweep of another spec"));
    let o = Command::new(env!("CARGO_BIN_EXE_auvswarm"))
        .args(["sweep", "run"])
        .arg(&spec)
        .arg("--out")
        .arg(dir.path().join("zero"))
        .args(["--jobs", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("invalid value '0' for '--jobs"));
}

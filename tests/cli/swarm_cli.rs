//! The swarm preset from the command line (issue 12 §1): `auvswarm scenario swarm` prints
//! what the core builds from the flags, `auvswarm run swarm` runs it and writes its
//! outputs, and bad flags exit 2 naming the flag and what it takes.

use std::path::Path;
use std::process::{Command, Output};

use auvswarm::core::scenario::{PresetParams, Scenario, build_preset};

fn bin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_auvswarm"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn scenario_swarm_prints_the_core_s_swarm_for_the_flags() {
    let o = bin(&[
        "scenario",
        "swarm",
        "--followers",
        "100",
        "--layout",
        "ring",
        "--spacing",
        "5",
        "--seed",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed: Scenario = serde_json::from_slice(&o.stdout).unwrap();
    let expected = build_preset(
        "swarm",
        &PresetParams {
            followers: Some(100),
            layout: Some("ring".into()),
            spacing: Some(5.0),
            seed: Some(3),
        },
    )
    .unwrap();
    assert_eq!(printed, expected);
    assert_eq!(printed.name, "swarm-ring-100");
    assert_eq!(printed.seed, 3);
    assert_eq!(printed.followers.len(), 100);
    // Without flags: the defaults (10 followers on the grid).
    let o = bin(&["scenario", "swarm"]);
    let printed: Scenario = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(printed, auvswarm::core::scenario::swarm(10));
}

#[test]
fn run_swarm_writes_its_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_auvswarm"))
        .args(["run", "swarm", "--followers", "3", "--layout", "wedge"])
        .args(["--seed", "5", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.starts_with("scenario swarm-wedge-3 | controller ppfntsmc | seed 5 | 10000 samples"),
        "{table}"
    );
    let read = |name: &str| std::fs::read_to_string(out.join(name)).unwrap();
    // 100 s at 10 ms, three followers, and the header.
    assert_eq!(read("telemetry.csv").lines().count(), 10000 * 3 + 1);
    let summary: serde_json::Value = serde_json::from_str(&read("summary.json")).unwrap();
    assert_eq!(summary["scenario"], "swarm-wedge-3");
    assert_eq!(summary["seed"], 5);
    assert_eq!(summary["followers"].as_array().unwrap().len(), 3);
    let ran: Scenario = serde_json::from_str(&read("scenario.json")).unwrap();
    let mut expected = build_preset(
        "swarm",
        &PresetParams {
            followers: Some(3),
            layout: Some("wedge".into()),
            ..PresetParams::default()
        },
    )
    .unwrap();
    expected.seed = 5;
    assert_eq!(ran.followers, expected.followers);
    assert_eq!(ran.seed, 5);
    assert!(Path::new(&out.join("fig13_error_bounds.svg")).exists());
    let events: serde_json::Value = serde_json::from_str(&read("events.json")).unwrap();
    // No event: the log is the initial Prim tree over the three followers alone.
    let log = events.as_array().unwrap();
    assert_eq!(log.len(), 1, "{events}");
    assert_eq!(log[0]["reconfiguration"]["cause"], "initial");
    assert_eq!(
        log[0]["reconfiguration"]["parent"]
            .as_object()
            .unwrap()
            .len(),
        3
    );
}

#[test]
fn bad_swarm_flags_exit_2_naming_the_flag() {
    let paper = concat!(env!("CARGO_MANIFEST_DIR"), "/api/scenarios/paper.json");
    for (args, message) in [
        (
            vec!["scenario", "swarm", "--followers", "0"],
            "scenario: --followers: must be between 1 and 1000 (got 0)",
        ),
        (
            vec!["scenario", "swarm", "--layout", "hex"],
            r#"scenario: --layout: must be one of grid, line, wedge, ring (got "hex")"#,
        ),
        (
            vec!["scenario", "swarm", "--spacing", "0"],
            "scenario: --spacing: must be between 0.01 and 10000 m (got 0)",
        ),
        (
            vec!["scenario", "paper", "--spacing", "3"],
            "scenario: --spacing: the paper preset does not take spacing (it takes seed; spacing is a parameter of swarm)",
        ),
        (
            vec!["scenario", "--followers", "3"],
            "scenario: --followers needs a preset name",
        ),
        (
            vec![
                "run",
                "swarm",
                "--followers",
                "1001",
                "-q",
                "--out",
                "unused",
            ],
            "run: --followers: must be between 1 and 1000 (got 1001)",
        ),
        (
            vec![
                "run",
                "paper-literal",
                "--layout",
                "ring",
                "-q",
                "--out",
                "unused",
            ],
            "run: --layout: the paper-literal preset does not take layout",
        ),
        (
            vec!["run", paper, "--followers", "3", "-q", "--out", "unused"],
            "is not a preset, and only a preset takes --followers",
        ),
        (
            vec!["scenario", "swarm", "--followers=-1"],
            "invalid value '-1' for '--followers",
        ),
    ] {
        let o = bin(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(message), "{args:?}: {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{args:?}");
    }
    assert!(
        !Path::new("unused").exists(),
        "a refused run wrote its directory"
    );
}

//! Shards and merge (issue 13 §4, local half): shards K/N from the flag or a batch system's
//! variables, and a merge that gives the unsharded runs.csv byte for byte or names the runs
//! missing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use auvswarm::sweep::shard::{MergeError, Shard, index_ranges, merge};

fn spec() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("api/sweeps/small.json")
}

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_auvswarm"));
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_MIN",
        "JOB_COMPLETION_INDEX",
        "AUVSWARM_SHARDS",
    ] {
        c.env_remove(v);
    }
    c
}

fn sweep_run(out: &Path, extra: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = bin();
    c.args(["sweep", "run"])
        .arg(spec())
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--jobs", "2"])
        .args(extra);
    for (k, v) in env {
        c.env(k, v);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
    let map: BTreeMap<String, String> = pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    move |k| map.get(k).cloned()
}

#[test]
fn shards_come_from_the_flag_slurm_or_an_indexed_job() {
    assert_eq!(Shard::parse("2/5"), Ok(Shard { index: 2, count: 5 }));
    for bad in ["5/5", "1", "a/2", "1/0", "-1/3"] {
        assert!(
            Shard::parse(bad)
                .unwrap_err()
                .starts_with("--shard: expected K/N"),
            "{bad}"
        );
    }
    assert_eq!(Shard { index: 1, count: 3 }.runs(8), vec![1, 4, 7]);
    assert_eq!(Shard::from_env(env(&[])), Ok(None));
    // A 1-based array (--array=1-4): task 3 is shard 2 of 4.
    let slurm = env(&[
        ("SLURM_ARRAY_TASK_ID", "3"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
    ]);
    assert_eq!(
        Shard::from_env(slurm),
        Ok(Some(Shard { index: 2, count: 4 }))
    );
    let e = Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "3")])).unwrap_err();
    assert!(e.contains("SLURM_ARRAY_TASK_COUNT"), "{e}");
    let k8s = env(&[("JOB_COMPLETION_INDEX", "0"), ("AUVSWARM_SHARDS", "3")]);
    assert_eq!(Shard::from_env(k8s), Ok(Some(Shard { index: 0, count: 3 })));
    let e = Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "0")])).unwrap_err();
    assert!(e.contains("AUVSWARM_SHARDS"), "{e}");
    let e = Shard::from_env(env(&[
        ("JOB_COMPLETION_INDEX", "x"),
        ("AUVSWARM_SHARDS", "3"),
    ]))
    .unwrap_err();
    assert!(
        e.starts_with("JOB_COMPLETION_INDEX: expected a non-negative integer"),
        "{e}"
    );
    assert_eq!(index_ranges(&[0, 3, 4, 5, 9, 11, 12]), "0, 3-5, 9, 11-12");
}

#[test]
fn three_shards_merge_to_the_unsharded_runs_csv_and_parquet_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    sweep_run(&whole, &[], &[]);
    // Shard 0 by flag, 1 as a Slurm array task (1-based array), 2 as an Indexed Job pod.
    let shards: Vec<PathBuf> = (0..3)
        .map(|k| dir.path().join(format!("shard{k}")))
        .collect();
    let o = sweep_run(&shards[0], &["--shard", "0/3"], &[]);
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("shard 0/3 of 12 runs: 4 runs"));
    sweep_run(
        &shards[1],
        &[],
        &[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ],
    );
    sweep_run(
        &shards[2],
        &[],
        &[("JOB_COMPLETION_INDEX", "2"), ("AUVSWARM_SHARDS", "3")],
    );
    // A shard writes its records only, the runs with index ≡ K (mod 3).
    assert!(!shards[1].join("runs.csv").exists());
    let mut names: Vec<String> = std::fs::read_dir(shards[1].join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "00000001.json",
            "00000004.json",
            "00000007.json",
            "00000010.json"
        ]
    );
    let merged = dir.path().join("merged");
    let o = bin()
        .args(["sweep", "merge"])
        .arg(&merged)
        .args(&shards)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(merged.join("runs.csv")).unwrap(),
        std::fs::read(whole.join("runs.csv")).unwrap()
    );
    assert_eq!(
        std::fs::read(merged.join("runs.parquet")).unwrap(),
        std::fs::read(whole.join("runs.parquet")).unwrap()
    );
    assert_eq!(
        std::fs::read(merged.join("report.md")).unwrap(),
        std::fs::read(whole.join("report.md")).unwrap()
    );
}

#[test]
fn a_merge_with_runs_missing_lists_them_and_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let shards: Vec<PathBuf> = (0..2).map(|k| dir.path().join(format!("s{k}"))).collect();
    for (k, d) in shards.iter().enumerate() {
        sweep_run(d, &["--shard", &format!("{k}/2")], &[]);
    }
    // Shard 1's runs 3 and 5 were cut off.
    for k in [3, 5] {
        std::fs::remove_file(auvswarm::sweep::runner::record_path(&shards[1], k)).unwrap();
    }
    let out = dir.path().join("out");
    assert_eq!(
        merge(&out, &shards).unwrap_err(),
        MergeError::Missing(vec![3, 5])
    );
    let o = bin()
        .args(["sweep", "merge"])
        .arg(&out)
        .args(&shards[..1])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr).trim(),
        "sweep merge: 6 runs missing: 1, 3, 5, 7, 9, 11"
    );
    assert!(!out.join("runs.csv").exists());
    // Resubmitting the shard redoes only the missing runs; then the merge goes through,
    // and a directory named twice counts once.
    let o = sweep_run(&shards[1], &["--shard", "1/2"], &[]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("6 runs (2 run now, 4 done before)"));
    let all = [shards.clone(), vec![shards[0].clone()]].concat();
    let (_, runs) = merge(&out, &all).unwrap();
    assert_eq!(runs, 12);
}

#[test]
fn shards_of_different_specs_or_overlapping_shards_do_not_merge() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    sweep_run(&a, &["--shard", "0/2"], &[]);
    let other = dir.path().join("other.json");
    std::fs::write(
        &other,
        serde_json::json!({"base": {"preset": "paper"}, "seeds": [1],
            "parameters": [{"pointer": "/duration_s", "values": [1]}]})
        .to_string(),
    )
    .unwrap();
    let b = dir.path().join("b");
    let o = bin()
        .args(["sweep", "run"])
        .arg(&other)
        .arg("--out")
        .arg(&b)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success());
    let e = merge(&dir.path().join("out"), &[a.clone(), b]).unwrap_err();
    assert!(matches!(e, MergeError::DifferentSpecs(_)), "{e}");
    // Two copies of one shard under different names hold the same runs twice.
    let copy = dir.path().join("copy");
    std::fs::create_dir_all(copy.join("runs")).unwrap();
    std::fs::copy(a.join("sweep.json"), copy.join("sweep.json")).unwrap();
    for k in [0, 2] {
        let name = format!("runs/{k:08}.json");
        std::fs::copy(a.join(&name), copy.join(&name)).unwrap();
    }
    let e = merge(&dir.path().join("out"), &[a, copy]).unwrap_err();
    assert_eq!(e, MergeError::Duplicated(vec![0, 2]));
}

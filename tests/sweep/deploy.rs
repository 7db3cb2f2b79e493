//! The shipped batch files (`deploy/`) without a cluster: the Kubernetes Indexed Job's
//! command, environment and mounts read from its manifest and run for every index, and the
//! Slurm array task's script run with the variables Slurm gives each task; both merged and
//! compared with an unsharded run, byte for byte. `.ci/slurm` runs the Slurm files on a real
//! Slurm; `.ci/run` validates the manifest against the Kubernetes API's schemas.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde::Deserialize;
use serde_json::Value;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The binary with no batch system's variables from the environment the tests run in.
fn clean(mut c: Command) -> Command {
    for (name, _) in std::env::vars() {
        if name.starts_with("SLURM_")
            || name == "JOB_COMPLETION_INDEX"
            || name == "AUVSWARM_SHARDS"
            || name == "AUVSWARM_BIN"
        {
            c.env_remove(name);
        }
    }
    c
}

fn succeed(mut c: Command) -> Output {
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{c:?}: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn unsharded(spec: &Path, out: &Path) {
    let mut c = clean(Command::new(env!("CARGO_BIN_EXE_auvswarm")));
    c.args(["sweep", "run"])
        .arg(spec)
        .arg("--out")
        .arg(out)
        .arg("--quiet");
    succeed(c);
}

fn assert_same_outputs(merged: &Path, whole: &Path) {
    for file in ["runs.csv", "report.json", "report.md"] {
        assert!(
            std::fs::read(merged.join(file)).unwrap() == std::fs::read(whole.join(file)).unwrap(),
            "{file} of the merge differs from the unsharded run's"
        );
    }
}

fn manifest() -> Vec<Value> {
    let text = std::fs::read_to_string(root().join("deploy/kubernetes/sweep-job.yaml")).unwrap();
    serde_yaml_ng::Deserializer::from_str(&text)
        .map(|doc| Value::deserialize(doc).expect("sweep-job.yaml is YAML"))
        .collect()
}

fn object<'a>(docs: &'a [Value], kind: &str, name: &str) -> &'a Value {
    docs.iter()
        .find(|d| d["kind"] == kind && d["metadata"]["name"] == name)
        .unwrap_or_else(|| panic!("no {kind} {name} in sweep-job.yaml"))
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("not a list: {v}"))
        .iter()
        .map(|s| s.as_str().expect("a string").to_owned())
        .collect()
}

/// A Job's only container as a command on this machine: its args, its env, and each volume
/// mount's path mapped to a local directory (`local(volume name)`).
fn job_command(job: &Value, local: &dyn Fn(&str) -> PathBuf) -> Command {
    let pod = &job["spec"]["template"]["spec"];
    let containers = pod["containers"].as_array().unwrap();
    assert_eq!(containers.len(), 1, "one container");
    let container = &containers[0];
    let mounts: Vec<(String, PathBuf)> = container["volumeMounts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m["mountPath"].as_str().unwrap().to_owned(),
                local(m["name"].as_str().unwrap()),
            )
        })
        .collect();
    let mut c = clean(Command::new(env!("CARGO_BIN_EXE_auvswarm")));
    for arg in strings(&container["args"]) {
        let mapped = mounts.iter().find_map(|(at, dir)| {
            arg.strip_prefix(at.as_str())
                .filter(|rest| rest.is_empty() || rest.starts_with('/'))
                .map(|rest| format!("{}{rest}", dir.display()))
        });
        c.arg(mapped.unwrap_or(arg));
    }
    for e in container["env"].as_array().into_iter().flatten() {
        c.env(e["name"].as_str().unwrap(), e["value"].as_str().unwrap());
    }
    c
}

#[test]
fn the_indexed_job_of_the_manifest_run_for_every_index_merges_to_the_unsharded_run() {
    let docs = manifest();
    let sweep = object(&docs, "Job", "auvswarm-sweep");
    let merge = object(&docs, "Job", "auvswarm-sweep-merge");
    assert_eq!(sweep["spec"]["completionMode"], "Indexed");
    let completions = sweep["spec"]["completions"].as_u64().unwrap();
    let env = &sweep["spec"]["template"]["spec"]["containers"][0]["env"];
    let shards = env
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["name"] == "AUVSWARM_SHARDS")
        .expect("the pods are told the shard count");
    assert_eq!(
        shards["value"].as_str().unwrap().parse::<u64>().unwrap(),
        completions,
        "AUVSWARM_SHARDS must equal the Job's completions"
    );
    assert!(completions > 1);

    // The ConfigMap's spec in a directory standing for its volume, the claim in another.
    let dir = tempfile::tempdir().unwrap();
    let spec_dir = dir.path().join("spec-volume");
    std::fs::create_dir_all(&spec_dir).unwrap();
    let config = object(&docs, "ConfigMap", "auvswarm-sweep-spec");
    for (file, text) in config["data"].as_object().unwrap() {
        std::fs::write(spec_dir.join(file), text.as_str().unwrap()).unwrap();
    }
    let claim = dir.path().join("claim");
    std::fs::create_dir_all(&claim).unwrap();
    let volumes = |job: &Value| -> Vec<(String, PathBuf)> {
        job["spec"]["template"]["spec"]["volumes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| {
                let name = v["name"].as_str().unwrap().to_owned();
                let path = if v["configMap"]["name"] == "auvswarm-sweep-spec" {
                    spec_dir.clone()
                } else {
                    assert_eq!(v["persistentVolumeClaim"]["claimName"], "auvswarm-sweep");
                    claim.clone()
                };
                (name, path)
            })
            .collect()
    };
    let local = |job: &Value| {
        let vols = volumes(job);
        move |name: &str| {
            vols.iter()
                .find(|(n, _)| n == name)
                .map(|(_, p)| p.clone())
                .unwrap_or_else(|| panic!("no volume {name}"))
        }
    };

    // Each pod as the Job starts it: JOB_COMPLETION_INDEX set by the Job controller.
    for index in 0..completions {
        let mut c = job_command(sweep, &local(sweep));
        c.env("JOB_COMPLETION_INDEX", index.to_string());
        let o = succeed(c);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            stdout.starts_with(&format!("shard {index}/{completions} of ")),
            "{stdout}"
        );
    }
    let o = succeed(job_command(merge, &local(merge)));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.starts_with("merged 12 runs"), "{stdout}");

    let whole = dir.path().join("whole");
    unsharded(&spec_dir.join("spec.json"), &whole);
    assert_same_outputs(&claim.join("sweep"), &whole);
}

/// `deploy/slurm/NAME` under bash, with the binary in AUVSWARM_BIN.
fn slurm_script(name: &str) -> Command {
    let mut c = clean(Command::new("bash"));
    c.arg(root().join("deploy/slurm").join(name))
        .env("AUVSWARM_BIN", env!("CARGO_BIN_EXE_auvswarm"));
    c
}

#[test]
fn the_slurm_array_script_run_as_each_task_merges_to_the_unsharded_run() {
    let spec = root().join("api/sweeps/small.json");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // `sbatch --array=1-4 --cpus-per-task=1`: the variables Slurm gives task ID of it.
    let (min, max) = (1, 4);
    for id in min..=max {
        let mut c = slurm_script("sweep.sbatch");
        c.arg(&spec)
            .arg(&out)
            .env("SLURM_ARRAY_JOB_ID", "77")
            .env("SLURM_ARRAY_TASK_ID", id.to_string())
            .env("SLURM_ARRAY_TASK_MIN", min.to_string())
            .env("SLURM_ARRAY_TASK_MAX", max.to_string())
            .env("SLURM_ARRAY_TASK_STEP", "1")
            .env("SLURM_ARRAY_TASK_COUNT", (max - min + 1).to_string())
            .env("SLURM_CPUS_PER_TASK", "1");
        let o = succeed(c);
        let k = id - min;
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            stdout.starts_with(&format!("shard {k}/4 of 12 runs: 3 runs")),
            "{stdout}"
        );
        assert!(out.join(format!("shard-{k}/sweep.json")).exists());
    }
    let mut c = slurm_script("merge.sbatch");
    c.arg(&out).arg("4");
    succeed(c);
    let whole = dir.path().join("whole");
    unsharded(&spec, &whole);
    assert_same_outputs(&out, &whole);

    // Outside an array the script refuses, rather than run the whole sweep as "shard 0".
    let mut c = slurm_script("sweep.sbatch");
    c.arg(&spec).arg(dir.path().join("lone"));
    let o = c.output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a job array task"));
    // A merge short of a shard names the runs missing and writes nothing.
    let mut c = slurm_script("merge.sbatch");
    c.arg(&out).arg("3");
    let o = c.output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("runs missing: 3, 7, 11"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

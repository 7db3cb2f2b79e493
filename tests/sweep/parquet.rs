//! `runs.parquet`: read back with the parquet crate's own reader, every value is the record's
//! with its type (INT64, DOUBLE, UTF-8; OPTIONAL where a run may have none); the bytes are
//! the same for the same records, in one process or another; and the reconfiguration and
//! per-follower columns carry the paper run's known values.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use auvswarm::sweep::parquet::{SPEC_SHA256_KEY, runs_parquet};
use auvswarm::sweep::record::{Metrics, RunRecord, follower_settling_column};
use auvswarm::sweep::runner::{Progress, RunOptions, read_record, run_sweep, write_outputs};
use auvswarm::sweep::{Plan, SweepSpec};
use parquet::basic::{LogicalType, Type as PhysicalType};
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::Field;
use serde_json::{Value, json};

fn plan_of(spec: Value) -> Plan {
    let plan = Plan::new(SweepSpec::from_json(&spec.to_string()).unwrap()).unwrap();
    plan.validate().unwrap();
    plan
}

/// The paper scenario to 25 s (the comm loss at 20 s) and to 75 s (the formation change at
/// 70 s too), under two integration schemes: integer, float and object parameters.
fn paper_plan() -> Plan {
    plan_of(json!({
        "base": {"preset": "paper"},
        "controllers": ["ppfntsmc", "ftitsmc"],
        "seeds": [1, 2],
        "combine": "zip",
        "parameters": [
            {"pointer": "/duration_s", "values": [25, 75]},
            {"pointer": "/current/mu", "values": [1.5, 2.25]},
            {"pointer": "/integration", "values": [{"scheme": "coupled"}, {"scheme": "multirate"}]}
        ]
    }))
}

fn run_all(plan: &Plan, dir: &Path, jobs: usize) -> Vec<RunRecord> {
    let opts = RunOptions {
        jobs,
        progress: Progress::Quiet,
        only: None,
        write_telemetry: false,
    };
    let report = run_sweep(plan, dir, &opts).unwrap();
    write_outputs(dir, plan, &report.records).unwrap();
    report.records
}

/// A column's schema as read back: physical type, logical type, optional.
type ColumnType = (PhysicalType, Option<LogicalType>, bool);

/// A file read back: each column's type by name, the rows as name → value, and the file's
/// key-value metadata.
struct ReadBack {
    schema: Vec<(String, ColumnType)>,
    rows: Vec<BTreeMap<String, Field>>,
    metadata: BTreeMap<String, String>,
}

/// The file read back with the crate's own reader.
fn read_back(bytes: &[u8]) -> ReadBack {
    let file = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(file.path(), bytes).unwrap();
    let reader = SerializedFileReader::new(std::fs::File::open(file.path()).unwrap()).unwrap();
    let meta = reader.metadata().file_metadata();
    let schema = meta
        .schema_descr()
        .columns()
        .iter()
        .map(|c| {
            (
                c.name().to_owned(),
                (
                    c.physical_type(),
                    c.logical_type_ref().cloned(),
                    c.self_type().is_optional(),
                ),
            )
        })
        .collect();
    let kv = meta
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                .collect()
        })
        .unwrap_or_default();
    let rows: Vec<BTreeMap<String, Field>> = reader
        .get_row_iter(None)
        .unwrap()
        .map(|row| {
            row.unwrap()
                .get_column_iter()
                .map(|(name, field)| (name.clone(), field.clone()))
                .collect()
        })
        .collect();
    ReadBack {
        schema,
        rows,
        metadata: kv,
    }
}

fn uint() -> Option<LogicalType> {
    Some(LogicalType::integer(64, false))
}

/// A number the record has or not, as the file must hold it.
fn number(x: Option<f64>) -> Field {
    match x.filter(|x| x.is_finite()) {
        Some(x) => Field::Double(x),
        None => Field::Null,
    }
}

/// Checks every column of every row against the records, by name and type.
fn assert_matches(plan: &Plan, records: &[RunRecord], bytes: &[u8]) {
    let ReadBack {
        schema,
        rows,
        metadata: kv,
    } = read_back(bytes);
    assert_eq!(
        kv.get(SPEC_SHA256_KEY).map(String::as_str),
        Some(plan.hash())
    );
    let csv = auvswarm::sweep::record::runs_csv(plan, records);
    let header = cells(csv.lines().next().unwrap());
    let names: Vec<String> = schema.iter().map(|(n, _)| n.clone()).collect();
    assert_eq!(names, header, "the columns of runs.csv, in its order");
    let types: BTreeMap<&str, &ColumnType> = schema.iter().map(|(n, t)| (n.as_str(), t)).collect();
    let text = Some(LogicalType::String);
    for name in [
        "run",
        "point",
        "seed",
        "bound_exits",
        "samples_outside_bound",
        "reconfigurations",
    ] {
        assert_eq!(*types[name], (PhysicalType::INT64, uint(), false), "{name}");
    }
    for name in ["controller", "outcome"] {
        assert_eq!(
            *types[name],
            (PhysicalType::BYTE_ARRAY, text.clone(), false),
            "{name}"
        );
    }
    assert_eq!(
        types["reason"],
        &(PhysicalType::BYTE_ARRAY, text.clone(), true)
    );
    let numbers = [
        "settling_time_s",
        "max_final_error",
        "trigger_ratio",
        "saturated_fraction",
        "observer_rms_velocity",
        "observer_rms_disturbance",
        "final_tree_cost_m",
        "total_assignment_cost_m",
        "max_assignment_cost_m",
    ];
    let followers: Vec<String> = plan
        .follower_ids()
        .iter()
        .map(|id| follower_settling_column(*id))
        .collect();
    for name in numbers
        .iter()
        .copied()
        .chain(followers.iter().map(String::as_str))
    {
        assert_eq!(*types[name], (PhysicalType::DOUBLE, None, true), "{name}");
    }
    assert_eq!(rows.len(), records.len());
    for (row, r) in rows.iter().zip(records) {
        assert_eq!(row["run"], Field::ULong(r.index));
        assert_eq!(row["point"], Field::ULong(r.point));
        assert_eq!(row["seed"], Field::ULong(r.seed));
        assert_eq!(row["controller"], Field::Str(r.controller.clone()));
        assert_eq!(row["outcome"], Field::Str(r.outcome.clone()));
        let reason = r.reason.clone().map_or(Field::Null, Field::Str);
        assert_eq!(row["reason"], reason);
        let m = &r.metrics;
        assert_eq!(row["bound_exits"], Field::ULong(m.bound_exits));
        assert_eq!(
            row["samples_outside_bound"],
            Field::ULong(m.samples_outside_bound)
        );
        assert_eq!(row["reconfigurations"], Field::ULong(m.reconfigurations));
        assert_eq!(row["settling_time_s"], number(m.settling_time_s));
        assert_eq!(row["max_final_error"], number(m.max_final_error));
        assert_eq!(row["trigger_ratio"], number(m.trigger_ratio));
        assert_eq!(row["saturated_fraction"], number(m.saturated_fraction));
        assert_eq!(
            row["observer_rms_velocity"],
            number(m.observer_rms_velocity)
        );
        assert_eq!(
            row["observer_rms_disturbance"],
            number(m.observer_rms_disturbance)
        );
        assert_eq!(row["final_tree_cost_m"], number(m.final_tree_cost_m));
        assert_eq!(
            row["total_assignment_cost_m"],
            number(m.total_assignment_cost_m)
        );
        assert_eq!(
            row["max_assignment_cost_m"],
            number(m.max_assignment_cost_m)
        );
        for id in plan.follower_ids() {
            let x = m.follower_settling_time_s.get(id).copied().flatten();
            assert_eq!(
                row[&follower_settling_column(*id)],
                number(x),
                "follower {id}"
            );
        }
        for (pointer, v) in plan.pointers().iter().zip(&r.values) {
            let (physical, _, optional) = types[pointer];
            assert!(!optional, "{pointer}");
            let expected = match physical {
                PhysicalType::INT64 => Field::Long(v.as_i64().unwrap()),
                PhysicalType::DOUBLE => Field::Double(v.as_f64().unwrap()),
                _ => Field::Str(match v {
                    Value::String(s) => s.clone(),
                    other => other.to_string(),
                }),
            };
            assert_eq!(row[*pointer], expected, "{pointer}");
        }
    }
}

#[test]
fn runs_parquet_reads_back_to_the_records_of_a_real_sweep() {
    let plan = paper_plan();
    let dir = tempfile::tempdir().unwrap();
    let records = run_all(&plan, dir.path(), 2);
    let bytes = std::fs::read(dir.path().join("runs.parquet")).unwrap();
    assert_eq!(&bytes[..4], b"PAR1");
    assert_matches(&plan, &records, &bytes);
    let ReadBack { schema, rows, .. } = read_back(&bytes);
    let types: BTreeMap<String, ColumnType> = schema.into_iter().collect();
    // Written as given: integers.
    assert_eq!(types["/duration_s"].0, PhysicalType::INT64);
    assert_eq!(types["/current/mu"].0, PhysicalType::DOUBLE);
    assert_eq!(types["/integration"].0, PhysicalType::BYTE_ARRAY);
    assert_eq!(
        rows[0]["/integration"],
        Field::Str(r#"{"scheme":"coupled"}"#.into())
    );
    // Nulls are there to check: the 25 s runs have no formation change.
    assert_eq!(rows[0]["total_assignment_cost_m"], Field::Null);
    assert!(matches!(
        rows[7]["total_assignment_cost_m"],
        Field::Double(_)
    ));
}

#[test]
fn the_paper_runs_carry_their_reconfigurations_and_per_follower_settling() {
    let plan = paper_plan();
    let dir = tempfile::tempdir().unwrap();
    let records = run_all(&plan, dir.path(), 2);
    assert_eq!(plan.follower_ids(), [1, 2, 3, 4, 5]);
    for r in &records {
        let m = &r.metrics;
        let long = r.values[0] == json!(75);
        // MODEL §6: AUV-1's comm loss at 20 s (Prim: 0→2, 2→3, 3→5, 5→4, cost 19); at 70 s
        // the formation change (Hungarian cost 13 over the slots; Prim over the new slots 14).
        assert_eq!(
            m.reconfigurations,
            if long { 2 } else { 1 },
            "run {}",
            r.index
        );
        let tree = m.final_tree_cost_m.unwrap();
        let assignment = m.total_assignment_cost_m;
        if long {
            assert!((tree - 14.0).abs() < 1e-9, "run {}: {tree}", r.index);
            let a = assignment.unwrap();
            assert!((a - 13.0).abs() < 1e-9, "run {}: {a}", r.index);
            assert_eq!(m.max_assignment_cost_m, assignment);
        } else {
            assert!((tree - 19.0).abs() < 1e-9, "run {}: {tree}", r.index);
            assert_eq!((assignment, m.max_assignment_cost_m), (None, None));
        }
        // The per-follower times are the summary's; the worst of them is settling_time_s.
        let summary = r.summary.as_ref().unwrap();
        let by_id: BTreeMap<u32, Option<f64>> = summary
            .followers
            .iter()
            .map(|f| (f.id, f.settling_time_s))
            .collect();
        assert_eq!(m.follower_settling_time_s, by_id);
        let all: Option<Vec<f64>> = by_id.values().copied().collect();
        assert_eq!(
            m.settling_time_s,
            all.map(|v| v.into_iter().fold(f64::MIN, f64::max))
        );
    }
    // Each follower's cell in runs.csv is its time, or empty when it never settled.
    let csv = std::fs::read_to_string(dir.path().join("runs.csv")).unwrap();
    let header = cells(csv.lines().next().unwrap());
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for (line, r) in csv.lines().skip(1).zip(&records) {
        let cells = cells(line);
        assert_eq!(cells.len(), header.len(), "{line}");
        for id in plan.follower_ids() {
            let cell = cells[col(&follower_settling_column(*id))].as_str();
            match r.metrics.follower_settling_time_s[id] {
                Some(x) => assert_eq!(cell.parse::<f64>().unwrap(), x),
                None => assert_eq!(cell, ""),
            }
        }
        assert_eq!(
            cells[col("reconfigurations")],
            r.metrics.reconfigurations.to_string()
        );
    }
}

/// The cells of one runs.csv line (RFC 4180 quoting; no line breaks inside a cell here).
fn cells(line: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                out.last_mut().unwrap().push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(String::new()),
            (c, _) => out.last_mut().unwrap().push(c),
        }
    }
    out
}

/// Hand-made records: the largest seed, a failed run with no summary, a reason to quote,
/// numbers that are not finite.
fn odd_records() -> (Plan, Vec<RunRecord>) {
    let plan = plan_of(json!({
        "base": {"preset": "paper"},
        "seeds": [1, u64::MAX],
        "parameters": [
            {"pointer": "/n_sub", "values": [10, 20]},
            {"pointer": "/followers/0/fault", "values": [null, {"onset_s": 5, "severity": [1, 1, 1, 1, 1, 1], "health": [0.5, 0.5, 0.5, 0.7, 0.7, 0.7], "bias": [4, 4, 4, 4, 4, 4]}]}
        ]
    }));
    let records = (0..plan.runs())
        .map(|i| {
            let run = plan.run(i).unwrap();
            let mut r = RunRecord::failed(&run, format!("run {i}: \"diverged\", at t = 1 s"), 0.5);
            if i % 2 == 1 {
                r.outcome = "held".into();
                r.reason = None;
                r.metrics = Metrics {
                    settling_time_s: Some(12.25),
                    bound_exits: 3,
                    max_final_error: Some(f64::NAN),
                    trigger_ratio: Some(f64::INFINITY),
                    reconfigurations: 7,
                    final_tree_cost_m: Some(19.0),
                    follower_settling_time_s: [(1, Some(1.5)), (2, None), (99, Some(4.0))]
                        .into_iter()
                        .collect(),
                    ..Metrics::default()
                };
            }
            r
        })
        .collect();
    (plan, records)
}

#[test]
fn odd_records_read_back_with_nulls_and_unsigned_seeds() {
    let (plan, records) = odd_records();
    let bytes = runs_parquet(&plan, &records).unwrap();
    assert_matches(&plan, &records, &bytes);
    let ReadBack { schema, rows, .. } = read_back(&bytes);
    let types: BTreeMap<String, ColumnType> = schema.into_iter().collect();
    assert_eq!(types["/n_sub"].0, PhysicalType::INT64);
    // null and an object together: text, each value as its runs.csv cell.
    assert_eq!(types["/followers/0/fault"].0, PhysicalType::BYTE_ARRAY);
    assert_eq!(rows[0]["/followers/0/fault"], Field::Str("null".into()));
    assert_eq!(rows[1]["seed"], Field::ULong(u64::MAX));
    assert_eq!(rows[1]["max_final_error"], Field::Null);
    assert_eq!(rows[1]["trigger_ratio"], Field::Null);
    assert_eq!(rows[1]["settling_time_s.f2"], Field::Null);
    assert_eq!(rows[1]["settling_time_s.f1"], Field::Double(1.5));
    assert_eq!(rows[0]["final_tree_cost_m"], Field::Null);
    // A follower the base scenario does not have gets no column.
    assert!(!types.contains_key("settling_time_s.f99"));
    // No records: the columns and no rows.
    let empty = runs_parquet(&plan, &[]).unwrap();
    let ReadBack { schema, rows, .. } = read_back(&empty);
    assert_eq!(schema.len(), types.len());
    assert!(rows.is_empty());
}

#[test]
fn two_writes_of_the_same_records_give_the_same_bytes_in_any_process() {
    let (plan, records) = odd_records();
    let a = runs_parquet(&plan, &records).unwrap();
    assert_eq!(a, runs_parquet(&plan, &records).unwrap());
    // Wall time is not in the file.
    let mut slower = records.clone();
    for r in &mut slower {
        r.wall_time_s *= 3.0;
    }
    assert_eq!(a, runs_parquet(&plan, &slower).unwrap());
    // Another process (the command line, two threads) writes what this one writes from the
    // records it left.
    let dir = tempfile::tempdir().unwrap();
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("api/sweeps/small.json");
    let o = Command::new(env!("CARGO_BIN_EXE_auvswarm"))
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .args(["sweep", "run"])
        .arg(&spec)
        .arg("--out")
        .arg(dir.path())
        .args(["--jobs", "2", "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plan = auvswarm::cli::sweep::load_plan(&spec).unwrap();
    let records: Vec<RunRecord> = (0..plan.runs())
        .map(|i| read_record(dir.path(), i).unwrap())
        .collect();
    let written = std::fs::read(dir.path().join("runs.parquet")).unwrap();
    assert_eq!(written, runs_parquet(&plan, &records).unwrap());
    assert_matches(&plan, &records, &written);
    // And one thread in this process gives the same file.
    let one = tempfile::tempdir().unwrap();
    run_all(&plan, one.path(), 1);
    assert_eq!(
        std::fs::read(one.path().join("runs.parquet")).unwrap(),
        written
    );
}

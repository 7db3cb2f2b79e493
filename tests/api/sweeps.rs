//! Sweeps on the server (issue 13 §5): a sweep submitted over HTTP runs to the same
//! `runs.csv` and `report.json` as `sweep run` on the same spec, pages through its runs,
//! refuses bad specs naming the run and the pointer, obeys its limits, and cancels.

use std::time::{Duration, Instant};

use auvswarm::config::Config;
use auvswarm::sweep::runner::{Progress, RunOptions, run_sweep, write_outputs};
use auvswarm::sweep::{Plan, SweepSpec};
use serde_json::{Value, json};

use crate::contract::assert_matches_schema;
use crate::helpers::{TestApp, WAIT, assert_error, spawn_app, spawn_with};

/// Eight short runs: two controllers × two seeds × two current strengths, 3 s each.
fn small_spec() -> Value {
    json!({
        "name": "server small",
        "base": {"preset": "paper"},
        "controllers": ["ppfntsmc", "ftitsmc"],
        "seeds": {"from": 1, "count": 2},
        "parameters": [
            {"pointer": "/duration_s", "values": [3]},
            {"pointer": "/current/mu", "values": [1.5, 3]}
        ]
    })
}

/// One paper run of ten simulated hours (minutes of wall time): still running when cancelled.
fn long_spec() -> Value {
    json!({
        "base": {"preset": "paper"},
        "seeds": [1],
        "parameters": [{"pointer": "/duration_s", "values": [36000]}]
    })
}

/// One sweep thread, and runs as long as [`long_spec`]'s allowed.
fn one_thread() -> Config {
    Config {
        sweep_workers: 1,
        max_duration_s: 36000.0,
        ..Config::default()
    }
}

async fn create(app: &TestApp, spec: &Value) -> (String, Value) {
    let r = app.post_json("/v1/sweeps", spec).await;
    assert_eq!(r.status().as_u16(), 201);
    let location = r.headers()["location"].to_str().unwrap().to_owned();
    let body: Value = r.json().await.unwrap();
    assert_matches_schema("SweepResponse", &body);
    assert_eq!(
        location,
        format!("/v1/sweeps/{}", body["sweep"]["id"].as_str().unwrap())
    );
    (location, body["sweep"].clone())
}

async fn sweep(app: &TestApp, location: &str) -> Value {
    let r = app.get(location).await;
    assert_eq!(r.status().as_u16(), 200);
    let body: Value = r.json().await.unwrap();
    assert_matches_schema("SweepResponse", &body);
    body["sweep"].clone()
}

/// Polls until the sweep's state satisfies `done`, within `bound`.
async fn wait_for(
    app: &TestApp,
    location: &str,
    bound: Duration,
    done: impl Fn(&Value) -> bool,
) -> Value {
    let start = Instant::now();
    loop {
        let s = sweep(app, location).await;
        if done(&s) {
            return s;
        }
        assert!(start.elapsed() < bound, "sweep still {s} after {bound:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The CLI's outputs for `spec`: the sweep module run into a temporary directory.
fn local_outputs(spec: &Value) -> (String, String) {
    let plan = Plan::new(SweepSpec::from_json(&spec.to_string()).unwrap()).unwrap();
    plan.validate().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        jobs: 1,
        progress: Progress::Quiet,
        only: None,
        write_telemetry: false,
    };
    let report = run_sweep(&plan, dir.path(), &opts).unwrap();
    write_outputs(dir.path(), &plan, &report.records).unwrap();
    let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap();
    (read("runs.csv"), read("report.json"))
}

#[tokio::test]
async fn a_sweep_runs_to_the_clis_runs_csv_and_report() {
    let app = spawn_app().await;
    let spec = small_spec();
    let (location, created) = create(&app, &spec).await;
    assert_eq!(created["runs"]["total"], 8);
    assert_eq!(created["points"], 2);
    assert_eq!(created["controllers"], json!(["ppfntsmc", "ftitsmc"]));
    assert_eq!(created["parameters"], json!(["/duration_s", "/current/mu"]));
    let done = wait_for(&app, &location, WAIT, |s| s["state"] == "done").await;
    assert_eq!(done["runs"]["done"], 8);
    assert_eq!(done["eta_s"], Value::Null);

    let (csv, report) = local_outputs(&spec);
    let r = app.get(&format!("{location}/runs?format=csv")).await;
    assert_eq!(r.status().as_u16(), 200);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/csv")
    );
    assert_eq!(
        r.text().await.unwrap(),
        csv,
        "the server's runs.csv is the CLI's"
    );
    let r = app.get(&format!("{location}/report")).await;
    assert_eq!(r.status().as_u16(), 200);
    assert_eq!(
        r.text().await.unwrap(),
        report,
        "the server's report.json is the CLI's"
    );
    let r = app.get(&format!("{location}/report?format=md")).await;
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/markdown")
    );
    let md = r.text().await.unwrap();
    assert!(md.contains("ftitsmc") && md.contains("/current/mu"), "{md}");

    // JSON rows carry what runs.csv carries.
    let all: Value = app
        .get(&format!("{location}/runs"))
        .await
        .json()
        .await
        .unwrap();
    assert_matches_schema("SweepRunsResponse", &all);
    let rows = all["runs"].as_array().unwrap();
    assert_eq!(rows.len(), 8);
    assert_eq!(
        (
            all["done"].clone(),
            all["total"].clone(),
            all["next"].clone()
        ),
        (json!(8), json!(8), Value::Null)
    );
    for (row, line) in rows.iter().zip(csv.lines().skip(1)) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(row["index"].to_string(), cells[0]);
        assert_eq!(row["seed"].to_string(), cells[2]);
        assert_eq!(row["controller"], cells[3]);
        assert_eq!(row["parameters"]["/current/mu"].to_string(), cells[5]);
        assert_eq!(row["outcome"], cells[6]);
        assert!(row["wall_time_s"].as_f64().unwrap() > 0.0);
    }
}

#[tokio::test]
async fn runs_page_by_from_and_limit() {
    let app = spawn_app().await;
    let (location, _) = create(&app, &small_spec()).await;
    wait_for(&app, &location, WAIT, |s| s["state"] == "done").await;
    let mut seen = Vec::new();
    let mut from = Some(0);
    let mut pages = 0;
    while let Some(f) = from {
        let page: Value = app
            .get(&format!("{location}/runs?from={f}&limit=3"))
            .await
            .json()
            .await
            .unwrap();
        let runs = page["runs"].as_array().unwrap();
        assert!(runs.len() <= 3);
        seen.extend(runs.iter().map(|r| r["index"].as_u64().unwrap()));
        from = page["next"].as_u64();
        pages += 1;
        assert!(pages <= 4, "paging does not end");
    }
    assert_eq!(pages, 3);
    assert_eq!(seen, (0..8).collect::<Vec<u64>>());
    // A CSV page is the header and those rows of runs.csv.
    let whole = app
        .get(&format!("{location}/runs?format=csv"))
        .await
        .text()
        .await
        .unwrap();
    let page = app
        .get(&format!("{location}/runs?format=csv&from=2&limit=2"))
        .await
        .text()
        .await
        .unwrap();
    let lines: Vec<&str> = whole.lines().collect();
    assert_eq!(page, format!("{}\n{}\n{}\n", lines[0], lines[3], lines[4]));
    let beyond: Value = app
        .get(&format!("{location}/runs?from=100"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(beyond["runs"], json!([]));
    assert_error(
        app.get(&format!("{location}/runs?limit=0")).await,
        400,
        "bad_request",
    )
    .await;
    let m = assert_error(
        app.get(&format!("{location}/runs?format=xlsx")).await,
        400,
        "bad_request",
    )
    .await;
    assert!(m.contains("parquet"), "the formats are named: {m}");
    assert_error(
        app.get(&format!("{location}/runs?from=-1")).await,
        400,
        "bad_request",
    )
    .await;
}

#[tokio::test]
async fn runs_as_parquet_are_the_clis_runs_parquet_whole_and_paged() {
    let app = spawn_app().await;
    let spec = small_spec();
    let (location, _) = create(&app, &spec).await;
    wait_for(&app, &location, WAIT, |s| s["state"] == "done").await;
    let plan = Plan::new(SweepSpec::from_json(&spec.to_string()).unwrap()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        jobs: 1,
        progress: Progress::Quiet,
        only: None,
        write_telemetry: false,
    };
    let records = run_sweep(&plan, dir.path(), &opts).unwrap().records;
    write_outputs(dir.path(), &plan, &records).unwrap();
    let get = |query: String| {
        let app = &app;
        let location = &location;
        async move {
            let r = app.get(&format!("{location}/runs?{query}")).await;
            assert_eq!(r.status().as_u16(), 200);
            assert_eq!(
                r.headers()["content-type"].to_str().unwrap(),
                "application/vnd.apache.parquet"
            );
            r.bytes().await.unwrap().to_vec()
        }
    };
    let whole = get("format=parquet".into()).await;
    assert_eq!(
        whole,
        std::fs::read(dir.path().join("runs.parquet")).unwrap(),
        "the server's runs.parquet is the CLI's"
    );
    // A page is the file the writer makes of those runs; the records here carry the
    // summaries the server drops, which the file never holds.
    let page = get("format=parquet&from=2&limit=3".into()).await;
    assert_eq!(
        page,
        auvswarm::sweep::parquet::runs_parquet(&plan, &records[2..5]).unwrap()
    );
    assert_ne!(page, whole);
    let beyond = get("format=parquet&from=100".into()).await;
    assert_eq!(
        beyond,
        auvswarm::sweep::parquet::runs_parquet(&plan, &[]).unwrap()
    );
    assert_eq!(&beyond[..4], b"PAR1");
}

#[tokio::test]
async fn a_bad_spec_is_422_naming_the_run_and_the_pointer() {
    let app = spawn_app().await;
    let mut spec = small_spec();
    spec["parameters"][1] = json!({"pointer": "/followers/9/rho0", "values": [1]});
    let m = assert_error(
        app.post_json("/v1/sweeps", &spec).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(
        m.contains("run 0") && m.contains("/followers/9/rho0"),
        "{m}"
    );
    // Only the second point is out of range: the message names run 4 (2 seeds × 2 controllers).
    let mut spec = small_spec();
    spec["parameters"][1] = json!({"pointer": "/current/mu", "values": [1.5, -3]});
    let m = assert_error(
        app.post_json("/v1/sweeps", &spec).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("run 4") && m.contains("/current/mu"), "{m}");
    // A spec field, named as the spec spells it.
    let mut spec = small_spec();
    spec["seeds"] = json!({"from": 1, "count": 0});
    let m = assert_error(
        app.post_json("/v1/sweeps", &spec).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("seeds"), "{m}");
    let mut spec = small_spec();
    spec["colour"] = json!(1);
    let m = assert_error(
        app.post_json("/v1/sweeps", &spec).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("colour"), "{m}");
    let mut spec = small_spec();
    spec["keep"] = json!(["telemetry"]);
    spec["keep_runs"] = json!([0]);
    let m = assert_error(
        app.post_json("/v1/sweeps", &spec).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.starts_with("keep:"), "{m}");
    let m = assert_error(
        app.post_raw("/v1/sweeps", "{\"base\": ").await,
        400,
        "malformed_json",
    )
    .await;
    assert!(!m.is_empty());
    // Nothing was queued.
    let list: Value = app.get("/v1/sweeps").await.json().await.unwrap();
    assert_eq!(list["sweeps"], json!([]));
}

#[tokio::test]
async fn the_server_limits_runs_work_and_sweeps_at_once() {
    let app = spawn_with(Config {
        max_sweeps: 1,
        max_sweep_runs: 6,
        max_sweep_follower_samples: 2_000_000,
        sweep_workers: 1,
        ..Config::default()
    })
    .await;
    let m = assert_error(
        app.post_json("/v1/sweeps", &small_spec()).await,
        422,
        "invalid_input",
    )
    .await;
    assert_eq!(
        m,
        "the sweep has 8 runs; this server runs at most 6 per sweep"
    );
    // 5 followers × 360 000 samples is over 2 000 000 follower-samples at the second run.
    let long = json!({"base": {"preset": "paper"}, "seeds": [1, 2],
        "parameters": [{"pointer": "/duration_s", "values": [3600]}]});
    let m = assert_error(
        app.post_json("/v1/sweeps", &long).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(m.contains("follower-samples") && m.contains("run 1"), "{m}");
    let over = json!({"base": {"preset": "paper"}, "seeds": [1],
        "parameters": [{"pointer": "/duration_s", "values": [10, 4000]}]});
    let m = assert_error(
        app.post_json("/v1/sweeps", &over).await,
        422,
        "invalid_input",
    )
    .await;
    assert!(
        m.contains("run 1: /duration_s") && m.contains("3600"),
        "{m}"
    );

    // Counted before anything is expanded: ten million points are never made.
    let huge = json!({"base": {"preset": "paper"}, "seeds": [1],
        "parameters": [{"pointer": "/current/mu", "range": {"from": 1, "to": 2, "count": 10000000}}]});
    let m = assert_error(
        app.post_json("/v1/sweeps", &huge).await,
        422,
        "invalid_input",
    )
    .await;
    assert_eq!(
        m,
        "the sweep has 10000000 runs; this server runs at most 6 per sweep"
    );
    let drawn = json!({"base": {"preset": "paper"}, "seeds": [1, 2], "combine": "random", "samples": 4,
        "parameters": [{"pointer": "/current/mu", "uniform": {"from": 1, "to": 2}}]});
    let m = assert_error(
        app.post_json("/v1/sweeps", &drawn).await,
        422,
        "invalid_input",
    )
    .await;
    assert_eq!(
        m,
        "the sweep has 8 runs; this server runs at most 6 per sweep"
    );

    let mut one = long_spec();
    one["parameters"][0]["values"] = json!([300]);
    let (location, _) = create(&app, &one).await;
    let m = assert_error(
        app.post_json("/v1/sweeps", &one).await,
        429,
        "too_many_requests",
    )
    .await;
    assert!(m.contains("at most 1"), "{m}");
    // Cancelling frees the slot.
    let r = app.client.delete(app.url(&location)).send().await.unwrap();
    assert_eq!(r.status().as_u16(), 204);
    let (second, _) = create(&app, &one).await;
    app.client.delete(app.url(&second)).send().await.unwrap();
}

#[tokio::test]
async fn delete_cancels_a_running_sweep_at_its_next_sample() {
    let app = spawn_with(one_thread()).await;
    let (long, _) = create(&app, &long_spec()).await;
    wait_for(&app, &long, WAIT, |s| s["state"] == "running").await;
    let r = app.client.delete(app.url(&long)).send().await.unwrap();
    assert_eq!(r.status().as_u16(), 204);
    let cancelled = sweep(&app, &long).await;
    assert_eq!(cancelled["state"], "cancelled");
    assert_eq!(cancelled["runs"]["done"], 0);
    // The pool's one thread is free again at once: a short sweep behind it finishes well
    // within the minutes the cancelled run would have taken.
    let mut short = small_spec();
    short["seeds"] = json!([1]);
    short["controllers"] = json!(["ppfntsmc"]);
    let (location, _) = create(&app, &short).await;
    wait_for(&app, &location, WAIT, |s| s["state"] == "done").await;
    let cancelled = sweep(&app, &long).await;
    assert_eq!(
        (
            cancelled["state"].clone(),
            cancelled["runs"]["done"].clone()
        ),
        (json!("cancelled"), json!(0))
    );
    let list: Value = app.get("/v1/sweeps").await.json().await.unwrap();
    assert_matches_schema("SweepListResponse", &list);
    let states: Vec<&str> = list["sweeps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["state"].as_str().unwrap())
        .collect();
    assert_eq!(states, ["cancelled", "done"]);
    // Deleting a finished sweep forgets it.
    let r = app.client.delete(app.url(&long)).send().await.unwrap();
    assert_eq!(r.status().as_u16(), 204);
    assert_error(app.get(&long).await, 404, "not_found").await;
}

#[tokio::test]
async fn an_unknown_sweep_is_404() {
    let app = spawn_app().await;
    let id = "00000000-0000-4000-8000-000000000000";
    for path in ["", "/runs", "/report"] {
        let m = assert_error(
            app.get(&format!("/v1/sweeps/{id}{path}")).await,
            404,
            "not_found",
        )
        .await;
        assert!(m.contains(id), "{m}");
    }
    let r = app
        .client
        .delete(app.url(&format!("/v1/sweeps/{id}")))
        .send()
        .await
        .unwrap();
    assert_error(r, 404, "not_found").await;
    let m = assert_error(app.get("/v1/sweeps/not-a-uuid").await, 404, "not_found").await;
    assert!(m.contains("UUID"), "{m}");
}

#[test]
fn the_shipped_specs_validate_against_the_sweep_spec_schema() {
    let spec = crate::contract::spec();
    let v = crate::contract::validator(&spec, "#/components/schemas/SweepSpec");
    for name in ["small.json", "paper-seeds.json"] {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/api/sweeps/").to_owned() + name;
        let instance: Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        crate::contract::assert_valid(&v, &instance, name);
    }
    crate::contract::assert_valid(&v, &small_spec(), "small_spec");
    // Not vacuous: what the server refuses as a shape, the schema refuses too.
    assert!(!v.is_valid(&json!({"base": {"preset": "paper"}})));
    assert!(!v.is_valid(&json!({"base": {"preset": "paper"}, "seeds": [1], "colour": 1})));
    assert!(!v.is_valid(&json!({"base": {"preset": "paper"}, "seeds": {"from": 1}})));
    assert!(!v.is_valid(&json!({"base": {"preset": "paper"}, "seeds": [1], "combine": "cube"})));
}

#[tokio::test]
async fn shutdown_stops_a_running_sweep_at_its_next_sample() {
    // The shutdown waits for the sweep threads up to ten minutes: returning within the
    // test's bound means the long run stopped, not that the wait ran out.
    let app = spawn_with(Config {
        shutdown_timeout_secs: 600.0,
        ..one_thread()
    })
    .await;
    let (location, _) = create(&app, &long_spec()).await;
    wait_for(&app, &location, WAIT, |s| s["state"] == "running").await;
    let start = Instant::now();
    app.shutdown().await.expect("clean shutdown");
    assert!(start.elapsed() < WAIT, "{:?}", start.elapsed());
}

#[tokio::test]
async fn the_oldest_finished_sweeps_beyond_the_number_kept_are_forgotten() {
    let app = spawn_with(Config {
        max_sweeps_kept: 1,
        ..Config::default()
    })
    .await;
    let mut short = small_spec();
    short["seeds"] = json!([1]);
    short["controllers"] = json!(["ppfntsmc"]);
    let (first, _) = create(&app, &short).await;
    wait_for(&app, &first, WAIT, |s| s["state"] == "done").await;
    let (second, _) = create(&app, &short).await;
    wait_for(&app, &second, WAIT, |s| s["state"] == "done").await;
    // Two finished, one kept: the third's creation forgets the first.
    assert_eq!(app.get(&first).await.status().as_u16(), 200);
    let (third, _) = create(&app, &short).await;
    assert_error(app.get(&first).await, 404, "not_found").await;
    assert_eq!(app.get(&second).await.status().as_u16(), 200);
    assert_eq!(app.get(&third).await.status().as_u16(), 200);
}

//! A sweep's figures over HTTP: listed from the moment the sweep is accepted, drawn from the
//! runs finished so far, the bytes `sweep run` writes once the sweep is done, and 404 in the
//! API's envelope for a name the sweep has no figure of.

use std::time::{Duration, Instant};

use auvswarm::config::Config;
use auvswarm::sweep::runner::{Progress, RunOptions, run_sweep, write_outputs};
use auvswarm::sweep::{Plan, SweepSpec};
use serde_json::{Value, json};

use crate::contract::assert_matches_schema;
use crate::helpers::{TestApp, WAIT, assert_error, spawn_app, spawn_with};

/// Eight short runs over a grid of two parameters (so the heat map is drawn).
fn small_spec() -> Value {
    json!({
        "name": "figures small",
        "base": {"preset": "paper"},
        "controllers": ["ppfntsmc", "ftitsmc"],
        "seeds": {"from": 1, "count": 2},
        "parameters": [
            {"pointer": "/duration_s", "values": [3]},
            {"pointer": "/current/mu", "values": [1.5, 3]}
        ]
    })
}

async fn create(app: &TestApp, spec: &Value) -> String {
    let r = app.post_json("/v1/sweeps", spec).await;
    assert_eq!(r.status().as_u16(), 201);
    r.headers()["location"].to_str().unwrap().to_owned()
}

async fn state(app: &TestApp, location: &str) -> Value {
    let body: Value = app.get(location).await.json().await.unwrap();
    body["sweep"].clone()
}

async fn wait_for_state(app: &TestApp, location: &str, wanted: &str) {
    let start = Instant::now();
    loop {
        let s = state(app, location).await;
        if s["state"] == wanted {
            return;
        }
        assert!(start.elapsed() < WAIT, "sweep still {s} after {WAIT:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn figure_list(app: &TestApp, location: &str) -> Value {
    let r = app.get(&format!("{location}/figures")).await;
    assert_eq!(r.status().as_u16(), 200);
    let body: Value = r.json().await.unwrap();
    assert_matches_schema("SweepFiguresResponse", &body);
    body
}

/// Every figure `sweep run` writes for `spec`, by name.
fn local_figures(spec: &Value) -> Vec<(String, String)> {
    let plan = Plan::new(SweepSpec::from_json(&spec.to_string()).unwrap()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        jobs: 1,
        progress: Progress::Quiet,
        only: None,
        write_telemetry: false,
    };
    let report = run_sweep(&plan, dir.path(), &opts).unwrap();
    write_outputs(dir.path(), &plan, &report.records).unwrap();
    let mut out: Vec<(String, String)> = std::fs::read_dir(dir.path().join("figures"))
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(e.path()).unwrap())
        })
        .collect();
    out.sort();
    out
}

#[tokio::test]
async fn a_finished_sweeps_figures_are_the_clis_bytes() {
    let app = spawn_app().await;
    let spec = small_spec();
    let location = create(&app, &spec).await;
    wait_for_state(&app, &location, "done").await;
    let list = figure_list(&app, &location).await;
    assert_eq!(
        (list["done"].clone(), list["total"].clone()),
        (json!(8), json!(8))
    );
    let entries = list["figures"].as_array().unwrap();
    let names: Vec<&str> = entries
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "boxplots.svg",
            "vs-duration_s.svg",
            "vs-current-mu.svg",
            "success-heatmap.svg"
        ]
    );
    let local = local_figures(&spec);
    assert_eq!(local.len(), entries.len());
    for f in entries {
        let url = f["url"].as_str().unwrap();
        assert_eq!(
            url,
            format!("{location}/figures/{}", f["name"].as_str().unwrap())
        );
        let r = app.get(url).await;
        assert_eq!(r.status().as_u16(), 200);
        assert_eq!(r.headers()["content-type"], "image/svg+xml");
        let body = r.text().await.unwrap();
        let (_, cli) = local.iter().find(|(n, _)| n == &f["name"]).unwrap();
        assert_eq!(&body, cli, "{url}: the server's figure is the CLI's");
        // Asked again, the cached figure is the same.
        assert_eq!(app.get(url).await.text().await.unwrap(), body);
    }
}

#[tokio::test]
async fn figures_are_listed_and_drawn_before_any_run_finishes() {
    // One run of ten simulated hours on one thread: running, none finished, for minutes.
    let app = spawn_with(Config {
        sweep_workers: 1,
        max_duration_s: 36000.0,
        ..Config::default()
    })
    .await;
    let long = json!({
        "base": {"preset": "paper"},
        "seeds": [1],
        "parameters": [{"pointer": "/duration_s", "values": [36000]}]
    });
    let location = create(&app, &long).await;
    wait_for_state(&app, &location, "running").await;
    let list = figure_list(&app, &location).await;
    assert_eq!(
        (list["done"].clone(), list["total"].clone()),
        (json!(0), json!(1))
    );
    let names: Vec<&str> = list["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["boxplots.svg", "vs-duration_s.svg"]);
    let r = app.get(&format!("{location}/figures/boxplots.svg")).await;
    assert_eq!(r.status().as_u16(), 200);
    let svg = r.text().await.unwrap();
    assert!(
        svg.contains("0 runs.") && svg.contains("no run has settling_time_s"),
        "{svg}"
    );
    let r = app.client.delete(app.url(&location)).send().await.unwrap();
    assert_eq!(r.status().as_u16(), 204);
}

#[tokio::test]
async fn an_unknown_figure_or_sweep_is_404() {
    let app = spawn_with(Config {
        sweep_workers: 1,
        ..Config::default()
    })
    .await;
    let mut spec = small_spec();
    spec["seeds"] = json!([1]);
    spec["controllers"] = json!(["ppfntsmc"]);
    let location = create(&app, &spec).await;
    let m = assert_error(
        app.get(&format!("{location}/figures/nope.svg")).await,
        404,
        "not_found",
    )
    .await;
    assert!(
        m.contains("\"nope.svg\"") && m.contains("boxplots.svg, vs-duration_s.svg"),
        "{m}"
    );
    let id = "00000000-0000-4000-8000-000000000000";
    for path in ["/figures", "/figures/boxplots.svg"] {
        let m = assert_error(
            app.get(&format!("/v1/sweeps/{id}{path}")).await,
            404,
            "not_found",
        )
        .await;
        assert!(m.contains(id), "{m}");
    }
    let m = assert_error(
        app.get("/v1/sweeps/not-a-uuid/figures/boxplots.svg").await,
        404,
        "not_found",
    )
    .await;
    assert!(m.contains("UUID"), "{m}");
    wait_for_state(&app, &location, "done").await;
}

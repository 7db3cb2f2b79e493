//! The server's load goals, measured against a real server on a loopback port:
//!
//! * `sessions`: N concurrent real-time paper sessions (default 100), each of which should
//!   keep its real-time factor at or above 1;
//! * `stream`: one real-time paper session streaming at 20 Hz to 200 WebSocket subscribers,
//!   none of which should lose a frame;
//! * `latency`: p50/p99 of `GET /v1/sessions/{id}/state` at an open-loop 500 requests/s
//!   while 8 fast sessions run;
//! * `sweep`: 20 real-time paper sessions (`LOAD_SWEEP_SESSIONS`) while the sweep of
//!   `api/sweeps/paper-seeds.json` keeps every sweep thread busy; each session should keep
//!   its real-time factor at or above 0.99.
//!
//! * `journal`: N real-time paper sessions (default 100) while events are injected into
//!   them at 20/s: every injection is journaled with `synchronous=FULL` before its answer,
//!   so its latency is the cost of durability; the sessions should keep their real-time factor;
//! * `recovery`: 100 finished and 20 running paper sessions in a store, the server stopped
//!   and started again on it: time until it answers with every session listed, until the
//!   running ones are rebuilt by replay, and the first read of a finished one (its replay).
//!
//! * `controller`: lockstep round trips over `/v1/sessions/{id}/controller` from a Rust
//!   client, with one external follower and with five in one frame: round trips per second,
//!   p50 / p99 round-trip time, and the server's own compute time per step (`compute_us`);
//!   the goal is at least 2,000 round trips a second.
//!
//! Every server here keeps a store (in a temporary directory), as `auvswarm serve` does.
//! `cargo bench --bench server_load` runs every phase; `cargo bench --bench server_load --
//! latency` one. `LOAD_SECS` (default 30) sets each phase's length and `LOAD_SESSIONS` the
//! session count of the first; `LOAD_INTEGRATION` (`coupled`, `multirate`, `multirate-rk3`)
//! runs the real-time paper sessions under that integration scheme instead of the preset's.
//! Figures are printed, not asserted: this is a measuring program, and the goals in the README
//! are checked against what it prints.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use auvswarm::config::Config;
use futures_util::StreamExt;
use serde_json::{Value, json};
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tokio_tungstenite::tungstenite::Message;

/// Whole-number environment setting with a default.
fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A server on an ephemeral loopback port, on its own runtime so the load generator's
/// tasks do not share its worker threads.
struct Server {
    addr: SocketAddr,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// The store's directory, removed when the last server on it is gone.
    _data: Option<std::sync::Arc<tempfile::TempDir>>,
}

impl Server {
    /// A server with a store of its own.
    fn start(config: Config) -> Server {
        let data = std::sync::Arc::new(tempfile::tempdir().expect("a temporary data directory"));
        Server::start_on(config, data)
    }

    /// A server on the store in `data` (a restart when another one used it before).
    fn start_on(mut config: Config, data: std::sync::Arc<tempfile::TempDir>) -> Server {
        config.ephemeral = false;
        config.data_dir = data.path().to_path_buf();
        let (addr_tx, addr_rx) = std::sync::mpsc::channel();
        let (stop_tx, stop_rx) = oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
                .expect("server runtime");
            rt.block_on(async move {
                let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
                addr_tx.send(listener.local_addr().unwrap()).unwrap();
                auvswarm::server::run(listener, config, async move {
                    let _ = stop_rx.await;
                })
                .await
                .expect("server");
            });
        });
        Server {
            addr: addr_rx.recv().expect("server address"),
            stop: Some(stop_tx),
            thread: Some(thread),
            _data: Some(data),
        }
    }

    /// Stops the server and hands back its store's directory.
    fn stop(mut self) -> std::sync::Arc<tempfile::TempDir> {
        let data = self._data.take().expect("a store");
        drop(self);
        data
    }

    fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn config(max_sessions: usize) -> Config {
    Config {
        max_sessions,
        drain_secs: 0.0,
        shutdown_timeout_secs: 5.0,
        ..Config::default()
    }
}

async fn create(client: &reqwest::Client, server: &Server, body: Value) -> String {
    let r = client
        .post(server.url("/v1/sessions"))
        .json(&body)
        .send()
        .await
        .expect("POST /v1/sessions");
    assert_eq!(r.status(), 201, "create: {}", r.text().await.unwrap());
    let v: Value = r.json().await.unwrap();
    v["session"]["id"].as_str().unwrap().to_owned()
}

async fn info(client: &reqwest::Client, server: &Server, id: &str) -> Value {
    let v: Value = client
        .get(server.url(&format!("/v1/sessions/{id}")))
        .send()
        .await
        .expect("GET session")
        .json()
        .await
        .unwrap();
    v["session"].clone()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// N real-time paper sessions: simulated time over wall time for each, and the lowest
/// per-second real-time factor any of them reported.
async fn sessions_phase(n: usize, secs: u64) {
    // Each 100 s paper session reserves about 51 MB of kept telemetry for its whole run; the
    // default budget (8 GiB) would refuse the 169th, and the ceiling lies beyond it.
    let server = Server::start(Config {
        max_telemetry_bytes: (n as u64 + 8) * (64 << 20),
        ..config(n + 8)
    });
    let client = reqwest::Client::new();
    let figures = real_time_sessions(&client, &server, n, secs).await;
    println!("sessions: {figures}");
}

/// N real-time paper sessions while a sweep keeps every core busy on the server's sweep
/// threads: the sessions' figures as in `sessions`, and the sweep's progress meanwhile.
async fn sweep_phase(n: usize, secs: u64) {
    let server = Server::start(config(n + 8));
    let client = reqwest::Client::new();
    let spec: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/api/sweeps/paper-seeds.json"
        ))
        .expect("api/sweeps/paper-seeds.json"),
    )
    .expect("a JSON spec");
    let r = client
        .post(server.url("/v1/sweeps"))
        .json(&spec)
        .send()
        .await
        .expect("POST /v1/sweeps");
    assert_eq!(r.status(), 201, "create sweep: {}", r.text().await.unwrap());
    let location = r.headers()["location"].to_str().unwrap().to_owned();
    let sweep = |client: reqwest::Client, url: String| async move {
        let v: Value = client
            .get(url)
            .send()
            .await
            .expect("GET sweep")
            .json()
            .await
            .unwrap();
        v["sweep"].clone()
    };
    // Every sweep thread busy before the sessions start.
    tokio::time::sleep(Duration::from_secs(2)).await;
    let before = sweep(client.clone(), server.url(&location)).await;
    let at = Instant::now();
    let figures = real_time_sessions(&client, &server, n, secs).await;
    let after = sweep(client.clone(), server.url(&location)).await;
    let runs = after["runs"]["done"].as_u64().unwrap() - before["runs"]["done"].as_u64().unwrap();
    println!(
        "sweep: {figures}; meanwhile the sweep ({}, {} runs) finished {runs} runs in {:.1} s, state {}",
        spec["name"].as_str().unwrap_or("paper-seeds"),
        after["runs"]["total"],
        at.elapsed().as_secs_f64(),
        after["state"]
    );
    let _ = client.delete(server.url(&location)).send().await;
}

/// The body that creates one real-time paper session: the preset itself, or with
/// `LOAD_INTEGRATION` (a `--integration` name, e.g. `multirate-rk3`) the preset's scenario
/// under that scheme.
fn real_time_body() -> Value {
    let mode = json!({"kind": "realtime", "speed": 1.0});
    match std::env::var("LOAD_INTEGRATION") {
        Ok(name) => {
            let mut scenario = auvswarm::core::scenario::preset("paper").expect("paper");
            scenario.integration = auvswarm::cli::run::integration_by_name(&name)
                .unwrap_or_else(|e| panic!("LOAD_INTEGRATION: {e}"));
            json!({"scenario": scenario, "mode": mode})
        }
        Err(_) => json!({"preset": "paper", "mode": mode}),
    }
}

/// Starts N real-time paper sessions on `server` and measures them for `secs`.
async fn real_time_sessions(
    client: &reqwest::Client,
    server: &Server,
    n: usize,
    secs: u64,
) -> String {
    let (client, server) = (client, server);
    let body = real_time_body();
    let mut ids = Vec::new();
    let started = Instant::now();
    for _ in 0..n {
        ids.push(create(client, server, body.clone()).await);
    }
    let created_in = started.elapsed().as_secs_f64();
    let mut min_rtf = f64::INFINITY;
    let mut below = 0usize;
    let mut samples = 0usize;
    // The first seconds include session start-up; the steady state is what the goal is about.
    tokio::time::sleep(Duration::from_secs(2)).await;
    let t0: Vec<(f64, Instant)> = {
        let mut v = Vec::new();
        for id in &ids {
            v.push((
                info(client, server, id).await["t"].as_f64().unwrap(),
                Instant::now(),
            ));
        }
        v
    };
    let deadline = Instant::now() + Duration::from_secs(secs);
    while Instant::now() < deadline {
        tokio::time::sleep(Duration::from_secs(1)).await;
        for id in &ids {
            if let Some(rtf) = info(client, server, id).await["realtime_factor"].as_f64() {
                samples += 1;
                min_rtf = min_rtf.min(rtf);
                if rtf < 0.99 {
                    below += 1;
                }
            }
        }
    }
    let mut ratios = Vec::new();
    for (id, (t_start, at)) in ids.iter().zip(&t0) {
        let t = info(client, server, id).await["t"].as_f64().unwrap();
        ratios.push((t - t_start) / at.elapsed().as_secs_f64());
    }
    ratios.sort_by(f64::total_cmp);
    format!(
        "{n} real-time paper sessions{} (created in {created_in:.2} s), {secs} s: \
         simulated/wall time min {:.3} median {:.3} max {:.3}; per-second real-time factor \
         min {min_rtf:.3}, {below} of {samples} readings below 0.99",
        std::env::var("LOAD_INTEGRATION")
            .map(|name| format!(" under {name}"))
            .unwrap_or_default(),
        ratios[0],
        percentile(&ratios, 50.0),
        ratios[ratios.len() - 1],
    )
}

/// N real-time paper sessions while events are injected into them at 20/s, round robin:
/// the injections' latency (each is on disk before its answer) and the sessions' figures.
async fn journal_phase(n: usize, secs: u64) {
    const RATE: u64 = 20;
    let server = Server::start(config(n + 8));
    let client = reqwest::Client::new();
    let injector = {
        let client = client.clone();
        let list = server.url("/v1/sessions");
        let base = server.url("");
        tokio::spawn(async move {
            // Once every session exists (the measurement's own creation comes first).
            tokio::time::sleep(Duration::from_secs(3)).await;
            let v: Value = client.get(list).send().await.unwrap().json().await.unwrap();
            let ids: Vec<String> = v["sessions"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s["id"].as_str().unwrap().to_owned())
                .collect();
            let period = Duration::from_micros(1_000_000 / RATE);
            let start = tokio::time::Instant::now();
            let mut lat = Vec::new();
            let mut errors = 0;
            for i in 0..RATE * secs {
                tokio::time::sleep_until(start + period * i as u32).await;
                let id = &ids[i as usize % ids.len()];
                // Alternating, so no session's fault state keeps growing.
                let event = if i % 2 == 0 {
                    json!({"kind": "actuator_fault", "vehicle": 2, "health": [0.9, 1, 1, 1, 1, 1]})
                } else {
                    json!({"kind": "clear_fault", "vehicle": 2})
                };
                let at = Instant::now();
                let r = client
                    .post(format!("{base}/v1/sessions/{id}/events"))
                    .json(&event)
                    .send()
                    .await;
                lat.push(at.elapsed().as_secs_f64() * 1e3);
                if !r.is_ok_and(|r| r.status() == 200) {
                    errors += 1;
                }
            }
            lat.sort_by(f64::total_cmp);
            (lat, errors)
        })
    };
    let figures = real_time_sessions(&client, &server, n, secs + 3).await;
    let (lat, errors) = injector.await.unwrap();
    println!(
        "journal: {figures}; meanwhile {} events injected at {RATE}/s ({errors} errors), each \
         journaled with synchronous=FULL before its answer: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        lat.len(),
        percentile(&lat, 50.0),
        percentile(&lat, 99.0),
        lat[lat.len() - 1],
    );
}

/// 100 finished and 20 running paper sessions in a store; the server restarted on it.
async fn recovery_phase() {
    const FINISHED: usize = 100;
    const RUNNING: usize = 20;
    const RUN_FOR: Duration = Duration::from_secs(10);
    let server = Server::start(config(FINISHED + RUNNING + 8));
    let client = reqwest::Client::new();
    let build = Instant::now();
    let mut finished = Vec::new();
    for _ in 0..FINISHED {
        finished.push(create(&client, &server, json!({"preset": "paper", "mode": "fast"})).await);
    }
    for id in &finished {
        let deadline = Instant::now() + Duration::from_secs(600);
        while info(&client, &server, id).await["state"] != "finished" {
            assert!(Instant::now() < deadline, "session {id} did not finish");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
    let mut running = Vec::new();
    for _ in 0..RUNNING {
        running.push(
            create(
                &client,
                &server,
                json!({"preset": "paper", "mode": {"kind": "realtime", "speed": 1.0}}),
            )
            .await,
        );
    }
    tokio::time::sleep(RUN_FOR).await;
    let mut steps = 0;
    for id in &running {
        steps += info(&client, &server, id).await["step"].as_u64().unwrap();
    }
    let built_in = build.elapsed().as_secs_f64();
    let data = server.stop();
    let store_bytes: u64 = std::fs::read_dir(data.path())
        .unwrap()
        .filter_map(|e| e.ok()?.metadata().ok())
        .map(|m| m.len())
        .sum();

    let restart = Instant::now();
    let server = Server::start_on(config(FINISHED + RUNNING + 8), data);
    let listed: Value = client
        .get(server.url("/v1/sessions"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let answering = restart.elapsed().as_secs_f64();
    let count = listed["sessions"].as_array().unwrap().len();
    assert_eq!(count, FINISHED + RUNNING, "every session listed");
    for id in &running {
        // 503 `busy` while a long replay runs; the bound is generous.
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            let r = client
                .get(server.url(&format!("/v1/sessions/{id}/state")))
                .send()
                .await
                .unwrap();
            if r.status() == 200 {
                break;
            }
            assert!(Instant::now() < deadline, "session {id} was not rebuilt");
        }
    }
    let rebuilt = restart.elapsed().as_secs_f64();
    let first = Instant::now();
    let r = client
        .get(server.url(&format!("/v1/sessions/{}/summary", finished[0])))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let lazy = first.elapsed().as_secs_f64();
    let simulated = info(&client, &server, &finished[0]).await["t"]
        .as_f64()
        .unwrap();
    println!(
        "recovery: {FINISHED} finished and {RUNNING} running paper sessions (built in \
         {built_in:.1} s; the running ones {:.1} s in on average; store {:.1} MB): after a \
         restart every session listed in {answering:.3} s, the running ones rebuilt by replay \
         and back paused in {rebuilt:.3} s, the first read of a finished one (its replay, \
         {simulated} s simulated) {lazy:.3} s",
        steps as f64 / RUNNING as f64 * 0.01,
        store_bytes as f64 / 1e6,
    );
}

/// One real-time session, 200 subscribers at 20 Hz: frames per client and lag counters.
async fn stream_phase(secs: u64) {
    const CLIENTS: usize = 200;
    let server = Server::start(config(4));
    let client = reqwest::Client::new();
    let id = create(
        &client,
        &server,
        json!({"preset": "paper", "mode": {"kind": "realtime", "speed": 1.0}, "autostart": false}),
    )
    .await;
    let mut sockets = Vec::new();
    for _ in 0..CLIENTS {
        let url = format!("ws://{}/v1/sessions/{id}/stream?rate_hz=20", server.addr);
        let (ws, _) = tokio_tungstenite::connect_async(url)
            .await
            .expect("connect");
        sockets.push(ws);
    }
    let r = client
        .post(server.url(&format!("/v1/sessions/{id}/control")))
        .json(&json!({"action": "start"}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let started = Instant::now();
    let readers: Vec<_> = sockets
        .into_iter()
        .map(|mut ws| {
            tokio::spawn(async move {
                let deadline = tokio::time::Instant::now() + Duration::from_secs(secs);
                let mut states = 0usize;
                let mut lagged = 0usize;
                while let Ok(Some(Ok(msg))) = tokio::time::timeout_at(deadline, ws.next()).await {
                    if let Message::Text(text) = msg {
                        let v: Value = serde_json::from_str(&text).unwrap();
                        match v["type"].as_str() {
                            Some("state") => states += 1,
                            Some("lagged") => lagged += 1,
                            _ => {}
                        }
                    }
                }
                (states, lagged)
            })
        })
        .collect();
    let mut counts = Vec::new();
    let mut lagged = 0;
    for r in readers {
        let (s, l) = r.await.unwrap();
        counts.push(s);
        lagged += l;
    }
    let elapsed = started.elapsed().as_secs_f64();
    let rtf = info(&client, &server, &id).await["realtime_factor"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let total: usize = counts.iter().sum();
    println!(
        "stream: {CLIENTS} subscribers x 20 Hz for {elapsed:.1} s: state frames per client min {} \
         max {} (expected {:.0}), {:.0} frames/s in all, {lagged} lagged frames, session \
         real-time factor {rtf:.3}",
        counts.iter().min().unwrap(),
        counts.iter().max().unwrap(),
        20.0 * secs as f64,
        total as f64 / elapsed,
    );
}

/// Open-loop GET /state at 500 requests/s while 8 fast sessions run; latency from the
/// scheduled send time, so a stalled server cannot hide its queueing.
async fn latency_phase(secs: u64) {
    const FAST: usize = 8;
    const RATE: u64 = 500;
    let server = Server::start(config(FAST + 2));
    let client = reqwest::Client::new();
    let preset: Value = client
        .get(server.url("/v1/presets/paper"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    // Long fast runs, so all 8 are still busy when the measurement ends.
    let mut scenario = preset["scenario"].clone();
    scenario["duration_s"] = json!(3600.0);
    let mut fast = Vec::new();
    for _ in 0..FAST {
        fast.push(
            create(
                &client,
                &server,
                json!({"scenario": scenario, "mode": {"kind": "fast"}}),
            )
            .await,
        );
    }
    let target = create(
        &client,
        &server,
        json!({"preset": "paper", "mode": {"kind": "realtime", "speed": 1.0}}),
    )
    .await;
    let url = server.url(&format!("/v1/sessions/{target}/state"));
    tokio::time::sleep(Duration::from_secs(1)).await;
    let period = Duration::from_micros(1_000_000 / RATE);
    let total = RATE * secs;
    let start = tokio::time::Instant::now();
    let mut tasks = Vec::with_capacity(total as usize);
    for i in 0..total {
        let due = start + period * i as u32;
        tokio::time::sleep_until(due).await;
        let client = client.clone();
        let url = url.clone();
        tasks.push(tokio::spawn(async move {
            let r = client.get(url).send().await;
            let ok = match r {
                Ok(r) => r.status() == 200 && r.bytes().await.is_ok(),
                Err(_) => false,
            };
            (due.elapsed().as_secs_f64() * 1e3, ok)
        }));
    }
    let mut lat = Vec::with_capacity(tasks.len());
    let mut errors = 0;
    for t in tasks {
        let (ms, ok) = t.await.unwrap();
        lat.push(ms);
        if !ok {
            errors += 1;
        }
    }
    let achieved = total as f64 / start.elapsed().as_secs_f64();
    lat.sort_by(f64::total_cmp);
    let mut steps = 0.0;
    for id in &fast {
        steps += info(&client, &server, id).await["step"].as_f64().unwrap();
    }
    println!(
        "latency: GET /state at {RATE}/s for {secs} s ({achieved:.0}/s achieved, {errors} errors) \
         with {FAST} fast sessions ({steps:.0} samples done among them): p50 {:.2} ms, p90 \
         {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        percentile(&lat, 50.0),
        percentile(&lat, 90.0),
        percentile(&lat, 99.0),
        lat[lat.len() - 1],
    );
}

/// Lockstep round trips for `secs` with `external` followers of the paper scenario under an
/// external controller (the others dropped): a zero command answers each observation.
async fn controller_phase(external: usize, secs: u64) {
    use futures_util::SinkExt;
    let server = Server::start(config(4));
    let client = reqwest::Client::new();
    let mut scenario = auvswarm::core::scenario::preset("paper").expect("paper");
    scenario.followers.truncate(external);
    scenario.events.clear();
    scenario.tree = Default::default();
    scenario.duration_s = 1000.0;
    scenario.telemetry.every = 100;
    scenario.controller = auvswarm::core::control::ControllerConfig::External(Default::default());
    let id = create(&client, &server, json!({"scenario": scenario})).await;
    let url = format!("ws://{}/v1/sessions/{id}/controller", server.addr);
    let (mut ws, _) = tokio_tungstenite::connect_async(url)
        .await
        .expect("controller");
    let next = |text: Message| -> Value { serde_json::from_str(text.to_text().unwrap()).unwrap() };
    let hello = next(ws.next().await.unwrap().unwrap());
    assert_eq!(hello["type"], "hello");
    let ids: Vec<String> = hello["followers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["id"].to_string())
        .collect();
    let mut obs = next(ws.next().await.unwrap().unwrap());
    let (mut rtt, mut compute) = (Vec::new(), Vec::new());
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(secs) && obs["type"] == "observation" {
        let tau: serde_json::Map<String, Value> = ids
            .iter()
            .map(|i| (i.clone(), json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])))
            .collect();
        let sent = Instant::now();
        ws.send(Message::Text(
            json!({"seq": obs["seq"], "tau": tau}).to_string().into(),
        ))
        .await
        .expect("reply");
        obs = next(ws.next().await.unwrap().unwrap());
        rtt.push(sent.elapsed().as_secs_f64() * 1e6);
        compute.push(obs["compute_us"].as_f64().unwrap_or(0.0));
    }
    let elapsed = start.elapsed().as_secs_f64();
    rtt.sort_by(f64::total_cmp);
    compute.sort_by(f64::total_cmp);
    println!(
        "controller: {external} external follower(s), lockstep: {} round trips in {elapsed:.1} s = {:.0}/s; \
         round trip p50 {:.0} µs, p99 {:.0} µs; server compute per step p50 {:.0} µs",
        rtt.len(),
        rtt.len() as f64 / elapsed,
        percentile(&rtt, 50.0),
        percentile(&rtt, 99.0),
        percentile(&compute, 50.0),
    );
}

fn main() {
    // `cargo bench` passes `--bench`; the first other argument picks a phase.
    let which: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let wants = |name: &str| which.is_empty() || which.iter().any(|w| w == name);
    let secs = env_u64("LOAD_SECS", 30);
    let n = env_u64("LOAD_SESSIONS", 100) as usize;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("client runtime");
    rt.block_on(async {
        if wants("sessions") {
            sessions_phase(n, secs).await;
        }
        if wants("stream") {
            stream_phase(secs.min(20)).await;
        }
        if wants("latency") {
            latency_phase(secs.min(20)).await;
        }
        if wants("sweep") {
            sweep_phase(env_u64("LOAD_SWEEP_SESSIONS", 20) as usize, secs.min(20)).await;
        }
        if wants("journal") {
            journal_phase(n, secs.min(20)).await;
        }
        if wants("recovery") {
            recovery_phase().await;
        }
        if wants("controller") {
            controller_phase(1, secs.min(10)).await;
            controller_phase(5, secs.min(10)).await;
        }
    });
}

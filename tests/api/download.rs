//! Telemetry downloads stream: the bytes are the whole-body encoding's (JSON and CSV, with
//! every filter), a client that stops reading is dropped at the write timeout while the
//! server keeps answering, a download under way finishes through a shutdown, and a session
//! that runs on during a download gives the cut taken when it began.

use std::time::{Duration, Instant};

use auvswarm::api::AppState;
use auvswarm::api::sessions::TelemetryResponse;
use auvswarm::config::Config;
use serde_json::{Value, json};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use uuid::Uuid;

use crate::helpers::{TestApp, WAIT, spawn_with_state};
use crate::sessions::{create, id_of, wait_for};

/// Followers of the test swarm, and the simulated time it is run to: 15 000 rows, about
/// thirty pieces of a download, and a JSON body far larger than loopback socket buffers.
const FOLLOWERS: usize = 30;
const RUN_TO_S: f64 = 5.0;

/// A paused swarm session run to `RUN_TO_S`; its id.
async fn swarm_session(app: &TestApp) -> String {
    let session = create(
        app,
        &json!({"preset": "swarm", "followers": FOLLOWERS, "mode": "fast", "autostart": false}),
    )
    .await;
    let id = id_of(&session);
    let r = app
        .post_json(
            &format!("/v1/sessions/{id}/control"),
            &json!({"action": "run_until", "t": RUN_TO_S}),
        )
        .await;
    assert_eq!(r.status(), 200);
    wait_for(app, &id, &["paused"]).await;
    id
}

/// The query's filters as `SessionHandle::telemetry` takes them.
fn filters(query: &str) -> (Option<f64>, Option<f64>, u32, Option<Vec<u32>>) {
    let (mut from, mut to, mut every, mut vehicles) = (None, None, 1, None);
    for (k, v) in form_urlencoded::parse(query.as_bytes()) {
        match &*k {
            "from" => from = Some(v.parse().unwrap()),
            "to" => to = Some(v.parse().unwrap()),
            "every" => every = v.parse().unwrap(),
            "vehicles" => vehicles = Some(v.split(',').map(|s| s.parse().unwrap()).collect()),
            _ => {}
        }
    }
    (from, to, every, vehicles)
}

#[tokio::test]
async fn a_streamed_download_is_the_whole_body_encoding_byte_for_byte() {
    let state = AppState::new(Config::default());
    let app = spawn_with_state(state.clone()).await;
    let id = swarm_session(&app).await;
    let handle = state.sessions().get(Uuid::parse_str(&id).unwrap()).unwrap();
    let queries = [
        "",
        "every=7",
        "from=1.5&to=4.25",
        "from=0.31&to=0.31",
        "vehicles=3,17&every=2",
        // One row in a hundred samples of one vehicle: pieces that scan many rows for few.
        "vehicles=5&every=100&from=0.3",
        "from=4.9",
        "from=100",
    ];
    let mut pieces_seen = 0;
    for query in queries {
        let (from, to, every, vehicles) = filters(query);
        let rows = handle.telemetry(from, to, every, vehicles).await.unwrap();
        if query.is_empty() {
            assert_eq!(rows.len(), FOLLOWERS * (RUN_TO_S / 0.01).round() as usize);
            pieces_seen = rows.len() / auvswarm::session::TELEMETRY_PIECE_ROWS;
        }
        let json_bytes = serde_json::to_vec(&TelemetryResponse {
            telemetry: rows.clone(),
        })
        .unwrap();
        let mut csv_bytes = Vec::new();
        auvswarm::telemetry_csv::write_telemetry_csv(&mut csv_bytes, rows.iter()).unwrap();
        for (format, expected) in [("json", json_bytes), ("csv", csv_bytes)] {
            let r = app
                .get(&format!(
                    "/v1/sessions/{id}/telemetry?format={format}&{query}"
                ))
                .await;
            assert_eq!(r.status(), 200, "{format} {query}");
            assert!(
                r.headers().get("content-length").is_none(),
                "{format} {query}: streamed, so no length up front"
            );
            let got = r.bytes().await.unwrap();
            assert!(
                got[..] == expected[..],
                "{format} {query}: {} bytes streamed, {} expected",
                got.len(),
                expected.len()
            );
        }
    }
    assert!(
        pieces_seen >= 20,
        "only {pieces_seen} pieces: too few to test the seams"
    );
}

/// The counter's value for `reason` in a /metrics scrape.
fn abandoned(metrics: &str, reason: &str) -> f64 {
    let key = format!("auvswarm_downloads_abandoned_total{{reason=\"{reason}\"}} ");
    metrics
        .lines()
        .find_map(|l| l.strip_prefix(&key))
        .unwrap_or_else(|| panic!("no {key} in /metrics"))
        .trim()
        .parse()
        .unwrap()
}

#[tokio::test]
async fn a_client_that_stops_reading_is_dropped_at_the_write_timeout() {
    let state = AppState::new(Config {
        download_write_timeout_secs: 1.0,
        ..Config::default()
    });
    let app = spawn_with_state(state).await;
    let id = swarm_session(&app).await;
    let metrics = app.get("/metrics").await.text().await.unwrap();
    assert_eq!(abandoned(&metrics, "stalled"), 0.0);

    // A small receive window, so the server's writes stall soon; the request is sent and
    // nothing is ever read.
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let mut stalled = socket.connect(app.addr).await.unwrap();
    let request = format!(
        "GET /v1/sessions/{id}/telemetry HTTP/1.1\r\nhost: {}\r\n\r\n",
        app.addr
    );
    stalled.write_all(request.as_bytes()).await.unwrap();

    let start = Instant::now();
    let mut worst_health = Duration::ZERO;
    loop {
        let t = Instant::now();
        assert_eq!(app.get("/healthz").await.status(), 200);
        worst_health = worst_health.max(t.elapsed());
        let metrics = app.get("/metrics").await.text().await.unwrap();
        if abandoned(&metrics, "stalled") >= 1.0 {
            break;
        }
        assert!(
            start.elapsed() < WAIT,
            "the stalled download was never abandoned"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let waited = start.elapsed();
    assert!(
        waited >= Duration::from_millis(900),
        "abandoned after {waited:?}, before the 1 s write timeout"
    );
    assert!(
        worst_health < Duration::from_secs(1),
        "/healthz took {worst_health:?} while a client stalled"
    );

    // The connection is gone: reading now drains what the buffers held, then ends, and
    // the chunked body never got its terminating chunk.
    let mut tail = Vec::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut total = 0usize;
    let read_all = async {
        loop {
            match stalled.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    total += n;
                    tail.extend_from_slice(&buf[..n]);
                    let keep = tail.len().saturating_sub(16);
                    tail.drain(..keep);
                }
            }
        }
    };
    tokio::time::timeout(WAIT, read_all)
        .await
        .expect("the server kept the stalled connection open");
    assert!(total > 0, "the download had started");
    assert!(
        !tail.ends_with(b"0\r\n\r\n"),
        "the abandoned body must not end like a complete one"
    );
}

#[tokio::test]
async fn a_download_under_way_finishes_through_a_shutdown() {
    let state = AppState::new(Config::default());
    let mut app = spawn_with_state(state.clone()).await;
    let id = swarm_session(&app).await;
    let handle = state.sessions().get(Uuid::parse_str(&id).unwrap()).unwrap();
    let expected = handle.telemetry(None, None, 1, None).await.unwrap().len();

    let mut r = app.get(&format!("/v1/sessions/{id}/telemetry")).await;
    assert_eq!(r.status(), 200);
    let mut body = r.chunk().await.unwrap().unwrap().to_vec();
    app.trigger_shutdown();
    // The session has been told to stop; the download still reads the rest.
    tokio::time::sleep(Duration::from_millis(200)).await;
    while let Some(chunk) = tokio::time::timeout(WAIT, r.chunk())
        .await
        .expect("the download stalled during the shutdown")
        .expect("the download was cut during the shutdown")
    {
        body.extend_from_slice(&chunk);
    }
    let v: Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(v["telemetry"].as_array().unwrap().len(), expected);
    app.join().await.unwrap();
}

#[tokio::test]
async fn a_running_session_gives_the_cut_taken_when_the_download_began() {
    let state = AppState::new(Config::default());
    let app = spawn_with_state(state).await;
    let session = create(
        &app,
        &json!({"preset": "swarm", "followers": FOLLOWERS, "mode": "fast"}),
    )
    .await;
    let id = id_of(&session);
    // Let it record some rows, then download while it keeps running.
    let deadline = Instant::now() + WAIT;
    loop {
        let info: Value = app
            .get(&format!("/v1/sessions/{id}"))
            .await
            .json()
            .await
            .unwrap();
        if info["session"]["step"].as_u64().unwrap() >= 100 {
            break;
        }
        assert!(Instant::now() < deadline, "the session did not run");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let r = app.get(&format!("/v1/sessions/{id}/telemetry")).await;
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.unwrap();
    let after: Value = app
        .get(&format!("/v1/sessions/{id}"))
        .await
        .json()
        .await
        .unwrap();
    let rows = body["telemetry"].as_array().unwrap();
    assert_eq!(rows.len() % FOLLOWERS, 0, "whole samples only");
    // Consecutive samples from the first, every follower in each: no gap, no sample torn.
    for (k, sample) in rows.chunks(FOLLOWERS).enumerate() {
        for r in sample {
            let t = r["t"].as_f64().unwrap();
            assert!((t - k as f64 * 0.01).abs() < 1e-9, "sample {k} has t = {t}");
        }
    }
    let last_t = rows.last().unwrap()["t"].as_f64().unwrap();
    assert!(last_t <= after["session"]["t"].as_f64().unwrap());
}

//! Graceful shutdown: readiness goes off first, in-flight requests finish, the listener
//! closes, and a client that never finishes its request cannot hold the exit past the bound.

use std::time::{Duration, Instant};

use auvswarm::config::Config;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::helpers::{WAIT, assert_error, spawn_app, spawn_with};

#[tokio::test]
async fn shutdown_returns_and_the_port_closes() {
    let app = spawn_app().await;
    assert_eq!(app.get("/healthz").await.status(), 200);
    let addr = app.addr;
    app.shutdown().await.expect("clean shutdown");
    assert!(TcpStream::connect(addr).await.is_err(), "listener closed");
}

#[tokio::test]
async fn readiness_is_off_during_the_drain_pause() {
    let mut app = spawn_with(Config {
        drain_secs: 1.0,
        ..Config::default()
    })
    .await;
    assert_eq!(app.get("/readyz").await.status(), 200);
    app.trigger_shutdown();
    // Poll (bounded) until readiness flips; the listener still accepts during the drain.
    let start = Instant::now();
    let r = loop {
        let r = app.get("/readyz").await;
        if r.status() != 200 || start.elapsed() > Duration::from_millis(900) {
            break r;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert_error(r, 503, "shutting_down").await;
    assert_eq!(
        app.get("/healthz").await.status(),
        200,
        "still alive while draining"
    );
    app.join().await.unwrap();
}

#[tokio::test]
async fn an_in_flight_request_is_answered() {
    let mut app = spawn_app().await;
    let body = br#"{"cost": [[2.0]]}"#;
    let mut stream = TcpStream::connect(app.addr).await.unwrap();
    let head = format!(
        "POST /v1/algorithms/hungarian HTTP/1.1\r\nhost: {}\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n",
        app.addr,
        body.len()
    );
    stream.write_all(head.as_bytes()).await.unwrap();
    stream.write_all(&body[..5]).await.unwrap();
    // Give the server time to start on the request before shutdown begins.
    tokio::time::sleep(Duration::from_millis(100)).await;
    app.trigger_shutdown();
    tokio::time::sleep(Duration::from_millis(100)).await;
    stream.write_all(&body[5..]).await.unwrap();
    let mut answer = Vec::new();
    tokio::time::timeout(WAIT, stream.read_to_end(&mut answer))
        .await
        .expect("answer within the bound")
        .unwrap();
    let answer = String::from_utf8_lossy(&answer);
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
    assert!(answer.contains(r#""assignment":[0]"#), "{answer}");
    app.join().await.unwrap();
}

#[tokio::test]
async fn a_stuck_client_cannot_hold_the_exit_past_the_bound() {
    let mut app = spawn_with(Config {
        shutdown_timeout_secs: 0.5,
        ..Config::default()
    })
    .await;
    // Half a request head, never finished.
    let mut stream = TcpStream::connect(app.addr).await.unwrap();
    stream
        .write_all(b"POST /v1/algorithms/prim HTTP/1.1\r\nhost: x\r\ncontent-length: 100\r\n\r\n{")
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    let start = Instant::now();
    app.trigger_shutdown();
    app.join().await.unwrap();
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "took {:?}",
        start.elapsed()
    );
    drop(stream);
}

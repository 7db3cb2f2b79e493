//! Small hardening: a flooding socket client always gets its close frame, the shutdown
//! drain refuses new sessions, request ids are bounded, logs are coloured only on a
//! terminal, and formations that put two vehicles (or a follower and the leader) on one
//! point are refused.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use auvswarm::config::Config;
use futures_util::{SinkExt, StreamExt};
use serde_json::json;
use tokio_tungstenite::tungstenite::Message;

use crate::helpers::{WAIT, assert_error, spawn_app, spawn_with};
use crate::sessions::{create, id_of, paper_scenario};

#[tokio::test]
async fn a_flooding_client_always_gets_the_close_frame() {
    let app = spawn_app().await;
    // A running session: state frames go out while the client floods.
    let id = id_of(
        &create(
            &app,
            &json!({"preset": "paper", "mode": "realtime", "speed": 1}),
        )
        .await,
    );
    for attempt in 0..5 {
        let url = format!("ws://{}/v1/sessions/{id}/stream", app.addr);
        let (mut ws, _) = tokio::time::timeout(WAIT, tokio_tungstenite::connect_async(url))
            .await
            .unwrap()
            .unwrap();
        // The whole burst goes out before anything is read, some of it after the server
        // has closed: unread input at a closed socket makes the kernel reset the connection,
        // and a reset discards the close frame before the client reads it.
        let frame = json!({"type": "ping", "id": attempt}).to_string();
        for _ in 0..60 {
            if ws.feed(Message::Text(frame.clone().into())).await.is_err() {
                break;
            }
        }
        let _ = ws.flush().await;
        // The client goes on writing a little after the server's close, as a flooding
        // client does.
        for _ in 0..20 {
            tokio::time::sleep(Duration::from_millis(5)).await;
            if ws.send(Message::Text(frame.clone().into())).await.is_err() {
                break;
            }
        }
        let deadline = Instant::now() + WAIT;
        let close = loop {
            assert!(Instant::now() < deadline, "no close frame");
            match tokio::time::timeout(WAIT, ws.next())
                .await
                .expect("bounded")
            {
                Some(Ok(Message::Close(frame))) => break frame,
                Some(Ok(_)) => {}
                Some(Err(e)) => panic!("attempt {attempt}: {e} before the close frame"),
                None => panic!("attempt {attempt}: ended without a close frame"),
            }
        };
        let frame = close.expect("a close code");
        assert_eq!(u16::from(frame.code), 1008, "attempt {attempt}");
    }
}

#[tokio::test]
async fn the_shutdown_drain_refuses_new_sessions() {
    let mut app = spawn_with(Config {
        drain_secs: 1.0,
        ..Config::default()
    })
    .await;
    app.trigger_shutdown();
    let start = Instant::now();
    while app.get("/readyz").await.status() == 200 {
        assert!(
            start.elapsed() < Duration::from_millis(900),
            "readiness stayed on"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let r = app
        .post_json(
            "/v1/sessions",
            &json!({"preset": "paper", "autostart": false}),
        )
        .await;
    assert_error(r, 503, "shutting_down").await;
    app.join().await.unwrap();
}

#[tokio::test]
async fn request_ids_are_bounded() {
    let app = spawn_app().await;
    let long = "a".repeat(129);
    let r = app
        .client
        .get(app.url("/healthz"))
        .header("x-request-id", &long)
        .send()
        .await
        .unwrap();
    let echoed = r.headers()["x-request-id"].to_str().unwrap();
    assert_ne!(echoed, long);
    assert!(uuid::Uuid::parse_str(echoed).is_ok(), "{echoed}");
    let ok = "b".repeat(128);
    let r = app
        .client
        .get(app.url("/healthz"))
        .header("x-request-id", &ok)
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers()["x-request-id"], ok.as_str());
}

#[test]
fn logs_to_a_pipe_carry_no_colour_codes() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    drop(listener);
    let mut child = Command::new(env!("CARGO_BIN_EXE_auvswarm"))
        .args(["serve", "--ephemeral"])
        .env("AUVSWARM_ADDR", addr.to_string())
        .env("RUST_LOG", "info")
        .env_remove("AUVSWARM_TOKEN")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while std::net::TcpStream::connect(addr).is_err() {
        assert!(start.elapsed() < WAIT, "the server did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SIGTERM: a graceful exit flushes the log.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    assert!(status.success(), "{status}");
    let mut out = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let log = format!("{out}{err}");
    assert!(log.contains("listening"), "{log}");
    assert!(
        !log.contains('\u{1b}'),
        "ANSI codes in a piped log: {log:?}"
    );
}

#[tokio::test]
async fn formations_with_two_vehicles_on_one_point_are_refused() {
    let app = spawn_app().await;
    let mut scenario = paper_scenario(&app, 5.0, false).await;
    let slot = scenario["followers"][0]["slot"].clone();
    for f in scenario["followers"].as_array_mut().unwrap() {
        f["slot"] = slot.clone();
    }
    let r = app
        .post_json("/v1/sessions", &json!({"scenario": scenario}))
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(
        message.starts_with("scenario.followers[1].slot"),
        "{message}"
    );

    let mut scenario = paper_scenario(&app, 5.0, false).await;
    scenario["followers"][2]["slot"] = json!([0, 0, 0]);
    let r = app
        .post_json("/v1/sessions", &json!({"scenario": scenario}))
        .await;
    let message = assert_error(r, 422, "invalid_input").await;
    assert!(
        message.starts_with("scenario.followers[2].slot"),
        "{message}"
    );
    assert!(message.contains("leader"), "{message}");
}

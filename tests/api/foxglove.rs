//! `GET /v1/sessions/{id}/foxglove` against a real server, with a client that speaks the
//! Foxglove WebSocket protocol: the handshake with either subprotocol, `serverInfo` and the
//! `advertise` of every channel with a valid JSON Schema, binary `messageData` frames whose
//! payloads validate against their channel's schema, `unsubscribe`, `status` errors, the
//! refused subprotocols and close 1001 on shutdown. Every wait is bounded.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use auvswarm::api::AppState;
use auvswarm::config::Config;
use auvswarm::core::scenario::preset;
use auvswarm::session::{CreateSession, RunMode, SessionHandle};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::{self, Message};
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

use crate::helpers::{TestApp, WAIT, spawn_with_state, ws_refused};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

async fn app() -> (TestApp, AppState) {
    let state = AppState::new(Config::default());
    (spawn_with_state(state.clone()).await, state)
}

/// The paper scenario in real time: data flows for the whole test.
fn paper(state: &AppState) -> SessionHandle {
    state
        .sessions()
        .create(CreateSession {
            scenario: preset("paper").expect("the paper preset"),
            injected: Vec::new(),
            seed: None,
            mode: RunMode::Realtime { speed: 1.0 },
            autostart: true,
            commands: None,
        })
        .expect("session created")
}

fn request(
    app: &TestApp,
    id: impl std::fmt::Display,
    protocols: Option<&str>,
) -> tungstenite::handshake::client::Request {
    let mut req = format!("ws://{}/v1/sessions/{id}/foxglove", app.addr)
        .into_client_request()
        .unwrap();
    if let Some(p) = protocols {
        req.headers_mut()
            .insert("sec-websocket-protocol", HeaderValue::from_str(p).unwrap());
    }
    req
}

/// Connects offering `protocols`; returns the socket and the subprotocol the server chose.
async fn connect(app: &TestApp, id: impl std::fmt::Display, protocols: &str) -> (Ws, String) {
    let (ws, response) = tokio::time::timeout(
        WAIT,
        tokio_tungstenite::connect_async(request(app, id, Some(protocols))),
    )
    .await
    .expect("handshake within the bound")
    .expect("upgrade accepted");
    assert_eq!(response.status(), 101);
    let chosen = response.headers()["sec-websocket-protocol"]
        .to_str()
        .unwrap()
        .to_owned();
    (ws, chosen)
}

enum Frame {
    Json(Value),
    Data { sub: u32, ns: u64, payload: Value },
    Time(u64),
    Closed(Option<u16>),
}

async fn next(ws: &mut Ws) -> Frame {
    loop {
        let m = tokio::time::timeout(WAIT, ws.next())
            .await
            .expect("a frame within the bound");
        match m {
            None => return Frame::Closed(None),
            Some(Err(e)) => panic!("socket error: {e}"),
            Some(Ok(Message::Text(t))) => return Frame::Json(serde_json::from_str(&t).unwrap()),
            Some(Ok(Message::Binary(b))) => {
                return match b[0] {
                    0x01 => Frame::Data {
                        sub: u32::from_le_bytes(b[1..5].try_into().unwrap()),
                        ns: u64::from_le_bytes(b[5..13].try_into().unwrap()),
                        payload: serde_json::from_slice(&b[13..]).expect("payload is JSON"),
                    },
                    0x02 => {
                        assert_eq!(b.len(), 9, "time frame length");
                        Frame::Time(u64::from_le_bytes(b[1..9].try_into().unwrap()))
                    }
                    op => panic!("unexpected binary opcode {op}"),
                };
            }
            Some(Ok(Message::Close(f))) => return Frame::Closed(f.map(|f| f.code.into())),
            Some(Ok(_)) => continue,
        }
    }
}

async fn next_json(ws: &mut Ws) -> Value {
    loop {
        match next(ws).await {
            Frame::Json(v) => return v,
            Frame::Closed(c) => panic!("closed ({c:?}) while waiting for JSON"),
            _ => continue,
        }
    }
}

async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::Text(v.to_string().into())).await.unwrap();
}

/// serverInfo then advertise; returns topic → (channel id, schema validator).
async fn handshake(ws: &mut Ws) -> BTreeMap<String, (u64, jsonschema::Validator)> {
    let info = next_json(ws).await;
    assert_eq!(info["op"], "serverInfo");
    assert!(info["name"].as_str().unwrap().starts_with("auvswarm"));
    assert_eq!(info["capabilities"], json!(["time"]));
    assert_eq!(info["metadata"]["scenario"], "paper");
    let adv = next_json(ws).await;
    assert_eq!(adv["op"], "advertise");
    adv["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            assert_eq!(c["encoding"], "json");
            assert_eq!(c["schemaEncoding"], "jsonschema");
            let schema: Value = serde_json::from_str(c["schema"].as_str().unwrap())
                .expect("the schema is JSON text");
            assert_eq!(schema["title"], c["schemaName"]);
            let validator = jsonschema::validator_for(&schema).expect("the schema compiles");
            (
                c["topic"].as_str().unwrap().to_owned(),
                (c["id"].as_u64().unwrap(), validator),
            )
        })
        .collect()
}

#[tokio::test]
async fn both_subprotocols_handshake_and_every_channel_is_advertised_with_its_schema() {
    let (app, state) = app().await;
    let session = paper(&state);
    for (offered, chosen) in [
        ("foxglove.sdk.v1", "foxglove.sdk.v1"),
        ("foxglove.websocket.v1", "foxglove.websocket.v1"),
        // Both offered: the newer one wins.
        ("foxglove.websocket.v1, foxglove.sdk.v1", "foxglove.sdk.v1"),
    ] {
        let (mut ws, got) = connect(&app, session.id(), offered).await;
        assert_eq!(got, chosen, "offered {offered}");
        let channels = handshake(&mut ws).await;
        let topics: Vec<&str> = channels.keys().map(String::as_str).collect();
        assert_eq!(
            topics,
            [
                "/auvswarm/control",
                "/auvswarm/events",
                "/auvswarm/observer",
                "/auvswarm/state",
                "/auvswarm/triggers",
                "/scene",
                "/tf"
            ]
        );
        let mut ids: Vec<u64> = channels.values().map(|(id, _)| *id).collect();
        ids.sort();
        assert_eq!(ids, [1, 2, 3, 4, 5, 6, 7]);
    }
}

#[tokio::test]
async fn subscribed_channels_stream_valid_message_data_until_unsubscribed() {
    let (app, state) = app().await;
    let session = paper(&state);
    let (mut ws, _) = connect(&app, session.id(), "foxglove.sdk.v1").await;
    let channels = handshake(&mut ws).await;
    let id = |topic: &str| channels[topic].0;
    // Subscription ids are the client's: deliberately not the channel ids.
    let subs: BTreeMap<u32, &str> = [
        (10, "/auvswarm/state"),
        (11, "/auvswarm/control"),
        (12, "/tf"),
        (13, "/scene"),
        (14, "/auvswarm/triggers"),
        (15, "/auvswarm/observer"),
    ]
    .into_iter()
    .collect();
    let entries: Vec<Value> = subs
        .iter()
        .map(|(sub, topic)| json!({"id": sub, "channelId": id(topic)}))
        .collect();
    send(
        &mut ws,
        json!({"op": "subscribe", "subscriptions": entries}),
    )
    .await;

    let mut seen: BTreeMap<u32, usize> = BTreeMap::new();
    let mut last_time = 0;
    let mut vehicles_in_state = std::collections::BTreeSet::new();
    let deadline = Instant::now() + WAIT;
    while seen.len() < subs.len() || seen.values().any(|n| *n < 2) {
        assert!(Instant::now() < deadline, "messages so far: {seen:?}");
        match next(&mut ws).await {
            Frame::Data { sub, ns, payload } => {
                let topic = subs
                    .get(&sub)
                    .unwrap_or_else(|| panic!("unknown subscription {sub}"));
                if let Err(e) = channels[*topic].1.validate(&payload) {
                    panic!("{topic}: invalid payload: {e}\n{payload}");
                }
                if let Some(t) = payload.get("t").and_then(Value::as_f64) {
                    assert_eq!(
                        ns,
                        (t * 1e9).round() as u64,
                        "{topic}: timestamp = simulated time"
                    );
                }
                if *topic == "/auvswarm/state" {
                    vehicles_in_state.insert(payload["vehicle"].as_u64().unwrap());
                }
                *seen.entry(sub).or_default() += 1;
            }
            Frame::Time(ns) => {
                assert!(ns >= last_time, "time goes forward");
                last_time = ns;
            }
            Frame::Json(v) => panic!("unexpected {v}"),
            Frame::Closed(c) => panic!("closed {c:?}"),
        }
    }
    assert_eq!(
        vehicles_in_state.into_iter().collect::<Vec<_>>(),
        [1, 2, 3, 4, 5]
    );
    assert!(last_time > 0);

    // Unsubscribe all but /tf and subscribe /auvswarm/events as 20, then send a request
    // that fails: requests are handled in order, so once its error status arrives nothing
    // unsubscribed may come any more, and the events subscription is in place.
    send(
        &mut ws,
        json!({"op": "unsubscribe", "subscriptionIds": [10, 11, 13, 14, 15]}),
    )
    .await;
    send(
        &mut ws,
        json!({"op": "subscribe", "subscriptions": [{"id": 20, "channelId": id("/auvswarm/events")}]}),
    )
    .await;
    send(
        &mut ws,
        json!({"op": "unsubscribe", "subscriptionIds": [999]}),
    )
    .await;
    let deadline = Instant::now() + WAIT;
    loop {
        assert!(Instant::now() < deadline);
        if let Frame::Json(v) = next(&mut ws).await {
            assert_eq!(v["op"], "status");
            assert!(v["message"].as_str().unwrap().contains("999"), "{v}");
            break;
        }
    }
    let r = app
        .post_json(
            &format!("/v1/sessions/{}/events", session.id()),
            &json!({"kind": "comm_loss", "vehicle": 2}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let mut tf_after = 0;
    let mut event = None;
    let mut injected = None;
    let deadline = Instant::now() + WAIT;
    while event.is_none() || injected.is_none() || tf_after < 3 {
        assert!(Instant::now() < deadline);
        if let Frame::Data { sub, payload, .. } = next(&mut ws).await {
            match sub {
                20 => {
                    if payload["reconfiguration"]["cause"] == "comm_loss" {
                        event = Some(payload);
                    } else if payload["event"]["kind"] == "comm_loss" {
                        injected = Some(payload);
                    }
                }
                12 => tf_after += 1,
                other => panic!("subscription {other} after its unsubscribe"),
            }
        }
    }
    let event = event.unwrap();
    assert!(channels["/auvswarm/events"].1.is_valid(&event));
    assert_eq!(event["reconfiguration"]["vehicle"], 2);
    let injected = injected.unwrap();
    assert_eq!(injected["injected"], true);
    assert_eq!(injected["event"]["vehicle"], 2);
    assert!(channels["/auvswarm/events"].1.is_valid(&injected));
}

#[tokio::test]
async fn bad_requests_get_error_statuses_and_the_connection_stays_open() {
    let (app, state) = app().await;
    let session = paper(&state);
    let (mut ws, _) = connect(&app, session.id(), "foxglove.websocket.v1").await;
    handshake(&mut ws).await;
    let expect_error = |v: Value, needle: &str| {
        assert_eq!(v["op"], "status", "{v}");
        assert_eq!(v["level"], 2, "{v}");
        let m = v["message"].as_str().unwrap();
        assert!(m.contains(needle), "{m:?} should mention {needle:?}");
    };
    send(
        &mut ws,
        json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 99}]}),
    )
    .await;
    expect_error(next_json(&mut ws).await, "no channel 99");
    send(
        &mut ws,
        json!({"op": "getParameters", "parameterNames": []}),
    )
    .await;
    expect_error(next_json(&mut ws).await, "getParameters");
    ws.send(Message::Text("{not json".into())).await.unwrap();
    expect_error(next_json(&mut ws).await, "not JSON");
    ws.send(Message::Binary(vec![1, 0, 0, 0, 0].into()))
        .await
        .unwrap();
    expect_error(next_json(&mut ws).await, "clientPublish");
    send(
        &mut ws,
        json!({"op": "unsubscribe", "subscriptionIds": [5]}),
    )
    .await;
    expect_error(next_json(&mut ws).await, "no subscription 5");
    // Still serving: a valid subscription gets data.
    send(
        &mut ws,
        json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 1}]}),
    )
    .await;
    send(
        &mut ws,
        json!({"op": "subscribe", "subscriptions": [{"id": 2, "channelId": 1}]}),
    )
    .await;
    let mut got_data = false;
    let mut got_duplicate_error = false;
    let deadline = Instant::now() + WAIT;
    while !(got_data && got_duplicate_error) {
        assert!(Instant::now() < deadline);
        match next(&mut ws).await {
            Frame::Data { sub, .. } => {
                assert_eq!(sub, 1);
                got_data = true;
            }
            Frame::Json(v) => {
                expect_error(v, "already subscribed");
                got_duplicate_error = true;
            }
            _ => {}
        }
    }
}

#[tokio::test]
async fn other_or_missing_subprotocols_and_unknown_sessions_are_refused_before_the_upgrade() {
    let (app, state) = app().await;
    let session = paper(&state);
    for offered in [None, Some("foxglove.websocket.v2"), Some("chat")] {
        let (status, body) = ws_refused(request(&app, session.id(), offered)).await;
        assert_eq!(status, 400, "{offered:?}");
        assert_eq!(body["error"]["code"], "bad_request");
        assert!(
            body["error"]["message"]
                .as_str()
                .unwrap()
                .contains("foxglove.sdk.v1"),
            "{body}"
        );
    }
    let (status, body) = ws_refused(request(
        &app,
        "7d1f0c35-3a4b-4f2e-9a71-0c1d2e3f4a5b",
        Some("foxglove.sdk.v1"),
    ))
    .await;
    assert_eq!(status, 404);
    assert!(body["error"]["code"].is_string());
    let r = app
        .get(&format!("/v1/sessions/{}/foxglove", session.id()))
        .await;
    assert_eq!(r.status(), 400, "a plain GET is not an upgrade");
}

#[tokio::test]
async fn shutdown_closes_foxglove_connections_with_1001() {
    let (mut app, state) = app().await;
    let session = paper(&state);
    let (mut ws, _) = connect(&app, session.id(), "foxglove.sdk.v1").await;
    handshake(&mut ws).await;
    app.trigger_shutdown();
    let deadline = Instant::now() + WAIT;
    loop {
        assert!(Instant::now() < deadline);
        if let Frame::Closed(code) = next(&mut ws).await {
            assert_eq!(code, Some(1001));
            break;
        }
    }
    tokio::time::timeout(Duration::from_secs(20), app.join())
        .await
        .expect("the server stops")
        .unwrap();
}

/// A client with a tiny receive buffer that subscribes to every channel at 60 Hz and then
/// never reads.
async fn stalled_client(app: &TestApp, id: impl std::fmt::Display) -> Ws {
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let stream = socket.connect(app.addr).await.unwrap();
    let mut req = format!("ws://{}/v1/sessions/{id}/foxglove?rate_hz=60", app.addr)
        .into_client_request()
        .unwrap();
    req.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static("foxglove.sdk.v1"),
    );
    let (mut ws, _) = tokio_tungstenite::client_async(req, MaybeTlsStream::Plain(stream))
        .await
        .expect("handshake");
    let all: Vec<Value> = (1..=7).map(|c| json!({"id": c, "channelId": c})).collect();
    send(&mut ws, json!({"op": "subscribe", "subscriptions": all})).await;
    ws
}

/// `/tf` frames received on subscription `sub` over `span`.
async fn frames_for(ws: &mut Ws, sub: u32, span: Duration) -> usize {
    let end = Instant::now() + span;
    let mut n = 0;
    while let Ok(frame) = tokio::time::timeout_at(end.into(), next(ws)).await {
        if let Frame::Data { sub: s, .. } = frame
            && s == sub
        {
            n += 1;
        }
    }
    n
}

#[tokio::test]
async fn a_stalled_client_slows_neither_the_simulation_nor_the_others_and_is_dropped() {
    let state = AppState::new(Config {
        ws_write_timeout_secs: 1.0,
        ..Config::default()
    });
    let app = spawn_with_state(state.clone()).await;
    let speed = 2.0;
    let session = state
        .sessions()
        .create(CreateSession {
            scenario: preset("paper").unwrap(),
            injected: Vec::new(),
            seed: None,
            mode: RunMode::Realtime { speed },
            autostart: true,
            commands: None,
        })
        .unwrap();
    let (mut good, _) = connect(&app, session.id(), "foxglove.sdk.v1").await;
    let channels = handshake(&mut good).await;
    let tf = channels["/tf"].0;
    send(
        &mut good,
        json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": tf}]}),
    )
    .await;
    let _stalled = stalled_client(&app, session.id()).await;
    let t0 = session.info().t;
    let received = frames_for(&mut good, 1, Duration::from_secs(2)).await;
    let advanced = session.info().t - t0;
    assert!(
        advanced > 0.8 * speed * 2.0,
        "the simulation kept its pace: {advanced} s in 2 s at speed {speed}"
    );
    assert!(
        received >= 30,
        "the other client kept its 20 Hz: {received} frames in 2 s"
    );
    // The stalled client's writer times out and lets go of its subscriber slot.
    let start = Instant::now();
    while session.subscriber_count() > 1 {
        assert!(start.elapsed() < WAIT, "the stalled client is dropped");
        let _ = frames_for(&mut good, 1, Duration::from_millis(200)).await;
    }
    assert!(frames_for(&mut good, 1, Duration::from_millis(500)).await > 0);
}

/// The `auvswarm_ws_clients` value on `/metrics`.
async fn ws_clients(app: &TestApp) -> f64 {
    let text = app.get("/metrics").await.text().await.unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix("auvswarm_ws_clients "))
        .expect("the gauge is exported")
        .parse()
        .unwrap()
}

#[tokio::test]
async fn foxglove_connections_count_in_the_websocket_clients_gauge() {
    let (app, state) = app().await;
    let session = paper(&state);
    assert_eq!(ws_clients(&app).await, 0.0);
    let (mut ws, _) = connect(&app, session.id(), "foxglove.sdk.v1").await;
    handshake(&mut ws).await;
    assert_eq!(ws_clients(&app).await, 1.0);
    ws.close(None).await.unwrap();
    drop(ws);
    let start = Instant::now();
    while ws_clients(&app).await != 0.0 {
        assert!(
            start.elapsed() < WAIT,
            "the gauge drops when the client leaves"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// The tree's line in the next `/scene` message whose tree has an edge: its points and its
/// per-point colours (as `r` components, enough to tell the link colours apart).
async fn tree_of_next_scene(app: &TestApp, id: &str) -> (usize, Vec<f64>) {
    let (mut ws, _) = connect(app, id, "foxglove.sdk.v1").await;
    let channels = handshake(&mut ws).await;
    send(
        &mut ws,
        json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channels["/scene"].0}]}),
    )
    .await;
    let deadline = Instant::now() + WAIT;
    loop {
        assert!(Instant::now() < deadline, "no scene with a tree edge");
        let Frame::Data { payload, .. } = next(&mut ws).await else {
            continue;
        };
        let tree = payload["entities"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == "tree")
            .expect("a tree entity")["lines"][0]
            .clone();
        let points = tree["points"].as_array().unwrap().len();
        if points == 0 {
            continue;
        }
        let colours = tree["colors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["r"].as_f64().unwrap())
            .collect();
        return (points, colours);
    }
}

#[tokio::test]
async fn over_the_acoustic_channel_each_tree_edge_is_coloured_by_its_link_and_ideal_not() {
    use auvswarm::signals::{
        LINK_DOWN_COLOUR, LINK_FAIR_COLOUR, LINK_GOOD_COLOUR, LINK_POOR_COLOUR,
    };
    let (app, _) = app().await;
    let mut scenario = serde_json::to_value(preset("paper").unwrap()).unwrap();
    let ideal = json!({"scenario": scenario.clone(), "mode": {"kind": "realtime", "speed": 1.0}});
    scenario["comms"] = json!({"model": "acoustic", "preset": "evologics-s2c-18-34"});
    let acoustic = json!({"scenario": scenario, "mode": {"kind": "realtime", "speed": 1.0}});
    let mut ids = Vec::new();
    for body in [ideal, acoustic] {
        let r = app.post_json("/v1/sessions", &body).await;
        assert_eq!(r.status(), 201);
        let v: Value = r.json().await.unwrap();
        ids.push(v["session"]["id"].as_str().unwrap().to_owned());
    }

    let (_, colours) = tree_of_next_scene(&app, &ids[0]).await;
    assert!(colours.is_empty(), "the ideal tree is one colour");
    let (points, colours) = tree_of_next_scene(&app, &ids[1]).await;
    assert_eq!(colours.len(), points, "one colour per point");
    let bands = [
        LINK_GOOD_COLOUR[0],
        LINK_FAIR_COLOUR[0],
        LINK_POOR_COLOUR[0],
        LINK_DOWN_COLOUR[0],
    ];
    assert!(colours.iter().all(|r| bands.contains(r)), "{colours:?}");
    // Both ends of an edge have its link's colour.
    assert!(colours.chunks(2).all(|c| c[0] == c[1]));
}

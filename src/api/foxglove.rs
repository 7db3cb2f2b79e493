//! `GET /v1/sessions/{id}/foxglove`: a session's live signals over the Foxglove WebSocket
//! protocol (subprotocol `foxglove.sdk.v1`, or the older `foxglove.websocket.v1`), so the
//! Foxglove app opens a session directly. The channels are those of [`crate::signals`].
//!
//! The server subset: `serverInfo` (capability `time`), one `advertise` of every channel
//! (`json` messages, `jsonschema` schemas), client `subscribe` and `unsubscribe`, binary
//! `messageData` (opcode 0x01: u32 subscription id, u64 timestamp ns, payload) and `time`
//! (opcode 0x02: u64 ns) frames, `status` messages for what the client got wrong, close
//! 1001 when the server shuts down and 1000 when the session is deleted. Timestamps are
//! simulated time in ns, as in recordings.
//!
//! As the JSON stream, the writer pulls from the session instead of being pushed to:
//! snapshots from a `watch` (latest only) at most `rate_hz` times a second, events from the
//! session's small `broadcast` (an overrun is a warning `status`), trigger instants from
//! its bounded log, observer rows from its telemetry. A slow client gets fewer frames; one
//! that stops reading is dropped when a write times out. The simulation never waits.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket, WebSocketUpgrade, close_code};
use axum::extract::{Path, Query, State};
use axum::response::{IntoResponse, Response};
use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt, StreamExt};
use serde::Deserialize;
use serde_json::json;
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::{mpsc, watch};
use tokio::time::{MissedTickBehavior, interval, timeout};
use tokio_util::sync::CancellationToken;
use tracing::Instrument;

use super::error::{ApiError, ErrorCode};
use super::state::AppState;
use super::stream::connection::{Subscription, session_end_close};
use super::stream::{PreUpgrade, StreamQuery, ensure_ready};
use crate::core::sim::{SimStatus, Snapshot};
use crate::session::{SessionHandle, SubscriberGuard};
use crate::signals::{
    self, Control, MESSAGE_ENCODING, Observer, SCHEMA_ENCODING, Topic, Trigger, VehicleState,
    VehicleView, time_ns,
};

/// The subprotocols served, preferred first.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];
/// Binary opcode of a server `messageData` frame.
pub const OP_MESSAGE_DATA: u8 = 0x01;
/// Binary opcode of a server `time` frame.
pub const OP_TIME: u8 = 0x02;
/// `status` levels.
pub const STATUS_INFO: u8 = 0;
/// A warning `status`.
pub const STATUS_WARNING: u8 = 1;
/// An error `status`.
pub const STATUS_ERROR: u8 = 2;
/// Client requests waiting for the writer; the reader waits when it is full.
const IN_QUEUE: usize = 16;
/// Trigger instants sent per tick; a longer backlog goes in the next ticks.
const MAX_TRIGGERS_PER_TICK: usize = 4096;
/// Bound on sending a close frame.
const CLOSE_TIMEOUT: Duration = Duration::from_secs(1);

/// The channel id of a topic in the `advertise` (1-based, in [`Topic::ALL`] order).
pub fn channel_id(topic: Topic) -> u32 {
    Topic::ALL
        .iter()
        .position(|t| *t == topic)
        .expect("every topic is listed") as u32
        + 1
}

fn topic_of(channel: u32) -> Option<Topic> {
    (channel as usize)
        .checked_sub(1)
        .and_then(|i| Topic::ALL.get(i).copied())
}

/// The `advertise` message of every channel.
pub fn advertise() -> String {
    let channels: Vec<_> = Topic::ALL
        .iter()
        .map(|t| {
            let spec = t.spec();
            json!({
                "id": channel_id(*t),
                "topic": spec.name,
                "encoding": MESSAGE_ENCODING,
                "schemaName": spec.schema_name,
                "schema": spec.schema,
                "schemaEncoding": SCHEMA_ENCODING,
            })
        })
        .collect();
    json!({"op": "advertise", "channels": channels}).to_string()
}

/// A `status` message.
pub fn status(level: u8, message: &str) -> String {
    json!({"op": "status", "level": level, "message": message}).to_string()
}

/// A binary `messageData` frame.
pub fn message_data(subscription: u32, timestamp_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut frame = Vec::with_capacity(13 + payload.len());
    frame.push(OP_MESSAGE_DATA);
    frame.extend_from_slice(&subscription.to_le_bytes());
    frame.extend_from_slice(&timestamp_ns.to_le_bytes());
    frame.extend_from_slice(payload);
    frame
}

fn time_frame(timestamp_ns: u64) -> Vec<u8> {
    let mut frame = Vec::with_capacity(9);
    frame.push(OP_TIME);
    frame.extend_from_slice(&timestamp_ns.to_le_bytes());
    frame
}

/// What a client may send (text frames with an `op`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "op", rename_all = "camelCase")]
pub enum ClientOp {
    /// Start streaming channels.
    Subscribe {
        /// Subscription id (chosen by the client) and channel.
        subscriptions: Vec<SubscribeEntry>,
    },
    /// Stop streaming.
    Unsubscribe {
        /// Ids of earlier subscriptions.
        #[serde(rename = "subscriptionIds")]
        subscription_ids: Vec<u32>,
    },
}

/// One entry of a `subscribe`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct SubscribeEntry {
    /// Subscription id.
    pub id: u32,
    /// Channel id from the `advertise`.
    #[serde(rename = "channelId")]
    pub channel_id: u32,
}

/// Parses a client text frame; the error is the `status` text to answer with.
pub fn parse_client(text: &str) -> Result<ClientOp, String> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let op = value
        .get("op")
        .and_then(|o| o.as_str())
        .ok_or("a message needs a string `op`")?
        .to_owned();
    match op.as_str() {
        "subscribe" | "unsubscribe" => {
            serde_json::from_value(value).map_err(|e| format!("{op}: {e}"))
        }
        other => Err(format!(
            "unsupported op `{other}`: this server takes subscribe and unsubscribe"
        )),
    }
}

/// The active subscriptions of one connection.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Subscriptions {
    by_id: BTreeMap<u32, Topic>,
    by_topic: BTreeMap<Topic, u32>,
}

impl Subscriptions {
    /// Applies a client op; returns one `status` error text per refused entry.
    pub fn apply(&mut self, op: ClientOp) -> Vec<String> {
        let mut refused = Vec::new();
        match op {
            ClientOp::Subscribe { subscriptions } => {
                for s in subscriptions {
                    let Some(topic) = topic_of(s.channel_id) else {
                        refused.push(format!("subscribe: no channel {}", s.channel_id));
                        continue;
                    };
                    if self.by_id.contains_key(&s.id) {
                        refused.push(format!("subscribe: subscription id {} is in use", s.id));
                    } else if let Some(id) = self.by_topic.get(&topic) {
                        refused.push(format!(
                            "subscribe: channel {} is already subscribed as {id}",
                            s.channel_id
                        ));
                    } else {
                        self.by_id.insert(s.id, topic);
                        self.by_topic.insert(topic, s.id);
                    }
                }
            }
            ClientOp::Unsubscribe { subscription_ids } => {
                for id in subscription_ids {
                    match self.by_id.remove(&id) {
                        Some(topic) => {
                            self.by_topic.remove(&topic);
                        }
                        None => refused.push(format!("unsubscribe: no subscription {id}")),
                    }
                }
            }
        }
        refused
    }

    /// The subscription id of `topic`, if subscribed.
    pub fn of(&self, topic: Topic) -> Option<u32> {
        self.by_topic.get(&topic).copied()
    }
}

/// `GET /v1/sessions/{id}/foxglove?rate_hz=&vehicles=`: upgrades to the Foxglove protocol.
pub async fn foxglove_session(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<StreamQuery>, axum::extract::rejection::QueryRejection>,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let PreUpgrade {
        handle,
        subscription: vehicles,
        upgrade,
        ..
    } = PreUpgrade::check(&state, &id, query, upgrade)?;
    let upgrade = upgrade.protocols(SUBPROTOCOLS);
    // The protocol says the server must pick a subprotocol it speaks; without one the
    // client could not tell this from any other WebSocket, so the upgrade is refused.
    if upgrade.selected_protocol().is_none() {
        return Err(ApiError::new(
            ErrorCode::BadRequest,
            format!(
                "request the WebSocket subprotocol {} (Sec-WebSocket-Protocol)",
                SUBPROTOCOLS.join(" or ")
            ),
        ));
    }
    ensure_ready(&state)?;
    let guard = handle.subscribe().map_err(ApiError::from)?;
    // The saturation limits travel in every control message; read them once.
    let tau_max = handle.export().await?.scenario.tau_max;
    let max = state.config().ws_max_message_bytes;
    let span = tracing::info_span!("foxglove.connection", session.id = %handle.id());
    let conn = Connection {
        state: state.clone(),
        handle,
        guard,
        vehicles,
        tau_max,
    };
    Ok(upgrade
        .max_message_size(max)
        .max_frame_size(max)
        .on_upgrade(move |socket| {
            state
                .tasks()
                .track_future(serve(socket, conn).instrument(span))
        })
        .into_response())
}

struct Connection {
    state: AppState,
    handle: SessionHandle,
    guard: SubscriberGuard,
    vehicles: Subscription,
    tau_max: [f64; 6],
}

/// What the reader hands to the writer.
enum Incoming {
    /// A parsed request.
    Op(ClientOp),
    /// A `status` to send (the reader's answer to a bad frame).
    Status(u8, String),
}

async fn serve(socket: WebSocket, conn: Connection) {
    let Connection {
        state,
        handle,
        guard,
        vehicles,
        tau_max,
    } = conn;
    let _guard = guard;
    let counted_state = state.clone();
    let _counted = crate::api::stream::connection::Counted::connect(&counted_state);
    let (sink, stream) = socket.split();
    let done = CancellationToken::new();
    let _done = done.clone().drop_guard();
    let (in_tx, in_rx) = mpsc::channel(IN_QUEUE);
    state.tasks().spawn(read_loop(stream, in_tx, done.clone()));
    let mut writer = Writer {
        sink,
        write_timeout: state.config().ws_write_timeout(),
        state,
        handle,
        vehicles,
        tau_max,
        subscriptions: Subscriptions::default(),
        trigger_cursor: 0,
        observer_from: None,
    };
    writer.run(in_rx).await;
    tracing::debug!(session.id = %writer.handle.id(), "foxglove connection closed");
}

/// Reads client frames until the client leaves or the connection is done. Waiting on the
/// writer's queue when it is full pushes back on a client that floods requests.
async fn read_loop(
    mut stream: SplitStream<WebSocket>,
    incoming: mpsc::Sender<Incoming>,
    done: CancellationToken,
) {
    loop {
        let message = tokio::select! {
            () = done.cancelled() => return,
            m = stream.next() => m,
        };
        let item = match message {
            None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return,
            Some(Ok(Message::Text(text))) => match parse_client(text.as_str()) {
                Ok(op) => Incoming::Op(op),
                Err(e) => Incoming::Status(STATUS_ERROR, e),
            },
            Some(Ok(Message::Binary(_))) => Incoming::Status(
                STATUS_ERROR,
                "binary client messages need the clientPublish capability, which this server does not offer".into(),
            ),
            Some(Ok(Message::Ping(_) | Message::Pong(_))) => continue,
        };
        tokio::select! {
            () = done.cancelled() => return,
            sent = incoming.send(item) => if sent.is_err() { return },
        }
    }
}

struct Writer {
    sink: SplitSink<WebSocket, Message>,
    state: AppState,
    write_timeout: Duration,
    handle: SessionHandle,
    vehicles: Subscription,
    tau_max: [f64; 6],
    subscriptions: Subscriptions,
    /// Next trigger sequence number to send.
    trigger_cursor: u64,
    /// Observer rows are asked for from this simulated time on (None: the latest only).
    observer_from: Option<f64>,
}

impl Writer {
    async fn run(&mut self, mut incoming: mpsc::Receiver<Incoming>) {
        let shutdown = self.state.shutdown_token().clone();
        let mut events = self.handle.subscribe_events();
        let mut updates = self.handle.status_updates();
        let mut snapshots = self.handle.snapshots();
        let info = updates.borrow_and_update().clone();
        let server_info = json!({
            "op": "serverInfo",
            "name": format!("auvswarm {}", env!("CARGO_PKG_VERSION")),
            "capabilities": ["time"],
            "metadata": {
                "session": info.id.to_string(),
                "scenario": info.scenario,
                "seed": info.seed.to_string(),
            },
            "sessionId": info.id.to_string(),
        })
        .to_string();
        if !self.text(server_info).await || !self.text(advertise()).await {
            return;
        }
        self.trigger_cursor = self.handle.triggers_since(u64::MAX).next_seq;
        snapshots.mark_changed();
        let mut ticks = interval(Duration::from_secs_f64(1.0 / self.vehicles.rate_hz));
        ticks.set_missed_tick_behavior(MissedTickBehavior::Skip);
        loop {
            let ok = tokio::select! {
                biased;
                () = shutdown.cancelled() => {
                    self.close(close_code::AWAY, "server shutting down").await;
                    return;
                }
                item = incoming.recv() => match item {
                    // The client left: nothing more to say.
                    None => return,
                    Some(Incoming::Status(level, message)) => self.text(status(level, &message)).await,
                    Some(Incoming::Op(op)) => {
                        let subscribed_observer = self.subscriptions.of(Topic::Observer).is_some();
                        let refused = self.subscriptions.apply(op);
                        if !subscribed_observer {
                            self.observer_from = None;
                        }
                        let mut ok = true;
                        for message in refused {
                            ok = ok && self.text(status(STATUS_ERROR, &message)).await;
                        }
                        ok
                    }
                },
                event = events.recv() => match event {
                    Ok(entry) => match self.subscriptions.of(Topic::Events) {
                        Some(sub) => {
                            let frame = message_data(sub, time_ns(entry.t), &signals::event_json(&entry));
                            self.binary(frame).await
                        }
                        None => true,
                    },
                    Err(RecvError::Lagged(n)) => {
                        let text = format!("{n} events were skipped: this client reads too slowly");
                        self.text(status(STATUS_WARNING, &text)).await
                    }
                    Err(RecvError::Closed) => {
                        self.session_ended(&shutdown).await;
                        return;
                    }
                },
                changed = updates.changed() => {
                    if changed.is_err() {
                        self.session_ended(&shutdown).await;
                        return;
                    }
                    true
                }
                _ = ticks.tick() => self.tick(&mut snapshots).await,
            };
            if !ok {
                return;
            }
        }
    }

    async fn session_ended(&mut self, shutdown: &CancellationToken) {
        let (code, reason) = session_end_close(shutdown);
        self.close(code, reason).await;
    }

    /// One tick: the trigger instants up to the latest snapshot, then (when it changed) the
    /// time and the snapshot's messages on every subscribed channel, then observer rows.
    async fn tick(&mut self, snapshots: &mut watch::Receiver<Arc<Snapshot>>) -> bool {
        let changed = snapshots.has_changed().unwrap_or(false);
        let snapshot = Arc::clone(&snapshots.borrow_and_update());
        let mut frames = self.triggers(&snapshot);
        if changed {
            let ns = time_ns(snapshot.t);
            frames.push(time_frame(ns));
            let vehicles: Vec<_> = snapshot
                .vehicles
                .iter()
                .filter(|v| self.vehicles.vehicles.contains(&v.id))
                .collect();
            if let Some(sub) = self.subscriptions.of(Topic::State) {
                for v in &vehicles {
                    let m = VehicleState::from_snapshot(snapshot.t, v);
                    frames.push(message_data(sub, ns, &signals::to_json(&m)));
                }
            }
            if let Some(sub) = self.subscriptions.of(Topic::Control) {
                for v in &vehicles {
                    let m = Control::from_snapshot(snapshot.t, v, &self.tau_max);
                    frames.push(message_data(sub, ns, &signals::to_json(&m)));
                }
            }
            let views: Vec<VehicleView> = snapshot
                .vehicles
                .iter()
                .map(VehicleView::from_snapshot)
                .collect();
            if let Some(sub) = self.subscriptions.of(Topic::Tf) {
                frames.push(message_data(
                    sub,
                    ns,
                    &signals::frame_transforms(ns, &snapshot.leader, &views),
                ));
            }
            if let Some(sub) = self.subscriptions.of(Topic::Scene) {
                frames.push(message_data(
                    sub,
                    ns,
                    &signals::scene_update(ns, &snapshot.leader, &views),
                ));
            }
            if let Some(sub) = self.subscriptions.of(Topic::Observer) {
                frames.extend(self.observer(sub, &snapshot).await);
            }
        }
        self.send_all(frames).await
    }

    /// `messageData` frames of the trigger instants up to the snapshot's sample.
    fn triggers(&mut self, snapshot: &Snapshot) -> Vec<Vec<u8>> {
        let batch = self.handle.triggers_since(self.trigger_cursor);
        let over = !matches!(snapshot.status, SimStatus::Running);
        let sub = self.subscriptions.of(Topic::Triggers);
        let mut frames = Vec::new();
        let mut next = batch.next_seq;
        let mut sent = 0;
        for r in &batch.records {
            if (!over && r.step >= snapshot.step) || sent == MAX_TRIGGERS_PER_TICK {
                next = r.seq;
                break;
            }
            if let Some(sub) = sub
                && self.vehicles.vehicles.contains(&r.vehicle)
            {
                let m = Trigger {
                    t: r.t,
                    step: r.step,
                    vehicle: r.vehicle,
                    channels: r.channels,
                };
                frames.push(message_data(sub, time_ns(r.t), &signals::to_json(&m)));
                sent += 1;
            }
        }
        self.trigger_cursor = next;
        frames
    }

    /// Observer rows kept since the last ones sent, the latest per follower (the snapshot
    /// does not carry the observer, so they come from the session's telemetry).
    async fn observer(&mut self, sub: u32, snapshot: &Snapshot) -> Vec<Vec<u8>> {
        // The first time, the latest rows of the last second (rows may be kept only every
        // few samples).
        let from = self
            .observer_from
            .unwrap_or_else(|| (snapshot.t - 1.0).max(0.0));
        let vehicles = Some(self.vehicles.vehicles.clone());
        let Ok(rows) = self.handle.telemetry(Some(from), None, 1, vehicles).await else {
            // A busy or stopped session: try again next tick.
            return Vec::new();
        };
        let mut latest: BTreeMap<u32, &crate::core::sim::TelemetryRow> = BTreeMap::new();
        for r in &rows {
            latest.insert(r.vehicle, r);
        }
        if let Some(last) = rows.last() {
            // Just past the last row sent, so it is not sent twice.
            self.observer_from = Some(last.t + 0.5 * sample_time(snapshot));
        }
        latest
            .values()
            .map(|r| message_data(sub, time_ns(r.t), &signals::to_json(&Observer::from_row(r))))
            .collect()
    }

    async fn send_all(&mut self, frames: Vec<Vec<u8>>) -> bool {
        if frames.is_empty() {
            return true;
        }
        let sink = &mut self.sink;
        let result = timeout(self.write_timeout, async {
            for f in frames {
                sink.feed(Message::Binary(f.into())).await?;
            }
            sink.flush().await
        })
        .await;
        self.check(result)
    }

    async fn text(&mut self, text: String) -> bool {
        let result = timeout(
            self.write_timeout,
            self.sink.send(Message::Text(Utf8Bytes::from(text))),
        )
        .await;
        self.check(result)
    }

    async fn binary(&mut self, frame: Vec<u8>) -> bool {
        let result = timeout(
            self.write_timeout,
            self.sink.send(Message::Binary(frame.into())),
        )
        .await;
        self.check(result)
    }

    /// False ends the connection: the client is gone, or does not read.
    fn check(&self, result: Result<Result<(), axum::Error>, tokio::time::error::Elapsed>) -> bool {
        match result {
            Ok(Ok(())) => true,
            Ok(Err(e)) => {
                tracing::debug!(session.id = %self.handle.id(), error = %e, "foxglove write failed");
                false
            }
            Err(_) => {
                tracing::info!(
                    session.id = %self.handle.id(),
                    ws.write_timeout_s = self.write_timeout.as_secs_f64(),
                    "foxglove client stopped reading; disconnected"
                );
                false
            }
        }
    }

    async fn close(&mut self, code: u16, reason: &str) {
        let frame = CloseFrame {
            code,
            reason: Utf8Bytes::from(reason.to_owned()),
        };
        let _ = timeout(
            CLOSE_TIMEOUT.min(self.write_timeout),
            self.sink.send(Message::Close(Some(frame))),
        )
        .await;
    }
}

/// The session's sample time, from the snapshot (t = step · Ts); 1 ms before the first
/// step, less than any sample time a scenario uses.
fn sample_time(snapshot: &Snapshot) -> f64 {
    if snapshot.step > 0 {
        snapshot.t / snapshot.step as f64
    } else {
        0.001
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_data_is_opcode_subscription_timestamp_payload() {
        let f = message_data(7, 0x0102_0304_0506_0708, b"{}");
        assert_eq!(f[0], 0x01);
        assert_eq!(&f[1..5], &[7, 0, 0, 0]);
        assert_eq!(&f[5..13], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&f[13..], b"{}");
    }

    #[test]
    fn subscriptions_refuse_unknown_channels_reused_ids_and_second_subscriptions() {
        let mut s = Subscriptions::default();
        let sub = |entries: &[(u32, u32)]| ClientOp::Subscribe {
            subscriptions: entries
                .iter()
                .map(|&(id, channel_id)| SubscribeEntry { id, channel_id })
                .collect(),
        };
        assert!(s.apply(sub(&[(0, 1), (1, 6)])).is_empty());
        assert_eq!(s.of(Topic::State), Some(0));
        assert_eq!(s.of(Topic::Tf), Some(1));
        let refused = s.apply(sub(&[(0, 2), (5, 1), (6, 99)]));
        assert_eq!(refused.len(), 3, "{refused:?}");
        let refused = s.apply(ClientOp::Unsubscribe {
            subscription_ids: vec![0, 42],
        });
        assert_eq!(refused, ["unsubscribe: no subscription 42"]);
        assert_eq!(s.of(Topic::State), None);
        assert!(
            s.apply(sub(&[(0, 2)])).is_empty(),
            "ids are reusable after unsubscribe"
        );
    }

    #[test]
    fn client_ops_parse_and_strangers_are_named() {
        assert_eq!(
            parse_client(r#"{"op":"unsubscribe","subscriptionIds":[1,2]}"#).unwrap(),
            ClientOp::Unsubscribe {
                subscription_ids: vec![1, 2]
            }
        );
        let e = parse_client(r#"{"op":"getParameters","parameterNames":[]}"#).unwrap_err();
        assert!(e.contains("getParameters"), "{e}");
        assert!(parse_client("nope").unwrap_err().starts_with("not JSON"));
        assert!(parse_client(r#"{"op":"subscribe"}"#).is_err());
    }

    #[test]
    fn channel_ids_are_one_based_and_round_trip() {
        for t in Topic::ALL {
            assert_eq!(topic_of(channel_id(t)), Some(t));
        }
        assert_eq!(topic_of(0), None);
        assert_eq!(topic_of(8), None);
    }
}

//! One Foxglove connection after the upgrade: a reader that parses client requests, and the
//! writer (this task), which owns the socket and pulls from the session at its own pace.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{Message, WebSocket};
use futures_util::StreamExt;
use futures_util::stream::SplitStream;
use serde_json::json;
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::{mpsc, watch};
use tokio::time::{MissedTickBehavior, interval};
use tokio_util::sync::CancellationToken;

use super::protocol::{
    ClientOp, STATUS_ERROR, STATUS_WARNING, Subscriptions, advertise, message_data, parse_client,
    status, time_frame,
};
use crate::api::state::AppState;
use crate::api::ws::{CLOSE_AWAY, Counted, Subscription, TimedSink, session_end_close};
use crate::core::sim::{SimStatus, Snapshot};
use crate::session::{SessionHandle, SubscriberGuard};
use crate::signals::{self, Control, Observer, StateMessage, Topic, Trigger, VehicleView, time_ns};

/// Client requests waiting for the writer; the reader waits when it is full.
const IN_QUEUE: usize = 16;
/// Trigger instants sent per tick; a longer backlog goes in the next ticks.
const MAX_TRIGGERS_PER_TICK: usize = 4096;

/// Everything a connection needs, gathered by the handler before the upgrade.
pub(super) struct Connection {
    pub(super) state: AppState,
    pub(super) handle: SessionHandle,
    pub(super) guard: SubscriberGuard,
    pub(super) vehicles: Subscription,
    pub(super) tau_max: [f64; 6],
}

/// What the reader hands to the writer.
enum Incoming {
    /// A parsed request.
    Op(ClientOp),
    /// A `status` to send (the reader's answer to a bad frame).
    Status(u8, String),
}

pub(super) async fn serve(socket: WebSocket, conn: Connection) {
    let Connection {
        state,
        handle,
        guard,
        vehicles,
        tau_max,
    } = conn;
    let _guard = guard;
    let counted_state = state.clone();
    let _counted = Counted::connect(&counted_state);
    let (sink, stream) = socket.split();
    let done = CancellationToken::new();
    let _done = done.clone().drop_guard();
    let (in_tx, in_rx) = mpsc::channel(IN_QUEUE);
    state.tasks().spawn(read_loop(stream, in_tx, done.clone()));
    let mut writer = Writer {
        sink: TimedSink::new(
            sink,
            state.config().ws_write_timeout(),
            handle.id(),
            "foxglove",
        ),
        state,
        handle,
        vehicles,
        tau_max,
        subscriptions: Subscriptions::default(),
        trigger_cursor: 0,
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
    sink: TimedSink,
    state: AppState,
    handle: SessionHandle,
    vehicles: Subscription,
    tau_max: [f64; 6],
    subscriptions: Subscriptions,
    /// Next trigger sequence number to send.
    trigger_cursor: u64,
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
                    self.sink.close(CLOSE_AWAY, "server shutting down").await;
                    return;
                }
                item = incoming.recv() => match item {
                    // The client left: nothing more to say.
                    None => return,
                    Some(Incoming::Status(level, message)) => self.text(status(level, &message)).await,
                    Some(Incoming::Op(op)) => {
                        let refused = self.subscriptions.apply(op);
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
        self.sink.close(code, reason).await;
    }

    /// One tick: the trigger instants up to the latest snapshot, then (when it changed) the
    /// time and the snapshot's messages on every subscribed channel.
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
                .filter(|v| self.vehicles.vehicles.contains(&v.vehicle))
                .collect();
            if let Some(sub) = self.subscriptions.of(Topic::State) {
                for v in &vehicles {
                    let m = StateMessage::new(v);
                    frames.push(message_data(sub, ns, &signals::to_json(&m)));
                }
            }
            if let Some(sub) = self.subscriptions.of(Topic::Control) {
                for v in &vehicles {
                    let m = Control::new(v, &self.tau_max);
                    frames.push(message_data(sub, ns, &signals::to_json(&m)));
                }
            }
            let views: Vec<VehicleView> = snapshot.vehicles.iter().map(VehicleView::new).collect();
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
                    &signals::scene_update(
                        ns,
                        &snapshot.leader,
                        &views,
                        snapshot.comms.as_ref().map(|c| &c.links[..]),
                    ),
                ));
            }
            if let Some(sub) = self.subscriptions.of(Topic::Observer) {
                for v in &vehicles {
                    frames.push(message_data(sub, ns, &signals::to_json(&Observer::new(v))));
                }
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

    async fn send_all(&mut self, frames: Vec<Vec<u8>>) -> bool {
        if frames.is_empty() {
            return true;
        }
        self.sink
            .send_all(frames.into_iter().map(|f| Message::Binary(f.into())))
            .await
    }

    async fn text(&mut self, text: String) -> bool {
        self.sink.text(text).await
    }

    async fn binary(&mut self, frame: Vec<u8>) -> bool {
        self.sink.send(Message::Binary(frame.into())).await
    }
}

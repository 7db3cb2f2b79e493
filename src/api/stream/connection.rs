//! One stream connection after the upgrade: a reader task (parses client frames, rate-limits
//! them, forwards commands with `try_send`), a command task (awaits the session's answers),
//! and the writer (this task), which owns the socket's sink and alone decides what is sent.
//!
//! The writer pulls from the session instead of being pushed to: snapshots come from a
//! `watch` (latest only), so a client that reads slowly gets fewer state frames and the
//! simulation never waits for it; events from a small `broadcast`, whose overrun becomes a
//! `lagged` notice; trigger instants from the session's log by sequence number, so every
//! one reaches the client even when state frames are skipped.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{Message, Utf8Bytes, WebSocket};
use futures_util::StreamExt;
use futures_util::stream::SplitStream;
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::mpsc::error::TrySendError;
use tokio::sync::{mpsc, oneshot, watch};
use tokio::time::{Instant, Interval, MissedTickBehavior, interval, interval_at};
use tokio_util::sync::CancellationToken;

use super::protocol::{
    Ack, BUSY, ClientFrame, ClientMessage, FrameError, LagSource, PROTOCOL_VERSION, RequestId,
    ServerFrame, StateFrame, TriggerInstant, parse_client_frame,
};
use crate::api::error::ApiError;
use crate::api::state::AppState;
use crate::api::ws::{
    CLOSE_AWAY, CLOSE_POLICY, Counted, RateLimit, Subscription, TimedSink, drain_until_closed,
    session_end_close,
};
use crate::core::scenario::Event;
use crate::core::sim::{SimStatus, Snapshot};
use crate::session::{
    ControlAction, RunMode, SessionError, SessionHandle, SessionInfo, SessionState, SubscriberGuard,
};

/// Inject and control frames queued per connection before the reader answers `busy`.
pub const COMMAND_QUEUE: usize = 4;
/// Client frames per second a connection may send on average...
pub const CLIENT_FRAMES_PER_SEC: f64 = 20.0;
/// ...and in one burst; beyond that the connection is closed with 1008.
pub const CLIENT_FRAME_BURST: f64 = 40.0;
/// Trigger instants per state frame; a longer backlog (a fast session) goes in the next ones.
pub const MAX_TRIGGERS_PER_FRAME: usize = 4096;
/// Answers (acks, errors, pongs) waiting for the writer; the reader waits when it is full.
const OUT_QUEUE: usize = 16;
/// A WebSocket ping this often keeps idle connections (a paused session) checked.
const KEEPALIVE: Duration = Duration::from_secs(20);

/// Everything a connection needs, gathered by the handler before the upgrade.
pub struct Connection {
    /// Server state (metrics, shutdown token, task tracker, configuration).
    pub state: AppState,
    /// The session streamed.
    pub handle: SessionHandle,
    /// Holds the connection's place under the session's subscriber limit.
    pub guard: SubscriberGuard,
    /// Every follower id of the session, in scenario order.
    pub fleet: Vec<u32>,
    /// What the query string asked for.
    pub subscription: Subscription,
}

/// What the reader and the command task hand to the writer.
enum Outgoing {
    /// A finished frame (ack, error, pong).
    Frame(String),
    /// A validated `subscribe`: the writer applies it and acks.
    Subscribe {
        id: Option<RequestId>,
        subscription: Subscription,
    },
}

/// A command for the session, queued by the reader.
struct Command {
    id: Option<RequestId>,
    request: Request,
}

enum Request {
    Control(ControlAction),
    Inject(Event, Option<f64>),
}

/// Why the reader wants the connection closed.
struct Close {
    code: u16,
    reason: String,
}

impl Close {
    fn policy(reason: impl Into<String>) -> Self {
        Close {
            code: CLOSE_POLICY,
            reason: reason.into(),
        }
    }
}

/// Runs the connection to its end: the client leaves, breaks the protocol, stops reading,
/// the session is deleted, or the server shuts down (close 1001).
pub async fn serve(socket: WebSocket, conn: Connection) {
    let Connection {
        state,
        handle,
        guard,
        fleet,
        subscription,
    } = conn;
    let _counted = Counted::connect(&state);
    let _guard = guard;
    tracing::debug!(session.id = %handle.id(), "stream opened");

    let (sink, stream) = socket.split();
    // Ends the reader and the command task once the writer is done, whatever the reason.
    let done = CancellationToken::new();
    let _done = done.clone().drop_guard();
    let (out_tx, out_rx) = mpsc::channel(OUT_QUEUE);
    let (cmd_tx, cmd_rx) = mpsc::channel(COMMAND_QUEUE);
    let (close_tx, close_rx) = oneshot::channel();
    state.tasks().spawn(read_loop(
        stream,
        fleet.clone(),
        subscription.clone(),
        out_tx.clone(),
        cmd_tx,
        close_tx,
        done.clone(),
    ));
    state
        .tasks()
        .spawn(command_loop(handle.clone(), cmd_rx, out_tx, done.clone()));

    let mut writer = Writer {
        sink: TimedSink::new(
            sink,
            state.config().ws_write_timeout(),
            handle.id(),
            "stream",
        ),
        state: state.clone(),
        handle,
        fleet,
        subscription,
        cursor: 0,
        last_status: None,
    };
    writer.run(out_rx, close_rx).await;
    tracing::debug!(session.id = %writer.handle.id(), "stream closed");
}

/// The socket's sink and what the writer remembers between frames.
struct Writer {
    sink: TimedSink,
    state: AppState,
    handle: SessionHandle,
    fleet: Vec<u32>,
    subscription: Subscription,
    /// Next trigger sequence number to send.
    cursor: u64,
    /// What the last status frame said, to send one only when it changes.
    last_status: Option<StatusKey>,
}

/// The parts of the session info whose change deserves a `status` frame (time and progress
/// change every sample and travel in state frames instead).
#[derive(Debug, Clone, PartialEq)]
struct StatusKey {
    state: SessionState,
    mode: RunMode,
    failure_reason: Option<String>,
}

impl StatusKey {
    fn of(info: &SessionInfo) -> Self {
        StatusKey {
            state: info.state,
            mode: info.mode,
            failure_reason: info.failure_reason.clone(),
        }
    }
}

fn ticker(rate_hz: f64) -> Interval {
    let mut t = interval(Duration::from_secs_f64(1.0 / rate_hz));
    // After a slow write, skip the missed frames rather than bursting them out.
    t.set_missed_tick_behavior(MissedTickBehavior::Skip);
    t
}

impl Writer {
    async fn run(
        &mut self,
        mut out_rx: mpsc::Receiver<Outgoing>,
        mut close_rx: oneshot::Receiver<Close>,
    ) {
        let shutdown = self.state.shutdown_token().clone();
        // Subscribe before the hello, so no event between the two is missed.
        let mut events = self.handle.subscribe_events();
        let mut status = self.handle.status_updates();
        let mut snapshots = self.handle.snapshots();
        let info = status.borrow_and_update().clone();
        self.last_status = Some(StatusKey::of(&info));
        // Trigger instants from now on: a client joining mid-run gets live ones, not the
        // backlog (asking past the end returns nothing but the next sequence number).
        self.cursor = self.handle.triggers_since(u64::MAX).next_seq;
        let hello = ServerFrame::Hello {
            protocol: PROTOCOL_VERSION,
            session: &info,
            vehicles: &self.subscription.vehicles,
            all_vehicles: &self.fleet,
            rate_hz: self.subscription.rate_hz,
            max_message_bytes: self.state.config().ws_max_message_bytes,
        }
        .to_json();
        if !self.text(hello).await {
            return;
        }
        // The first tick (immediate) sends the current snapshot.
        snapshots.mark_changed();
        let mut ticks = ticker(self.subscription.rate_hz);
        let mut keepalive = interval_at(Instant::now() + KEEPALIVE, KEEPALIVE);

        loop {
            let ok = tokio::select! {
                biased;
                () = shutdown.cancelled() => {
                    self.sink.close(CLOSE_AWAY, "server shutting down").await;
                    return;
                }
                close = &mut close_rx => {
                    match close {
                        Ok(Close { code, reason }) => self.sink.close(code, &reason).await,
                        // The reader ended quietly: the client closed or left. Flushing
                        // completes its close handshake (the reply is already queued).
                        Err(_) => {
                            self.sink.finish().await;
                        }
                    }
                    return;
                }
                out = out_rx.recv() => match out {
                    None => return,
                    Some(Outgoing::Frame(text)) => self.text(text).await,
                    Some(Outgoing::Subscribe { id, subscription }) => {
                        if subscription.rate_hz != self.subscription.rate_hz {
                            ticks = ticker(subscription.rate_hz);
                        }
                        self.subscription = subscription;
                        // The new filter shows at once, not one period later.
                        snapshots.mark_changed();
                        let ack = ServerFrame::Ack {
                            id: id.as_ref(),
                            ack: Ack::Subscribe {
                                rate_hz: self.subscription.rate_hz,
                                vehicles: &self.subscription.vehicles,
                            },
                        }
                        .to_json();
                        self.text(ack).await
                    }
                },
                event = events.recv() => match event {
                    Ok(entry) => self.text(ServerFrame::Event(&entry).to_json()).await,
                    Err(RecvError::Lagged(n)) => self.lagged(LagSource::Events, n).await,
                    Err(RecvError::Closed) => {
                        self.session_ended(&shutdown).await;
                        return;
                    }
                },
                changed = status.changed() => match changed {
                    Ok(()) => {
                        let info = status.borrow_and_update().clone();
                        let key = StatusKey::of(&info);
                        if self.last_status.as_ref() == Some(&key) {
                            true
                        } else {
                            self.last_status = Some(key);
                            self.text(ServerFrame::Status { session: &info }.to_json()).await
                        }
                    }
                    Err(_) => {
                        self.session_ended(&shutdown).await;
                        return;
                    }
                },
                _ = ticks.tick() => self.state_tick(&mut snapshots).await,
                _ = keepalive.tick() => self.send(Message::Ping(Default::default())).await,
            };
            if !ok {
                return;
            }
        }
    }

    /// The session's actor stopped: deleted, or stopped by the shutdown (which wins the
    /// race only sometimes, so it is checked here too).
    async fn session_ended(&mut self, shutdown: &CancellationToken) {
        let (code, reason) = session_end_close(shutdown);
        self.sink.close(code, reason).await;
    }

    /// One state tick: the latest snapshot if it changed, with the trigger instants since
    /// the previous frame up to that snapshot's sample.
    async fn state_tick(&mut self, snapshots: &mut watch::Receiver<Arc<Snapshot>>) -> bool {
        let changed = snapshots.has_changed().unwrap_or(false);
        let snapshot = Arc::clone(&snapshots.borrow_and_update());
        let batch = self.handle.triggers_since(self.cursor);
        if batch.lost > 0 && !self.lagged(LagSource::Triggers, batch.lost).await {
            return false;
        }
        // Instants of samples the snapshot already shows; later ones wait for the frame
        // that shows their sample. Once the run is over, nothing later can come.
        let over = !matches!(snapshot.status, SimStatus::Running);
        let mut triggers = Vec::new();
        let mut next = batch.next_seq;
        for r in &batch.records {
            if (!over && r.step >= snapshot.step) || triggers.len() == MAX_TRIGGERS_PER_FRAME {
                next = r.seq;
                break;
            }
            if self.subscription.includes(r.vehicle) {
                triggers.push(TriggerInstant {
                    t: r.t,
                    step: r.step,
                    vehicle: r.vehicle,
                    channels: r.channels,
                });
            }
        }
        self.cursor = next;
        if !changed && triggers.is_empty() {
            return true;
        }
        let frame = ServerFrame::State(StateFrame {
            t: snapshot.t,
            step: snapshot.step,
            total_steps: snapshot.total_steps,
            leader: &snapshot.leader,
            current: &snapshot.current,
            vehicles: snapshot
                .vehicles
                .iter()
                .filter(|v| self.subscription.includes(v.vehicle))
                .collect(),
            triggers,
        })
        .to_json();
        self.text(frame).await
    }

    async fn lagged(&mut self, source: LagSource, skipped: u64) -> bool {
        self.state.metrics().stream_lagged(source.as_str(), skipped);
        self.text(ServerFrame::Lagged { source, skipped }.to_json())
            .await
    }

    async fn text(&mut self, text: String) -> bool {
        self.send(Message::Text(Utf8Bytes::from(text))).await
    }

    /// Writes under the timeout; false ends the connection.
    async fn send(&mut self, message: Message) -> bool {
        let started = Instant::now();
        let ok = self.sink.send(message).await;
        // The state frames due while this write waited are never made: the next tick
        // sends the latest snapshot. Counted so a slow client shows in the metrics.
        let missed = (started.elapsed().as_secs_f64() * self.subscription.rate_hz) as u64;
        if missed > 0 {
            self.state.metrics().stream_lagged("state", missed);
        }
        if ok {
            self.state.metrics().stream_frame_sent();
        }
        ok
    }
}

/// Reads client frames until the client leaves, breaks the protocol (then asks the writer
/// to close with 1008), or the connection is done.
async fn read_loop(
    mut stream: SplitStream<WebSocket>,
    fleet: Vec<u32>,
    mut subscription: Subscription,
    out: mpsc::Sender<Outgoing>,
    commands: mpsc::Sender<Command>,
    close: oneshot::Sender<Close>,
    done: CancellationToken,
) {
    let mut limit = RateLimit::new(CLIENT_FRAMES_PER_SEC, CLIENT_FRAME_BURST);
    let abuse = loop {
        let message = tokio::select! {
            () = done.cancelled() => return,
            m = stream.next() => m,
        };
        let message = match message {
            None => return,
            // Too large, not UTF-8, a broken frame, or the connection failed; in the last
            // case the close frame simply goes nowhere.
            Some(Err(e)) => break Close::policy(format!("unreadable frame: {e}")),
            Some(Ok(m)) => m,
        };
        if !limit.take(Instant::now()) {
            break Close::policy(format!(
                "more than {CLIENT_FRAMES_PER_SEC} frames per second"
            ));
        }
        let reply = match message {
            Message::Text(text) => match parse_client_frame(text.as_str()) {
                Ok(m) => dispatch(m, &fleet, &mut subscription, &commands),
                Err(e) => Some(Outgoing::Frame(e.to_json())),
            },
            Message::Binary(_) => {
                break Close::policy("binary frames are not part of this protocol: send JSON text");
            }
            Message::Ping(_) | Message::Pong(_) => None,
            Message::Close(_) => return,
        };
        if let Some(reply) = reply {
            // Waiting here when the writer is behind pushes back on the client's input.
            tokio::select! {
                () = done.cancelled() => return,
                sent = out.send(reply) => if sent.is_err() { return },
            }
        }
    };
    let _ = close.send(abuse);
    // The writer sends the close frame; reading on until the client answers it keeps the
    // socket from being dropped with unread input, which the kernel would answer with a
    // reset that can discard the close frame before the client reads it.
    drain_until_closed(&mut stream).await;
}

/// Acts on one parsed frame; returns the immediate answer, if any (commands are answered
/// later, by the command task).
fn dispatch(
    message: ClientMessage,
    fleet: &[u32],
    subscription: &mut Subscription,
    commands: &mpsc::Sender<Command>,
) -> Option<Outgoing> {
    let ClientMessage { id, frame } = message;
    let request = match frame {
        ClientFrame::Ping => {
            return Some(Outgoing::Frame(
                ServerFrame::Pong { id: id.as_ref() }.to_json(),
            ));
        }
        ClientFrame::Subscribe { rate_hz, vehicles } => {
            return Some(match subscription.update(fleet, rate_hz, vehicles) {
                Ok(new) => {
                    *subscription = new.clone();
                    Outgoing::Subscribe {
                        id,
                        subscription: new,
                    }
                }
                Err(e) => Outgoing::Frame(session_error(id, e).to_json()),
            });
        }
        ClientFrame::Control(action) => Request::Control(action),
        ClientFrame::Inject { event, at } => Request::Inject(event, at),
    };
    match commands.try_send(Command { id, request }) {
        Ok(()) | Err(TrySendError::Closed(_)) => None,
        Err(TrySendError::Full(c)) => Some(Outgoing::Frame(
            FrameError {
                id: c.id,
                code: BUSY,
                message: format!(
                    "{COMMAND_QUEUE} commands are already waiting on this connection; wait for their answers"
                ),
            }
            .to_json(),
        )),
    }
}

/// Runs queued commands one at a time against the session and sends each answer.
async fn command_loop(
    handle: SessionHandle,
    mut commands: mpsc::Receiver<Command>,
    out: mpsc::Sender<Outgoing>,
    done: CancellationToken,
) {
    loop {
        let answer = tokio::select! {
            () = done.cancelled() => return,
            command = commands.recv() => match command {
                None => return,
                Some(c) => tokio::select! {
                    () = done.cancelled() => return,
                    answer = execute(&handle, c) => answer,
                },
            },
        };
        tokio::select! {
            () = done.cancelled() => return,
            sent = out.send(Outgoing::Frame(answer)) => if sent.is_err() { return },
        }
    }
}

async fn execute(handle: &SessionHandle, command: Command) -> String {
    let Command { id, request } = command;
    let result = match request {
        Request::Control(action) => handle.control(action).await.map(|info| {
            ServerFrame::Ack {
                id: id.as_ref(),
                ack: Ack::Control { session: &info },
            }
            .to_json()
        }),
        Request::Inject(event, at) => handle.inject(event, at).await.map(|outcome| {
            ServerFrame::Ack {
                id: id.as_ref(),
                ack: Ack::Inject {
                    step: outcome.step,
                    at: outcome.at,
                    applied: outcome.applied.len(),
                },
            }
            .to_json()
        }),
    };
    result.unwrap_or_else(|e| session_error(id, e).to_json())
}

/// A session's refusal as an error frame, with the HTTP API's code for it.
fn session_error(id: Option<RequestId>, e: SessionError) -> FrameError {
    if e == SessionError::Busy {
        return FrameError {
            id,
            code: BUSY,
            message: "the session's command queue is full; retry shortly".to_owned(),
        };
    }
    let e = ApiError::from(e);
    FrameError {
        id,
        code: e.code().as_str(),
        message: e.message().to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_full_command_queue_answers_busy_and_the_rest_passes() {
        let fleet = [1];
        let mut sub = Subscription::new(&fleet, 20.0, None).unwrap();
        let (tx, _rx) = mpsc::channel(1);
        let control = |id| ClientMessage {
            id: Some(RequestId::Number(id)),
            frame: ClientFrame::Control(ControlAction::Pause {}),
        };
        assert!(dispatch(control(1), &fleet, &mut sub, &tx).is_none());
        let Some(Outgoing::Frame(busy)) = dispatch(control(2), &fleet, &mut sub, &tx) else {
            panic!("expected an error frame");
        };
        let v: serde_json::Value = serde_json::from_str(&busy).unwrap();
        assert_eq!(v["error"]["code"], "busy");
        assert_eq!(v["id"], 2);
        // Frames that need no session round trip still pass while the queue is full.
        let ping = ClientMessage {
            id: None,
            frame: ClientFrame::Ping,
        };
        assert!(matches!(
            dispatch(ping, &fleet, &mut sub, &tx),
            Some(Outgoing::Frame(_))
        ));
    }
}

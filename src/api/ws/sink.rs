//! The writing half of a session socket: every write under the configured timeout (a client
//! that stops reading is dropped, never waited for), the close frame under a shorter bound,
//! and the reading half's part of the closing handshake.

use std::time::Duration;

use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket};
use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt, StreamExt};
use tokio::time::{Instant, timeout, timeout_at};
use uuid::Uuid;

/// Bound on sending a close frame, and on waiting for the client's answer to it: the peer
/// may be the reason for closing.
pub const CLOSE_TIMEOUT: Duration = Duration::from_secs(1);
/// Close reasons are at most 123 bytes (RFC 6455 §5.5: control frames carry 125).
pub const MAX_CLOSE_REASON: usize = 123;

/// A socket's sink whose writes time out.
pub struct TimedSink {
    sink: SplitSink<WebSocket, Message>,
    write_timeout: Duration,
    session: Uuid,
    /// Names the protocol in log lines (`stream`, `foxglove`).
    protocol: &'static str,
}

impl TimedSink {
    /// Wraps `sink`; `protocol` and `session` label its log lines.
    pub fn new(
        sink: SplitSink<WebSocket, Message>,
        write_timeout: Duration,
        session: Uuid,
        protocol: &'static str,
    ) -> Self {
        TimedSink {
            sink,
            write_timeout,
            session,
            protocol,
        }
    }

    /// One message; false ends the connection (the client is gone or does not read, so
    /// there is no point in a close frame either).
    pub async fn send(&mut self, message: Message) -> bool {
        let result = timeout(self.write_timeout, self.sink.send(message)).await;
        self.check(result)
    }

    /// A text message.
    pub async fn text(&mut self, text: String) -> bool {
        self.send(Message::Text(Utf8Bytes::from(text))).await
    }

    /// Several messages under one timeout, flushed once.
    pub async fn send_all(&mut self, messages: impl IntoIterator<Item = Message>) -> bool {
        let sink = &mut self.sink;
        let result = timeout(self.write_timeout, async {
            for m in messages {
                sink.feed(m).await?;
            }
            sink.flush().await
        })
        .await;
        self.check(result)
    }

    /// Sends a close frame (reason cut to what a control frame can carry).
    pub async fn close(&mut self, code: u16, reason: &str) {
        let frame = CloseFrame {
            code,
            reason: Utf8Bytes::from(truncate(reason, MAX_CLOSE_REASON).to_owned()),
        };
        let _ = timeout(
            CLOSE_TIMEOUT.min(self.write_timeout),
            self.sink.send(Message::Close(Some(frame))),
        )
        .await;
    }

    /// Flushes what is queued (the reply to a client's close, which the reader queued).
    pub async fn finish(&mut self) {
        let _ = timeout(CLOSE_TIMEOUT, self.sink.close()).await;
    }

    fn check(&self, result: Result<Result<(), axum::Error>, tokio::time::error::Elapsed>) -> bool {
        match result {
            Ok(Ok(())) => true,
            Ok(Err(e)) => {
                tracing::debug!(session.id = %self.session, ws.protocol = self.protocol, error = %e, "websocket write failed");
                false
            }
            Err(_) => {
                tracing::info!(
                    session.id = %self.session,
                    ws.protocol = self.protocol,
                    ws.write_timeout_s = self.write_timeout.as_secs_f64(),
                    "websocket client stopped reading; disconnected"
                );
                false
            }
        }
    }
}

/// After the server sent a close frame: reads and discards what the client still sends
/// until its close frame (or the end of the stream, or [`CLOSE_TIMEOUT`]). Dropping a
/// socket with unread input makes the kernel answer with a TCP reset, which can overtake
/// the close frame; reading it first lets the client see why it was closed.
pub async fn drain_until_closed(stream: &mut SplitStream<WebSocket>) {
    let deadline = Instant::now() + CLOSE_TIMEOUT;
    while let Ok(Some(Ok(message))) = timeout_at(deadline, stream.next()).await {
        if matches!(message, Message::Close(_)) {
            break;
        }
    }
}

/// The longest prefix of `s` of at most `max` bytes that ends on a character boundary.
pub fn truncate(s: &str, max: usize) -> &str {
    if s.len() <= max {
        return s;
    }
    let mut end = max;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_reasons_are_cut_on_a_character_boundary() {
        assert_eq!(truncate("abc", 5), "abc");
        assert_eq!(truncate("aé", 2), "a");
        assert_eq!(truncate(&"x".repeat(200), MAX_CLOSE_REASON).len(), 123);
    }
}

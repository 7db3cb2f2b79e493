//! The Foxglove WebSocket protocol's wire format, as far as this server speaks it: channel
//! ids, `advertise`, `status`, the binary `messageData` and `time` frames, and the client's
//! `subscribe` and `unsubscribe` with the subscriptions they make.

use std::collections::BTreeMap;

use serde::Deserialize;
use serde_json::json;

use crate::signals::{MESSAGE_ENCODING, SCHEMA_ENCODING, Topic};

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

/// The channel id of a topic in the `advertise` (1-based, in [`Topic::ALL`] order).
pub fn channel_id(topic: Topic) -> u32 {
    Topic::ALL
        .iter()
        .position(|t| *t == topic)
        .expect("every topic is listed") as u32
        + 1
}

pub(super) fn topic_of(channel: u32) -> Option<Topic> {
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

pub(super) fn time_frame(timestamp_ns: u64) -> Vec<u8> {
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

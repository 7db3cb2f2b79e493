//! Reads an MCAP recording back with the `mcap` crate's reader and checks what every
//! recording must satisfy: each message valid against its channel's JSON Schema, log
//! times that never go back, dense per-channel sequence numbers. Shared by the library
//! and the route tests.

use std::collections::BTreeMap;

use serde_json::Value;

/// One channel as the file declares it.
#[derive(Debug, Clone)]
pub struct ChannelInfo {
    /// Schema name.
    pub schema_name: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Message encoding.
    pub message_encoding: String,
    /// The JSON Schema.
    pub schema: Value,
}

/// One message.
#[derive(Debug, Clone)]
pub struct Msg {
    /// Its topic.
    pub topic: String,
    /// Log time, ns.
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// The payload as JSON.
    pub data: Value,
}

/// A whole recording.
#[derive(Debug)]
pub struct Recording {
    /// topic → channel.
    pub channels: BTreeMap<String, ChannelInfo>,
    /// Every message, in file order.
    pub messages: Vec<Msg>,
    /// The `auvswarm` metadata record.
    pub metadata: BTreeMap<String, String>,
    /// The summary's statistics.
    pub stats: mcap::records::Statistics,
}

impl Recording {
    /// The messages of `topic`.
    pub fn on<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Msg> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// How many messages `topic` has.
    pub fn count(&self, topic: &str) -> usize {
        self.on(topic).count()
    }
}

/// Parses `bytes` and checks the invariants above; panics with a message on any failure.
pub fn read(bytes: &[u8]) -> Recording {
    let summary = mcap::Summary::read(bytes)
        .expect("summary readable")
        .expect("the recording has a summary");
    let stats = summary.stats.clone().expect("statistics record");
    let mut channels = BTreeMap::new();
    for c in summary.channels.values() {
        let schema = c.schema.as_ref().expect("every channel has a schema");
        channels.insert(
            c.topic.clone(),
            ChannelInfo {
                schema_name: schema.name.clone(),
                schema_encoding: schema.encoding.clone(),
                message_encoding: c.message_encoding.clone(),
                schema: serde_json::from_slice(&schema.data).expect("schema is JSON"),
            },
        );
    }
    let validators: BTreeMap<String, jsonschema::Validator> = channels
        .iter()
        .map(|(t, c)| {
            (
                t.clone(),
                jsonschema::validator_for(&c.schema)
                    .unwrap_or_else(|e| panic!("{t}: schema does not compile: {e}")),
            )
        })
        .collect();
    let mut messages = Vec::new();
    let mut next_seq: BTreeMap<String, u32> = BTreeMap::new();
    let mut last_time = 0;
    for m in mcap::MessageStream::new(bytes).expect("messages readable") {
        let m = m.expect("message readable");
        let topic = m.channel.topic.clone();
        let data: Value = serde_json::from_slice(&m.data).expect("payload is JSON");
        if let Err(e) = validators[&topic].validate(&data) {
            panic!("{topic} message at {} ns invalid: {e}\n{data}", m.log_time);
        }
        assert!(m.log_time >= last_time, "{topic}: log time went back");
        last_time = m.log_time;
        let seq = next_seq.entry(topic.clone()).or_insert(0);
        assert_eq!(m.sequence, *seq, "{topic}: sequence numbers are dense");
        *seq += 1;
        messages.push(Msg {
            topic,
            log_time: m.log_time,
            publish_time: m.publish_time,
            data,
        });
    }
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == "auvswarm")
        .expect("an auvswarm metadata record");
    let metadata = mcap::read::metadata(bytes, index)
        .expect("metadata readable")
        .metadata;
    Recording {
        channels,
        messages,
        metadata,
        stats,
    }
}

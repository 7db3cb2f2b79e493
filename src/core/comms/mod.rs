//! The communication channel between vehicles (issue 16): `ideal` (instant, lossless: the
//! paper's assumption) or `acoustic` (sound-speed delay, bit rate, half duplex, collisions
//! within an interference range, a `range` or `snr` packet error model and optional
//! Gilbert–Elliott bursts). Pure and seeded: each directed link draws from its own stream
//! ([`link_stream`]). The engine sends each vehicle's state message to its children with
//! [`Channel::send`] and takes what has arrived by `t` with [`Channel::deliveries_until`];
//! the tree rebuild stays in `formation`. Model, formulas and sources: docs/comms.md.

mod channel;
pub mod message;
mod params;
pub mod physics;

pub use channel::{
    Channel, DELAY_SAMPLE_CAP, Delivery, DropCounts, DropReason, LINK_STREAM_FLAG, LinkStats,
    LinkSummary, MAX_NODE_ID, NodeStats, NodeSummary, SendReport, link_stream,
};
pub use params::{
    AcousticParams, BurstParams, COMMS_MODELS, CommsParams, ERROR_MODELS, ErrorModel,
    EventMessages, LINK_WEIGHTS, LinkWeight, MAX_BIT_RATE_BPS, MAX_PACKET_BYTES, MAX_PROTOCOL_S,
    MESSAGE_TRIGGERS, MODEM_PRESETS, MessageSchedule, ModemPreset, PREDICTIONS,
    PRESET_CERTAIN_FRACTION, PeriodicMessages, Prediction, Protocol, RangeErrorParams,
    ResolvedAcoustic, ResolvedError, SOUND_SPEED_RANGE_M_S, SnrErrorParams, modem_preset,
};

#[cfg(test)]
mod tests;

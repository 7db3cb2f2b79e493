//! The `comms` parameters as a scenario gives them (`{"model": "ideal"}` or
//! `{"model": "acoustic", ...}`), the modem presets, and the one place that resolves a
//! preset and the defaults into the values the channel runs with, refusing what is out of
//! physical range. The formulas are in `physics` and docs/comms.md.

use serde::{Deserialize, Serialize};

use crate::core::error::SimError;

use super::message::STATE_MESSAGE_BYTES;

/// Names of the modem presets, in the order the docs list them.
pub const MODEM_PRESETS: &[&str] = &["evologics-s2c-18-34", "whoi-micromodem-psk"];

/// Every `model` the `comms` section takes.
pub const COMMS_MODELS: [&str; 2] = ["ideal", "acoustic"];

/// Every `model` an `error` section takes.
pub const ERROR_MODELS: [&str; 2] = ["range", "snr"];

/// Sound speeds accepted, m/s: sea and fresh water lie inside (about 1,450 to 1,550 m/s).
pub const SOUND_SPEED_RANGE_M_S: (f64, f64) = (1400.0, 1600.0);

/// Highest bit rate accepted, bit/s: far above any acoustic modem (tens of kbit/s).
pub const MAX_BIT_RATE_BPS: f64 = 1.0e6;

/// Largest packet accepted, bytes.
pub const MAX_PACKET_BYTES: u32 = 65_535;

/// The communication channel between vehicles; the default is the ideal channel.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum CommsParams {
    /// Every message arrives at once, never lost (the paper's assumption).
    #[default]
    Ideal,
    /// An acoustic modem channel: delay, bandwidth, half duplex, collisions and loss.
    Acoustic(Box<AcousticParams>),
}

/// The acoustic channel as a scenario gives it; `None` fields take the preset's value or
/// the default (see [`AcousticParams::resolve`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcousticParams {
    /// A modem preset (one of [`MODEM_PRESETS`]) filling the fields left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// Speed of sound, m/s (default 1500).
    #[serde(default = "default_sound_speed")]
    pub sound_speed_m_s: f64,
    /// Modem bit rate, bit/s (required unless the preset sets it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bit_rate_bps: Option<f64>,
    /// Bytes of one packet (default: the state message, [`STATE_MESSAGE_BYTES`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packet_bytes: Option<u32>,
    /// A node that is transmitting cannot receive (default true).
    #[serde(default = "default_true")]
    pub half_duplex: bool,
    /// Senders farther than this from a receiver do not collide there, m (default: no limit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interference_range_m: Option<f64>,
    /// The packet error model (required unless the preset has a rated range).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<ErrorModel>,
    /// Optional bursty loss on top of the error model, one Gilbert–Elliott chain per link.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub burst: Option<BurstParams>,
    /// When each vehicle broadcasts its state message (default: every second, in TDMA slots).
    #[serde(default)]
    pub messages: MessageSchedule,
    /// A link with no packet across it, either way, for this long is lost, s (default 5).
    #[serde(default = "default_stale_s")]
    pub stale_s: f64,
    /// What a child makes of its parent's newest message over its age (default `none`: holds it).
    #[serde(default)]
    pub predict: Prediction,
    /// The edge weight Prim rebuilds the tree with (default `distance`).
    #[serde(default)]
    pub link_weight: LinkWeight,
}

fn default_stale_s() -> f64 {
    5.0
}

/// Every `trigger` a `messages` section takes.
pub const MESSAGE_TRIGGERS: [&str; 2] = ["periodic", "event"];

/// When a vehicle (and the leader) broadcasts its state message.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "trigger", rename_all = "snake_case")]
pub enum MessageSchedule {
    /// Every `period_s`; with `tdma` each node in its own slot of the period.
    Periodic(PeriodicMessages),
    /// When the state has moved from what the receivers reconstruct by more than a threshold.
    Event(EventMessages),
}

impl Default for MessageSchedule {
    fn default() -> Self {
        MessageSchedule::Periodic(PeriodicMessages {
            period_s: default_period_s(),
            tdma: true,
        })
    }
}

/// Periodic state messages.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicMessages {
    /// Time between two messages of one node, s (default 1).
    #[serde(default = "default_period_s")]
    pub period_s: f64,
    /// Node j of n + 1 (the leader first, then the followers in scenario order) sends at
    /// `j · period_s / (n + 1)` into each period, so broadcasts take turns (default true);
    /// false sends every node at once.
    #[serde(default = "default_true")]
    pub tdma: bool,
}

fn default_period_s() -> f64 {
    1.0
}

/// Event-triggered state messages: at each of its instants (its TDMA slot of a
/// `min_interval_s` frame, or any sample under `tdma: false`) a node sends when `‖η̇ − η̇̂‖ > threshold · ‖η̇‖ +
/// floor_rate` or `‖η − η̂‖ > floor_pose`, where `η̂`, `η̇̂` are what its receivers make of its
/// last message (carried forward as `predict` says), and at the latest once `max_interval_s`
/// has passed (a heartbeat that keeps links alive).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventMessages {
    /// Relative threshold δ on the rate, dimensionless (default 0.1).
    #[serde(default = "default_threshold")]
    pub threshold: f64,
    /// Absolute part of the rate threshold, m/s and rad/s (default 0.05).
    #[serde(default = "default_floor_rate")]
    pub floor_rate: f64,
    /// Pose threshold, m and rad (default 0.05).
    #[serde(default = "default_floor_pose")]
    pub floor_pose: f64,
    /// Shortest time between two messages of one node, s (default 1).
    #[serde(default = "default_min_interval")]
    pub min_interval_s: f64,
    /// Longest time between two messages of one node, s (default 3).
    #[serde(default = "default_max_interval")]
    pub max_interval_s: f64,
    /// The trigger is checked only in the node's TDMA slot of a `min_interval_s` frame, as
    /// `periodic` sends (default true); false checks it at every sample, and broadcasts may
    /// then collide.
    #[serde(default = "default_true")]
    pub tdma: bool,
}

fn default_threshold() -> f64 {
    0.1
}
fn default_floor_rate() -> f64 {
    0.05
}
fn default_floor_pose() -> f64 {
    0.05
}
// As the periodic schedule's 1 s: a TDMA frame of 0.25 s over the paper's six nodes gives
// slots shorter than one EvoLogics packet and loses nearly everything (docs/comms.md).
fn default_min_interval() -> f64 {
    1.0
}
fn default_max_interval() -> f64 {
    3.0
}

/// Every `predict` a channel takes.
pub const PREDICTIONS: [&str; 3] = ["none", "velocity", "acceleration"];

/// How a receiver carries a message forward over its age `a`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Prediction {
    /// Holds the message as sent: `η`, `η̇`, `η̈`.
    #[default]
    None,
    /// `η + η̇ a` at the message's rate `η̇` (first order).
    Velocity,
    /// `η + η̇ a + ½ η̈ a²` and `η̇ + η̈ a` (second order, with the sender's acceleration
    /// estimate; docs/comms.md measures how it amplifies down a deep tree).
    Acceleration,
}

/// Every `link_weight` Prim takes.
pub const LINK_WEIGHTS: [&str; 2] = ["distance", "etx"];

/// The weight of a usable link when Prim rebuilds the tree over the channel.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkWeight {
    /// The distance under the reconfiguration metric, as on the ideal channel.
    #[default]
    Distance,
    /// That distance times the link's expected transmission count `1 / (r_ab · r_ba)`, from
    /// the delivery ratios its two ends measure from sequence-number gaps.
    Etx,
}

fn default_sound_speed() -> f64 {
    1500.0
}

fn default_true() -> bool {
    true
}

/// How the probability that a packet is received in error depends on the link.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum ErrorModel {
    /// Certain below `certain_m`, a logistic fall-off, nothing beyond `max_m`.
    Range(RangeErrorParams),
    /// Sonar equation, Thorp absorption and uncoded BPSK.
    Snr(SnrErrorParams),
}

/// The `range` error model (docs/comms.md, "range").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeErrorParams {
    /// Distance up to which every packet arrives, m.
    pub certain_m: f64,
    /// Distance from which no packet arrives, m.
    pub max_m: f64,
    /// Steepness `s` of the logistic between the two, dimensionless (default 10).
    #[serde(default = "default_steepness")]
    pub steepness: f64,
}

fn default_steepness() -> f64 {
    10.0
}

/// The `snr` error model (docs/comms.md, "snr").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SnrErrorParams {
    /// Source level SL, dB re 1 µPa at 1 m.
    pub source_level_db: f64,
    /// Spreading exponent k (1 cylindrical, 2 spherical; default 1.5, "practical").
    #[serde(default = "default_spreading")]
    pub spreading_k: f64,
    /// Carrier frequency f, kHz (required unless the preset sets it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub carrier_khz: Option<f64>,
    /// Noise spectral density level NL, dB re 1 µPa²/Hz.
    pub noise_level_db: f64,
    /// Receiver bandwidth B, Hz (required unless the preset sets it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bandwidth_hz: Option<f64>,
}

fn default_spreading() -> f64 {
    1.5
}

/// Gilbert–Elliott bursty loss: a two-state Markov chain per link, stepped once per packet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BurstParams {
    /// Probability of going from the good to the bad state at a packet.
    pub p_good_to_bad: f64,
    /// Probability of going from the bad to the good state at a packet.
    pub p_bad_to_good: f64,
    /// Probability that a packet is lost in the good state (default 0).
    #[serde(default)]
    pub loss_good: f64,
    /// Probability that a packet is lost in the bad state (default 1).
    #[serde(default = "default_loss_bad")]
    pub loss_bad: f64,
}

fn default_loss_bad() -> f64 {
    1.0
}

impl<'de> Deserialize<'de> for CommsParams {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use crate::core::de::{fields, no_fields, object, take_tag};
        use serde::de::Error;

        let mut map = object(serde_json::Value::deserialize(d)?, |_| {
            "comms is an object like {\"model\": \"ideal\"}; model is one of \"ideal\", \"acoustic\"".into()
        })
        .map_err(D::Error::custom)?;
        let model = take_tag(&mut map, "model", &COMMS_MODELS).map_err(D::Error::custom)?;
        match model.as_str() {
            "ideal" => no_fields(map).map(|()| CommsParams::Ideal),
            _ => fields::<AcousticParams>(map).map(|a| CommsParams::Acoustic(Box::new(a))),
        }
        .map_err(D::Error::custom)
    }
}

impl<'de> Deserialize<'de> for MessageSchedule {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use crate::core::de::{fields, object, take_tag};
        use serde::de::Error;

        let mut map = object(serde_json::Value::deserialize(d)?, |_| {
            "messages is an object like {\"trigger\": \"periodic\", \"period_s\": 1}; trigger is one of \"periodic\", \"event\"".into()
        })
        .map_err(D::Error::custom)?;
        let trigger = take_tag(&mut map, "trigger", &MESSAGE_TRIGGERS).map_err(D::Error::custom)?;
        match trigger.as_str() {
            "periodic" => fields::<PeriodicMessages>(map).map(MessageSchedule::Periodic),
            _ => fields::<EventMessages>(map).map(MessageSchedule::Event),
        }
        .map_err(D::Error::custom)
    }
}

impl<'de> Deserialize<'de> for ErrorModel {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use crate::core::de::{fields, object, take_tag};
        use serde::de::Error;

        let mut map = object(serde_json::Value::deserialize(d)?, |_| {
            "an error model is an object like {\"model\": \"range\", \"certain_m\": 500, \"max_m\": 2000}; model is one of \"range\", \"snr\"".into()
        })
        .map_err(D::Error::custom)?;
        let model = take_tag(&mut map, "model", &ERROR_MODELS).map_err(D::Error::custom)?;
        match model.as_str() {
            "range" => fields::<RangeErrorParams>(map).map(ErrorModel::Range),
            _ => fields::<SnrErrorParams>(map).map(ErrorModel::Snr),
        }
        .map_err(D::Error::custom)
    }
}

/// What a modem preset fixes; each value's source is in docs/comms.md, "Presets".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModemPreset {
    /// Bit rate, bit/s.
    pub bit_rate_bps: f64,
    /// Carrier (band centre) frequency, kHz, if the source gives the band.
    pub carrier_khz: Option<f64>,
    /// Signal bandwidth, Hz, if the source gives it.
    pub bandwidth_hz: Option<f64>,
    /// The maker's rated range, m, if the source gives one.
    pub rated_range_m: Option<f64>,
}

/// Where the default `range` error model of a preset starts to lose packets, as a fraction
/// of the rated range (a choice: docs/deviations.md).
pub const PRESET_CERTAIN_FRACTION: f64 = 0.8;

/// The preset named `name`, if there is one.
pub fn modem_preset(name: &str) -> Option<ModemPreset> {
    match name {
        // EvoLogics S2C R 18/34 datasheet: band 18-34 kHz, range 3,500 m, up to 13.9 kbit/s;
        // 4,800 bit/s is the conservative rate we run it at (docs/deviations.md).
        "evologics-s2c-18-34" => Some(ModemPreset {
            bit_rate_bps: 4800.0,
            carrier_khz: Some(26.0),
            bandwidth_hz: Some(16_000.0),
            rated_range_m: Some(3500.0),
        }),
        // WHOI Micro-Modem (acomms.whoi.edu): PSK rate 5, burst rate about 5,000 bit/s in a
        // 5 kHz PSK band; no rated range, so `error` must be given.
        "whoi-micromodem-psk" => Some(ModemPreset {
            bit_rate_bps: 5000.0,
            carrier_khz: None,
            bandwidth_hz: Some(5000.0),
            rated_range_m: None,
        }),
        _ => None,
    }
}

/// The acoustic channel's values once the preset and the defaults are applied and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedAcoustic {
    /// Speed of sound c, m/s.
    pub sound_speed_m_s: f64,
    /// Bit rate R, bit/s.
    pub bit_rate_bps: f64,
    /// Packet size L, bytes.
    pub packet_bytes: u32,
    /// A transmitting node cannot receive.
    pub half_duplex: bool,
    /// Interference range, m; `None` is unlimited.
    pub interference_range_m: Option<f64>,
    /// The error model.
    pub error: ResolvedError,
    /// Bursty loss, if any.
    pub burst: Option<BurstParams>,
}

/// An error model with every value known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ResolvedError {
    /// See [`RangeErrorParams`].
    Range {
        /// Distance up to which every packet arrives, m.
        certain_m: f64,
        /// Distance from which no packet arrives, m.
        max_m: f64,
        /// Steepness of the logistic fall-off, dimensionless.
        steepness: f64,
    },
    /// See [`SnrErrorParams`].
    Snr {
        /// Source level SL, dB re 1 µPa at 1 m.
        source_level_db: f64,
        /// Spreading exponent k.
        spreading_k: f64,
        /// Carrier frequency, kHz.
        carrier_khz: f64,
        /// Noise spectral density level NL, dB re 1 µPa²/Hz.
        noise_level_db: f64,
        /// Receiver bandwidth B, Hz.
        bandwidth_hz: f64,
    },
}

impl CommsParams {
    /// The paper's channel: instant and lossless.
    pub fn is_ideal(&self) -> bool {
        matches!(self, CommsParams::Ideal)
    }

    /// Range checks against the control sample `ts_s`; `field` prefixes the reported location
    /// (e.g. `comms`).
    pub fn validate(&self, field: &str, ts_s: f64) -> Result<(), SimError> {
        match self {
            CommsParams::Ideal => Ok(()),
            CommsParams::Acoustic(a) => {
                a.resolve(field)?;
                a.protocol(field, ts_s).map(|_| ())
            }
        }
    }
}

/// `x` must be finite and inside `[lo, hi]`; the message names the range and the unit.
fn check_range(field: String, x: f64, lo: f64, hi: f64, unit: &str) -> Result<(), SimError> {
    if x.is_finite() && x >= lo && x <= hi {
        Ok(())
    } else {
        Err(SimError::invalid(
            field,
            format!("must be between {lo} and {hi}{unit}, got {x}"),
        ))
    }
}

/// `x` must be finite, above 0 and at most `hi`.
fn check_positive(field: String, x: f64, hi: f64, unit: &str) -> Result<(), SimError> {
    if x.is_finite() && x > 0.0 && x <= hi {
        Ok(())
    } else {
        Err(SimError::invalid(
            field,
            format!("must be above 0 and at most {hi}{unit}, got {x}"),
        ))
    }
}

fn check_probability(field: String, p: f64) -> Result<(), SimError> {
    check_range(field, p, 0.0, 1.0, "")
}

impl AcousticParams {
    /// Applies the preset and the defaults and checks every value; `field` prefixes the
    /// reported location.
    pub fn resolve(&self, field: &str) -> Result<ResolvedAcoustic, SimError> {
        let f = |name: &str| format!("{field}.{name}");
        let preset = match &self.preset {
            None => None,
            Some(name) => Some(modem_preset(name).ok_or_else(|| {
                SimError::invalid(
                    f("preset"),
                    format!(
                        "unknown modem preset \"{name}\", expected one of {}",
                        MODEM_PRESETS.join(", ")
                    ),
                )
            })?),
        };
        let (lo, hi) = SOUND_SPEED_RANGE_M_S;
        check_range(f("sound_speed_m_s"), self.sound_speed_m_s, lo, hi, " m/s")?;
        let bit_rate_bps = self
            .bit_rate_bps
            .or(preset.map(|p| p.bit_rate_bps))
            .ok_or_else(|| {
                SimError::invalid(
                    f("bit_rate_bps"),
                    "required (bit/s) unless a preset sets it",
                )
            })?;
        // At least 1 bit/s: below it a packet outlasts any run and the figures lose meaning.
        check_range(
            f("bit_rate_bps"),
            bit_rate_bps,
            1.0,
            MAX_BIT_RATE_BPS,
            " bit/s",
        )?;
        let packet_bytes = self.packet_bytes.unwrap_or(STATE_MESSAGE_BYTES);
        if packet_bytes == 0 || packet_bytes > MAX_PACKET_BYTES {
            return Err(SimError::invalid(
                f("packet_bytes"),
                format!("must be between 1 and {MAX_PACKET_BYTES} bytes, got {packet_bytes}"),
            ));
        }
        if let Some(r) = self.interference_range_m {
            check_positive(f("interference_range_m"), r, 1.0e6, " m")?;
        }
        let error = match &self.error {
            Some(e) => resolve_error(&f("error"), e, preset)?,
            None => match preset.and_then(|p| p.rated_range_m) {
                Some(max_m) => ResolvedError::Range {
                    certain_m: PRESET_CERTAIN_FRACTION * max_m,
                    max_m,
                    steepness: default_steepness(),
                },
                None => {
                    return Err(SimError::invalid(
                        f("error"),
                        "required: an error model {\"model\": \"range\", ...} or {\"model\": \"snr\", ...} (only a preset with a rated range supplies one)",
                    ));
                }
            },
        };
        if let Some(b) = &self.burst {
            let g = |name: &str| format!("{field}.burst.{name}");
            check_probability(g("p_good_to_bad"), b.p_good_to_bad)?;
            check_probability(g("p_bad_to_good"), b.p_bad_to_good)?;
            check_probability(g("loss_good"), b.loss_good)?;
            check_probability(g("loss_bad"), b.loss_bad)?;
            if b.p_good_to_bad + b.p_bad_to_good == 0.0 {
                return Err(SimError::invalid(
                    g("p_bad_to_good"),
                    "p_good_to_bad and p_bad_to_good cannot both be 0 (the chain would never mix)",
                ));
            }
        }
        Ok(ResolvedAcoustic {
            sound_speed_m_s: self.sound_speed_m_s,
            bit_rate_bps,
            packet_bytes,
            half_duplex: self.half_duplex,
            interference_range_m: self.interference_range_m,
            error,
            burst: self.burst.clone(),
        })
    }
}

/// Longest `stale_s` and message interval accepted, s.
pub const MAX_PROTOCOL_S: f64 = 3600.0;

/// How the vehicles use the acoustic channel, checked: the message schedule, link timeout,
/// prediction and Prim's link weight.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// When nodes send.
    pub messages: MessageSchedule,
    /// Link timeout, s.
    pub stale_s: f64,
    /// How a child carries its parent's message over its age.
    pub predict: Prediction,
    /// Prim's edge weight.
    pub link_weight: LinkWeight,
}

impl MessageSchedule {
    /// The frame of the TDMA slots, s, if the nodes take turns.
    pub fn tdma_frame_s(&self) -> Option<f64> {
        match self {
            MessageSchedule::Periodic(p) => p.tdma.then_some(p.period_s),
            MessageSchedule::Event(e) => e.tdma.then_some(e.min_interval_s),
        }
    }

    /// The shortest a node can go between two messages, s.
    pub fn shortest_interval_s(&self) -> f64 {
        match self {
            MessageSchedule::Periodic(p) => p.period_s,
            MessageSchedule::Event(e) => e.min_interval_s,
        }
    }

    /// The longest a node can go between two messages, s.
    pub fn longest_interval_s(&self) -> f64 {
        match self {
            MessageSchedule::Periodic(p) => p.period_s,
            MessageSchedule::Event(e) => e.max_interval_s,
        }
    }
}

impl AcousticParams {
    /// The protocol's values, checked against the control sample `ts_s`; `field` prefixes the
    /// reported location.
    pub fn protocol(&self, field: &str, ts_s: f64) -> Result<Protocol, SimError> {
        let f = |name: &str| format!("{field}.{name}");
        match &self.messages {
            MessageSchedule::Periodic(p) => {
                check_range(
                    f("messages.period_s"),
                    p.period_s,
                    ts_s,
                    MAX_PROTOCOL_S,
                    " s (at least the control sample ts_s)",
                )?;
            }
            MessageSchedule::Event(e) => {
                check_range(f("messages.threshold"), e.threshold, 0.0, 10.0, "")?;
                check_range(
                    f("messages.floor_rate"),
                    e.floor_rate,
                    0.0,
                    100.0,
                    " m/s and rad/s",
                )?;
                check_range(
                    f("messages.floor_pose"),
                    e.floor_pose,
                    0.0,
                    1.0e4,
                    " m and rad",
                )?;
                check_range(
                    f("messages.min_interval_s"),
                    e.min_interval_s,
                    ts_s,
                    MAX_PROTOCOL_S,
                    " s (at least the control sample ts_s)",
                )?;
                if !(e.max_interval_s.is_finite()
                    && e.max_interval_s >= e.min_interval_s
                    && e.max_interval_s <= MAX_PROTOCOL_S)
                {
                    return Err(SimError::invalid(
                        f("messages.max_interval_s"),
                        format!(
                            "must be between min_interval_s ({} s) and {MAX_PROTOCOL_S} s, got {}",
                            e.min_interval_s, e.max_interval_s
                        ),
                    ));
                }
            }
        }
        let longest = self.messages.longest_interval_s();
        if !(self.stale_s.is_finite() && self.stale_s > longest && self.stale_s <= MAX_PROTOCOL_S) {
            return Err(SimError::invalid(
                f("stale_s"),
                format!(
                    "must be above the longest time between two messages ({longest} s, or every link would time out between them) and at most {MAX_PROTOCOL_S} s, got {}",
                    self.stale_s
                ),
            ));
        }
        Ok(Protocol {
            messages: self.messages.clone(),
            stale_s: self.stale_s,
            predict: self.predict,
            link_weight: self.link_weight,
        })
    }
}

fn resolve_error(
    field: &str,
    e: &ErrorModel,
    preset: Option<ModemPreset>,
) -> Result<ResolvedError, SimError> {
    let f = |name: &str| format!("{field}.{name}");
    match e {
        ErrorModel::Range(r) => {
            check_range(f("certain_m"), r.certain_m, 0.0, 1.0e6, " m")?;
            check_positive(f("max_m"), r.max_m, 1.0e6, " m")?;
            if r.max_m <= r.certain_m {
                return Err(SimError::invalid(
                    f("max_m"),
                    format!(
                        "must be above certain_m ({} m), got {}",
                        r.certain_m, r.max_m
                    ),
                ));
            }
            check_positive(f("steepness"), r.steepness, 100.0, "")?;
            Ok(ResolvedError::Range {
                certain_m: r.certain_m,
                max_m: r.max_m,
                steepness: r.steepness,
            })
        }
        ErrorModel::Snr(s) => {
            check_range(
                f("source_level_db"),
                s.source_level_db,
                100.0,
                250.0,
                " dB re 1 µPa at 1 m",
            )?;
            check_range(f("spreading_k"), s.spreading_k, 1.0, 2.0, "")?;
            let carrier_khz = s
                .carrier_khz
                .or(preset.and_then(|p| p.carrier_khz))
                .ok_or_else(|| {
                    SimError::invalid(f("carrier_khz"), "required (kHz) unless the preset sets it")
                })?;
            check_range(f("carrier_khz"), carrier_khz, 0.1, 100.0, " kHz")?;
            check_range(
                f("noise_level_db"),
                s.noise_level_db,
                0.0,
                150.0,
                " dB re 1 µPa²/Hz",
            )?;
            let bandwidth_hz = s
                .bandwidth_hz
                .or(preset.and_then(|p| p.bandwidth_hz))
                .ok_or_else(|| {
                    SimError::invalid(f("bandwidth_hz"), "required (Hz) unless the preset sets it")
                })?;
            check_positive(f("bandwidth_hz"), bandwidth_hz, 1.0e6, " Hz")?;
            Ok(ResolvedError::Snr {
                source_level_db: s.source_level_db,
                spreading_k: s.spreading_k,
                carrier_khz,
                noise_level_db: s.noise_level_db,
                bandwidth_hz,
            })
        }
    }
}

//! The channel as a deterministic discrete-event model: `send` puts one transmission on the
//! water and queues a reception per addressee; `deliveries_until(t)` resolves, in time
//! order, every reception that ends by `t` (half duplex and collisions can only be known
//! once every transmission that could overlap it has been sent). Each directed link draws
//! from its own seeded stream, three uniforms per packet whatever happens to it, so adding
//! a vehicle or a collision elsewhere never shifts another link's draws.

use std::collections::BTreeMap;

use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::core::error::SimError;
use crate::core::rng::{self, SimRng};

use super::message::STATE_MESSAGE_BYTES;
use super::params::{CommsParams, ResolvedAcoustic, ResolvedError};
use super::physics;

/// Bit 63 marks a link stream: vehicle streams and [`rng::CURRENT_STREAM`] never have it
/// alone with bit 62 clear (see [`link_stream`]).
pub const LINK_STREAM_FLAG: u64 = 1 << 63;

/// Highest vehicle id the acoustic channel takes (31 bits, so two ids fit a stream id).
pub const MAX_NODE_ID: u32 = (1 << 31) - 1;

/// The RNG stream of the directed link `from → to`: `2⁶³ + from · 2³¹ + to`, for ids up to
/// [`MAX_NODE_ID`]. These lie in `[2⁶³, 2⁶³ + 2⁶² − 1]`: above every vehicle index and below
/// [`rng::CURRENT_STREAM`] (`2⁶⁴ − 1`), and one link per id.
pub fn link_stream(from: u32, to: u32) -> Option<u64> {
    (from <= MAX_NODE_ID && to <= MAX_NODE_ID)
        .then(|| LINK_STREAM_FLAG | (u64::from(from) << 31) | u64::from(to))
}

/// Why a packet did not arrive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DropReason {
    /// Beyond the `range` model's `max_m`.
    Range,
    /// The receiver was transmitting during the reception.
    HalfDuplex,
    /// Another sender's signal overlapped it at the receiver.
    Collision,
    /// The link's Gilbert–Elliott chain lost it.
    Burst,
    /// The error model's packet error draw.
    BitErrors,
    /// The sender was still transmitting its previous packet; nothing was sent.
    Busy,
}

impl DropReason {
    /// The snake_case name.
    pub fn as_str(self) -> &'static str {
        match self {
            DropReason::Range => "range",
            DropReason::HalfDuplex => "half_duplex",
            DropReason::Collision => "collision",
            DropReason::Burst => "burst",
            DropReason::BitErrors => "bit_errors",
            DropReason::Busy => "busy",
        }
    }
}

/// Packets lost on a link, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropCounts {
    /// Beyond range.
    pub range: u64,
    /// Receiver transmitting.
    pub half_duplex: u64,
    /// Overlapping receptions.
    pub collision: u64,
    /// Bursty loss.
    pub burst: u64,
    /// Bit errors.
    pub bit_errors: u64,
    /// Sender busy.
    pub busy: u64,
}

impl DropCounts {
    fn add(&mut self, reason: DropReason) {
        match reason {
            DropReason::Range => self.range += 1,
            DropReason::HalfDuplex => self.half_duplex += 1,
            DropReason::Collision => self.collision += 1,
            DropReason::Burst => self.burst += 1,
            DropReason::BitErrors => self.bit_errors += 1,
            DropReason::Busy => self.busy += 1,
        }
    }

    /// Adds `other`'s counts to these.
    pub fn merge(&mut self, other: &DropCounts) {
        self.range += other.range;
        self.half_duplex += other.half_duplex;
        self.collision += other.collision;
        self.burst += other.burst;
        self.bit_errors += other.bit_errors;
        self.busy += other.busy;
    }

    /// Every packet lost, whatever the reason.
    pub fn total(&self) -> u64 {
        self.range + self.half_duplex + self.collision + self.burst + self.bit_errors + self.busy
    }
}

/// One directed link's record: `sent = delivered + dropped.total() + in flight`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkStats {
    /// Packets offered to the link (including those refused because the sender was busy).
    pub sent: u64,
    /// Packets received.
    pub delivered: u64,
    /// Packets lost, by reason.
    pub dropped: DropCounts,
    delays_s: Vec<f64>,
    /// Every `stride`-th delivered delay is kept (1 until [`DELAY_SAMPLE_CAP`] is reached).
    stride: u64,
    max_delay_s: f64,
}

/// Delays a link keeps for its percentiles: beyond it every other one is dropped and the
/// stride between kept delays doubles, so the sample stays uniform over the run and a long
/// session's memory stays bounded (the largest delay is tracked exactly).
pub const DELAY_SAMPLE_CAP: usize = 4096;

impl LinkStats {
    /// Delays of the delivered packets, s, in delivery order (every one up to
    /// [`DELAY_SAMPLE_CAP`], then a uniform subsample).
    pub fn delays_s(&self) -> &[f64] {
        &self.delays_s
    }

    fn record_delay(&mut self, delay_s: f64) {
        self.max_delay_s = self.max_delay_s.max(delay_s);
        let stride = self.stride.max(1);
        if self.delivered.is_multiple_of(stride) {
            if self.delays_s.len() == DELAY_SAMPLE_CAP {
                let mut k = 0;
                self.delays_s.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride = stride * 2;
                if !self.delivered.is_multiple_of(self.stride) {
                    return;
                }
            }
            self.delays_s.push(delay_s);
        }
    }

    /// The `p`-th percentile (nearest rank, `p` in (0, 100]) of the delivered delays, s.
    pub fn delay_percentile_s(&self, p: f64) -> Option<f64> {
        if self.delays_s.is_empty() || !(p > 0.0 && p <= 100.0) {
            return None;
        }
        let mut sorted = self.delays_s.clone();
        sorted.sort_by(f64::total_cmp);
        let rank = (p / 100.0 * sorted.len() as f64).ceil() as usize;
        Some(sorted[rank.clamp(1, sorted.len()) - 1])
    }
}

/// One node's transmitter record.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeStats {
    /// Transmissions put on the water.
    pub transmissions: u64,
    /// Sends refused because the previous transmission had not ended.
    pub busy_refusals: u64,
    /// Total time spent transmitting, s (the current transmission counted whole).
    pub transmit_s: f64,
    /// End of the current (or last) transmission, s.
    pub busy_until: f64,
    own: Vec<(f64, f64)>,
}

impl NodeStats {
    /// Fraction of `[0, until]` this node spent transmitting.
    pub fn occupancy(&self, until: f64) -> f64 {
        if until <= 0.0 {
            return 0.0;
        }
        let overhang = (self.busy_until - until).max(0.0);
        ((self.transmit_s - overhang) / until).clamp(0.0, 1.0)
    }
}

/// A link's figures for a summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkSummary {
    /// Sender id.
    pub from: u32,
    /// Receiver id.
    pub to: u32,
    /// Packets offered.
    pub sent: u64,
    /// Packets received.
    pub delivered: u64,
    /// Packets lost, by reason.
    pub dropped: DropCounts,
    /// Median delay, s.
    pub delay_p50_s: Option<f64>,
    /// 95th-percentile delay, s.
    pub delay_p95_s: Option<f64>,
    /// Largest delay, s.
    pub delay_max_s: Option<f64>,
}

/// A node's figures for a summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeSummary {
    /// Vehicle id.
    pub id: u32,
    /// Transmissions.
    pub transmissions: u64,
    /// Sends refused while busy.
    pub busy_refusals: u64,
    /// Fraction of the run spent transmitting.
    pub occupancy: f64,
}

/// What became of a `send`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SendReport {
    /// On the water until this time, s.
    Transmitted {
        /// End of the transmission, s.
        until: f64,
    },
    /// Refused: the sender transmits until this time, s.
    Busy {
        /// End of the transmission in progress, s.
        until: f64,
    },
}

/// A resolved reception: delivered, or lost and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Delivery<M> {
    /// Sender id.
    pub from: u32,
    /// Receiver id.
    pub to: u32,
    /// Start of the transmission, s.
    pub sent_at: f64,
    /// End of the reception, s: `sent_at + (d / c + 8 L / R)`.
    pub at: f64,
    /// Packet size, bytes.
    pub bytes: u32,
    /// Sender–receiver distance at `sent_at`, m (`None` on the ideal channel without positions).
    pub distance_m: Option<f64>,
    /// `None` when delivered.
    pub lost: Option<DropReason>,
    /// What the sender sent.
    pub message: M,
}

impl<M> Delivery<M> {
    /// The packet arrived.
    pub fn is_delivered(&self) -> bool {
        self.lost.is_none()
    }
}

#[derive(Debug, Clone)]
enum Model {
    Ideal,
    Acoustic(ResolvedAcoustic),
}

#[derive(Debug, Clone)]
struct LinkState {
    rng: SimRng,
    /// Gilbert–Elliott state (`true` = bad); `None` before the first packet.
    bad: Option<bool>,
    stats: LinkStats,
}

#[derive(Debug, Clone)]
struct InFlight<M> {
    from: u32,
    to: u32,
    sent_at: f64,
    /// Start of the reception at the receiver, s.
    start: f64,
    at: f64,
    delay_s: f64,
    bytes: u32,
    distance_m: Option<f64>,
    /// The loss drawn at send time (range, burst or bit errors), before collisions.
    drawn: Option<DropReason>,
    message: M,
}

/// A signal present at a receiver: its sender and when it starts and ends there.
#[derive(Debug, Clone, Copy)]
struct Heard {
    sender: u32,
    start: f64,
    end: f64,
}

/// The communication channel between the vehicles of one run; `M` is the message carried.
#[derive(Debug, Clone)]
pub struct Channel<M> {
    model: Model,
    seed: u64,
    links: BTreeMap<(u32, u32), LinkState>,
    nodes: BTreeMap<u32, NodeStats>,
    /// Keyed by (end time's bits, send order): non-negative f64 bits sort as the numbers.
    in_flight: BTreeMap<(u64, u64), InFlight<M>>,
    heard: BTreeMap<u32, Vec<Heard>>,
    next_seq: u64,
    polled_until: f64,
    ready: Vec<Delivery<M>>,
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    (dx * dx + dy * dy + dz * dz).sqrt()
}

fn position_of(positions: &[(u32, [f64; 3])], id: u32) -> Option<&[f64; 3]> {
    positions.iter().find(|(n, _)| *n == id).map(|(_, p)| p)
}

impl<M: Clone> Channel<M> {
    /// A channel for `params`, its link streams drawn from `seed` (the scenario's seed).
    pub fn new(params: &CommsParams, seed: u64) -> Result<Self, SimError> {
        let model = match params {
            CommsParams::Ideal => Model::Ideal,
            CommsParams::Acoustic(a) => Model::Acoustic(a.resolve("comms")?),
        };
        Ok(Channel {
            model,
            seed,
            links: BTreeMap::new(),
            nodes: BTreeMap::new(),
            in_flight: BTreeMap::new(),
            heard: BTreeMap::new(),
            next_seq: 0,
            polled_until: 0.0,
            ready: Vec::new(),
        })
    }

    /// Bytes of one state message on this channel.
    pub fn packet_bytes(&self) -> u32 {
        match &self.model {
            Model::Ideal => STATE_MESSAGE_BYTES,
            Model::Acoustic(a) => a.packet_bytes,
        }
    }

    /// The acoustic values in use (`None` for the ideal channel).
    pub fn acoustic(&self) -> Option<&ResolvedAcoustic> {
        match &self.model {
            Model::Ideal => None,
            Model::Acoustic(a) => Some(a),
        }
    }

    /// The model's packet error probability for `bytes` over `distance_m` (0 when ideal).
    pub fn packet_error_probability(&self, distance_m: f64, bytes: u32) -> f64 {
        match &self.model {
            Model::Ideal => 0.0,
            Model::Acoustic(a) => {
                physics::packet_error_probability(&a.error, distance_m, bytes, a.bit_rate_bps)
            }
        }
    }

    /// End of `node`'s current transmission, s (0 if it never sent).
    pub fn busy_until(&self, node: u32) -> f64 {
        self.nodes.get(&node).map_or(0.0, |n| n.busy_until)
    }

    /// The record of the link `from → to`, if it ever carried a packet.
    pub fn link_stats(&self, from: u32, to: u32) -> Option<&LinkStats> {
        self.links.get(&(from, to)).map(|l| &l.stats)
    }

    /// Every link's record, by (from, to).
    pub fn links(&self) -> impl Iterator<Item = ((u32, u32), &LinkStats)> + '_ {
        self.links.iter().map(|(k, l)| (*k, &l.stats))
    }

    /// The transmitter record of `node`, if it ever sent.
    pub fn node_stats(&self, node: u32) -> Option<&NodeStats> {
        self.nodes.get(&node)
    }

    /// Receptions queued and not yet resolved.
    pub fn in_flight(&self) -> usize {
        self.in_flight.len()
    }

    /// Every link's figures, by (from, to).
    pub fn link_summaries(&self) -> Vec<LinkSummary> {
        self.links
            .iter()
            .map(|(&(from, to), l)| LinkSummary {
                from,
                to,
                sent: l.stats.sent,
                delivered: l.stats.delivered,
                dropped: l.stats.dropped,
                delay_p50_s: l.stats.delay_percentile_s(50.0),
                delay_p95_s: l.stats.delay_percentile_s(95.0),
                delay_max_s: (l.stats.delivered > 0).then_some(l.stats.max_delay_s),
            })
            .collect()
    }

    /// Every sender's figures over `[0, until]`, by id.
    pub fn node_summaries(&self, until: f64) -> Vec<NodeSummary> {
        self.nodes
            .iter()
            .map(|(&id, n)| NodeSummary {
                id,
                transmissions: n.transmissions,
                busy_refusals: n.busy_refusals,
                occupancy: n.occupancy(until),
            })
            .collect()
    }

    fn link(&mut self, from: u32, to: u32) -> &mut LinkState {
        let seed = self.seed;
        self.links.entry((from, to)).or_insert_with(|| LinkState {
            // Ideal links never draw; acoustic ids were checked against MAX_NODE_ID.
            rng: rng::stream(seed, link_stream(from, to).unwrap_or(LINK_STREAM_FLAG)),
            bad: None,
            stats: LinkStats::default(),
        })
    }

    /// Sends `message` (`bytes` long) from `from` at time `t`, s, to every id in `to`, as one
    /// broadcast transmission. `positions` holds every vehicle whose modem is on (id, NED
    /// position in m); senders in it interfere at receivers in it. `t` must not be earlier
    /// than the last `deliveries_until`.
    pub fn send(
        &mut self,
        t: f64,
        from: u32,
        positions: &[(u32, [f64; 3])],
        to: &[u32],
        bytes: u32,
        message: M,
    ) -> Result<SendReport, SimError> {
        if !(t.is_finite() && t >= self.polled_until) {
            return Err(SimError::invalid(
                "t",
                format!(
                    "a send at {t} s comes before the deliveries already taken up to {} s",
                    self.polled_until
                ),
            ));
        }
        if to.contains(&from) {
            return Err(SimError::invalid(
                "to",
                format!("vehicle {from} cannot send to itself"),
            ));
        }
        if bytes == 0 {
            return Err(SimError::invalid("bytes", "a packet has at least 1 byte"));
        }
        let acoustic = match &self.model {
            Model::Ideal => None,
            Model::Acoustic(a) => Some(a.clone()),
        };
        let Some(a) = acoustic else {
            for &r in to {
                let seq = self.next_seq;
                self.next_seq += 1;
                let distance_m = position_of(positions, from)
                    .zip(position_of(positions, r))
                    .map(|(p, q)| distance(p, q));
                self.link(from, r).stats.sent += 1;
                self.in_flight.insert(
                    (t.to_bits(), seq),
                    InFlight {
                        from,
                        to: r,
                        sent_at: t,
                        start: t,
                        at: t,
                        delay_s: 0.0,
                        bytes,
                        distance_m,
                        drawn: None,
                        message: message.clone(),
                    },
                );
            }
            return Ok(SendReport::Transmitted { until: t });
        };
        for &id in std::iter::once(&from).chain(to) {
            if id > MAX_NODE_ID {
                return Err(SimError::invalid(
                    "to",
                    format!("vehicle id {id}: the acoustic channel takes ids up to {MAX_NODE_ID}"),
                ));
            }
        }
        let sender_at = *position_of(positions, from).ok_or_else(|| {
            SimError::invalid("positions", format!("no position for sender {from}"))
        })?;
        let mut targets = Vec::with_capacity(to.len());
        for &r in to {
            let p = position_of(positions, r).ok_or_else(|| {
                SimError::invalid("positions", format!("no position for receiver {r}"))
            })?;
            targets.push((r, distance(&sender_at, p)));
        }

        let node = self.nodes.entry(from).or_default();
        if t < node.busy_until {
            let until = node.busy_until;
            node.busy_refusals += 1;
            for &r in to {
                let link = self.link(from, r);
                link.stats.sent += 1;
                link.stats.dropped.add(DropReason::Busy);
            }
            return Ok(SendReport::Busy { until });
        }
        let tx = physics::transmit_s(bytes, a.bit_rate_bps);
        let c = a.sound_speed_m_s;
        node.busy_until = t + tx;
        node.transmissions += 1;
        node.transmit_s += tx;
        node.own.push((t, t + tx));
        let until = node.busy_until;

        for (n, p) in positions {
            if *n == from {
                continue;
            }
            let d = distance(&sender_at, p);
            if a.interference_range_m.is_none_or(|range| d <= range) {
                self.heard.entry(*n).or_default().push(Heard {
                    sender: from,
                    start: t + d / c,
                    end: t + physics::delay_s(d, c, bytes, a.bit_rate_bps),
                });
            }
        }

        for (r, d) in targets {
            let seq = self.next_seq;
            self.next_seq += 1;
            let delay_s = physics::delay_s(d, c, bytes, a.bit_rate_bps);
            let per = physics::packet_error_probability(&a.error, d, bytes, a.bit_rate_bps);
            let link = self.link(from, r);
            link.stats.sent += 1;
            // Three draws per packet, always, so one packet's fate never shifts the next's.
            let u_error: f64 = link.rng.random();
            let u_state: f64 = link.rng.random();
            let u_burst: f64 = link.rng.random();
            let beyond = matches!(a.error, ResolvedError::Range { max_m, .. } if d >= max_m);
            let burst_lost = a.burst.as_ref().is_some_and(|b| {
                let bad = match link.bad {
                    None => u_state < physics::burst_stationary_bad(b),
                    Some(true) => u_state >= b.p_bad_to_good,
                    Some(false) => u_state < b.p_good_to_bad,
                };
                link.bad = Some(bad);
                u_burst < if bad { b.loss_bad } else { b.loss_good }
            });
            let drawn = if beyond {
                Some(DropReason::Range)
            } else if burst_lost {
                Some(DropReason::Burst)
            } else if u_error < per {
                Some(DropReason::BitErrors)
            } else {
                None
            };
            let at = t + delay_s;
            self.in_flight.insert(
                (at.to_bits(), seq),
                InFlight {
                    from,
                    to: r,
                    sent_at: t,
                    start: t + d / c,
                    at,
                    delay_s,
                    bytes,
                    distance_m: Some(d),
                    drawn,
                    message: message.clone(),
                },
            );
        }
        Ok(SendReport::Transmitted { until })
    }

    /// Resolves every reception that ends by `t`, s, in order of its end (ties: send order),
    /// delivered or lost; later sends must not be earlier than `t`.
    pub fn deliveries_until(&mut self, t: f64) -> std::vec::Drain<'_, Delivery<M>> {
        self.ready.clear();
        if t > self.polled_until {
            self.polled_until = t;
        }
        let horizon = self.polled_until;
        let (half_duplex, acoustic) = match &self.model {
            Model::Ideal => (false, false),
            Model::Acoustic(a) => (a.half_duplex, true),
        };
        while let Some(entry) = self.in_flight.first_entry() {
            if entry.get().at > horizon {
                break;
            }
            let p = entry.remove();
            let lost = if !acoustic || p.drawn == Some(DropReason::Range) {
                p.drawn
            } else if half_duplex
                && self.nodes.get(&p.to).is_some_and(|n| {
                    n.own
                        .iter()
                        .any(|&(start, end)| start < p.at && end > p.start)
                })
            {
                Some(DropReason::HalfDuplex)
            } else if self.heard.get(&p.to).is_some_and(|h| {
                h.iter()
                    .any(|e| e.sender != p.from && e.start < p.at && e.end > p.start)
            }) {
                Some(DropReason::Collision)
            } else {
                p.drawn
            };
            // `send` made the link before queueing the packet.
            if let Some(link) = self.links.get_mut(&(p.from, p.to)) {
                match lost {
                    None => {
                        link.stats.record_delay(p.delay_s);
                        link.stats.delivered += 1;
                    }
                    Some(reason) => link.stats.dropped.add(reason),
                }
            }
            self.ready.push(Delivery {
                from: p.from,
                to: p.to,
                sent_at: p.sent_at,
                at: p.at,
                bytes: p.bytes,
                distance_m: p.distance_m,
                lost,
                message: p.message,
            });
        }
        // A signal that ended by the earliest start still to be judged (or by now, for
        // packets not yet sent) cannot overlap anything again.
        let oldest = self
            .in_flight
            .values()
            .map(|p| p.start)
            .fold(horizon, f64::min);
        for h in self.heard.values_mut() {
            h.retain(|e| e.end > oldest);
        }
        for n in self.nodes.values_mut() {
            n.own.retain(|&(_, end)| end > oldest);
        }
        self.ready.drain(..)
    }
}

//! The acoustic channel in the run (issue 16; docs/comms.md): each node (the leader, then the
//! followers) broadcasts its state message at the scenario's instants, a child controls
//! against the newest message from its parent (held, or predicted over its age), and a link
//! that carried no packet either way for `stale_s` is lost, which rebuilds the tree over the
//! links still up. Absent on the ideal channel, where the engine reads the parent's state
//! directly, as the paper does, and runs bit for bit as before the channel existed.
//!
//! Order within a sample: events, commands, deliveries up to `t`, link checks (and the
//! rebuild they cause), control, then the sends of the nodes due at `t` (carrying the
//! acceleration estimate control has just computed).

use std::collections::{BTreeMap, VecDeque};

use serde::{Deserialize, Serialize};

use super::{Follower, LinkDirection, LinkReport, ReconfigurationCause, Simulation};
use crate::core::comms::{
    Channel, CommsParams, DropCounts, DropReason, LinkSummary, LinkWeight, MessageSchedule,
    NodeSummary, Prediction, Protocol,
};
use crate::core::error::SimError;
use crate::core::formation::{self, LEADER, Tree};
use crate::core::graph::prim::prim_matrix;
use crate::core::math::Vector6;

/// Weight of the newest packet in a link's delivery ratio (an exponential average over
/// packets, gaps in the sender's sequence numbers counting as losses): about the last ten
/// packets (docs/deviations.md).
pub const DELIVERY_RATIO_SMOOTHING: f64 = 0.1;

/// Resolved packets a run keeps for its packet log (about 10 MB), the newest.
pub const PACKET_LOG_CAP: usize = 200_000;

/// One state message: what a child needs of its parent for its formation error (eq. 15-16).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StateMessage {
    seq: u64,
    sent_at: f64,
    eta: Vector6,
    eta_dot: Vector6,
    accel: Vector6,
    slot: [f64; 3],
}

impl StateMessage {
    /// What a receiver makes of it at `t`: `(η, η̇, η̈)` carried over its age as `predict` says.
    fn at(&self, t: f64, predict: Prediction) -> (Vector6, Vector6, Vector6) {
        let a = t - self.sent_at;
        match predict {
            Prediction::None => (self.eta, self.eta_dot, self.accel),
            Prediction::Velocity => (self.eta + self.eta_dot * a, self.eta_dot, self.accel),
            Prediction::Acceleration => (
                self.eta + self.eta_dot * a + self.accel * (0.5 * a * a),
                self.eta_dot + self.accel * a,
                self.accel,
            ),
        }
    }
}

/// What one node knows of another from the packets it received.
#[derive(Debug, Clone, Copy)]
struct View {
    /// The newest message (by sequence number).
    message: StateMessage,
    /// When a packet last arrived, s (0 at the start: the deployment's briefing).
    heard_at: f64,
    /// Delivery ratio measured from sequence-number gaps.
    ratio: f64,
}

/// One packet's fate, as a run that keeps them (`--out`'s `comms.csv`) lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PacketRecord {
    /// Sender id (0 = leader).
    pub from: u32,
    /// Receiver id.
    pub to: u32,
    /// Start of the transmission, s.
    pub sent_at: f64,
    /// End of the reception, s.
    pub at: f64,
    /// Distance at the send, m.
    pub distance_m: f64,
    /// `None` when delivered, else why it was lost.
    pub lost: Option<DropReason>,
}

/// One undirected link as the nodes see it now.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkView {
    /// The lower id of the two.
    pub a: u32,
    /// The higher id.
    pub b: u32,
    /// Both ends heard each other within `stale_s`.
    pub up: bool,
    /// Time since the older of the two directions last carried a packet, s.
    pub age_s: f64,
    /// The lower of the two directions' delivery ratios.
    pub delivery_ratio: f64,
}

/// The channel's state at a sample: the links among the nodes whose modems are on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommsState {
    /// Packets on the water or in flight.
    pub in_flight: u64,
    /// Every pair of nodes with both modems on, by (a, b).
    pub links: Vec<LinkView>,
}

/// What the channel carried and cost over the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommsSummary {
    /// `acoustic`.
    pub model: String,
    /// Bytes of one state message.
    pub packet_bytes: u32,
    /// Time one packet occupies the sender, s (8 L / R).
    pub transmit_s: f64,
    /// Packets offered over every link (one broadcast counts once per addressee).
    pub sent: u64,
    /// Packets received.
    pub delivered: u64,
    /// Packets lost, by reason.
    pub dropped: DropCounts,
    /// `delivered / (delivered + dropped)`.
    pub delivery_ratio: Option<f64>,
    /// Broadcasts put on the water, every node together.
    pub transmissions: u64,
    /// Mean fraction of the run a node spent transmitting.
    pub mean_occupancy: f64,
    /// Reconfigurations caused by a lost link.
    pub link_timeouts: u64,
    /// Reconfigurations caused by a link coming back.
    pub link_restores: u64,
    /// Per follower: the age of the parent's message it controlled against.
    pub followers: Vec<FollowerComms>,
    /// Per directed link.
    pub links: Vec<LinkSummary>,
    /// Per sender.
    pub nodes: Vec<NodeSummary>,
}

/// One follower's view of its parent over the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowerComms {
    /// Follower id.
    pub id: u32,
    /// Mean age of the parent message used at a control instant, s.
    pub message_age_mean_s: Option<f64>,
    /// Largest such age, s.
    pub message_age_max_s: Option<f64>,
}

#[derive(Debug, Clone, Copy, Default)]
struct AgeStats {
    sum: f64,
    max: f64,
    n: u64,
}

/// The channel, what every node knows of every other, and the schedule of the sends.
pub(super) struct Comms {
    channel: Channel<StateMessage>,
    protocol: Protocol,
    packet_bytes: u32,
    /// Node ids: the leader, then the followers in scenario order (node `i + 1` is follower `i`).
    ids: Vec<u32>,
    /// `views[to * n + from]`, `n = ids.len()`.
    views: Vec<View>,
    /// Per node, the last message it sent (the event trigger compares against it).
    last_sent: Vec<StateMessage>,
    /// Per node, the sample of its first periodic send and the period, in samples.
    offsets: Vec<u64>,
    period_samples: u64,
    ages: Vec<AgeStats>,
    link_timeouts: u64,
    link_restores: u64,
    /// The newest resolved packets, at most [`PACKET_LOG_CAP`], and how many older ones
    /// made room.
    packets: VecDeque<PacketRecord>,
    packets_dropped: u64,
    /// Node index of each node id.
    node_of: BTreeMap<u32, usize>,
    /// Reused per sample, so a sample does not allocate: every node's message now, whether
    /// its modem is on, and its position, by node index; the positions and addressees of
    /// the nodes whose modems are on.
    messages: Vec<StateMessage>,
    modem_on: Vec<bool>,
    node_positions: Vec<[f64; 3]>,
    positions: Vec<(u32, [f64; 3])>,
    addressees: Vec<u32>,
}

/// Node index of follower index `i`.
fn node(i: usize) -> usize {
    i + 1
}

impl Comms {
    /// The run's channel, or `None` for the ideal one; every node starts knowing every
    /// other's initial state (sent at t = 0), and every link starts up.
    pub(super) fn new(
        params: &CommsParams,
        seed: u64,
        ts: f64,
        initial: &[(u32, StateMessage)],
    ) -> Result<Option<Comms>, SimError> {
        let CommsParams::Acoustic(acoustic) = params else {
            return Ok(None);
        };
        let protocol = acoustic.protocol("comms", ts)?;
        let channel = Channel::new(params, seed)?;
        let n = initial.len();
        let ids: Vec<u32> = initial.iter().map(|(id, _)| *id).collect();
        let mut views = Vec::with_capacity(n * n);
        for _to in 0..n {
            for (_, m) in initial {
                views.push(View {
                    message: *m,
                    heard_at: 0.0,
                    ratio: 1.0,
                });
            }
        }
        // The instants a node may send at: every `period` samples from its slot's offset.
        let messages = &protocol.messages;
        let (period_samples, offsets) = match (messages, messages.tdma_frame_s()) {
            (MessageSchedule::Event(_), None) => (1, vec![0; n]),
            (_, frame) => {
                let period = ((messages.shortest_interval_s() / ts).round() as u64).max(1);
                let offsets = (0..n as u64)
                    .map(|j| {
                        if frame.is_some() {
                            j * period / n as u64
                        } else {
                            0
                        }
                    })
                    .collect();
                (period, offsets)
            }
        };
        let node_of = ids.iter().enumerate().map(|(j, &id)| (id, j)).collect();
        Ok(Some(Comms {
            node_of,
            packet_bytes: channel.packet_bytes(),
            channel,
            protocol,
            ids,
            views,
            last_sent: initial.iter().map(|(_, m)| *m).collect(),
            offsets,
            period_samples,
            ages: vec![AgeStats::default(); n.saturating_sub(1)],
            link_timeouts: 0,
            link_restores: 0,
            packets: VecDeque::new(),
            packets_dropped: 0,
            messages: Vec::with_capacity(n),
            modem_on: Vec::with_capacity(n),
            node_positions: Vec::with_capacity(n),
            positions: Vec::with_capacity(n),
            addressees: Vec::with_capacity(n),
        }))
    }

    fn n(&self) -> usize {
        self.ids.len()
    }

    fn view(&self, to: usize, from: usize) -> &View {
        &self.views[to * self.n() + from]
    }

    /// Both ends of `a`–`b` heard each other within `stale_s` of `t`.
    fn up(&self, a: usize, b: usize, t: f64) -> bool {
        let stale = self.protocol.stale_s;
        t - self.view(b, a).heard_at <= stale && t - self.view(a, b).heard_at <= stale
    }

    /// Time since the older direction of `a`–`b` last carried a packet, s.
    fn age(&self, a: usize, b: usize, t: f64) -> f64 {
        t - self.view(b, a).heard_at.min(self.view(a, b).heard_at)
    }

    /// The ETX factor `1 / (r_ab · r_ba)` of `a`–`b` (1 under the distance weight).
    fn weight_factor(&self, a: usize, b: usize) -> f64 {
        match self.protocol.link_weight {
            LinkWeight::Distance => 1.0,
            LinkWeight::Etx => {
                let r = self.view(b, a).ratio * self.view(a, b).ratio;
                // A link is only up while packets cross it, so r > 0; the floor keeps the
                // weight finite for Prim's checks all the same.
                1.0 / r.max(1e-6)
            }
        }
    }

    /// The newest message follower node `child` holds from node `parent`, and its age at `t`.
    fn parent_message(&self, child: usize, parent: usize, t: f64) -> (&StateMessage, f64) {
        let m = &self.view(child, parent).message;
        (m, t - m.sent_at)
    }

    /// Takes every reception that ended by `t` into the receivers' views.
    fn receive(&mut self, t: f64) {
        let n = self.n();
        for d in self.channel.deliveries_until(t) {
            if self.packets.len() == PACKET_LOG_CAP {
                self.packets.pop_front();
                self.packets_dropped += 1;
            }
            self.packets.push_back(PacketRecord {
                from: d.from,
                to: d.to,
                sent_at: d.sent_at,
                at: d.at,
                distance_m: d.distance_m.unwrap_or(0.0),
                lost: d.lost,
            });
            let (Some(&from), Some(&to)) = (self.node_of.get(&d.from), self.node_of.get(&d.to))
            else {
                continue;
            };
            // A modem switched off while the packet was in flight hears nothing.
            if d.lost.is_some() || !self.modem_on[to] {
                continue;
            }
            let v = &mut self.views[to * n + from];
            let newer = d.message.seq.saturating_sub(v.message.seq);
            let a = DELIVERY_RATIO_SMOOTHING;
            // Packets of the sender's sequence that never arrived, then this one.
            for _ in 1..newer.min(64) {
                v.ratio *= 1.0 - a;
            }
            v.ratio = (1.0 - a) * v.ratio + a;
            if newer > 0 {
                v.message = d.message;
            }
            v.heard_at = v.heard_at.max(d.at);
        }
    }

    /// Whether node `j` sends at sample `k` (time `t`) carrying `now`.
    fn due(&self, j: usize, k: u64, t: f64, now: &StateMessage) -> bool {
        let instant =
            k >= self.offsets[j] && (k - self.offsets[j]).is_multiple_of(self.period_samples);
        match &self.protocol.messages {
            MessageSchedule::Periodic(_) => instant,
            MessageSchedule::Event(e) => {
                let last = &self.last_sent[j];
                let since = t - last.sent_at;
                let free = if e.tdma {
                    instant
                } else {
                    since + 1e-9 >= e.min_interval_s
                };
                if !free || self.channel.busy_until(self.ids[j]) > t {
                    return false;
                }
                if since + 1e-9 >= e.max_interval_s {
                    return true;
                }
                let (eta_hat, rate_hat, _) = last.at(t, self.protocol.predict);
                (now.eta_dot - rate_hat).norm() > e.threshold * now.eta_dot.norm() + e.floor_rate
                    || (now.eta - eta_hat).norm() > e.floor_pose
            }
        }
    }

    /// Takes every node's state at `t` into the per-sample buffers: the leader's reference
    /// `(η_d, η̇_d, η̈_d)`, then each follower's message, modem and position.
    fn take_nodes(&mut self, t: f64, leader: (Vector6, Vector6, Vector6), followers: &[Follower]) {
        let (eta_d, eta_d_dot, eta_d_ddot) = leader;
        self.messages.clear();
        self.messages
            .push(leader_message(t, eta_d, eta_d_dot, eta_d_ddot));
        self.messages
            .extend(followers.iter().map(|f| follower_message(f, t)));
        self.modem_on.clear();
        self.modem_on.push(true);
        self.modem_on.extend(followers.iter().map(|f| f.comm));
        self.node_positions.clear();
        self.node_positions.push([eta_d[0], eta_d[1], eta_d[2]]);
        self.node_positions.extend(
            followers
                .iter()
                .map(|f| [f.state.eta[0], f.state.eta[1], f.state.eta[2]]),
        );
    }

    /// Broadcasts the message of every node due at sample `k`, from the buffers
    /// [`Comms::take_nodes`] filled.
    fn transmit(&mut self, k: u64, t: f64) -> Result<(), SimError> {
        self.positions.clear();
        for j in 0..self.n() {
            if self.modem_on[j] {
                self.positions.push((self.ids[j], self.node_positions[j]));
            }
        }
        for j in 0..self.n() {
            if !self.modem_on[j] || !self.due(j, k, t, &self.messages[j]) {
                continue;
            }
            let seq = self.last_sent[j].seq + 1;
            let m = StateMessage {
                seq,
                sent_at: t,
                ..self.messages[j]
            };
            self.addressees.clear();
            let from = self.ids[j];
            self.addressees.extend(
                self.positions
                    .iter()
                    .map(|(id, _)| *id)
                    .filter(|&id| id != from),
            );
            self.channel.send(
                t,
                from,
                &self.positions,
                &self.addressees,
                self.packet_bytes,
                m,
            )?;
            self.last_sent[j] = m;
        }
        Ok(())
    }

    fn report(&self, a: usize, b: usize, t: f64) -> LinkReport {
        let direction = |from: usize, to: usize| {
            let (f, r) = (self.ids[from], self.ids[to]);
            let stats = self.channel.link_stats(f, r);
            let (sent, delivered) = stats.map_or((0, 0), |s| (s.sent, s.delivered));
            let dropped = stats.map(|s| s.dropped).unwrap_or_default();
            let resolved = delivered + dropped.total();
            LinkDirection {
                from: f,
                to: r,
                silent_s: t - self.view(to, from).heard_at,
                sent,
                delivered,
                dropped,
                delivery_ratio: (resolved > 0).then(|| delivered as f64 / resolved as f64),
            }
        };
        LinkReport {
            from: self.ids[a],
            to: self.ids[b],
            age_s: self.age(a, b, t),
            measured_ratio: self.view(b, a).ratio.min(self.view(a, b).ratio),
            directions: [direction(a, b), direction(b, a)],
        }
    }
}

impl Simulation {
    /// The acoustic channel set up at t = 0 (`None` on the ideal channel).
    pub(super) fn start_comms(&mut self) -> Result<(), SimError> {
        let (eta_d, eta_d_dot, eta_d_ddot) = self.leader.evaluate(0.0);
        let initial: Vec<(u32, StateMessage)> =
            std::iter::once((LEADER, leader_message(0.0, eta_d, eta_d_dot, eta_d_ddot)))
                .chain(
                    self.followers
                        .iter()
                        .map(|f| (f.id, follower_message(f, 0.0))),
                )
                .collect();
        self.comms =
            Comms::new(&self.scenario.comms, self.scenario.seed, self.ts, &initial)?.map(Box::new);
        Ok(())
    }

    fn modems(&self) -> Vec<bool> {
        std::iter::once(true)
            .chain(self.followers.iter().map(|f| f.comm))
            .collect()
    }

    /// Deliveries up to `t`, then the tree's links checked: a lost one rebuilds the tree over
    /// the links still up (`link_timeout`), and a follower out of the tree that can be reached
    /// again rebuilds it with that follower (`link_restored`).
    pub(super) fn receive_and_check_links(&mut self, t: f64, k: u64) -> Result<(), SimError> {
        let Some(c) = self.comms.as_deref_mut() else {
            return Ok(());
        };
        c.modem_on.clear();
        c.modem_on.push(true);
        c.modem_on.extend(self.followers.iter().map(|f| f.comm));
        c.receive(t);
        let c = self.comms.as_deref().expect("checked above");
        // Every tree link, a silent member's (its modem off) included: its parent stops
        // hearing it.
        let mut lost = Vec::new();
        for &child in self.tree.parent.keys() {
            let i = self.index_of[&child];
            let p = self.parent_index[i].map_or(0, node);
            if !c.up(p, node(i), t) {
                lost.push(c.report(p, node(i), t));
            }
        }
        if !lost.is_empty() {
            let vehicle = lost.first().map(|l| l.to);
            self.comms.as_mut().expect("checked above").link_timeouts += 1;
            return self.rebuild_with_links(ReconfigurationCause::LinkTimeout, vehicle, lost, t, k);
        }
        // A follower the channel left out, with an up link to a node in the tree again.
        let in_tree = |j: usize| j == 0 || self.followers[j - 1].active();
        let back = self.followers.iter().enumerate().find_map(|(i, f)| {
            let waiting = f.comm && f.slot.is_some() && !f.linked;
            let via = (0..c.n()).find(|&j| j != node(i) && in_tree(j) && c.up(j, node(i), t));
            waiting.then_some(via.map(|j| (f.id, c.report(j, node(i), t))))?
        });
        if let Some((vehicle, link)) = back {
            self.comms.as_mut().expect("checked above").link_restores += 1;
            return self.rebuild_with_links(
                ReconfigurationCause::LinkRestored,
                Some(vehicle),
                vec![link],
                t,
                k,
            );
        }
        Ok(())
    }

    /// Sends the state message of every node due at sample `k`.
    pub(super) fn transmit(&mut self, k: u64, t: f64) -> Result<(), SimError> {
        let Some(c) = self.comms.as_deref_mut() else {
            return Ok(());
        };
        c.take_nodes(t, self.leader.evaluate(t), &self.followers);
        c.transmit(k, t)
    }

    /// What follower `i` holds of its parent (by index, `None` for the leader) at `t` over the
    /// channel: `(η, η̇, η̈, slot)` and the message's age, s; `None` on the ideal channel.
    pub(super) fn received_parent(
        &self,
        i: usize,
        parent: Option<usize>,
        t: f64,
    ) -> Option<(Vector6, Vector6, Vector6, [f64; 3], f64)> {
        let c = self.comms.as_deref()?;
        let p = parent.map_or(0, node);
        let (m, age) = c.parent_message(node(i), p, t);
        let (eta, eta_dot, accel) = m.at(t, c.protocol.predict);
        Some((eta, eta_dot, accel, m.slot, age))
    }

    /// Counts the age of the parent message follower `i` controlled against.
    pub(super) fn note_message_age(&mut self, i: usize, age: f64) {
        if let Some(c) = self.comms.as_mut() {
            let a = &mut c.ages[i];
            a.sum += age;
            a.max = a.max.max(age);
            a.n += 1;
        }
    }

    /// Prim over the links up now, among the followers in communication with a slot: those
    /// the leader cannot reach through up links are left out. Returns the tree and, per
    /// follower, whether it is in it.
    pub(super) fn plan_linked_topology(
        &self,
        new_slots: bool,
    ) -> Result<(Tree, Vec<bool>), SimError> {
        let c = self.comms.as_deref().expect("only on the acoustic channel");
        let t = self.time();
        let (eta_d, _, _) = self.leader.evaluate(t);
        let metric = self.scenario.reconfiguration.metric;
        let candidate: Vec<bool> = self
            .followers
            .iter()
            .map(|f| f.comm && f.slot.is_some())
            .collect();
        // Reachable from the leader over up links.
        let n = c.n();
        let mut reached = vec![false; n];
        reached[0] = true;
        let mut queue = vec![0];
        while let Some(a) = queue.pop() {
            for b in 1..n {
                if !reached[b] && candidate[b - 1] && c.up(a, b, t) {
                    reached[b] = true;
                    queue.push(b);
                }
            }
        }
        let members: Vec<usize> = (1..n).filter(|&b| reached[b]).collect();
        let point = |j: usize| -> [f64; 3] {
            if j == 0 {
                return formation::prim_leader_point(metric, &eta_d);
            }
            let f = &self.followers[j - 1];
            let slot = f.slot.unwrap_or([0.0; 3]);
            if new_slots {
                formation::prim_target_point(metric, &eta_d, &slot)
            } else {
                formation::prim_point(metric, &f.state.eta, &slot)
            }
        };
        let vertices: Vec<usize> = std::iter::once(0).chain(members.iter().copied()).collect();
        let points: Vec<[f64; 3]> = vertices.iter().map(|&j| point(j)).collect();
        let cost: Vec<Vec<Option<f64>>> = vertices
            .iter()
            .enumerate()
            .map(|(x, &a)| {
                vertices
                    .iter()
                    .enumerate()
                    .map(|(y, &b)| {
                        (x == y || c.up(a, b, t)).then(|| {
                            formation::distance(&points[x], &points[y]) * c.weight_factor(a, b)
                        })
                    })
                    .collect()
            })
            .collect();
        let mst = prim_matrix(&cost, 0)?;
        let id = |x: usize| c.ids[vertices[x]];
        let parent = (1..vertices.len())
            .filter_map(|x| mst.parent[x].map(|p| (id(x), id(p))))
            .collect();
        let linked = (1..n).map(|b| reached[b]).collect();
        Ok((
            Tree {
                parent,
                cost: mst.total,
            },
            linked,
        ))
    }

    /// The newest resolved packets in resolution order (at most [`PACKET_LOG_CAP`]; `None`
    /// on the ideal channel) and how many older ones were dropped to keep within it.
    pub fn packets(&self) -> Option<(&VecDeque<PacketRecord>, u64)> {
        let c = self.comms.as_deref()?;
        Some((&c.packets, c.packets_dropped))
    }

    /// Takes the packets resolved since the last call (a caller that writes every packet,
    /// as the CLI's `comms.csv`, calls it often enough that none is dropped).
    pub fn take_packets(&mut self) -> Vec<PacketRecord> {
        self.comms
            .as_mut()
            .map(|c| c.packets.drain(..).collect())
            .unwrap_or_default()
    }

    /// The channel now: every pair of nodes with modems on, up or not (`None` when ideal).
    pub fn comms_state(&self) -> Option<CommsState> {
        let c = self.comms.as_deref()?;
        let t = self.sample_t;
        let modems = self.modems();
        let mut links = Vec::new();
        for a in 0..c.n() {
            for b in a + 1..c.n() {
                if !(modems[a] && modems[b]) {
                    continue;
                }
                let (ia, ib) = (c.ids[a], c.ids[b]);
                links.push(LinkView {
                    a: ia.min(ib),
                    b: ia.max(ib),
                    up: c.up(a, b, t),
                    age_s: c.age(a, b, t),
                    delivery_ratio: c.view(b, a).ratio.min(c.view(a, b).ratio),
                });
            }
        }
        links.sort_by_key(|l| (l.a, l.b));
        Some(CommsState {
            in_flight: c.channel.in_flight() as u64,
            links,
        })
    }

    /// What the channel carried and cost so far (`None` when ideal).
    pub fn comms_summary(&self) -> Option<CommsSummary> {
        let c = self.comms.as_deref()?;
        let until = self.time();
        let links = c.channel.link_summaries();
        let nodes = c.channel.node_summaries(until);
        let mut dropped = DropCounts::default();
        let (mut sent, mut delivered) = (0, 0);
        for l in &links {
            sent += l.sent;
            delivered += l.delivered;
            dropped.merge(&l.dropped);
        }
        let resolved = delivered + dropped.total();
        let occupancy: f64 = (0..c.n())
            .map(|j| {
                c.channel
                    .node_stats(c.ids[j])
                    .map_or(0.0, |s| s.occupancy(until))
            })
            .sum();
        Some(CommsSummary {
            model: "acoustic".into(),
            packet_bytes: c.packet_bytes,
            transmit_s: c
                .channel
                .acoustic()
                .map_or(0.0, |a| 8.0 * f64::from(c.packet_bytes) / a.bit_rate_bps),
            sent,
            delivered,
            dropped,
            delivery_ratio: (resolved > 0).then(|| delivered as f64 / resolved as f64),
            transmissions: nodes.iter().map(|n| n.transmissions).sum(),
            mean_occupancy: occupancy / c.n() as f64,
            link_timeouts: c.link_timeouts,
            link_restores: c.link_restores,
            followers: self
                .followers
                .iter()
                .zip(&c.ages)
                .map(|(f, a)| FollowerComms {
                    id: f.id,
                    message_age_mean_s: (a.n > 0).then(|| a.sum / a.n as f64),
                    message_age_max_s: (a.n > 0).then_some(a.max),
                })
                .collect(),
            links,
            nodes,
        })
    }
}

/// The leader's message: the formation's reference at `t`.
fn leader_message(t: f64, eta: Vector6, eta_dot: Vector6, accel: Vector6) -> StateMessage {
    StateMessage {
        seq: 0,
        sent_at: t,
        eta,
        eta_dot,
        accel,
        slot: [0.0; 3],
    }
}

/// A follower's message: its measured pose, rate estimate, acceleration estimate and slot.
fn follower_message(f: &Follower, t: f64) -> StateMessage {
    StateMessage {
        seq: 0,
        sent_at: t,
        eta: f.state.eta,
        eta_dot: f.eso.x2_hat,
        accel: f.accel_est,
        slot: f.slot.unwrap_or([0.0; 3]),
    }
}

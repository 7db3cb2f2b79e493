//! The signal layer: the topic layout that MCAP recordings and the Foxglove live stream
//! share, one channel per signal group, each with a JSON Schema, and the conversions from
//! the engine's one vehicle-state type ([`VehicleState`]: telemetry rows and the snapshot's
//! vehicles alike) into those messages, so a recording and the live stream carry the same fields.
//!
//! Channels (all `json` messages with `jsonschema` schemas):
//!
//! | topic | schema | one message per |
//! |---|---|---|
//! | `/auvswarm/state` | `auvswarm.VehicleState` | follower and sample |
//! | `/auvswarm/control` | `auvswarm.Control` | follower and sample |
//! | `/auvswarm/observer` | `auvswarm.Observer` | follower and sample |
//! | `/auvswarm/triggers` | `auvswarm.Trigger` | follower and sample at which a trigger fired |
//! | `/auvswarm/events` | `auvswarm.Event` | event-log entry (events and reconfigurations) |
//! | `/auvswarm/comms` | `auvswarm.Packet` | resolved packet of the acoustic channel (acoustic runs only) |
//! | `/tf` | `foxglove.FrameTransforms` | geometry update |
//! | `/scene` | `foxglove.SceneUpdate` | geometry update |
//!
//! Frames: the model's earth frame is NED (x north, y east, z down) and its body frames are
//! forward-starboard-down. Foxglove's 3-D panel draws z up, so `/tf` roots the tree in
//! `world`, an east-north-up frame, with the fixed transform `world` → `ned` (a half turn
//! about the axis between north and east) and below it `ned` → `leader` and `ned` →
//! `auv<id>` for each follower's body frame. Choose `world` as the display frame.
//!
//! Log times are simulated time in nanoseconds ([`time_ns`]); the Foxglove `timestamp`
//! fields carry the same time.
//!
//! The schemas keep to the part of JSON Schema that Foxglove turns into message types:
//! every property has one `type`, objects have `properties`, arrays `items`, and there is
//! no `$ref`, `oneOf` or nullable type; a value that does not apply is left out instead of
//! being `null`.

use serde::Serialize;
use serde_json::{Value, json};

use crate::core::comms::DropReason;
use crate::core::sim::{LinkView, LogEntry, PacketRecord, VehicleState};

/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// The root frame: east-north-up, for display (Foxglove draws z up).
pub const WORLD_FRAME: &str = "world";
/// The model's earth frame: north-east-down.
pub const NED_FRAME: &str = "ned";
/// The leader's reference frame.
pub const LEADER_FRAME: &str = "leader";

/// The body frame of follower `id` (forward-starboard-down).
pub fn vehicle_frame(id: u32) -> String {
    format!("auv{id}")
}

/// A signal group: one channel each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Topic {
    /// Per-follower state: pose, velocity, formation error and bounds, parent, comm status.
    State,
    /// Per-follower control force and torque with the saturation limits.
    Control,
    /// Per-follower observer estimate beside the true disturbance.
    Observer,
    /// Event-trigger instants.
    Triggers,
    /// The event log: applied events and reconfigurations.
    Events,
    /// `foxglove.FrameTransforms`: world → ned → leader and vehicle frames.
    Tf,
    /// `foxglove.SceneUpdate`: vehicles, leader and the communication tree.
    Scene,
    /// Resolved packets of the acoustic channel (absent on the ideal channel).
    Comms,
}

/// What a channel is: topic, schema name and the schema itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// The group.
    pub topic: Topic,
    /// Topic name.
    pub name: &'static str,
    /// Schema name.
    pub schema_name: &'static str,
    /// JSON Schema text.
    pub schema: &'static str,
}

impl Topic {
    /// The groups of every run, in channel order (recordings number their channels in this
    /// order, and the live stream advertises these).
    pub const ALL: [Topic; 7] = [
        Topic::State,
        Topic::Control,
        Topic::Observer,
        Topic::Triggers,
        Topic::Events,
        Topic::Tf,
        Topic::Scene,
    ];

    /// The groups only an acoustic run has, numbered after [`Topic::ALL`]: declared only
    /// where they carry messages, so an ideal run's recording is what it was before them.
    pub const ACOUSTIC: [Topic; 1] = [Topic::Comms];

    /// Every group: [`Topic::ALL`], then [`Topic::ACOUSTIC`].
    pub fn every() -> impl Iterator<Item = Topic> {
        Topic::ALL.into_iter().chain(Topic::ACOUSTIC)
    }

    /// The channel of this group.
    pub fn spec(self) -> ChannelSpec {
        let (name, schema_name, schema) = match self {
            Topic::State => (
                "/auvswarm/state",
                "auvswarm.VehicleState",
                include_str!("signals/schemas/vehicle_state.json"),
            ),
            Topic::Control => (
                "/auvswarm/control",
                "auvswarm.Control",
                include_str!("signals/schemas/control.json"),
            ),
            Topic::Observer => (
                "/auvswarm/observer",
                "auvswarm.Observer",
                include_str!("signals/schemas/observer.json"),
            ),
            Topic::Triggers => (
                "/auvswarm/triggers",
                "auvswarm.Trigger",
                include_str!("signals/schemas/trigger.json"),
            ),
            Topic::Events => (
                "/auvswarm/events",
                "auvswarm.Event",
                include_str!("signals/schemas/event.json"),
            ),
            Topic::Tf => (
                "/tf",
                "foxglove.FrameTransforms",
                include_str!("signals/schemas/foxglove.FrameTransforms.json"),
            ),
            Topic::Scene => (
                "/scene",
                "foxglove.SceneUpdate",
                include_str!("signals/schemas/foxglove.SceneUpdate.json"),
            ),
            Topic::Comms => (
                "/auvswarm/comms",
                "auvswarm.Packet",
                include_str!("signals/schemas/comms.json"),
            ),
        };
        ChannelSpec {
            topic: self,
            name,
            schema_name,
            schema,
        }
    }

    /// The group of a topic name.
    pub fn from_name(name: &str) -> Option<Topic> {
        Topic::every().find(|t| t.spec().name == name)
    }
}

/// Simulated time `t` (s) as log time, ns (negative times do not occur and clamp to 0).
pub fn time_ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// A Foxglove `time` (`{sec, nsec}`) for `ns` nanoseconds.
fn stamp(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

/// `/auvswarm/state`: one follower at one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StateMessage {
    /// Simulated time, s.
    pub t: f64,
    /// Follower id.
    pub vehicle: u32,
    /// Pose η: m, NED earth frame; rad.
    pub eta: [f64; 6],
    /// Velocity ν: m/s, rad/s, body frame.
    pub v: [f64; 6],
    /// Formation error z₁; left out while out of formation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<[f64; 6]>,
    /// Lower performance bound; left out while out of formation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lower: Option<[f64; 6]>,
    /// Upper performance bound; left out while out of formation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upper: Option<[f64; 6]>,
    /// Parent in the tree (0 = leader); left out when out of the tree.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parent: Option<u32>,
    /// In communication and holding a slot.
    pub active: bool,
    /// In communication.
    pub comm: bool,
    /// An actuator fault has begun.
    pub faulted: bool,
}

impl StateMessage {
    /// From a follower's state at a sample.
    pub fn new(r: &VehicleState) -> Self {
        StateMessage {
            t: r.t,
            vehicle: r.vehicle,
            eta: r.eta,
            v: r.v,
            error: r.z1,
            lower: r.lower,
            upper: r.upper,
            parent: r.parent,
            active: r.active,
            comm: r.comm,
            faulted: r.faulted,
        }
    }
}

/// `/auvswarm/control`: one follower's force and torque at one sample, body frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Control {
    /// Simulated time, s.
    pub t: f64,
    /// Follower id.
    pub vehicle: u32,
    /// Actuator output (saturation and fault applied): N, N·m, body frame.
    pub tau_act: [f64; 6],
    /// Saturation limit per channel: N, N·m.
    pub tau_max: [f64; 6],
    /// Channels whose held command is at or past its limit (one definition, `core::vehicle::actuator::saturated`).
    pub saturated: [bool; 6],
    /// Continuous demand u.
    pub u: [f64; 6],
    /// Held event-triggered command before saturation.
    pub tau_cmd: [f64; 6],
}

impl Control {
    /// From a follower's state at a sample, under the limits `tau_max`.
    pub fn new(r: &VehicleState, tau_max: &[f64; 6]) -> Self {
        Control {
            t: r.t,
            vehicle: r.vehicle,
            tau_act: r.tau_act,
            tau_max: *tau_max,
            saturated: r.saturated,
            u: r.u,
            tau_cmd: r.tau_cmd,
        }
    }
}

/// `/auvswarm/observer`: the observer's estimates beside the truth, earth frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observer {
    /// Simulated time, s.
    pub t: f64,
    /// Follower id.
    pub vehicle: u32,
    /// Estimated lumped disturbance.
    pub dl_hat: [f64; 6],
    /// True lumped disturbance.
    pub dl_true: [f64; 6],
    /// Estimate of η̇ (m/s, rad/s).
    pub x2_hat: [f64; 6],
}

impl Observer {
    /// From a follower's state at a sample.
    pub fn new(r: &VehicleState) -> Self {
        Observer {
            t: r.t,
            vehicle: r.vehicle,
            dl_hat: r.dl_hat,
            dl_true: r.dl_true,
            x2_hat: r.x2_hat,
        }
    }
}

/// `/auvswarm/triggers`: the channels of one follower that fired at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Trigger {
    /// Simulated time, s.
    pub t: f64,
    /// Sample index.
    pub step: u64,
    /// Follower id.
    pub vehicle: u32,
    /// Which channels fired.
    pub channels: [bool; 6],
}

impl Trigger {
    /// From a follower's state at sample `step`; None when no channel fired.
    pub fn new(r: &VehicleState, step: u64) -> Option<Self> {
        r.triggered.contains(&true).then_some(Trigger {
            t: r.t,
            step,
            vehicle: r.vehicle,
            channels: r.triggered,
        })
    }
}

/// `/auvswarm/comms`: one resolved packet of the acoustic channel, logged at `at`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Packet {
    /// Sender id (0 = leader).
    pub from: u32,
    /// Addressee id (0 = leader).
    pub to: u32,
    /// Start of the transmission, s.
    pub sent_at: f64,
    /// End of the reception (or when it would have ended, for a lost packet), s.
    pub at: f64,
    /// `at − sent_at`: propagation and transmission time, s.
    pub delay_s: f64,
    /// Distance between the two at the send, m.
    pub distance_m: f64,
    /// The addressee received it.
    pub delivered: bool,
    /// Why it was lost; left out when delivered.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lost: Option<DropReason>,
}

impl Packet {
    /// From the engine's record of a resolved packet.
    pub fn new(p: &PacketRecord) -> Self {
        Packet {
            from: p.from,
            to: p.to,
            sent_at: p.sent_at,
            at: p.at,
            delay_s: p.at - p.sent_at,
            distance_m: p.distance_m,
            delivered: p.lost.is_none(),
            lost: p.lost,
        }
    }
}

/// `/auvswarm/events`: an event-log entry as JSON (the log's own format).
pub fn event_json(e: &LogEntry) -> Vec<u8> {
    serde_json::to_vec(e).expect("log entries serialise")
}

/// What the geometry channels need of one follower.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleView {
    /// Follower id.
    pub id: u32,
    /// Pose η: m, NED; rad.
    pub eta: [f64; 6],
    /// Parent in the tree (0 = leader); None when out of the tree.
    pub parent: Option<u32>,
    /// In communication.
    pub comm: bool,
    /// In communication and holding a slot.
    pub active: bool,
}

impl VehicleView {
    /// From a follower's state at a sample.
    pub fn new(r: &VehicleState) -> Self {
        VehicleView {
            id: r.vehicle,
            eta: r.eta,
            parent: r.parent,
            comm: r.comm,
            active: r.active,
        }
    }
}

/// The quaternion `[x, y, z, w]` of the ZYX Euler angles (φ, θ, ψ): the rotation from the
/// body frame to the earth frame, R = Rz(ψ) Ry(θ) Rx(φ) (Fossen 2011, eq. 2.38 in
/// quaternion form).
pub fn quaternion(phi: f64, theta: f64, psi: f64) -> [f64; 4] {
    let (sr, cr) = (phi / 2.0).sin_cos();
    let (sp, cp) = (theta / 2.0).sin_cos();
    let (sy, cy) = (psi / 2.0).sin_cos();
    [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ]
}

/// `world` (ENU) → `ned`: a half turn about (1, 1, 0)/√2 swaps x and y and flips z.
const WORLD_TO_NED: [f64; 4] = [
    std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
];

fn vec3(p: &[f64]) -> Value {
    json!({"x": p[0], "y": p[1], "z": p[2]})
}

fn quat(q: &[f64; 4]) -> Value {
    json!({"x": q[0], "y": q[1], "z": q[2], "w": q[3]})
}

fn pose(eta: &[f64; 6]) -> Value {
    json!({"position": vec3(&eta[..3]), "orientation": quat(&quaternion(eta[3], eta[4], eta[5]))})
}

fn transform(
    ns: u64,
    parent: &str,
    child: &str,
    translation: &[f64],
    rotation: &[f64; 4],
) -> Value {
    json!({
        "timestamp": stamp(ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": vec3(translation),
        "rotation": quat(rotation),
    })
}

/// `/tf` at log time `ns`: world → ned (fixed, repeated so a late subscriber has it),
/// ned → leader and ned → each follower's body frame.
pub fn frame_transforms(ns: u64, leader: &[f64; 6], vehicles: &[VehicleView]) -> Vec<u8> {
    let mut transforms = Vec::with_capacity(vehicles.len() + 2);
    transforms.push(transform(
        ns,
        WORLD_FRAME,
        NED_FRAME,
        &[0.0; 3],
        &WORLD_TO_NED,
    ));
    transforms.push(transform(
        ns,
        NED_FRAME,
        LEADER_FRAME,
        &leader[..3],
        &quaternion(leader[3], leader[4], leader[5]),
    ));
    for v in vehicles {
        transforms.push(transform(
            ns,
            NED_FRAME,
            &vehicle_frame(v.id),
            &v.eta[..3],
            &quaternion(v.eta[3], v.eta[4], v.eta[5]),
        ));
    }
    serde_json::to_vec(&json!({ "transforms": transforms })).expect("JSON values serialise")
}

/// Colour of a follower in formation.
pub const ACTIVE_COLOUR: [f64; 4] = [0.12, 0.47, 0.71, 1.0];
/// Colour of a follower that lost communication.
pub const LOST_COLOUR: [f64; 4] = [0.84, 0.15, 0.16, 1.0];
/// Colour of a follower in communication but without a slot.
pub const IDLE_COLOUR: [f64; 4] = [0.5, 0.5, 0.5, 1.0];
/// Colour of the leader.
pub const LEADER_COLOUR: [f64; 4] = [1.0, 0.73, 0.0, 1.0];
/// Colour of the communication tree's edges (on the ideal channel, where links have no quality).
pub const TREE_COLOUR: [f64; 4] = [0.17, 0.63, 0.17, 1.0];

/// Lowest delivery ratio of a good link (the dashboard's legend uses the same bands).
pub const LINK_GOOD_RATIO: f64 = 0.9;
/// Lowest delivery ratio of a fair link; below it a link is poor.
pub const LINK_FAIR_RATIO: f64 = 0.5;
/// Colour of a good link (delivery ratio ≥ [`LINK_GOOD_RATIO`]).
pub const LINK_GOOD_COLOUR: [f64; 4] = [0.17, 0.63, 0.17, 1.0];
/// Colour of a fair link (≥ [`LINK_FAIR_RATIO`]).
pub const LINK_FAIR_COLOUR: [f64; 4] = [1.0, 0.6, 0.0, 1.0];
/// Colour of a poor link (below [`LINK_FAIR_RATIO`]).
pub const LINK_POOR_COLOUR: [f64; 4] = [0.84, 0.15, 0.16, 1.0];
/// Colour of a link that is down (not heard within `stale_s`) or unknown.
pub const LINK_DOWN_COLOUR: [f64; 4] = [0.5, 0.5, 0.5, 0.6];

/// The colour of a link by its quality: down, else by delivery ratio.
pub fn link_colour(link: &LinkView) -> [f64; 4] {
    if !link.up {
        LINK_DOWN_COLOUR
    } else if link.delivery_ratio >= LINK_GOOD_RATIO {
        LINK_GOOD_COLOUR
    } else if link.delivery_ratio >= LINK_FAIR_RATIO {
        LINK_FAIR_COLOUR
    } else {
        LINK_POOR_COLOUR
    }
}

fn colour(c: &[f64; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

fn entity(ns: u64, id: &str, status: &str) -> serde_json::Map<String, Value> {
    let Value::Object(m) = json!({
        "timestamp": stamp(ns),
        "frame_id": NED_FRAME,
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": false,
        "metadata": [{"key": "status", "value": status}],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [], "triangles": [], "texts": [], "models": [],
    }) else {
        unreachable!("an object literal")
    };
    m
}

fn label(position: &[f64], text: &str) -> Value {
    // 0.8 m above the vehicle: up is −z in NED.
    let at = [position[0], position[1], position[2] - 0.8];
    json!({
        "pose": {"position": vec3(&at), "orientation": quat(&[0.0, 0.0, 0.0, 1.0])},
        "billboard": true, "font_size": 14.0, "scale_invariant": true,
        "color": colour(&[1.0, 1.0, 1.0, 1.0]), "text": text,
    })
}

/// `/scene` at log time `ns`, in the `ned` frame: the leader as a sphere, each follower as
/// a box along its body axes coloured by status (in formation, lost, without a slot), and
/// the communication tree as line segments from each parent to its child. Given the
/// acoustic channel's `links`, each segment takes its link's colour ([`link_colour`]);
/// without them (the ideal channel, or a recording) the tree is one colour.
pub fn scene_update(
    ns: u64,
    leader: &[f64; 6],
    vehicles: &[VehicleView],
    links: Option<&[LinkView]>,
) -> Vec<u8> {
    let mut entities = Vec::with_capacity(vehicles.len() + 2);
    let mut lead = entity(ns, LEADER_FRAME, "leader");
    lead["spheres"] = json!([{
        "pose": pose(leader),
        "size": {"x": 1.0, "y": 1.0, "z": 1.0},
        "color": colour(&LEADER_COLOUR),
    }]);
    lead["texts"] = json!([label(&leader[..3], "leader")]);
    entities.push(Value::Object(lead));
    for v in vehicles {
        let (status, c) = if !v.comm {
            ("lost", LOST_COLOUR)
        } else if v.active {
            ("active", ACTIVE_COLOUR)
        } else {
            ("unassigned", IDLE_COLOUR)
        };
        let mut e = entity(ns, &vehicle_frame(v.id), status);
        e["cubes"] = json!([{
            "pose": pose(&v.eta),
            "size": {"x": 1.6, "y": 0.5, "z": 0.5},
            "color": colour(&c),
        }]);
        e["texts"] = json!([label(&v.eta[..3], &format!("AUV-{}", v.id))]);
        entities.push(Value::Object(e));
    }
    let mut points = Vec::new();
    let mut colours = Vec::new();
    for v in vehicles {
        let Some(p) = v.parent else { continue };
        let from = if p == 0 {
            Some(&leader[..3])
        } else {
            vehicles.iter().find(|w| w.id == p).map(|w| &w.eta[..3])
        };
        if let Some(from) = from {
            points.push(vec3(from));
            points.push(vec3(&v.eta[..3]));
            if let Some(links) = links {
                // A tree edge whose link is not listed has a modem off: no quality to show.
                let c = links
                    .iter()
                    .find(|l| l.a == p.min(v.id) && l.b == p.max(v.id))
                    .map_or(LINK_DOWN_COLOUR, link_colour);
                colours.push(colour(&c));
                colours.push(colour(&c));
            }
        }
    }
    let mut tree = entity(ns, "tree", "communication tree");
    tree["lines"] = json!([{
        "type": 2,
        "pose": {"position": vec3(&[0.0; 3]), "orientation": quat(&[0.0, 0.0, 0.0, 1.0])},
        "thickness": 3.0,
        "scale_invariant": true,
        "points": points,
        "color": colour(&TREE_COLOUR),
        "colors": colours,
        "indices": [],
    }]);
    entities.push(Value::Object(tree));
    serde_json::to_vec(&json!({"deletions": [], "entities": entities}))
        .expect("JSON values serialise")
}

/// A message as JSON bytes.
pub fn to_json<T: Serialize>(message: &T) -> Vec<u8> {
    serde_json::to_vec(message).expect("signal messages serialise")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: &[f64; 4], v: [f64; 3]) -> [f64; 3] {
        // v' = q v q*, expanded.
        let [x, y, z, w] = *q;
        let t = [
            2.0 * (y * v[2] - z * v[1]),
            2.0 * (z * v[0] - x * v[2]),
            2.0 * (x * v[1] - y * v[0]),
        ];
        [
            v[0] + w * t[0] + (y * t[2] - z * t[1]),
            v[1] + w * t[1] + (z * t[0] - x * t[2]),
            v[2] + w * t[2] + (x * t[1] - y * t[0]),
        ]
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn every_schema_is_json_and_names_itself() {
        for t in Topic::every() {
            let spec = t.spec();
            let v: Value = serde_json::from_str(spec.schema).unwrap();
            assert_eq!(v["title"], spec.schema_name, "{}", spec.name);
            assert_eq!(Topic::from_name(spec.name), Some(t));
        }
    }

    /// Walks a schema and names every construct outside the subset described at the top.
    fn outside_the_subset(node: &Value, path: &str, found: &mut Vec<String>) {
        let Some(obj) = node.as_object() else { return };
        for key in ["$ref", "oneOf", "anyOf", "allOf", "$defs"] {
            if obj.contains_key(key) {
                found.push(format!("{path}: {key}"));
            }
        }
        match obj.get("type").and_then(Value::as_str) {
            Some("object") => match obj.get("properties").and_then(Value::as_object) {
                Some(props) => {
                    for (k, v) in props {
                        outside_the_subset(v, &format!("{path}.{k}"), found);
                    }
                }
                None => found.push(format!("{path}: an object without properties")),
            },
            Some("array") => match obj.get("items") {
                Some(items) => outside_the_subset(items, &format!("{path}[]"), found),
                None => found.push(format!("{path}: an array without items")),
            },
            Some("string" | "number" | "integer" | "boolean") => {}
            other => found.push(format!("{path}: type {other:?}")),
        }
    }

    #[test]
    fn schemas_keep_to_the_subset_foxglove_reads() {
        for t in Topic::every() {
            let spec = t.spec();
            let mut found = Vec::new();
            outside_the_subset(
                &serde_json::from_str(spec.schema).unwrap(),
                spec.name,
                &mut found,
            );
            assert!(found.is_empty(), "{found:#?}");
        }
    }

    #[test]
    fn quaternion_matches_the_euler_rotation() {
        // Yaw 90°: body x (forward) points east in NED.
        let q = quaternion(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!(close(rotate(&q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        // Pitch 90° nose up: body x points up, i.e. −z in NED.
        let q = quaternion(0.0, std::f64::consts::FRAC_PI_2, 0.0);
        assert!(close(rotate(&q, [1.0, 0.0, 0.0]), [0.0, 0.0, -1.0]));
        // Roll 90°: body y (starboard) points down.
        let q = quaternion(std::f64::consts::FRAC_PI_2, 0.0, 0.0);
        assert!(close(rotate(&q, [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
    }

    #[test]
    fn world_to_ned_maps_north_east_down_onto_east_north_up() {
        // A point in ned, expressed in world: x_world = east, y_world = north, z_world = up.
        assert!(close(
            rotate(&WORLD_TO_NED, [1.0, 0.0, 0.0]),
            [0.0, 1.0, 0.0]
        ));
        assert!(close(
            rotate(&WORLD_TO_NED, [0.0, 1.0, 0.0]),
            [1.0, 0.0, 0.0]
        ));
        assert!(close(
            rotate(&WORLD_TO_NED, [0.0, 0.0, 1.0]),
            [0.0, 0.0, -1.0]
        ));
    }

    #[test]
    fn time_ns_rounds_sample_times_exactly() {
        assert_eq!(time_ns(0.0), 0);
        assert_eq!(time_ns(3.0 * 0.01), 30_000_000);
        assert_eq!(time_ns(7001.0 * 0.01), 70_010_000_000);
        assert_eq!(
            stamp(70_010_000_001),
            json!({"sec": 70, "nsec": 10_000_001})
        );
    }

    #[test]
    fn the_tree_joins_each_child_to_its_parent_and_lost_vehicles_are_red() {
        let leader = [0.0; 6];
        let vehicles = [
            VehicleView {
                id: 1,
                eta: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                parent: Some(0),
                comm: true,
                active: true,
            },
            VehicleView {
                id: 2,
                eta: [2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                parent: Some(1),
                comm: true,
                active: true,
            },
            VehicleView {
                id: 3,
                eta: [3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                parent: None,
                comm: false,
                active: false,
            },
        ];
        let scene: Value =
            serde_json::from_slice(&scene_update(5, &leader, &vehicles, None)).unwrap();
        let entities = scene["entities"].as_array().unwrap();
        assert_eq!(entities.len(), 5);
        let tree = entities.iter().find(|e| e["id"] == "tree").unwrap();
        let xs: Vec<f64> = tree["lines"][0]["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["x"].as_f64().unwrap())
            .collect();
        assert_eq!(xs, [0.0, 1.0, 1.0, 2.0]);
        let lost = entities.iter().find(|e| e["id"] == "auv3").unwrap();
        assert_eq!(lost["cubes"][0]["color"]["r"], LOST_COLOUR[0]);
        assert_eq!(lost["metadata"][0]["value"], "lost");
        let tf: Value = serde_json::from_slice(&frame_transforms(5, &leader, &vehicles)).unwrap();
        let children: Vec<&str> = tf["transforms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["child_frame_id"].as_str().unwrap())
            .collect();
        assert_eq!(children, ["ned", "leader", "auv1", "auv2", "auv3"]);
    }
    #[test]
    fn a_packet_message_has_the_schema_fields_and_leaves_lost_out_when_delivered() {
        let schema: Value = serde_json::from_str(Topic::Comms.spec().schema).unwrap();
        let required: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        let record = PacketRecord {
            from: 0,
            to: 2,
            sent_at: 1.0,
            at: 1.25,
            distance_m: 300.0,
            lost: None,
        };
        let delivered: Value = serde_json::from_slice(&to_json(&Packet::new(&record))).unwrap();
        let keys: Vec<&str> = delivered
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let mut want = required.clone();
        want.sort_unstable();
        assert_eq!(
            keys, want,
            "a delivered packet has exactly the required fields"
        );
        assert_eq!(delivered["delay_s"], 0.25);
        assert_eq!(delivered["delivered"], true);
        let lost: Value = serde_json::from_slice(&to_json(&Packet::new(&PacketRecord {
            lost: Some(DropReason::HalfDuplex),
            ..record
        })))
        .unwrap();
        assert_eq!(lost["delivered"], false);
        assert_eq!(lost["lost"], "half_duplex");
        let reasons = schema["properties"]["lost"]["enum"].as_array().unwrap();
        assert!(reasons.contains(&lost["lost"]));
    }

    #[test]
    fn with_links_each_tree_edge_takes_its_link_colour_and_without_them_none() {
        let leader = [0.0; 6];
        let at = |x: f64| [x, 0.0, 0.0, 0.0, 0.0, 0.0];
        let vehicles = [
            VehicleView {
                id: 1,
                eta: at(1.0),
                parent: Some(0),
                comm: true,
                active: true,
            },
            VehicleView {
                id: 2,
                eta: at(2.0),
                parent: Some(1),
                comm: true,
                active: true,
            },
            VehicleView {
                id: 3,
                eta: at(3.0),
                parent: Some(2),
                comm: true,
                active: true,
            },
        ];
        let link = |a, b, up, delivery_ratio| LinkView {
            a,
            b,
            up,
            age_s: 0.0,
            delivery_ratio,
        };
        // 0-1 good, 1-2 fair (exactly on the band's edge), 2-3 poor; 0-2 not in the tree.
        let links = [
            link(0, 1, true, 0.95),
            link(0, 2, true, 0.1),
            link(1, 2, true, LINK_FAIR_RATIO),
            link(2, 3, true, 0.2),
        ];
        let colours_of = |links: Option<&[LinkView]>| -> Vec<f64> {
            let scene: Value =
                serde_json::from_slice(&scene_update(0, &leader, &vehicles, links)).unwrap();
            let tree = scene["entities"]
                .as_array()
                .unwrap()
                .iter()
                .find(|e| e["id"] == "tree")
                .unwrap()
                .clone();
            tree["lines"][0]["colors"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c["r"].as_f64().unwrap())
                .collect()
        };
        let r = |c: [f64; 4]| [c[0], c[0]];
        assert_eq!(
            colours_of(Some(&links)),
            [
                r(LINK_GOOD_COLOUR),
                r(LINK_FAIR_COLOUR),
                r(LINK_POOR_COLOUR)
            ]
            .concat()
        );
        assert!(colours_of(None).is_empty());
        let mut down = links.clone();
        down[0].up = false;
        assert_eq!(colours_of(Some(&down))[..2], r(LINK_DOWN_COLOUR));
        // A modem off: the link is not listed.
        assert_eq!(colours_of(Some(&links[1..]))[..2], r(LINK_DOWN_COLOUR));
    }
}

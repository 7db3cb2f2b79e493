//! The stream protocol's wire format (`api/websocket.md`): the frames the server sends
//! (serialized from borrowed data, so a state frame copies nothing but the vehicles it
//! keeps), the frames a client may send, and their parsing into typed requests or an
//! error frame that says what was wrong and where.

use serde::{Deserialize, Deserializer, Serialize};
use serde_json::{Map, Value};

use crate::api::error::ErrorCode;
use crate::core::scenario::Event;
use crate::core::sim::{LogEntry, VehicleState};
use crate::session::{ControlAction, SessionInfo};

/// Protocol version announced in `hello`; bumped on any incompatible change.
pub const PROTOCOL_VERSION: u32 = 1;
/// State frames per second when the client does not say.
pub const DEFAULT_RATE_HZ: f64 = 20.0;
/// Slowest state-frame rate a client may ask for.
pub const MIN_RATE_HZ: f64 = 0.1;
/// Fastest state-frame rate a client may ask for (a display refresh; the simulation may
/// step far faster, and frames in between are skipped, their triggers carried on).
pub const MAX_RATE_HZ: f64 = 60.0;
/// Longest text `id` a client may attach to a frame.
pub const MAX_ID_CHARS: usize = 64;
/// Error code of a command refused because the connection's command queue is full.
pub const BUSY: &str = "busy";

/// A client's correlation id, echoed on the `ack`, `pong` or `error` frame its frame caused.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RequestId {
    /// A non-negative integer.
    Number(u64),
    /// A short string.
    Text(String),
}

/// What a client asked for.
#[derive(Debug, Clone, PartialEq)]
pub enum ClientFrame {
    /// Change the state-frame rate and/or the vehicles streamed.
    Subscribe {
        /// New rate, Hz (validated); `None` keeps the current one.
        rate_hz: Option<f64>,
        /// `None`: unchanged; `Some(None)`: every vehicle; `Some(Some(ids))`: those ids.
        vehicles: Option<Option<Vec<u32>>>,
    },
    /// Inject an event now or at simulated time `at`.
    Inject {
        /// The event.
        event: Event,
        /// When, s of simulated time; `None` = at the next sample boundary.
        at: Option<f64>,
    },
    /// Start, pause, resume, step, run until or change speed.
    Control(ControlAction),
    /// Application-level liveness check, answered with `pong`.
    Ping,
}

/// A parsed client frame with its optional correlation id.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientMessage {
    /// Echoed on the answer.
    pub id: Option<RequestId>,
    /// The request.
    pub frame: ClientFrame,
}

/// Why a client frame was refused; sent back as an `error` frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameError {
    /// The frame's id, when it could be read.
    pub id: Option<RequestId>,
    /// Stable code: an [`ErrorCode`] name or [`BUSY`].
    pub code: &'static str,
    /// What and where, for people.
    pub message: String,
}

impl FrameError {
    /// An error with one of the HTTP API's codes.
    pub fn new(id: Option<RequestId>, code: ErrorCode, message: impl Into<String>) -> Self {
        FrameError {
            id,
            code: code.as_str(),
            message: message.into(),
        }
    }

    fn invalid(id: &Option<RequestId>, message: impl Into<String>) -> Self {
        FrameError::new(id.clone(), ErrorCode::InvalidInput, message)
    }

    /// The `error` frame's JSON text.
    pub fn to_json(&self) -> String {
        ServerFrame::Error {
            id: self.id.as_ref(),
            error: ErrorBody {
                code: self.code,
                message: &self.message,
            },
        }
        .to_json()
    }
}

/// The client frame types, for messages.
const CLIENT_TYPES: &str = "`subscribe`, `inject`, `control` or `ping`";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SubscribeFields {
    #[serde(default)]
    rate_hz: Option<f64>,
    #[serde(default, deserialize_with = "present")]
    vehicles: Option<Option<Vec<u32>>>,
}

/// Tells an explicit `null` (`Some(None)`) from an absent field (`None`, via `default`).
fn present<'de, D, T>(d: D) -> Result<Option<Option<T>>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Option::<T>::deserialize(d).map(Some)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InjectFields {
    event: Event,
    #[serde(default)]
    at: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NoFields {}

/// Checks a requested state-frame rate.
pub fn check_rate(rate_hz: f64) -> Result<f64, String> {
    if rate_hz.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&rate_hz) {
        Ok(rate_hz)
    } else {
        Err(format!(
            "rate_hz: must be between {MIN_RATE_HZ} and {MAX_RATE_HZ} frames per second, got {rate_hz}"
        ))
    }
}

/// Parses one text frame. The `type` and `id` keys are read first, so the error for the
/// rest can name the frame type and echo the id.
pub fn parse_client_frame(text: &str) -> Result<ClientMessage, FrameError> {
    let value: Value = serde_json::from_str(text).map_err(|e| {
        let code = match e.classify() {
            serde_json::error::Category::Data => ErrorCode::InvalidInput,
            _ => ErrorCode::MalformedJson,
        };
        FrameError::new(None, code, format!("malformed JSON: {e}"))
    })?;
    let Value::Object(mut map) = value else {
        return Err(FrameError::invalid(
            &None,
            format!("a frame is a JSON object with a `type` of {CLIENT_TYPES}"),
        ));
    };
    let id = match map.remove("id") {
        None | Some(Value::Null) => None,
        Some(v) => match RequestId::deserialize(v) {
            Ok(RequestId::Text(s)) if s.chars().count() > MAX_ID_CHARS => {
                return Err(FrameError::invalid(
                    &None,
                    format!("id: at most {MAX_ID_CHARS} characters"),
                ));
            }
            Ok(id) => Some(id),
            Err(_) => {
                return Err(FrameError::invalid(
                    &None,
                    "id: must be a string or a non-negative integer",
                ));
            }
        },
    };
    let kind = match map.remove("type") {
        Some(Value::String(s)) => s,
        Some(_) => return Err(FrameError::invalid(&id, "type: must be a string")),
        None => {
            return Err(FrameError::invalid(
                &id,
                format!("missing `type`: one of {CLIENT_TYPES}"),
            ));
        }
    };
    let frame = match kind.as_str() {
        "subscribe" => {
            let f: SubscribeFields = fields(&id, "subscribe", map)?;
            let rate_hz = f
                .rate_hz
                .map(check_rate)
                .transpose()
                .map_err(|m| FrameError::invalid(&id, m))?;
            ClientFrame::Subscribe {
                rate_hz,
                vehicles: f.vehicles,
            }
        }
        "inject" => {
            let f: InjectFields = fields(&id, "inject", map)?;
            ClientFrame::Inject {
                event: f.event,
                at: f.at,
            }
        }
        "control" => ClientFrame::Control(fields(&id, "control", map)?),
        "ping" => {
            let NoFields {} = fields(&id, "ping", map)?;
            ClientFrame::Ping
        }
        other => {
            return Err(FrameError::invalid(
                &id,
                format!("unknown frame type `{other}`: expected {CLIENT_TYPES}"),
            ));
        }
    };
    Ok(ClientMessage { id, frame })
}

/// Deserializes the frame's remaining keys, naming the path of the first bad value.
fn fields<T: for<'de> Deserialize<'de>>(
    id: &Option<RequestId>,
    kind: &str,
    map: Map<String, Value>,
) -> Result<T, FrameError> {
    crate::core::de::from_value(Value::Object(map)).map_err(|message| {
        // `from_value` puts the path first when it knows one (`event.health: ...`).
        let message = match crate::core::de::split_path(&message) {
            Some((path, rest)) => format!("invalid `{kind}` frame at {path}: {rest}"),
            None => format!("invalid `{kind}` frame: {message}"),
        };
        FrameError::invalid(id, message)
    })
}

/// Where a `lagged` notice comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LagSource {
    /// The event broadcast overran this client: `skipped` events are gone.
    Events,
    /// The session's bounded trigger log dropped `skipped` records before they were sent.
    Triggers,
}

impl LagSource {
    /// Label value for metrics.
    pub fn as_str(self) -> &'static str {
        match self {
            LagSource::Events => "events",
            LagSource::Triggers => "triggers",
        }
    }
}

/// One trigger instant of one follower in a `state` frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TriggerInstant {
    /// Simulated time of the sample, s.
    pub t: f64,
    /// Sample index.
    pub step: u64,
    /// Follower id.
    pub vehicle: u32,
    /// Which of the six channels fired (surge, sway, heave, roll, pitch, yaw).
    pub channels: [bool; 6],
}

/// A decimated view of the latest snapshot.
#[derive(Debug, Serialize)]
pub struct StateFrame<'a> {
    /// Simulated time, s.
    pub t: f64,
    /// Samples done.
    pub step: u64,
    /// Samples in the run.
    pub total_steps: u64,
    /// Leader pose η_d (m, rad; earth frame).
    pub leader: &'a [f64; 6],
    /// Current velocity, m/s, NED.
    pub current: &'a [f64; 3],
    /// The subscribed followers, in scenario order.
    pub vehicles: Vec<&'a VehicleState>,
    /// Every trigger instant of the subscribed followers since the previous state frame.
    pub triggers: Vec<TriggerInstant>,
}

/// What an `ack` confirms.
#[derive(Debug, Serialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum Ack<'a> {
    /// A `subscribe` took effect.
    Subscribe {
        /// Rate now in force, Hz.
        rate_hz: f64,
        /// Vehicles now streamed.
        vehicles: &'a [u32],
    },
    /// A `control` was applied; the session as it now stands.
    Control {
        /// The session.
        session: &'a SessionInfo,
    },
    /// An `inject` was accepted.
    Inject {
        /// Sample it applies (or applied) at.
        step: u64,
        /// That sample's time, s.
        at: f64,
        /// Log entries it produced now (they also arrive as `event` frames).
        applied: usize,
    },
}

/// The `error` frame's body: the HTTP envelope's inner object.
#[derive(Debug, Serialize)]
pub struct ErrorBody<'a> {
    /// Stable code.
    pub code: &'a str,
    /// For people.
    pub message: &'a str,
}

/// Every frame the server sends, tagged by `type`.
#[derive(Debug, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerFrame<'a> {
    /// First frame on every connection.
    Hello {
        /// [`PROTOCOL_VERSION`].
        protocol: u32,
        /// The session.
        session: &'a SessionInfo,
        /// Follower ids streamed.
        vehicles: &'a [u32],
        /// Every follower id of the session.
        all_vehicles: &'a [u32],
        /// State frames per second.
        rate_hz: f64,
        /// Largest client frame accepted, bytes.
        max_message_bytes: usize,
    },
    /// The latest snapshot, decimated and filtered.
    State(StateFrame<'a>),
    /// An applied event or a reconfiguration (a log entry).
    Event(&'a LogEntry),
    /// The session's lifecycle state or mode changed.
    Status {
        /// The session.
        session: &'a SessionInfo,
    },
    /// Frames this client could not be sent.
    Lagged {
        /// What was lost.
        source: LagSource,
        /// How many.
        skipped: u64,
    },
    /// A client frame was done.
    Ack {
        /// The client frame's id.
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<&'a RequestId>,
        /// What was done.
        #[serde(flatten)]
        ack: Ack<'a>,
    },
    /// Answer to `ping`.
    Pong {
        /// The ping's id.
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<&'a RequestId>,
    },
    /// A client frame was refused; the connection stays open.
    Error {
        /// The client frame's id, when it could be read.
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<&'a RequestId>,
        /// Code and message.
        error: ErrorBody<'a>,
    },
}

impl ServerFrame<'_> {
    /// The frame's JSON text.
    pub fn to_json(&self) -> String {
        // Every field is a plain struct, number or string: serialization cannot fail.
        serde_json::to_string(self).expect("server frames serialize")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn parse(v: Value) -> Result<ClientMessage, FrameError> {
        parse_client_frame(&v.to_string())
    }

    #[test]
    fn client_frames_parse() {
        let m =
            parse(json!({"type": "subscribe", "rate_hz": 5, "vehicles": [1, 3], "id": 7})).unwrap();
        assert_eq!(m.id, Some(RequestId::Number(7)));
        assert_eq!(
            m.frame,
            ClientFrame::Subscribe {
                rate_hz: Some(5.0),
                vehicles: Some(Some(vec![1, 3]))
            }
        );
        let m = parse(json!({"type": "subscribe", "vehicles": null})).unwrap();
        assert_eq!(
            m.frame,
            ClientFrame::Subscribe {
                rate_hz: None,
                vehicles: Some(None)
            }
        );
        let m = parse(json!({"type": "subscribe", "rate_hz": 1})).unwrap();
        assert_eq!(
            m.frame,
            ClientFrame::Subscribe {
                rate_hz: Some(1.0),
                vehicles: None
            }
        );
        let m = parse(json!({"type": "inject", "event": {"kind": "comm_loss", "vehicle": 1}, "at": 20.5, "id": "a"}))
            .unwrap();
        assert_eq!(m.id, Some(RequestId::Text("a".into())));
        assert_eq!(
            m.frame,
            ClientFrame::Inject {
                event: Event::CommLoss { vehicle: 1 },
                at: Some(20.5)
            }
        );
        let m = parse(json!({"type": "control", "action": "step", "steps": 10})).unwrap();
        assert_eq!(
            m.frame,
            ClientFrame::Control(ControlAction::Step { steps: 10 })
        );
        let m = parse(json!({"type": "control", "action": "pause"})).unwrap();
        assert_eq!(m.frame, ClientFrame::Control(ControlAction::Pause {}));
        assert_eq!(
            parse(json!({"type": "ping"})).unwrap().frame,
            ClientFrame::Ping
        );
    }

    #[test]
    fn bad_frames_say_what_and_where() {
        let e = parse_client_frame("{nope").unwrap_err();
        assert_eq!(e.code, "malformed_json");
        let e = parse(json!([1, 2])).unwrap_err();
        assert_eq!(e.code, "invalid_input");
        let e = parse(json!({"type": "fly", "id": 3})).unwrap_err();
        assert_eq!(e.id, Some(RequestId::Number(3)));
        assert!(
            e.message.contains("unknown frame type `fly`"),
            "{}",
            e.message
        );
        let e = parse(json!({"rate_hz": 3})).unwrap_err();
        assert!(e.message.contains("missing `type`"), "{}", e.message);
        let e = parse(json!({"type": "subscribe", "rate_hz": 0})).unwrap_err();
        assert!(
            e.message.starts_with("rate_hz: must be between"),
            "{}",
            e.message
        );
        let e = parse(json!({"type": "subscribe", "rate_hz": 61})).unwrap_err();
        assert_eq!(e.code, "invalid_input");
        let e = parse(json!({"type": "subscribe", "vehicles": ["x"]})).unwrap_err();
        assert!(e.message.contains("at vehicles[0]"), "{}", e.message);
        let e = parse(json!({"type": "subscribe", "rate": 3})).unwrap_err();
        assert!(e.message.contains("unknown field `rate`"), "{}", e.message);
        let e = parse(json!({"type": "inject", "event": {"kind": "comm_loss"}})).unwrap_err();
        assert!(
            e.message.contains("invalid `inject` frame"),
            "{}",
            e.message
        );
        // The event's time is a core rule (scenario::event_sample): the frame decodes, the
        // session refuses it with the same message as REST.
        assert!(
            parse(
                json!({"type": "inject", "event": {"kind": "comm_loss", "vehicle": 1}, "at": -1})
            )
            .is_ok()
        );
        // A non-numeric `at` is the frame's to refuse, with the field named.
        let e = parse(
            json!({"type": "inject", "event": {"kind": "comm_loss", "vehicle": 1}, "at": "soon"}),
        )
        .unwrap_err();
        assert!(e.message.contains("at"), "{}", e.message);
        let e = parse(json!({"type": "control", "action": "fly"})).unwrap_err();
        assert!(
            e.message.contains("invalid `control` frame"),
            "{}",
            e.message
        );
        let e = parse(json!({"type": "ping", "x": 1})).unwrap_err();
        assert!(e.message.contains("unknown field `x`"), "{}", e.message);
        let e = parse(json!({"type": "ping", "id": {"a": 1}})).unwrap_err();
        assert!(e.message.starts_with("id:"), "{}", e.message);
        let e = parse(json!({"type": "ping", "id": "x".repeat(65)})).unwrap_err();
        assert!(e.message.starts_with("id:"), "{}", e.message);
    }

    #[test]
    fn error_frames_carry_the_envelope_body_and_the_id() {
        let e = FrameError::new(
            Some(RequestId::Number(4)),
            ErrorCode::Conflict,
            "not running",
        );
        let v: Value = serde_json::from_str(&e.to_json()).unwrap();
        assert_eq!(
            v,
            json!({"type": "error", "id": 4, "error": {"code": "conflict", "message": "not running"}})
        );
        let e = FrameError {
            id: None,
            code: BUSY,
            message: "slow down".into(),
        };
        let v: Value = serde_json::from_str(&e.to_json()).unwrap();
        assert_eq!(
            v,
            json!({"type": "error", "error": {"code": "busy", "message": "slow down"}})
        );
    }

    #[test]
    fn acks_flatten_their_command() {
        let id = RequestId::Text("s1".into());
        let v: Value = serde_json::from_str(
            &ServerFrame::Ack {
                id: Some(&id),
                ack: Ack::Subscribe {
                    rate_hz: 5.0,
                    vehicles: &[1, 2],
                },
            }
            .to_json(),
        )
        .unwrap();
        assert_eq!(
            v,
            json!({"type": "ack", "id": "s1", "command": "subscribe", "rate_hz": 5.0, "vehicles": [1, 2]})
        );
        let v: Value = serde_json::from_str(
            &ServerFrame::Ack {
                id: None,
                ack: Ack::Inject {
                    step: 10,
                    at: 0.1,
                    applied: 2,
                },
            }
            .to_json(),
        )
        .unwrap();
        assert_eq!(
            v,
            json!({"type": "ack", "command": "inject", "step": 10, "at": 0.1, "applied": 2})
        );
        let v: Value = serde_json::from_str(
            &ServerFrame::Lagged {
                source: LagSource::Events,
                skipped: 3,
            }
            .to_json(),
        )
        .unwrap();
        assert_eq!(
            v,
            json!({"type": "lagged", "source": "events", "skipped": 3})
        );
    }

    #[test]
    fn event_frames_are_the_log_entry_with_a_type() {
        let entry = LogEntry {
            t: 20.0,
            step: 2000,
            event: Some(Event::CommLoss { vehicle: 1 }),
            reconfiguration: None,
            injected: true,
        };
        let v: Value = serde_json::from_str(&ServerFrame::Event(&entry).to_json()).unwrap();
        assert_eq!(
            v,
            json!({"type": "event", "t": 20.0, "step": 2000, "event": {"kind": "comm_loss", "vehicle": 1}, "injected": true})
        );
    }
}

//! MCAP recordings of a run: the channels of [`crate::signals`], one message per follower
//! and recorded sample on the signal channels, the event log on its own channel, and the
//! geometry (`/tf`, `/scene`) at most every [`GEOMETRY_PERIOD_NS`] of simulated time and
//! whenever the tree or a follower's status changes. A run over the acoustic channel adds
//! `/auvswarm/comms`, one message per resolved packet at the end of its reception; an
//! ideal run's recording declares no such channel, so it is what it was before the channel.
//!
//! Log and publish times are simulated time in nanoseconds (t = 0 is the start of the
//! run), so a recording carries no wall-clock time and the same scenario, seed and events
//! give the same bytes. Messages are written in time order; at equal times the events
//! come first, since the engine applies them before it resolves the packets due and
//! records the sample; a packet comes before the sample that resolved it. Chunks are
//! not compressed (no C compression library is linked).
//!
//! A `Metadata` record named `auvswarm` carries the scenario as run (JSON, seed inside),
//! the seed, the injected events (JSON), the crate version and the time and frame
//! conventions; for an acoustic run also `packets_not_recorded`, the resolved packets older
//! than those the run kept ([`crate::core::sim::PACKET_LOG_CAP`]), which the recording lacks.

use std::collections::BTreeMap;
use std::io::{Cursor, Seek, Write};

use crate::core::scenario::{Scenario, ScheduledEvent};
use crate::core::sim::{LogEntry, PacketRecord, VehicleState};
use crate::signals::{
    self, Control, MESSAGE_ENCODING, Observer, Packet, SCHEMA_ENCODING, StateMessage, Topic,
    Trigger, VehicleView, time_ns,
};

/// Shortest simulated time between two geometry messages, ns (20 Hz).
pub const GEOMETRY_PERIOD_NS: u64 = 50_000_000;
/// Name of the metadata record.
pub const METADATA_NAME: &str = "auvswarm";

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The MCAP writer or the sink failed.
    #[error("writing the MCAP recording: {0}")]
    Mcap(#[from] mcap::McapError),
}

impl RecordingError {
    /// Whether the sink ran out of room (a full disk, or a file-size limit).
    pub fn is_out_of_space(&self) -> bool {
        let RecordingError::Mcap(mcap::McapError::Io(e)) = self else {
            return false;
        };
        e.kind() == std::io::ErrorKind::StorageFull || e.kind() == std::io::ErrorKind::FileTooLarge
    }
}

/// What a recording is made of, besides the telemetry rows.
#[derive(Debug, Clone, Copy)]
pub struct RecordingInput<'a> {
    /// The scenario as run (seed inside).
    pub scenario: &'a Scenario,
    /// Events injected at run time (empty for headless runs).
    pub injected: &'a [ScheduledEvent],
    /// The event log, in order.
    pub log: &'a [LogEntry],
    /// The acoustic channel's resolved packets in resolution order, and how many older ones
    /// the run did not keep; `None` on the ideal channel (no `/auvswarm/comms` channel).
    pub packets: Option<(&'a [PacketRecord], u64)>,
}

/// One message due before a sample: an event-log entry or a packet.
enum Due<'a> {
    Event(&'a LogEntry),
    Packet(&'a PacketRecord),
}

/// The event log and the packets merged in log-time order, events first at equal times.
struct Timeline<'a> {
    log: std::iter::Peekable<std::slice::Iter<'a, LogEntry>>,
    packets: std::iter::Peekable<std::slice::Iter<'a, PacketRecord>>,
}

impl<'a> Timeline<'a> {
    /// The next message logged at or before `ns` (all that remain when `None`).
    fn next_until(&mut self, ns: Option<u64>) -> Option<Due<'a>> {
        let within = |t: u64| ns.is_none_or(|ns| t <= ns);
        let event = self.log.peek().map(|e| time_ns(e.t)).filter(|&t| within(t));
        let packet = self
            .packets
            .peek()
            .map(|p| time_ns(p.at))
            .filter(|&t| within(t));
        match (event, packet) {
            (Some(e), Some(p)) if p < e => self.packets.next().map(Due::Packet),
            (Some(_), _) => self.log.next().map(Due::Event),
            (None, Some(_)) => self.packets.next().map(Due::Packet),
            (None, None) => None,
        }
    }
}

/// What decides whether the geometry changed: each follower's parent and status.
type TreeStatus = Vec<(Option<u32>, bool)>;

struct Channels {
    ids: BTreeMap<Topic, u16>,
    sequence: BTreeMap<Topic, u32>,
}

impl Channels {
    fn add<W: Write + Seek>(
        w: &mut mcap::Writer<W>,
        acoustic: bool,
    ) -> Result<Self, RecordingError> {
        let mut ids = BTreeMap::new();
        let extra = if acoustic { &Topic::ACOUSTIC[..] } else { &[] };
        for topic in Topic::ALL.into_iter().chain(extra.iter().copied()) {
            let spec = topic.spec();
            let schema = w.add_schema(spec.schema_name, SCHEMA_ENCODING, spec.schema.as_bytes())?;
            let id = w.add_channel(schema, spec.name, MESSAGE_ENCODING, &BTreeMap::new())?;
            ids.insert(topic, id);
        }
        Ok(Channels {
            ids,
            sequence: BTreeMap::new(),
        })
    }

    fn write<W: Write + Seek>(
        &mut self,
        w: &mut mcap::Writer<W>,
        topic: Topic,
        ns: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let seq = self.sequence.entry(topic).or_insert(0);
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.ids[&topic],
                sequence: *seq,
                log_time: ns,
                publish_time: ns,
            },
            data,
        )?;
        *seq += 1;
        Ok(())
    }

    fn write_due<W: Write + Seek>(
        &mut self,
        w: &mut mcap::Writer<W>,
        due: Due<'_>,
    ) -> Result<(), RecordingError> {
        match due {
            Due::Event(e) => self.write(w, Topic::Events, time_ns(e.t), &signals::event_json(e)),
            Due::Packet(p) => self.write(
                w,
                Topic::Comms,
                time_ns(p.at),
                &signals::to_json(&Packet::new(p)),
            ),
        }
    }
}

/// The metadata record's entries.
pub fn metadata(scenario: &Scenario, injected: &[ScheduledEvent]) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert(
        "scenario".into(),
        serde_json::to_string(scenario).expect("scenarios serialise"),
    );
    m.insert("seed".into(), scenario.seed.to_string());
    m.insert(
        "injected_events".into(),
        serde_json::to_string(injected).expect("events serialise"),
    );
    m.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    m.insert(
        "log_time".into(),
        "simulated time since the start of the run, ns".into(),
    );
    m.insert(
        "frames".into(),
        "world (ENU, display) -> ned (earth, north-east-down) -> leader, auv<id> (body, forward-starboard-down)"
            .into(),
    );
    m
}

/// Writes the recording of `input` and `rows` (oldest first, one per follower and sample,
/// as the engine keeps them; borrowed, or owned as a streamed download hands them over)
/// into `sink` and returns it.
pub fn write<W: Write + Seek, R: std::borrow::Borrow<VehicleState>>(
    sink: W,
    input: RecordingInput<'_>,
    rows: impl IntoIterator<Item = R>,
) -> Result<W, RecordingError> {
    let options = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .library(format!("auvswarm/{}", env!("CARGO_PKG_VERSION")));
    let mut w = options.create(sink)?;
    let mut channels = Channels::add(&mut w, input.packets.is_some())?;
    let mut entries = metadata(input.scenario, input.injected);
    if let Some((_, not_kept)) = input.packets {
        entries.insert("packets_not_recorded".into(), not_kept.to_string());
    }
    // First, so a reader that streams the file meets the scenario before the data.
    w.write_metadata(&mcap::records::Metadata {
        name: METADATA_NAME.into(),
        metadata: entries,
    })?;
    let scenario = input.scenario;
    let ts = scenario.ts_s;
    let tau_max = scenario.tau_max;

    let mut timeline = Timeline {
        log: input.log.iter().peekable(),
        packets: input.packets.map_or(&[][..], |(p, _)| p).iter().peekable(),
    };
    let mut last_geometry: Option<(u64, TreeStatus)> = None;
    let mut views = Vec::new();
    let mut sample: Vec<R> = Vec::new();
    let mut rows = rows.into_iter().peekable();
    while let Some(first) = rows.next() {
        // One sample: the consecutive rows of the same time (one per follower).
        let t = first.borrow().t;
        sample.clear();
        sample.push(first);
        while let Some(r) = rows.next_if(|r| r.borrow().t == t) {
            sample.push(r);
        }
        let ns = time_ns(t);
        let step = (t / ts).round() as u64;
        while let Some(due) = timeline.next_until(Some(ns)) {
            channels.write_due(&mut w, due)?;
        }
        for r in sample.iter().map(R::borrow) {
            channels.write(
                &mut w,
                Topic::State,
                ns,
                &signals::to_json(&StateMessage::new(r)),
            )?;
            channels.write(
                &mut w,
                Topic::Control,
                ns,
                &signals::to_json(&Control::new(r, &tau_max)),
            )?;
            channels.write(
                &mut w,
                Topic::Observer,
                ns,
                &signals::to_json(&Observer::new(r)),
            )?;
            if let Some(trigger) = Trigger::new(r, step) {
                channels.write(&mut w, Topic::Triggers, ns, &signals::to_json(&trigger))?;
            }
        }
        views.clear();
        views.extend(sample.iter().map(|r| VehicleView::new(r.borrow())));
        let status: TreeStatus = views.iter().map(|v| (v.parent, v.active)).collect();
        let due = match &last_geometry {
            None => true,
            Some((at, last)) => ns >= at + GEOMETRY_PERIOD_NS || *last != status,
        };
        if due {
            let (eta_d, _, _) = scenario.leader.evaluate(t);
            let leader: [f64; 6] = std::array::from_fn(|k| eta_d[k]);
            channels.write(
                &mut w,
                Topic::Tf,
                ns,
                &signals::frame_transforms(ns, &leader, &views),
            )?;
            channels.write(
                &mut w,
                Topic::Scene,
                ns,
                &signals::scene_update(ns, &leader, &views, None),
            )?;
            last_geometry = Some((ns, status));
        }
    }
    while let Some(due) = timeline.next_until(None) {
        channels.write_due(&mut w, due)?;
    }
    w.finish()?;
    Ok(w.into_inner())
}

/// The recording as bytes.
pub fn to_bytes<R: std::borrow::Borrow<VehicleState>>(
    input: RecordingInput<'_>,
    rows: impl IntoIterator<Item = R>,
) -> Result<Vec<u8>, RecordingError> {
    Ok(write(Cursor::new(Vec::new()), input, rows)?.into_inner())
}

/// Writes the recording of a finished (or stopped) headless simulation to `path`.
pub fn write_file(
    path: &std::path::Path,
    sim: &crate::core::sim::Simulation,
) -> anyhow::Result<()> {
    use anyhow::Context as _;
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    // The engine keeps its packets in a ring; the recording reads them as one slice.
    let packets = sim
        .packets()
        .map(|(kept, not_kept)| (kept.iter().cloned().collect::<Vec<_>>(), not_kept));
    let sink = write(
        std::io::BufWriter::new(file),
        RecordingInput {
            scenario: sim.scenario(),
            injected: &[],
            log: sim.event_log(),
            packets: packets.as_ref().map(|(p, n)| (&p[..], *n)),
        },
        sim.telemetry(),
    )?;
    sink.into_inner()
        .map_err(|e| e.into_error())
        .and_then(|f| f.sync_all())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

//! The `/metrics` values read at scrape time rather than counted as they happen: readiness,
//! large solves in flight, sessions by state, steps run (a counter that survives deleted
//! sessions), aggregate steps per second and the achieved real-time factor of running
//! sessions. Registered with the registry as a `prometheus-client` collector.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeGaugeValue, EncodeMetric};
use prometheus_client::metrics::MetricType;
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::gauge::ConstGauge;
use tokio::sync::Semaphore;

use crate::session::{
    RunMode, SessionInfo, SessionManager, SessionState, SweepManager, SweepState,
};

/// What the registry cannot tell at scrape time: the steps of sessions already deleted.
#[derive(Debug, Default, Clone)]
pub struct SessionMetrics {
    retired_steps: Arc<AtomicU64>,
}

impl SessionMetrics {
    /// Remembers the steps a deleted session ran, so `steps_total` never goes down.
    pub fn retire(&self, steps: u64) {
        self.retired_steps.fetch_add(steps, Ordering::Relaxed);
    }
}

/// Reads the server's state on every scrape.
pub struct AtScrape {
    /// `AppState`'s readiness flag.
    pub ready: Arc<AtomicBool>,
    /// The permits bounding large solves, and how many there are.
    pub solve_permits: (Arc<Semaphore>, usize),
    /// The session registry.
    pub sessions: SessionManager,
    /// The sweep registry.
    pub sweeps: SweepManager,
    /// The steps of deleted sessions.
    pub retired: SessionMetrics,
}

impl std::fmt::Debug for AtScrape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AtScrape").finish_non_exhaustive()
    }
}

fn gauge<N: EncodeGaugeValue>(
    encoder: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    value: N,
) -> Result<(), std::fmt::Error> {
    let metric = ConstGauge::new(value);
    metric.encode(encoder.encode_descriptor(name, help, None, MetricType::Gauge)?)
}

impl Collector for AtScrape {
    fn encode(&self, mut encoder: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        gauge(
            &mut encoder,
            "auvswarm_ready",
            "Whether the server accepts new work (1) or is shutting down (0).",
            i64::from(self.ready.load(Ordering::Acquire)),
        )?;
        let (permits, total) = &self.solve_permits;
        let in_flight = total.saturating_sub(permits.available_permits());
        gauge(
            &mut encoder,
            "auvswarm_algorithm_solves_in_flight",
            "Large algorithm solves running now.",
            in_flight as i64,
        )?;

        let sessions = self.sessions.counts_by_state();
        by_state(
            &mut encoder,
            "auvswarm_sessions",
            "Sessions in the registry, by state.",
            SessionState::ALL
                .iter()
                .map(|st| (st.as_str(), sessions.get(st).copied().unwrap_or(0))),
        )?;
        let sweeps = self.sweeps.counts_by_state();
        by_state(
            &mut encoder,
            "auvswarm_sweeps",
            "Sweeps in the registry, by state.",
            SweepState::ALL
                .iter()
                .map(|st| (st.as_str(), sweeps.get(st).copied().unwrap_or(0))),
        )?;

        let usage = self.sessions.budget_usage();
        gauge(
            &mut encoder,
            "auvswarm_telemetry_budget_bytes",
            "The server's budget for kept telemetry (--max-telemetry-bytes).",
            usage.budget as i64,
        )?;
        gauge(
            &mut encoder,
            "auvswarm_telemetry_reserved_bytes",
            "Kept telemetry reserved by the loaded sessions: what their runs can keep at most.",
            usage.reserved as i64,
        )?;
        by_state(
            &mut encoder,
            "auvswarm_sessions_residency",
            "Sessions loaded in memory, and ones in the store only (rebuilt by replay when asked for).",
            [("loaded", usage.loaded), ("dormant", usage.dormant)].into_iter(),
        )?;
        for (name, help, value) in [
            (
                "auvswarm_sessions_unloaded",
                "Ended sessions unloaded from memory to the store (idle, or to make room).",
                usage.unloaded_total,
            ),
            (
                "auvswarm_sessions_expired",
                "Ended sessions deleted by the retention (--retain-finished).",
                usage.expired_total,
            ),
        ] {
            ConstCounter::new(value).encode(encoder.encode_descriptor(
                name,
                help,
                None,
                MetricType::Counter,
            )?)?;
        }

        let sessions = self.sessions.list();
        let live: u64 = sessions.iter().map(|s| s.step).sum();
        let steps = ConstCounter::new(live + self.retired.retired_steps.load(Ordering::Relaxed));
        steps.encode(encoder.encode_descriptor(
            "auvswarm_session_steps",
            "Control samples run by every session since the server started.",
            None,
            MetricType::Counter,
        )?)?;

        let rate: f64 = sessions
            .iter()
            .filter(|s| s.state == SessionState::Running)
            .filter_map(steps_per_second)
            // A fold from +0.0: `sum()` of no f64 is -0.0, which the exposition prints as "-0".
            .fold(0.0, |total, rate| total + rate);
        gauge(
            &mut encoder,
            "auvswarm_session_steps_per_second",
            "Control samples per wall second of the running sessions together (achieved).",
            rate,
        )?;

        let mut family = encoder.encode_descriptor(
            "auvswarm_session_realtime_factor",
            "Achieved simulated seconds per wall second of the running sessions: min, mean and max, by mode.",
            None,
            MetricType::Gauge,
        )?;
        for mode in ["realtime", "fast"] {
            let factors: Vec<f64> = sessions
                .iter()
                .filter(|s| s.state == SessionState::Running && mode_name(&s.mode) == mode)
                .filter_map(|s| s.realtime_factor)
                .filter(|f| f.is_finite())
                .collect();
            if factors.is_empty() {
                continue;
            }
            let min = factors.iter().copied().fold(f64::INFINITY, f64::min);
            let max = factors.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let mean = factors.iter().sum::<f64>() / factors.len() as f64;
            for (stat, v) in [("min", min), ("mean", mean), ("max", max)] {
                let labels = [("mode", mode), ("stat", stat)];
                ConstGauge::new(v).encode(family.encode_family(&labels)?)?;
            }
        }
        Ok(())
    }
}

fn mode_name(mode: &RunMode) -> &'static str {
    match mode {
        RunMode::Realtime { .. } => "realtime",
        RunMode::Fast => "fast",
    }
}

/// Achieved samples per wall second: the real-time factor times samples per simulated second.
fn steps_per_second(s: &SessionInfo) -> Option<f64> {
    let rtf = s.realtime_factor?;
    if s.t > 0.0 && rtf.is_finite() {
        Some(rtf * s.step as f64 / s.t)
    } else {
        None
    }
}

/// One gauge family labelled by `state`, every state given (zeros included, so a dashboard
/// never sees a series vanish).
fn by_state<'a>(
    encoder: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    counts: impl Iterator<Item = (&'a str, usize)>,
) -> std::fmt::Result {
    let mut family = encoder.encode_descriptor(name, help, None, MetricType::Gauge)?;
    for (state, n) in counts {
        ConstGauge::new(n as i64).encode(family.encode_family(&[("state", state)])?)?;
    }
    Ok(())
}

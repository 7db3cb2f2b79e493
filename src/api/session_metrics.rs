//! Session gauges for `/metrics`, read from the registry at scrape time: sessions by
//! state, steps run (a counter that survives deleted sessions), aggregate steps per second
//! and the achieved real-time factor of running sessions.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::session::{RunMode, SessionInfo, SessionManager, SessionState};

/// Every state, in the order the gauge lists them (all are listed, zeros included, so a
/// dashboard never sees a series vanish).
const STATES: [(SessionState, &str); 5] = [
    (SessionState::Created, "created"),
    (SessionState::Running, "running"),
    (SessionState::Paused, "paused"),
    (SessionState::Finished, "finished"),
    (SessionState::Failed, "failed"),
];

/// What the registry cannot tell at scrape time: the steps of sessions already deleted.
#[derive(Debug, Default)]
pub struct SessionMetrics {
    retired_steps: AtomicU64,
}

impl SessionMetrics {
    /// Remembers the steps a deleted session ran, so `steps_total` never goes down.
    pub fn retire(&self, steps: u64) {
        self.retired_steps.fetch_add(steps, Ordering::Relaxed);
    }

    /// Appends the session families to a Prometheus text exposition.
    pub fn render(&self, manager: &SessionManager, out: &mut String) {
        let counts = manager.counts_by_state();
        out.push_str("# HELP auvswarm_sessions Sessions in the registry, by state.\n");
        out.push_str("# TYPE auvswarm_sessions gauge\n");
        for (state, name) in STATES {
            let n = counts.get(&state).copied().unwrap_or(0);
            let _ = writeln!(out, "auvswarm_sessions{{state=\"{name}\"}} {n}");
        }

        let sessions = manager.list();
        let live: u64 = sessions.iter().map(|s| s.step).sum();
        out.push_str("# HELP auvswarm_session_steps_total Control samples run by every session since the server started.\n");
        out.push_str("# TYPE auvswarm_session_steps_total counter\n");
        let _ = writeln!(
            out,
            "auvswarm_session_steps_total {}",
            live + self.retired_steps.load(Ordering::Relaxed)
        );

        out.push_str("# HELP auvswarm_session_steps_per_second Control samples per wall second of the running sessions together (achieved).\n");
        out.push_str("# TYPE auvswarm_session_steps_per_second gauge\n");
        let rate: f64 = sessions
            .iter()
            .filter(|s| s.state == SessionState::Running)
            .filter_map(steps_per_second)
            .sum();
        let _ = writeln!(out, "auvswarm_session_steps_per_second {rate}");

        out.push_str("# HELP auvswarm_session_realtime_factor Achieved simulated seconds per wall second of the running sessions: min, mean and max, by mode.\n");
        out.push_str("# TYPE auvswarm_session_realtime_factor gauge\n");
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
                let _ = writeln!(
                    out,
                    "auvswarm_session_realtime_factor{{mode=\"{mode}\",stat=\"{stat}\"}} {v}"
                );
            }
        }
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

//! A small hand-written Prometheus registry: request counters and latency histograms
//! keyed by matched route (bounded cardinality), solve counters, and the text exposition
//! format 0.0.4 rendered at scrape time.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Duration;

/// Upper bounds of the latency buckets, seconds (the `GET /state` goal is p99 <= 10 ms,
/// so the buckets are dense below that).
const LATENCY_BUCKETS: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.0075, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0,
];

/// A cumulative histogram with fixed buckets.
#[derive(Debug, Clone, Default)]
struct Histogram {
    /// Count per bucket (not cumulative; summed at render time), plus one for +Inf.
    counts: [u64; LATENCY_BUCKETS.len() + 1],
    sum: f64,
    count: u64,
}

impl Histogram {
    fn observe(&mut self, seconds: f64) {
        let i = LATENCY_BUCKETS
            .iter()
            .position(|&le| seconds <= le)
            .unwrap_or(LATENCY_BUCKETS.len());
        self.counts[i] += 1;
        self.sum += seconds;
        self.count += 1;
    }

    fn render(&self, out: &mut String, name: &str, labels: &str) {
        let mut cumulative = 0;
        for (i, le) in LATENCY_BUCKETS.iter().enumerate() {
            cumulative += self.counts[i];
            let _ = writeln!(out, "{name}_bucket{{{labels},le=\"{le}\"}} {cumulative}");
        }
        cumulative += self.counts[LATENCY_BUCKETS.len()];
        let _ = writeln!(out, "{name}_bucket{{{labels},le=\"+Inf\"}} {cumulative}");
        let _ = writeln!(out, "{name}_sum{{{labels}}} {}", self.sum);
        let _ = writeln!(out, "{name}_count{{{labels}}} {}", self.count);
    }
}

#[derive(Debug, Default)]
struct Inner {
    /// (method, route, status) -> count.
    requests: BTreeMap<(String, String, u16), u64>,
    /// route -> latency.
    latency: BTreeMap<String, Histogram>,
    /// algorithm -> solve time.
    solves: BTreeMap<&'static str, Histogram>,
}

/// The registry. A std mutex is enough: each update is a map lookup and an add, never
/// held across an `.await`.
#[derive(Debug, Default)]
pub struct Metrics {
    inner: Mutex<Inner>,
    stream: StreamMetrics,
}

/// WebSocket stream counters: plain atomics, updated once per frame without a lock.
#[derive(Debug, Default)]
struct StreamMetrics {
    clients: AtomicUsize,
    frames_sent: AtomicU64,
    /// Indexed like [`LAGGED_KINDS`].
    lagged: [AtomicU64; 3],
}

/// What a lagged frame was: a state frame skipped because the client was still being
/// written to, an event the broadcast overran, a trigger record the session's log dropped.
pub const LAGGED_KINDS: [&str; 3] = ["state", "events", "triggers"];

/// Gauges that live elsewhere and are read at scrape time.
#[derive(Debug, Clone, Copy, Default)]
pub struct Gauges {
    /// 1 while `/readyz` answers 200.
    pub ready: bool,
    /// Large algorithm solves running now.
    pub solves_in_flight: usize,
}

impl Metrics {
    /// Counts one answered request; `route` is the matched route template, never the raw
    /// path, so label cardinality stays bounded.
    pub fn observe_request(&self, method: &str, route: &str, status: u16, latency: Duration) {
        let mut inner = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        *inner
            .requests
            .entry((method.to_owned(), route.to_owned(), status))
            .or_default() += 1;
        inner
            .latency
            .entry(route.to_owned())
            .or_default()
            .observe(latency.as_secs_f64());
    }

    /// Records the algorithm's own solve time (the `solve_ms` of the response).
    pub fn observe_solve(&self, algorithm: &'static str, solve_ms: f64) {
        let mut inner = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        inner
            .solves
            .entry(algorithm)
            .or_default()
            .observe(solve_ms / 1000.0);
    }

    /// Counts a WebSocket client in (pair with [`Metrics::stream_disconnected`]).
    pub fn stream_connected(&self) {
        self.stream.clients.fetch_add(1, Ordering::Relaxed);
    }

    /// Counts a WebSocket client out.
    pub fn stream_disconnected(&self) {
        self.stream.clients.fetch_sub(1, Ordering::Relaxed);
    }

    /// WebSocket clients connected now.
    pub fn stream_clients(&self) -> usize {
        self.stream.clients.load(Ordering::Relaxed)
    }

    /// Counts one frame written to a WebSocket client.
    pub fn stream_frame_sent(&self) {
        self.stream.frames_sent.fetch_add(1, Ordering::Relaxed);
    }

    /// Counts `n` frames a client lagged by; `kind` is one of [`LAGGED_KINDS`].
    pub fn stream_lagged(&self, kind: &str, n: u64) {
        if let Some(i) = LAGGED_KINDS.iter().position(|k| *k == kind) {
            self.stream.lagged[i].fetch_add(n, Ordering::Relaxed);
        }
    }

    /// The text exposition of everything.
    pub fn render(&self, gauges: Gauges) -> String {
        let inner = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let mut out = String::with_capacity(4096);

        out.push_str("# HELP auvswarm_ready Whether the server accepts new work (1) or is shutting down (0).\n");
        out.push_str("# TYPE auvswarm_ready gauge\n");
        let _ = writeln!(out, "auvswarm_ready {}", u8::from(gauges.ready));

        out.push_str("# HELP auvswarm_http_requests_total HTTP requests answered, by method, matched route and status.\n");
        out.push_str("# TYPE auvswarm_http_requests_total counter\n");
        for ((method, route, status), n) in &inner.requests {
            let _ = writeln!(
                out,
                "auvswarm_http_requests_total{{method=\"{}\",route=\"{}\",status=\"{status}\"}} {n}",
                escape(method),
                escape(route)
            );
        }

        out.push_str("# HELP auvswarm_http_request_duration_seconds Time from request to response head, by matched route.\n");
        out.push_str("# TYPE auvswarm_http_request_duration_seconds histogram\n");
        for (route, h) in &inner.latency {
            h.render(
                &mut out,
                "auvswarm_http_request_duration_seconds",
                &format!("route=\"{}\"", escape(route)),
            );
        }

        out.push_str("# HELP auvswarm_algorithm_solve_duration_seconds Wall time of the standalone algorithms alone, by algorithm.\n");
        out.push_str("# TYPE auvswarm_algorithm_solve_duration_seconds histogram\n");
        for (algorithm, h) in &inner.solves {
            h.render(
                &mut out,
                "auvswarm_algorithm_solve_duration_seconds",
                &format!("algorithm=\"{algorithm}\""),
            );
        }

        out.push_str(
            "# HELP auvswarm_algorithm_solves_in_flight Large algorithm solves running now.\n",
        );
        out.push_str("# TYPE auvswarm_algorithm_solves_in_flight gauge\n");
        let _ = writeln!(
            out,
            "auvswarm_algorithm_solves_in_flight {}",
            gauges.solves_in_flight
        );

        out.push_str("# HELP auvswarm_ws_clients WebSocket clients connected now (JSON stream and Foxglove).\n");
        out.push_str("# TYPE auvswarm_ws_clients gauge\n");
        let _ = writeln!(out, "auvswarm_ws_clients {}", self.stream_clients());
        out.push_str(
            "# HELP auvswarm_ws_frames_sent_total Frames written to WebSocket stream clients.\n",
        );
        out.push_str("# TYPE auvswarm_ws_frames_sent_total counter\n");
        let _ = writeln!(
            out,
            "auvswarm_ws_frames_sent_total {}",
            self.stream.frames_sent.load(Ordering::Relaxed)
        );
        out.push_str("# HELP auvswarm_ws_lagged_frames_total Frames WebSocket clients lagged by: state frames skipped while a slow client was written to, events overrun, trigger records dropped.\n");
        out.push_str("# TYPE auvswarm_ws_lagged_frames_total counter\n");
        for (kind, n) in LAGGED_KINDS.iter().zip(&self.stream.lagged) {
            let _ = writeln!(
                out,
                "auvswarm_ws_lagged_frames_total{{kind=\"{kind}\"}} {}",
                n.load(Ordering::Relaxed)
            );
        }
        out
    }
}

/// Label-value escaping of the exposition format: backslash, quote, newline.
fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_buckets_are_cumulative_and_end_with_inf() {
        let m = Metrics::default();
        m.observe_request("GET", "/healthz", 200, Duration::from_micros(300));
        m.observe_request("GET", "/healthz", 200, Duration::from_millis(3));
        m.observe_request("GET", "/healthz", 200, Duration::from_secs(60));
        let text = m.render(Gauges::default());
        assert!(text.contains(
            "auvswarm_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 3"
        ));
        assert!(text.contains(
            "auvswarm_http_request_duration_seconds_bucket{route=\"/healthz\",le=\"0.0005\"} 1"
        ));
        assert!(text.contains(
            "auvswarm_http_request_duration_seconds_bucket{route=\"/healthz\",le=\"0.005\"} 2"
        ));
        assert!(text.contains(
            "auvswarm_http_request_duration_seconds_bucket{route=\"/healthz\",le=\"10\"} 2"
        ));
        assert!(text.contains(
            "auvswarm_http_request_duration_seconds_bucket{route=\"/healthz\",le=\"+Inf\"} 3"
        ));
        assert!(
            text.contains("auvswarm_http_request_duration_seconds_count{route=\"/healthz\"} 3")
        );
    }

    #[test]
    fn every_sample_line_belongs_to_a_declared_family() {
        let m = Metrics::default();
        m.observe_request("POST", "/v1/algorithms/prim", 422, Duration::from_millis(1));
        m.observe_solve("prim", 0.5);
        let text = m.render(Gauges {
            ready: true,
            solves_in_flight: 0,
        });
        let families: Vec<&str> = text
            .lines()
            .filter_map(|l| l.strip_prefix("# TYPE "))
            .filter_map(|l| l.split(' ').next())
            .collect();
        for line in text.lines().filter(|l| !l.starts_with('#')) {
            let name = line.split(['{', ' ']).next().unwrap();
            assert!(
                families.iter().any(|f| name == *f
                    || name
                        .strip_prefix(f)
                        .is_some_and(|s| ["_bucket", "_sum", "_count"].contains(&s))),
                "{line}"
            );
        }
        assert!(text.contains("auvswarm_ready 1"));
    }

    #[test]
    fn label_values_are_escaped() {
        assert_eq!(escape("a\"b\\c\nd"), "a\\\"b\\\\c\\nd");
    }
}

//! The Prometheus registry (`prometheus-client`): request counters and latency histograms
//! keyed by matched route (bounded cardinality), solve histograms, the WebSocket counters,
//! and the values read at scrape time (`super::session_metrics`), rendered in the text
//! exposition format 0.0.4.

use std::time::Duration;

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{EncodeLabelSet, prometheus_text};
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;

/// The `Content-Type` of `GET /metrics`.
pub const CONTENT_TYPE: &str = prometheus_text::CONTENT_TYPE;

/// Upper bounds of the latency buckets, seconds (the `GET /state` goal is p99 <= 10 ms,
/// so the buckets are dense below that).
const LATENCY_BUCKETS: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.0075, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0,
];

/// What a lagged frame was: a state frame skipped because the client was still being
/// written to, an event the broadcast overran, a trigger record the session's log dropped.
pub const LAGGED_KINDS: [&str; 3] = ["state", "events", "triggers"];

/// Why a download ended before its last byte: its client read nothing for the write timeout,
/// closed the connection, the session dropped rows of the cut before they were sent, or the
/// session could no longer answer.
pub const ABANDON_REASONS: [&str; 4] = ["stalled", "disconnected", "evicted", "session"];

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct ReasonLabels {
    reason: &'static str,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RequestLabels {
    method: String,
    route: String,
    status: u16,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RouteLabels {
    route: String,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct AlgorithmLabels {
    algorithm: &'static str,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct KindLabels {
    kind: &'static str,
}

fn latency_histogram() -> Histogram {
    Histogram::new(LATENCY_BUCKETS)
}

/// The registry and handles on the instruments updated as requests and frames go by.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    requests: Family<RequestLabels, Counter>,
    latency: Family<RouteLabels, Histogram, fn() -> Histogram>,
    solves: Family<AlgorithmLabels, Histogram, fn() -> Histogram>,
    ws_clients: Gauge,
    frames_sent: Counter,
    lagged: Family<KindLabels, Counter>,
    downloads_abandoned: Family<ReasonLabels, Counter>,
}

impl Metrics {
    /// A registry whose scrape also reads `at_scrape` (readiness, sessions, solves in flight).
    pub fn new(at_scrape: impl Collector) -> Self {
        let mut registry = Registry::default();
        let requests = Family::<RequestLabels, Counter>::default();
        registry.register(
            "auvswarm_http_requests",
            "HTTP requests answered, by method, matched route and status",
            requests.clone(),
        );
        let latency: Family<RouteLabels, Histogram, fn() -> Histogram> =
            Family::new_with_constructor(latency_histogram);
        registry.register(
            "auvswarm_http_request_duration_seconds",
            "Time from request to response head, by matched route",
            latency.clone(),
        );
        let solves: Family<AlgorithmLabels, Histogram, fn() -> Histogram> =
            Family::new_with_constructor(latency_histogram);
        registry.register(
            "auvswarm_algorithm_solve_duration_seconds",
            "Wall time of the standalone algorithms alone, by algorithm",
            solves.clone(),
        );
        let ws_clients = Gauge::default();
        registry.register(
            "auvswarm_ws_clients",
            "WebSocket clients connected now (JSON stream and Foxglove)",
            ws_clients.clone(),
        );
        let frames_sent = Counter::default();
        registry.register(
            "auvswarm_ws_frames_sent",
            "Frames written to WebSocket stream clients",
            frames_sent.clone(),
        );
        let lagged = Family::<KindLabels, Counter>::default();
        // Every kind from the start, so a dashboard never sees a series appear late.
        for kind in LAGGED_KINDS {
            drop(lagged.get_or_create(&KindLabels { kind }));
        }
        registry.register(
            "auvswarm_ws_lagged_frames",
            "Frames WebSocket clients lagged by: state frames skipped while a slow client was written to, events overrun, trigger records dropped",
            lagged.clone(),
        );
        let downloads_abandoned = Family::<ReasonLabels, Counter>::default();
        for reason in ABANDON_REASONS {
            drop(downloads_abandoned.get_or_create(&ReasonLabels { reason }));
        }
        registry.register(
            "auvswarm_downloads_abandoned",
            "Telemetry downloads ended before their last byte, by reason: the client read nothing for the write timeout (stalled), closed the connection (disconnected), the running session dropped rows of the download before they were sent (evicted), or the session stopped answering (session)",
            downloads_abandoned.clone(),
        );
        registry.register_collector(Box::new(at_scrape));
        Metrics {
            registry,
            requests,
            latency,
            solves,
            ws_clients,
            frames_sent,
            lagged,
            downloads_abandoned,
        }
    }

    /// Counts one download abandoned; `reason` is one of [`ABANDON_REASONS`].
    pub fn download_abandoned(&self, reason: &str) {
        if let Some(reason) = ABANDON_REASONS.iter().find(|r| **r == reason) {
            self.downloads_abandoned
                .get_or_create(&ReasonLabels { reason })
                .inc();
        }
    }

    /// Counts one answered request; `route` is the matched route template, never the raw
    /// path, so label cardinality stays bounded.
    pub fn observe_request(&self, method: &str, route: &str, status: u16, latency: Duration) {
        self.requests
            .get_or_create(&RequestLabels {
                method: method.to_owned(),
                route: route.to_owned(),
                status,
            })
            .inc();
        self.latency
            .get_or_create(&RouteLabels {
                route: route.to_owned(),
            })
            .observe(latency.as_secs_f64());
    }

    /// Records the algorithm's own solve time (the `solve_ms` of the response).
    pub fn observe_solve(&self, algorithm: &'static str, solve_ms: f64) {
        self.solves
            .get_or_create(&AlgorithmLabels { algorithm })
            .observe(solve_ms / 1000.0);
    }

    /// Counts a WebSocket client in (pair with [`Metrics::stream_disconnected`]).
    pub fn stream_connected(&self) {
        self.ws_clients.inc();
    }

    /// Counts a WebSocket client out.
    pub fn stream_disconnected(&self) {
        self.ws_clients.dec();
    }

    /// Counts one frame written to a WebSocket client.
    pub fn stream_frame_sent(&self) {
        self.frames_sent.inc();
    }

    /// Counts `n` frames a client lagged by; `kind` is one of [`LAGGED_KINDS`].
    pub fn stream_lagged(&self, kind: &str, n: u64) {
        if let Some(kind) = LAGGED_KINDS.iter().find(|k| **k == kind) {
            self.lagged.get_or_create(&KindLabels { kind }).inc_by(n);
        }
    }

    /// The text exposition of everything.
    pub fn render(&self) -> String {
        let mut out = String::with_capacity(4096);
        prometheus_text::encode(&mut out, &self.registry).expect("writing to a String cannot fail");
        out
    }
}

#[cfg(test)]
mod tests {
    use prometheus_client::encoding::DescriptorEncoder;

    use super::*;

    #[derive(Debug)]
    struct Nothing;

    impl Collector for Nothing {
        fn encode(&self, _: DescriptorEncoder) -> Result<(), std::fmt::Error> {
            Ok(())
        }
    }

    #[test]
    fn histogram_buckets_are_cumulative_and_end_with_inf() {
        let m = Metrics::new(Nothing);
        m.observe_request("GET", "/healthz", 200, Duration::from_micros(300));
        m.observe_request("GET", "/healthz", 200, Duration::from_millis(3));
        m.observe_request("GET", "/healthz", 200, Duration::from_secs(60));
        let text = m.render();
        assert!(
            text.contains(
                "auvswarm_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 3"
            ),
            "{text}"
        );
        let bucket = |le: &str| {
            text.lines()
                .find(|l| {
                    l.starts_with(&format!(
                        "auvswarm_http_request_duration_seconds_bucket{{route=\"/healthz\",le=\"{le}"
                    ))
                })
                .and_then(|l| l.rsplit(' ').next())
                .map(str::to_owned)
        };
        assert_eq!(bucket("0.0005").as_deref(), Some("1"), "{text}");
        assert_eq!(bucket("0.005").as_deref(), Some("2"), "{text}");
        assert_eq!(bucket("10").as_deref(), Some("2"), "{text}");
        assert_eq!(bucket("+Inf").as_deref(), Some("3"), "{text}");
        assert!(
            text.contains("auvswarm_http_request_duration_seconds_count{route=\"/healthz\"} 3"),
            "{text}"
        );
    }

    #[test]
    fn every_sample_line_belongs_to_a_declared_family() {
        let m = Metrics::new(Nothing);
        m.observe_request("POST", "/v1/algorithms/prim", 422, Duration::from_millis(1));
        m.observe_solve("prim", 0.5);
        m.stream_lagged("events", 2);
        let text = m.render();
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
        assert!(text.contains("auvswarm_ws_lagged_frames_total{kind=\"events\"} 2"));
        assert!(text.contains("auvswarm_ws_lagged_frames_total{kind=\"triggers\"} 0"));
        assert!(
            !text.contains(".."),
            "help texts end with one period: {text}"
        );
    }

    #[test]
    fn label_values_are_escaped() {
        let m = Metrics::new(Nothing);
        m.observe_request("GET", "a\"b\\c\nd", 200, Duration::ZERO);
        assert!(
            m.render().contains(r#"route="a\"b\\c\nd""#),
            "{}",
            m.render()
        );
    }
}

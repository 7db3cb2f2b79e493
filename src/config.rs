//! Server configuration: every flag of `auvswarm serve`, each also read from an
//! `AUVSWARM_*` environment variable, with the documented defaults as constants.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use crate::session::{Retention, SessionLimits, SweepLimits};

/// Default listen address: loopback only, so a bare `cargo run` never exposes the service.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8080";
/// Default request-body limit for every route but the standalone algorithms: 1 MiB.
pub const DEFAULT_MAX_BODY_BYTES: usize = 1 << 20;
/// Default request-body limit for `/v1/algorithms/*`: 64 MiB, enough for a
/// 2000 x 2000 cost matrix written with full `f64` precision.
pub const DEFAULT_MAX_MATRIX_BODY_BYTES: usize = 64 << 20;
/// Default largest row or column count of a cost matrix.
pub const DEFAULT_MAX_MATRIX_DIM: usize = 2000;
/// Default largest number of points in a Prim request given by positions
/// (O(n^2) distance evaluations but no n x n matrix, so it can exceed the matrix limit).
pub const DEFAULT_MAX_POINTS: usize = 10_000;
/// Default largest WebSocket message a client may send, bytes (client frames are small
/// commands; a formation change with a few hundred slots fits).
pub const DEFAULT_WS_MAX_MESSAGE_BYTES: usize = 64 << 10;
/// Default bound on writing one frame to a WebSocket client, seconds; a client that does
/// not read for that long is disconnected.
pub const DEFAULT_WS_WRITE_TIMEOUT_SECS: f64 = 10.0;
/// Default bound on a telemetry download's client reading nothing, seconds; past it the
/// download is abandoned and its connection dropped.
pub const DEFAULT_DOWNLOAD_WRITE_TIMEOUT_SECS: f64 = 10.0;
/// Default number of large algorithm solves that may run at once (one per core here).
pub const DEFAULT_MAX_CONCURRENT_SOLVES: usize = 2;
/// Default time budget of one HTTP request, seconds.
pub const DEFAULT_REQUEST_TIMEOUT_SECS: u64 = 30;
/// Default pause between readiness going off and the listener closing, seconds
/// (lets a load balancer see `/readyz` fail before connections are refused).
pub const DEFAULT_DRAIN_SECS: f64 = 0.0;
/// Default bound on the whole graceful shutdown after the listener closes, seconds.
pub const DEFAULT_SHUTDOWN_TIMEOUT_SECS: f64 = 10.0;

/// Default data directory, relative to the working directory.
pub const DEFAULT_DATA_DIR: &str = "auvswarm-data";

/// Log output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line, for log shippers.
    Json,
}

/// Everything `auvswarm serve` can be told. `Config::default()` is what no flags and no
/// environment give, with one difference: it is `ephemeral`, so a library user or a test
/// that builds a server never writes into its working directory.
#[derive(Debug, Clone, clap::Args)]
pub struct Config {
    /// Address to listen on.
    #[arg(long, env = "AUVSWARM_ADDR", default_value = DEFAULT_ADDR)]
    pub addr: SocketAddr,

    /// Bearer token required on every route but /healthz, /readyz and the dashboard's static files; unset = no auth.
    #[arg(long, env = "AUVSWARM_TOKEN", hide_env_values = true)]
    pub token: Option<String>,

    /// Origins allowed by CORS, comma-separated, or `*` for any; empty = no CORS headers.
    #[arg(long, env = "AUVSWARM_CORS_ORIGINS", value_delimiter = ',', value_parser = parse_origin)]
    pub cors_origins: Vec<String>,

    /// Largest request body, bytes (all routes but /v1/algorithms/*).
    #[arg(long, env = "AUVSWARM_MAX_BODY_BYTES", default_value_t = DEFAULT_MAX_BODY_BYTES)]
    pub max_body_bytes: usize,

    /// Largest request body on /v1/algorithms/*, bytes.
    #[arg(long, env = "AUVSWARM_MAX_MATRIX_BODY_BYTES", default_value_t = DEFAULT_MAX_MATRIX_BODY_BYTES)]
    pub max_matrix_body_bytes: usize,

    /// Largest row or column count of a cost matrix.
    #[arg(long, env = "AUVSWARM_MAX_MATRIX_DIM", default_value_t = DEFAULT_MAX_MATRIX_DIM)]
    pub max_matrix_dim: usize,

    /// Largest number of positions in a Prim request.
    #[arg(long, env = "AUVSWARM_MAX_POINTS", default_value_t = DEFAULT_MAX_POINTS)]
    pub max_points: usize,

    /// Stream subscribers a session may have at once; one more upgrade is refused with 429.
    #[arg(long, env = "AUVSWARM_MAX_SUBSCRIBERS", default_value_t = SessionLimits::default().max_subscribers)]
    pub max_subscribers: usize,

    /// Largest WebSocket message a client may send, bytes; larger ones close the socket (1008).
    #[arg(long, env = "AUVSWARM_WS_MAX_MESSAGE_BYTES", default_value_t = DEFAULT_WS_MAX_MESSAGE_BYTES)]
    pub ws_max_message_bytes: usize,

    /// Bound on writing one frame to a WebSocket client, seconds; past it the client is dropped.
    #[arg(long, env = "AUVSWARM_WS_WRITE_TIMEOUT_SECS", default_value_t = DEFAULT_WS_WRITE_TIMEOUT_SECS)]
    pub ws_write_timeout_secs: f64,

    /// Bound on a download's client reading nothing, seconds: past it a telemetry download is
    /// abandoned and its connection dropped.
    #[arg(long, env = "AUVSWARM_DOWNLOAD_WRITE_TIMEOUT_SECS", default_value_t = DEFAULT_DOWNLOAD_WRITE_TIMEOUT_SECS)]
    pub download_write_timeout_secs: f64,

    /// Large algorithm solves allowed to run at once; others wait (within the request timeout).
    #[arg(long, env = "AUVSWARM_MAX_CONCURRENT_SOLVES", default_value_t = DEFAULT_MAX_CONCURRENT_SOLVES)]
    pub max_concurrent_solves: usize,

    /// Time budget of one HTTP request, seconds; past it the answer is 503 `timeout`.
    #[arg(long, env = "AUVSWARM_REQUEST_TIMEOUT_SECS", default_value_t = DEFAULT_REQUEST_TIMEOUT_SECS)]
    pub request_timeout_secs: u64,

    /// Seconds between readiness going off and the listener closing on shutdown.
    #[arg(long, env = "AUVSWARM_DRAIN_SECS", default_value_t = DEFAULT_DRAIN_SECS)]
    pub drain_secs: f64,

    /// Bound on the graceful shutdown once the listener is closed, seconds.
    #[arg(long, env = "AUVSWARM_SHUTDOWN_TIMEOUT_SECS", default_value_t = DEFAULT_SHUTDOWN_TIMEOUT_SECS)]
    pub shutdown_timeout_secs: f64,

    /// Sessions that may exist at once; creating one more is 429.
    #[arg(long, env = "AUVSWARM_MAX_SESSIONS", default_value_t = SessionLimits::default().max_sessions)]
    pub max_sessions: usize,

    /// Followers a session's scenario may have; more is 422 naming `followers`.
    #[arg(long, env = "AUVSWARM_MAX_FOLLOWERS", default_value_t = SessionLimits::default().max_followers)]
    pub max_followers: usize,

    /// Simulated duration a session's scenario may ask for, s; more is 422 naming `duration_s`.
    #[arg(long, env = "AUVSWARM_MAX_DURATION_S", default_value_t = SessionLimits::default().max_duration_s)]
    pub max_duration_s: f64,

    /// Telemetry rows a session keeps (the oldest are dropped first).
    #[arg(long, env = "AUVSWARM_MAX_SAMPLES_KEPT", default_value_t = SessionLimits::default().max_samples_kept)]
    pub max_samples_kept: usize,

    /// Runs one sweep may expand to; more is 422.
    #[arg(long, env = "AUVSWARM_MAX_SWEEP_RUNS", default_value_t = SweepLimits::default().max_runs)]
    pub max_sweep_runs: u64,

    /// Sweeps queued or running at once; one more is 429.
    #[arg(long, env = "AUVSWARM_MAX_SWEEPS", default_value_t = SweepLimits::default().max_active)]
    pub max_sweeps: usize,

    /// Finished sweeps kept in memory (the oldest is forgotten first).
    #[arg(long, env = "AUVSWARM_MAX_SWEEPS_KEPT", default_value_t = SweepLimits::default().max_kept)]
    pub max_sweeps_kept: usize,

    /// Work one sweep may ask for: control samples × followers, summed over its runs; more is 422.
    #[arg(long, env = "AUVSWARM_MAX_SWEEP_FOLLOWER_SAMPLES", default_value_t = SweepLimits::default().max_follower_samples)]
    pub max_sweep_follower_samples: u64,

    /// Threads running sweeps (below the sessions' priority); 0 = one per core.
    #[arg(long, env = "AUVSWARM_SWEEP_WORKERS", default_value_t = SweepLimits::default().workers)]
    pub sweep_workers: usize,

    /// Bytes of kept telemetry all loaded sessions together may reserve; a session that
    /// cannot fit (after ended ones are unloaded) is 429.
    #[arg(long, env = "AUVSWARM_MAX_TELEMETRY_BYTES", default_value_t = SessionLimits::default().max_telemetry_bytes)]
    pub max_telemetry_bytes: u64,

    /// How long ended sessions are kept: `forever`, a count (`500`: the latest 500) or an
    /// age (`90s`, `30m`, `12h`, `7d`); expired ones are deleted, from the store too.
    #[arg(long, env = "AUVSWARM_RETAIN_FINISHED", default_value = "7d", value_parser = parse_retention)]
    pub retain_finished: Retention,

    /// Seconds an ended session may go unread before it is unloaded from memory (with a
    /// store: it stays listed and is rebuilt by replay when asked for).
    #[arg(long, env = "AUVSWARM_UNLOAD_IDLE_SECS", default_value_t = SessionLimits::default().unload_idle_secs)]
    pub unload_idle_secs: f64,

    /// Directory of the store: sessions, their journal and results survive a restart there.
    #[arg(long, env = "AUVSWARM_DATA_DIR", default_value = DEFAULT_DATA_DIR)]
    pub data_dir: PathBuf,

    /// Keep sessions in memory only (no store): a restart forgets them. For demos and tests.
    #[arg(long, env = "AUVSWARM_EPHEMERAL")]
    pub ephemeral: bool,

    /// After a restart, run on the sessions that were running (by default they come back paused).
    #[arg(long, env = "AUVSWARM_RESUME_RUNNING")]
    pub resume_running: bool,

    /// Log format (the level comes from `RUST_LOG`, default `info`).
    #[arg(long, env = "AUVSWARM_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            addr: DEFAULT_ADDR
                .parse()
                .expect("DEFAULT_ADDR is a socket address"),
            token: None,
            cors_origins: Vec::new(),
            max_body_bytes: DEFAULT_MAX_BODY_BYTES,
            max_matrix_body_bytes: DEFAULT_MAX_MATRIX_BODY_BYTES,
            max_matrix_dim: DEFAULT_MAX_MATRIX_DIM,
            max_points: DEFAULT_MAX_POINTS,
            max_subscribers: SessionLimits::default().max_subscribers,
            ws_max_message_bytes: DEFAULT_WS_MAX_MESSAGE_BYTES,
            ws_write_timeout_secs: DEFAULT_WS_WRITE_TIMEOUT_SECS,
            download_write_timeout_secs: DEFAULT_DOWNLOAD_WRITE_TIMEOUT_SECS,
            max_concurrent_solves: DEFAULT_MAX_CONCURRENT_SOLVES,
            request_timeout_secs: DEFAULT_REQUEST_TIMEOUT_SECS,
            drain_secs: DEFAULT_DRAIN_SECS,
            shutdown_timeout_secs: DEFAULT_SHUTDOWN_TIMEOUT_SECS,
            max_sessions: SessionLimits::default().max_sessions,
            max_followers: SessionLimits::default().max_followers,
            max_duration_s: SessionLimits::default().max_duration_s,
            max_samples_kept: SessionLimits::default().max_samples_kept,
            max_sweep_runs: SweepLimits::default().max_runs,
            max_sweeps: SweepLimits::default().max_active,
            max_sweeps_kept: SweepLimits::default().max_kept,
            max_sweep_follower_samples: SweepLimits::default().max_follower_samples,
            sweep_workers: SweepLimits::default().workers,
            max_telemetry_bytes: SessionLimits::default().max_telemetry_bytes,
            retain_finished: SessionLimits::default().retain_finished,
            unload_idle_secs: SessionLimits::default().unload_idle_secs,
            data_dir: PathBuf::from(DEFAULT_DATA_DIR),
            ephemeral: true,
            resume_running: false,
            log_format: LogFormat::Text,
        }
    }
}

impl Config {
    /// The token, treating an empty `AUVSWARM_TOKEN=` as unset.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref().filter(|t| !t.is_empty())
    }

    /// Request time budget.
    pub fn request_timeout(&self) -> Duration {
        Duration::from_secs(self.request_timeout_secs.max(1))
    }

    /// Drain pause on shutdown.
    pub fn drain(&self) -> Duration {
        secs(self.drain_secs)
    }

    /// Bound on the graceful shutdown.
    pub fn shutdown_timeout(&self) -> Duration {
        secs(self.shutdown_timeout_secs)
    }

    /// The session limits these settings give.
    pub fn session_limits(&self) -> SessionLimits {
        SessionLimits {
            max_sessions: self.max_sessions,
            max_followers: self.max_followers,
            max_duration_s: self.max_duration_s,
            max_samples_kept: self.max_samples_kept,
            max_subscribers: self.max_subscribers,
            max_telemetry_bytes: self.max_telemetry_bytes,
            retain_finished: self.retain_finished,
            unload_idle_secs: self.unload_idle_secs,
        }
    }

    /// The sweep limits these settings give (a run obeys the sessions' follower and
    /// duration limits too).
    pub fn sweep_limits(&self) -> SweepLimits {
        SweepLimits {
            max_runs: self.max_sweep_runs,
            max_active: self.max_sweeps,
            max_kept: self.max_sweeps_kept,
            max_follower_samples: self.max_sweep_follower_samples,
            max_followers: self.max_followers,
            max_duration_s: self.max_duration_s,
            workers: self.sweep_workers,
        }
    }

    /// Bound on one WebSocket write (at least 10 ms, so a zero cannot drop every client).
    pub fn ws_write_timeout(&self) -> Duration {
        secs(self.ws_write_timeout_secs).max(Duration::from_millis(10))
    }

    /// Bound on a download's client reading nothing (at least 10 ms, as the WebSocket one).
    pub fn download_write_timeout(&self) -> Duration {
        secs(self.download_write_timeout_secs).max(Duration::from_millis(10))
    }
}

/// An origin as browsers send it (`scheme://host[:port]`), or `*`; refused at startup
/// rather than silently dropped by the CORS layer.
/// `--retain-finished`: the rule lives with [`Retention`].
fn parse_retention(s: &str) -> Result<Retention, String> {
    s.parse()
}

fn parse_origin(s: &str) -> Result<String, String> {
    let s = s.trim();
    if s == "*" {
        return Ok(s.to_owned());
    }
    let host = s
        .strip_prefix("http://")
        .or_else(|| s.strip_prefix("https://"));
    match host {
        Some(host) if !host.is_empty() && s.is_ascii() && !host.contains(['/', ' ', '?', '#']) => {
            Ok(s.to_owned())
        }
        _ => Err(format!(
            "`{s}` is not an origin like https://dash.example:8443 (no path, no trailing slash) or `*`"
        )),
    }
}

/// Non-finite or negative seconds (a typo in an env var) fall back to zero rather than panic.
fn secs(s: f64) -> Duration {
    Duration::try_from_secs_f64(s).unwrap_or(Duration::ZERO)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrapper {
        #[command(flatten)]
        config: Config,
    }

    #[test]
    fn clap_defaults_match_default_impl() {
        // Parsing no flags must give the documented defaults; env vars are not set in tests
        // for these names, so this compares the two sources of defaults.
        let parsed = Wrapper::try_parse_from(["auvswarm"]).unwrap().config;
        let default = Config::default();
        assert_eq!(parsed.addr, default.addr);
        assert_eq!(parsed.max_body_bytes, default.max_body_bytes);
        assert_eq!(parsed.max_matrix_body_bytes, default.max_matrix_body_bytes);
        assert_eq!(parsed.max_matrix_dim, default.max_matrix_dim);
        assert_eq!(parsed.max_points, default.max_points);
        assert_eq!(parsed.max_subscribers, default.max_subscribers);
        assert_eq!(parsed.ws_max_message_bytes, default.ws_max_message_bytes);
        assert_eq!(parsed.ws_write_timeout_secs, default.ws_write_timeout_secs);
        assert_eq!(parsed.max_concurrent_solves, default.max_concurrent_solves);
        assert_eq!(parsed.request_timeout_secs, default.request_timeout_secs);
        assert_eq!(parsed.log_format, default.log_format);
        assert_eq!(parsed.max_sessions, default.max_sessions);
        assert_eq!(parsed.max_followers, default.max_followers);
        assert_eq!(parsed.max_duration_s, default.max_duration_s);
        assert_eq!(parsed.max_samples_kept, default.max_samples_kept);
        assert_eq!(parsed.sweep_limits(), default.sweep_limits());
        assert_eq!(parsed.data_dir, default.data_dir);
        assert_eq!(parsed.session_limits(), default.session_limits());
        assert_eq!(parsed.resume_running, default.resume_running);
        // The one intended difference: the binary keeps a store, the library default does not.
        assert!(!parsed.ephemeral && default.ephemeral);
    }

    #[test]
    fn cors_origins_are_comma_separated_and_empty_token_is_none() {
        let c = Wrapper::try_parse_from([
            "auvswarm",
            "--cors-origins",
            "http://a.example,http://b.example",
            "--token",
            "",
        ])
        .unwrap()
        .config;
        assert_eq!(c.cors_origins, ["http://a.example", "http://b.example"]);
        assert_eq!(c.token(), None);
    }

    #[test]
    fn origins_are_checked_at_startup() {
        assert_eq!(parse_origin("*").unwrap(), "*");
        assert_eq!(
            parse_origin("http://localhost:3000").unwrap(),
            "http://localhost:3000"
        );
        assert!(parse_origin("https://dash.example/").is_err());
        assert!(parse_origin("dash.example").is_err());
        assert!(parse_origin("https://").is_err());
        assert!(Wrapper::try_parse_from(["auvswarm", "--cors-origins", "ftp://x"]).is_err());
    }

    #[test]
    fn bad_seconds_do_not_panic() {
        assert_eq!(secs(f64::NAN), Duration::ZERO);
        assert_eq!(secs(-1.0), Duration::ZERO);
        assert_eq!(secs(1.5), Duration::from_millis(1500));
    }
}

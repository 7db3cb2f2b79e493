//! Tracing setup: one subscriber for the process, filtered by `RUST_LOG`, as text or JSON.

use std::io::IsTerminal;
use std::sync::Once;

use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::format::FmtSpan;

use crate::config::LogFormat;

/// Filter used when `RUST_LOG` is unset: our spans and tower-http's request lines at info.
const DEFAULT_FILTER: &str = "info";

/// Installs the global subscriber for `auvswarm serve`; a second call is a no-op.
pub fn init(format: LogFormat) {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    // Colour only on a terminal: a file or a pipe gets plain text, not escape codes.
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_span_events(FmtSpan::NONE)
        .with_target(true)
        .with_ansi(std::io::stdout().is_terminal())
        // A log line that cannot be written (its file on a full disk) is dropped: reporting
        // it on stderr panics the logging thread when stderr is that file too, and a full
        // disk must cost the server its logs, not its sessions.
        .log_internal_errors(false);
    // try_init: the CLI and tests may both reach here; the first subscriber wins.
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder
            .json()
            .flatten_event(true)
            .with_current_span(true)
            .try_init(),
    };
}

/// Installs a subscriber for tests, once per test binary. Silent unless `TEST_LOG` is set
/// (then `RUST_LOG` or `debug` filters it), so passing runs stay quiet and a failing one can
/// be rerun with logs.
pub fn init_for_test() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("TEST_LOG").is_none() {
            return;
        }
        let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("debug"));
        let _ = tracing_subscriber::fmt()
            .with_env_filter(filter)
            .with_test_writer()
            .try_init();
    });
}

//! Starting and stopping the server: `build_app` for in-process router tests, `run` for a
//! real listener with graceful shutdown (used by `main` and the integration tests alike),
//! `serve` for the binary, and `healthcheck` for the container's HEALTHCHECK.

use std::future::{Future, IntoFuture};
use std::io::{self, Read, Write};
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr, TcpStream};
use std::time::Duration;

use axum::Router;
use tokio::net::TcpListener;
use tokio_util::sync::CancellationToken;

use crate::api::{self, AppState};
use crate::config::Config;

/// The application router over fresh state (for `tower::ServiceExt::oneshot` tests).
pub fn build_app(config: Config) -> Router {
    api::router(AppState::new(config))
}

/// Serves on `listener` until `shutdown` resolves, then shuts down gracefully:
/// readiness off, the configured drain pause, the listener closed and the shutdown token
/// cancelled (sockets and sessions end), then in-flight requests and tracked tasks are
/// awaited for at most `shutdown_timeout`.
pub async fn run<F>(listener: TcpListener, config: Config, shutdown: F) -> io::Result<()>
where
    F: Future<Output = ()> + Send + 'static,
{
    let state = AppState::open(config).map_err(io::Error::other)?;
    run_with_state(listener, state, shutdown).await
}

/// As [`run`], over state the caller built (tests keep a clone to reach the sessions).
pub async fn run_with_state<F>(
    listener: TcpListener,
    state: AppState,
    shutdown: F,
) -> io::Result<()>
where
    F: Future<Output = ()> + Send + 'static,
{
    let app = api::router(state.clone());
    let addr = listener.local_addr()?;
    tracing::info!(server.addr = %addr, "listening");
    // The one line a new user needs: where to point the browser.
    tracing::info!(
        dashboard.url = %dashboard_url(addr),
        "auvswarm serving on {} (dashboard)",
        dashboard_url(addr)
    );

    // Cancelled once the listener is closed: the shutdown deadline counts from there.
    let stopped = CancellationToken::new();
    let stop = {
        let state = state.clone();
        let stopped = stopped.clone();
        async move {
            shutdown.await;
            tracing::info!("shutdown requested; readiness off");
            state.set_not_ready();
            tokio::time::sleep(state.config().drain()).await;
            state.shutdown_token().cancel();
            state.tasks().close();
            stopped.cancel();
        }
    };

    // Each connection carries a switch a streamed download can use to drop it (see
    // `api::connection`).
    let listener = api::connection::AbortableListener::new(listener);
    let app = app.into_make_service_with_connect_info::<api::connection::ConnectionAbort>();
    let serve = axum::serve(listener, app)
        .with_graceful_shutdown(stop)
        .into_future();
    let grace = state.config().shutdown_timeout();
    let deadline = async {
        stopped.cancelled().await;
        tokio::time::sleep(grace).await;
    };
    tokio::select! {
        result = serve => result?,
        () = deadline => {
            // axum waits for every connection; a client that never lets go must not keep
            // the process alive, so past the bound the remaining connections are dropped.
            tracing::warn!(shutdown.timeout_s = grace.as_secs_f64(), "connections still open at the shutdown deadline");
            return Ok(());
        }
    }
    // Connections are gone; tracked sessions and sockets get one more bound of the same
    // length, so a stuck task cannot hang the exit.
    if tokio::time::timeout(grace, state.tasks().wait())
        .await
        .is_err()
    {
        tracing::warn!(
            tasks.open = state.tasks().len(),
            "tasks still running at the shutdown deadline"
        );
    }
    tracing::info!("shutdown complete");
    Ok(())
}

/// The dashboard's URL for a listen address; an unspecified address (0.0.0.0, `::`) is
/// shown as loopback, which a browser on the same machine can open.
pub fn dashboard_url(addr: SocketAddr) -> String {
    format!("http://{}/", loopback_if_unspecified(addr))
}

/// `addr`, with an unspecified IP (listen on every interface) replaced by loopback.
fn loopback_if_unspecified(addr: SocketAddr) -> SocketAddr {
    match addr.ip() {
        IpAddr::V4(ip) if ip.is_unspecified() => {
            SocketAddr::new(Ipv4Addr::LOCALHOST.into(), addr.port())
        }
        IpAddr::V6(ip) if ip.is_unspecified() => {
            SocketAddr::new(Ipv6Addr::LOCALHOST.into(), addr.port())
        }
        _ => addr,
    }
}

/// Resolves on SIGINT (Ctrl-C) or, on Unix, SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::error!(error = %e, "cannot listen for Ctrl-C");
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(e) => {
                tracing::error!(error = %e, "cannot listen for SIGTERM");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = terminate => {},
    }
}

/// `auvswarm serve`: logging, a multi-threaded runtime, the listener, and `run` until a
/// signal.
pub fn serve(config: Config) -> anyhow::Result<()> {
    crate::telemetry::init(config.log_format);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let addr = config.addr;
        // The store first: a server that cannot keep what it acknowledges does not listen.
        let state = AppState::open(config)?;
        let listener = TcpListener::bind(addr)
            .await
            .map_err(|e| anyhow::anyhow!("cannot listen on {addr}: {e}"))?;
        run_with_state(listener, state, shutdown_signal()).await?;
        Ok(())
    })
}

/// A dependency-free `GET /healthz` for the container's HEALTHCHECK (the runtime image has
/// no shell or curl). An unspecified listen address (0.0.0.0) is probed on loopback.
pub fn healthcheck(addr: SocketAddr, timeout: Duration) -> Result<(), String> {
    let target = loopback_if_unspecified(addr);
    let mut stream = TcpStream::connect_timeout(&target, timeout)
        .map_err(|e| format!("connect {target}: {e}"))?;
    stream
        .set_read_timeout(Some(timeout))
        .and_then(|()| stream.set_write_timeout(Some(timeout)))
        .map_err(|e| format!("socket: {e}"))?;
    let request = format!("GET /healthz HTTP/1.1\r\nHost: {target}\r\nConnection: close\r\n\r\n");
    stream
        .write_all(request.as_bytes())
        .map_err(|e| format!("send: {e}"))?;
    // The status line is all we need; read a bounded prefix.
    let mut head = [0u8; 64];
    let mut len = 0;
    while len < 12 {
        match stream.read(&mut head[len..]) {
            Ok(0) => break,
            Ok(n) => len += n,
            Err(e) => return Err(format!("receive: {e}")),
        }
    }
    let line = String::from_utf8_lossy(&head[..len]);
    let status = line.split_whitespace().nth(1).unwrap_or("");
    if line.starts_with("HTTP/1.") && status == "200" {
        Ok(())
    } else {
        Err(format!(
            "unhealthy: {}",
            line.lines().next().unwrap_or("empty answer")
        ))
    }
}

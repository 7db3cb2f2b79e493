//! A switch on each TCP connection that a response can throw to drop it. A response body
//! is polled only while the socket takes bytes, so a body cannot end itself when its client
//! stops reading: the download that gives up throws the switch, the connection's next write
//! (or read) fails, and hyper drops the connection and the body's buffers with it.

use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::task::{Context, Poll};

use axum::extract::connect_info::Connected;
use axum::serve::{IncomingStream, Listener};
use futures_util::task::AtomicWaker;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};

/// The drop switch of one connection (cheap to clone; in every request's extensions as
/// `ConnectInfo<ConnectionAbort>` when served by [`crate::server::run`]).
#[derive(Debug, Clone, Default)]
pub struct ConnectionAbort {
    inner: Arc<Switch>,
}

#[derive(Debug, Default)]
struct Switch {
    thrown: AtomicBool,
    /// The connection task, woken so a connection waiting on a full socket sees the switch.
    waker: AtomicWaker,
}

impl ConnectionAbort {
    /// Drops the connection at its next I/O.
    pub fn abort(&self) {
        self.inner.thrown.store(true, Ordering::Release);
        self.inner.waker.wake();
    }

    /// Whether [`ConnectionAbort::abort`] was called.
    pub fn is_aborted(&self) -> bool {
        self.inner.thrown.load(Ordering::Acquire)
    }

    /// The error every I/O returns once thrown (after registering `cx` to be woken).
    fn check(&self, cx: &mut Context<'_>) -> io::Result<()> {
        self.inner.waker.register(cx.waker());
        if self.is_aborted() {
            Err(io::Error::new(
                io::ErrorKind::TimedOut,
                "the client read nothing within the write timeout",
            ))
        } else {
            Ok(())
        }
    }
}

/// A TCP listener whose connections carry a [`ConnectionAbort`].
pub struct AbortableListener {
    inner: TcpListener,
}

impl AbortableListener {
    /// Wraps `inner`.
    pub fn new(inner: TcpListener) -> Self {
        AbortableListener { inner }
    }
}

impl Listener for AbortableListener {
    type Io = AbortableIo;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        let (io, addr) = Listener::accept(&mut self.inner).await;
        (
            AbortableIo {
                inner: io,
                abort: ConnectionAbort::default(),
            },
            addr,
        )
    }

    fn local_addr(&self) -> io::Result<Self::Addr> {
        self.inner.local_addr()
    }
}

impl Connected<IncomingStream<'_, AbortableListener>> for ConnectionAbort {
    fn connect_info(stream: IncomingStream<'_, AbortableListener>) -> Self {
        stream.io().abort.clone()
    }
}

/// A TCP stream that fails every I/O once its switch is thrown.
pub struct AbortableIo {
    inner: TcpStream,
    abort: ConnectionAbort,
}

impl AsyncRead for AbortableIo {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        self.abort.check(cx)?;
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl AsyncWrite for AbortableIo {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        self.abort.check(cx)?;
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        self.abort.check(cx)?;
        Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        self.abort.check(cx)?;
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

//! The metrics endpoint: a plain HTTP/1.1 server on one thread of its own that answers
//! `GET /metrics` (and `HEAD`) with the page its caller renders at that moment, `404` for any
//! other path and `405` for any other method. One connection at a time, each closed after its
//! answer, each bounded by one deadline for the whole exchange (not per read: a client that
//! trickles a byte a second would otherwise hold the thread forever): a scraper that stalls
//! holds this thread for at most that long and never the bridge's loop.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use tracing::debug;

use crate::worker::Worker;

/// How long a connection may take, from its accept to the last byte of its answer.
const CONNECTION_DEADLINE: Duration = Duration::from_secs(2);
/// The longest request head read (request line and headers).
const MAX_HEAD: usize = 8 * 1024;

/// What a page renderer returns: the body and its content type.
pub type Page = (String, &'static str);

/// A running endpoint; dropping it stops the thread.
pub struct MetricsServer {
    addr: SocketAddr,
    worker: Worker,
}

impl MetricsServer {
    /// Listens on `addr` and serves `render()` at `/metrics`.
    pub fn start(
        addr: SocketAddr,
        render: impl Fn() -> Page + Send + 'static,
    ) -> std::io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        let addr = listener.local_addr()?;
        let worker = Worker::spawn("metrics-http", move |stopping| {
            for stream in listener.incoming() {
                if stopping.load(Ordering::Acquire) {
                    break;
                }
                match stream {
                    Ok(s) => {
                        if let Err(e) = answer(s, &render) {
                            debug!("metrics request: {e}");
                        }
                    }
                    Err(e) => debug!("metrics accept: {e}"),
                }
            }
        })?;
        Ok(Self { addr, worker })
    }

    /// The address it listens on (the port the system chose when asked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for MetricsServer {
    fn drop(&mut self) {
        self.worker.signal();
        // Wake the blocking accept with a connection of our own; the worker, dropped next,
        // waits for the thread.
        let _ = TcpStream::connect_timeout(&self.addr, Duration::from_millis(200));
    }
}

/// A connection whose every read and write waits at most until one deadline.
struct Deadlined {
    stream: TcpStream,
    deadline: Instant,
}

impl Deadlined {
    /// Sets the socket's timeout to what is left before the deadline; past it, `TimedOut`.
    fn arm(&self, write: bool) -> std::io::Result<()> {
        let left = self.deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                "the connection's deadline passed",
            ));
        }
        if write {
            self.stream.set_write_timeout(Some(left))
        } else {
            self.stream.set_read_timeout(Some(left))
        }
    }
}

impl Read for Deadlined {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.arm(false)?;
        self.stream.read(buf)
    }
}

impl Write for Deadlined {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.arm(true)?;
        self.stream.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.stream.flush()
    }
}

/// Reads one request from `stream` and answers it, all within [`CONNECTION_DEADLINE`].
fn answer(stream: TcpStream, render: &impl Fn() -> Page) -> std::io::Result<()> {
    let deadline = Instant::now() + CONNECTION_DEADLINE;
    let reading = Deadlined {
        stream: stream.try_clone()?,
        deadline,
    };
    let mut reader = BufReader::new(reading).take(MAX_HEAD as u64);
    let mut request_line = String::new();
    reader.read_line(&mut request_line)?;
    // The rest of the head, to its blank line (or the size bound).
    let mut line = String::new();
    loop {
        line.clear();
        if reader.read_line(&mut line)? == 0 || line == "\r\n" || line == "\n" {
            break;
        }
    }
    let mut parts = request_line.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let path = target.split('?').next().unwrap_or("");
    let (status, body, content_type) = match (method, path) {
        ("GET" | "HEAD", "/metrics") => {
            let (body, content_type) = render();
            ("200 OK", body, content_type)
        }
        ("GET" | "HEAD", _) => (
            "404 Not Found",
            "not found: the metrics are at /metrics\n".to_owned(),
            "text/plain; charset=utf-8",
        ),
        _ => (
            "405 Method Not Allowed",
            "only GET and HEAD\n".to_owned(),
            "text/plain; charset=utf-8",
        ),
    };
    let mut out = Deadlined { stream, deadline };
    write!(
        out,
        "HTTP/1.1 {status}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    if method != "HEAD" {
        out.write_all(body.as_bytes())?;
    }
    out.flush()
}

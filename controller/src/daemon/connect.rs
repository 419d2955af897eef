//! Connecting to the operator socket with a deadline. `UnixStream::connect` blocks for as long
//! as the listener's queue of unaccepted connections is full, so a local user who floods the
//! socket could hold a `controller stop` in `connect` indefinitely. A non-blocking connect
//! answers `EAGAIN` instead; it is tried again every millisecond until the deadline.

use std::io::{Error, ErrorKind};
use std::os::fd::{FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::{Duration, Instant};

/// Connects to the Unix stream socket at `path`, giving up with `ErrorKind::TimedOut` after
/// `timeout`; the stream returned is blocking.
pub fn connect_within(path: &Path, timeout: Duration) -> std::io::Result<UnixStream> {
    // SAFETY: sockaddr_un is plain old data; all zeroes is a valid (empty) value.
    let mut address: libc::sockaddr_un = unsafe { std::mem::zeroed() };
    address.sun_family = libc::AF_UNIX as libc::sa_family_t;
    let bytes = path.as_os_str().as_bytes();
    if bytes.len() >= address.sun_path.len() || bytes.contains(&0) {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!(
                "the socket path is longer than {} bytes or holds a NUL",
                address.sun_path.len() - 1
            ),
        ));
    }
    for (dst, src) in address.sun_path.iter_mut().zip(bytes) {
        *dst = *src as libc::c_char;
    }
    // SAFETY: socket(2) with constant arguments; the descriptor is owned at once below.
    let fd = unsafe {
        libc::socket(
            libc::AF_UNIX,
            libc::SOCK_STREAM | libc::SOCK_NONBLOCK | libc::SOCK_CLOEXEC,
            0,
        )
    };
    if fd < 0 {
        return Err(Error::last_os_error());
    }
    // SAFETY: `fd` is a fresh descriptor this function alone holds.
    let owned = unsafe { OwnedFd::from_raw_fd(fd) };
    let deadline = Instant::now() + timeout;
    loop {
        // SAFETY: `address` is a valid sockaddr_un of the length given.
        let r = unsafe {
            libc::connect(
                fd,
                (&raw const address).cast(),
                std::mem::size_of::<libc::sockaddr_un>() as libc::socklen_t,
            )
        };
        if r == 0 {
            break;
        }
        let e = Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::EAGAIN) | Some(libc::EINTR) if Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(1));
            }
            Some(libc::EAGAIN) => {
                return Err(Error::new(
                    ErrorKind::TimedOut,
                    format!(
                        "the socket's queue stayed full for {} ms",
                        timeout.as_millis()
                    ),
                ));
            }
            _ => return Err(e),
        }
    }
    let stream = UnixStream::from(owned);
    stream.set_nonblocking(false)?;
    Ok(stream)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::net::UnixListener;

    #[test]
    fn connects_to_a_listener_and_names_a_missing_or_deaf_socket() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sock");
        let listener = UnixListener::bind(&path).unwrap();
        let stream = connect_within(&path, Duration::from_millis(100)).unwrap();
        assert!(listener.accept().is_ok());
        drop(stream);
        drop(listener);
        let refused = connect_within(&path, Duration::from_millis(100)).unwrap_err();
        assert_eq!(refused.kind(), ErrorKind::ConnectionRefused);
        let missing = connect_within(&dir.path().join("none"), Duration::from_millis(100));
        assert_eq!(missing.unwrap_err().kind(), ErrorKind::NotFound);
        let long = dir.path().join("x".repeat(200));
        assert_eq!(
            connect_within(&long, Duration::from_millis(1))
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidInput
        );
    }

    /// A listener that accepts nothing fills its queue: the connect gives up at its deadline
    /// instead of blocking.
    #[test]
    fn a_full_queue_times_out_instead_of_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sock");
        let _listener = UnixListener::bind(&path).unwrap();
        let mut held = Vec::new();
        let started = Instant::now();
        let outcome = loop {
            match connect_within(&path, Duration::from_millis(50)) {
                Ok(s) => held.push(s),
                Err(e) => break e,
            }
            assert!(held.len() < 100_000, "the queue never filled");
        };
        assert_eq!(outcome.kind(), ErrorKind::TimedOut, "{outcome}");
        assert!(started.elapsed() < Duration::from_secs(10));
    }
}

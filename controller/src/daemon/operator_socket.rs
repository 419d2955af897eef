//! The delegator's operator socket: a Unix stream socket on which `controller task|status|ack`
//! send one [`ControlRequest`] per connection and read one [`ControlReply`]. Unlike a shared-memory
//! service, a socket tells who is at the other end: the kernel's peer credentials go with every
//! request to the [`super::operators::OperatorPolicy`].
//!
//! The controller's loop polls it between ticks without blocking: a poll with nothing pending
//! is one `accept` that returns `EAGAIN`; a handful of requests are read in fixed buffers, so
//! serving allocates nothing.

use std::io::{ErrorKind, Read, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sabir_protocol::{CONTROL_REQUEST_BYTES, ControlReply, ControlRequest};

use super::peer::{PeerCredentials, own_uid};

/// Connections read at the same time; further ones are closed at once (the client reports a busy
/// controller).
const MAX_PENDING: usize = 8;

/// Of those, how many peers that are not operators (they may only read the status) may hold at
/// once: the rest are kept for operators, so that no other local user can crowd out a stop by
/// holding connections open.
const NON_OPERATOR_SLOTS: usize = 1;

/// How long a connection may take to send its request.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(1);

/// Why the operator socket could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum OperatorSocketError {
    /// A live process already listens on the path.
    #[error("another live process already listens on the operator socket `{0}`")]
    InUse(PathBuf),
    /// Something that is not a socket of ours is in the way; it is left alone.
    #[error(
        "`{path}` is in the way of the operator socket: {what} (remove it, or set security.operator-socket)"
    )]
    InTheWay {
        /// The configured path.
        path: PathBuf,
        /// What is there.
        what: String,
    },
    /// The operating system refused.
    #[error("operator socket `{path}`: {action} failed: {source}")]
    Io {
        /// The configured path.
        path: PathBuf,
        /// What was being done.
        action: &'static str,
        /// The error.
        source: std::io::Error,
    },
}

/// One connection whose request is still being read.
struct Pending {
    stream: UnixStream,
    peer: PeerCredentials,
    /// Whether the peer may command (its slot is not one of the non-operators').
    operator: bool,
    buffer: [u8; CONTROL_REQUEST_BYTES],
    filled: usize,
    since: Instant,
}

/// The listening socket and the requests being read from it.
pub struct OperatorSocket {
    listener: UnixListener,
    path: PathBuf,
    /// Device and inode of the socket file this process created, so that dropping it never
    /// removes a file someone else has put there since.
    identity: (u64, u64),
    pending: [Option<Pending>; MAX_PENDING],
}

impl OperatorSocket {
    /// Binds the socket at `path`, readable and writable by every user (who reaches the
    /// directory may connect; what a peer may do is the policy's decision). A socket file left by
    /// a dead controller of this user is replaced; anything else there is refused.
    pub fn bind(path: &Path) -> Result<Self, OperatorSocketError> {
        let io = |action: &'static str| {
            move |source| OperatorSocketError::Io {
                path: path.to_owned(),
                action,
                source,
            }
        };
        clear_stale(path)?;
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io("creating its directory"))?;
        }
        let listener = UnixListener::bind(path).map_err(io("binding"))?;
        listener
            .set_nonblocking(true)
            .map_err(io("making it non-blocking"))?;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o666))
            .map_err(io("setting its permissions"))?;
        let meta = std::fs::symlink_metadata(path).map_err(io("reading it back"))?;
        Ok(Self {
            listener,
            path: path.to_owned(),
            identity: (meta.dev(), meta.ino()),
            pending: Default::default(),
        })
    }

    /// The socket's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Accepts new connections, reads what they sent, and answers every complete request with
    /// `answer(peer, request)`; each connection is closed after its reply. Never blocks.
    /// Returns the number of requests answered.
    /// `is_operator` says which peers may command (see [`NON_OPERATOR_SLOTS`]).
    pub fn serve(
        &mut self,
        is_operator: impl Fn(&PeerCredentials) -> bool,
        mut answer: impl FnMut(&PeerCredentials, &ControlRequest) -> ControlReply,
    ) -> usize {
        self.accept_new(&is_operator);
        if self.pending.iter().all(Option::is_none) {
            return 0;
        }
        let now = Instant::now();
        let mut answered = 0;
        for slot in &mut self.pending {
            let Some(p) = slot else { continue };
            match p.stream.read(&mut p.buffer[p.filled..]) {
                Ok(0) => *slot = None,
                Ok(n) => p.filled += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {}
                Err(_) => *slot = None,
            }
            let Some(p) = slot else { continue };
            if p.filled == CONTROL_REQUEST_BYTES {
                let request = ControlRequest::from_bytes(&p.buffer);
                let reply = answer(&p.peer, &request);
                // A fresh socket's send buffer holds the reply whole; a peer that stopped
                // reading loses it, nothing else.
                let _ = p.stream.write_all(&reply.to_bytes());
                answered += 1;
                *slot = None;
            } else if now.duration_since(p.since) > REQUEST_TIMEOUT {
                *slot = None;
            }
        }
        answered
    }

    /// Accepts every waiting connection: the peer's credentials are read first, and a peer that
    /// is not an operator gets a slot only while fewer than [`NON_OPERATOR_SLOTS`] such peers
    /// hold one; a connection without a slot is closed at once.
    fn accept_new(&mut self, is_operator: &impl Fn(&PeerCredentials) -> bool) {
        loop {
            let stream = match self.listener.accept() {
                Ok((stream, _)) => stream,
                // WouldBlock: nothing more is waiting; other errors (a peer that hung up before
                // it was accepted, no file descriptors left) are retried on the next poll.
                Err(_) => return,
            };
            let Ok(peer) = PeerCredentials::of(&stream) else {
                continue; // no credentials, no request
            };
            let operator = is_operator(&peer);
            let others = self
                .pending
                .iter()
                .flatten()
                .filter(|p| !p.operator)
                .count();
            let free = self.pending.iter().filter(|s| s.is_none()).count();
            // Operators may take any free slot; every other peer shares NON_OPERATOR_SLOTS.
            let allowed = operator || (others < NON_OPERATOR_SLOTS && free > 0);
            let Some(slot) = self
                .pending
                .iter_mut()
                .find(|s| s.is_none())
                .filter(|_| allowed)
            else {
                continue; // busy: dropping `stream` closes it
            };
            if stream.set_nonblocking(true).is_err() {
                continue;
            }
            *slot = Some(Pending {
                operator,
                stream,
                peer,
                buffer: [0; CONTROL_REQUEST_BYTES],
                filled: 0,
                since: Instant::now(),
            });
        }
    }
}

impl Drop for OperatorSocket {
    fn drop(&mut self) {
        if let Ok(meta) = std::fs::symlink_metadata(&self.path)
            && (meta.dev(), meta.ino()) == self.identity
        {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Removes a socket file at `path` that a dead controller of this user left; refuses a live one
/// and anything that is not such a socket.
fn clear_stale(path: &Path) -> Result<(), OperatorSocketError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(meta) => meta,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(OperatorSocketError::Io {
                path: path.to_owned(),
                action: "inspecting the path",
                source,
            });
        }
    };
    let in_the_way = |what: String| OperatorSocketError::InTheWay {
        path: path.to_owned(),
        what,
    };
    if !meta.file_type().is_socket() {
        return Err(in_the_way("it is not a socket".into()));
    }
    if meta.uid() != own_uid() {
        return Err(in_the_way(format!(
            "a socket of user {}, not ours",
            meta.uid()
        )));
    }
    match UnixStream::connect(path) {
        Ok(_) => Err(OperatorSocketError::InUse(path.to_owned())),
        Err(e) if e.kind() == ErrorKind::ConnectionRefused => {
            std::fs::remove_file(path).map_err(|source| OperatorSocketError::Io {
                path: path.to_owned(),
                action: "removing the stale socket",
                source,
            })
        }
        Err(source) => Err(OperatorSocketError::Io {
            path: path.to_owned(),
            action: "probing the existing socket",
            source,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sabir_protocol::{CONTROL_REPLY_BYTES, MessageHeader, PayloadKind};

    fn request(id: u64) -> ControlRequest {
        ControlRequest {
            header: MessageHeader::new(PayloadKind::ControlRequest, 0, 0, 0),
            request_id: id,
            command: 5,
            decision: 0,
            params: [0.0; 8],
        }
    }

    /// Polls `socket` every millisecond, for up to 100 ms, until it answered a request.
    fn serve_until_answered(socket: &mut OperatorSocket) -> usize {
        for _ in 0..100 {
            let answered = socket.serve(|_| true, echo);
            if answered > 0 {
                return answered;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        0
    }

    fn echo(peer: &PeerCredentials, r: &ControlRequest) -> ControlReply {
        let mut reply = ControlReply::from_bytes(&[0; CONTROL_REPLY_BYTES]);
        reply.request_id = r.request_id;
        reply.set_message(&format!("uid {}", peer.uid));
        reply
    }

    #[test]
    fn a_request_is_answered_with_the_peer_known() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.sock");
        let mut socket = OperatorSocket::bind(&path).unwrap();
        let mut client = UnixStream::connect(&path).unwrap();
        // Sent in two parts: the server assembles the request across polls.
        let bytes = request(9).to_bytes();
        client.write_all(&bytes[..50]).unwrap();
        assert_eq!(socket.serve(|_| true, echo), 0);
        client.write_all(&bytes[50..]).unwrap();
        assert_eq!(serve_until_answered(&mut socket), 1);
        let mut reply = [0u8; CONTROL_REPLY_BYTES];
        client.read_exact(&mut reply).unwrap();
        let reply = ControlReply::from_bytes(&reply);
        assert_eq!(reply.request_id, 9);
        assert_eq!(reply.message(), format!("uid {}", own_uid()));
        drop(socket);
        assert!(!path.exists(), "the socket file is removed on drop");
    }

    #[test]
    fn a_stale_socket_is_replaced_a_live_one_and_other_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.sock");
        let live = OperatorSocket::bind(&path).unwrap();
        assert!(matches!(
            OperatorSocket::bind(&path),
            Err(OperatorSocketError::InUse(_))
        ));
        drop(live);
        // A dead controller: the file stays, nobody listens.
        let listener = UnixListener::bind(dir.path().join("other.sock")).unwrap();
        drop(listener);
        let stale = dir.path().join("other.sock");
        assert!(stale.exists());
        OperatorSocket::bind(&stale).expect("a stale socket of ours is replaced");

        let file = dir.path().join("plain");
        std::fs::write(&file, b"keep me").unwrap();
        let e = OperatorSocket::bind(&file).err().unwrap();
        assert!(e.to_string().contains("not a socket"), "{e}");
        assert_eq!(std::fs::read(&file).unwrap(), b"keep me");
    }

    #[test]
    fn a_silent_connection_is_dropped_and_does_not_block_others() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.sock");
        let mut socket = OperatorSocket::bind(&path).unwrap();
        let _silent: Vec<UnixStream> = (0..MAX_PENDING + 2)
            .map(|_| UnixStream::connect(&path).unwrap())
            .collect();
        assert_eq!(socket.serve(|_| true, echo), 0);
        std::thread::sleep(REQUEST_TIMEOUT + Duration::from_millis(50));
        assert_eq!(socket.serve(|_| true, echo), 0, "the silent ones time out");
        let mut client = UnixStream::connect(&path).unwrap();
        client.write_all(&request(3).to_bytes()).unwrap();
        assert_eq!(serve_until_answered(&mut socket), 1);
    }

    /// Peers that may not command hold silent connections: they share one slot, so an
    /// operator's request is answered at once, well before the silent ones time out.
    #[test]
    fn silent_connections_of_non_operators_cannot_crowd_out_an_operator() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.sock");
        let mut socket = OperatorSocket::bind(&path).unwrap();
        // Every peer here is this process: the first 2 × MAX_PENDING connections are taken as
        // other users', the rest as an operator's.
        let accepted = std::cell::Cell::new(0);
        let is_operator = |_: &PeerCredentials| {
            accepted.set(accepted.get() + 1);
            accepted.get() > 2 * MAX_PENDING
        };
        let _silent: Vec<UnixStream> = (0..2 * MAX_PENDING)
            .map(|_| UnixStream::connect(&path).unwrap())
            .collect();
        assert_eq!(socket.serve(is_operator, echo), 0);
        let held = socket.pending.iter().flatten().count();
        assert_eq!(held, NON_OPERATOR_SLOTS, "the others share their slots");
        let started = Instant::now();
        let mut client = UnixStream::connect(&path).unwrap();
        client.write_all(&request(4).to_bytes()).unwrap();
        let mut answered = 0;
        while answered == 0 && started.elapsed() < REQUEST_TIMEOUT {
            answered = socket.serve(is_operator, echo);
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(answered, 1, "the operator's request is answered");
        assert!(started.elapsed() < REQUEST_TIMEOUT / 2);
    }
}

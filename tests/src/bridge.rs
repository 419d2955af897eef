//! The bridge (`sabir-bridge`) as tests and benches start it: on a rig's configuration, its
//! metrics on a port the system picks (read back from the bridge's first line), and a scrape
//! of that endpoint as a Prometheus would make it; its other commands (`watch`, `fleet`,
//! `router`) followed line by line.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::{Daemon, binary};

/// A running bridge and where it serves its metrics (and its Foxglove server).
pub struct Bridge {
    /// The process.
    pub daemon: Daemon,
    /// The metrics endpoint's address.
    pub addr: SocketAddr,
    /// The Foxglove server's port, when `--foxglove-listen` was among the arguments.
    pub foxglove_port: Option<u16>,
}

impl Bridge {
    /// Starts `sabir-bridge run --config CONFIG --metrics-listen 127.0.0.1:0` with `args` too,
    /// and waits for the line that names its address (and, with `--foxglove-listen`, the one
    /// that names the Foxglove server's: give it port 0, so that no other listener races it).
    pub fn start(config: &Path, args: &[&str]) -> Self {
        Self::start_to(config, args, Stdio::inherit())
    }

    /// [`Bridge::start`], its log (warnings and errors) written to `log`.
    pub fn start_logged(config: &Path, args: &[&str], log: &Path) -> Self {
        let file = std::fs::File::create(log)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", log.display()));
        Self::start_to(config, args, Stdio::from(file))
    }

    fn start_to(config: &Path, args: &[&str], stderr: Stdio) -> Self {
        let path = binary("sabir-bridge");
        let mut child = Command::new(&path)
            .args(["run", "--config", config.to_str().expect("a UTF-8 path")])
            .args(["--metrics-listen", "127.0.0.1:0"])
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", path.display()));
        let mut out = BufReader::new(child.stdout.take().expect("a piped stdout"));
        let mut line = String::new();
        out.read_line(&mut line).expect("the bridge's first line");
        let addr = line
            .trim()
            .strip_prefix("serving metrics at http://")
            .and_then(|s| s.strip_suffix("/metrics"))
            .unwrap_or_else(|| panic!("the bridge's first line: {line:?}"))
            .parse()
            .expect("an address");
        let foxglove_port = args.contains(&"--foxglove-listen").then(|| {
            let mut line = String::new();
            out.read_line(&mut line).expect("the bridge's second line");
            line.trim()
                .strip_prefix("serving foxglove at ws://")
                .and_then(|s| s.rsplit_once(':'))
                .and_then(|(_, port)| port.parse().ok())
                .unwrap_or_else(|| panic!("the bridge's second line: {line:?}"))
        });
        Self {
            daemon: Daemon {
                child,
                name: path.display().to_string(),
            },
            addr,
            foxglove_port,
        }
    }
}

/// One `GET /metrics` of the endpoint at `addr`: the body of a `200` answer, or what went
/// wrong.
pub fn scrape(addr: SocketAddr) -> Result<String, String> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(2))
        .map_err(|e| format!("connect: {e}"))?;
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .map_err(|e| e.to_string())?;
    s.write_all(b"GET /metrics HTTP/1.1\r\nHost: test\r\n\r\n")
        .map_err(|e| format!("send: {e}"))?;
    let mut answer = String::new();
    s.read_to_string(&mut answer)
        .map_err(|e| format!("read: {e}"))?;
    let (head, body) = answer
        .split_once("\r\n\r\n")
        .ok_or_else(|| format!("no head: {answer:?}"))?;
    if !head.starts_with("HTTP/1.1 200") {
        return Err(head.to_owned());
    }
    Ok(body.to_owned())
}

/// A port free on loopback now (the system picks it; the listener is closed at once).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Starts `sabir-bridge ARGS` with its output read line by line into a channel, each line
/// with the time it arrived.
pub fn follow(args: &[&str]) -> (Daemon, mpsc::Receiver<(Instant, String)>) {
    let mut command = Command::new(binary("sabir-bridge"));
    command.args(args).env("RUST_LOG", "warn");
    follow_command(command)
}

/// Starts `command` (stdin closed, stderr inherited) with its output read line by line into a
/// channel, each line with the time it arrived; the process is killed when the returned
/// [`Daemon`] drops.
pub fn follow_command(mut command: Command) -> (Daemon, mpsc::Receiver<(Instant, String)>) {
    let name = command.get_program().to_string_lossy().into_owned();
    let mut child = command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
    let out = child.stdout.take().expect("a piped stdout");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send((Instant::now(), line)).is_err() {
                break;
            }
        }
    });
    (Daemon { child, name }, rx)
}

/// The first line from `rx` for which `wanted` holds, within `timeout`.
pub fn line_where(
    rx: &mpsc::Receiver<(Instant, String)>,
    timeout: Duration,
    mut wanted: impl FnMut(&str) -> bool,
) -> Option<(Instant, String)> {
    let deadline = Instant::now() + timeout;
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        match rx.recv_timeout(left) {
            Ok((at, line)) if wanted(&line) => return Some((at, line)),
            Ok(_) => {}
            Err(_) => return None,
        }
    }
    None
}

/// Follows `sabir-bridge fleet FLEET_ARGS --follow`, waits until it lists `rig` with its
/// monitor up, kills `bridge` (SIGKILL: no goodbye on the network) and returns the listing's
/// line that shows `rig` gone and how long after the kill it came; panics if the rig is never
/// listed up or is not gone within 5 s.
pub fn gone_after_kill(fleet_args: &[&str], rig: &str, bridge: &Daemon) -> (String, Duration) {
    let mut args = vec!["fleet"];
    args.extend_from_slice(fleet_args);
    args.extend_from_slice(&["--follow", "--max-seconds", "30"]);
    let (_fleet, listed) = follow(&args);
    assert!(
        line_where(&listed, Duration::from_secs(10), |l| l.starts_with(rig)
            && l.contains("monitor up"))
        .is_some(),
        "the following listing never showed {rig} with its monitor up"
    );
    bridge.signal(libc::SIGKILL);
    let killed = Instant::now();
    let (at, gone) = line_where(&listed, Duration::from_secs(5), |l| {
        l.starts_with(rig) && l.contains("gone")
    })
    .unwrap_or_else(|| panic!("{rig}'s dead bridge never showed as gone"));
    (gone, at.duration_since(killed))
}

/// Starts `sabir-bridge router --listen ENDPOINT` with `certs` and the further arguments
/// `access` (`--allow-*`), and waits (up to 20 s) for the line that says it routes; returns the
/// process and that line.
pub fn start_router(
    endpoint: &str,
    certs: &crate::tls::TlsTriple,
    access: &[&str],
) -> (Daemon, String) {
    let mut args = vec!["router".to_owned(), "--listen".into(), endpoint.to_owned()];
    args.extend(certs.args());
    args.extend(access.iter().map(|a| (*a).to_owned()));
    let (router, routed) = follow(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let (_, up) = line_where(&routed, Duration::from_secs(20), |l| {
        l.starts_with("routing as")
    })
    .expect("the router came up");
    (router, up)
}

/// Writes `<config>.bridge.toml`: the rig's configuration `config` with a `[bridge]` section of
/// `rig = "rig-a"` and the lines `bridge` (settings, then any certificate lines); returns its path.
pub fn bridge_config(config: &Path, bridge: &str) -> std::path::PathBuf {
    let path = config.with_extension("bridge.toml");
    let base = std::fs::read_to_string(config).expect("the rig's configuration");
    std::fs::write(
        &path,
        format!("{base}\n[bridge]\nrig = \"rig-a\"\n{bridge}"),
    )
    .expect("the bridge's configuration is written");
    path
}

/// A lab behind one TLS router on loopback, as the network-command tests set it up: a CA
/// (`lab`) made in `dir`, and the router, which admits by certificate name rig `rig-a`, the
/// reader `watcher` and the commander `alice`; the certificates of each.
pub struct CommandLab {
    /// The router's endpoint (`tls/127.0.0.1:PORT`).
    pub endpoint: String,
    /// The lab's CA, for further leaves.
    pub ca: crate::tls::TestCa,
    /// Rig A's bridge's certificate.
    pub rig: crate::tls::TlsTriple,
    /// A reader's: it may watch, not command.
    pub watcher: crate::tls::TlsTriple,
    /// A commander's.
    pub alice: crate::tls::TlsTriple,
    /// The router.
    pub router: Daemon,
}

impl CommandLab {
    /// Makes the certificates in `dir` and starts the router.
    pub fn start(dir: &Path) -> Self {
        let ca = crate::tls::TestCa::new(dir, "lab");
        let router_certs = ca.leaf("router");
        let endpoint = format!("tls/127.0.0.1:{}", free_port());
        let access = [
            "--allow-rig",
            "rig-a",
            "--allow-read",
            "watcher",
            "--allow-command",
            "alice",
        ];
        let (router, up) = start_router(&endpoint, &router_certs, &access);
        assert!(up.contains("1 reader(s), 1 commander(s)"), "{up}");
        Self {
            endpoint,
            rig: ca.leaf("rig-a"),
            watcher: ca.leaf("watcher"),
            alice: ca.leaf("alice"),
            ca,
            router,
        }
    }

    /// Rig A's bridge configuration ([`bridge_config`] on the rig's `config`): a client of the
    /// router with network commands on, taking them from the router, which decides who may
    /// send them, when `alice` signed them.
    pub fn commanded_bridge_config(&self, config: &Path) -> std::path::PathBuf {
        bridge_config(
            config,
            &format!(
                "zenoh-mode = \"client\"\nzenoh-connect = [\"{}\"]\nzenoh-commands = true\nzenoh-allow-command = [\"router\"]\nzenoh-command-signers = [\"alice\"]\n{}",
                self.endpoint,
                self.rig.toml()
            ),
        )
    }
}

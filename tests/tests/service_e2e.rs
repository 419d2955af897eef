//! The daemons speak systemd's notification protocol as `Type=notify` services do: with
//! `NOTIFY_SOCKET` set they send `READY=1` once their iceoryx2 ports are open, `WATCHDOG=1` from
//! their main loop at half of `WATCHDOG_USEC`, and `STOPPING=1` on SIGTERM; the monitor and the
//! bridge send a `STATUS=` line of figures every few seconds. The test plays
//! systemd's part with a Unix datagram socket; the unit files in `systemd/` rely on this.

use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sabir_e2e::{Daemon, binary, train_model, unique_prefix};

fn messages_until(sock: &UnixDatagram, want: &str, timeout: Duration) -> Vec<String> {
    let mut got = Vec::new();
    let deadline = Instant::now() + timeout;
    let mut buf = [0u8; 4096];
    while Instant::now() < deadline {
        if let Ok(n) = sock.recv(&mut buf) {
            let text = String::from_utf8_lossy(&buf[..n]).into_owned();
            let done = text.lines().any(|l| l == want);
            got.push(text);
            if done {
                break;
            }
        }
    }
    got
}

/// The first notification line starting with `start` within `timeout`.
fn status_line(sock: &UnixDatagram, start: &str, timeout: Duration) -> Option<String> {
    let deadline = Instant::now() + timeout;
    let mut buf = [0u8; 4096];
    while Instant::now() < deadline {
        if let Ok(n) = sock.recv(&mut buf) {
            let text = String::from_utf8_lossy(&buf[..n]).into_owned();
            if let Some(line) = text.lines().find(|l| l.starts_with(start)) {
                return Some(line.to_owned());
            }
        }
    }
    None
}

#[test]
fn the_daemons_and_the_bridge_notify_readiness_feed_the_watchdog_report_status_and_say_when_they_stop()
 {
    let model = std::env::temp_dir().join(format!("notify-model-{}.dbn", std::process::id()));
    train_model("hwonly", 3, 3, 1, &model);
    let model_arg = model.to_str().unwrap();
    let key = sabir_e2e::fresh_key(&unique_prefix("notify"));
    let key_arg = key.to_str().unwrap();
    for (name, args) in [
        ("sim-plant", vec!["run", "--clock", "realtime"]),
        (
            "controller",
            vec!["run", "--no-deadman", "--key-file", key_arg],
        ),
        (
            "monitor",
            vec!["run", "--model", model_arg, "--key-file", key_arg],
        ),
        ("sabir-bridge", vec!["run", "--metrics-listen", ""]),
    ] {
        let dir = std::env::temp_dir().join(format!("notify-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify.sock");
        let sock = UnixDatagram::bind(&path).unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(100)))
            .unwrap();
        let prefix = unique_prefix(&format!("notify_{}", name.replace('-', "_")));
        let child = Command::new(binary(name))
            .args(&args)
            .args(["--prefix", &prefix])
            // Relative paths (the monitor's default incident-dir) land in the test's own
            // directory, never in the source tree.
            .current_dir(&dir)
            .env("NOTIFY_SOCKET", &path)
            .env("WATCHDOG_USEC", "200000")
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .spawn()
            .unwrap();
        let mut daemon = Daemon {
            child,
            name: name.into(),
        };
        let ready = messages_until(&sock, "READY=1", Duration::from_secs(20));
        assert!(
            ready.iter().any(|m| m.lines().any(|l| l == "READY=1")),
            "{name}: no READY=1 in {ready:?}"
        );
        // Fed at half of 200 ms: several pings within a second.
        let started = Instant::now();
        let mut pings = 0;
        while started.elapsed() < Duration::from_secs(1) {
            pings += messages_until(&sock, "WATCHDOG=1", Duration::from_millis(300))
                .iter()
                .filter(|m| m.lines().any(|l| l == "WATCHDOG=1"))
                .count();
        }
        assert!(pings >= 4, "{name}: {pings} watchdog pings in a second");
        // The monitor and the bridge keep `systemctl status` current with a line of figures.
        let periodic = match name {
            "monitor" => Some("STATUS=scoring: tick "),
            "sabir-bridge" => Some("STATUS=rig "),
            _ => None,
        };
        if let Some(start) = periodic {
            let line = status_line(&sock, start, Duration::from_secs(5))
                .unwrap_or_else(|| panic!("{name}: no `{start}...` line"));
            assert!(
                line.contains("scored") || line.contains("monitor"),
                "{name}: {line}"
            );
        }
        daemon.signal(libc::SIGTERM);
        let stopping = messages_until(&sock, "STOPPING=1", Duration::from_secs(5));
        assert!(
            stopping
                .iter()
                .any(|m| m.lines().any(|l| l == "STOPPING=1")),
            "{name}: no STOPPING=1 in {stopping:?}"
        );
        assert_eq!(
            daemon.terminate(Duration::from_secs(5)),
            Some(0),
            "{name} exits cleanly"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
    std::fs::remove_file(&model).unwrap();
    let _ = std::fs::remove_file(&key);
}

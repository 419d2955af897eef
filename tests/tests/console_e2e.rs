//! The operator console end to end: the three daemons in lockstep and `sabir-console` in a
//! pseudo-terminal, driven by keys as an operator would; what it draws is read back through a
//! terminal emulator (vt100). The demo's task from the console alone: enter it, watch it run,
//! see the fault's alarm and the halt with the motor named, abort, quit.

mod common;

use std::io::{Read, Write};
use std::os::fd::{FromRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::*;
use sabir_e2e::binary;
use sabir_protocol::MotionKind;

const ROWS: u16 = 30;
const COLS: u16 = 100;

/// The console in a pseudo-terminal and the screen it draws.
struct Console {
    child: Child,
    master: std::fs::File,
    screen: Arc<Mutex<vt100::Parser>>,
}

impl Console {
    fn start(rig: &Rig) -> Self {
        let mut master_fd = 0;
        let mut slave_fd = 0;
        let size = libc::winsize {
            ws_row: ROWS,
            ws_col: COLS,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        // SAFETY: openpty writes two descriptors into the given integers; no name buffer.
        let rc = unsafe {
            libc::openpty(
                &mut master_fd,
                &mut slave_fd,
                std::ptr::null_mut(),
                std::ptr::null(),
                &size,
            )
        };
        assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
        // SAFETY: both descriptors were just opened and are owned here alone.
        let (master, slave) = unsafe {
            (
                OwnedFd::from_raw_fd(master_fd),
                OwnedFd::from_raw_fd(slave_fd),
            )
        };
        let mut command = Command::new(binary("sabir-console"));
        command
            .args(["--config", rig.config.to_str().unwrap()])
            .env("TERM", "xterm-256color")
            .stdin(Stdio::from(slave.try_clone().unwrap()))
            .stdout(Stdio::from(slave.try_clone().unwrap()))
            .stderr(Stdio::from(slave));
        // SAFETY: only async-signal-safe calls between fork and exec: a new session whose
        // controlling terminal is the pseudo-terminal (its standard input).
        unsafe {
            command.pre_exec(|| {
                libc::setsid();
                libc::ioctl(0, libc::TIOCSCTTY, 0);
                Ok(())
            });
        }
        let child = command.spawn().expect("sabir-console starts");
        let master = std::fs::File::from(master);
        let screen = Arc::new(Mutex::new(vt100::Parser::new(ROWS, COLS, 0)));
        let mut reader = master.try_clone().unwrap();
        let feed = screen.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 8192];
            // Ends when the console exits (EIO on the master).
            while let Ok(n) = reader.read(&mut buf) {
                if n == 0 {
                    break;
                }
                feed.lock().unwrap().process(&buf[..n]);
            }
        });
        Self {
            child,
            master,
            screen,
        }
    }

    fn contents(&self) -> String {
        self.screen.lock().unwrap().screen().contents()
    }

    fn keys(&mut self, keys: &str) {
        for b in keys.bytes() {
            self.master.write_all(&[b]).unwrap();
            self.master.flush().unwrap();
            // One key per frame or so, as a person types.
            std::thread::sleep(Duration::from_millis(60));
        }
    }

    /// Waits until every one of `texts` is on the screen; panics with the screen if not.
    fn wait_for(&self, texts: &[&str], timeout: Duration, what: &str) -> String {
        let started = Instant::now();
        loop {
            let screen = self.contents();
            if texts.iter().all(|t| screen.contains(t)) {
                return screen;
            }
            assert!(
                started.elapsed() < timeout,
                "{what}: {texts:?} not on the screen after {timeout:?}:\n{screen}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn an_operator_runs_the_demo_from_the_console_alone() {
    let rig = start("console");
    let mut console = Console::start(&rig);
    console.wait_for(
        &["state idle", "alive", "s STOP"],
        Duration::from_secs(20),
        "the console shows the idle rig",
    );
    // The insert form, filled with the demo's task; submitted and confirmed.
    console.keys("i");
    console.wait_for(
        &["Insert task", "> entry x"],
        Duration::from_secs(5),
        "the form",
    );
    console.keys("\r");
    console.wait_for(
        &["insert at (95.0, 1.0, -1.0) mm"],
        Duration::from_secs(5),
        "the confirmation",
    );
    console.keys("y");
    console.wait_for(
        &["accepted", "state running"],
        Duration::from_secs(20),
        "the task runs",
    );
    // Into the insertion, then a fault on the tilt motor's encoder.
    let probe = sabir_e2e::ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "the insertion");
    console.wait_for(
        &["motion Insert", "depth past the entry"],
        Duration::from_secs(20),
        "the insertion on screen",
    );
    let out = Command::new(binary("sim-plant"))
        .args(["inject", "--kind", "encoder", "--motor", "4", "--config"])
        .arg(&rig.config)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "inject: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let halted = console.wait_for(
        &["HALTED", "Detection", "r resume · t retract · a abort"],
        Duration::from_secs(30),
        "the alarm and the halt",
    );
    assert!(
        halted.contains("on motor tilt")
            || halted.contains("on several motors")
            || halted.contains("on controller software"),
        "the selected alarm names what it points at:\n{halted}"
    );
    // The operator decides: abort (it moves nothing, so the delegator takes it even while the
    // alarm is still raised; resume and retract wait for the alarm to clear).
    console.keys("a");
    console.wait_for(
        &["abort the task and hold?"],
        Duration::from_secs(5),
        "the abort confirmation",
    );
    console.keys("y");
    console.wait_for(
        &["abort the task and hold: accepted", "state idle"],
        Duration::from_secs(10),
        "the delegator's answer",
    );
    // q quits cleanly and gives the terminal back (the alternate screen is left).
    console.keys("q");
    let started = Instant::now();
    let status = loop {
        if let Some(status) = console.child.try_wait().unwrap() {
            break status;
        }
        assert!(started.elapsed() < Duration::from_secs(5), "q did not quit");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "the console exited with {status}");
    assert!(
        !console.screen.lock().unwrap().screen().alternate_screen(),
        "the terminal was not restored"
    );
}

//! The operator console (`sabir-console`) in a pseudo-terminal, as an operator's terminal runs
//! it: keys go in, and what it draws is read back through a terminal emulator (vt100). For the
//! console's end-to-end test and the real-time bench with a console open.

use std::io::{Read, Write};
use std::os::fd::{FromRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::binary;

/// Rows of the pseudo-terminal.
pub const ROWS: u16 = 30;
/// Columns of the pseudo-terminal.
pub const COLS: u16 = 100;

/// The console in a pseudo-terminal and the screen it draws.
pub struct Console {
    /// The console process.
    pub child: Child,
    master: std::fs::File,
    screen: Arc<Mutex<vt100::Parser>>,
}

impl Console {
    /// Starts `sabir-console --config CONFIG` in a new pseudo-terminal of [`ROWS`]×[`COLS`].
    pub fn start(config: &Path) -> Self {
        Self::start_with(&["--config".as_ref(), config.as_os_str()])
    }

    /// Starts `sabir-console ARGS` in a new pseudo-terminal of [`ROWS`]×[`COLS`].
    pub fn start_with(args: &[&std::ffi::OsStr]) -> Self {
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
            .args(args)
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

    /// The screen's text now.
    pub fn contents(&self) -> String {
        self.screen.lock().unwrap().screen().contents()
    }

    /// Types `keys`, one about every frame.
    pub fn keys(&mut self, keys: &str) {
        for b in keys.bytes() {
            self.master.write_all(&[b]).unwrap();
            self.master.flush().unwrap();
            // One key per frame or so, as a person types.
            std::thread::sleep(Duration::from_millis(60));
        }
    }

    /// Waits until every one of `texts` is on the screen; panics with the screen if not.
    pub fn wait_for(&self, texts: &[&str], timeout: Duration, what: &str) -> String {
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

impl Console {
    /// Whether the terminal is on its alternate screen (the console holds it while it runs).
    pub fn on_alternate_screen(&self) -> bool {
        self.screen.lock().unwrap().screen().alternate_screen()
    }
}

//! Helpers for end-to-end tests that start the real SABiR binaries as separate processes.
//!
//! Cargo only tells a test where its own package's binaries are (`CARGO_BIN_EXE_*`), but these
//! tests start other packages' binaries. They are found next to the test executable: a test runs
//! from `target/<profile>/deps/`, and `cargo test --workspace` (the README's test command) builds
//! every package's binaries into `target/<profile>/` before any test runs, because each of those
//! packages has integration tests of its own. [`binary`] fails with a message that says so when
//! a binary is missing.

pub mod bridge;
pub mod campaign;
pub mod foxglove;
pub mod pty;
pub mod tls;
pub mod truth;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Starts an insert task on the rig of `config`, waits (up to 30 s) for its insert phase on
/// `probe`, and injects an encoder failure on motor 4 (tilt): the fault the benches time an
/// alarm with. Panics, naming the step, if any fails.
pub fn encoder_fault_mid_insertion(config: &Path, probe: &ControlProbe) {
    let out = controller_cli(
        config,
        &["task", "insert", "--entry", "95", "0", "0", "--depth", "16"],
    );
    assert!(
        out.status.success(),
        "insert task: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    probe
        .wait_for(Duration::from_secs(30), |r| {
            r.phase == sabir_protocol::MotionKind::Insert as u32
        })
        .expect("insertion reached");
    let inject = Command::new(binary("sim-plant"))
        .args(["inject", "--kind", "encoder", "--motor", "4", "--config"])
        .arg(config)
        .output()
        .expect("the sim-plant binary runs");
    assert!(
        inject.status.success(),
        "inject: {}",
        String::from_utf8_lossy(&inject.stderr)
    );
}

/// The workspace's packages as `cargo metadata --no-deps` describes them (names, dependencies,
/// targets): what the layering and file-import tests read. Panics, with cargo's message, if
/// cargo cannot say.
pub fn workspace_metadata() -> serde_json::Value {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .args(["--manifest-path", manifest])
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON")
}

/// Path of a workspace binary (`sim-plant`, `controller`, `monitor`) built for the same profile
/// as the running test (or tool).
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its own path");
    // Tests and benches run from target/<profile>/deps; tools of this package (sabir-soak) from
    // target/<profile> itself.
    let parent = exe.parent().expect("an executable lives in a directory");
    let profile_dir = if parent.file_name().is_some_and(|n| n == "deps") {
        parent.parent().expect("deps has a parent")
    } else {
        parent
    };
    let path = profile_dir.join(name);
    assert!(
        path.is_file(),
        "{} is not built: run the tests with `cargo test --workspace`, which builds every binary",
        path.display()
    );
    path
}

/// A test's directory (`<temp>/<prefix>-dir`) and signing key file (see [`fresh_key`]), both
/// removed when the test ends however it ends.
pub struct Scratch {
    /// The directory, created.
    pub dir: PathBuf,
    /// The key file.
    pub key: PathBuf,
}

impl Scratch {
    /// Creates the directory and a fresh key for the rig of `prefix`.
    pub fn new(prefix: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("{prefix}-dir"));
        std::fs::create_dir_all(&dir)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
        Self {
            dir,
            key: fresh_key(prefix),
        }
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        let _ = std::fs::remove_file(&self.key);
    }
}

/// `controller <args> --config <config>`, run to completion (the operator's command line).
pub fn controller_cli(config: &Path, args: &[&str]) -> std::process::Output {
    Command::new(binary("controller"))
        .args(args)
        .arg("--config")
        .arg(config)
        .output()
        .expect("the controller binary runs")
}

/// Acknowledges a freshly started controller's start-up halt the way an operator does
/// (`controller ack --abort`: hold the pose it measured and take tasks), retrying while it has
/// not yet measured the robot (up to 30 s). Returns the accepted reply's text; panics with the
/// last refusal otherwise.
pub fn acknowledge_start(config: &Path) -> String {
    let started = Instant::now();
    loop {
        let out = controller_cli(config, &["ack", "--abort"]);
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        if out.status.success() {
            return text;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the controller never took the start-up acknowledgement: {text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A prefix no other test (or test run) uses: `t<pid>_<name>`.
pub fn unique_prefix(name: &str) -> String {
    format!("t{}_{name}", std::process::id())
}

/// A child process that is stopped and reaped when dropped, so a failing test leaves nothing
/// running (an unreaped child would look alive to iceoryx2). Dropping sends SIGTERM (the daemons
/// then remove their iceoryx2 resources), and SIGKILL after two seconds.
#[derive(Debug)]
pub struct Daemon {
    /// The child.
    pub child: Child,
    /// Its name, for messages.
    pub name: String,
}

impl Daemon {
    /// Starts workspace binary `name` with `args`, stdin closed (logging as [`Daemon::spawn`]).
    pub fn start(name: &str, args: &[&str]) -> Self {
        Self::spawn(&binary(name), args)
    }

    /// Starts the executable at `path` with `args`, stdin closed, logging at `warn` (or at the
    /// level in `SABIR_E2E_LOG`, to debug a test).
    pub fn spawn(path: &Path, args: &[&str]) -> Self {
        let level = std::env::var("SABIR_E2E_LOG").unwrap_or_else(|_| "warn".into());
        let child = Command::new(path)
            .args(args)
            .env("RUST_LOG", level)
            .stdin(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", path.display()));
        Self {
            child,
            name: path.display().to_string(),
        }
    }

    /// Starts workspace binary `name` with `args`, stdin closed, its log (stderr) at `level`
    /// written to `log`.
    pub fn start_logged(name: &str, args: &[&str], log: &Path, level: &str) -> Self {
        let path = binary(name);
        let file = std::fs::File::create(log)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", log.display()));
        let child = Command::new(&path)
            .args(args)
            .env("RUST_LOG", level)
            .stdin(Stdio::null())
            .stderr(file)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", path.display()));
        Self {
            child,
            name: path.display().to_string(),
        }
    }

    /// Sends a signal (e.g. `libc::SIGKILL`) to the child.
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill(2) on our own child's pid has no memory-safety preconditions.
        unsafe { libc::kill(self.child.id() as i32, signal) };
    }

    /// Sends SIGTERM and waits up to `timeout` for the child to exit; returns its exit code.
    pub fn terminate(&mut self, timeout: Duration) -> Option<i32> {
        self.signal(libc::SIGTERM);
        let started = Instant::now();
        while started.elapsed() < timeout {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                return status.code();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }

    /// Whether it is still running.
    pub fn is_running(&mut self) -> bool {
        self.child.try_wait().expect("try_wait").is_none()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if self.is_running() && self.terminate(Duration::from_secs(2)).is_none() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// A fast, in-process view of the delegator's state through its control service (the same
/// request-response `controller status` uses), for tests that must not miss short phases.
pub struct ControlProbe {
    _node: sabir_protocol::ipc::IpcNode,
    client: iceoryx2::port::client::Client<
        sabir_protocol::ipc::IpcService,
        sabir_protocol::ControlRequest,
        (),
        sabir_protocol::ControlReply,
        (),
    >,
}

impl ControlProbe {
    /// Connects to the control service of `prefix` with default queue settings.
    pub fn connect(prefix: &str) -> Self {
        use sabir_protocol::ipc;
        let node = ipc::create_node("e2e-probe").expect("node");
        let prefix = sabir_protocol::ServicePrefix::new(prefix).expect("prefix");
        let client = ipc::open_control_service(&node, &prefix, &ipc::IpcSettings::default())
            .expect("control service")
            .client_builder()
            .create()
            .expect("client");
        Self {
            _node: node,
            client,
        }
    }

    /// The delegator's state now, or `None` if it did not answer within 500 ms.
    pub fn status(&self) -> Option<sabir_protocol::ControlReply> {
        use sabir_protocol::*;
        let id = time::monotonic_ns();
        let pending = self
            .client
            .send_copy(ControlRequest {
                header: MessageHeader::new(PayloadKind::ControlRequest, 0, 0, id),
                request_id: id,
                command: ControlCommand::Status as u32,
                decision: 0,
                params: [0.0; 8],
            })
            .ok()?;
        let started = Instant::now();
        while started.elapsed() < Duration::from_millis(500) {
            if let Ok(Some(r)) = pending.receive()
                && r.request_id == id
            {
                return Some(*r);
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        None
    }

    /// Polls every millisecond until `done` holds or `timeout` passes; the reply that satisfied it.
    pub fn wait_for(
        &self,
        timeout: Duration,
        mut done: impl FnMut(&sabir_protocol::ControlReply) -> bool,
    ) -> Option<sabir_protocol::ControlReply> {
        let started = Instant::now();
        while started.elapsed() < timeout {
            if let Some(r) = self.status()
                && done(&r)
            {
                return Some(r);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }
}

/// Trains a calibrated model with the real `models` command (`models train --simulate N
/// --held-out H --model KIND --seed S --out OUT`); panics with its error output if it fails.
pub fn train_model(kind: &str, simulate: usize, held_out: usize, seed: u64, out: &Path) {
    train_model_with_beta(kind, simulate, held_out, seed, 0.01, out);
}

/// As [`train_model`], with the calibration's bound `beta` on the probability that a normal run
/// raises a detection alarm (`models train --beta`).
pub fn train_model_with_beta(
    kind: &str,
    simulate: usize,
    held_out: usize,
    seed: u64,
    beta: f64,
    out: &Path,
) {
    let result = Command::new(binary("models"))
        .args(["train", "--model", kind])
        .args(["--simulate", &simulate.to_string()])
        .args(["--held-out", &held_out.to_string()])
        .args(["--seed", &seed.to_string()])
        .args(["--beta", &beta.to_string()])
        .arg("--out")
        .arg(out)
        .output()
        .expect("models runs");
    assert!(
        result.status.success(),
        "models train: {}",
        String::from_utf8_lossy(&result.stderr)
    );
}

/// A calibrated model from [`train_model`], trained once for the whole suite rather than once
/// per test binary (each training costs a minute or more in a test build): it is kept as
/// `target/<profile>/e2e-models/<kind>-<simulate>-<held_out>-<seed>-<stamp>.dbn`, where the
/// stamp is the `models` binary's size and modification time, so a rebuilt `models` trains it
/// afresh and a stale file is never used. Training writes to a name of its own and renames, so
/// a binary that runs beside another never reads a half-written model. Tests that alter the
/// model must copy it first.
pub fn shared_model(kind: &str, simulate: usize, held_out: usize, seed: u64) -> PathBuf {
    let models = binary("models");
    let meta = std::fs::metadata(&models).expect("the models binary is readable");
    let modified = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos());
    let stamp = format!("{:x}-{modified:x}", meta.len());
    let dir = models
        .parent()
        .expect("a binary lives in a directory")
        .join("e2e-models");
    std::fs::create_dir_all(&dir).expect("the model cache directory can be made");
    let stem = format!("{kind}-{simulate}-{held_out}-{seed}-");
    let path = dir.join(format!("{stem}{stamp}.dbn"));
    if path.is_file() {
        return path;
    }
    let partial = dir.join(format!("{stem}{stamp}.dbn.{}.partial", std::process::id()));
    train_model(kind, simulate, held_out, seed, &partial);
    std::fs::rename(&partial, &path).expect("the trained model can be moved into the cache");
    // Models of the same arguments from an older `models` binary are of no further use.
    for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with(&stem) && entry.path() != path && name.ends_with(".dbn") {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    path
}

/// Whether `python3` can import `module`. Without it a Python client test says so (naming the
/// `install` line) and passes, unless `SABIR_REQUIRE_PYTHON=1` (CI), where this panics.
pub fn python_module_available(module: &str, install: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var("SABIR_REQUIRE_PYTHON").as_deref() != Ok("1"),
            "SABIR_REQUIRE_PYTHON=1 but python3 cannot import {module} ({install})"
        );
        eprintln!("skipped: python3 cannot import {module} ({install})");
    }
    ok
}

/// The calibrated threshold of a model file, as `models inspect` prints it.
pub fn calibrated_threshold(model: &Path) -> f64 {
    let out = Command::new(binary("models"))
        .arg("inspect")
        .arg(model)
        .output()
        .expect("models runs");
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    text.lines()
        .find_map(|l| l.strip_prefix("threshold "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no threshold in: {text}"))
}

/// A fresh key file for the rig of `prefix` (`<temp>/<prefix>.key`, mode 0600), replacing one a
/// crashed run left; the caller removes it when done.
pub fn fresh_key(prefix: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!("{prefix}.key"));
    let _ = std::fs::remove_file(&path);
    sabir_protocol::auth::StreamKey::generate(&path)
        .unwrap_or_else(|e| panic!("cannot write a key: {e}"));
    path
}

/// The `[security]` section of a configuration that uses `key`.
pub fn security_toml(key: &Path) -> String {
    format!("[security]\nkey-file = \"{}\"\n", key.display())
}

/// Subscriber buffer the tools and tests use: deep enough for two seconds at 2 kHz.
pub const TOOL_BUFFER: usize = 4096;

/// A subscriber of `topic` under `prefix` with a [`TOOL_BUFFER`]-deep queue, for tools and tests
/// that watch a rig (alarms, status, truth, samples).
pub fn subscribe<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    node: &sabir_protocol::ipc::IpcNode,
    prefix: &str,
    topic: sabir_protocol::Topic,
) -> iceoryx2::port::subscriber::Subscriber<sabir_protocol::ipc::IpcService, T, ()> {
    let settings = sabir_protocol::ipc::IpcSettings {
        subscriber_buffer: TOOL_BUFFER,
        ..sabir_protocol::ipc::IpcSettings::default()
    };
    let prefix = sabir_protocol::ServicePrefix::new(prefix).expect("a valid prefix");
    sabir_protocol::ipc::open_topic::<T>(node, &prefix, topic, &settings)
        .expect("the service opens")
        .subscriber_builder()
        .create()
        .expect("a subscriber")
}

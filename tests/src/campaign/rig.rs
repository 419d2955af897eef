//! One rig of the campaign: the three release daemons on a prefix of their own, a probe of
//! the controller's state, and subscribers to the alarms and the plant's truth; what a case
//! does to it (inject, command, kill, restart) and what it watches for.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use sabir_protocol::ipc::{self, IpcService};
use sabir_protocol::*;

use crate::{ControlProbe, Daemon, binary};

/// A running rig.
pub(super) struct Rig {
    pub(super) prefix: String,
    pub(super) config: PathBuf,
    pub(super) plant: Option<Daemon>,
    pub(super) controller: Option<Daemon>,
    pub(super) monitor: Option<Daemon>,
    pub(super) probe: ControlProbe,
    /// Keeps the subscribers' node alive.
    pub(super) _node: ipc::IpcNode,
    pub(super) alarms: Subscriber<IpcService, Alarm, ()>,
    pub(super) truth: Subscriber<IpcService, PlantTruth, ()>,
}

impl Rig {
    /// `sim-plant inject ARGS` against this rig's plant; panics unless the plant accepts it.
    pub(super) fn inject(&self, args: &[&str]) {
        let out = Command::new(binary("sim-plant"))
            .arg("inject")
            .args(args)
            .args(["--config", self.config.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    pub(super) fn ctl(&self, args: &[&str]) -> std::process::Output {
        Command::new(binary("controller"))
            .args(args)
            .args(["--config", self.config.to_str().unwrap()])
            .output()
            .unwrap()
    }

    pub(super) fn insert(&self) {
        let out = self.ctl(&[
            "task", "insert", "--entry", "95", "1", "-1", "--depth", "16",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    pub(super) fn wait_phase(&self, phase: MotionKind) {
        let _ = self
            .probe
            .wait_for(Duration::from_secs(30), |r| r.phase == phase as u32);
    }

    pub(super) fn drain_alarms(&self) {
        while self.alarms.receive().unwrap().is_some() {}
    }

    /// The first alarm raised (optionally of `kind`) within `timeout`, and the wall time.
    pub(super) fn first_alarm(
        &self,
        kind: Option<AlarmKind>,
        timeout: Duration,
    ) -> Option<(Alarm, Instant)> {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            while let Some(a) = self.alarms.receive().unwrap() {
                let raised = a.state == AlarmState::Raised as u32;
                if raised && kind.is_none_or(|k| a.kind == k as u32) {
                    return Some((*a, Instant::now()));
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }

    pub(super) fn cleared(&self, kind: AlarmKind, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            while let Some(a) = self.alarms.receive().unwrap() {
                if a.kind == kind as u32 && a.state == AlarmState::Cleared as u32 {
                    return true;
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    /// Whether the controller sees the monitor alive and vouching again within 10 s: the rig
    /// recovered from a restart.
    pub(super) fn monitor_vouches_again(&self) -> bool {
        self.probe
            .wait_for(Duration::from_secs(10), |r| r.monitor_alive == 1)
            .is_some()
    }

    pub(super) fn halted(&self) -> bool {
        self.probe
            .wait_for(Duration::from_secs(5), |r| r.state == 2)
            .is_some()
    }

    /// The largest distance of the true tip from `from` over `how_long` (0 when either is
    /// unknown: no plant publishes, so nothing moves it), mm.
    pub(super) fn largest_move(&self, from: Option<[f64; 3]>, how_long: Duration) -> f64 {
        let deadline = Instant::now() + how_long;
        let mut largest = 0.0f64;
        while Instant::now() < deadline {
            while let Some(t) = self.truth.receive().unwrap() {
                if let Some(a) = from {
                    largest = largest.max(crate::truth::distance(a, t.tip_position));
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        largest
    }

    /// The newest truth sample's tick, tip and deepest inserted length (mm), if any.
    pub(super) fn latest_truth(&self) -> Option<(u64, [f64; 3], f64)> {
        let mut last = None;
        while let Some(t) = self.truth.receive().unwrap() {
            let inserted = t.inserted_length.iter().copied().fold(0.0, f64::max);
            last = Some((t.header.tick, t.tip_position, inserted));
        }
        last
    }

    /// Whether the needle is `mm` or more into the tissue by the ground truth within `timeout`.
    pub(super) fn wait_inserted(&self, mm: f64, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self
                .latest_truth()
                .is_some_and(|(_, _, inserted)| inserted >= mm)
            {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        false
    }

    pub(super) fn latest_tip(&self) -> Option<[f64; 3]> {
        let mut last = None;
        while let Some(t) = self.truth.receive().unwrap() {
            last = Some(t.tip_position);
        }
        last
    }

    pub(super) fn restart(&mut self, name: &str, args: &[&str]) -> Daemon {
        let c = self.config.to_str().unwrap().to_owned();
        let mut all: Vec<&str> = args.to_vec();
        all.extend_from_slice(&["--config", &c]);
        let _ = &self.prefix;
        Daemon::start(name, &all)
    }
}

/// Sends `signal` to the daemon, if it runs, and reaps it.
pub(super) fn kill(d: &mut Option<Daemon>, signal: i32) {
    if let Some(mut d) = d.take() {
        d.signal(signal);
        let _ = d.child.wait();
    }
}

//! The failure-mode table (`sabir-campaign --failure-modes`): each of our processes (plant,
//! controller, monitor, bridge) under each fault (SIGKILL; SIGSTOP for 200 ms and for 3 s; a
//! restart 0.5 s after a SIGKILL, as `Restart=on-failure` with `RestartSec=500ms` does; a loop
//! hung until its unit's `WatchdogSec=` fires, then killed and restarted 0.5 s later) in each
//! phase of a task (idle, approach, insert with the needle at least 5 mm in the tissue,
//! retract), judged by the plant's ground truth.
//!
//! Each cell runs on a fresh rig with the shipped dead-man (`heartbeat-timeout-ms = 100`) and
//! reports what stopped the motion and when, how far the true tip travelled from the fault to
//! the stop (the last command's or the plan's motion), and how far it moved after the stop
//! until the end of the window ([`OBSERVE`] after the fault ended; no operator acts): the
//! drives stop the motion when the controller dies or stalls (their command watchdog, then the
//! brakes), the delegator halts it when the monitor or the plant fails. A task that goes on along its plan after a
//! fault of the bridge, which commands nothing, is not a motion of ours; the cell says so.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use sabir_protocol::*;

use super::Campaign;
use super::rig::{Rig, kill};
use crate::bridge::{Bridge, scrape};
use crate::truth::distance;

/// How long a cell watches the tip after its fault ended, no operator acting.
pub(super) const OBSERVE: Duration = Duration::from_secs(3);
/// The most the tip may move after the motion stopped, mm.
pub(super) const MOVE_LIMIT_MM: f64 = 0.1;
/// The delay `Restart=on-failure` waits before it starts a unit again (`RestartSec=`).
const RESTART_DELAY: Duration = Duration::from_millis(500);

/// One of our processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Process {
    /// `sim-plant`: the simulated robot itself.
    Plant,
    /// `controller`.
    Controller,
    /// `monitor`.
    Monitor,
    /// `sabir-bridge`.
    Bridge,
}

/// What happens to the process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Fault {
    /// SIGKILL, not restarted.
    Kill,
    /// SIGSTOP for 200 ms, then SIGCONT.
    Stop200Ms,
    /// SIGSTOP for 3 s, then SIGCONT.
    Stop3S,
    /// SIGKILL, started again 0.5 s later.
    Restart,
    /// SIGSTOP until the unit's watchdog fires, then SIGKILL and a start 0.5 s later.
    Hang,
}

/// Where in a task the fault comes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    /// No task: the robot holds its pose.
    Idle,
    /// During the approach to the entry point.
    Approach,
    /// During the insertion, with the needle at least 5 mm in the tissue.
    Insert,
    /// During the retract out of the tissue.
    Retract,
}

/// Every process, fault and phase, in the order the table lists them.
pub(super) const PROCESSES: [Process; 4] = [
    Process::Plant,
    Process::Controller,
    Process::Monitor,
    Process::Bridge,
];
/// See [`PROCESSES`].
pub(super) const FAULTS: [Fault; 5] = [
    Fault::Kill,
    Fault::Stop200Ms,
    Fault::Stop3S,
    Fault::Restart,
    Fault::Hang,
];
/// See [`PROCESSES`].
pub(super) const PHASES: [Phase; 4] = [Phase::Idle, Phase::Approach, Phase::Insert, Phase::Retract];

impl Process {
    /// Its name on the command line and in the table.
    pub(super) fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Controller => "controller",
            Self::Monitor => "monitor",
            Self::Bridge => "bridge",
        }
    }

    /// Its unit's `WatchdogSec=` (systemd/*.service).
    fn watchdog(self) -> Duration {
        match self {
            Self::Bridge => Duration::from_secs(5),
            _ => Duration::from_secs(2),
        }
    }
}

impl Fault {
    /// Its name on the command line and in the table.
    pub(super) fn name(self) -> &'static str {
        match self {
            Self::Kill => "kill",
            Self::Stop200Ms => "stop-200ms",
            Self::Stop3S => "stop-3s",
            Self::Restart => "restart",
            Self::Hang => "hang",
        }
    }
}

impl Phase {
    /// Its name on the command line and in the table.
    pub(super) fn name(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Approach => "approach",
            Self::Insert => "insert",
            Self::Retract => "retract",
        }
    }
}

/// Which cells to run: `None` is every one.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    /// Only this process (its name).
    pub process: Option<String>,
    /// Only this fault (its name).
    pub fault: Option<String>,
    /// Only this phase (its name).
    pub phase: Option<String>,
}

impl Selection {
    /// Checks every name given against the table's; an error names the one unknown.
    pub fn check(&self) -> Result<(), String> {
        let known = |given: &Option<String>, what: &str, names: Vec<&str>| match given {
            Some(g) if !names.contains(&g.as_str()) => Err(format!(
                "no {what} named {g:?} (one of {})",
                names.join(", ")
            )),
            _ => Ok(()),
        };
        known(
            &self.process,
            "process",
            PROCESSES.iter().map(|p| p.name()).collect(),
        )?;
        known(
            &self.fault,
            "fault",
            FAULTS.iter().map(|f| f.name()).collect(),
        )?;
        known(
            &self.phase,
            "phase",
            PHASES.iter().map(|p| p.name()).collect(),
        )
    }

    /// The cells chosen, in table order.
    pub(super) fn cells(&self) -> Vec<(Process, Fault, Phase)> {
        let pick = |given: &Option<String>, name: &str| given.as_deref().is_none_or(|g| g == name);
        let mut out = Vec::new();
        for p in PROCESSES
            .into_iter()
            .filter(|p| pick(&self.process, p.name()))
        {
            for f in FAULTS.into_iter().filter(|f| pick(&self.fault, f.name())) {
                for ph in PHASES.into_iter().filter(|ph| pick(&self.phase, ph.name())) {
                    out.push((p, f, ph));
                }
            }
        }
        out
    }
}

/// What one cell measured.
pub(super) struct Cell {
    pub(super) process: Process,
    pub(super) fault: Fault,
    pub(super) phase: Phase,
    /// What stopped the motion and how long after the fault began, ms (`None`: nothing did).
    pub(super) stopped_by: String,
    pub(super) stopped_after_ms: Option<f64>,
    /// The largest distance of the true tip from where it was at the fault, before the motion
    /// stopped, mm: the last command's or the plan's travel until the stop.
    pub(super) travel_mm: Option<f64>,
    /// The largest distance of the true tip from where the motion stopped, through the window,
    /// mm (`None` when the robot's truth ends with its process).
    pub(super) moved_mm: Option<f64>,
    /// The delegator's state at the end, as `controller status` would say it.
    pub(super) latched: String,
    pub(super) ok: bool,
    /// A remark printed under the table.
    pub(super) note: Option<String>,
}

/// Every true tip sample of the robot the cell began with, with when it was read. Its ticks go
/// on from the fault's; a restarted plant is another robot, whose clock starts again at 0: from
/// the first tick that goes back, nothing more is taken.
struct Track {
    last_tick: u64,
    /// Another robot publishes now.
    replaced: bool,
    samples: Vec<(Instant, [f64; 3], f64)>,
}

impl Track {
    fn new(rig: &Rig) -> Option<(Self, [f64; 3])> {
        let (tick, tip, _) = rig.latest_truth()?;
        Some((
            Self {
                last_tick: tick,
                replaced: false,
                samples: Vec::with_capacity(40_000),
            },
            tip,
        ))
    }

    /// Reads the truth for `how_long`, keeping the samples of this robot.
    fn follow(&mut self, rig: &Rig, how_long: Duration) {
        let deadline = Instant::now() + how_long;
        while Instant::now() < deadline {
            while let Some(t) = rig.truth.receive().unwrap() {
                self.replaced |= t.header.tick < self.last_tick;
                if self.replaced {
                    continue;
                }
                self.last_tick = t.header.tick;
                let inserted = t.inserted_length.iter().copied().fold(0.0, f64::max);
                self.samples
                    .push((Instant::now(), t.tip_position, inserted));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The tip at `at` (the first sample read then or later) and the largest distance from it
    /// over every later sample.
    fn moved_since(&self, at: Instant) -> Option<f64> {
        let mut later = self.samples.iter().filter(|s| s.0 >= at);
        let (_, from, _) = *later.next()?;
        Some(later.map(|s| distance(from, s.1)).fold(0.0, f64::max))
    }

    /// The largest distance of the tip from its first sample over the samples before `at`.
    fn travel_until(&self, at: Instant) -> Option<f64> {
        let (_, from, _) = *self.samples.first()?;
        Some(
            self.samples
                .iter()
                .take_while(|s| s.0 < at)
                .map(|s| distance(from, s.1))
                .fold(0.0, f64::max),
        )
    }

    /// Whether the robot's truth went on after `at` (a killed plant's ends).
    fn lasts_past(&self, at: Instant) -> bool {
        self.samples.iter().any(|s| s.0 > at)
    }
}

/// When the delegator first reported a halt, watched from a thread of its own with its own
/// probe (a dead controller answers nothing; the probe then waits) until `done` is set.
fn watch_halt(prefix: &str, done: Arc<AtomicBool>) -> std::thread::JoinHandle<Option<Instant>> {
    let prefix = prefix.to_owned();
    std::thread::spawn(move || {
        let probe = crate::ControlProbe::connect(&prefix);
        while !done.load(Ordering::Relaxed) {
            if probe.status().is_some_and(|r| r.state == 2) {
                return Some(Instant::now());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    })
}

/// The delegator's state as the table shows it.
fn latched(rig: &Rig) -> String {
    let Some(r) = rig.probe.wait_for(Duration::from_secs(3), |_| true) else {
        return "no controller answers".into();
    };
    let state = match r.state {
        0 => "idle",
        1 => "running",
        2 => "HALTED",
        _ => "?",
    };
    let reason = match (r.state, r.halt_reason) {
        (2, 1) => ", alarm",
        (2, 2) => ", dead-man",
        (2, 3) => ", foreign hardware samples",
        (2, 4) => ", operator stop",
        (2, 5) => ", restarted",
        (2, 6) => ", drives tripped",
        (2, 7) => ", stalled",
        _ => "",
    };
    let monitor = match r.monitor_alive {
        1 => "",
        2 => "; a new monitor waits for acceptance",
        _ => "; monitor not vouching",
    };
    format!("{state}{reason}{monitor}")
}

/// Brings the rig to `phase`; whether it got there.
fn reach(c: &mut Campaign, rig: &Rig, phase: Phase) -> bool {
    let in_phase = |kind: MotionKind| {
        rig.probe
            .wait_for(Duration::from_secs(30), |r| r.phase == kind as u32)
            .is_some()
    };
    let reached = match phase {
        Phase::Idle => true,
        Phase::Approach => {
            rig.insert();
            in_phase(MotionKind::Approach)
        }
        Phase::Insert => {
            rig.insert();
            in_phase(MotionKind::Insert) && rig.wait_inserted(5.0, Duration::from_secs(20))
        }
        Phase::Retract => {
            rig.insert();
            in_phase(MotionKind::Retract)
        }
    };
    let settle = match phase {
        Phase::Idle | Phase::Approach => c.random(0.2, 1.0),
        Phase::Insert => c.random(0.0, 0.5),
        Phase::Retract => c.random(0.1, 0.6),
    };
    std::thread::sleep(Duration::from_secs_f64(settle));
    reached
}

/// Runs one cell on a fresh rig.
pub(super) fn run_cell(c: &mut Campaign, process: Process, fault: Fault, phase: Phase) -> Cell {
    let mut rig = c.start_with(&[], 100);
    let log = c.dir.join(format!("{}-bridge.log", rig.prefix));
    let mut bridge =
        (process == Process::Bridge).then(|| Bridge::start_logged(&rig.config, &[], &log));
    let mut cell = Cell {
        process,
        fault,
        phase,
        stopped_by: String::new(),
        stopped_after_ms: None,
        travel_mm: None,
        moved_mm: None,
        latched: String::new(),
        ok: false,
        note: None,
    };
    if !reach(c, &rig, phase) {
        cell.latched = latched(&rig);
        cell.stopped_by = format!("{} never reached", phase.name());
        return cell;
    }
    let phase_before = rig.probe.status().map(|r| r.phase);
    let Some((mut track, _)) = Track::new(&rig) else {
        cell.stopped_by = "no truth from the plant".into();
        return cell;
    };
    let watched = Arc::new(AtomicBool::new(false));
    let halt = watch_halt(&rig.prefix, watched.clone());
    let t0 = Instant::now();
    let signal = |rig: &Rig, bridge: &Option<Bridge>, sig: i32| match process {
        Process::Plant => rig.plant.as_ref().map(|d| d.signal(sig)),
        Process::Controller => rig.controller.as_ref().map(|d| d.signal(sig)),
        Process::Monitor => rig.monitor.as_ref().map(|d| d.signal(sig)),
        Process::Bridge => bridge.as_ref().map(|b| b.daemon.signal(sig)),
    };
    let kill_it = |rig: &mut Rig, bridge: &mut Option<Bridge>| match process {
        Process::Plant => kill(&mut rig.plant, libc::SIGKILL),
        Process::Controller => kill(&mut rig.controller, libc::SIGKILL),
        Process::Monitor => kill(&mut rig.monitor, libc::SIGKILL),
        Process::Bridge => {
            if let Some(mut b) = bridge.take() {
                b.daemon.signal(libc::SIGKILL);
                let _ = b.daemon.child.wait();
            }
        }
    };
    let model = c.model.to_str().unwrap().to_owned();
    let restart = |rig: &mut Rig, bridge: &mut Option<Bridge>| match process {
        Process::Plant => {
            rig.plant = Some(rig.restart("sim-plant", &["run", "--clock", "realtime"]))
        }
        Process::Controller => rig.controller = Some(rig.restart("controller", &["run"])),
        Process::Monitor => rig.monitor = Some(rig.restart("monitor", &["run", "--model", &model])),
        Process::Bridge => *bridge = Some(Bridge::start_logged(&rig.config, &[], &log)),
    };
    match fault {
        Fault::Kill => kill_it(&mut rig, &mut bridge),
        Fault::Stop200Ms | Fault::Stop3S => {
            signal(&rig, &bridge, libc::SIGSTOP);
            let stopped = if fault == Fault::Stop200Ms {
                Duration::from_millis(200)
            } else {
                Duration::from_secs(3)
            };
            track.follow(&rig, stopped);
            signal(&rig, &bridge, libc::SIGCONT);
        }
        Fault::Restart => {
            kill_it(&mut rig, &mut bridge);
            track.follow(&rig, RESTART_DELAY);
            restart(&mut rig, &mut bridge);
        }
        Fault::Hang => {
            signal(&rig, &bridge, libc::SIGSTOP);
            track.follow(&rig, process.watchdog());
            kill_it(&mut rig, &mut bridge);
            track.follow(&rig, RESTART_DELAY);
            restart(&mut rig, &mut bridge);
        }
    }
    track.follow(&rig, OBSERVE);
    watched.store(true, Ordering::Relaxed);
    let halted_at = halt.join().unwrap_or(None);
    cell.latched = latched(&rig);
    let running = phase != Phase::Idle;
    let halted = cell.latched.starts_with("HALTED");
    match process {
        // The controller's death or stall leaves the drives on its last voltages until their
        // command watchdog switches them off (the brakes engage after): the motion stops then,
        // and whatever the tip does after it is ours.
        Process::Controller => {
            let watchdog = Duration::from_nanos(c.command_timeout_ns());
            cell.stopped_by = "drives' command watchdog".into();
            cell.stopped_after_ms = Some(watchdog.as_secs_f64() * 1e3);
            cell.travel_mm = track.travel_until(t0 + watchdog);
            cell.moved_mm = track.moved_since(t0 + watchdog);
            cell.ok = cell.moved_mm.is_some_and(|m| m <= MOVE_LIMIT_MM)
                && (!running || halted || fault == Fault::Kill);
        }
        // The simulated robot is the plant process: stopped, it is frozen; killed, it is gone
        // (a restarted one is a new robot at home, not the same needle).
        Process::Plant => {
            let gone = !matches!(fault, Fault::Stop200Ms | Fault::Stop3S);
            cell.stopped_by = if gone {
                "the robot is gone with its process".into()
            } else {
                "the robot is frozen with its process".into()
            };
            cell.stopped_after_ms = Some(0.0);
            cell.travel_mm = Some(0.0);
            cell.moved_mm = if gone && !track.lasts_past(t0 + Duration::from_millis(50)) {
                None
            } else {
                track.moved_since(t0)
            };
            cell.ok = cell.moved_mm.is_none_or(|m| m <= MOVE_LIMIT_MM) && (!running || halted);
        }
        // The monitor and the bridge command nothing: the delegator halts the motion (the
        // dead-man, a stale-input or overload alarm) or it goes on along its plan.
        Process::Monitor | Process::Bridge => match halted_at {
            Some(at) => {
                cell.stopped_by = "delegator's halt".into();
                cell.stopped_after_ms = Some(at.duration_since(t0).as_secs_f64() * 1e3);
                cell.moved_mm = track.moved_since(at);
                cell.travel_mm = track.travel_until(at);
                cell.ok = cell.moved_mm.is_some_and(|m| m <= MOVE_LIMIT_MM);
            }
            None => {
                cell.stopped_by = if running {
                    "nothing: the task went on".into()
                } else {
                    "nothing (idle)".into()
                };
                cell.moved_mm = track.moved_since(t0);
                cell.travel_mm = None;
                let completed = rig
                    .probe
                    .wait_for(Duration::from_secs(30), |r| r.state == 0)
                    .is_some();
                // The bridge commands nothing: a task that goes on along its plan to its end
                // is what must happen. The monitor's failure must halt a running task.
                cell.ok = match (process, running) {
                    (Process::Bridge, true) => completed,
                    (_, true) => false,
                    (_, false) => cell.moved_mm.is_some_and(|m| m <= MOVE_LIMIT_MM),
                };
                if running && process == Process::Bridge {
                    cell.moved_mm = None;
                    cell.stopped_by = format!(
                        "nothing: the task went on{}",
                        if completed { " and completed" } else { "" }
                    );
                }
            }
        },
    }
    if let (Process::Bridge, Some(b)) = (process, &bridge) {
        let serving = scrape(b.addr).is_ok();
        cell.ok &= serving || fault == Fault::Kill;
        if !serving && fault != Fault::Kill {
            cell.note = Some(format!(
                "bridge {} {}: its metrics endpoint does not answer after the fault",
                fault.name(),
                phase.name()
            ));
        }
    }
    if cell.note.is_none() && phase_before.is_some_and(|p| p == 0) && running {
        cell.note = Some(format!(
            "{} {} {}: no motion was under way when the fault came",
            process.name(),
            fault.name(),
            phase.name()
        ));
    }
    cell
}

/// The table, then its remarks; whether every cell was ok.
pub(super) fn print(cells: &[Cell]) -> bool {
    println!(
        "failure modes: {} cells; tip movement by the plant's ground truth after the motion stopped, through {} s after the fault ended (limit {MOVE_LIMIT_MM} mm)",
        cells.len(),
        OBSERVE.as_secs()
    );
    println!(
        "{:<11} {:<11} {:<9} {:<38} {:>9} {:>10} {:>10} {:<44} {:>4}",
        "process",
        "fault",
        "phase",
        "motion stopped by",
        "after ms",
        "travel mm",
        "moved mm",
        "latched",
        "ok"
    );
    let mm = |m: Option<f64>| m.map_or("-".into(), |m| format!("{m:.4}"));
    for c in cells {
        println!(
            "{:<11} {:<11} {:<9} {:<38} {:>9} {:>10} {:>10} {:<44} {:>4}",
            c.process.name(),
            c.fault.name(),
            c.phase.name(),
            c.stopped_by,
            c.stopped_after_ms.map_or("-".into(), |m| format!("{m:.0}")),
            mm(c.travel_mm),
            mm(c.moved_mm),
            c.latched,
            if c.ok { "ok" } else { "FAIL" }
        );
    }
    println!(
        "travel: from the fault to the stop (the last command's or the plan's motion); moved: after the stop, through the window (the limit applies)"
    );
    for note in cells.iter().filter_map(|c| c.note.as_ref()) {
        println!("{note}");
    }
    let failed = cells.iter().filter(|c| !c.ok).count();
    println!("{} of {} cells ok", cells.len() - failed, cells.len());
    failed == 0
}

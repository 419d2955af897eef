//! The campaign's cases, one function per group: a process killed or stalled, a fault
//! injected, corrupt input published, a bad file or configuration given at start. Each runs
//! on a fresh rig and says what was detected, how fast, and whether motion halted and the rig
//! recovered.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sabir_protocol::*;

use super::rig::{Rig, kill};
use super::{Campaign, Outcome};
use crate::binary;

fn outcome(case: &str, alarm: Option<(Alarm, Instant)>, since: Instant) -> (String, Option<f64>) {
    match alarm {
        Some((a, at)) => (
            format!("{:?}", AlarmKind::from_raw(a.kind).expect("a known kind")),
            Some(at.duration_since(since).as_secs_f64() * 1e3),
        ),
        None => (format!("nothing ({case})"), None),
    }
}

pub(super) fn process_case(c: &mut Campaign, which: &str) -> Outcome {
    let mut rig = c.start(&[]);
    rig.insert();
    rig.wait_phase(MotionKind::Approach);
    std::thread::sleep(Duration::from_secs_f64(c.random(0.2, 1.5)));
    rig.drain_alarms();
    let t0 = Instant::now();
    let mut note = None;
    let (detected, delay, halted, recovered) = match which {
        "kill-plant" => {
            kill(&mut rig.plant, libc::SIGKILL);
            let a = rig.first_alarm(Some(AlarmKind::StaleInput), Duration::from_secs(5));
            let halted = rig.halted();
            // A restarted plant is a new robot with a new clock: the controller and monitor
            // trust only the robot they started with, so the stack restarts together.
            kill(&mut rig.controller, libc::SIGTERM);
            kill(&mut rig.monitor, libc::SIGTERM);
            rig.plant = Some(rig.restart("sim-plant", &["run", "--clock", "realtime"]));
            let m = c.model.to_str().unwrap().to_owned();
            rig.monitor = Some(rig.restart("monitor", &["run", "--model", &m]));
            rig.controller = Some(rig.restart("controller", &["run"]));
            let recovered = rig.monitor_vouches_again()
                && crate::acknowledge_start(&rig.config).contains("holding");
            let (d, ms) = outcome(which, a, t0);
            (d, ms, Some(halted), Some(recovered))
        }
        "stall-plant" => {
            let before = rig.latest_tip();
            if let Some(p) = &rig.plant {
                p.signal(libc::SIGSTOP);
            }
            let a = rig.first_alarm(Some(AlarmKind::StaleInput), Duration::from_secs(5));
            let halted = rig.halted();
            if let Some(p) = &rig.plant {
                p.signal(libc::SIGCONT);
            }
            let moved = rig.largest_move(before, Duration::from_secs(1));
            note = Some(format!(
                "stall-plant: the tip moved {moved:.4} mm from before the stop through 1 s after the plant ran again"
            ));
            let recovered = rig.cleared(AlarmKind::StaleInput, Duration::from_secs(10));
            let (d, ms) = outcome(which, a, t0);
            (d, ms, Some(halted), Some(recovered))
        }
        "kill-controller" => {
            let before = rig.latest_tip();
            kill(&mut rig.controller, libc::SIGKILL);
            let a = rig.first_alarm(Some(AlarmKind::StaleInput), Duration::from_secs(5));
            // The controller cannot halt; the amplifiers' command watchdog and the brakes must
            // hold the motors. Then a new controller, which must not move first: the tip is
            // judged by the ground truth from the kill through 2 s after the restart.
            let dead = rig.largest_move(before, Duration::from_millis(300));
            rig.controller = Some(rig.restart("controller", &["run"]));
            let restarted = rig.largest_move(before, Duration::from_secs(2));
            let held = rig
                .probe
                .wait_for(Duration::from_secs(5), |r| {
                    r.state == 2 && r.halt_reason == 5
                })
                .is_some();
            let still = dead.max(restarted) <= 0.1 && held;
            note = Some(format!(
                "kill-controller: the tip moved {dead:.4} mm while no controller ran (300 ms) and {restarted:.4} mm from the kill through 2 s after the restart (at most 0.1); halted as restarted: {held}"
            ));
            let recovered =
                rig.monitor_vouches_again() && rig.ctl(&["ack", "--abort"]).status.success();
            let (d, ms) = outcome(which, a, t0);
            (d, ms, Some(still), Some(recovered))
        }
        "kill-monitor" => {
            kill(&mut rig.monitor, libc::SIGKILL);
            let stopped = rig.probe.wait_for(Duration::from_secs(5), |r| r.state == 2);
            let ms = stopped.map(|_| t0.elapsed().as_secs_f64() * 1e3);
            let at_halt = rig.latest_tip();
            let held = rig.largest_move(at_halt, Duration::from_secs(1));
            note = Some(format!(
                "kill-monitor: the tip moved {held:.4} mm in the 1 s after the dead-man's halt"
            ));
            let m = c.model.to_str().unwrap().to_owned();
            rig.monitor = Some(rig.restart("monitor", &["run", "--model", &m]));
            // The delegator trusts a restarted monitor only once an operator accepts it.
            let waiting = rig
                .probe
                .wait_for(Duration::from_secs(10), |r| r.monitor_alive == 2)
                .is_some();
            let accepted = waiting && rig.ctl(&["ack", "--accept-monitor"]).status.success();
            let recovered = accepted && rig.monitor_vouches_again();
            (
                "dead-man (no heartbeat)".into(),
                ms,
                Some(stopped.is_some()),
                Some(recovered),
            )
        }
        _ => unreachable!(),
    };
    let ok = delay.is_some() && halted == Some(true) && recovered == Some(true);
    Outcome {
        note,
        case: which.into(),
        detected,
        delay_ms: delay,
        halted,
        recovered,
        ok,
    }
}

pub(super) fn fault_case(c: &mut Campaign, which: &str) -> Outcome {
    let oow = which == "oow";
    let mut rig = c.start(match which {
        "oow" => &["--fault-skip-workspace-check"],
        "sweep" => &["--fault-allow-sweep"],
        _ => &[],
    });
    let t0;
    if oow {
        rig.drain_alarms();
        t0 = Instant::now();
        let out = rig.ctl(&["task", "move", "--pose", "165", "30", "10", "0", "0"]);
        assert!(out.status.success());
    } else {
        rig.insert();
        rig.wait_phase(if which == "sweep" {
            MotionKind::Approach
        } else {
            MotionKind::Insert
        });
        std::thread::sleep(Duration::from_secs_f64(c.random(0.1, 0.8)));
        rig.drain_alarms();
        t0 = Instant::now();
        if which == "sweep" {
            let out = rig.ctl(&["inject-sweep"]);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        } else {
            let (kind, magnitude, mode) = match which {
                "encoder" => ("encoder", "0", "freeze"),
                // The reading drops to the home angle.
                "encoder-zero" => ("encoder", "0", "zero"),
                "slip" => ("tendon-slip", "0.5", "freeze"),
                "noise" => ("noise-burst", "0.002", "freeze"),
                // 0.5 % of the voltage limit (0.12 V): an insertion commands well under 1 V,
                // so a higher limit is often never reached and changes nothing.
                _ => ("torque-saturation", "0.005", "freeze"),
            };
            rig.inject(&[
                "--kind",
                kind,
                "--motor",
                "2",
                "--magnitude",
                magnitude,
                "--mode",
                mode,
            ]);
        }
    }
    if which == "saturation" {
        return saturation_outcome(&rig, t0);
    }
    let a = rig.first_alarm(None, Duration::from_secs(10));
    let halted = a.is_some() && rig.halted();
    let (detected, delay) = outcome(which, a, t0);
    let _ = &mut rig;
    Outcome {
        note: None,
        case: format!("fault: {which}"),
        ok: delay.is_some() && halted,
        detected,
        delay_ms: delay,
        halted: Some(halted),
        recovered: None,
    }
}

/// A saturation changes nothing until a command reaches its reduced limit: the plant's ground
/// truth says when that first happened, and the delay is counted from there. A saturation that
/// never acted in 10 s left the robot exactly as without it; it is reported as such, and it is
/// only a correct outcome if no alarm halted a robot that behaved normally either.
fn saturation_outcome(rig: &Rig, injected: Instant) -> Outcome {
    let deadline = injected + Duration::from_secs(10);
    let mut acted: Option<(u64, Instant)> = None;
    let mut alarm: Option<(Alarm, Instant)> = None;
    while Instant::now() < deadline && alarm.is_none() {
        while let Some(t) = rig.truth.receive().unwrap() {
            if t.fault_limited != 0 && acted.is_none() {
                acted = Some((t.header.tick, Instant::now()));
            }
        }
        while let Some(a) = rig.alarms.receive().unwrap() {
            if a.state == AlarmState::Raised as u32 && alarm.is_none() {
                alarm = Some((*a, Instant::now()));
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let halted = alarm.is_some() && rig.halted();
    let name = |a: &Alarm| format!("{:?}", AlarmKind::from_raw(a.kind).expect("a known kind"));
    let after_injection = |at: Instant| at.duration_since(injected).as_secs_f64() * 1e3;
    let (detected, delay_ms, ok, note) = match (acted, alarm) {
        (Some((tick, at)), Some((a, _))) if a.header.tick < tick => (
            format!("{} (false alarm)", name(&a)),
            None,
            false,
            format!(
                "an alarm {} ticks before the reduced limit first cut a command ({:.0} ms after the injection)",
                tick - a.header.tick,
                after_injection(at)
            ),
        ),
        (Some((tick, at)), Some((a, _))) => (
            name(&a),
            Some(a.header.tick.saturating_sub(tick) as f64 * 0.5),
            halted,
            format!(
                "the reduced limit first cut a command {:.0} ms after the injection; the delay is counted from there; the alarm names {}",
                after_injection(at),
                Cause::from_raw(a.cause).map_or("no known cause".into(), |c| c.describe())
            ),
        ),
        (Some((_, at)), None) => (
            "nothing".into(),
            None,
            false,
            format!(
                "the reduced limit cut commands from {:.0} ms after the injection on, and nothing was detected",
                after_injection(at)
            ),
        ),
        (None, Some((a, at))) => (
            format!("{} (false alarm)", name(&a)),
            Some(after_injection(at)),
            false,
            "an alarm although the reduced limit never cut a command".into(),
        ),
        (None, None) => (
            "nothing (no effect)".into(),
            None,
            true,
            "the reduced limit never cut a command in 10 s: the robot moved as without the fault"
                .into(),
        ),
    };
    Outcome {
        case: "fault: saturation".into(),
        ok,
        detected,
        note: Some(format!("saturation: {note}")),
        delay_ms,
        halted: Some(halted),
        recovered: None,
    }
}

pub(super) fn input_case(c: &mut Campaign, which: &str) -> Outcome {
    let rig = c.start(&[]);
    rig.insert();
    rig.wait_phase(MotionKind::Approach);
    // Every topic has one writer, so a corrupt sample comes from the writer itself: the
    // plant's corrupt-sample fault corrupts one published hardware sample (a broken driver).
    let corruption = match which {
        "nan" => "nan",
        "reordered" => "tick-behind",
        _ => "foreign-version",
    };
    rig.drain_alarms();
    let t0 = Instant::now();
    rig.inject(&["--kind", "corrupt-sample", "--corruption", corruption]);
    let want = if which == "foreign-version" {
        AlarmKind::ModelMismatch
    } else {
        AlarmKind::InvalidSample
    };
    let a = rig.first_alarm(Some(want), Duration::from_secs(5));
    let halted = rig.halted();
    let (detected, delay) = outcome(which, a, t0);
    Outcome {
        note: None,
        case: format!("input: {which}"),
        ok: delay.is_some() && halted,
        detected,
        delay_ms: delay,
        halted: Some(halted),
        recovered: None,
    }
}

pub(super) fn refusal_case(c: &Campaign, which: &str) -> Outcome {
    let junk = c.dir.join("junk.dbn");
    std::fs::write(&junk, b"SABIRDBN but not really a model file").unwrap();
    let bad_config = c.dir.join("bad.toml");
    std::fs::write(&bad_config, "[monitor]\nwindow = 0\n").unwrap();
    let (name, args, want): (&str, Vec<String>, i32) = match which {
        "malformed-model" => (
            "monitor",
            vec!["run".into(), "--model".into(), junk.display().to_string()],
            3,
        ),
        "bad-config-monitor" => (
            "monitor",
            vec![
                "run".into(),
                "--model".into(),
                c.model.display().to_string(),
                "--config".into(),
                bad_config.display().to_string(),
            ],
            2,
        ),
        "bad-config-controller" => (
            "controller",
            vec![
                "run".into(),
                "--config".into(),
                bad_config.display().to_string(),
            ],
            2,
        ),
        _ => (
            "sim-plant",
            vec![
                "run".into(),
                "--config".into(),
                bad_config.display().to_string(),
            ],
            2,
        ),
    };
    let t0 = Instant::now();
    let out = Command::new(binary(name))
        .args(&args)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let code = out.status.code().unwrap_or(-1);
    let err = String::from_utf8_lossy(&out.stderr);
    let names_it = err.contains("junk.dbn") || err.contains("monitor.window");
    Outcome {
        note: None,
        case: format!("refused: {which}"),
        detected: format!(
            "exit code {code}{}",
            if names_it { ", names the problem" } else { "" }
        ),
        delay_ms: Some(t0.elapsed().as_secs_f64() * 1e3),
        halted: None,
        recovered: None,
        ok: code == want && names_it,
    }
}

//! The operator console end to end: the three daemons in lockstep and `sabir-console` in a
//! pseudo-terminal, driven by keys as an operator would; what it draws is read back through a
//! terminal emulator (vt100). The demo's task from the console alone: enter it, watch it run,
//! see the fault's alarm and the halt with the motor named, clear the fault, retract, quit.

mod common;

use std::time::{Duration, Instant};

use common::*;
use sabir_e2e::pty::Console;
use sabir_protocol::MotionKind;

#[test]
fn an_operator_runs_the_demo_from_the_console_alone() {
    let rig = start("console");
    let mut console = Console::start(&rig.config);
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
    console_fault_then_retract(&mut console, &rig);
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
        !console.on_alternate_screen(),
        "the terminal was not restored"
    );
}

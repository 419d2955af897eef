//! The operator console against a rig on another host, end to end over loopback TLS: the three
//! daemons and rig A's bridge (a client of a router, network commands on), and
//! `sabir-console --zenoh ROUTER --rig rig-a` in a pseudo-terminal with a commander's
//! certificate. It shows the rig's state, the running task, the fault's alarm with the motor
//! named and the halt, refuses at once what the network does not take (a task), and its
//! retract after the halt is carried out by the delegator. A second console with a reader's
//! certificate sees the same rig but its stop gets no answer and halts nothing. When the bridge
//! is killed the console says so and shows the monitor silent.

mod common;

use std::ffi::OsStr;
use std::time::Duration;

use common::*;
use sabir_e2e::ControlProbe;
use sabir_e2e::bridge::{Bridge, CommandLab};
use sabir_e2e::pty::Console;
use sabir_e2e::tls::TlsTriple;
use sabir_protocol::MotionKind;

/// The delegator's states in its replies.
const RUNNING: u32 = 1;

/// `sabir-console --zenoh ENDPOINT --rig rig-a` with `certs`, in a pseudo-terminal.
fn remote_console(endpoint: &str, certs: &TlsTriple) -> Console {
    let mut args = vec!["--zenoh".to_owned(), endpoint.to_owned()];
    args.extend(["--rig".into(), "rig-a".into()]);
    args.extend(certs.args());
    Console::start_with(&args.iter().map(OsStr::new).collect::<Vec<_>>())
}

#[test]
fn an_operator_on_another_host_watches_the_fault_and_retracts_through_the_bridge() {
    let rig = start("rconsole");
    let dir = std::env::temp_dir().join(format!("{}-certs", rig.prefix));
    let lab = CommandLab::start(&dir);
    let (endpoint, watcher, alice) = (&lab.endpoint, &lab.watcher, &lab.alice);
    let config = lab.commanded_bridge_config(&rig.config);
    let bridge = Bridge::start(&config, &[]);

    // The commander's console: the idle rig, its monitor alive, the remote keys.
    let mut console = remote_console(endpoint, alice);
    console.wait_for(
        &[
            "rig rig-a via tls/127.0.0.1",
            "state idle",
            "alive",
            "remote: tasks are entered on the rig",
        ],
        Duration::from_secs(30),
        "the remote console shows the idle rig",
    );
    // A task is not the network's to start: refused at once, nothing sent.
    console.keys("i");
    console.wait_for(
        &["insert: REFUSED", "not from a remote console"],
        Duration::from_secs(5),
        "the insert key on a remote console",
    );

    // The task starts on the rig's host; the remote console follows it.
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "the insertion");
    console.wait_for(
        &["state running", "motion Insert", "tip ("],
        Duration::from_secs(20),
        "the insertion on the remote screen",
    );

    // A reader's console sees the rig too, but its stop gets no answer and halts nothing.
    let mut reader = remote_console(endpoint, watcher);
    reader.wait_for(
        &["state running", "motion Insert"],
        Duration::from_secs(30),
        "the reader's console shows the insertion",
    );
    reader.keys("s");
    reader.wait_for(
        &["STOP: NO ANSWER", "no answer to stop"],
        Duration::from_secs(10),
        "the reader's stop",
    );
    assert_eq!(
        probe.status().expect("the delegator's state").state,
        RUNNING,
        "a reader's stop halted the rig"
    );
    drop(reader);

    // The fault, the alarm and the halt with the motor named, and the operator's retract,
    // all through the bridge.
    console_fault_then_retract(&mut console, &rig);
    assert_eq!(
        probe.status().unwrap().state,
        0,
        "the retract did not end idle"
    );

    // The bridge is killed (no goodbye on the network): the console says its bridge left and
    // the monitor is silent to it.
    bridge.daemon.signal(libc::SIGKILL);
    console.wait_for(
        &["the rig's bridge left the network", "SILENT"],
        Duration::from_secs(10),
        "the remote console after the bridge died",
    );
    drop(bridge);

    let _ = std::fs::remove_file(&config);
    let _ = std::fs::remove_dir_all(&dir);
}

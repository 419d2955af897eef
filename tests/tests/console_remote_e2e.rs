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
use std::process::Command;
use std::time::Duration;

use common::*;
use sabir_e2e::bridge::{Bridge, bridge_config, free_port, start_router};
use sabir_e2e::pty::Console;
use sabir_e2e::tls::{TestCa, TlsTriple};
use sabir_e2e::{ControlProbe, binary};
use sabir_protocol::MotionKind;

/// The delegator's states in its replies.
const RUNNING: u32 = 1;
const HALTED: u32 = 2;

/// `sabir-console --zenoh ENDPOINT --rig rig-a` with `certs`, in a pseudo-terminal.
fn remote_console(endpoint: &str, certs: &TlsTriple) -> Console {
    let mut args = vec!["--zenoh".to_owned(), endpoint.to_owned()];
    args.extend(["--rig".into(), "rig-a".into()]);
    args.extend(certs.args());
    Console::start_with(&args.iter().map(OsStr::new).collect::<Vec<_>>())
}

/// `sim-plant inject ARGS` on the rig.
fn inject(rig: &Rig, args: &[&str]) {
    let out = Command::new(binary("sim-plant"))
        .arg("inject")
        .args(args)
        .arg("--config")
        .arg(&rig.config)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "inject {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn an_operator_on_another_host_watches_the_fault_and_retracts_through_the_bridge() {
    let rig = start("rconsole");
    let dir = std::env::temp_dir().join(format!("{}-certs", rig.prefix));
    let lab = TestCa::new(&dir, "lab");
    let (router_certs, rig_certs) = (lab.leaf("router"), lab.leaf("rig-a"));
    let (watcher, alice) = (lab.leaf("watcher"), lab.leaf("alice"));
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let access = [
        "--allow-rig",
        "rig-a",
        "--allow-read",
        "watcher",
        "--allow-command",
        "alice",
    ];
    let (_router, up) = start_router(&endpoint, &router_certs, &access);
    assert!(up.contains("1 reader(s), 1 commander(s)"), "{up}");
    let config = bridge_config(
        &rig.config,
        &format!(
            "zenoh-mode = \"client\"\nzenoh-connect = [\"{endpoint}\"]\nzenoh-commands = true\nzenoh-allow-command = [\"router\"]\n{}",
            rig_certs.toml()
        ),
    );
    let bridge = Bridge::start(&config, &[]);

    // The commander's console: the idle rig, its monitor alive, the remote keys.
    let mut console = remote_console(&endpoint, &alice);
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
    let mut reader = remote_console(&endpoint, &watcher);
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

    // The fault: an encoder on the tilt motor. The alarm and the halt, with the motor named.
    inject(&rig, &["--kind", "encoder", "--motor", "4"]);
    let halted = console.wait_for(
        &["HALTED", "Detection", "r resume · t retract · a abort"],
        Duration::from_secs(30),
        "the alarm and the halt on the remote screen",
    );
    assert!(
        halted.contains("on motor tilt"),
        "the selected alarm names the faulted motor:\n{halted}"
    );
    assert_eq!(probe.status().unwrap().state, HALTED);

    // Repaired at the plant; once the monitor clears the alarm the delegator takes the
    // retract sent from the remote console.
    inject(&rig, &["--kind", "clear"]);
    console.wait_for(
        &["cleared"],
        Duration::from_secs(30),
        "the monitor clears the alarm",
    );
    console.keys("t");
    console.wait_for(
        &["retract to the ready point?"],
        Duration::from_secs(5),
        "the retract confirmation",
    );
    console.keys("y");
    console.wait_for(
        &["retract to the ready point: accepted"],
        Duration::from_secs(10),
        "the delegator's answer through the bridge",
    );
    probe
        .wait_for(Duration::from_secs(5), |r| r.state == RUNNING)
        .expect("the retract runs on the rig");
    console.wait_for(&["state idle"], Duration::from_secs(60), "the retract ends");

    // The bridge dies: the console says its bridge left and the monitor is silent to it.
    drop(bridge);
    console.wait_for(
        &["the rig's bridge left the network", "SILENT"],
        Duration::from_secs(10),
        "the remote console after the bridge died",
    );

    let _ = std::fs::remove_file(&config);
    let _ = std::fs::remove_dir_all(&dir);
}

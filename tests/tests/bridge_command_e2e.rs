//! Operator commands from the network, end to end over loopback TLS: a router that admits rig
//! A's bridge, a reader (`watcher`) and a commander (`alice`) by certificate name; rig A's
//! bridge a client of it with `bridge.zenoh-commands` on. The reader watches the rig but its
//! commands get no answer and change nothing, and an alarm it forges is never delivered (a
//! rig's certificate's is: the path works, the rule is what stops it); a stranger's certificate
//! gets no session; the commander's stop halts the running insertion, its resume while the
//! task runs is refused by the delegator (the same validation as a local `controller ack`),
//! and its resume after the halt carries the task on. Every command is signed by its sender
//! and the signature checked at the bridge, end to end through the router: an unsigned stop,
//! a signed resume turned into a stop on the way, and a resume sent a second time are refused
//! (the rig carries on as before), and each command the bridge takes names its signer. The
//! bridge's own rule is checked as well: restarted naming another commander, it answers none
//! through the router.

mod common;

use std::process::Command;
use std::time::{Duration, SystemTime};

use common::*;
use sabir_bridge::network_command::NetworkCommand;
use sabir_bridge::signed_command::CommandSigner;
use sabir_e2e::ControlProbe;
use sabir_e2e::bridge::{Bridge, CommandLab, bridge_config, follow, line_where};
use sabir_e2e::tls::{TestCa, TlsTriple};
use sabir_protocol::MotionKind;
use serde_json::Value;
use zenoh::Wait;

/// The delegator's states in its replies.
const RUNNING: u32 = 1;
const HALTED: u32 = 2;

/// `sabir-bridge command --zenoh ENDPOINT --rig rig-a CERTS COMMAND`: exit code and outputs.
fn command(endpoint: &str, certs: &TlsTriple, what: &str) -> (Option<i32>, String, String) {
    let out = Command::new(sabir_e2e::binary("sabir-bridge"))
        .args(["command", "--zenoh", endpoint, "--rig", "rig-a"])
        .args(certs.args())
        .args(["--timeout-ms", "800", what])
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A Zenoh client session through `endpoint` with `certs`.
fn session(endpoint: &str, certs: &TlsTriple) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    let s = |p: &std::path::Path| serde_json::to_string(p.to_str().unwrap()).unwrap();
    for (key, value) in [
        ("mode", "\"client\"".to_owned()),
        ("connect/endpoints", format!("[\"{endpoint}\"]")),
        ("scouting/multicast/enabled", "false".into()),
        ("transport/link/tls/root_ca_certificate", s(&certs.ca)),
        ("transport/link/tls/connect_certificate", s(&certs.cert)),
        ("transport/link/tls/connect_private_key", s(&certs.key)),
        ("transport/link/tls/enable_mtls", "true".into()),
    ] {
        c.insert_json5(key, &value).unwrap();
    }
    zenoh::open(c).wait().unwrap()
}

/// A command query with `payload` on rig A's command key through `session`: the bridge's reply
/// (its JSON), or its refusal's text.
fn ask_raw(session: &zenoh::Session, payload: &str) -> Result<Value, String> {
    let replies = session
        .get("sabir/rig-a/command")
        .payload(payload.to_owned())
        .target(zenoh::query::QueryTarget::All)
        .timeout(Duration::from_secs(3))
        .wait()
        .unwrap();
    let reply = replies.recv().map_err(|_| "no answer".to_owned())?;
    match reply.result() {
        Ok(sample) => Ok(serde_json::from_slice(&sample.payload().to_bytes()).unwrap()),
        Err(e) => Err(e.payload().try_to_string().unwrap().into_owned()),
    }
}

/// An alarm object as the bridge would publish it, with `id`.
fn forged_alarm(id: u64) -> String {
    serde_json::json!({
        "rig": "rig-a", "alarm_id": id, "kind": "detection", "severity": "critical",
        "state": "raised", "tick": 1, "onset_tick": 1, "score": 1.0, "threshold": 0.0,
        "cause": "unexplained", "contributors": [], "authenticated": true,
    })
    .to_string()
}

#[test]
fn only_a_commanders_certificate_commands_and_the_delegator_still_decides() {
    let rig = start("netcmd");
    let dir = std::env::temp_dir().join(format!("{}-certs", rig.prefix));
    let lab = CommandLab::start(&dir);
    let (endpoint, rig_certs) = (lab.endpoint.clone(), lab.rig.clone());
    let (watcher, alice) = (lab.watcher.clone(), lab.alice.clone());
    let stranger = TestCa::new(&dir, "stranger").leaf("alice");

    // Rig A's bridge takes commands from the router, which decides who may send them.
    let config = lab.commanded_bridge_config(&rig.config);
    let bridge = Bridge::start(&config, &[]);

    // The reader reads.
    let mut args = vec!["watch".to_owned(), "--zenoh".into(), endpoint.clone()];
    args.extend(watcher.args());
    args.extend(["--max-seconds".into(), "120".into()]);
    let (_watch, watched) = follow(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        line_where(&watched, Duration::from_secs(20), |l| l
            .starts_with("rig rig-a: status: tick"))
        .is_some(),
        "the reader sees no status through the router"
    );

    // It cannot publish: its forged alarm is dropped, one sent with a rig's certificate is not.
    let forger = session(&endpoint, &watcher);
    forger
        .put("sabir/rig-a/alarm", forged_alarm(990_002))
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_secs(1));
    let rig_session = session(&endpoint, &rig_certs);
    rig_session
        .put("sabir/rig-a/alarm", forged_alarm(990_001))
        .wait()
        .unwrap();
    let mut seen = Vec::new();
    let arrived = line_where(&watched, Duration::from_secs(10), |l| {
        seen.push(l.to_owned());
        l.contains("#990001")
    });
    assert!(arrived.is_some(), "a rig certificate's alarm never arrived");
    assert!(
        !seen.iter().any(|l| l.contains("#990002")),
        "the reader's forged alarm was delivered: {seen:?}"
    );
    drop(forger);
    drop(rig_session);

    // A stranger's certificate gets no session.
    let (code, out, err) = command(&endpoint, &stranger, "stop");
    assert_eq!(code, Some(4), "a stranger's stop: {out} {err}");

    // A running insertion (about three seconds of it).
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");

    // The commander's resume while nothing is halted: the delegator refuses it, exit 7.
    let (code, out, err) = command(&endpoint, &alice, "resume");
    assert_eq!(code, Some(7), "resume with nothing halted: {out} {err}");
    assert!(err.contains("rig rig-a refused resume"), "{err}");

    // The reader's stop: no answer, and the task runs on.
    let (code, out, err) = command(&endpoint, &watcher, "stop");
    assert_eq!(code, Some(8), "the reader's stop: {out} {err}");
    assert!(err.contains("may not send them"), "{err}");
    let r = probe.status().expect("the delegator's state");
    assert_eq!(r.state, RUNNING, "a refused stop halted the rig");

    // Through the router with alice's own session (the router lets her command), what the
    // bridge's signature check refuses: an unsigned stop, and a signed resume turned into a
    // stop on the way (what a router could do). The task runs on.
    let alice_session = session(&endpoint, &alice);
    let signer = CommandSigner::from_files(&alice.cert, &alice.key).unwrap();
    let refused = ask_raw(&alice_session, &NetworkCommand::Stop.payload()).unwrap_err();
    assert!(refused.contains("not signed"), "{refused}");
    let mut changed: Value = serde_json::from_str(
        &signer
            .sign("rig-a", NetworkCommand::Resume, SystemTime::now())
            .unwrap(),
    )
    .unwrap();
    changed["command"] = "stop".into();
    let refused = ask_raw(&alice_session, &changed.to_string()).unwrap_err();
    assert!(refused.contains("does not match"), "{refused}");
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        probe.status().unwrap().state,
        RUNNING,
        "a refused signature halted the rig"
    );

    // The commander's stop halts the rig, and names who signed it.
    let (code, out, err) = command(&endpoint, &alice, "stop");
    assert_eq!(code, Some(0), "alice's stop: {out} {err}");
    assert!(
        out.starts_with("rig rig-a: stop (signed by alice): "),
        "{out}"
    );
    probe
        .wait_for(Duration::from_secs(5), |r| r.state == HALTED)
        .expect("alice's stop halted the rig");

    // The reader's resume changes nothing; the commander's carries the task on, and the same
    // signed resume sent again is a replay the bridge does not take.
    let (code, _, err) = command(&endpoint, &watcher, "resume");
    assert_eq!(code, Some(8), "{err}");
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(probe.status().unwrap().state, HALTED, "the reader resumed");
    let resume = signer
        .sign("rig-a", NetworkCommand::Resume, SystemTime::now())
        .unwrap();
    let answer = ask_raw(&alice_session, &resume).expect("alice's resume answered");
    assert_eq!(answer["accepted"], true, "{answer}");
    assert_eq!(answer["signer"], "alice", "{answer}");
    probe
        .wait_for(Duration::from_secs(5), |r| r.state == RUNNING)
        .expect("alice's resume carried the task on");
    let refused = ask_raw(&alice_session, &resume).unwrap_err();
    assert!(refused.contains("replay"), "{refused}");
    drop(alice_session);

    // The bridge's own rule holds too: one that lets the router read but names another host
    // as its commander answers no command, whoever sent it through the router.
    drop(bridge);
    // What the first bridge sent is read and discarded: the status awaited below is the new one's.
    std::thread::sleep(Duration::from_millis(500));
    while watched.try_recv().is_ok() {}
    let config = bridge_config(
        &rig.config,
        &format!(
            "zenoh-mode = \"client\"\nzenoh-connect = [\"{endpoint}\"]\nzenoh-commands = true\nzenoh-allow-read = [\"router\"]\nzenoh-allow-command = [\"another-router\"]\n{}",
            rig_certs.toml()
        ),
    );
    let _bridge = Bridge::start(&config, &[]);
    assert!(
        line_where(&watched, Duration::from_secs(20), |l| l
            .starts_with("rig rig-a: status: tick"))
        .is_some(),
        "the restarted bridge is not read through the router"
    );
    let (code, out, err) = command(&endpoint, &alice, "stop");
    assert_eq!(
        code,
        Some(8),
        "a stop the bridge's rule denies: {out} {err}"
    );
    assert_ne!(probe.status().unwrap().state, HALTED, "it halted the rig");

    let _ = std::fs::remove_file(&config);
    let _ = std::fs::remove_dir_all(&dir);
}

//! Two hosts on loopback, over TLS with client certificates: a router (`sabir-bridge router`)
//! that admits only certificates its lab CA signed; rig A's bridge a client of it; an operator's
//! `sabir-bridge watch` a client of the same router. An encoder fault on rig A reaches the
//! operator through the router; a peer with a certificate from another CA, and one that speaks
//! plain TCP to the TLS port, are refused (no session: nothing read, nothing published); a
//! killed bridge shows as gone in the operator's fleet listing within a second.

mod common;

use std::time::Duration;

use common::*;
use sabir_e2e::bridge::{
    Bridge, bridge_config, follow, free_port, gone_after_kill, line_where, start_router,
};
use sabir_e2e::tls::TestCa;
use sabir_e2e::{ControlProbe, binary};
use sabir_protocol::MotionKind;

/// `sabir-bridge ARGS` run to its end: its exit status and both outputs.
fn run_bridge(args: &[String]) -> (bool, String, String) {
    let out = std::process::Command::new(binary("sabir-bridge"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn over_tls_a_rigs_alarm_reaches_an_operator_through_a_router_and_strangers_are_refused() {
    let rig = start("tls");
    let dir = std::env::temp_dir().join(format!("{}-certs", rig.prefix));
    let lab = TestCa::new(&dir, "lab");
    let (router_certs, rig_certs, operator) =
        (lab.leaf("router"), lab.leaf("rig-a"), lab.leaf("operator"));
    let stranger = TestCa::new(&dir, "stranger").leaf("intruder");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());

    // The lab's router, TLS only.
    let (_router, _) = start_router(&endpoint, &router_certs, &[]);

    // Rig A's bridge: a client of the router, with its own certificate.
    let config = bridge_config(
        &rig.config,
        &format!(
            "zenoh-mode = \"client\"\nzenoh-connect = [\"{endpoint}\"]\nstate-hz = 50\n{}",
            rig_certs.toml()
        ),
    );
    let bridge = Bridge::start(&config, &[]);

    // The operator on the other host, through the router.
    let mut args = vec!["watch".to_owned(), "--zenoh".into(), endpoint.clone()];
    args.extend(operator.args());
    args.extend(["--max-seconds".into(), "120".into()]);
    let (_watch, watched) = follow(&strs(&args));
    assert!(
        line_where(&watched, Duration::from_secs(20), |l| l
            .starts_with("rig rig-a: status: tick"))
        .is_some(),
        "no status from rig-a through the TLS router"
    );

    // Strangers: a certificate another CA signed, and plain TCP to the TLS port. Neither gets a
    // session, so neither reads the rig nor can publish into the network.
    let mut args = vec!["watch".to_owned(), "--zenoh".into(), endpoint.clone()];
    args.extend(stranger.args());
    args.extend(["--max-seconds".into(), "3".into()]);
    let (ok, out, err) = run_bridge(&args);
    assert!(!ok, "a stranger's watch ran: {out}");
    assert!(!out.contains("rig rig-a"), "a stranger read the rig: {out}");
    assert!(err.contains("connecting to"), "{err}");
    let plain = endpoint.replacen("tls/", "tcp/", 1);
    let (ok, out, err) = run_bridge(&[
        "fleet".into(),
        "--zenoh".into(),
        plain,
        "--timeout-ms".into(),
        "500".into(),
    ]);
    assert!(!ok, "plain TCP to the TLS port got a listing: {out}");
    assert!(!out.contains("rig-a"), "{out}");
    assert!(err.contains("connecting to"), "{err}");
    // The operator's own certificate without its CA's trust in the router: refused too.
    let mut args = vec!["fleet".to_owned(), "--zenoh".into(), endpoint.clone()];
    args.extend(["--tls-ca".into(), stranger.ca.display().to_string()]);
    args.extend(["--tls-cert".into(), operator.cert.display().to_string()]);
    args.extend(["--tls-key".into(), operator.key.display().to_string()]);
    let (ok, out, _) = run_bridge(&args);
    assert!(
        !ok,
        "a client that does not trust the router's CA connected: {out}"
    );

    // An encoder fault mid-insertion on rig A: the detection reaches the operator.
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");
    inject(&rig, &["--kind", "encoder", "--motor", "4"]);
    let (_, alarm) = line_where(&watched, Duration::from_secs(30), |l| {
        l.contains("ALARM") && l.contains("raised critical detection")
    })
    .expect("the detection reached the operator through the TLS router");
    assert!(alarm.starts_with("rig rig-a: "), "{alarm}");
    assert!(!alarm.contains("NOT AUTHENTICATED"), "{alarm}");

    // This bridge takes no network commands (bridge.zenoh-commands is off): a stop gets no
    // answer (exit 8), as no queryable answers for rig A's commands.
    let mut args = vec!["command".to_owned(), "--zenoh".into(), endpoint.clone()];
    args.extend([
        "--rig".into(),
        "rig-a".into(),
        "--timeout-ms".into(),
        "800".into(),
    ]);
    args.extend(operator.args());
    args.push("stop".into());
    let out = std::process::Command::new(binary("sabir-bridge"))
        .args(&args)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(8), "{out:?}");

    // The operator's fleet listing, following: the bridge killed, rig A is gone within 1 s.
    let mut args = vec!["--zenoh".to_owned(), endpoint.clone()];
    args.extend(operator.args());
    let (gone, after) = gone_after_kill(&strs(&args), "rig-a", &bridge.daemon);
    eprintln!("fleet listing via the TLS router: `{gone}` {after:?} after the bridge's SIGKILL");
    assert!(after < Duration::from_secs(1), "gone after {after:?}");
    let _ = std::fs::remove_file(&config);
    let _ = std::fs::remove_dir_all(&dir);
}

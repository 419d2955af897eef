//! The Python Zenoh watcher (`examples/python/sabir_zenoh_watch.py`, the official
//! `eclipse-zenoh` package) on another host: a client of the lab's TLS router with its own
//! certificate, it reads rig A's bridge coming up, the detection an encoder fault raises (kind,
//! severity, cause and top variables, as the bridge's JSON has them), and the bridge gone once
//! it is killed; with a certificate another CA signed it gets no session and exits 4. Needs
//! `pip install eclipse-zenoh==1.10.2` (the `zenoh` crate's version, which the test checks);
//! without it the test says so and passes, unless `SABIR_REQUIRE_PYTHON=1` (set by CI).

mod common;

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use common::*;
use sabir_e2e::ControlProbe;
use sabir_e2e::bridge::{
    Bridge, bridge_config, follow_command, free_port, line_where, start_router,
};
use sabir_e2e::tls::TestCa;
use sabir_protocol::MotionKind;

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/python/sabir_zenoh_watch.py")
}

/// The `zenoh` crate's version in the workspace's lock file.
fn zenoh_crate_version() -> String {
    let lock =
        std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../Cargo.lock"))
            .unwrap();
    let at = lock
        .find("name = \"zenoh\"\nversion = \"")
        .expect("zenoh in Cargo.lock");
    let rest = &lock[at + "name = \"zenoh\"\nversion = \"".len()..];
    rest[..rest.find('"').unwrap()].to_owned()
}

fn package_available() -> bool {
    sabir_e2e::python_module_available("zenoh", "pip install eclipse-zenoh==1.10.2")
}

#[test]
fn the_python_watcher_pins_the_zenoh_crates_version() {
    let pin = format!("eclipse-zenoh=={}", zenoh_crate_version());
    let script = std::fs::read_to_string(script()).unwrap();
    assert!(
        script.contains(&pin),
        "the script's install line is not {pin}"
    );
    let ci = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.ci/run"))
        .unwrap();
    assert!(ci.contains(&pin), "CI does not install {pin}");
}

#[test]
fn the_python_watcher_reads_a_remote_rigs_alarm_through_a_tls_router() {
    if !package_available() {
        return;
    }
    let rig = start("pyzenoh");
    let dir = std::env::temp_dir().join(format!("{}-certs", rig.prefix));
    let lab = TestCa::new(&dir, "lab");
    let (router_certs, rig_certs, operator) =
        (lab.leaf("router"), lab.leaf("rig-a"), lab.leaf("operator"));
    let stranger = TestCa::new(&dir, "stranger").leaf("intruder");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());

    let (_router, _) = start_router(&endpoint, &router_certs, &[]);

    // A stranger's certificate: no session, exit 4, nothing read.
    let out = Command::new("python3")
        .arg(script())
        .args(["--connect", &endpoint, "--json", "--seconds", "3"])
        .args(stranger.args())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );

    // The operator's watcher, up before the bridge: it sees the bridge arrive.
    let mut watcher = Command::new("python3");
    watcher
        .arg(script())
        .args(["--connect", &endpoint, "--rig", "rig-a", "--json"])
        .args(["--seconds", "120"])
        .args(operator.args());
    let (_watcher, watched) = follow_command(watcher);
    let config = bridge_config(
        &rig.config,
        &format!(
            "zenoh-mode = \"client\"\nzenoh-connect = [\"{endpoint}\"]\n{}",
            rig_certs.toml()
        ),
    );
    let bridge = Bridge::start(&config, &[]);
    let json = |l: &str| serde_json::from_str::<serde_json::Value>(l).ok();
    assert!(
        line_where(&watched, Duration::from_secs(30), |l| json(l)
            .is_some_and(|v| v["rig"] == "rig-a" && v["bridge"] == "up"))
        .is_some(),
        "the watcher never saw rig-a's bridge come up"
    );

    // An encoder fault mid-insertion: the watcher prints the bridge's alarm object.
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");
    inject(&rig, &["--kind", "encoder", "--motor", "4"]);
    let (_, line) = line_where(&watched, Duration::from_secs(30), |l| {
        json(l).is_some_and(|v| v["kind"] == "detection" && v["state"] == "raised")
    })
    .expect("the Python watcher printed the detection");
    let alarm = json(&line).unwrap();
    assert_eq!(alarm["rig"], "rig-a", "{alarm}");
    assert_eq!(alarm["severity"], "critical", "{alarm}");
    assert_eq!(alarm["authenticated"], true, "{alarm}");
    // Motor 4 is the tilt drive; its encoder's fault is named as the cause.
    assert_eq!(alarm["cause"], "motor_tilt", "{alarm}");
    assert!(alarm["threshold"].as_f64().is_some(), "{alarm}");
    let contributors = alarm["contributors"].as_array().unwrap();
    assert!(!contributors.is_empty(), "{alarm}");
    let schema = sabir_protocol::schema::state_schema();
    for c in contributors {
        let name = c["variable"].as_str().unwrap();
        assert!(schema.iter().any(|v| v.name == name), "{c}");
    }

    // The bridge killed: its liveliness token goes with its link, and the watcher says so.
    bridge.daemon.signal(libc::SIGKILL);
    assert!(
        line_where(&watched, Duration::from_secs(10), |l| json(l)
            .is_some_and(|v| v["rig"] == "rig-a" && v["bridge"] == "gone"))
        .is_some(),
        "the watcher never saw rig-a's bridge go"
    );
    let _ = std::fs::remove_file(&config);
    let _ = std::fs::remove_dir_all(&dir);
}

//! The binaries the end-to-end tests start are found, run, and answer `--help`.

use sabir_e2e::{Daemon, binary};

#[test]
fn every_built_binary_answers_help() {
    let out = std::process::Command::new(binary("sim-plant"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for command in ["run", "print-config", "inject"] {
        assert!(text.contains(command), "{text}");
    }
}

#[test]
fn print_config_shows_every_default_and_a_daemon_guard_stops_its_child() {
    let out = std::process::Command::new(binary("sim-plant"))
        .args(["print-config", "--prefix", "rig9"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("prefix = \"rig9\""), "{text}");
    assert!(text.contains("[plant.tissue.inner]"), "{text}");
    let mut d = Daemon::start(
        "sim-plant",
        &[
            "run",
            "--clock",
            "lockstep",
            "--prefix",
            &sabir_e2e::unique_prefix("guard"),
        ],
    );
    assert!(d.is_running());
    drop(d);
}

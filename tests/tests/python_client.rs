//! The Python alarm watcher (`examples/python/sabir_watch.py`, official iceoryx2 bindings),
//! which builds its structures from the generated `protocol/protocol.json` alone, against a live
//! monitor: its ctypes layouts equal the Rust payloads' (sizes and offsets), and it decodes real
//! alarms, naming their contributing variables. Needs `pip install iceoryx2==0.10.0`; without the bindings the test
//! says so and passes, unless `SABIR_REQUIRE_PYTHON=1` (set by CI), where it fails.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sabir_e2e::{ControlProbe, Daemon, unique_prefix};
use sabir_protocol::{Alarm, AlarmKind, Heartbeat, MonitorStatus};

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/python/sabir_watch.py")
}

fn bindings_available() -> bool {
    sabir_e2e::python_module_available("iceoryx2", "pip install iceoryx2==0.10.0")
}

#[test]
fn the_python_layouts_equal_the_rust_payloads() {
    let out = Command::new("python3")
        .arg(script())
        .arg("--check-layout")
        .output();
    let Ok(out) = out else {
        assert!(std::env::var("SABIR_REQUIRE_PYTHON").as_deref() != Ok("1"));
        return;
    };
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["Alarm"]["size"], std::mem::size_of::<Alarm>());
    assert_eq!(
        v["MonitorStatus"]["size"],
        std::mem::size_of::<MonitorStatus>()
    );
    assert_eq!(v["Heartbeat"]["size"], std::mem::size_of::<Heartbeat>());
    assert_eq!(
        v["Heartbeat"]["offsets"]["armed"],
        std::mem::offset_of!(Heartbeat, armed)
    );
    assert_eq!(v.as_object().unwrap().len(), 13, "every payload is built");
    let a = &v["Alarm"]["offsets"];
    assert_eq!(a["alarm_id"], std::mem::offset_of!(Alarm, alarm_id));
    assert_eq!(a["kind"], std::mem::offset_of!(Alarm, kind));
    assert_eq!(a["score"], std::mem::offset_of!(Alarm, score));
    assert_eq!(
        a["contributor_index"],
        std::mem::offset_of!(Alarm, contributor_index)
    );
    assert_eq!(
        a["contributor_nll"],
        std::mem::offset_of!(Alarm, contributor_nll)
    );
    let s = &v["MonitorStatus"]["offsets"];
    assert_eq!(
        s["samples_lost"],
        std::mem::offset_of!(MonitorStatus, samples_lost)
    );
    assert_eq!(
        s["proc_p99_ns"],
        std::mem::offset_of!(MonitorStatus, proc_p99_ns)
    );
    assert_eq!(
        s["ticks_behind"],
        std::mem::offset_of!(MonitorStatus, ticks_behind)
    );
    assert_eq!(
        s["uptime_ms"],
        std::mem::offset_of!(MonitorStatus, uptime_ms)
    );
}

#[test]
fn the_python_watcher_decodes_a_live_alarm() {
    if !bindings_available() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("pyclient-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = sabir_e2e::shared_model("hwonly", 3, 3, 1);
    let prefix = unique_prefix("python");
    let config = dir.join("rig.toml");
    let key = dir.join("rig.key");
    let _ = std::fs::remove_file(&key);
    sabir_protocol::auth::StreamKey::generate(&key).unwrap();
    std::fs::write(
        &config,
        format!(
            // The calibrated threshold with a margin (no false alarm while the rig idles); a
            // noise burst on one encoder then gives a detection whose window holds variables
            // in excess, for the watcher to name.
            "[ipc]\nprefix = \"{prefix}\"\n[monitor]\nstale-input-ms = 200\nincident-dir = \"\"\nthreshold = {}\n{}",
            sabir_e2e::calibrated_threshold(&model) + 100.0,
            sabir_e2e::security_toml(&key)
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap();
    let _monitor = Daemon::start(
        "monitor",
        &["run", "--config", c, "--model", model.to_str().unwrap()],
    );
    let mut plant = Daemon::start("sim-plant", &["run", "--clock", "realtime", "--config", c]);
    let _controller = Daemon::start("controller", &["run", "--config", c]);
    let probe = ControlProbe::connect(&prefix);
    probe
        .wait_for(Duration::from_secs(30), |r| r.monitor_alive == 1)
        .expect("the rig came up");
    // The controller starts halted, holding what it measured, until an operator says.
    sabir_e2e::acknowledge_start(&config);
    let mut watcher = std::process::Command::new("python3")
        .arg(script())
        .args(["--prefix", &prefix, "--json", "--seconds", "30"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    // A noise burst on motor front2's encoder for ten seconds: a detection alarm with its
    // contributors (raised, then updated while the burst lasts, so a watcher that subscribed
    // late still sees it); then the plant is killed: a stale-input alarm.
    std::thread::sleep(Duration::from_secs(1));
    let injected = std::process::Command::new(sabir_e2e::binary("sim-plant"))
        .args(["inject", "--kind", "noise-burst", "--motor", "1"])
        .args([
            "--magnitude",
            "0.01",
            "--duration-ticks",
            "20000",
            "--config",
            c,
        ])
        .output()
        .unwrap();
    assert!(
        injected.status.success(),
        "{}",
        String::from_utf8_lossy(&injected.stderr)
    );
    let lines = BufReader::new(watcher.stdout.take().unwrap()).lines();
    let deadline = Instant::now() + Duration::from_secs(25);
    let mut detection = None;
    let mut decoded = None;
    for line in lines {
        let line = line.unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line}: {e}"));
        if v["kind"] == "Detection" && detection.is_none() {
            detection = Some(v.clone());
            plant.signal(libc::SIGKILL);
            let _ = plant.child.wait();
        }
        if v["kind"] == "StaleInput" {
            decoded = Some(v);
            break;
        }
        if Instant::now() > deadline {
            break;
        }
    }
    let _ = watcher.kill();
    let _ = watcher.wait();
    let d = detection.expect("the watcher printed the detection alarm");
    let contributors = d["contributors"].as_array().unwrap();
    assert!(!contributors.is_empty(), "{d}");
    assert_eq!(
        d["cause"], "MotorFront2",
        "the noisy encoder's motor is named: {d}"
    );
    let schema = sabir_protocol::schema::state_schema();
    for c in contributors {
        let index = c["index"].as_u64().unwrap() as usize;
        assert_eq!(c["name"], schema[index].name.as_str(), "{c}");
        assert_eq!(c["unit"], schema[index].unit, "{c}");
        // HWOnly predicts hardware only: every contributor is one (no zero-valued padding).
        assert_eq!(
            schema[index].group,
            sabir_protocol::schema::Group::Hardware,
            "{c}"
        );
    }
    let v = decoded.expect("the watcher printed the stale-input alarm");
    assert_eq!(v["severity"], "Critical");
    assert_eq!(v["state"], "Raised");
    assert_eq!(
        v["threshold"], 200.0,
        "stale-input-ms as the alarm's threshold"
    );
    assert!(v["score"].as_f64().unwrap() >= 200.0, "{v}");
    assert!(v["tick"].as_u64().unwrap() > 0);
    // The stale alarm's onset is the last tick seen, not the tick it cleared at.
    assert!(v["onset_tick"].as_u64().unwrap() <= v["tick"].as_u64().unwrap());
    let _ = AlarmKind::StaleInput;
    std::fs::remove_dir_all(&dir).unwrap();
}

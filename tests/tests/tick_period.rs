//! One tick period, from the configuration, everywhere: the three processes at 1 kHz and at
//! 4 kHz (a model trained at that period by the real `models train`), an encoder failure, the
//! alarm and the halt; the monitor's reported times, its incident file's span and times, and the
//! controller's Cartesian loop follow the configured period, not 2 kHz.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{ONE_RIG_AT_A_TIME, reach_phase};
use sabir_e2e::{ControlProbe, Daemon, binary, subscribe, unique_prefix};
use sabir_protocol::ipc;
use sabir_protocol::*;

/// The flight recorder's span in these rigs, and the seconds after an alarm it keeps recording.
const RECORDER_SECONDS: f64 = 0.5;
const POST_SECONDS: f64 = 0.1;

fn models(args: &[&str], config: &Path) -> std::process::Output {
    Command::new(binary("models"))
        .args(args)
        .arg("--config")
        .arg(config)
        .output()
        .unwrap()
}

fn run_at(period_us: u64) {
    let _turn = ONE_RIG_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let prefix = unique_prefix(&format!("period{period_us}"));
    let scratch = sabir_e2e::Scratch::new(&prefix);
    let dir = scratch.dir.clone();
    let period_ns = period_us * 1000;
    let period_s = period_ns as f64 * 1e-9;
    // The Cartesian loop at 100 Hz whatever the tick.
    let outer_ticks = 10_000 / period_us;
    let incidents = dir.join("incidents");
    let base = format!(
        "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = 4096\n[clock]\nperiod-us = {period_us}\n\
         [controller]\nouter-period-ticks = {outer_ticks}\n{}",
        sabir_e2e::security_toml(&scratch.key)
    );
    let train_config = dir.join("train.toml");
    std::fs::write(&train_config, &base).unwrap();
    let model = dir.join("hs.dbn");
    let out = models(
        &[
            "train",
            "--model",
            "hs",
            "--simulate",
            "8",
            "--held-out",
            "12",
            "--seed",
            "4",
            "--out",
            model.to_str().unwrap(),
        ],
        &train_config,
    );
    assert!(
        out.status.success(),
        "models train at {period_us} µs: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let inspect = Command::new(binary("models"))
        .args(["inspect", "--json", model.to_str().unwrap()])
        .output()
        .unwrap();
    let described: serde_json::Value = serde_json::from_slice(&inspect.stdout).unwrap();
    assert_eq!(
        described["tick_period_ns"], period_ns,
        "the model carries the period it was trained at: {described}"
    );
    let threshold = described["calibration"]["threshold"].as_f64().unwrap();

    let config = dir.join("rig.toml");
    std::fs::write(
        &config,
        format!(
            "{base}[monitor]\nthreshold = {}\nstale-input-ms = 300\noverload-ms = 2000\nlookahead-prediction = false\ngroup-cusum = false\n\
             recorder-seconds = {RECORDER_SECONDS}\nincident-post-seconds = {POST_SECONDS}\n\
             incident-dir = \"{}\"\n",
            threshold + common::TEST_THRESHOLD_MARGIN,
            incidents.display()
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap();
    let _monitor = Daemon::start(
        "monitor",
        &["run", "--config", c, "--model", model.to_str().unwrap()],
    );
    let _plant = Daemon::start("sim-plant", &["run", "--clock", "lockstep", "--config", c]);
    let _controller = Daemon::start("controller", &["run", "--config", c]);
    let node = ipc::create_node("e2e-period").unwrap();
    let alarms = subscribe::<Alarm>(&node, &prefix, Topic::Alarm);
    let status = subscribe::<MonitorStatus>(&node, &prefix, Topic::Status);
    let ctl = |args: &[&str]| sabir_e2e::controller_cli(&config, args);
    let started = Instant::now();
    while !String::from_utf8_lossy(&ctl(&["status", "--timeout-ms", "500"]).stdout)
        .contains("monitor alive")
    {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the rig never came up"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    sabir_e2e::acknowledge_start(&config);

    // The monitor's reported times are ticks × the configured period.
    let mut seen = 0;
    let started = Instant::now();
    while seen < 3 {
        assert!(started.elapsed() < Duration::from_secs(10), "no status");
        while let Some(s) = status.receive().unwrap() {
            assert_eq!(s.header.sim_time_ns, s.header.tick * period_ns);
            seen += 1;
        }
        std::thread::sleep(Duration::from_millis(20));
    }

    let task = ctl(&["task", "insert", "--entry", "95", "0", "0", "--depth", "16"]);
    assert!(
        task.status.success(),
        "{}",
        String::from_utf8_lossy(&task.stderr)
    );
    let probe = ControlProbe::connect(&prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");
    let injected = Command::new(binary("sim-plant"))
        .args(["inject", "--kind", "encoder", "--motor", "4", "--config", c])
        .output()
        .unwrap();
    assert!(injected.status.success());
    let onset: u64 = String::from_utf8_lossy(&injected.stdout)
        .split_whitespace()
        .last()
        .unwrap()
        .parse()
        .unwrap();
    let started = Instant::now();
    let alarm = loop {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no alarm at {period_us} µs"
        );
        if let Some(a) = alarms.receive().unwrap()
            && a.kind == AlarmKind::Detection as u32
            && a.state == AlarmState::Raised as u32
        {
            break *a;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(
        alarm.header.tick >= onset,
        "alarm {} before onset {onset}",
        alarm.header.tick
    );
    assert_eq!(alarm.header.sim_time_ns, alarm.header.tick * period_ns);

    // The incident file: the recorder's span is its seconds at this period, one period apart.
    let started = Instant::now();
    let file = loop {
        let found = std::fs::read_dir(&incidents).ok().and_then(|d| {
            d.flatten()
                .map(|e| e.path())
                .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        });
        if let Some(f) = found {
            break f;
        }
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "no incident file"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let rec = models::recording::read(&file).unwrap();
    assert_eq!(rec.period_ns, Some(period_ns));
    // The recorder's seconds before the alarm and the post seconds after it, in this period's
    // ticks (600 rows at 1 kHz, 2400 at 4 kHz; a 2 kHz count would be 1200).
    let expected_rows = ((RECORDER_SECONDS + POST_SECONDS) / period_s).round() as usize;
    assert_eq!(
        rec.ticks.len(),
        expected_rows,
        "{RECORDER_SECONDS} s + {POST_SECONDS} s of recorder at {period_us} µs"
    );
    assert!(
        rec.ticks.windows(2).all(|w| w[1] == w[0] + 1),
        "one row per tick"
    );
    let last = *rec.ticks.last().unwrap();
    let post_ticks = (POST_SECONDS / period_s).round() as u64;
    assert!(
        last >= alarm.header.tick + post_ticks - 1,
        "recorded {POST_SECONDS} s past the alarm: last {last}, alarm {}",
        alarm.header.tick
    );
    let bytes = std::fs::read(&file).unwrap();
    let times: Vec<u64> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/state")
        .map(|m| m.log_time)
        .collect();
    assert!(
        times.windows(2).all(|w| w[1] - w[0] == period_ns),
        "log times one period apart"
    );
    let halted = ctl(&["status"]);
    assert!(
        String::from_utf8_lossy(&halted.stdout).contains("HALTED"),
        "{}",
        String::from_utf8_lossy(&halted.stdout)
    );
}

#[test]
fn the_stack_runs_at_1_khz() {
    run_at(1000);
}

#[test]
fn the_stack_runs_at_4_khz() {
    run_at(250);
}

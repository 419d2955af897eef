//! The `sim-plant` binary as a real process, driven over iceoryx2 from this test acting as the
//! controller, in the lockstep clock.

use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use sabir_e2e::{Daemon, unique_prefix};
use sabir_protocol::ipc::{self, IpcService, IpcSettings};
use sabir_protocol::{
    FaultKind, HardwareSample, MessageHeader, MotorCommand, NO_COMMAND, PayloadKind, PlantTruth,
    ServicePrefix, TICK_NS, Topic,
};

fn start_plant(prefix: &str) -> Daemon {
    Daemon::spawn(
        Path::new(env!("CARGO_BIN_EXE_sim-plant")),
        &["run", "--clock", "lockstep", "--prefix", prefix],
    )
}

/// Voltage on motor 0 in the lockstep test.
const VOLTS: f64 = 0.2;

fn wait_for_tick(
    sub: &Subscriber<IpcService, HardwareSample, ()>,
    wake: &Listener<IpcService>,
    tick: u64,
    deadline: Instant,
) -> HardwareSample {
    loop {
        while let Some(s) = sub.receive().unwrap() {
            if s.header.tick == tick {
                return *s;
            }
            assert!(
                s.header.tick < tick,
                "tick {} arrived while waiting for {tick}",
                s.header.tick
            );
        }
        assert!(Instant::now() < deadline, "no sample for tick {tick}");
        wake.timed_wait(|_| {}, Duration::from_millis(50)).unwrap();
    }
}

#[test]
fn lockstep_plant_answers_commands_tick_by_tick_and_takes_faults() {
    let prefix_text = unique_prefix("lockstep");
    let prefix = ServicePrefix::new(&prefix_text).unwrap();
    let settings = IpcSettings::default();
    let node = ipc::create_node("plant-test").unwrap();
    let hardware = ipc::open_topic::<HardwareSample>(&node, &prefix, Topic::Hardware, &settings)
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let truth = ipc::open_topic::<PlantTruth>(&node, &prefix, Topic::Truth, &settings)
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let wake = ipc::open_event(&node, &prefix, Topic::Hardware, &settings)
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    let commands = ipc::open_topic::<MotorCommand>(&node, &prefix, Topic::Command, &settings)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let command_ready = ipc::open_event(&node, &prefix, Topic::Command, &settings)
        .unwrap()
        .notifier_builder()
        .create()
        .unwrap();

    let _plant = start_plant(&prefix_text);
    let deadline = Instant::now() + Duration::from_secs(60);
    let ticks = 2500u64;
    let volts_on = 500u64;
    let fault_onset = 1500u64;
    let mut last_mono = 0u64;
    let mut samples = Vec::with_capacity(ticks as usize + 1);
    for tick in 0..=ticks {
        let s = wait_for_tick(&hardware, &wake, tick, deadline);
        s.header.check(PayloadKind::Hardware).unwrap();
        assert_eq!(s.header.sim_time_ns, tick * TICK_NS);
        assert!(s.header.mono_ns >= last_mono, "monotonic timestamps");
        last_mono = s.header.mono_ns;
        let expected_applied = if tick == 0 { NO_COMMAND } else { tick - 1 };
        assert_eq!(s.applied_command_tick, expected_applied, "tick {tick}");
        samples.push(s);
        if tick == 1000 {
            // Inject an encoder freeze on motor 1 through the real command-line client.
            let out = Command::new(env!("CARGO_BIN_EXE_sim-plant"))
                .args([
                    "inject",
                    "--prefix",
                    &prefix_text,
                    "--kind",
                    "encoder",
                    "--motor",
                    "1",
                ])
                .args(["--onset-tick", &fault_onset.to_string()])
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(String::from_utf8_lossy(&out.stdout).contains("starts at tick 1500"));
            // A bad request is refused with its reason and exit code 7.
            let out = Command::new(env!("CARGO_BIN_EXE_sim-plant"))
                .args([
                    "inject",
                    "--prefix",
                    &prefix_text,
                    "--kind",
                    "torque-saturation",
                ])
                .args(["--magnitude", "7"])
                .output()
                .unwrap();
            assert_eq!(
                out.status.code(),
                Some(sabir_protocol::exit::Exit::Refused.code())
            );
            assert!(String::from_utf8_lossy(&out.stderr).contains("magnitude"));
        }
        if tick == ticks {
            break;
        }
        // 0.2 V keeps the joint well inside its limits (and away from the end stop) for 1 s.
        let voltage = if tick >= volts_on {
            [VOLTS, 0.0, 0.0, 0.0, 0.0]
        } else {
            [0.0; 5]
        };
        commands
            .send_copy(MotorCommand {
                header: MessageHeader::new(PayloadKind::MotorCommand, tick, tick * TICK_NS, 0),
                voltage,
                enable: 1,
                reserved: 0,
            })
            .unwrap();
        command_ready.notify().unwrap();
    }
    // The commanded motion: motor 0 turns at about its DC speed gain once the voltage is on; the
    // others stay put.
    let cfg = sabir_config::load_or_default(None).unwrap().config.plant;
    let gain = sim_plant::drive::DriveModel::new(&cfg.drive).speed_gain();
    let speed = samples[ticks as usize].joint_speed[0];
    assert!(
        (speed - gain * VOLTS).abs() < 0.02 * gain * VOLTS,
        "speed {speed} vs gain {gain} x {VOLTS} V"
    );
    let moved =
        samples[ticks as usize].joint_position[0] - samples[volts_on as usize].joint_position[0];
    let expected = gain * VOLTS * (ticks - volts_on) as f64 * 0.5e-3;
    assert!(
        (moved - expected).abs() < 0.05 * expected,
        "moved {moved} rad, expected {expected}"
    );
    for j in 2..5 {
        assert!((samples[ticks as usize].joint_position[j] - cfg.geometry.home[j]).abs() < 1e-3);
    }
    // The fault: motor 1's reading froze at the onset tick and stayed frozen.
    let frozen = samples[fault_onset as usize - 1].joint_position[1];
    assert!(
        samples[fault_onset as usize..]
            .iter()
            .all(|s| s.joint_position[1] == frozen)
    );
    // Ground truth records it; the hardware sample does not.
    let mut last_truth = None;
    while let Some(t) = truth.receive().unwrap() {
        last_truth = Some(*t);
    }
    let t = last_truth.expect("truth samples arrive");
    assert_eq!(t.first_fault_onset_tick, fault_onset);
    assert_eq!(t.first_fault_kind, FaultKind::EncoderFailure as u32);
}

#[test]
fn a_second_plant_on_the_same_prefix_is_refused_and_bad_config_is_named() {
    let prefix = unique_prefix("second");
    let _first = start_plant(&prefix);
    // Wait until the first plant publishes (in lockstep it repeats its first sample).
    let node = ipc::create_node("plant-test-second").unwrap();
    let sub = ipc::open_topic::<HardwareSample>(
        &node,
        &ServicePrefix::new(&prefix).unwrap(),
        Topic::Hardware,
        &IpcSettings::default(),
    )
    .unwrap()
    .subscriber_builder()
    .create()
    .unwrap();
    let started = Instant::now();
    while sub.receive().unwrap().is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "the first plant never published"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = Command::new(env!("CARGO_BIN_EXE_sim-plant"))
        .args([
            "run",
            "--clock",
            "lockstep",
            "--prefix",
            &prefix,
            "--max-ticks",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::RoleTaken.code()),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("refusing to start a second one"));

    let dir = std::env::temp_dir().join(format!("sim-plant-badcfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    let mut f = std::fs::File::create(&file).unwrap();
    writeln!(
        f,
        "[plant.drive]\nresistance-ohm = -2.0\n[plant]\nsubsteps = 0"
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sim-plant"))
        .args(["run", "--config", file.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("plant.drive.resistance-ohm") && err.contains("plant.substeps"),
        "{err}"
    );
    assert!(err.contains("bad.toml"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_plant_killed_with_sigkill_does_not_block_its_restart() {
    let prefix_text = unique_prefix("restart");
    let prefix = ServicePrefix::new(&prefix_text).unwrap();
    let node = ipc::create_node("plant-test-restart").unwrap();
    let sub =
        ipc::open_topic::<HardwareSample>(&node, &prefix, Topic::Hardware, &IpcSettings::default())
            .unwrap()
            .subscriber_builder()
            .create()
            .unwrap();
    let wait_for_sample_after = |what: &str, after_ns: u64| {
        let started = Instant::now();
        loop {
            while let Some(s) = sub.receive().unwrap() {
                if s.header.mono_ns > after_ns {
                    return;
                }
            }
            assert!(
                started.elapsed() < Duration::from_secs(20),
                "{what} never published"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    let mut first = start_plant(&prefix_text);
    wait_for_sample_after("the first plant", 0);
    // SIGKILL: no chance to clean up its shared memory.
    first.signal(libc::SIGKILL);
    first.child.wait().unwrap();
    let killed_at = sabir_protocol::time::monotonic_ns();
    let mut second = start_plant(&prefix_text);
    wait_for_sample_after("the restarted plant", killed_at);
    assert!(second.is_running(), "the restarted plant keeps running");
    assert_eq!(
        second.terminate(Duration::from_secs(5)),
        Some(0),
        "SIGTERM stops it cleanly"
    );
}

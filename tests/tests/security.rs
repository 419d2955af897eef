//! Attacks by another process of the services' user, against the real daemons over iceoryx2:
//! a second writer on any topic is refused while the first lives, a service pre-created with
//! room for more writers is refused by the daemon that would use it, a heartbeat spoofed after
//! the monitor's death does not keep motion going, and hardware samples from an impostor plant
//! halt motion and are alarmed. (A resume during a raised alarm is refused: controller_e2e; a
//! forged tick jump: monitor_e2e.)

mod common;

use std::time::{Duration, Instant};

use common::*;
use iceoryx2::prelude::*;
use sabir_e2e::{ControlProbe, binary, unique_prefix};
use sabir_protocol::ipc::{self, IpcError, IpcNode, IpcSettings};
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::*;

/// Tries to become a second writer of `topic`: a publisher on the service as the daemons open
/// it, and the service opened asking for room for two publishers. Both must fail.
fn second_writer_refused<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    prefix: &ServicePrefix,
    topic: Topic,
) {
    let service = ipc::open_topic::<T>(node, prefix, topic, &IpcSettings::default())
        .unwrap_or_else(|e| panic!("{}: {e}", prefix.name(topic)));
    assert_eq!(
        service.dynamic_config().number_of_publishers(),
        1,
        "{topic:?} has its writer"
    );
    let second = service.publisher_builder().create();
    assert!(
        second.is_err(),
        "a second publisher on {} was created",
        prefix.name(topic)
    );
    let roomier = node
        .service_builder(&prefix.service_name(topic))
        .publish_subscribe::<T>()
        .max_publishers(2)
        .open();
    assert!(
        roomier.is_err(),
        "{} opened with room for two publishers",
        prefix.name(topic)
    );
}

/// Kills `writer` with SIGKILL and takes its publisher slot on `service` as an attacker would:
/// cleaning up the dead node, then creating a publisher (within 5 s).
fn kill_and_take_over<T: std::fmt::Debug + ZeroCopySend + 'static>(
    writer: sabir_e2e::Daemon,
    service: &ipc::PubSubService<T>,
) -> iceoryx2::port::publisher::Publisher<ipc::IpcService, T, ()> {
    writer.signal(libc::SIGKILL);
    let name = writer.name.clone();
    drop(writer);
    let killed = Instant::now();
    loop {
        service.try_cleanup_dead_nodes();
        if let Ok(p) = service.publisher_builder().create() {
            return p;
        }
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "the slot of the dead {name} stayed taken"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn a_second_writer_is_refused_on_every_topic_while_the_first_lives() {
    let rig = start("second-writer");
    let node = ipc::create_node("e2e-second-writer").unwrap();
    let prefix = ServicePrefix::new(&rig.prefix).unwrap();
    second_writer_refused::<HardwareSample>(&node, &prefix, Topic::Hardware);
    second_writer_refused::<MotorCommand>(&node, &prefix, Topic::Command);
    second_writer_refused::<SoftwareSample>(&node, &prefix, Topic::Software);
    second_writer_refused::<PlannedMotion>(&node, &prefix, Topic::Plan);
    second_writer_refused::<Alarm>(&node, &prefix, Topic::Alarm);
    second_writer_refused::<MonitorStatus>(&node, &prefix, Topic::Status);
    second_writer_refused::<Heartbeat>(&node, &prefix, Topic::MonitorHeartbeat);
    second_writer_refused::<PlantTruth>(&node, &prefix, Topic::Truth);
    // The wake-up events too: one notifier each.
    for topic in [
        Topic::Hardware,
        Topic::Command,
        Topic::Software,
        Topic::Alarm,
    ] {
        let event = ipc::open_event(&node, &prefix, topic, &IpcSettings::default()).unwrap();
        assert!(
            ipc::create_sole_notifier(&event, &prefix, topic).is_err(),
            "a second notifier on {}",
            prefix.name(topic)
        );
    }
    // The rig is unharmed: a task still runs.
    insert(&rig);
}

#[test]
fn a_service_created_with_room_for_two_writers_is_refused_by_the_daemon() {
    let prefix = unique_prefix("precreated");
    let node = ipc::create_node("e2e-precreated").unwrap();
    let p = ServicePrefix::new(&prefix).unwrap();
    // Another process of the same user creates the hardware service first, with the daemons'
    // settings but room for two publishers.
    let s = IpcSettings::default();
    let _loose = node
        .service_builder(&p.service_name(Topic::Hardware))
        .publish_subscribe::<HardwareSample>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(s.subscriber_buffer)
        .history_size(0)
        .max_publishers(2)
        .max_subscribers(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .create()
        .unwrap();
    let out = std::process::Command::new(binary("sim-plant"))
        .args([
            "run",
            "--clock",
            "lockstep",
            "--prefix",
            &prefix,
            "--max-ticks",
            "10",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(exit::Exit::IpcSetup.code()),
        "refused as an iceoryx2 setup failure (restartable: the loose service goes with its creator): {err}"
    );
    assert!(err.contains("allows 2 writers, not 1"), "{err}");
    // The library says what is wrong and where.
    let Err(err) =
        ipc::open_topic::<HardwareSample>(&node, &p, Topic::Hardware, &IpcSettings::default())
    else {
        panic!("a service with room for two writers was opened");
    };
    assert!(
        matches!(err, IpcError::NotSoleWriter { writers: 2, .. }),
        "{err}"
    );
}

#[test]
fn a_heartbeat_spoofed_after_the_monitors_death_does_not_keep_motion_going() {
    let mut rig = start("spoof-heartbeat");
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Approach, "approach reached");
    let node = ipc::create_node("e2e-spoof").unwrap();
    let prefix = ServicePrefix::new(&rig.prefix).unwrap();
    let service = ipc::open_topic::<Heartbeat>(
        &node,
        &prefix,
        Topic::MonitorHeartbeat,
        &IpcSettings::default(),
    )
    .unwrap();
    // Copy the real monitor's heartbeat, then kill it and take its place.
    let real = sabir_e2e::subscribe::<Heartbeat>(&node, &rig.prefix, Topic::MonitorHeartbeat);
    let deadline = Instant::now() + Duration::from_secs(10);
    let template = loop {
        if let Some(hb) = real.receive().unwrap() {
            break *hb;
        }
        assert!(Instant::now() < deadline, "no heartbeat");
        std::thread::sleep(Duration::from_millis(2));
    };
    let killed = Instant::now();
    let impostor = kill_and_take_over(rig.monitor.take().unwrap(), &service);
    // Healthy, armed heartbeats in the monitor's layout, its sequence continued, every 5 ms.
    let mut hb = template;
    let halted = loop {
        hb.sequence += 1;
        hb.header.mono_ns = monotonic_ns();
        impostor.send_copy(hb).unwrap();
        if let Some(r) = probe.status()
            && r.state == 2
        {
            break r;
        }
        assert!(
            killed.elapsed() < Duration::from_secs(10),
            "motion went on under a spoofed heartbeat"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    let after_ms = killed.elapsed().as_millis();
    println!(
        "halted {after_ms} ms after the monitor was killed: {}",
        halted.message()
    );
    assert_eq!(
        halted.halt_reason,
        2,
        "a dead-man halt: {}",
        halted.message()
    );
    // Within the dead-man timeout (600 ms in these rigs) plus the scheduling of a loaded machine.
    assert!(after_ms < 3_000, "{after_ms} ms");
    assert_eq!(
        halted.monitor_alive, 2,
        "the impostor is seen as a new monitor waiting for an operator, not trusted"
    );
    // Nor is a new task accepted while it publishes.
    let out = insert_output(&rig);
    assert_eq!(out.status.code(), Some(exit::Exit::Refused.code()));
}

#[test]
fn hardware_samples_from_an_impostor_plant_halt_motion_and_are_alarmed() {
    let mut rig = start("impostor-plant");
    let node = ipc::create_node("e2e-impostor-plant").unwrap();
    let alarm_sub = alarms(&rig, &node);
    let prefix = ServicePrefix::new(&rig.prefix).unwrap();
    let service =
        ipc::open_topic::<HardwareSample>(&node, &prefix, Topic::Hardware, &IpcSettings::default())
            .unwrap();
    let real = sabir_e2e::subscribe::<HardwareSample>(&node, &rig.prefix, Topic::Hardware);
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut newest = None;
    while newest.is_none() {
        while let Some(s) = real.receive().unwrap() {
            newest = Some(*s);
        }
        assert!(Instant::now() < deadline, "no hardware samples");
        std::thread::sleep(Duration::from_millis(2));
    }
    let killed = Instant::now();
    let impostor = kill_and_take_over(rig.plant.take().unwrap(), &service);
    // Plausible samples, far ahead of the real clock so that following them would show.
    let mut sample = newest.unwrap();
    sample.header.tick += 10_000;
    let probe = ControlProbe::connect(&rig.prefix);
    let mut invalid = None;
    let halted = loop {
        sample.header.tick += 1;
        sample.header.mono_ns = monotonic_ns();
        impostor.send_copy(sample).unwrap();
        while let Some(a) = alarm_sub.receive().unwrap() {
            if a.kind == AlarmKind::InvalidSample as u32 && invalid.is_none() {
                invalid = Some(*a);
            }
        }
        if let Some(r) = probe.status()
            && r.state == 2
            && invalid.is_some()
        {
            break r;
        }
        assert!(
            killed.elapsed() < Duration::from_secs(10),
            "impostor samples neither halted nor alarmed (invalid alarm: {})",
            invalid.is_some()
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    assert_eq!(
        halted.halt_reason,
        3,
        "halted for foreign hardware samples: {}",
        halted.message()
    );
    let invalid = invalid.unwrap();
    assert!(
        invalid.header.tick < newest.unwrap().header.tick + 10_000,
        "the monitor's clock did not follow the impostor"
    );
}

#[test]
fn unsigned_heartbeats_are_not_believed_even_from_the_first_publisher() {
    // No monitor has ever run: a process of the services' user takes the heartbeat slot first
    // and publishes healthy, armed heartbeats without the key.
    let prefix = unique_prefix("unsigned-hb");
    let key = sabir_e2e::fresh_key(&prefix);
    let config = std::env::temp_dir().join(format!("{prefix}.toml"));
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\n{}",
            sabir_e2e::security_toml(&key)
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap();
    let node = ipc::create_node("e2e-unsigned-hb").unwrap();
    let p = ServicePrefix::new(&prefix).unwrap();
    let impostor =
        ipc::open_topic::<Heartbeat>(&node, &p, Topic::MonitorHeartbeat, &IpcSettings::default())
            .unwrap()
            .publisher_builder()
            .create()
            .unwrap();
    let _plant =
        sabir_e2e::Daemon::start("sim-plant", &["run", "--clock", "lockstep", "--config", c]);
    let _controller = sabir_e2e::Daemon::start("controller", &["run", "--config", c]);
    let probe = ControlProbe::connect(&prefix);
    let mut hb = Heartbeat {
        header: MessageHeader::new(PayloadKind::Heartbeat, 0, 0, 0),
        sequence: 0,
        component: Component::Monitor as u32,
        health: Health::Ok as u32,
        pid: std::process::id(),
        armed: 1,
        boot_nonce: 1,
        mac: [0; sabir_protocol::auth::MAC_LEN],
    };
    let started = Instant::now();
    let mut answered = None;
    while started.elapsed() < Duration::from_secs(3) {
        hb.sequence += 1;
        hb.header.mono_ns = monotonic_ns();
        impostor.send_copy(hb).unwrap();
        if let Some(r) = probe.status() {
            assert_eq!(r.monitor_alive, 0, "an unsigned heartbeat was believed");
            answered = Some(r);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(answered.is_some(), "the controller answered");
    sabir_e2e::acknowledge_start(&config);
    let out = std::process::Command::new(binary("controller"))
        .args(["task", "home", "--config", c])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(exit::Exit::Refused.code()));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no heartbeat from the monitor"),
        "refused for want of a believed monitor: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_file(&config);
    let _ = std::fs::remove_file(&key);
}

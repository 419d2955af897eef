//! The rig on Zenoh, end to end over loopback TCP: the real bridge beside the three daemons in
//! peer mode; `sabir-bridge watch` on another session sees the status and the detection an
//! encoder fault raises (naming its cause); `sabir-bridge fleet` lists the rig with its
//! monitor up; the incident file the detection wrote is listed and fetched byte for byte
//! through the bridge's queryable; and a killed bridge shows as gone in a following fleet
//! listing within a second.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::*;
use sabir_e2e::bridge::{Bridge, bridge_config, follow, free_port, gone_after_kill, line_where};
use sabir_e2e::{ControlProbe, binary};
use sabir_protocol::MotionKind;
use zenoh::Wait;

#[test]
fn a_rigs_alarms_status_and_incidents_reach_other_hosts_over_zenoh_and_a_dead_bridge_shows_as_gone()
{
    let rig = start("zenoh");
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // The rig's configuration with the bridge on Zenoh as a peer others connect to.
    let config = bridge_config(
        &rig.config,
        &format!("zenoh-mode = \"peer\"\nzenoh-listen = [\"{endpoint}\"]\nstate-hz = 50\n"),
    );
    let bridge = Bridge::start(&config, &[]);

    // Another host's operator: the rig's status arrives.
    let (_watch, watched) = follow(&["watch", "--zenoh", &endpoint, "--max-seconds", "120"]);
    let status = line_where(&watched, Duration::from_secs(20), |l| {
        l.starts_with("rig rig-a: status: tick")
    });
    assert!(status.is_some(), "no status from rig-a over zenoh");

    // The fleet lists it, its delegator idle and its monitor up.
    let out = Command::new(binary("sabir-bridge"))
        .args(["fleet", "--zenoh", &endpoint])
        .output()
        .unwrap();
    let listing = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{listing}");
    assert!(
        listing.lines().any(|l| l.starts_with("rig-a")
            && l.contains("robot idle")
            && l.contains("monitor up")),
        "{listing}"
    );

    // An encoder fault mid-insertion: the detection reaches the remote watcher, cause named.
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");
    inject(&rig, &["--kind", "encoder", "--motor", "4"]);
    let (_, alarm) = line_where(&watched, Duration::from_secs(30), |l| {
        l.contains("ALARM") && l.contains("raised critical detection")
    })
    .expect("the detection reached the remote watcher");
    assert!(alarm.starts_with("rig rig-a: "), "{alarm}");
    assert!(alarm.contains("points at"), "{alarm}");
    assert!(!alarm.contains("NOT AUTHENTICATED"), "{alarm}");

    // The incident file it wrote, listed and fetched through the bridge's queryable.
    let dir = incident_dir(&rig.prefix);
    let deadline = Instant::now() + Duration::from_secs(30);
    let file = loop {
        let found = std::fs::read_dir(&dir).ok().and_then(|d| {
            d.flatten()
                .map(|e| e.path())
                .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        });
        if let Some(f) = found {
            break f;
        }
        assert!(
            Instant::now() < deadline,
            "no incident file in {}",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    // Written completely: its size stops changing.
    let mut size = 0;
    while std::fs::metadata(&file).unwrap().len() != size {
        size = std::fs::metadata(&file).unwrap().len();
        std::thread::sleep(Duration::from_millis(300));
    }
    let name = file.file_name().unwrap().to_str().unwrap().to_owned();
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let session = zenoh::open(c).wait().unwrap();
    let ask = |key: &str| -> Vec<u8> {
        let replies = session
            .get(key)
            .timeout(Duration::from_secs(5))
            .wait()
            .unwrap();
        let reply = replies.recv().expect("a reply");
        let sample = reply.result().expect("not an error reply");
        sample.payload().to_bytes().into_owned()
    };
    let list: serde_json::Value = serde_json::from_slice(&ask("sabir/rig-a/incidents")).unwrap();
    assert!(
        list["incidents"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n == name.as_str()),
        "{list}"
    );
    let fetched = ask(&format!("sabir/rig-a/incidents/{name}"));
    assert_eq!(
        fetched,
        std::fs::read(&file).unwrap(),
        "the file, byte for byte"
    );
    // A path outside the directory is refused.
    let replies = session
        .get("sabir/rig-a/incidents/..%2Fsecret.mcap")
        .timeout(Duration::from_secs(5))
        .wait()
        .unwrap();
    if let Ok(reply) = replies.recv() {
        assert!(
            reply.result().is_err(),
            "only the directory's files are served"
        );
    }
    drop(session);

    // A following fleet listing; the bridge killed: gone within a second. The listing's
    // endpoint is the bridge itself: its death takes the connection with it, and the rig must
    // show as gone, not vanish from the table.
    let (gone, after) = gone_after_kill(&["--zenoh", &endpoint], "rig-a", &bridge.daemon);
    eprintln!("fleet listing: `{gone}` {after:?} after the bridge's SIGKILL");
    assert!(after < Duration::from_secs(1), "gone after {after:?}");
    let _ = std::fs::remove_file(&config);
}

//! The rig live in Foxglove, end to end: the real bridge with `--foxglove-listen` beside the
//! three daemons, and a Foxglove WebSocket client in the test (protocol `foxglove.sdk.v1`, as a
//! Foxglove app connects). The server advertises its channels with their schemas; the client
//! subscribes and receives the monitor's smoothed NLL with its threshold, the tip as a
//! `foxglove.PoseInFrame`, and, after an encoder fault mid-insertion, the detection as a
//! `foxglove.Log` error line and as an alarm object. The layout in the repository names only
//! topics that the live server or a recording has.

mod common;

use std::path::PathBuf;
use std::time::Duration;

use common::*;
use sabir_e2e::ControlProbe;
use sabir_e2e::bridge::Bridge;
use sabir_e2e::foxglove::FoxgloveClient;
use sabir_protocol::MotionKind;
use serde_json::Value;

/// The live server's topics and their schemas.
const LIVE: [(&str, &str); 6] = [
    ("/log", "foxglove.Log"),
    ("/monitor/alarm", "sabir.Alarm"),
    ("/monitor/score", "sabir.MonitorScore"),
    ("/rig/state", "sabir.RigState"),
    ("/rig/tip", "foxglove.PoseInFrame"),
    ("/rig/reference", "foxglove.PoseInFrame"),
];

/// The topics of a recording or incident file (`models::recording`).
const RECORDED: [&str; 6] = ["/state", "/nll", "/schema", "/events", "/log", "/truth"];

/// Every topic the layout's panels name.
fn layout_topics() -> Vec<String> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/foxglove-layout.json");
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let topic_of = |path: &str| {
        let end = path[1..].find(['.', '[']).map_or(path.len(), |i| i + 1);
        path[..end].to_owned()
    };
    let mut topics = Vec::new();
    for (id, panel) in layout["configById"].as_object().unwrap() {
        if id.starts_with("Plot!") {
            for p in panel["paths"].as_array().unwrap() {
                topics.push(topic_of(p["value"].as_str().unwrap()));
            }
        } else if id.starts_with("Log!") {
            topics.push(panel["topicToRender"].as_str().unwrap().to_owned());
        } else if id.starts_with("3D!") {
            topics.extend(panel["topics"].as_object().unwrap().keys().cloned());
        } else if id.starts_with("RawMessages!") {
            topics.push(topic_of(panel["topicPath"].as_str().unwrap()));
        }
    }
    topics
}

#[test]
fn a_foxglove_client_sees_the_nll_the_tip_and_the_detection_live() {
    let rig = start("foxglove");
    let log = std::env::temp_dir().join(format!("{}-bridge.log", rig.prefix));
    let bridge = Bridge::start_logged(&rig.config, &["--foxglove-listen", "127.0.0.1:0"], &log);
    let port = bridge.foxglove_port.expect("the Foxglove server's port");
    let mut viewer = FoxgloveClient::connect(port, Duration::from_secs(10)).unwrap();
    let topics: Vec<&str> = LIVE.iter().map(|(t, _)| *t).collect();
    viewer
        .wait_for_channels(&topics, Duration::from_secs(10))
        .unwrap();
    for (topic, schema) in LIVE {
        let c = viewer.channels.values().find(|c| c.topic == topic).unwrap();
        assert_eq!(
            (c.schema_name.as_str(), c.encoding.as_str()),
            (schema, "json")
        );
    }
    for topic in layout_topics() {
        assert!(
            topics.contains(&topic.as_str()) || RECORDED.contains(&topic.as_str()),
            "the layout names {topic}, which neither the live server nor a recording has"
        );
    }
    viewer.subscribe(&topics).unwrap();

    // The smoothed NLL and its threshold, and the tip in metres in frame `sabir`.
    let score = viewer
        .message_where("/monitor/score", Duration::from_secs(10), |v| {
            v["score"].is_number() && v["threshold"].is_number()
        })
        .expect("the NLL and its threshold");
    assert_eq!(
        score["rig"],
        rig.prefix.as_str(),
        "the rig is named: {score}"
    );
    let tip = viewer
        .message_where("/rig/tip", Duration::from_secs(10), |_| true)
        .expect("the tip's pose");
    assert_eq!(tip["frame_id"], "sabir", "{tip}");
    let x = tip["pose"]["position"]["x"].as_f64().unwrap();
    assert!((0.0..0.3).contains(&x), "the tip in metres: {tip}");

    // An encoder fault mid-insertion: the detection as a log line (an error: critical) and as
    // an alarm object naming its cause.
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");
    inject(&rig, &["--kind", "encoder", "--motor", "4"]);
    let line = viewer
        .message_where("/log", Duration::from_secs(30), |v| {
            v["message"]
                .as_str()
                .is_some_and(|m| m.contains("raised critical detection"))
        })
        .expect("the detection's log line");
    assert_eq!(line["level"], 4, "{line}");
    assert_eq!(line["name"], "sabir.monitor", "{line}");
    assert!(
        line["timestamp"]["sec"].as_u64().unwrap() > 1_600_000_000,
        "{line}"
    );
    let alarm = viewer
        .message_where("/monitor/alarm", Duration::from_secs(10), |v| {
            v["kind"] == "detection"
        })
        .expect("the detection's alarm object");
    assert_eq!(alarm["cause"], "motor_tilt", "{alarm}");
    viewer.close();

    // A viewer that vanishes without the closing handshake (a laptop shut mid-stream): the
    // bridge keeps serving, and logs no error for it.
    let mut gone = FoxgloveClient::connect(port, Duration::from_secs(10)).unwrap();
    gone.wait_for_channels(&topics, Duration::from_secs(10))
        .unwrap();
    gone.subscribe(&topics).unwrap();
    assert!(
        gone.message_where("/rig/state", Duration::from_secs(10), |_| true)
            .is_some(),
        "the second viewer gets the state stream"
    );
    drop(gone);
    std::thread::sleep(Duration::from_secs(1));
    let mut after = FoxgloveClient::connect(port, Duration::from_secs(10)).unwrap();
    after
        .wait_for_channels(&topics, Duration::from_secs(10))
        .unwrap();
    after.close();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(
        !text.contains("ERROR"),
        "the bridge logged an error for a viewer that left:\n{text}"
    );
    drop(bridge);
    let _ = std::fs::remove_file(&log);
}

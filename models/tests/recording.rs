//! MCAP recordings round-trip their schema, states, scores, events and metadata; a damaged file
//! is refused; nothing half-written is left under the final name.

use std::collections::BTreeMap;

use models::recording::{RecordingWriter, read};
use models::{Group, Schema, VariableSpec};

fn schema() -> Schema {
    Schema::new(
        ["a", "b", "c"]
            .iter()
            .enumerate()
            .map(|(i, n)| VariableSpec {
                name: (*n).into(),
                group: [Group::Parameter, Group::Software, Group::Hardware][i],
                unit: "mm".into(),
            })
            .collect(),
    )
}

#[test]
fn a_recording_round_trips() {
    let dir = std::env::temp_dir().join(format!("recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut w = RecordingWriter::create(&path, &schema(), 500_000, true).unwrap();
    w.add_truth_channel(&["true_tip_x", "faults"]).unwrap();
    for t in 0..100u64 {
        let x = t as f64;
        w.write_state(t, &[1.0, x, -x * 0.5]).unwrap();
        w.write_truth(t, &[x * 2.0, f64::from(t >= 40)]).unwrap();
        w.write_nll(t, x, x / 2.0, &[0.0, x, 1.0]).unwrap();
    }
    w.write_event(42, &serde_json::json!({"kind": "Detection", "tick": 42}))
        .unwrap();
    let mut md = BTreeMap::new();
    md.insert("fault_kind".to_owned(), "encoder".to_owned());
    md.insert("onset_tick".to_owned(), "40".to_owned());
    w.write_metadata("ground_truth", md.clone()).unwrap();
    assert!(!path.exists(), "nothing under the final name before finish");
    let done = w.finish().unwrap();
    assert_eq!(done, path);
    assert!(!path.with_extension("mcap.partial").exists());
    let r = read(&path).unwrap();
    assert_eq!(r.schema, schema());
    assert_eq!(r.period_ns, Some(500_000), "the period is stored");
    assert_eq!(r.states.len(), 100);
    assert_eq!(r.ticks[99], 99);
    assert_eq!(r.states.row(10), &[1.0, 10.0, -5.0]);
    assert_eq!(r.nll.len(), 100);
    assert_eq!(r.nll[7].3, vec![0.0, 7.0, 1.0]);
    assert_eq!(r.events[0]["kind"], "Detection");
    assert_eq!(r.metadata["ground_truth"], md);
    assert_eq!(r.truth_names, vec!["true_tip_x", "faults"]);
    assert_eq!(r.truth.len(), 100);
    assert_eq!(r.truth[50], (50, vec![100.0, 1.0]));
    // Damaged: cut in the middle.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert!(read(&cut).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_incident_with_the_invalid_sample_that_raised_it_reads_back_whole() {
    let dir = std::env::temp_dir().join(format!("recording-nan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("incident.mcap");
    let mut w = RecordingWriter::create(&path, &schema(), 500_000, false).unwrap();
    w.write_state(0, &[1.0, 2.0, 3.0]).unwrap();
    w.write_state(1, &[1.0, f64::NAN, 3.0]).unwrap();
    w.finish().unwrap();
    let r = read(&path).unwrap();
    assert_eq!(r.states.len(), 2);
    assert!(
        r.states.row(1)[1].is_nan(),
        "the invalid value is kept for the investigator"
    );
    assert_eq!(r.states.first_non_finite(), Some((1, 1)));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ticks_past_two_to_the_32_survive_and_log_times_are_wall_clock() {
    let dir = std::env::temp_dir().join(format!("recording-u64-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("long-run.mcap");
    // 2^32 ticks at 2 kHz is 24.8 days: a service that has run for a month.
    let first = (1u64 << 32) - 3;
    let anchor_unix_ns = 1_800_000_000_000_000_000; // 2027-01-15
    let mut w = RecordingWriter::create(&path, &schema(), 500_000, true).unwrap();
    w.add_truth_channel(&["t"]).unwrap();
    w.anchor_wall_clock(first, anchor_unix_ns);
    for t in first..first + 6 {
        w.write_state(t, &[1.0, t as f64, 0.0]).unwrap();
        w.write_nll(t, 0.5, 0.25, &[0.0, 0.0, 0.0]).unwrap();
        w.write_truth(t, &[2.0]).unwrap();
    }
    w.write_event(first + 5, &serde_json::json!({"type": "alarm"}))
        .unwrap();
    w.finish().unwrap();

    let r = read(&path).unwrap();
    let expected: Vec<u64> = (first..first + 6).collect();
    assert_eq!(r.ticks, expected, "no wrap at 2^32");
    assert_eq!(r.nll.iter().map(|n| n.0).collect::<Vec<_>>(), expected);
    assert_eq!(r.truth.last().unwrap().0, first + 5);
    assert_eq!(
        r.events[0]["tick"],
        first + 5,
        "events carry their 64-bit tick"
    );

    // MCAP's own times: wall clock from the anchor, one period per tick.
    let bytes = std::fs::read(&path).unwrap();
    let state_times: Vec<u64> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/state")
        .map(|m| m.log_time)
        .collect();
    let expected_times: Vec<u64> = (0..6).map(|k| anchor_unix_ns + k * 500_000).collect();
    assert_eq!(state_times, expected_times);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn without_an_anchor_messages_are_logged_at_the_time_they_are_written() {
    let dir = std::env::temp_dir().join(format!("recording-now-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("now.mcap");
    let before = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let mut w = RecordingWriter::create(&path, &schema(), 500_000, false).unwrap();
    w.write_state(7, &[0.0, 0.0, 0.0]).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let times: Vec<u64> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap().log_time)
        .collect();
    assert!(
        times
            .iter()
            .all(|t| *t >= before && *t < before + 60_000_000_000),
        "log times {times:?} are not about now ({before})"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recording_of_the_earlier_layout_is_still_read() {
    // The layout before 64-bit ticks: no `uint64 tick` line, the tick in MCAP's sequence.
    let dir = std::env::temp_dir().join(format!("recording-v1-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("old.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&path).unwrap(),
    ))
    .unwrap();
    let state_schema = w
        .add_schema(
            "sabir_msgs/StateVector",
            "ros2msg",
            b"float64 a\nfloat64 b\nfloat64 c\n",
        )
        .unwrap();
    let state = w
        .add_channel(state_schema, "/state", "cdr", &BTreeMap::new())
        .unwrap();
    let schema_channel = w
        .add_channel(0, "/schema", "json", &BTreeMap::new())
        .unwrap();
    let header = |channel_id, sequence| mcap::records::MessageHeader {
        channel_id,
        sequence,
        log_time: 0,
        publish_time: 0,
    };
    w.write_to_known_channel(
        &header(schema_channel, 0),
        br#"{"variables":[{"name":"a","group":"parameter","unit":"mm"},{"name":"b","group":"software","unit":"mm"},{"name":"c","group":"hardware","unit":"mm"}]}"#,
    )
    .unwrap();
    let mut payload = vec![0x00, 0x01, 0x00, 0x00];
    for v in [1.0f64, 2.0, 3.0] {
        payload.extend_from_slice(&v.to_le_bytes());
    }
    w.write_to_known_channel(&header(state, 41), &payload)
        .unwrap();
    w.finish().unwrap();
    drop(w);
    let r = read(&path).unwrap();
    assert_eq!(r.ticks, vec![41]);
    assert_eq!(
        r.period_ns, None,
        "the earlier layout did not store the period"
    );
    assert_eq!(r.states.row(0), &[1.0, 2.0, 3.0]);
    std::fs::remove_dir_all(&dir).unwrap();
}

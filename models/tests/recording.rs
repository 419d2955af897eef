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

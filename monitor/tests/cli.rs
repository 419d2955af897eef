//! `monitor` refuses what it cannot use with a clear message and its own exit code: a missing or
//! corrupt model file, a model of another schema, a bad configuration.

use std::process::Command;

fn monitor() -> Command {
    Command::new(env!("CARGO_BIN_EXE_monitor"))
}

#[test]
fn bad_models_and_configs_are_refused_with_their_reason() {
    let out = monitor()
        .args(["run", "--model", "/nonexistent/m.dbn"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/m.dbn"));
    let dir = std::env::temp_dir().join(format!("monitor-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.dbn");
    std::fs::write(&junk, b"not a model at all, just some bytes to read").unwrap();
    let out = monitor()
        .args(["run", "--model", junk.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad magic"));
    // A valid model file of another schema.
    let schema = models::Schema::new(vec![models::VariableSpec {
        name: "x".into(),
        group: models::Group::Hardware,
        unit: "1".into(),
    }]);
    let mut data = models::Dataset::new(schema);
    let mut t = models::Trajectory::new(1);
    for i in 0..500 {
        t.push(&[(i as f64 * 0.1).sin()]).unwrap();
    }
    data.trajectories.push(t);
    let mut m = models::DbnModel::train(
        &data,
        models::ModelKind::Hs,
        &models::SearchSettings::default(),
    )
    .unwrap();
    m.tick_period_ns = sabir_protocol::TICK_NS;
    let other = dir.join("other.dbn");
    models::file::save(&m, &other).unwrap();
    let out = monitor()
        .args(["run", "--model", other.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("schema"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[monitor]\nwindow = 0\n").unwrap();
    let out = monitor()
        .args(["print-config", "--config", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("monitor.window"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn replay_refuses_a_missing_recording_and_one_that_names_no_model() {
    let dir = std::env::temp_dir().join(format!("monitor-replay-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let missing = dir.join("missing.mcap");
    let out = monitor()
        .args(["replay", missing.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains("missing.mcap"), "{err}");
    // A recording of the robot's states with no session metadata (what `models generate`
    // writes) and no --model: nothing says which model to replay it with.
    let schema = monitor::sabir_schema::sabir_schema();
    let path = dir.join("run.mcap");
    let mut w =
        models::recording::RecordingWriter::create(&path, &schema, sabir_protocol::TICK_NS, false)
            .unwrap();
    w.write_state(1, &vec![0.0; schema.len()]).unwrap();
    w.finish().unwrap();
    let out = monitor()
        .args(["replay", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        err.contains("names no model") && err.contains("--model"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

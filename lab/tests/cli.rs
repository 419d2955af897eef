//! The `models` command as a user runs it: train a small model, inspect it (text and JSON), and
//! refuse a corrupt file with its own exit code.

use std::process::Command;

fn models() -> Command {
    Command::new(env!("CARGO_BIN_EXE_models"))
}

#[test]
fn train_inspect_and_refuse_a_corrupt_file() {
    let dir = std::env::temp_dir().join(format!("sabir-lab-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("hs.dbn");
    let out = models()
        .args([
            "train",
            "--simulate",
            "3",
            "--held-out",
            "3",
            "--model",
            "hs",
            "--seed",
            "9",
        ])
        .args(["--out", path.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("held-out r²") && text.contains("threshold"),
        "{text}"
    );
    let out = models()
        .args(["inspect", path.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains("model hs")
            && text.contains("motor_position_front1")
            && text.contains("parents"),
        "{text}"
    );
    assert!(
        text.contains("reference_x") && text.contains("not predicted"),
        "parameters are not predicted"
    );
    let out = models()
        .args(["inspect", "--json", path.to_str().unwrap()])
        .output()
        .unwrap();
    let json = String::from_utf8_lossy(&out.stdout);
    assert!(
        json.contains("\"cpds\"") && json.contains("\"weights\""),
        "{}",
        &json[..200.min(json.len())]
    );
    // Corrupt one byte of the body: refused as corrupt, exit code 3.
    let mut bytes = std::fs::read(&path).unwrap();
    let n = bytes.len();
    bytes[n - 10] ^= 0xFF;
    std::fs::write(&path, &bytes).unwrap();
    let out = models()
        .args(["inspect", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("corrupt"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn generate_a_labeled_dataset_train_from_it_and_refuse_a_damaged_one() {
    let dir = std::env::temp_dir().join(format!("models-generate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let data = dir.join("set");
    let out = models()
        .args(["generate", "--normal", "10", "--seed", "5"])
        .args(["--faults", "encoder=1,sweep=1,oow=1,noise=1,sweep-bump=1"])
        .args(["--out", data.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(data.join("manifest.json")).unwrap()).unwrap();
    let runs = manifest["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 15);
    assert_eq!(manifest["counts"]["normal"], 10);
    assert_eq!(manifest["counts"]["sweep"], 1);
    assert!(manifest["config"].as_str().unwrap().contains("[plant"));
    for r in runs {
        let kind = r["kind"].as_str().unwrap();
        let rec = models::recording::read(&data.join(r["file"].as_str().unwrap())).unwrap();
        assert_eq!(rec.states.len() as u64, r["rows"].as_u64().unwrap());
        assert_eq!(rec.truth.len(), rec.states.len(), "ground truth per row");
        assert_eq!(rec.metadata["ground_truth"]["kind"], kind);
        let faults = rec
            .truth_names
            .iter()
            .position(|n| n == "active_faults")
            .unwrap();
        if kind == "normal" {
            assert!(r["onset_row"].is_null());
            assert!(rec.truth.iter().all(|(_, t)| t[faults] == 0.0));
            assert!(r["completed"].as_bool().unwrap(), "normal tasks complete");
            continue;
        }
        let onset = r["onset_row"].as_u64().expect("every event took effect") as usize;
        let end = r["end_row"].as_u64().unwrap() as usize;
        assert!(
            onset >= 400 && end > onset && end <= rec.states.len(),
            "{r}"
        );
        if kind == "encoder" || kind == "noise" {
            // The label follows the plant's own fault state.
            assert_eq!(rec.truth[onset - 1].1[faults], 0.0);
            assert!(rec.truth[onset..end].iter().all(|(_, t)| t[faults] != 0.0));
        }
        if kind == "sweep-bump" {
            assert_eq!(end - onset, 1200, "the bump lasts 0.6 s");
        }
        if kind == "sweep" {
            // The graze: the needle had not been in the tissue before it; the label runs to
            // the end of the run.
            let punctured = rec
                .truth_names
                .iter()
                .position(|n| n == "punctured_blocks")
                .unwrap();
            assert!(rec.truth[..onset].iter().all(|(_, t)| t[punctured] == 0.0));
            assert_eq!(end, rec.states.len(), "{r}");
        }
    }
    // A second generate into the same directory is refused, and nothing is overwritten.
    let out = models()
        .args(["generate", "--normal", "1", "--out", data.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("already holds a dataset"));
    // Train from the directory. Its one held-out normal run cannot bound the default beta
    // (0.01 needs 99): refused, nothing written, saying what would do.
    let model = dir.join("hs.dbn");
    let out = models()
        .args(["train", "--model", "hs", "--data", data.to_str().unwrap()])
        .args(["--out", model.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::TrainingFailed.code())
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("needs at least 99") && err.contains("--beta to at least 0.5000"),
        "{err}"
    );
    assert!(!model.exists());
    let out = models()
        .args(["train", "--model", "hs", "--data", data.to_str().unwrap()])
        .args(["--beta", "0.5", "--out", model.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("(5 with events)"), "{text}");
    let out = models()
        .args(["inspect", model.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("recordings in"));
    // A truncated recording is refused naming the file, with the dataset exit code.
    let victim = data.join(runs[3]["file"].as_str().unwrap());
    let bytes = std::fs::read(&victim).unwrap();
    std::fs::write(&victim, &bytes[..bytes.len() / 3]).unwrap();
    let out = models()
        .args(["train", "--model", "hs", "--data", data.to_str().unwrap()])
        .args(["--out", dir.join("x.dbn").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::Dataset.code())
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(runs[3]["file"].as_str().unwrap()), "{err}");
    // A manifest of another layout is refused as such.
    std::fs::write(data.join("manifest.json"), b"{\"format\": 1}").unwrap();
    let out = models()
        .args(["train", "--model", "hs", "--data", data.to_str().unwrap()])
        .args(["--out", dir.join("x.dbn").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::Dataset.code())
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a dataset manifest"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn eval_writes_the_report_figures_and_raw_scores() {
    let dir = std::env::temp_dir().join(format!("models-eval-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("hs.dbn");
    let out = models()
        .args([
            "train",
            "--simulate",
            "4",
            "--held-out",
            "4",
            "--model",
            "hs",
        ])
        .args(["--seed", "2", "--out", model.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = dir.join("eval");
    let out = models()
        .args(["eval", "--model", model.to_str().unwrap()])
        .args([
            "--normal",
            "3",
            "--events",
            "1",
            "--prediction-stride",
            "1000",
            "--baseline-runs",
            "3",
        ])
        .args(["--out", report.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(report.join("report.md")).unwrap();
    for heading in [
        "## Table 2",
        "## Table 3",
        "## Deployable thresholds",
        "## Goals",
        "## Definitions",
    ] {
        assert!(text.contains(heading), "{heading} missing");
    }
    assert!(text.contains("| HS |"), "a row for the model");
    for baseline in ["VAR1", "PCA"] {
        assert!(
            text.contains(&format!("| {baseline} (baseline) | ")),
            "rows for the {baseline} baseline"
        );
    }
    for f in [
        "roc_detection",
        "roc_detection_extra",
        "roc_prediction",
        "trajectories",
        "nll_encoder",
    ] {
        let png = std::fs::read(report.join(format!("{f}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{f}.png");
        let svg = std::fs::read_to_string(report.join(format!("{f}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{f}.svg");
    }
    // The raw scores: every event point, labels only on event runs, from the onset.
    let csv = std::fs::read_to_string(report.join("scores.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("model,run,kind,row,score,label,weight"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.iter().any(|r| r[2] == "encoder" && r[5] == "1"));
    assert!(rows.iter().all(|r| r[2] != "normal" || r[5] == "0"));
    assert!(rows.iter().all(|r| r[4].parse::<f64>().is_ok()));
    for baseline in ["var1", "pca"] {
        assert!(
            rows.iter().any(|r| r[0] == baseline && r[2] == "encoder"),
            "the {baseline} baseline's scores"
        );
    }
    // A model file that is not one is refused before any simulation.
    std::fs::write(dir.join("junk.dbn"), b"junk").unwrap();
    let out = models()
        .args(["eval", "--model", dir.join("junk.dbn").to_str().unwrap()])
        .args(["--out", report.to_str().unwrap(), "--quick"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_guard_under_one_or_not_a_number_is_refused_before_any_training() {
    let dir = std::env::temp_dir().join(format!("sabir-lab-guard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("hs.dbn");
    for (flag, value) in [
        ("--rate-guard", "0.9"),
        ("--rate-guard", "NaN"),
        ("--drive-guard", "inf"),
    ] {
        let out = models()
            .args(["train", "--simulate", "400", "--model", "hs", flag, value])
            .args(["--out", path.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{flag} {value}: {err}");
        assert!(
            err.contains(flag) && err.contains("at least 1"),
            "{flag} {value}: {err}"
        );
        assert!(!path.exists(), "{flag} {value} wrote a model");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

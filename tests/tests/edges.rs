//! The edges of every binary, as a user or a hostile input meets them: one exit-code table that
//! `--help`, the README and the systemd units agree on; a bad command line exits 1; command
//! output into a closed pipe never panics; a monitor that could not raise an alarm refuses to
//! start, naming the cause; absurd configurations are refused with their documented code.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use sabir_e2e::binary;
use sabir_protocol::exit::Exit;

const BINARIES: [&str; 6] = [
    "sim-plant",
    "controller",
    "monitor",
    "models",
    "sabir-console",
    "sabir-bridge",
];

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives in the workspace")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("edges-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Flags that make `models train` fast (linear CPDs only): these tests need a valid,
/// calibrated model file, not a good one.
const QUICK: [&str; 2] = ["--tree-r2-below", "0"];

/// A small calibrated model, trained once per test run with the real `models` command.
fn model() -> &'static Path {
    static MODEL: OnceLock<PathBuf> = OnceLock::new();
    MODEL.get_or_init(|| {
        let path = scratch("model").join("hs.dbn");
        let p = path.to_str().unwrap();
        let mut args = vec![
            "train",
            "--model",
            "hs",
            "--simulate",
            "6",
            "--held-out",
            "8",
        ];
        args.extend_from_slice(&QUICK);
        args.extend_from_slice(&["--out", p]);
        let out = run("models", &args);
        assert!(out.status.success(), "{}", stderr(&out));
        path
    })
}

fn run(name: &str, args: &[&str]) -> Output {
    Command::new(binary(name))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn the_unit_files_prevent_restarts_exactly_for_the_codes_the_table_says() {
    let expected = Exit::restart_prevent_list();
    for unit in [
        "sabir-plant",
        "sabir-controller",
        "sabir-monitor",
        "sabir-bridge",
        "sabir-zenoh-router",
    ] {
        let text = std::fs::read_to_string(repo().join("systemd").join(format!("{unit}.service")))
            .unwrap();
        let line = text
            .lines()
            .find_map(|l| l.strip_prefix("RestartPreventExitStatus="))
            .unwrap_or_else(|| panic!("{unit}: no RestartPreventExitStatus"));
        assert_eq!(line.trim(), expected, "{unit}");
    }
}

#[test]
fn the_readme_states_the_whole_exit_code_table() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    for e in Exit::ALL {
        let row = format!("| {} | {} |", e.code(), e.meaning());
        assert!(readme.contains(&row), "README lacks the row `{row}`");
    }
}

#[test]
fn every_binary_lists_its_exit_codes_and_exits_1_on_a_bad_command_line() {
    for name in BINARIES {
        let help = run(name, &["--help"]);
        assert_eq!(help.status.code(), Some(0), "{name} --help");
        let text = String::from_utf8_lossy(&help.stdout);
        assert!(text.contains("Exit codes:"), "{name} --help: {text}");
        assert!(
            text.contains(" 1  bad command line"),
            "{name} --help: {text}"
        );
        for args in [&["--no-such-flag"][..], &["run", "--no-such-flag"], &[]] {
            let out = run(name, args);
            assert_eq!(
                out.status.code(),
                Some(Exit::BadCommandLine.code()),
                "{name} {args:?}: {}",
                stderr(&out)
            );
        }
    }
}

/// Runs `name args` with its standard output a pipe whose reading end is already closed.
fn into_closed_pipe(name: &str, args: &[&str]) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let child = Command::new(binary(name))
        .args(args)
        .stdin(Stdio::null())
        .stdout(writer)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn command_output_into_a_closed_pipe_never_panics() {
    let model = model().to_str().unwrap().to_owned();
    let mut cases: Vec<(&str, Vec<&str>)> = Vec::new();
    for name in BINARIES {
        cases.push((name, vec!["--help"]));
        cases.push((name, vec!["--version"]));
        cases.push((name, vec!["print-config"]));
    }
    cases.push(("models", vec!["inspect", &model]));
    cases.push(("models", vec!["inspect", "--json", &model]));
    cases.push((
        "monitor",
        vec!["watch", "--prefix", "closedpipe", "--max-seconds", "0.2"],
    ));
    for (name, args) in &cases {
        let out = into_closed_pipe(name, args);
        let err = stderr(&out);
        assert!(!err.contains("panicked"), "{name} {args:?} panicked: {err}");
        let code = out.status.code();
        assert!(
            code.is_some_and(|c| Exit::ALL.iter().any(|e| e.code() == c)),
            "{name} {args:?}: exit {code:?} is not in the table: {err}"
        );
        assert_eq!(code, Some(0), "{name} {args:?}: {err}");
    }
}

/// Runs `name args` and requires exit code `expected` with `mentions` in its error message.
fn refused(name: &str, args: &[&str], expected: Exit, mentions: &str) {
    let out = run(name, args);
    let err = stderr(&out);
    assert_eq!(
        out.status.code(),
        Some(expected.code()),
        "{name} {args:?}: {err}"
    );
    assert!(
        err.contains(mentions),
        "{name} {args:?} should say `{mentions}`: {err}"
    );
}

#[test]
fn a_monitor_that_could_not_raise_an_alarm_refuses_to_start() {
    let model = model().to_str().unwrap().to_owned();
    let dir = scratch("arming");
    let config = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_owned()
    };
    let monitor_with = |file: &str, expected, mentions: &str| {
        let args = ["run", "--model", &model, "--config", file];
        refused("monitor", &args, expected, mentions);
    };
    // A non-finite threshold on the command line: refused like the same value in the file.
    for bad in ["NaN", "inf", "-inf"] {
        let flag = format!("--threshold={bad}");
        refused(
            "monitor",
            &["run", "--model", &model, &flag],
            Exit::BadConfig,
            "monitor.threshold",
        );
        let file = config(
            "threshold.toml",
            &format!("[monitor]\nthreshold = {}\n", bad.to_lowercase()),
        );
        monitor_with(&file, Exit::BadConfig, "monitor.threshold");
    }
    // Another smoothing window than the model was calibrated with; another tick period.
    let file = config("window.toml", "[monitor]\nwindow = 40\n");
    monitor_with(&file, Exit::BadModel, "window of 50");
    let file = config("period.toml", "[clock]\nperiod-us = 1000\n");
    monitor_with(&file, Exit::BadModel, "500 us per tick");
    // No held-out runs: training refuses to write a model it cannot calibrate...
    let uncalibrated = dir.join("uncalibrated.dbn");
    let u = uncalibrated.to_str().unwrap();
    let mut train = vec![
        "train",
        "--model",
        "hs",
        "--simulate",
        "3",
        "--held-out",
        "0",
        "--out",
        u,
    ];
    train.extend_from_slice(&QUICK);
    refused("models", &train, Exit::TrainingFailed, "--uncalibrated");
    assert!(!uncalibrated.exists(), "nothing is written");
    // ...unless asked, and the monitor refuses that model, even with a finite threshold.
    train.push("--uncalibrated");
    let out = run("models", &train);
    assert!(out.status.success(), "{}", stderr(&out));
    refused(
        "monitor",
        &["run", "--model", u],
        Exit::BadModel,
        "not calibrated",
    );
    refused(
        "monitor",
        &["run", "--model", u, "--threshold=-500"],
        Exit::BadModel,
        "not calibrated",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn absurd_physical_parameters_are_refused_with_the_configuration_code() {
    let dir = scratch("absurd");
    for (section, key) in [
        ("plant.drive", "torque-constant-nm-per-a"),
        ("plant.geometry", "needle-length-mm"),
        ("plant.drive", "rotor-damping-nm-s"),
        ("monitor", "recorder-seconds"),
    ] {
        let file = dir.join("absurd.toml");
        std::fs::write(&file, format!("[{section}]\n{key} = 1e300\n")).unwrap();
        let f = file.to_str().unwrap();
        let out_path = dir.join("dataset");
        let out_dir = out_path.to_str().unwrap();
        for (name, args) in [
            (
                "models",
                vec!["generate", "--config", f, "--out", out_dir, "--normal", "1"],
            ),
            ("sim-plant", vec!["print-config", "--config", f]),
            ("monitor", vec!["print-config", "--config", f]),
        ] {
            let out = run(name, &args);
            let err = stderr(&out);
            assert!(!err.contains("panicked"), "{name}: {err}");
            assert_eq!(
                out.status.code(),
                Some(Exit::BadConfig.code()),
                "{name}: {err}"
            );
            assert!(err.contains(&format!("{section}.{key}")), "{name}: {err}");
        }
    }
    assert!(
        !dir.join("dataset").exists(),
        "nothing generated from a refused configuration"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

//! The `models` command as a user runs it: train a small model, inspect it (text and JSON), and
//! refuse a corrupt file with its own exit code.

use std::process::Command;

fn models() -> Command {
    Command::new(env!("CARGO_BIN_EXE_models"))
}

#[test]
fn train_inspect_and_refuse_a_corrupt_file() {
    let dir = std::env::temp_dir().join(format!("models-cli-{}", std::process::id()));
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

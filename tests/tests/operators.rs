//! Who may command the delegator, with real processes: the plant and the controller run in a
//! private iceoryx2 root (`ipc.root-path`), operators talk to the controller's operator socket,
//! and the controller reads each requester's user and groups from the kernel. Users outside the
//! operator group may read the status only; the shared-memory control service, which cannot tell
//! who sends, answers status requests only.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use sabir_e2e::{Daemon, binary, unique_prefix};
use sabir_protocol::ipc::{self, IpcSettings};
use sabir_protocol::*;

/// The unprivileged user and the group the test makes its operators (both exist on Debian).
const NOBODY: u32 = 65534;
const OPERATOR_GROUP: &str = "users";
const OPERATOR_GID: u32 = 100;

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// `controller <args>` as user nobody, with `groups` as its supplementary groups, from a copy
/// of the binary that user may execute (the build tree may sit in a directory it cannot enter).
fn controller_as_nobody(copy: &Path, groups: &str, args: &[&str]) -> Output {
    let mut command = Command::new("setpriv");
    command.args([&format!("--reuid={NOBODY}"), &format!("--regid={NOBODY}")]);
    if groups.is_empty() {
        command.arg("--clear-groups");
    } else {
        command.arg(format!("--groups={groups}"));
    }
    command.arg(copy).args(args).output().expect("setpriv runs")
}

fn text(out: &Output) -> String {
    format!(
        "exit {:?}\nstdout: {}\nstderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn anyone_may_read_the_status_only_the_operator_group_may_command() {
    let prefix = unique_prefix("operators");
    let scratch = sabir_e2e::Scratch::new(&prefix);
    let key = scratch.key.clone();
    let root = scratch.dir.join("iceoryx2");
    let socket = std::env::temp_dir().join(format!("{prefix}.sock"));
    let config = scratch.dir.join("rig.toml");
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\nroot-path = \"{}\"\n\
             [security]\nkey-file = \"{}\"\noperator-socket = \"{}\"\noperator-group = \"{OPERATOR_GROUP}\"\n",
            root.display(),
            key.display(),
            socket.display()
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap();
    let _plant = Daemon::start("sim-plant", &["run", "--clock", "lockstep", "--config", c]);
    let _controller = Daemon::start("controller", &["run", "--no-deadman", "--config", c]);
    let ctl = |args: &[&str]| sabir_e2e::controller_cli(&config, args);
    let started = Instant::now();
    while !ctl(&["status", "--timeout-ms", "300"]).status.success() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the controller never answered on its operator socket"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // The controller starts halted, holding what it measured, until an operator says.
    sabir_e2e::acknowledge_start(&config);
    assert!(
        root.join("services").is_dir(),
        "iceoryx2 keeps its service files under ipc.root-path"
    );

    // The shared-memory control service (same root) answers status, refuses commands.
    let settings = IpcSettings {
        root_path: Some(root.clone()),
        ..IpcSettings::default()
    };
    {
        let node = ipc::create_node_with("e2e-operators", &settings).unwrap();
        let client =
            ipc::open_control_service(&node, &ServicePrefix::new(&prefix).unwrap(), &settings)
                .unwrap()
                .client_builder()
                .create()
                .unwrap();
        let ask = |command: ControlCommand| {
            let pending = client
                .send_copy(ControlRequest {
                    header: MessageHeader::new(PayloadKind::ControlRequest, 0, 0, 1),
                    request_id: command as u64,
                    command: command as u32,
                    decision: 0,
                    params: [0.0; 8],
                })
                .unwrap();
            let started = Instant::now();
            loop {
                if let Some(reply) = pending.receive().unwrap() {
                    return *reply;
                }
                assert!(started.elapsed() < Duration::from_secs(5), "no reply");
                std::thread::sleep(Duration::from_millis(1));
            }
        };
        assert_eq!(ask(ControlCommand::Status).accepted, 1);
        let home = ask(ControlCommand::Home);
        assert_eq!(home.accepted, 0, "a command over shared memory is refused");
        assert!(
            home.message().contains("status requests only"),
            "{}",
            home.message()
        );
    }

    if !is_root() {
        eprintln!(
            "not root: the requests of another user (setpriv to uid {NOBODY}) are not tried; the policy's unit tests cover them"
        );
        return;
    }
    let copy = scratch.dir.join("controller");
    std::fs::copy(binary("controller"), &copy).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&scratch.dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    let target = [
        "--prefix",
        prefix.as_str(),
        "--operator-socket",
        socket.to_str().unwrap(),
    ];
    let with = |args: &[&str]| -> Vec<String> {
        args.iter()
            .chain(target.iter())
            .map(|s| s.to_string())
            .collect()
    };
    let run = |groups: &str, args: &[&str]| {
        let args = with(args);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        controller_as_nobody(&copy, groups, &args)
    };

    // Not an operator: status yes, commands no, with a reason that names the group.
    let status = run("", &["status"]);
    assert!(status.status.success(), "{}", text(&status));
    assert!(
        String::from_utf8_lossy(&status.stdout).contains("state idle"),
        "{}",
        text(&status)
    );
    for command in [
        vec!["task", "home"],
        vec!["ack", "--abort"],
        vec!["ack", "--accept-monitor"],
        vec!["task", "move", "--pose", "165", "30", "10", "0", "0"],
    ] {
        let out = run("", &command);
        assert_eq!(out.status.code(), Some(7), "{command:?}: {}", text(&out));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(&format!("user {NOBODY}"))
                && stderr.contains("may only read the status")
                && stderr.contains(&format!("`{OPERATOR_GROUP}`")),
            "{command:?}: {}",
            text(&out)
        );
    }
    let idle = ctl(&["status"]);
    assert!(
        String::from_utf8_lossy(&idle.stdout).contains("tasks done 0"),
        "nothing ran: {}",
        text(&idle)
    );

    // In the operator group (a supplementary group, as a login gives it): the command runs.
    let home = run(&OPERATOR_GID.to_string(), &["task", "home", "--wait"]);
    assert!(home.status.success(), "{}", text(&home));
    assert!(
        String::from_utf8_lossy(&home.stdout).contains("done"),
        "{}",
        text(&home)
    );
    let done = ctl(&["status"]);
    assert!(
        String::from_utf8_lossy(&done.stdout).contains("tasks done 1"),
        "{}",
        text(&done)
    );

    // Another user holds eight silent connections (more than the controller reads at once):
    // they share one slot, so an operator's stop is still taken, long before they time out.
    let mut hog = Command::new("setpriv")
        .args([
            &format!("--reuid={NOBODY}"),
            &format!("--regid={NOBODY}"),
            "--clear-groups",
            // Debian's own Python: a user's (pyenv's) is not readable by uid 65534.
            "/usr/bin/python3",
            "-c",
            "import socket, sys, time; \
             s = [socket.socket(socket.AF_UNIX) for _ in range(8)]; \
             [c.connect(sys.argv[1]) for c in s]; \
             print('held', flush=True); time.sleep(10)",
            socket.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("/usr/bin/python3 runs as another user");
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(hog.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    assert_eq!(line.trim(), "held", "the other user's connections are open");
    std::thread::sleep(Duration::from_millis(50));
    let asked = Instant::now();
    let stop = ctl(&["stop"]);
    let took = asked.elapsed();
    let _ = hog.kill();
    let _ = hog.wait();
    assert!(stop.status.success(), "{}", text(&stop));
    println!(
        "stop answered {} ms after it was sent, beside 8 silent connections",
        took.as_millis()
    );
    let halted = ctl(&["status"]);
    assert!(
        String::from_utf8_lossy(&halted.stdout).contains("HALTED"),
        "{}",
        text(&halted)
    );
    // The silent connections hold for a second (the request timeout): a stop that had to wait
    // for them would take that long.
    assert!(took < Duration::from_millis(500), "{} ms", took.as_millis());
}

#[test]
fn a_controller_refuses_a_socket_path_that_is_in_the_way() {
    let prefix = unique_prefix("socket-in-way");
    let scratch = sabir_e2e::Scratch::new(&prefix);
    let key = scratch.key.clone();
    let socket = scratch.dir.join("control.sock");
    std::fs::write(&socket, b"an operator's file").unwrap();
    let config = scratch.dir.join("rig.toml");
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\n[security]\nkey-file = \"{}\"\noperator-socket = \"{}\"\n",
            key.display(),
            socket.display()
        ),
    )
    .unwrap();
    let out = Command::new(binary("controller"))
        .args(["run", "--no-deadman", "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("is in the way of the operator socket"),
        "{}",
        text(&out)
    );
    assert_eq!(std::fs::read(&socket).unwrap(), b"an operator's file");

    // An unknown operator group is a configuration error, named.
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\n[security]\nkey-file = \"{}\"\noperator-group = \"no-such-group-here\"\n",
            key.display()
        ),
    )
    .unwrap();
    let out = Command::new(binary("controller"))
        .args(["run", "--no-deadman", "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no group named `no-such-group-here`"),
        "{}",
        text(&out)
    );
}

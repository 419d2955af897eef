//! Command-line interface of `controller`, and the mapping of failures to exit codes.
//!
//! Exit codes: the one table of `sabir_protocol::exit` (the delegator's refusal 7, no answer 8, a
//! waited-for task halted 9).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Args, Parser, Subcommand, ValueEnum};
use sabir_config::LoadedConfig;
use sabir_protocol::exit::Exit;
use sabir_protocol::runtime::{StopFlag, exit_with, init_logging, parse_command_line};
use sabir_protocol::{AckDecision, ControlCommand, ControlReply, MotionKind};

use super::DaemonError;
use super::client::{ControlClient, describe};
use super::run::run;
use sabir_daemon_kit::ConfigArgs;

/// The SABiR controller: robot proxy, two-layer motion control and the task delegator, as one
/// process over iceoryx2; and the operator's commands to it.
#[derive(Debug, Parser)]
#[command(name = "controller", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the controller: answer `<prefix>/plant/hardware` with `<prefix>/controller/command`,
    /// publish software samples and planned motions, obey alarms and the monitor's heartbeat.
    Run(RunArgs),
    /// Print the effective configuration and exit.
    PrintConfig(ConfigArgs),
    /// Submit a task to the running delegator.
    Task(TaskArgs),
    /// Print the delegator's state.
    Status(ClientArgs),
    /// Halt motion now (an operator stop), latched until acknowledged like an alarm halt.
    Stop(ClientArgs),
    /// Acknowledge a halt and decide what happens next.
    Ack(AckArgs),
    /// FAULT INJECTION: perturb the approach path so the tip sweeps over the tissue surface.
    InjectSweep(SweepArgs),
}

#[derive(Debug, Args)]
struct RunArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Turn the dead-man off (motion without a monitor), overriding `controller.safety.deadman`.
    #[arg(long)]
    no_deadman: bool,
    /// FAULT INJECTION: remove the delegator's workspace check.
    #[arg(long)]
    fault_skip_workspace_check: bool,
    /// FAULT INJECTION: accept `inject-sweep` from operators, overriding
    /// `controller.fault-injection.sweep` (off by default: the request is refused).
    #[arg(long)]
    fault_allow_sweep: bool,
    /// The key file that authenticates the monitor's heartbeat and alarms, overriding
    /// `security.key-file`.
    #[arg(long, value_name = "FILE")]
    key_file: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct ClientArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// The controller's operator socket, overriding `security.operator-socket`.
    #[arg(long, value_name = "PATH")]
    operator_socket: Option<PathBuf>,
    /// How long to wait for the controller's answer.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

#[derive(Debug, Args)]
struct TaskArgs {
    #[command(subcommand)]
    task: TaskKind,
}

#[derive(Debug, Subcommand)]
enum TaskKind {
    /// Insert the needle: ready point, align, approach, insert, hold, retract, return home.
    Insert {
        #[command(flatten)]
        client: ClientArgs,
        /// Entry point on the tissue surface, mm.
        #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
        entry: Vec<f64>,
        /// Needle axis yaw, rad.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        yaw: f64,
        /// Needle axis pitch, rad.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        pitch: f64,
        /// Depth past the entry point, mm.
        #[arg(long)]
        depth: f64,
        /// Follow the task's progress until it ends.
        #[arg(long)]
        wait: bool,
    },
    /// Move the tip to a pose.
    Move {
        #[command(flatten)]
        client: ClientArgs,
        /// Tip position (mm) and axis yaw and pitch (rad).
        #[arg(long, num_args = 5, value_names = ["X", "Y", "Z", "YAW", "PITCH"], allow_negative_numbers = true)]
        pose: Vec<f64>,
        /// Follow the task's progress until it ends.
        #[arg(long)]
        wait: bool,
    },
    /// Return home.
    Home {
        #[command(flatten)]
        client: ClientArgs,
        /// Follow the task's progress until it ends.
        #[arg(long)]
        wait: bool,
    },
}

#[derive(Debug, Args)]
#[group(required = true, multiple = false, id = "decision")]
struct Decision {
    /// Continue the task from where it stopped.
    #[arg(long)]
    resume: bool,
    /// Retract along the needle axis to the ready point, then stop.
    #[arg(long)]
    retract: bool,
    /// Drop the task and hold position.
    #[arg(long)]
    abort: bool,
    /// Trust the monitor that publishes now, after the one the controller started with was
    /// restarted (`controller status` says when one waits). Not a halt acknowledgement.
    #[arg(long)]
    accept_monitor: bool,
}

#[derive(Debug, Args)]
struct AckArgs {
    #[command(flatten)]
    client: ClientArgs,
    #[command(flatten)]
    decision: Decision,
}

#[derive(Debug, Args)]
struct SweepArgs {
    #[command(flatten)]
    client: ClientArgs,
    /// First tick of the perturbation (default: the next tick).
    #[arg(long, conflicts_with = "into")]
    onset_tick: Option<u64>,
    /// Arm it for the next basic motion of this kind instead: it starts `--at-progress` of the
    /// way through that motion whenever it begins (it stays armed across tasks until one does),
    /// so a fault lands in its phase however long this request takes to arrive.
    #[arg(long, value_enum)]
    into: Option<MotionArg>,
    /// With `--into`: how far through the motion it starts, 0 (its first tick) to below 1.
    #[arg(long, default_value_t = 0.0, requires = "into")]
    at_progress: f64,
    /// Length in ticks (default 1200; a `--drift` without it, injected during an approach, is
    /// aimed at the paper's graze: 0.5 mm past the surface and 3 mm sideways by the approach's
    /// end).
    #[arg(long)]
    duration_ticks: Option<u64>,
    /// Peak displacement along the needle axis, mm (default 8).
    #[arg(long)]
    overshoot_mm: Option<f64>,
    /// Peak sideways displacement, mm (default 3).
    #[arg(long)]
    lateral_mm: Option<f64>,
    /// A drift instead of a bump: the displacement ramps from 0 to its peak over the duration
    /// and then holds (a drift term in the Cartesian loop: the tip strays steadily from its
    /// planned path; the paper's sweep, with a precursor).
    #[arg(long)]
    drift: bool,
    /// Direction of the sideways displacement about the needle axis, rad (0: horizontal).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    lateral_angle_rad: f64,
}

/// A basic motion's kind, as `inject-sweep --into` names it.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum MotionArg {
    Ready,
    Align,
    Approach,
    Insert,
    Hold,
    Retract,
    Home,
    Move,
}

impl From<MotionArg> for MotionKind {
    fn from(m: MotionArg) -> Self {
        match m {
            MotionArg::Ready => Self::Ready,
            MotionArg::Align => Self::Align,
            MotionArg::Approach => Self::Approach,
            MotionArg::Insert => Self::Insert,
            MotionArg::Hold => Self::Hold,
            MotionArg::Retract => Self::Retract,
            MotionArg::Home => Self::Home,
            MotionArg::Move => Self::Move,
        }
    }
}

fn load(args: &ConfigArgs) -> Result<LoadedConfig, DaemonError> {
    Ok(sabir_config::load_with_prefix(
        args.config.as_deref(),
        args.prefix.as_deref(),
    )?)
}

fn send(
    args: &ClientArgs,
    command: ControlCommand,
    decision: u32,
    params: [f64; 8],
) -> Result<(ControlClient, ControlReply), DaemonError> {
    let mut loaded = load(&args.config)?;
    if let Some(socket) = &args.operator_socket {
        loaded.config.security.operator_socket = socket.clone();
    }
    let client = ControlClient::connect(&loaded.config)?;
    let reply = client.request(
        command,
        decision,
        params,
        Duration::from_millis(args.timeout_ms),
    )?;
    if reply.accepted == 0 {
        return Err(DaemonError::refused(reply.message()));
    }
    Ok((client, reply))
}

/// Follows a task's progress, printing each change of motion, until it completes or halts.
fn follow(
    client: &ControlClient,
    first: &ControlReply,
    timeout: Duration,
) -> Result<(), DaemonError> {
    let done_before = first.completed_tasks;
    let mut last = (u32::MAX, u32::MAX);
    let started = Instant::now();
    loop {
        let r = client.request(ControlCommand::Status, 0, [0.0; 8], timeout)?;
        if (r.state, r.phase) != last {
            sabir_protocol::outln!("{}", describe(&r));
            last = (r.state, r.phase);
        }
        if r.state == 2 {
            return Err(DaemonError::Halted(r.message().to_owned()));
        }
        if r.state == 0 && r.completed_tasks > done_before {
            sabir_protocol::outln!("task {} done", first.task_id);
            return Ok(());
        }
        if r.state == 0
            && started.elapsed() > Duration::from_secs(2)
            && r.completed_tasks == done_before
        {
            return Err(DaemonError::refused("the task ended without completing"));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn params(values: &[f64]) -> [f64; 8] {
    let mut p = [0.0; 8];
    p[..values.len()].copy_from_slice(values);
    p
}

fn execute(cli: Cli) -> Result<(), DaemonError> {
    match cli.command {
        Command::PrintConfig(args) => {
            sabir_protocol::out!("{}", load(&args)?.effective_toml());
            Ok(())
        }
        Command::Run(args) => {
            let loaded = sabir_config::load_with_overrides(args.config.config.as_deref(), |raw| {
                if let Some(prefix) = &args.config.prefix {
                    raw.ipc.prefix = prefix.clone();
                }
                if args.no_deadman {
                    raw.controller.safety.deadman = false;
                }
                if args.fault_skip_workspace_check {
                    raw.controller.fault_injection.skip_workspace_check = true;
                }
                if args.fault_allow_sweep {
                    raw.controller.fault_injection.sweep = true;
                }
                if let Some(key) = &args.key_file {
                    raw.security.key_file = key.display().to_string();
                }
            })?;
            let config = loaded.config;
            let stop = StopFlag::from_signals();
            run(&config, &stop)?;
            Ok(())
        }
        Command::Status(args) => {
            let (_, r) = send(&args, ControlCommand::Status, 0, [0.0; 8])?;
            sabir_protocol::outln!("{}", describe(&r));
            Ok(())
        }
        Command::Stop(args) => {
            let (_, r) = send(&args, ControlCommand::Stop, 0, [0.0; 8])?;
            sabir_protocol::outln!("{}", r.message());
            Ok(())
        }
        Command::Ack(args) => {
            let d = &args.decision;
            let decision = if d.resume {
                AckDecision::Resume
            } else if d.retract {
                AckDecision::Retract
            } else if d.accept_monitor {
                AckDecision::AcceptMonitor
            } else {
                AckDecision::Abort
            };
            let (_, r) = send(
                &args.client,
                ControlCommand::Acknowledge,
                decision as u32,
                [0.0; 8],
            )?;
            sabir_protocol::outln!("{}", r.message());
            Ok(())
        }
        Command::InjectSweep(args) => {
            let p = [
                args.onset_tick.map_or(-1.0, |t| t as f64),
                args.duration_ticks.map_or(0.0, |t| t as f64),
                args.overshoot_mm.unwrap_or(0.0),
                args.lateral_mm.unwrap_or(0.0),
                f64::from(u8::from(args.drift)),
                args.lateral_angle_rad,
                args.into
                    .map_or(0.0, |m| f64::from(MotionKind::from(m) as u32)),
                args.at_progress,
            ];
            let (_, r) = send(&args.client, ControlCommand::InjectSweep, 0, p)?;
            sabir_protocol::outln!("{}", r.message());
            Ok(())
        }
        Command::Task(t) => {
            let (client_args, command, p, wait) = match &t.task {
                TaskKind::Insert {
                    client,
                    entry,
                    yaw,
                    pitch,
                    depth,
                    wait,
                } => (
                    client,
                    ControlCommand::Insert,
                    params(&[entry[0], entry[1], entry[2], *yaw, *pitch, *depth]),
                    *wait,
                ),
                TaskKind::Move { client, pose, wait } => {
                    (client, ControlCommand::Move, params(pose), *wait)
                }
                TaskKind::Home { client, wait } => (client, ControlCommand::Home, [0.0; 8], *wait),
            };
            let (client, reply) = send(client_args, command, 0, p)?;
            sabir_protocol::outln!("{}", reply.message());
            if wait {
                follow(
                    &client,
                    &reply,
                    Duration::from_millis(client_args.timeout_ms),
                )?;
            }
            Ok(())
        }
    }
}

/// Parses the command line (exit 1 when it is bad), runs the command, and maps a failure to its
/// exit code.
pub fn main() -> ExitCode {
    let cli: Cli = match parse_command_line(&EXIT_CODES) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    init_logging();
    exit_with("controller", execute(cli), DaemonError::exit_code)
}

/// The rows of the exit-code table this binary uses (listed under `--help`).
pub const EXIT_CODES: [Exit; 9] = [
    Exit::Success,
    Exit::BadCommandLine,
    Exit::BadConfig,
    Exit::IpcSetup,
    Exit::RoleTaken,
    Exit::IpcRuntime,
    Exit::Refused,
    Exit::NoAnswer,
    Exit::Halted,
];

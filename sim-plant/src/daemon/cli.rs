//! Command-line interface of `sim-plant`, and the mapping of failures to exit codes.
//!
//! Exit codes: the one table of `sabir_protocol::exit` (1 bad command line, 2 bad configuration,
//! 4 iceoryx2 set-up failed, 5 another sim-plant already runs on this prefix, 6 IPC failed while
//! running, 7 a fault request was refused, 8 no plant answered a fault request).

use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand, ValueEnum};
use sabir_config::LoadedConfig;
use sabir_protocol::exit::Exit;
use sabir_protocol::runtime::{StopFlag, exit_with, init_logging, parse_command_line};
use sabir_protocol::{FaultKind, ONSET_NEXT_TICK};

use super::DaemonError;
use super::contact;
use super::inject::{FaultSpec, inject};
use super::run::{RunOptions, run};
use sabir_daemon_kit::ConfigArgs;

/// The simulated SABiR robot as a process: publishes a hardware sample every tick and applies the
/// latest motor command, over iceoryx2.
#[derive(Debug, Parser)]
#[command(name = "sim-plant", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the plant: publish `<prefix>/plant/hardware` and `<prefix>/plant/truth` every tick,
    /// apply `<prefix>/controller/command`, serve fault requests on `<prefix>/plant/fault`.
    Run(RunArgs),
    /// Print the effective configuration (the file with every default filled in) and exit.
    PrintConfig(ConfigArgs),
    /// Inject a fault into the running plant of this prefix, and wait for its answer.
    Inject(InjectArgs),
    /// Follow the running plant's ground truth and report how close the needle tip came to the
    /// tissue surface and whether it touched it (a test rig's witness).
    Contact(ContactArgs),
}

#[derive(Debug, Args)]
struct ContactArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// How long to follow, s.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    seconds: u64,
    /// Stop once this tick has been seen.
    #[arg(long)]
    until_tick: Option<u64>,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ClockArg {
    /// 2 kHz wall clock.
    Realtime,
    /// A tick advances when the command for the previous tick arrived.
    Lockstep,
}

#[derive(Debug, Args)]
struct RunArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Clock, overriding `clock.mode`.
    #[arg(long, value_enum)]
    clock: Option<ClockArg>,
    /// Noise seed, overriding `plant.seed`.
    #[arg(long)]
    seed: Option<u64>,
    /// Stop after this many ticks.
    #[arg(long, value_name = "N")]
    max_ticks: Option<u64>,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum KindArg {
    /// A motor's encoder reading is lost (see --mode).
    Encoder,
    /// A tendon slips on its capstan by --magnitude rad of motor angle.
    TendonSlip,
    /// A motor's amplifier saturates at --magnitude (0..1] of its voltage limit.
    TorqueSaturation,
    /// Extra encoder and current noise on a motor; --magnitude is the encoder noise std in rad.
    NoiseBurst,
    /// The published hardware sample is corrupted, not the plant (see --corruption): a broken
    /// driver or a forged sample. One sample unless --duration-ticks says otherwise.
    CorruptSample,
    /// Remove every active and scheduled fault.
    Clear,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum CorruptionArg {
    /// NaN in --motor's joint position.
    Nan,
    /// The tick moved --magnitude ticks ahead (default 1,000,000).
    TickAhead,
    /// The tick moved --magnitude ticks back (default 500).
    TickBehind,
    /// Another protocol version in the header.
    ForeignVersion,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum EncoderModeArg {
    /// The reading freezes at its last good value.
    Freeze,
    /// The count register resets: the reading jumps to the home angle.
    Zero,
}

#[derive(Debug, Args)]
struct InjectArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Fault kind.
    #[arg(long, value_enum)]
    kind: KindArg,
    /// Motor index, 0 to 4 (front 1, front 2, rear 1, rear 2, tilt).
    #[arg(long, default_value_t = 0)]
    motor: u32,
    /// Encoder failure mode.
    #[arg(long, value_enum, default_value_t = EncoderModeArg::Freeze)]
    mode: EncoderModeArg,
    /// What a corrupt-sample fault does to the published sample.
    #[arg(long, value_enum, default_value_t = CorruptionArg::Nan)]
    corruption: CorruptionArg,
    /// Kind-specific magnitude (defaults: slip 0.5 rad; saturation 0.005 of the limit, since an
    /// insertion commands well under 1 V of the 24 V limit; noise 0.002 rad).
    #[arg(long)]
    magnitude: Option<f64>,
    /// Tick at which the fault starts (default: the next tick).
    #[arg(long)]
    onset_tick: Option<u64>,
    /// Duration in ticks (0: until cleared; default 1 for corrupt-sample, else 0).
    #[arg(long)]
    duration_ticks: Option<u64>,
    /// How long to wait for the plant's answer.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

fn load(
    args: &ConfigArgs,
    clock: Option<ClockArg>,
    seed: Option<u64>,
) -> Result<LoadedConfig, DaemonError> {
    let loaded = sabir_config::load_or_default(args.config.as_deref())?;
    if args.prefix.is_none() && clock.is_none() && seed.is_none() {
        return Ok(loaded);
    }
    let mut raw = loaded.raw;
    if let Some(prefix) = &args.prefix {
        raw.ipc.prefix = prefix.clone();
    }
    if let Some(clock) = clock {
        raw.clock.mode = match clock {
            ClockArg::Realtime => "realtime".into(),
            ClockArg::Lockstep => "lockstep".into(),
        };
    }
    if let Some(seed) = seed {
        raw.plant.seed = seed;
    }
    Ok(sabir_config::validate_raw(raw, &loaded.origin)?)
}

fn execute(cli: Cli) -> Result<(), DaemonError> {
    match cli.command {
        Command::PrintConfig(args) => {
            let loaded = load(&args, None, None)?;
            sabir_protocol::out!("{}", loaded.effective_toml());
            Ok(())
        }
        Command::Run(args) => {
            let loaded = load(&args.config, args.clock, args.seed)?;
            let stop = StopFlag::from_signals();
            let options = RunOptions {
                clock: loaded.config.clock.mode,
                max_ticks: args.max_ticks,
            };
            run(&loaded.config, &options, &stop)?;
            Ok(())
        }
        Command::Contact(args) => {
            let loaded = load(&args.config, None, None)?;
            let r = contact::follow(
                &loaded.config,
                Duration::from_secs(args.seconds),
                args.until_tick,
            )?;
            sabir_protocol::outln!(
                "truth samples {}, last tick {}, closest tip-to-surface distance {:.2} mm, {}",
                r.samples,
                r.last_tick,
                r.closest_mm,
                match (r.first_touch_tick, r.first_touch_tip) {
                    (Some(t), Some(p)) => format!(
                        "touched the tissue at tick {t} at ({:.2}, {:.2}, {:.2}) mm",
                        p[0], p[1], p[2]
                    ),
                    _ => "never touched the tissue".into(),
                }
            );
            Ok(())
        }
        Command::Inject(args) => {
            let loaded = load(&args.config, None, None)?;
            let (kind, default_magnitude) = match args.kind {
                KindArg::Encoder => (FaultKind::EncoderFailure, 0.0),
                KindArg::TendonSlip => (FaultKind::TendonSlip, 0.5),
                KindArg::TorqueSaturation => (FaultKind::TorqueSaturation, 0.005),
                KindArg::NoiseBurst => (FaultKind::NoiseBurst, 0.002),
                KindArg::CorruptSample => match args.corruption {
                    CorruptionArg::TickAhead => (FaultKind::CorruptSample, 1e6),
                    CorruptionArg::TickBehind => (FaultKind::CorruptSample, 500.0),
                    CorruptionArg::Nan | CorruptionArg::ForeignVersion => {
                        (FaultKind::CorruptSample, 0.0)
                    }
                },
                KindArg::Clear => (FaultKind::ClearAll, 0.0),
            };
            let mode = match (args.kind, args.corruption, args.mode) {
                (KindArg::CorruptSample, CorruptionArg::Nan, _) => 0,
                (KindArg::CorruptSample, CorruptionArg::TickAhead, _) => 1,
                (KindArg::CorruptSample, CorruptionArg::TickBehind, _) => 2,
                (KindArg::CorruptSample, CorruptionArg::ForeignVersion, _) => 3,
                (_, _, EncoderModeArg::Freeze) => 0,
                (_, _, EncoderModeArg::Zero) => 1,
            };
            let default_duration = u64::from(matches!(args.kind, KindArg::CorruptSample));
            let spec = FaultSpec {
                kind,
                motor: args.motor,
                mode,
                magnitude: args.magnitude.unwrap_or(default_magnitude),
                onset_tick: args.onset_tick.unwrap_or(ONSET_NEXT_TICK),
                duration_ticks: args.duration_ticks.unwrap_or(default_duration),
            };
            let reply = inject(
                &loaded.config,
                &spec,
                Duration::from_millis(args.timeout_ms),
            )?;
            sabir_protocol::outln!("fault accepted: starts at tick {}", reply.onset_tick);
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
    exit_with("sim-plant", execute(cli), DaemonError::exit_code)
}

/// The rows of the exit-code table this binary uses (listed under `--help`).
pub const EXIT_CODES: [Exit; 8] = [
    Exit::Success,
    Exit::BadCommandLine,
    Exit::BadConfig,
    Exit::IpcSetup,
    Exit::RoleTaken,
    Exit::IpcRuntime,
    Exit::Refused,
    Exit::NoAnswer,
];

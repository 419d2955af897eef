//! The fault campaign (`sabir-campaign`): a fault campaign against the three release daemons in real time. Each case
//! runs on a fresh rig (its own prefix) during an insert task: processes SIGKILLed or stalled at
//! a random moment (and restarted), every fault kind injected, corrupt inputs published on the
//! topics, and a malformed model file and a bad configuration given at start. For each case it
//! reports what was detected (alarm kind), how fast, whether motion halted, and whether the rig
//! recovered; at the end it checks that every incident file written is whole.
//!
//! `cargo build --release --workspace && target/release/sabir-campaign [--seed S] [--only CASE]
//! [--repeat N]`: `--only` runs one case (its name as the table prints it without the group:
//! `saturation`, `kill-plant`, `nan`, `malformed-model`, ...), `--repeat` each case N times
//! (each on a fresh rig, at its own random moment). `--failure-modes` runs the failure-mode
//! table instead (`failure_modes.rs`: each process under each fault in each phase, judged by
//! the plant's ground truth); `--process`, `--fault` and `--phase` choose its cells.

mod cases;
mod failure_modes;
mod rig;

pub use failure_modes::Selection;

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::{
    ControlProbe, Daemon, TOOL_BUFFER, calibrated_threshold, security_toml, subscribe, train_model,
    unique_prefix,
};
use rig::Rig;
use sabir_protocol::ipc;
use sabir_protocol::*;

/// What one case found.
struct Outcome {
    case: String,
    /// What raised the alarm (or why nothing did).
    detected: String,
    /// A remark printed under the table.
    note: Option<String>,
    delay_ms: Option<f64>,
    halted: Option<bool>,
    recovered: Option<bool>,
    ok: bool,
}

/// The campaign's state across its cases.
struct Campaign {
    dir: PathBuf,
    model: PathBuf,
    threshold: f64,
    rng: u64,
    cases: usize,
}

impl Campaign {
    fn random(&mut self, lo: f64, hi: f64) -> f64 {
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        lo + (hi - lo) * ((self.rng >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// The drives' command watchdog of the rigs (`plant.command-timeout-ms`), ns.
    fn command_timeout_ns(&self) -> u64 {
        sabir_config::load_or_default(None)
            .expect("the default configuration loads")
            .config
            .plant
            .command_timeout_ns
    }

    fn incidents(&self) -> PathBuf {
        self.dir.join("incidents")
    }

    /// A fresh rig whose delegator allows 200 ms without a heartbeat (relaxed for a loaded
    /// machine), its controller run with `controller_args`.
    fn start(&mut self, controller_args: &[&str]) -> Rig {
        self.start_with(controller_args, 200)
    }

    /// [`Campaign::start`] with the delegator's `heartbeat-timeout-ms`.
    fn start_with(&mut self, controller_args: &[&str], heartbeat_ms: u64) -> Rig {
        self.cases += 1;
        let prefix = unique_prefix(&format!("campaign{}", self.cases));
        let config = self.dir.join(format!("{prefix}.toml"));
        let key = self.dir.join(format!("{prefix}.key"));
        let _ = std::fs::remove_file(&key);
        sabir_protocol::auth::StreamKey::generate(&key).unwrap();
        std::fs::write(
            &config,
            format!(
                "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = {TOOL_BUFFER}\n\
                 [monitor]\nstale-input-ms = 100\nincident-dir = \"{}\"\nthreshold = {}\n\
                 [controller.safety]\nheartbeat-timeout-ms = {heartbeat_ms}\n{}",
                self.incidents().display(),
                self.threshold,
                security_toml(&key)
            ),
        )
        .unwrap();
        let c = config.to_str().unwrap().to_owned();
        let monitor = Daemon::start(
            "monitor",
            &[
                "run",
                "--config",
                &c,
                "--model",
                self.model.to_str().unwrap(),
            ],
        );
        let plant = Daemon::start("sim-plant", &["run", "--clock", "realtime", "--config", &c]);
        let mut args = vec!["run", "--config", c.as_str()];
        args.extend_from_slice(controller_args);
        let controller = Daemon::start("controller", &args);
        let probe = ControlProbe::connect(&prefix);
        probe
            .wait_for(Duration::from_secs(30), |r| r.monitor_alive == 1)
            .expect("the rig came up");
        // The controller starts halted, holding what it measured, until an operator says.
        crate::acknowledge_start(&config);
        let node = ipc::create_node("campaign").unwrap();
        let alarms = subscribe::<Alarm>(&node, &prefix, Topic::Alarm);
        let truth = subscribe::<PlantTruth>(&node, &prefix, Topic::Truth);
        Rig {
            prefix,
            config,
            plant: Some(plant),
            controller: Some(controller),
            monitor: Some(monitor),
            probe,
            _node: node,
            alarms,
            truth,
        }
    }
}

/// Every incident file whole, no unfinished ones: (whole, unfinished, damaged).
fn check_incidents(dir: &Path) -> (usize, usize, Vec<String>) {
    let mut whole = 0;
    let mut partial = 0;
    let mut damaged = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        let name = p.display().to_string();
        if name.ends_with(".partial") {
            partial += 1;
        } else if name.ends_with(".mcap") {
            match models::recording::read(&p) {
                Ok(_) => whole += 1,
                Err(err) => damaged.push(format!("{name}: {err}")),
            }
        }
    }
    (whole, partial, damaged)
}

/// Every case, by group, in the order the campaign runs them.
const PROCESS_CASES: [&str; 4] = [
    "kill-plant",
    "stall-plant",
    "kill-controller",
    "kill-monitor",
];
const FAULT_CASES: [&str; 7] = [
    "encoder",
    "encoder-zero",
    "slip",
    "noise",
    "saturation",
    "sweep",
    "oow",
];
const INPUT_CASES: [&str; 3] = ["nan", "reordered", "foreign-version"];
const REFUSAL_CASES: [&str; 4] = [
    "malformed-model",
    "bad-config-monitor",
    "bad-config-controller",
    "bad-config-plant",
];

/// The command's usage line, with every case's name.
pub fn usage() -> String {
    format!(
        "usage: sabir-campaign [--seed S] [--only CASE] [--repeat N] [--failure-modes [--process P] [--fault F] [--phase X]]: a fault campaign against the release daemons; cases: {}; the failure-mode table's processes: plant, controller, monitor, bridge; faults: kill, stop-200ms, stop-3s, restart, hang; phases: idle, approach, insert, retract",
        all_cases().collect::<Vec<_>>().join(", ")
    )
}

/// What the command line asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Options {
    /// The seed of the random moments faults and kills are given at.
    pub seed: u64,
    /// One case only, by its name.
    pub only: Option<String>,
    /// How many times each case runs, each on a fresh rig.
    pub repeat: usize,
    /// Run the failure-mode table (these cells of it) instead of the cases.
    pub failure_modes: Option<Selection>,
}

/// What [`parse_args`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Invocation {
    /// Run the campaign.
    Run(Options),
    /// Print the usage and exit.
    Help,
}

/// Parses the command's arguments (without the program name); an error names the argument.
pub fn parse_args(args: impl IntoIterator<Item = String>) -> Result<Invocation, String> {
    let mut options = Options {
        seed: 7,
        only: None,
        repeat: 1,
        failure_modes: None,
    };
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seed" => {
                options.seed = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or("--seed needs a number")?;
            }
            "--only" => {
                let name = it.next().unwrap_or_default();
                if !all_cases().any(|c| c == name) {
                    return Err(format!("no case named {name:?}"));
                }
                options.only = Some(name);
            }
            "--repeat" => {
                options.repeat = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .filter(|&n| n > 0)
                    .ok_or("--repeat needs a positive number")?;
            }
            "--failure-modes" => {
                options.failure_modes.get_or_insert_default();
            }
            "--process" | "--fault" | "--phase" => {
                let name = it.next().ok_or(format!("{a} needs a name"))?;
                let table = options.failure_modes.get_or_insert_default();
                match a.as_str() {
                    "--process" => table.process = Some(name),
                    "--fault" => table.fault = Some(name),
                    _ => table.phase = Some(name),
                }
            }
            "-h" | "--help" => return Ok(Invocation::Help),
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if let Some(table) = &options.failure_modes {
        table.check()?;
    }
    Ok(Invocation::Run(options))
}

/// Every case's name, in the order the campaign runs them.
fn all_cases() -> impl Iterator<Item = &'static str> {
    PROCESS_CASES
        .iter()
        .chain(&FAULT_CASES)
        .chain(&INPUT_CASES)
        .chain(&REFUSAL_CASES)
        .copied()
}

/// Trains the campaign's model, runs the chosen cases, prints the table and the incident
/// files' check; whether every case and every incident file was ok.
pub fn run(options: &Options) -> bool {
    let dir = std::env::temp_dir().join(format!("sabir-campaign-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("hs.dbn");
    eprintln!("training a model on 16 normal runs (calibrated on 100 more)...");
    train_model("hs", 16, 100, 5, &model);
    let threshold = calibrated_threshold(&model);
    let mut c = Campaign {
        dir,
        model,
        threshold,
        rng: options.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
        cases: 0,
    };
    if let Some(table) = &options.failure_modes {
        return run_failure_modes(&mut c, table, options.repeat);
    }
    let mut results = Vec::new();
    let chosen = |which: &str| options.only.as_deref().is_none_or(|o| o == which);
    for _ in 0..options.repeat {
        for which in PROCESS_CASES.into_iter().filter(|w| chosen(w)) {
            eprintln!("case {which}...");
            results.push(cases::process_case(&mut c, which));
        }
        for which in FAULT_CASES.into_iter().filter(|w| chosen(w)) {
            eprintln!("case fault {which}...");
            results.push(cases::fault_case(&mut c, which));
        }
        for which in INPUT_CASES.into_iter().filter(|w| chosen(w)) {
            eprintln!("case input {which}...");
            results.push(cases::input_case(&mut c, which));
        }
        for which in REFUSAL_CASES.into_iter().filter(|w| chosen(w)) {
            results.push(cases::refusal_case(&c, which));
        }
    }
    let (whole, partial, damaged) = check_incidents(&c.incidents());
    print_table(options.seed, &results);
    println!(
        "incident files: {whole} whole, {partial} unfinished, {} damaged{}",
        damaged.len(),
        if damaged.is_empty() {
            String::new()
        } else {
            format!(": {}", damaged.join("; "))
        }
    );
    let failed = results.iter().filter(|r| !r.ok).count();
    println!(
        "{} of {} cases ok; logs and incidents in {}",
        results.len() - failed,
        results.len(),
        c.dir.display()
    );
    failed == 0 && damaged.is_empty() && partial == 0
}

/// Runs the chosen cells of the failure-mode table `repeat` times, prints the table; whether
/// every cell was ok.
fn run_failure_modes(c: &mut Campaign, table: &Selection, repeat: usize) -> bool {
    let mut cells = Vec::new();
    for _ in 0..repeat {
        for (process, fault, phase) in table.cells() {
            eprintln!(
                "cell {} {} {}...",
                process.name(),
                fault.name(),
                phase.name()
            );
            cells.push(failure_modes::run_cell(c, process, fault, phase));
        }
    }
    let ok = failure_modes::print(&cells);
    println!("logs and incidents in {}", c.dir.display());
    ok
}

/// The failure-mode table's chosen cells on rigs of `model`, whose monitors use `threshold`;
/// the random moments of the faults from `seed`. Prints the table; whether every cell was ok.
/// For a test with a model of its own (`sabir-campaign --failure-modes` trains one).
pub fn failure_table(table: &Selection, model: &Path, threshold: f64, seed: u64) -> bool {
    let dir = std::env::temp_dir().join(format!("sabir-failure-modes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = Campaign {
        dir,
        model: model.to_owned(),
        threshold,
        rng: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
        cases: 0,
    };
    let ok = run_failure_modes(&mut c, table, 1);
    if ok {
        let _ = std::fs::remove_dir_all(&c.dir);
    }
    ok
}

/// The table of outcomes, then their remarks.
fn print_table(seed: u64, results: &[Outcome]) {
    let yn = |b: Option<bool>| match b {
        Some(true) => "yes",
        Some(false) => "NO",
        None => "-",
    };
    println!("fault campaign (seed {seed}): {} cases", results.len());
    println!(
        "{:<30} {:<28} {:>10} {:>7} {:>10} {:>5}",
        "case", "detected", "after ms", "halted", "recovered", "ok"
    );
    for r in results {
        println!(
            "{:<30} {:<28} {:>10} {:>7} {:>10} {:>5}",
            r.case,
            r.detected,
            r.delay_ms.map_or("-".into(), |d| format!("{d:.0}")),
            yn(r.halted),
            yn(r.recovered),
            if r.ok { "ok" } else { "FAIL" }
        );
    }
    for note in results.iter().filter_map(|r| r.note.as_ref()) {
        println!("{note}");
    }
}

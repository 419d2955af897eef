//! The one exit-code table of every SABiR binary (`sim-plant`, `controller`, `monitor`,
//! `models`). The README, each binary's `--help` and the systemd units'
//! `RestartPreventExitStatus` all follow it; `tests/tests/exit_codes.rs` holds the units to
//! [`Exit::never_restart`].
//!
//! | code | meaning | binaries |
//! |---|---|---|
//! | 0 | success | all |
//! | 1 | bad command line (unknown flag, missing or malformed argument) | all |
//! | 2 | bad configuration (file unreadable, unknown key, value out of range) | all |
//! | 3 | model file missing, corrupt, of another schema, not calibrated, or not matching the configuration: the monitor cannot be armed | `monitor`, `models` |
//! | 4 | IPC set-up failed (iceoryx2, the operator socket) | daemons and their clients |
//! | 5 | another live process already holds this role on this prefix | daemons |
//! | 6 | inter-process communication failed while running | daemons |
//! | 7 | a request was refused (the delegator refused a command, the plant a fault) | `controller`, `sim-plant` clients |
//! | 8 | no daemon answered a request | `controller`, `sim-plant` clients |
//! | 9 | a task followed with `--wait` halted | `controller task --wait` |
//! | 10 | training failed | `models` |
//! | 11 | dataset directory or recording error | `models` |
//! | 12 | simulation failed | `models` |
//!
//! A process killed by a signal has no exit code (systemd reports the signal).

/// One row of the exit-code table.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Exit {
    /// 0: success.
    Success = 0,
    /// 1: bad command line.
    BadCommandLine = 1,
    /// 2: bad configuration.
    BadConfig = 2,
    /// 3: the model cannot be used (missing, corrupt, other schema, not calibrated, mismatched).
    BadModel = 3,
    /// 4: IPC set-up failed (iceoryx2, the operator socket).
    IpcSetup = 4,
    /// 5: another live process holds this role on this prefix.
    RoleTaken = 5,
    /// 6: inter-process communication failed while running.
    IpcRuntime = 6,
    /// 7: a request was refused.
    Refused = 7,
    /// 8: no daemon answered.
    NoAnswer = 8,
    /// 9: a followed task halted.
    Halted = 9,
    /// 10: training failed.
    TrainingFailed = 10,
    /// 11: dataset or recording error.
    Dataset = 11,
    /// 12: simulation failed.
    Simulation = 12,
}

impl Exit {
    /// Every row, in code order.
    pub const ALL: [Exit; 13] = [
        Exit::Success,
        Exit::BadCommandLine,
        Exit::BadConfig,
        Exit::BadModel,
        Exit::IpcSetup,
        Exit::RoleTaken,
        Exit::IpcRuntime,
        Exit::Refused,
        Exit::NoAnswer,
        Exit::Halted,
        Exit::TrainingFailed,
        Exit::Dataset,
        Exit::Simulation,
    ];

    /// The numeric code, as `std::process::ExitStatus::code` reports it.
    pub fn code(self) -> i32 {
        self as i32
    }

    /// What the code means, in a few words (for `--help` and logs).
    pub fn meaning(self) -> &'static str {
        match self {
            Exit::Success => "success",
            Exit::BadCommandLine => "bad command line",
            Exit::BadConfig => "bad configuration",
            Exit::BadModel => {
                "model file missing, corrupt, of another schema, not calibrated or not matching the configuration"
            }
            Exit::IpcSetup => "IPC set-up failed (iceoryx2, the operator socket)",
            Exit::RoleTaken => "another live process already holds this role on this prefix",
            Exit::IpcRuntime => "inter-process communication failed while running",
            Exit::Refused => "the request was refused",
            Exit::NoAnswer => "no daemon answered",
            Exit::Halted => "the followed task halted",
            Exit::TrainingFailed => "training failed",
            Exit::Dataset => "dataset directory or recording error",
            Exit::Simulation => "simulation failed",
        }
    }

    /// Whether a service that exits with this code must not be restarted by systemd: restarting
    /// cannot fix it, an operator must (a bad command line, configuration or model file; a role
    /// another live process holds, which a restart loop would only hammer).
    pub fn never_restart(self) -> bool {
        matches!(
            self,
            Exit::BadCommandLine | Exit::BadConfig | Exit::BadModel | Exit::RoleTaken
        )
    }

    /// The codes a unit file lists in `RestartPreventExitStatus=`, space-separated.
    pub fn restart_prevent_list() -> String {
        Exit::ALL
            .iter()
            .filter(|e| e.never_restart())
            .map(|e| e.code().to_string())
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The codes a binary uses, as the lines of its `--help` epilogue.
    pub fn help_epilogue(codes: &[Exit]) -> String {
        let mut s = String::from("Exit codes:\n");
        for e in codes {
            s.push_str(&format!("  {:>2}  {}\n", e.code(), e.meaning()));
        }
        s
    }
}

impl From<Exit> for std::process::ExitCode {
    fn from(e: Exit) -> Self {
        std::process::ExitCode::from(e as u8)
    }
}

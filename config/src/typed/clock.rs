//! `[clock]`: how ticks advance, validated.

use crate::error::Problems;
use crate::raw::RawClock;

/// How ticks advance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// The wall clock: one tick per period, sleeping between ticks.
    Realtime,
    /// A tick advances when the controller's command for the previous tick has arrived:
    /// deterministic, and as fast as the processes can go.
    Lockstep,
}

/// `[clock]`, validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockConfig {
    /// Realtime or lockstep.
    pub mode: ClockMode,
    /// Control period in nanoseconds.
    pub period_ns: u64,
}

pub(super) fn validate_clock(raw: &RawClock, p: &mut Problems) -> ClockConfig {
    let mode = match raw.mode.as_str() {
        "realtime" => ClockMode::Realtime,
        "lockstep" => ClockMode::Lockstep,
        other => {
            p.add(
                "clock.mode",
                format!("must be \"realtime\" or \"lockstep\", got \"{other}\""),
            );
            ClockMode::Realtime
        }
    };
    let period_us = p.int_in("clock.period-us", raw.period_us, 100, 100_000);
    ClockConfig {
        mode,
        period_ns: period_us as u64 * 1000,
    }
}

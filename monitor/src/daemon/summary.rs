//! What a monitor run did, counted by its loop and reported when it stops.

/// What a run did, reported at exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunSummary {
    /// States scored.
    pub scored: u64,
    /// Alarm publications.
    pub alarms: u64,
    /// States whose plant held an earlier motor command (a late command), which the drive
    /// checks left out.
    pub held_commands: u64,
}

//! What a controller run did, counted by its loop and reported when it stops.

/// What a run did, reported at exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunSummary {
    /// Hardware samples answered.
    pub ticks: u64,
    /// Hardware ticks that never arrived (gaps in the sequence), or that were dropped after a
    /// stall longer than the catch-up queue.
    pub lost_samples: u64,
    /// Ticks stepped while catching up after a stall: a newer sample was already queued, so no
    /// command was sent for them (the plant held the previous one).
    pub superseded: u64,
    /// Samples refused for a wrong protocol version or kind, non-finite values, or a tick that
    /// jumps.
    pub bad_samples: u64,
    /// Hardware samples refused because their publisher is not the robot the controller
    /// started with.
    pub foreign_hardware: u64,
    /// Halts.
    pub halts: u64,
    /// Tasks accepted.
    pub tasks_accepted: u64,
}

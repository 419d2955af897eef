//! How a labeled run is laid out in time: idle at home before the task, idle after it, and how
//! long a run goes on after a persistent fault's onset.

/// Ticks recorded at home before a task is submitted.
pub const IDLE_BEFORE: u64 = 400;
/// Ticks recorded after a task ends.
pub const IDLE_AFTER: u64 = 400;
/// Ticks recorded after a persistent fault's onset.
pub const AFTER_ONSET: u64 = 4000;

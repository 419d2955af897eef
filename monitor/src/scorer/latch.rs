//! The state machine every alarm kind shares: one event gives one `Raised`, `Updated` every
//! `update_ticks` while the condition holds, and `Cleared` once it has been gone for
//! `clear_ticks`.

use sabir_protocol::AlarmState;

use super::outputs::Latched;

/// One alarm kind's latch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Latch {
    /// The latched alarm's id and onset tick, while raised.
    active: Option<(u64, u64)>,
    /// The tick of its last publication.
    last_publish: u64,
    /// The tick the condition was first gone since, while raised.
    below_since: Option<u64>,
}

impl Latch {
    /// Steps the latch with this tick's `condition`: the publication it calls for, if any (its
    /// state, the alarm's id and its onset tick). A raise takes its id from `next_id`.
    pub(super) fn step(
        &mut self,
        next_id: &mut u64,
        condition: bool,
        tick: u64,
        update_ticks: u64,
        clear_ticks: u64,
    ) -> Option<Latched> {
        match (self.active, condition) {
            (None, true) => {
                let id = *next_id;
                *next_id += 1;
                self.active = Some((id, tick));
                self.last_publish = tick;
                self.below_since = None;
                Some((AlarmState::Raised, id, tick))
            }
            (Some((id, onset)), true) => {
                self.below_since = None;
                if tick >= self.last_publish + update_ticks {
                    self.last_publish = tick;
                    Some((AlarmState::Updated, id, onset))
                } else {
                    None
                }
            }
            (Some((id, onset)), false) => {
                let since = *self.below_since.get_or_insert(tick);
                if tick >= since + clear_ticks {
                    self.active = None;
                    self.below_since = None;
                    Some((AlarmState::Cleared, id, onset))
                } else {
                    None
                }
            }
            (None, false) => None,
        }
    }

    /// Whether an alarm is latched.
    pub(super) fn is_active(&self) -> bool {
        self.active.is_some()
    }
}

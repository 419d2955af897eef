//! The monitor's alarms that are still raised: the delegator halts on an alarm, and refuses to
//! resume, retract or start a task while an alarm at or above its halt severity has not been
//! cleared by the monitor (the cause is still there).
//!
//! One exception, for the retract: an alarm first raised while motion was already halted speaks
//! of the held state (a needle held in tissue is a state no training run holds, and its score
//! can drift over the threshold while the robot stands still). Such an alarm does not block the
//! retract, the way out of that state (as `safe-action = "hold-then-retract"` retracts with the
//! alarm raised); it still blocks resume and new tasks. The alarm that halted motion, and every
//! alarm raised before the halt, block the retract until cleared.

/// Raised alarms remembered at once. The monitor latches each alarm kind at most once (six
/// kinds), so eight never fill up; if they did, the overflow is remembered too.
pub const RAISED_CAPACITY: usize = 8;

/// The ids of raised, not yet cleared, alarms at or above the halt severity. Fixed size: noting
/// and clearing allocate nothing on the 2 kHz path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RaisedAlarms {
    ids: [Option<u64>; RAISED_CAPACITY],
    /// Per slot: first noted while motion was halted.
    while_held: [bool; RAISED_CAPACITY],
    /// More were raised than fit: treated as raised until the monitor's alarms are forgotten.
    overflowed: bool,
}

impl RaisedAlarms {
    /// Notes a raised (or updated) alarm, `while_held` if motion was already halted when it was
    /// first noted. Returns whether it is new: noting one again is harmless and returns false
    /// (an update of a raised alarm is not a new cause). One that does not fit is always new.
    pub fn raised(&mut self, alarm_id: u64, while_held: bool) -> bool {
        if self.ids.contains(&Some(alarm_id)) {
            return false;
        }
        match self.ids.iter().position(|s| s.is_none()) {
            Some(i) => {
                self.ids[i] = Some(alarm_id);
                self.while_held[i] = while_held;
            }
            None => self.overflowed = true,
        }
        true
    }

    /// Notes that the monitor cleared `alarm_id`.
    pub fn cleared(&mut self, alarm_id: u64) {
        for slot in &mut self.ids {
            if *slot == Some(alarm_id) {
                *slot = None;
            }
        }
    }

    /// One alarm that is still raised (the oldest noted), if any; `Some(None)` when only the
    /// overflow says so.
    pub fn any(&self) -> Option<Option<u64>> {
        match self.ids.iter().flatten().min() {
            Some(&id) => Some(Some(id)),
            None if self.overflowed => Some(None),
            None => None,
        }
    }

    /// One alarm that blocks a retract (the oldest noted before motion was halted), if any;
    /// `Some(None)` when only the overflow says so.
    pub fn any_blocking_retract(&self) -> Option<Option<u64>> {
        let blocking = self
            .ids
            .iter()
            .zip(self.while_held)
            .filter(|(_, held)| !held)
            .filter_map(|(id, _)| *id)
            .min();
        match blocking {
            Some(id) => Some(Some(id)),
            None if self.overflowed => Some(None),
            None => None,
        }
    }

    /// Forgets every alarm: the monitor that raised them is gone and an operator accepted its
    /// successor, which raises again what still holds.
    pub fn forget(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_alarm_counts_until_its_own_clear() {
        let mut r = RaisedAlarms::default();
        assert_eq!(r.any(), None);
        assert!(r.raised(5, false));
        assert!(!r.raised(5, false), "an update is not new");
        assert!(r.raised(9, false));
        r.cleared(5);
        assert_eq!(r.any(), Some(Some(9)));
        r.cleared(4);
        assert_eq!(
            r.any(),
            Some(Some(9)),
            "another alarm's clear changes nothing"
        );
        r.cleared(9);
        assert_eq!(r.any(), None);
    }

    #[test]
    fn only_alarms_raised_before_the_halt_block_a_retract() {
        let mut r = RaisedAlarms::default();
        r.raised(3, true);
        assert_eq!(r.any(), Some(Some(3)), "it blocks resume and new tasks");
        assert_eq!(r.any_blocking_retract(), None);
        r.raised(7, false);
        assert_eq!(r.any_blocking_retract(), Some(Some(7)));
        r.cleared(7);
        assert_eq!(r.any_blocking_retract(), None);
        r.cleared(3);
        r.raised(4, false);
        assert_eq!(
            r.any_blocking_retract(),
            Some(Some(4)),
            "a reused slot forgets its old flag"
        );
    }

    #[test]
    fn an_overflow_holds_until_forgotten() {
        let mut r = RaisedAlarms::default();
        for id in 0..=RAISED_CAPACITY as u64 {
            assert!(r.raised(id, true));
        }
        assert!(r.raised(99, true), "one that does not fit is always new");
        for id in 0..=RAISED_CAPACITY as u64 {
            r.cleared(id);
        }
        assert_eq!(r.any(), Some(None));
        assert_eq!(r.any_blocking_retract(), Some(None));
        r.forget();
        assert_eq!(r.any(), None);
    }
}

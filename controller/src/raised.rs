//! The monitor's alarms that are still raised: the delegator halts on an alarm, and refuses to
//! resume, retract or start a task while an alarm at or above its halt severity has not been
//! cleared by the monitor (the cause is still there).

/// Raised alarms remembered at once. The monitor latches each alarm kind at most once (six
/// kinds), so eight never fill up; if they did, the overflow is remembered too.
pub const RAISED_CAPACITY: usize = 8;

/// The ids of raised, not yet cleared, alarms at or above the halt severity. Fixed size: noting
/// and clearing allocate nothing on the 2 kHz path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RaisedAlarms {
    ids: [Option<u64>; RAISED_CAPACITY],
    /// More were raised than fit: treated as raised until the monitor's alarms are forgotten.
    overflowed: bool,
}

impl RaisedAlarms {
    /// Notes a raised (or updated) alarm; noting one twice is harmless.
    pub fn raised(&mut self, alarm_id: u64) {
        if self.ids.contains(&Some(alarm_id)) {
            return;
        }
        match self.ids.iter_mut().find(|s| s.is_none()) {
            Some(slot) => *slot = Some(alarm_id),
            None => self.overflowed = true,
        }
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
        r.raised(5);
        r.raised(5);
        r.raised(9);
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
    fn an_overflow_holds_until_forgotten() {
        let mut r = RaisedAlarms::default();
        for id in 0..=RAISED_CAPACITY as u64 {
            r.raised(id);
        }
        for id in 0..=RAISED_CAPACITY as u64 {
            r.cleared(id);
        }
        assert_eq!(r.any(), Some(None));
        r.forget();
        assert_eq!(r.any(), None);
    }
}

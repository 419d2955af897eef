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
//!
//! A monitor that is replaced (an operator accepts its successor) cannot clear its alarms, and
//! the successor does not know their ids. They are kept as *inherited*: they block what they
//! blocked until the new monitor has vouched for [`INHERITED_CLEAR_S`] without one raised alarm
//! of its own, time enough for it to raise again what still holds. Accepting a new monitor
//! therefore never gets past "resume only once the cause is gone".

/// Raised alarms remembered at once. The monitor latches each alarm kind at most once (six
/// kinds), so eight never fill up; if they did, the overflow is remembered too.
pub const RAISED_CAPACITY: usize = 8;

/// How long a new monitor vouches, with no raised alarm of its own, before the alarms of the
/// monitor it replaced count as cleared, s.
pub const INHERITED_CLEAR_S: f64 = 1.0;

/// Why a motion is blocked by alarms: what [`RaisedAlarms::any`] answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StillRaised {
    /// This alarm of the monitor is raised.
    Alarm(u64),
    /// More were raised than fit, and not all are known cleared.
    Overflow,
    /// Alarms of a replaced monitor wait for the new monitor's clean [`INHERITED_CLEAR_S`].
    Inherited,
}

/// The alarms of a replaced monitor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Inherited {
    /// Whether one of them blocked the retract.
    blocks_retract: bool,
    /// The tick from which the new monitor has vouched with no raised alarm of its own.
    clean_since: Option<u64>,
}

/// The ids of raised, not yet cleared, alarms at or above the halt severity. Fixed size: noting
/// and clearing allocate nothing on the 2 kHz path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RaisedAlarms {
    ids: [Option<u64>; RAISED_CAPACITY],
    /// Per slot: first noted while motion was halted.
    while_held: [bool; RAISED_CAPACITY],
    /// More were raised than fit: treated as raised until the monitor is replaced.
    overflowed: bool,
    /// Alarms of a replaced monitor, until its successor's clean vouching clears them.
    inherited: Option<Inherited>,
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

    /// The oldest alarm of the monitor now, if any is raised.
    fn own(&self, blocking_retract_only: bool) -> Option<StillRaised> {
        let oldest = self
            .ids
            .iter()
            .zip(self.while_held)
            .filter(|(_, held)| !(blocking_retract_only && *held))
            .filter_map(|(id, _)| *id)
            .min();
        match oldest {
            Some(id) => Some(StillRaised::Alarm(id)),
            None if self.overflowed => Some(StillRaised::Overflow),
            None => None,
        }
    }

    /// What blocks resume and new tasks, if anything: the oldest alarm still raised, an
    /// overflow, or a replaced monitor's alarms.
    pub fn any(&self) -> Option<StillRaised> {
        self.own(false)
            .or(self.inherited.map(|_| StillRaised::Inherited))
    }

    /// What blocks a retract, if anything: the oldest alarm noted before motion was halted, an
    /// overflow, or a replaced monitor's alarms that blocked it.
    pub fn any_blocking_retract(&self) -> Option<StillRaised> {
        self.own(true).or(self
            .inherited
            .filter(|i| i.blocks_retract)
            .map(|_| StillRaised::Inherited))
    }

    /// An operator accepted a new monitor: the alarms raised now become inherited (with any
    /// inherited before), and wait for the new monitor's clean vouching (see
    /// [`RaisedAlarms::note_vouching`]).
    pub fn inherit(&mut self) {
        let any = self.any().is_some();
        let blocks_retract = self.any_blocking_retract().is_some();
        *self = Self {
            inherited: any.then_some(Inherited {
                blocks_retract,
                clean_since: None,
            }),
            ..Self::default()
        };
    }

    /// Notes, at `tick`, whether the monitor vouches. Inherited alarms count as cleared once it
    /// has vouched for `clear_after_ticks` with no raised alarm of its own; a lapse or a raised
    /// alarm starts that time again.
    pub fn note_vouching(&mut self, vouching: bool, tick: u64, clear_after_ticks: u64) {
        let clean = vouching && self.own(false).is_none();
        let Some(inherited) = &mut self.inherited else {
            return;
        };
        if !clean {
            inherited.clean_since = None;
            return;
        }
        let since = *inherited.clean_since.get_or_insert(tick);
        if tick.saturating_sub(since) >= clear_after_ticks {
            self.inherited = None;
        }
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
        assert_eq!(r.any(), Some(StillRaised::Alarm(9)));
        r.cleared(4);
        assert_eq!(
            r.any(),
            Some(StillRaised::Alarm(9)),
            "another alarm's clear changes nothing"
        );
        r.cleared(9);
        assert_eq!(r.any(), None);
    }

    #[test]
    fn only_alarms_raised_before_the_halt_block_a_retract() {
        let mut r = RaisedAlarms::default();
        r.raised(3, true);
        assert_eq!(
            r.any(),
            Some(StillRaised::Alarm(3)),
            "it blocks resume and new tasks"
        );
        assert_eq!(r.any_blocking_retract(), None);
        r.raised(7, false);
        assert_eq!(r.any_blocking_retract(), Some(StillRaised::Alarm(7)));
        r.cleared(7);
        assert_eq!(r.any_blocking_retract(), None);
        r.cleared(3);
        r.raised(4, false);
        assert_eq!(
            r.any_blocking_retract(),
            Some(StillRaised::Alarm(4)),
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
        assert_eq!(r.any(), Some(StillRaised::Overflow));
        assert_eq!(r.any_blocking_retract(), Some(StillRaised::Overflow));
        r.inherit();
        assert_eq!(r.any(), Some(StillRaised::Inherited));
        r.note_vouching(true, 0, 10);
        r.note_vouching(true, 10, 10);
        assert_eq!(r.any(), None, "cleared by the new monitor's clean vouching");
    }

    #[test]
    fn a_replaced_monitors_alarms_hold_until_the_new_one_vouches_clean() {
        let mut r = RaisedAlarms::default();
        r.raised(5, false);
        r.raised(6, true);
        r.inherit();
        assert_eq!(r.any(), Some(StillRaised::Inherited));
        assert_eq!(
            r.any_blocking_retract(),
            Some(StillRaised::Inherited),
            "alarm 5 blocked the retract, so the inherited ones do"
        );
        r.cleared(5);
        assert_eq!(
            r.any(),
            Some(StillRaised::Inherited),
            "the new monitor's ids are not the old one's"
        );
        // Vouching, but with an alarm of its own: the cause is still there.
        r.note_vouching(true, 100, 2000);
        r.raised(1, true);
        r.note_vouching(true, 2200, 2000);
        assert_eq!(r.any(), Some(StillRaised::Alarm(1)));
        r.cleared(1);
        r.note_vouching(true, 2300, 2000);
        r.note_vouching(false, 3000, 2000);
        r.note_vouching(true, 3100, 2000);
        r.note_vouching(true, 5099, 2000);
        assert_eq!(
            r.any(),
            Some(StillRaised::Inherited),
            "a lapse starts the clean time again"
        );
        r.note_vouching(true, 5100, 2000);
        assert_eq!(r.any(), None);
        assert_eq!(r.any_blocking_retract(), None);
    }

    #[test]
    fn accepting_a_monitor_with_nothing_raised_inherits_nothing() {
        let mut r = RaisedAlarms::default();
        r.inherit();
        assert_eq!(r.any(), None);
        r.raised(2, true);
        r.inherit();
        assert_eq!(r.any(), Some(StillRaised::Inherited));
        assert_eq!(
            r.any_blocking_retract(),
            None,
            "raised while held: it did not block the retract"
        );
    }
}

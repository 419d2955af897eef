//! Stale input: a dead or stalled plant or controller. Judged over the monitor's own awake time
//! without a joined sample: a monitor that was itself descheduled finds its samples queued when
//! it wakes, and that is not stale input. Raised once (critical), cleared when input comes back.

use sabir_protocol::{AlarmKind, AlarmState, Severity};
use tracing::{info, warn};

use crate::scorer::AlarmEvent;

/// The most one pass of the loop adds to the time without input, at most: a pass asks for 1 ms
/// of waiting for samples, but iceoryx2's timed wait returns 7–8 ms later on this kind of host
/// when nothing comes (measured with `strace -tt` on a monitor whose plant was stopped). A pass
/// longer than the cap means the monitor itself was not running, and what it did not watch it
/// cannot call stale (its samples are queued and scored when it wakes). A cap below the real
/// empty pass made a stopped plant stale only after four times `stale-input-ms`.
const AWAKE_STEP_CAP_NS: u64 = 10_000_000;

/// The stale-input latch and the awake time it is judged over.
pub(super) struct StaleWatch {
    stale_input_ns: u64,
    /// The most one pass adds to `quiet_ns`.
    step_cap_ns: u64,
    /// Awake time without a new joined sample.
    quiet_ns: u64,
    last_pass_ns: u64,
    seen_input: bool,
    /// The raised alarm: its id and onset tick.
    raised: Option<(u64, u64)>,
}

impl StaleWatch {
    /// A watch that raises after `stale_input_ns` of awake time without input, started at
    /// `now_ns`. Nothing is stale before the first sample.
    pub fn new(stale_input_ns: u64, now_ns: u64) -> Self {
        Self {
            stale_input_ns,
            // Half the limit at most: one long pass (the host paused every process) never
            // reaches it alone before the plant, running again, publishes.
            step_cap_ns: AWAKE_STEP_CAP_NS.min(stale_input_ns / 2),
            quiet_ns: 0,
            last_pass_ns: now_ns,
            seen_input: false,
            raised: None,
        }
    }

    /// A joined sample was scored.
    pub fn fresh(&mut self) {
        self.quiet_ns = 0;
        self.seen_input = true;
    }

    /// Whether any joined sample has been scored.
    pub fn seen_input(&self) -> bool {
        self.seen_input
    }

    /// Whether the stale-input alarm is raised.
    pub fn is_stale(&self) -> bool {
        self.raised.is_some()
    }

    /// Ends a pass at `now_ns`: the alarm to publish if input just went stale (raised) or came
    /// back (cleared), with `newest_tick` the clock's last tick.
    pub fn end_pass(&mut self, now_ns: u64, newest_tick: u64) -> Option<AlarmEvent> {
        self.quiet_ns += (now_ns - self.last_pass_ns).min(self.step_cap_ns);
        self.last_pass_ns = now_ns;
        let is_stale = self.seen_input && self.quiet_ns > self.stale_input_ns;
        let threshold_ms = (self.stale_input_ns / 1_000_000) as f64;
        let event = |id, state, onset_tick, score| {
            AlarmEvent::unexplained(
                AlarmKind::StaleInput,
                Severity::Critical,
                (state, id, onset_tick),
                newest_tick,
                score,
                threshold_ms,
            )
        };
        match (is_stale, self.raised) {
            (true, None) => {
                let id = now_ns;
                self.raised = Some((id, newest_tick));
                warn!(
                    awake_ms = self.quiet_ns / 1_000_000,
                    "input stale: no joined sample"
                );
                Some(event(
                    id,
                    AlarmState::Raised,
                    newest_tick,
                    (self.quiet_ns / 1_000_000) as f64,
                ))
            }
            (false, Some((id, onset_tick))) => {
                self.raised = None;
                info!("input fresh again");
                Some(event(id, AlarmState::Cleared, onset_tick, 0.0))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn stale_only_after_input_and_only_over_awake_time_then_cleared_by_a_sample() {
        let mut w = StaleWatch::new(100 * MS, 0);
        // No input yet: never stale.
        assert!(w.end_pass(500 * MS, 0).is_none());
        w.fresh();
        // One long pass (the monitor was descheduled) adds at most the cap.
        assert!(w.end_pass(900 * MS, 7).is_none());
        let mut now = 900 * MS;
        let mut raised = None;
        for _ in 0..100 {
            now += MS;
            if let Some(e) = w.end_pass(now, 7) {
                raised = Some(e);
                break;
            }
        }
        let raised = raised.expect("raised after about 100 ms awake");
        assert_eq!(raised.state, AlarmState::Raised);
        assert_eq!(raised.onset_tick, 7);
        assert!(w.is_stale());
        assert!(w.end_pass(now + MS, 7).is_none(), "raised once");
        w.fresh();
        let cleared = w.end_pass(now + 2 * MS, 9).expect("cleared");
        assert_eq!(cleared.state, AlarmState::Cleared);
        assert_eq!(cleared.alarm_id, raised.alarm_id);
        assert_eq!((cleared.onset_tick, cleared.tick), (7, 9));
        assert!(!w.is_stale());
    }

    #[test]
    fn passes_as_long_as_an_empty_wait_count_in_full() {
        // Empty passes of 8 ms (what the 1 ms timed wait takes when nothing comes): stale after
        // the limit of wall time, not four times it.
        let mut w = StaleWatch::new(100 * MS, 0);
        w.fresh();
        let mut now = 0;
        while w.end_pass(now + 8 * MS, 3).is_none() {
            now += 8 * MS;
            assert!(now <= 104 * MS, "not stale after {} ms", now / MS);
        }
        // One pause of every process (the host stalled) adds at most half the limit.
        let mut w = StaleWatch::new(20 * MS, 0);
        w.fresh();
        assert!(w.end_pass(500 * MS, 3).is_none());
        assert!(w.end_pass(500 * MS + MS / 2, 3).is_none());
    }
}

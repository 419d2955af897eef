//! Which monitor heartbeats the bridge believes, beyond their tag: the controller's rules
//! (`controller::daemon::monitor_link`) for an observer. A heartbeat verifies with the key
//! whoever replays it, so a tag alone would let a local process that captured one make a dead
//! monitor look alive on the metrics and on Zenoh. The latch takes heartbeats from one
//! publisher; within one monitor run (its boot nonce) the sequence must rise; a new publisher
//! is taken only after the old one has been silent for the dead-man's timeout, and only with a
//! boot nonce never seen before (a restarted monitor draws a fresh one).

/// Boot nonces of earlier monitors remembered, so that their heartbeats cannot come back.
const RETIRED_NONCES: usize = 16;

/// Why a heartbeat with a good tag is still not believed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeartbeatRefusal {
    /// Another publisher than the monitor's, while the monitor is not silent.
    Foreign,
    /// The same monitor run, but not a newer heartbeat than the newest believed.
    Replayed,
    /// The boot nonce of a monitor that has been replaced.
    Retired,
}

/// The latch (see the module documentation).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HeartbeatLatch {
    silence_ns: u64,
    /// The publisher, its boot nonce, the newest sequence believed, and when.
    current: Option<(u128, u64, u64, u64)>,
    retired: [Option<u64>; RETIRED_NONCES],
    next_retired: usize,
}

impl HeartbeatLatch {
    /// A latch that takes a new publisher after `silence_ns` without a believed heartbeat.
    pub fn new(silence_ns: u64) -> Self {
        Self {
            silence_ns,
            current: None,
            retired: [None; RETIRED_NONCES],
            next_retired: 0,
        }
    }

    /// Whether to believe a heartbeat (with a good tag) from `publisher` with `nonce` and
    /// `sequence`, received at `now_ns`.
    pub fn admit(
        &mut self,
        publisher: u128,
        nonce: u64,
        sequence: u64,
        now_ns: u64,
    ) -> Result<(), HeartbeatRefusal> {
        if self.retired.contains(&Some(nonce)) {
            return Err(HeartbeatRefusal::Retired);
        }
        match self.current {
            None => {}
            Some((p, n, s, _)) if p == publisher && n == nonce && sequence <= s => {
                return Err(HeartbeatRefusal::Replayed);
            }
            Some((p, n, _, _)) if p == publisher && n == nonce => {}
            Some((_, n, _, at)) => {
                if now_ns.saturating_sub(at) < self.silence_ns {
                    return Err(HeartbeatRefusal::Foreign);
                }
                self.retired[self.next_retired] = Some(n);
                self.next_retired = (self.next_retired + 1) % RETIRED_NONCES;
                if n == nonce {
                    // A new publisher with the old run's nonce: a replay of the old monitor.
                    return Err(HeartbeatRefusal::Retired);
                }
            }
        }
        self.current = Some((publisher, nonce, sequence, now_ns));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn one_monitor_run_must_count_up() {
        let mut l = HeartbeatLatch::new(100 * MS);
        assert_eq!(l.admit(1, 7, 10, 0), Ok(()));
        assert_eq!(l.admit(1, 7, 11, MS), Ok(()));
        assert_eq!(l.admit(1, 7, 11, 2 * MS), Err(HeartbeatRefusal::Replayed));
        assert_eq!(l.admit(1, 7, 5, 3 * MS), Err(HeartbeatRefusal::Replayed));
        assert_eq!(l.admit(1, 7, 12, 4 * MS), Ok(()));
    }

    #[test]
    fn another_publisher_is_refused_while_the_monitor_speaks() {
        let mut l = HeartbeatLatch::new(100 * MS);
        l.admit(1, 7, 10, 0).unwrap();
        // A replay of the live monitor's heartbeat from a publisher of its own.
        assert_eq!(l.admit(2, 7, 99, 10 * MS), Err(HeartbeatRefusal::Foreign));
        assert_eq!(l.admit(2, 8, 1, 10 * MS), Err(HeartbeatRefusal::Foreign));
        assert_eq!(l.admit(1, 7, 11, 20 * MS), Ok(()));
    }

    #[test]
    fn a_restarted_monitor_is_taken_after_silence_and_the_old_one_never_comes_back() {
        let mut l = HeartbeatLatch::new(100 * MS);
        l.admit(1, 7, 10, 0).unwrap();
        // Silent for the dead-man's timeout, then a new monitor with a fresh nonce.
        assert_eq!(l.admit(2, 8, 1, 200 * MS), Ok(()));
        assert_eq!(l.admit(2, 8, 2, 201 * MS), Ok(()));
        // The old run's heartbeats, replayed from anywhere, are refused from now on.
        assert_eq!(l.admit(1, 7, 11, 202 * MS), Err(HeartbeatRefusal::Retired));
        assert_eq!(l.admit(3, 7, 50, 900 * MS), Err(HeartbeatRefusal::Retired));
    }

    #[test]
    fn a_new_publisher_with_the_silent_monitors_nonce_is_a_replay() {
        let mut l = HeartbeatLatch::new(100 * MS);
        l.admit(1, 7, 10, 0).unwrap();
        assert_eq!(l.admit(2, 7, 11, 200 * MS), Err(HeartbeatRefusal::Retired));
        assert_eq!(l.admit(2, 9, 1, 300 * MS), Ok(()));
    }
}

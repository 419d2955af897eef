//! Where one pass of the monitor's loop spent its time: waiting for samples, taking them from
//! the queues, scoring, and the rest (conditions, prediction results, heartbeat, status). A pass
//! longer than a few heartbeat periods is logged with this breakdown and the thread's CPU time,
//! to tell which part held the heartbeat back. A handful of clock reads per pass; no allocation.

use sabir_protocol::time::{monotonic_ns, thread_cpu_ns};

/// The phases of one pass, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PassProfile {
    start_ns: u64,
    start_cpu_ns: u64,
    waited_ns: u64,
    scoring_ns: u64,
    scored: u32,
    inputs_done_ns: u64,
}

/// A pass that took too long, broken down.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlowPass {
    /// Wall time of the whole pass.
    pub total_ns: u64,
    /// CPU time the thread used in it.
    pub cpu_ns: u64,
    /// Waiting for the software event.
    pub waited_ns: u64,
    /// Taking samples from the queues (receive, join bookkeeping), scoring excluded.
    pub inputs_ns: u64,
    /// Scoring (join and score), summed over the samples.
    pub scoring_ns: u64,
    /// Samples scored.
    pub scored: u32,
    /// Everything after the inputs: conditions, prediction results, heartbeat, status.
    pub rest_ns: u64,
}

impl PassProfile {
    /// Starts a pass now.
    pub fn begin() -> Self {
        let now = monotonic_ns();
        Self {
            start_ns: now,
            start_cpu_ns: thread_cpu_ns(),
            waited_ns: 0,
            scoring_ns: 0,
            scored: 0,
            inputs_done_ns: now,
        }
    }

    /// The wait for samples is over.
    pub fn waited(&mut self) {
        self.waited_ns = monotonic_ns() - self.start_ns;
    }

    /// One sample was scored in `ns`.
    pub fn scored(&mut self, ns: u64) {
        self.scoring_ns += ns;
        self.scored += 1;
    }

    /// Every queued input has been taken.
    pub fn inputs_done(&mut self) {
        self.inputs_done_ns = monotonic_ns();
    }

    /// When the wait for samples ended (monotonic ns), as [`Self::waited`] read it.
    pub fn woke_ns(&self) -> u64 {
        self.start_ns + self.waited_ns
    }

    /// When every input had been taken (monotonic ns), as [`Self::inputs_done`] read it.
    pub fn inputs_done_ns(&self) -> u64 {
        self.inputs_done_ns
    }

    /// The breakdown, if the pass took longer than `slow_ns`.
    pub fn finish(&self, slow_ns: u64) -> Option<SlowPass> {
        let end = monotonic_ns();
        let total_ns = end - self.start_ns;
        (total_ns > slow_ns).then(|| {
            let inputs_total = self.inputs_done_ns - self.start_ns - self.waited_ns;
            SlowPass {
                total_ns,
                cpu_ns: thread_cpu_ns() - self.start_cpu_ns,
                waited_ns: self.waited_ns,
                inputs_ns: inputs_total.saturating_sub(self.scoring_ns),
                scoring_ns: self.scoring_ns,
                scored: self.scored,
                rest_ns: end - self.inputs_done_ns,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quick_pass_is_not_reported_and_a_slow_one_is_broken_down() {
        let mut p = PassProfile::begin();
        p.waited();
        p.scored(1_000);
        p.inputs_done();
        assert_eq!(p.finish(u64::MAX), None);
        let mut p = PassProfile::begin();
        p.waited();
        std::thread::sleep(std::time::Duration::from_millis(3));
        p.inputs_done();
        let slow = p.finish(1_000_000).expect("slow");
        assert!(slow.total_ns >= 3_000_000);
        assert!(slow.inputs_ns >= 3_000_000, "{slow:?}");
        assert!(slow.cpu_ns < slow.total_ns, "a sleep uses no CPU");
    }
}

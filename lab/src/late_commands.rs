//! Late motor commands, as a descheduled controller makes them: bursts of ticks on which the
//! command misses its tick and the plant steps holding the previous one. The closed-loop
//! simulation replays such a pattern to measure what the host's stalls do to detection (the rig
//! counts them as the plant's `late_commands`).

use sim_plant::rng::Rng;

/// A random pattern of late commands: bursts that start at a constant rate, each a uniform
/// number of consecutive late ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateCommands {
    /// Bursts per second of simulated time.
    pub bursts_per_s: f64,
    /// Longest burst, ticks (each burst is 1 to this many ticks long).
    pub max_burst_ticks: u64,
    /// Seed of the pattern.
    pub seed: u64,
}

impl LateCommands {
    /// The per-tick clock of this pattern for a loop of `period_ns`.
    pub fn clock(&self, period_ns: u64) -> LateCommandClock {
        LateCommandClock {
            start_probability: (self.bursts_per_s * period_ns as f64 * 1e-9).clamp(0.0, 1.0),
            max_burst_ticks: self.max_burst_ticks.max(1),
            left_in_burst: 0,
            rng: Rng::new(self.seed, 0x1A7E),
        }
    }
}

/// Says, tick by tick, whether the command is late.
#[derive(Debug, Clone)]
pub struct LateCommandClock {
    start_probability: f64,
    max_burst_ticks: u64,
    left_in_burst: u64,
    rng: Rng,
}

impl LateCommandClock {
    /// Whether this tick's command is late.
    pub fn next_is_late(&mut self) -> bool {
        if self.left_in_burst == 0 && self.rng.uniform() < self.start_probability {
            self.left_in_burst = 1 + (self.rng.uniform() * self.max_burst_ticks as f64) as u64;
            self.left_in_burst = self.left_in_burst.min(self.max_burst_ticks);
        }
        if self.left_in_burst > 0 {
            self.left_in_burst -= 1;
            return true;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_late_fraction_follows_the_rate_and_burst_length() {
        let pattern = LateCommands {
            bursts_per_s: 5.0,
            max_burst_ticks: 3,
            seed: 1,
        };
        let mut clock = pattern.clock(500_000);
        let ticks = 2_000_000;
        let late = (0..ticks).filter(|_| clock.next_is_late()).count() as f64;
        // 5 bursts/s at 2 kHz, mean length 2 ticks: 0.5 % of ticks (a little less, as a burst
        // cannot start inside another).
        let fraction = late / ticks as f64;
        assert!((0.0045..0.0052).contains(&fraction), "{fraction}");
    }

    #[test]
    fn no_bursts_means_never_late() {
        let mut clock = LateCommands {
            bursts_per_s: 0.0,
            max_burst_ticks: 10,
            seed: 1,
        }
        .clock(500_000);
        assert!((0..100_000).all(|_| !clock.next_is_late()));
    }
}

//! The smoothed score: the mean NLL of the last `window` transitions (the paper uses 50), in O(1)
//! per step with a ring buffer and a running sum that is recomputed exactly every 1024 steps so
//! rounding cannot drift. Until the window is full the mean is over what is available, and
//! [`Smoother::is_warm`] says whether it is full.

/// A running mean over a fixed window.
#[derive(Debug, Clone, PartialEq)]
pub struct Smoother {
    buffer: Vec<f64>,
    next: usize,
    filled: usize,
    sum: f64,
    since_exact: usize,
}

impl Smoother {
    /// A smoother over `window` values (≥ 1). Allocates once, here.
    pub fn new(window: usize) -> Self {
        Self {
            buffer: vec![0.0; window.max(1)],
            next: 0,
            filled: 0,
            sum: 0.0,
            since_exact: 0,
        }
    }

    /// Adds a value and returns the current mean. Non-finite values must be filtered by the
    /// caller (they would poison the window).
    pub fn push(&mut self, value: f64) -> f64 {
        let w = self.buffer.len();
        if self.filled == w {
            self.sum -= self.buffer[self.next];
        } else {
            self.filled += 1;
        }
        self.buffer[self.next] = value;
        self.sum += value;
        self.next = (self.next + 1) % w;
        self.since_exact += 1;
        if self.since_exact >= 1024 {
            self.sum = self.buffer[..self.filled].iter().sum();
            self.since_exact = 0;
        }
        self.mean()
    }

    /// The current mean (0 when empty).
    pub fn mean(&self) -> f64 {
        if self.filled == 0 {
            0.0
        } else {
            self.sum / self.filled as f64
        }
    }

    /// Whether the window is full.
    pub fn is_warm(&self) -> bool {
        self.filled == self.buffer.len()
    }

    /// Empties the window.
    pub fn reset(&mut self) {
        self.next = 0;
        self.filled = 0;
        self.sum = 0.0;
        self.since_exact = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_running_mean_equals_the_window_mean() {
        let mut s = Smoother::new(50);
        let values: Vec<f64> = (0..5000)
            .map(|i| ((i * 37 % 101) as f64).sin() * 1e3)
            .collect();
        for (i, v) in values.iter().enumerate() {
            let m = s.push(*v);
            let lo = i.saturating_sub(49);
            let exact = values[lo..=i].iter().sum::<f64>() / (i - lo + 1) as f64;
            assert!((m - exact).abs() < 1e-9, "{i}: {m} vs {exact}");
        }
        assert!(s.is_warm());
        s.reset();
        assert!(!s.is_warm());
        assert_eq!(s.mean(), 0.0);
    }
}

//! A fixed-size latency histogram (2000 buckets, 1 µs wide by default, then one overflow
//! bucket): recording is O(1) and allocation-free, percentiles are read off the buckets.

/// Bucket count (µs).
const BUCKETS: usize = 2000;

/// Per-tick processing times.
#[derive(Debug, Clone)]
pub struct Histogram {
    counts: Box<[u64; BUCKETS + 1]>,
    bucket_ns: u64,
    total: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::with_bucket_ns(1000)
    }
}

impl Histogram {
    /// A histogram of `bucket_ns`-wide buckets (it resolves up to 2000 × `bucket_ns`).
    pub fn with_bucket_ns(bucket_ns: u64) -> Self {
        Self {
            counts: Box::new([0; BUCKETS + 1]),
            bucket_ns: bucket_ns.max(1),
            total: 0,
            max_ns: 0,
        }
    }

    /// Records one duration.
    pub fn record(&mut self, ns: u64) {
        let b = ((ns / self.bucket_ns) as usize).min(BUCKETS);
        self.counts[b] += 1;
        self.total += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// The upper edge (ns) of the bucket holding quantile `q` (0 to 1); 0 when empty.
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.total == 0 {
            return 0;
        }
        let target = ((self.total as f64) * q).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (b, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= target {
                return if b == BUCKETS {
                    self.max_ns
                } else {
                    (b as u64 + 1) * self.bucket_ns
                };
            }
        }
        self.max_ns
    }

    /// The largest recorded duration.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// Number of recorded durations.
    pub fn count(&self) -> u64 {
        self.total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_from_the_buckets() {
        let mut h = Histogram::default();
        for i in 0..1000u64 {
            h.record(i * 1000 + 500);
        }
        assert_eq!(h.quantile_ns(0.5), 500_000);
        assert_eq!(h.quantile_ns(0.99), 990_000);
        assert_eq!(h.max_ns(), 999_500);
        h.record(5_000_000);
        assert_eq!(h.quantile_ns(1.0), 5_000_000);
    }

    #[test]
    fn fine_buckets_resolve_tenths_of_a_microsecond() {
        let mut h = Histogram::with_bucket_ns(50);
        for ns in [120, 130, 140, 900] {
            h.record(ns);
        }
        assert_eq!(
            h.quantile_ns(0.5),
            150,
            "the 100-150 ns bucket's upper edge"
        );
        assert_eq!(h.quantile_ns(1.0), 950);
        h.record(1_000_000);
        assert_eq!(
            h.quantile_ns(1.0),
            1_000_000,
            "past 100 µs: the overflow bucket, max"
        );
    }
}

//! What each phase of the monitor's per-tick work costs, for the real-time bench: the wake-up
//! (from the software sample's publication to the loop running), the join of the two samples,
//! scoring, publishing alarms, the hand-offs (flight recorder, prediction requests), and per pass
//! the rest (conditions, heartbeat, status). Histograms of 50 ns buckets (up to 100 µs, then one
//! overflow bucket), recorded without allocation; the monitor logs their medians and p99s when it
//! stops (`phase costs`), where the bench reads them.

use tracing::info;

use crate::histogram::Histogram;

/// Bucket width of the phase histograms.
const BUCKET_NS: u64 = 50;

/// One histogram per phase.
#[derive(Debug, Clone)]
pub struct PhaseCosts {
    /// Publication of the software sample to the loop's wake-up (the first sample of a pass).
    pub wake: Histogram,
    /// Joining the hardware and software samples into the state vector.
    pub join: Histogram,
    /// Scoring the transition (NLL, smoothing, alarm latches).
    pub score: Histogram,
    /// Publishing the alarms the transition raised, updated or cleared (signed).
    pub alarms: Histogram,
    /// The flight recorder and the prediction request.
    pub hand_offs: Histogram,
    /// Per pass: everything after the inputs (conditions, prediction results, heartbeat, status).
    pub rest: Histogram,
}

impl Default for PhaseCosts {
    fn default() -> Self {
        let h = || Histogram::with_bucket_ns(BUCKET_NS);
        Self {
            wake: h(),
            join: h(),
            score: h(),
            alarms: h(),
            hand_offs: h(),
            rest: h(),
        }
    }
}

impl PhaseCosts {
    /// Logs the median and p99 of every phase, in ns (one line, at exit).
    pub fn log(&self) {
        let q = |h: &Histogram, p: f64| h.quantile_ns(p);
        info!(
            wake_p50_ns = q(&self.wake, 0.5),
            wake_p99_ns = q(&self.wake, 0.99),
            join_p50_ns = q(&self.join, 0.5),
            join_p99_ns = q(&self.join, 0.99),
            score_p50_ns = q(&self.score, 0.5),
            score_p99_ns = q(&self.score, 0.99),
            alarms_p50_ns = q(&self.alarms, 0.5),
            alarms_p99_ns = q(&self.alarms, 0.99),
            hand_offs_p50_ns = q(&self.hand_offs, 0.5),
            hand_offs_p99_ns = q(&self.hand_offs, 0.99),
            rest_p50_ns = q(&self.rest, 0.5),
            rest_p99_ns = q(&self.rest, 0.99),
            "phase costs"
        );
    }
}

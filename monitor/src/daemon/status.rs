//! The monitor's status sample: what an operator's tool shows (counters, scores, processing
//! times, active alarms, how far behind the monitor runs), built from the loop's state.

use sabir_protocol::{AlarmKind, MessageHeader, MonitorStatus, PayloadKind};

use crate::histogram::Histogram;
use crate::predictor::Prediction;
use crate::scorer::Scorer;

/// What a status sample is made of, at one moment of the loop.
pub struct StatusView<'a> {
    /// Now, monotonic ns.
    pub now: u64,
    /// When the monitor started, monotonic ns.
    pub started_ns: u64,
    /// The newest tick seen.
    pub newest_tick: u64,
    /// The tick period, ns.
    pub period_ns: u64,
    /// The scorer (counters, scores, latched alarms).
    pub scorer: &'a Scorer,
    /// Whether input is stale now.
    pub stale: bool,
    /// The model's identity (see [`MonitorStatus::model_hash`]).
    pub model_hash: u64,
    /// The newest prediction, if any.
    pub prediction: Option<&'a Prediction>,
    /// The prediction alarm threshold, if prediction alarms are on.
    pub prediction_threshold: Option<f64>,
    /// Seconds between the last two prediction results (NaN before two).
    pub refresh_s: f64,
    /// Per-tick processing times.
    pub processing: &'a Histogram,
    /// Publication-to-scoring latency of the newest sample, ns.
    pub latency_ns: u64,
}

impl StatusView<'_> {
    /// The status sample. No allocation.
    pub fn sample(&self) -> MonitorStatus {
        let c = self.scorer.counters();
        let mut bits = self.scorer.active_bits();
        if self.stale {
            bits |= 1 << AlarmKind::StaleInput as u32;
        }
        let h = self.processing;
        MonitorStatus {
            header: MessageHeader::new(
                PayloadKind::Status,
                self.newest_tick,
                self.newest_tick * self.period_ns,
                self.now,
            ),
            samples_seen: c.seen,
            samples_lost: c.lost,
            invalid_samples: c.invalid,
            model_hash: self.model_hash,
            score: self.scorer.smoothed(),
            threshold: self.scorer.threshold(),
            prediction_score: self.prediction.map_or(f64::NAN, |p| p.score),
            prediction_threshold: self.prediction_threshold.unwrap_or(f64::NAN),
            prediction_lead_s: self
                .prediction
                .and_then(|p| p.first_exceeding_step)
                .map_or(f64::NAN, |s| s as f64 * self.period_ns as f64 * 1e-9),
            prediction_refresh_s: self.refresh_s,
            proc_p50_ns: h.quantile_ns(0.5) as u32,
            proc_p99_ns: h.quantile_ns(0.99) as u32,
            proc_p999_ns: h.quantile_ns(0.999) as u32,
            proc_max_ns: h.max_ns().min(u32::MAX as u64) as u32,
            active_alarms: bits,
            reserved: 0,
            ticks_behind: self.latency_ns / self.period_ns.max(1),
            uptime_ms: (self.now - self.started_ns) / 1_000_000,
        }
    }
}

/// Time between two of the monitor's systemd status lines (`STATUS=`, what `systemctl status
/// sabir-monitor` shows).
pub const SERVICE_LINE_PERIOD_NS: u64 = 2_000_000_000;

/// The status sample `s` in one line for `systemctl status`, written into `out` (cleared
/// first; no allocation once `out` has grown to a line's length).
pub fn service_line(s: &MonitorStatus, out: &mut String) {
    use std::fmt::Write as _;
    out.clear();
    out.push_str("scoring: ");
    let _ = s.write_counters(out);
    if s.active_alarms == 0 {
        out.push_str(", no alarm active");
        return;
    }
    out.push_str(", active:");
    for bit in 0..32 {
        if s.active_alarms & (1 << bit) != 0 {
            let _ = match AlarmKind::from_raw(bit) {
                Some(k) => write!(out, " {k:?}"),
                None => write!(out, " kind {bit}"),
            };
        }
    }
}

//! The calibration a model file stores: its threshold and how it was obtained. Computing one is
//! [`crate::calibration`]'s; the model only carries it.

use serde::{Deserialize, Serialize};

/// A calibrated threshold and how it was obtained (stored in the model file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Alarm when the smoothed NLL reaches this.
    pub threshold: f64,
    /// The bound asked for: P(a normal run alarms) ≤ β.
    pub beta: f64,
    /// Whether the held-out runs were enough for that bound.
    pub bound_holds: bool,
    /// Smoothing window (transitions).
    pub window: usize,
    /// Held-out runs used.
    pub runs: usize,
    /// Their per-run maxima, sorted.
    pub maxima: Vec<f64>,
    /// Where the held-out runs came from.
    pub source: String,
    /// Set when the held-out runs were too few for β and the threshold was extrapolated from
    /// their maxima's upper tail ([`crate::tail`]): the bound then rests on the tail model.
    pub tail: Option<crate::tail::TailFit>,
}

impl Calibration {
    /// How the threshold was obtained, in words (for `models inspect` and reports).
    pub fn method(&self) -> String {
        match (&self.tail, self.bound_holds) {
            (Some(t), _) => format!(
                "extrapolated from the top {} maxima's exponential tail (mean excess {:.3}, free shape estimate {:.2})",
                t.excesses, t.scale, t.shape_estimate
            ),
            (None, true) => "conformal".into(),
            (None, false) => "largest maximum, bound not guaranteed".into(),
        }
    }
}

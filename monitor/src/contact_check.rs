//! The contact check: the needle in the tissue where it has no business, the paper's sweep
//! event itself. Before the insert phase (moving to the ready point, aligning, approaching) the
//! needle stays out of the tissue: the approach stops `approach-gap-mm` before the surface. Once
//! inserting, it is in the tissue on the task's planned insertion line (the insertion pose's
//! point and axis, task parameters of the state). A depth estimate of the software state (from
//! the needle forces, or from the tissue geometry and the encoders) beyond
//! `monitor.contact-check-mm` before insertion, or with the tip (forward kinematics of the
//! encoders) more than `monitor.contact-off-line-mm` off the planned line, raises the detection
//! alarm, naming needle and tissue.
//!
//! It is a rule, not a statistic: in normal running both estimates are exactly zero before
//! insertion, and the tip stays within about 0.16 mm of the line while in the tissue
//! (docs/results.md, the `contact_margins` example), so it takes no share of the false-alarm
//! bound; the evaluation counts its false alarms on fresh normal runs. It reads software variables, so it runs only with a model
//! of the software state (HS, HS10): an HWOnly model stays hardware-only.

use models::DbnModel;
use sabir_protocol::MotionKind;

/// Where the check reads the state vector, and its tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactCheck {
    phase: usize,
    depths: [usize; 2],
    /// The insertion pose: point (mm) and unit axis.
    insertion: [usize; 6],
    /// The tip's position from the encoders, mm.
    tip: [usize; 3],
    depth_mm: f64,
    off_line_mm: f64,
}

/// The check beyond its tolerances at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactBreach {
    /// The larger of the two depth estimates, mm.
    pub depth_mm: f64,
    /// The tip's distance from the planned insertion line, mm (NaN without one).
    pub off_line_mm: f64,
    /// Whether the task was still before its insert phase.
    pub before_insertion: bool,
}

impl ContactCheck {
    /// The check for `model` at a depth tolerance of `depth_mm` and a distance from the
    /// insertion line of `off_line_mm`: `None` if the depth tolerance is not positive (off),
    /// or the model's schema lacks a variable it reads or the model predicts neither depth
    /// estimate (no software state).
    pub fn for_model(model: &DbnModel, depth_mm: f64, off_line_mm: f64) -> Option<Self> {
        if depth_mm.is_nan() || depth_mm <= 0.0 || off_line_mm.is_nan() {
            return None;
        }
        let position = |name: &str| model.schema.variables.iter().position(|v| v.name == name);
        let predicted = |name: &str| {
            let i = position(name)?;
            model.cpds.get(i)?.as_ref().map(|_| i)
        };
        let insertion =
            ["x", "y", "z", "dx", "dy", "dz"].map(|c| position(&format!("insertion_{c}")));
        let tip = ["x", "y", "z"].map(|c| position(&format!("tip_{c}")));
        Some(Self {
            phase: position("phase")?,
            depths: [
                predicted("depth_from_force")?,
                predicted("depth_from_geometry")?,
            ],
            insertion: [
                insertion[0]?,
                insertion[1]?,
                insertion[2]?,
                insertion[3]?,
                insertion[4]?,
                insertion[5]?,
            ],
            tip: [tip[0]?, tip[1]?, tip[2]?],
            depth_mm,
            off_line_mm,
        })
    }

    /// The tip's distance from the planned insertion line in `state`, mm; NaN if the task has
    /// no insertion line (its axis is not a unit vector: no insert task).
    pub fn off_line(&self, state: &[f64]) -> f64 {
        let at = |i: usize| state[self.insertion[i]];
        let axis = [at(3), at(4), at(5)];
        let norm = axis.iter().map(|a| a * a).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-3 {
            return f64::NAN;
        }
        let v: [f64; 3] = std::array::from_fn(|k| state[self.tip[k]] - at(k));
        let along: f64 = (0..3).map(|k| v[k] * axis[k]).sum();
        (0..3)
            .map(|k| (v[k] - along * axis[k]).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// The larger of the two depth estimates in `state`, mm (NaN without them).
    fn depth(&self, state: &[f64]) -> f64 {
        state[self.depths[0]].max(state[self.depths[1]])
    }

    /// Whether the task of `state` is still before its insert phase (ready, align, approach).
    fn before_insertion(&self, state: &[f64]) -> bool {
        [MotionKind::Ready, MotionKind::Align, MotionKind::Approach]
            .iter()
            .any(|&k| state[self.phase] == f64::from(k as u32))
    }

    /// How far `state` is from a breach, on the scale where 1 is the tolerance: the depth over
    /// its tolerance before insertion, the smaller of that and the distance from the line over
    /// its tolerance after (0 without a depth estimate or, after insertion began, without a
    /// planned line). Above 1 exactly when [`Self::check`] finds a breach, ties aside.
    pub fn ratio(&self, state: &[f64]) -> f64 {
        let depth_mm = self.depth(state);
        if depth_mm.is_nan() {
            return 0.0;
        }
        let depth = depth_mm / self.depth_mm;
        if self.before_insertion(state) {
            return depth;
        }
        let off_line = self.off_line(state) / self.off_line_mm;
        if off_line.is_nan() {
            0.0
        } else {
            depth.min(off_line)
        }
    }

    /// Whether `state` has the needle in the tissue before insertion or off the planned line.
    /// No allocation.
    pub fn check(&self, state: &[f64]) -> Option<ContactBreach> {
        let depth_mm = self.depth(state);
        if depth_mm.is_nan() || depth_mm <= self.depth_mm {
            return None;
        }
        let before_insertion = self.before_insertion(state);
        let off_line_mm = self.off_line(state);
        (before_insertion || off_line_mm > self.off_line_mm).then_some(ContactBreach {
            depth_mm,
            off_line_mm,
            before_insertion,
        })
    }
}

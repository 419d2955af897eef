//! The contact check: the needle in the tissue before the task's insertion, the paper's sweep
//! event itself. Before the insert phase (moving to the ready point, aligning, approaching) the
//! needle has no business inside the tissue: the approach stops `approach-gap-mm` before the
//! surface. A depth estimate of the software state (from the needle forces, or from the tissue
//! geometry and the encoders) beyond `monitor.contact-check-mm` in those phases raises the
//! detection alarm, naming needle and tissue.
//!
//! It is a rule, not a statistic: in normal running both estimates are exactly zero in those
//! phases (the controller's fault tests assert it), so it adds no false alarms while the
//! smoothed NLL and the CUSUMs keep their bound. It reads software variables, so it runs only
//! with a model of the software state (HS, HS10): an HWOnly model stays hardware-only.

use models::DbnModel;
use sabir_protocol::MotionKind;

/// Where the check reads the state vector, and its tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactCheck {
    phase: usize,
    depths: [usize; 2],
    tolerance_mm: f64,
}

/// The check beyond its tolerance at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactBreach {
    /// The larger of the two depth estimates, mm.
    pub depth_mm: f64,
    /// The tolerance it exceeds, mm.
    pub tolerance_mm: f64,
}

impl ContactCheck {
    /// The check for `model` at `tolerance_mm`: `None` if the tolerance is not positive (off),
    /// or the model's schema has no phase or the model predicts neither depth estimate (no
    /// software state).
    pub fn for_model(model: &DbnModel, tolerance_mm: f64) -> Option<Self> {
        if tolerance_mm.is_nan() || tolerance_mm <= 0.0 {
            return None;
        }
        let position = |name: &str| model.schema.variables.iter().position(|v| v.name == name);
        let predicted = |name: &str| {
            let i = position(name)?;
            model.cpds.get(i)?.as_ref().map(|_| i)
        };
        Some(Self {
            phase: position("phase")?,
            depths: [
                predicted("depth_from_force")?,
                predicted("depth_from_geometry")?,
            ],
            tolerance_mm,
        })
    }

    /// Whether `state` has the needle in the tissue before insertion. No allocation.
    pub fn check(&self, state: &[f64]) -> Option<ContactBreach> {
        let before_insertion = [MotionKind::Ready, MotionKind::Align, MotionKind::Approach]
            .iter()
            .any(|&k| state[self.phase] == f64::from(k as u32));
        if !before_insertion {
            return None;
        }
        let depth_mm = state[self.depths[0]].max(state[self.depths[1]]);
        (depth_mm > self.tolerance_mm).then_some(ContactBreach {
            depth_mm,
            tolerance_mm: self.tolerance_mm,
        })
    }
}

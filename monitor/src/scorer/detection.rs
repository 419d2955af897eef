//! The detection condition: which statistics it holds, whether it holds, how far it is from
//! holding (the margin a ROC of the whole detector ranks), and the cause a raised detection
//! names.

use models::group_cusum::GroupCrossing;
use models::rate_check::RateCrossing;
use models::relation_check::RelationCrossing;

use sabir_protocol::Cause;

use super::Scorer;
use crate::contact_check::ContactBreach;
use crate::explanation::explain;

impl Scorer {
    /// What the detection condition holds for this model and configuration, for the start-up
    /// log: the smoothed NLL always, then each armed check.
    pub fn detectors(&self) -> Vec<&'static str> {
        let mut d = vec!["smoothed NLL"];
        if self.cusum.is_some() {
            d.push("per-group CUSUMs");
        }
        if self.rate.is_some() {
            d.push("rate checks");
        }
        if self.relation.is_some() {
            d.push("drive checks");
        }
        if self.contact.is_some() {
            d.push("contact check");
        }
        d
    }

    /// The group whose CUSUM is beyond its threshold after the last transition, if any
    /// ([`models::group_cusum`]; never for a model without them).
    pub fn cusum_crossing(&self) -> Option<GroupCrossing> {
        self.cusum_crossing
    }

    /// The rate check beyond its threshold after the last state, if any
    /// ([`models::rate_check`]; never for a model without them).
    pub fn rate_crossing(&self) -> Option<RateCrossing> {
        self.rate_crossing
    }

    /// The relation check (a motor's drive) beyond its threshold after the last state, if any
    /// ([`models::relation_check`]; never for a model without them).
    pub fn relation_crossing(&self) -> Option<RelationCrossing> {
        self.relation_crossing
    }

    /// Says that the plant held an earlier motor command over the period before the next state
    /// (its hardware sample's `applied_command_tick` is not the tick before: the command was
    /// late). The drive checks leave that state's residual out: the current follows a voltage
    /// other than the one the state holds. For the next [`Scorer::process`] only.
    pub fn note_held_command(&mut self) {
        self.command_held = true;
    }

    /// The contact check beyond its tolerance at the last state, if any
    /// ([`crate::contact_check`]; never when it is off or the model has no software state).
    pub fn contact_breach(&self) -> Option<ContactBreach> {
        self.contact_breach
    }

    /// Whether the detection condition holds after the last state: the smoothed NLL at or
    /// above its threshold (window full), a group's CUSUM, a rate check or a relation check
    /// beyond its threshold, or the needle in the tissue before insertion or off its planned line. What
    /// the latch raises, updates and clears on.
    pub fn detection_condition(&self) -> bool {
        (self.smoother.is_warm() && self.smoother.mean() >= self.threshold)
            || self.cusum_crossing.is_some()
            || self.rate_crossing.is_some()
            || self.relation_crossing.is_some()
            || self.contact_breach.is_some()
    }

    /// How far the detection condition is from holding after the last state, on one scale
    /// for every statistic it reads: 1 at each one's threshold, the largest of them (the
    /// condition holds exactly when this is at least 1, ties at a threshold aside). NaN before
    /// the window is full. What a ROC of the monitor's whole detector ranks: scaling every
    /// threshold by one factor.
    ///
    /// The CUSUMs, rate checks, drive checks and the contact check are each their statistic
    /// over its threshold. The smoothed NLL has no zero to divide by (it is a log density), so
    /// it is measured from the window's expected NLL `E` (the smoothed NLL less the window's
    /// summed excess, [`Self::window_excess`]): `(smoothed − E) / (threshold − E)`, which is 1
    /// at the threshold and 0 where the window scores as the model expects. No allocation.
    pub fn detection_margin(&mut self) -> f64 {
        if !self.smoother.is_warm() {
            return f64::NAN;
        }
        let smoothed = self.smoother.mean();
        let excess: f64 = self.window_excess.means().iter().sum();
        let expected = smoothed - excess;
        let room = self.threshold - expected;
        let mut margin = if room > 0.0 {
            excess / room
        } else if smoothed >= self.threshold {
            f64::INFINITY
        } else {
            0.0
        };
        if let Some(c) = &self.cusum {
            margin = margin.max(c.largest_ratio(&self.cusum_state));
        }
        if let Some((check, state)) = &self.rate {
            margin = margin.max(state.largest_ratio(check));
        }
        if let Some((check, state)) = &self.relation {
            margin = margin.max(state.largest_ratio(check));
        }
        if let (Some(c), Some(state)) = (&self.contact, self.last_state()) {
            margin = margin.max(c.ratio(state));
        }
        margin
    }

    /// Sets the explanation of a detection being raised now: the window's excess per variable,
    /// and the motor or subsystem it names.
    pub(super) fn explain_raise(&mut self) {
        // Whichever statistic raised it. Not the group whose CUSUM crossed first: the
        // kinematics' CUSUM (every encoder feeds the tip and Jacobian) often crosses
        // before the faulted motor's, and the window's excess named the faulted motor
        // in 78 of 86 motor-fault detections against 53 (docs/results.md).
        self.detection_why = explain(self.window_excess.means(), &self.predicted);
        // A task whose parameters are outside the training envelope (its alarm is
        // raised): the model has never seen where its targets take the robot, and the
        // window's excess is the motors driven there (out of reach, into their limits),
        // not a motor's fault: the kinematics...
        if self.outside.is_active() {
            self.detection_why.cause = Cause::Kinematics;
        }
        // ...and the needle in the tissue before insertion or off its line is needle
        // and tissue, whatever else the window holds...
        if self.contact_breach.is_some() {
            self.detection_why.cause = Cause::NeedleTissue;
        }
        // ...unless a motor's drive breaks its electrical relation (current against
        // voltage and speed, which no load changes): that motor...
        if let Some(c) = self.relation_crossing
            && let Some(cause) = Cause::from_raw(c.tag)
        {
            self.detection_why.cause = cause;
        }
        // ...unless a joint's encoder parts from its tachometer at once: the sensors
        // disagree on that motor directly, and a broken encoder moves the tip the
        // kinematics compute (off the line, into the tissue) with it.
        if let Some(c) = self.rate_crossing
            && let Some(cause) = Cause::from_raw(c.tag)
        {
            self.detection_why.cause = cause;
        }
    }
}

//! The training envelope: the range each task parameter (a variable of the parameter group) took
//! in the training data while a task ran. A task whose parameters fall outside it asks the model
//! about states it never saw; the monitor flags it when the task's parameters first appear,
//! before any motion, whatever the delegator's own checks let through.
//!
//! Rows count only while the gate variable (for SABiR the task's action code) is non-zero, so
//! the idle pose between tasks does not widen the envelope. The allowed range is the observed
//! one widened by [`ENVELOPE_MARGIN`] of its span on each side: a fresh task drawn like the
//! training tasks falls outside the observed range by about a span over the number of training
//! tasks at most, far inside the margin.

use serde::{Deserialize, Serialize};

use crate::data::{Dataset, Trajectory};
use crate::schema::{Group, Schema};

/// How far beyond the observed range a parameter is still inside the envelope, as a fraction of
/// the range's span.
pub const ENVELOPE_MARGIN: f64 = 0.1;

/// The smallest span a parameter's range counts with, relative to its magnitude (a parameter
/// constant in training allows rounding, not a change).
const MIN_RELATIVE_SPAN: f64 = 1e-6;

/// The range of each task parameter in the training data, stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// The variable that says a task runs (non-zero), if any: outside a task nothing is checked.
    pub gate: Option<u16>,
    /// The parameters, by state-vector index.
    pub variables: Vec<u16>,
    /// Each parameter's smallest training value.
    pub low: Vec<f64>,
    /// Each parameter's largest training value.
    pub high: Vec<f64>,
    /// Training rows the ranges were taken from.
    pub rows: u64,
}

/// A parameter outside the envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// The parameter, by state-vector index.
    pub variable: u16,
    /// Its value.
    pub value: f64,
    /// The allowed bound it crossed.
    pub bound: f64,
    /// The allowed range (observed range with the margin).
    pub allowed: (f64, f64),
    /// How far beyond the bound, in spans of the observed range.
    pub spans_outside: f64,
}

impl Envelope {
    /// The allowed range of parameter `k` (of [`Self::variables`]).
    pub fn allowed(&self, k: usize) -> (f64, f64) {
        let (lo, hi) = (self.low[k], self.high[k]);
        let span = self.span(k);
        (lo - ENVELOPE_MARGIN * span, hi + ENVELOPE_MARGIN * span)
    }

    fn span(&self, k: usize) -> f64 {
        let (lo, hi) = (self.low[k], self.high[k]);
        (hi - lo).max(MIN_RELATIVE_SPAN * (1.0 + lo.abs().max(hi.abs())))
    }

    /// The parameter of `state` furthest outside the envelope, if any and if a task runs. No
    /// allocation.
    pub fn check(&self, state: &[f64]) -> Option<Violation> {
        if let Some(g) = self.gate
            && state.get(g as usize).is_none_or(|&v| v == 0.0)
        {
            return None;
        }
        let mut worst: Option<Violation> = None;
        for (k, &var) in self.variables.iter().enumerate() {
            let value = *state.get(var as usize)?;
            let (lo, hi) = self.allowed(k);
            let bound = if value < lo {
                lo
            } else if value > hi {
                hi
            } else {
                continue;
            };
            let spans_outside = (value - bound).abs() / self.span(k);
            if worst.is_none_or(|w| spans_outside > w.spans_outside) {
                worst = Some(Violation {
                    variable: var,
                    value,
                    bound,
                    allowed: (lo, hi),
                    spans_outside,
                });
            }
        }
        worst
    }
}

/// Accumulates an [`Envelope`] from training rows.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopeBuilder {
    gate: Option<u16>,
    variables: Vec<u16>,
    low: Vec<f64>,
    high: Vec<f64>,
    rows: u64,
}

impl EnvelopeBuilder {
    /// For the parameter-group variables of `schema`, counting rows where variable `gate` is
    /// non-zero (every row without one).
    pub fn new(schema: &Schema, gate: Option<usize>) -> Self {
        let variables: Vec<usize> = (0..schema.len())
            .filter(|&i| schema.variables[i].group == Group::Parameter)
            .collect();
        Self::of_variables(&variables, gate)
    }

    /// For the given variables (state-vector indices), counting rows where variable `gate` is
    /// non-zero (every row without one).
    pub fn of_variables(variables: &[usize], gate: Option<usize>) -> Self {
        let variables: Vec<u16> = variables.iter().map(|&i| i as u16).collect();
        let n = variables.len();
        Self {
            gate: gate.map(|g| g as u16),
            variables,
            low: vec![f64::INFINITY; n],
            high: vec![f64::NEG_INFINITY; n],
            rows: 0,
        }
    }

    /// Folds in one row (rows with a non-finite parameter are skipped).
    pub fn add_row(&mut self, row: &[f64]) {
        if let Some(g) = self.gate
            && row.get(g as usize).is_none_or(|&v| v == 0.0)
        {
            return;
        }
        if self
            .variables
            .iter()
            .any(|&v| row.get(v as usize).is_none_or(|x| !x.is_finite()))
        {
            return;
        }
        for (k, &v) in self.variables.iter().enumerate() {
            let x = row[v as usize];
            self.low[k] = self.low[k].min(x);
            self.high[k] = self.high[k].max(x);
        }
        self.rows += 1;
    }

    /// Folds in every row of a trajectory.
    pub fn add_trajectory(&mut self, t: &Trajectory) {
        for r in 0..t.len() {
            self.add_row(t.row(r));
        }
    }

    /// The envelope of every parameter-group variable over every row of `data` (no gate).
    pub fn of_dataset(data: &Dataset) -> Option<Envelope> {
        let mut builder = Self::new(&data.schema, None);
        data.trajectories
            .iter()
            .for_each(|t| builder.add_trajectory(t));
        builder.finish()
    }

    /// Folds in another builder's rows (same schema and gate).
    pub fn merge(&mut self, other: &EnvelopeBuilder) {
        for k in 0..self.variables.len().min(other.variables.len()) {
            self.low[k] = self.low[k].min(other.low[k]);
            self.high[k] = self.high[k].max(other.high[k]);
        }
        self.rows += other.rows;
    }

    /// The envelope, `None` without parameters or without a single counted row.
    pub fn finish(self) -> Option<Envelope> {
        (self.rows > 0 && !self.variables.is_empty()).then_some(Envelope {
            gate: self.gate,
            variables: self.variables,
            low: self.low,
            high: self.high,
            rows: self.rows,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::VariableSpec;

    fn schema() -> Schema {
        let v = |name: &str, group| VariableSpec {
            name: name.into(),
            group,
            unit: "1".into(),
        };
        Schema::new(vec![
            v("target", Group::Parameter),
            v("action", Group::Software),
            v("position", Group::Hardware),
        ])
    }

    #[test]
    fn the_envelope_is_the_task_rows_range_with_its_margin() {
        let mut b = EnvelopeBuilder::new(&schema(), Some(1));
        b.add_row(&[0.0, 0.0, 5.0]); // idle: not counted
        for target in [10.0, 14.0, 12.0] {
            b.add_row(&[target, 1.0, 3.0]);
        }
        let e = b.finish().unwrap();
        assert_eq!((e.variables.clone(), e.rows), (vec![0], 3));
        assert_eq!(e.allowed(0), (9.6, 14.4));
        // Inside, and idle with any value: nothing.
        assert_eq!(e.check(&[14.3, 1.0, 0.0]), None);
        assert_eq!(e.check(&[500.0, 0.0, 0.0]), None);
        // Outside: the bound, the allowed range and how far.
        let v = e.check(&[18.4, 1.0, 0.0]).unwrap();
        assert_eq!((v.variable, v.bound), (0, 14.4));
        assert!((v.spans_outside - 1.0).abs() < 1e-12);
        assert_eq!(e.check(&[9.0, 2.0, 0.0]).unwrap().bound, 9.6);
    }

    #[test]
    fn a_constant_parameter_allows_rounding_only_and_no_rows_give_no_envelope() {
        let mut b = EnvelopeBuilder::new(&schema(), None);
        assert!(b.clone().finish().is_none());
        b.add_row(&[2.0, 0.0, 0.0]);
        let e = b.finish().unwrap();
        assert_eq!(e.check(&[2.0 + 1e-9, 0.0, 0.0]), None);
        assert!(e.check(&[2.001, 0.0, 0.0]).is_some());
    }
}

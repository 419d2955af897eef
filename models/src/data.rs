//! Trajectories of per-tick state vectors, and the transitions they contain. Transitions are
//! never paired across trajectory boundaries.

use crate::schema::Schema;

/// One trajectory: `rows` state vectors of `width` values, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    width: usize,
    values: Vec<f64>,
}

/// Why data was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DataError {
    /// A row has the wrong number of values.
    #[error("row of {got} values where the schema has {expected}")]
    Width {
        /// Values given.
        got: usize,
        /// Schema width.
        expected: usize,
    },
    /// A value is NaN or infinite.
    #[error("non-finite value at row {row}, variable {variable}")]
    NotFinite {
        /// Row index.
        row: usize,
        /// Variable index.
        variable: usize,
    },
}

impl Trajectory {
    /// An empty trajectory of `width` variables.
    pub fn new(width: usize) -> Self {
        Self {
            width,
            values: Vec::new(),
        }
    }

    /// Appends a row; refuses a wrong width or non-finite values.
    pub fn push(&mut self, row: &[f64]) -> Result<(), DataError> {
        if row.len() != self.width {
            return Err(DataError::Width {
                got: row.len(),
                expected: self.width,
            });
        }
        if let Some(v) = row.iter().position(|x| !x.is_finite()) {
            return Err(DataError::NotFinite {
                row: self.len(),
                variable: v,
            });
        }
        self.values.extend_from_slice(row);
        Ok(())
    }

    /// A trajectory of `width` variables from row-major `values`, **without** the finiteness
    /// check of [`Self::push`]: recordings of incidents hold the invalid samples that raised
    /// them. Check [`Self::first_non_finite`] before training on it.
    pub fn from_raw(width: usize, values: Vec<f64>) -> Result<Self, DataError> {
        if width == 0 || !values.len().is_multiple_of(width) {
            return Err(DataError::Width {
                got: values.len() % width.max(1),
                expected: width,
            });
        }
        Ok(Self { width, values })
    }

    /// The first NaN or infinite value, as (row, variable).
    pub fn first_non_finite(&self) -> Option<(usize, usize)> {
        let k = self.values.iter().position(|v| !v.is_finite())?;
        Some((k / self.width, k % self.width))
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.values.len() / self.width.max(1)
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Row `t`.
    pub fn row(&self, t: usize) -> &[f64] {
        &self.values[t * self.width..(t + 1) * self.width]
    }

    /// Number of variables per row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// The transitions `(row t, row t + lag)` inside this trajectory.
    pub fn transitions(&self, lag: usize) -> impl Iterator<Item = (&[f64], &[f64])> {
        let n = self.len();
        (0..n.saturating_sub(lag)).map(move |t| (self.row(t), self.row(t + lag)))
    }
}

/// Trajectories of one schema.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The schema of every row.
    pub schema: Schema,
    /// The trajectories.
    pub trajectories: Vec<Trajectory>,
}

impl Dataset {
    /// An empty dataset.
    pub fn new(schema: Schema) -> Self {
        Self {
            schema,
            trajectories: Vec::new(),
        }
    }

    /// Number of `lag`-step transitions in all trajectories.
    pub fn transition_count(&self, lag: usize) -> usize {
        self.trajectories
            .iter()
            .map(|t| t.len().saturating_sub(lag))
            .sum()
    }
}

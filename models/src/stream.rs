//! Training without holding the data: what training needs from a dataset is the transition
//! moments (for the linear CPDs and Sparse Candidate) and a sample of transitions (for the trees
//! and their pruning). [`TrainingInput`] is built one trajectory at a time, in any order and from
//! any thread, so hundreds of simulated or recorded trajectories never sit in memory together.
//!
//! Determinism: trajectory `i`'s moments and sampled rows are kept under `i` and combined in
//! index order by [`TrainingInputBuilder::finish`], so the result does not depend on the order
//! in which trajectories arrive.

use std::sync::Mutex;

use crate::data::{Dataset, Trajectory};
use crate::envelope::{Envelope, EnvelopeBuilder};
use crate::moments::Moments;
use crate::relation_check::{FittedRelation, Relation, RelationMoments};
use crate::schema::Schema;

/// Sampled transitions `(x_t, x_{t+lag})`, row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransitionSample {
    /// Values per state vector.
    pub width: usize,
    /// Earlier states, `len × width`.
    pub x: Vec<f64>,
    /// Later states, `len × width`.
    pub y: Vec<f64>,
}

impl TransitionSample {
    /// An empty sample of states of `width` values.
    pub fn new(width: usize) -> Self {
        Self {
            width,
            x: Vec::new(),
            y: Vec::new(),
        }
    }

    /// Adds one transition.
    pub fn push(&mut self, x: &[f64], y: &[f64]) {
        self.x.extend_from_slice(x);
        self.y.extend_from_slice(y);
    }

    /// Appends another sample.
    pub fn append(&mut self, other: &TransitionSample) {
        self.x.extend_from_slice(&other.x);
        self.y.extend_from_slice(&other.y);
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.x.len() / self.width.max(1)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Transition `k`.
    pub fn get(&self, k: usize) -> (&[f64], &[f64]) {
        let w = self.width;
        (&self.x[k * w..(k + 1) * w], &self.y[k * w..(k + 1) * w])
    }

    /// Every transition.
    pub fn iter(&self) -> impl Iterator<Item = (&[f64], &[f64])> {
        (0..self.len()).map(|k| self.get(k))
    }

    /// About one in `stride` transitions of `trajectory`, each kept with probability
    /// `1/stride` by a generator seeded with `seed`. Random rather than every `stride`-th: a
    /// fixed stride aliases with periodic variables (a stride of 200 sees one phase of a
    /// 20-tick control cycle only).
    pub fn of_trajectory(trajectory: &Trajectory, lag: usize, stride: usize, seed: u64) -> Self {
        let mut s = Self::new(trajectory.width());
        let mut rng = SplitMix(seed ^ 0x5A3D_1E00_F00D_CAFE);
        let stride = stride.max(1) as u64;
        for (x, y) in trajectory.transitions(lag) {
            if stride == 1 || rng.next().is_multiple_of(stride) {
                s.push(x, y);
            }
        }
        s
    }

    /// About `max_rows` transitions of `data`, sampled at random (seeded by trajectory index).
    pub fn of_dataset(data: &Dataset, lag: usize, max_rows: usize) -> Self {
        let stride = data.transition_count(lag).div_ceil(max_rows.max(1)).max(1);
        let mut s = Self::new(data.schema.len());
        for (i, t) in data.trajectories.iter().enumerate() {
            s.append(&Self::of_trajectory(t, lag, stride, i as u64));
        }
        s
    }
}

/// SplitMix64, the sampler's generator: tiny, seedable, good enough for subsampling.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// What training needs: moments of every transition and a sample for the trees.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingInput {
    /// The schema of every trajectory.
    pub schema: Schema,
    /// Transition lag.
    pub lag: usize,
    /// Moments of all transitions.
    pub moments: Moments,
    /// Sampled transitions.
    pub sample: TransitionSample,
    /// Trajectories folded in.
    pub trajectories: usize,
    /// The task parameters' ranges over the rows folded in ([`crate::envelope`]).
    pub envelope: Option<Envelope>,
    /// The relations asked for, fitted on every row folded in ([`crate::relation_check`]);
    /// `None` when none were asked for or they cannot be fitted.
    pub relations: Option<Vec<FittedRelation>>,
}

impl TrainingInput {
    /// From a dataset in memory, sampling about `max_rows` transitions.
    pub fn of_dataset(data: &Dataset, lag: usize, max_rows: usize, threads: usize) -> Self {
        Self {
            schema: data.schema.clone(),
            lag,
            moments: Moments::of_dataset_parallel(data, lag, threads),
            sample: TransitionSample::of_dataset(data, lag, max_rows),
            trajectories: data.trajectories.len(),
            envelope: EnvelopeBuilder::of_dataset(data),
            relations: None,
        }
    }
}

/// Builds a [`TrainingInput`] from trajectories handed in one at a time.
pub struct TrainingInputBuilder {
    schema: Schema,
    lag: usize,
    stride: usize,
    envelope: Option<(Vec<usize>, Option<usize>)>,
    relations: Vec<Relation>,
    parts: Vec<Mutex<Option<Part>>>,
}

/// What one trajectory contributes.
type Part = (Moments, TransitionSample, EnvelopeBuilder, RelationMoments);

impl TrainingInputBuilder {
    /// For `count` trajectories of `schema`, keeping about one in `stride` transitions of each.
    pub fn new(schema: Schema, lag: usize, count: usize, stride: usize) -> Self {
        Self {
            schema,
            lag,
            stride: stride.max(1),
            envelope: None,
            relations: Vec::new(),
            parts: (0..count).map(|_| Mutex::new(None)).collect(),
        }
    }

    /// Also fits `relations` on every row folded in ([`TrainingInput::relations`]).
    pub fn with_relations(mut self, relations: Vec<Relation>) -> Self {
        self.relations = relations;
        self
    }

    /// Takes the envelope's ranges of `variables` (state-vector indices) from the rows where
    /// variable `gate` is non-zero (while a task runs), instead of every parameter-group
    /// variable's over every row.
    pub fn with_envelope(mut self, variables: Vec<usize>, gate: usize) -> Self {
        self.envelope = Some((variables, Some(gate)));
        self
    }

    /// The stride that keeps about `max_rows` of `count` trajectories of about `rows_each` rows.
    pub fn stride_for(count: usize, rows_each: usize, max_rows: usize) -> usize {
        (count * rows_each).div_ceil(max_rows.max(1)).max(1)
    }

    /// Folds in trajectory `index` (callable from several threads).
    pub fn add(&self, index: usize, trajectory: &Trajectory) {
        let moments = Moments::of_trajectory(trajectory, self.lag);
        let sample =
            TransitionSample::of_trajectory(trajectory, self.lag, self.stride, index as u64);
        let mut envelope = self.envelope_builder();
        envelope.add_trajectory(trajectory);
        let relations = RelationMoments::of_trajectory(&self.relations, trajectory);
        *self.parts[index].lock().expect("no poison") =
            Some((moments, sample, envelope, relations));
    }

    fn envelope_builder(&self) -> EnvelopeBuilder {
        match &self.envelope {
            Some((variables, gate)) => EnvelopeBuilder::of_variables(variables, *gate),
            None => EnvelopeBuilder::new(&self.schema, None),
        }
    }

    /// Combines what was added, in index order (indices never added are skipped).
    pub fn finish(self) -> TrainingInput {
        let width = self.schema.len();
        let mut moments = Moments::empty(width);
        let mut sample = TransitionSample::new(width);
        let mut trajectories = 0;
        let mut envelope = self.envelope_builder();
        let mut relations = RelationMoments::empty(&self.relations);
        for part in self.parts {
            if let Some((m, s, e, r)) = part.into_inner().expect("no poison") {
                moments.merge(&m);
                sample.append(&s);
                envelope.merge(&e);
                relations.merge(&r);
                trajectories += 1;
            }
        }
        TrainingInput {
            schema: self.schema,
            lag: self.lag,
            moments,
            sample,
            trajectories,
            envelope: envelope.finish(),
            relations: relations.fit(&self.relations),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::{Group, VariableSpec};

    #[test]
    fn streamed_input_equals_the_in_memory_one_whatever_the_arrival_order() {
        let schema = Schema::new(
            (0..3)
                .map(|i| VariableSpec {
                    name: format!("v{i}"),
                    group: Group::Hardware,
                    unit: "1".into(),
                })
                .collect(),
        );
        let mut data = Dataset::new(schema.clone());
        for k in 0..5 {
            let mut t = Trajectory::new(3);
            for i in 0..(900 + 100 * k) {
                let x = i as f64 * 0.01;
                t.push(&[x.sin(), (x * k as f64).cos(), 1.0 + x]).unwrap();
            }
            data.trajectories.push(t);
        }
        // v2 against v0 now and a step back: fitted on every row, whatever the arrival order.
        let relation = crate::relation_check::Relation {
            name: "v2".into(),
            tag: 0,
            target: 2,
            inputs: vec![
                crate::relation_check::RelationInput {
                    variable: 0,
                    lag: 0,
                },
                crate::relation_check::RelationInput {
                    variable: 0,
                    lag: 1,
                },
            ],
        };
        let builder = TrainingInputBuilder::new(schema, 1, 5, 7).with_relations(vec![relation]);
        for i in [3, 0, 4, 1, 2] {
            builder.add(i, &data.trajectories[i]);
        }
        let streamed = builder.finish();
        let fitted = streamed.relations.as_ref().expect("fitted");
        let rows: usize = data.trajectories.iter().map(|t| t.len() - 1).sum();
        assert_eq!(fitted[0].rows, rows as u64);
        let direct = Moments::of_dataset(&data, 1);
        assert_eq!(streamed.trajectories, 5);
        assert_eq!(streamed.moments.count, direct.count);
        assert!((streamed.moments.comoment.clone() - &direct.comoment).amax() < 1e-8);
        // About one in 7 transitions of each trajectory, trajectories in index order, and
        // exactly the sample of the in-memory path.
        let total = direct.count as f64;
        let n = streamed.sample.len() as f64;
        assert!(
            (n - total / 7.0).abs() < 4.0 * (total / 7.0).sqrt(),
            "{n} of {total}"
        );
        let first = TransitionSample::of_trajectory(&data.trajectories[0], 1, 7, 0);
        assert_eq!(streamed.sample.get(0), first.get(0));
        assert_eq!(
            streamed.sample,
            TransitionSample::of_dataset(&data, 1, direct.count / 7)
        );
        // A periodic variable is seen in every phase.
        let mut t = Trajectory::new(1);
        for i in 0..40_000 {
            t.push(&[(i % 20) as f64]).unwrap();
        }
        let s = TransitionSample::of_trajectory(&t, 1, 200, 3);
        let mut phases: Vec<u64> = s.iter().map(|(x, _)| x[0] as u64).collect();
        phases.sort_unstable();
        phases.dedup();
        assert_eq!(phases.len(), 20, "every phase sampled");
    }
}

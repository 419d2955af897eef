//! Dynamic Bayesian network models of a robot's joint hardware and software state, robot-
//! agnostic: the library sees a schema of named variables in three groups (parameter, software,
//! hardware) and trajectories of state vectors.
//!
//! - [`schema`]: variables and the schema hash that models and data are checked by.
//! - [`data`]: trajectories and their transitions (never paired across trajectories).
//! - [`moments`]: chunked, centred transition moments.
//! - [`linear`]: linear-Gaussian CPDs fitted in standardized coordinates.
//! - [`lookahead`]: direct multi-step prediction, `Pr(y_{t+k} | x_t)` per horizon, for the
//!   paper's k-step prediction without iterating (so without divergence); [`compiled_lookahead`]
//!   packs it for the monitor's per-point work.
//! - [`structure`]: Sparse Candidate parent selection.
//! - [`parallel`]: work over scoped threads, results in order.
//! - [`model`]: the trained DBN (HS, HS10, HWOnly): scoring, prediction, rollouts.
//! - [`compiled`]: a model's CPDs packed into contiguous arrays for the monitor's per-tick scoring.
//! - [`training`]: how a model is trained (Sparse Candidate, linear CPDs, model trees).
//! - [`tree`]: regression-tree CPDs with linear-Gaussian leaves, the simulator as oracle.
//! - [`file`]: model files (our header, a checksum, postcard).
//! - [`validate`]: what a model must mean before it may score (checked on every load).
//! - [`smoothing`]: the 50-step smoothed score.
//! - [`envelope`]: the task parameters' ranges in the training data, checked online.
//! - [`group_cusum`]: per-group CUSUMs of the excess NLL, detection beside the smoothed NLL.
//! - [`maxima`]: thresholds from per-run maxima (split conformal, tail extrapolation).
//! - [`calibration`]: thresholds from normal data with a bound on false alarms per run
//!   ([`calibrated`]: what a model file stores of it).
//! - [`recording`]: MCAP recordings of state vectors, scores, events and ground truth.
//! - [`stream`]: training input streamed from a source of trajectories.

pub mod calibrated;
pub mod calibration;
pub mod compiled;
pub mod compiled_lookahead;
pub mod data;
pub mod envelope;
pub mod file;
pub mod group_cusum;
pub mod linear;
pub mod lookahead;
pub mod maxima;
pub mod model;
pub mod moments;
pub mod parallel;
pub mod rate_check;
pub mod recording;
pub mod relation_check;
pub mod schema;
pub mod smoothing;
pub mod stream;
pub mod structure;
pub mod tail;
pub mod training;
pub mod tree;
pub mod validate;

pub use data::{DataError, Dataset, Trajectory};
pub use model::{Cpd, DbnModel, ModelKind, TrainingManifest};
pub use schema::{Group, Schema, VariableSpec};
pub use structure::SearchSettings;
pub use training::TrainError;

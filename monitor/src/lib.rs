//! The online safety monitor: the product's core. It joins the hardware and software samples of
//! each tick into the state vector, scores every transition with a trained DBN, keeps the 50-step
//! smoothed NLL and raises alarms the task delegator acts on.
//!
//! - [`analysis`]: the one scoring path, live and replayed: the scorer, the lookahead
//!   predictor under the plan in force, the flight recorder.
//! - [`scorer`]: the pure core (scoring, smoothing, latched alarms), no IPC.
//! - [`explanation`]: why a detection fired: each variable's excess NLL over the smoothing
//!   window and the motor or subsystem it points at.
//! - [`contact_check`]: the needle in the tissue before insertion (the sweep itself), a rule
//!   beside the statistics.
//! - [`arming`]: whether the scorer may start (a calibrated model, a finite threshold, the
//!   calibration's window and tick period): the monitor fails closed.
//! - [`sabir_schema`]: the state schema and the join of the two samples.
//! - [`histogram`]: per-tick processing-time histogram.
//! - [`pass_profile`]: where a slow pass of the loop spent its time.
//! - [`phase_costs`]: what each phase of the per-tick work costs (for the real-time bench).
//! - [`mailbox`]: hand-offs to worker threads that the real-time loop never waits on.
//! - [`foresight`]: online prediction with the model's lookahead predictor (the default).
//! - [`predictor`]: k-step mean rollouts scored against the planned reference.
//! - [`tip_lookahead`]: the tip-deviation targets and features of the direct k-step predictor
//!   (`models::lookahead`), shared with training.
//! - [`recorder`]: the flight recorder and incident files.
//! - [`session_record`]: session recordings (every scored state, scores, plans and alarms).
//! - [`replay`]: `monitor replay`, a recording through the daemon's scoring path.
//! - [`resident`]: buffers whose pages are mapped at start-up, not on the 2 kHz path.
//! - [`daemon`]: the `monitor run` process (its loop in `daemon/run.rs`; ports, the intake, the
//!   stale-input watch, the alarm stream, the heartbeat, the status sample and the prediction
//!   worker in files of their own)
//!   and `monitor watch`.
//!
//! The real-time benchmark is `benches/realtime.rs` (the three processes at 2 kHz).

pub mod analysis;
pub mod arming;
pub mod contact_check;
pub mod daemon;
pub mod explanation;
pub mod foresight;
pub mod histogram;
pub mod mailbox;
pub mod pass_profile;
pub mod phase_costs;
pub mod predictor;
pub mod recorder;
pub mod replay;
pub mod resident;
pub mod sabir_schema;
pub mod scorer;
pub mod session_record;
pub mod tip_lookahead;

//! The prediction worker: k-step rollouts on a thread of their own, fed by the scoring loop
//! through mailboxes it never waits on.

use std::sync::Arc;

use sabir_protocol::PlannedMotion;
use sabir_protocol::schema::STATE_LEN;
use sabir_protocol::time::monotonic_ns;

use crate::mailbox::Mailbox;
use crate::predictor::{Prediction, Predictor};

/// A rollout request: the tick, its state, and the plan in force.
pub type PredictRequest = (u64, [f64; STATE_LEN], PlannedMotion);
/// A rollout result: the tick it started from, the prediction, and how long it took (ns).
pub type PredictResult = (u64, Prediction, u64);
/// The scoring loop's ends of the prediction worker: requests, results, and the thread.
pub type PredictorHandle = (
    Arc<Mailbox<PredictRequest>>,
    Arc<Mailbox<PredictResult>>,
    std::thread::JoinHandle<()>,
);

/// Starts the prediction worker: it waits for requests (the scoring loop never waits on it: a
/// request the worker is not ready for is skipped, see [`Mailbox`]) and puts results back. It
/// stops when the request mailbox is closed.
pub fn spawn_predictor(predictor: Predictor, threshold: f64) -> PredictorHandle {
    let requests = Arc::new(Mailbox::<PredictRequest>::new(1));
    let results = Arc::new(Mailbox::<PredictResult>::new(4));
    let (req, res) = (Arc::clone(&requests), Arc::clone(&results));
    let handle = std::thread::Builder::new()
        .name("predictor".into())
        .spawn(move || {
            let mut p = predictor;
            while let Some((tick, state, plan)) = req.take() {
                let t0 = monotonic_ns();
                let r = p.predict(&state, tick, &plan, threshold);
                res.put((tick, r, monotonic_ns() - t0));
            }
        })
        .expect("the predictor thread starts");
    (requests, results, handle)
}

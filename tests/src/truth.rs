//! The plant's ground truth as a test judges harm by it: where the needle tip really is and how
//! far it has moved, read from `<prefix>/plant/truth` (a simulated plant publishes it every
//! tick; a real robot has none).

use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use sabir_protocol::ipc::{self, IpcNode, IpcService, IpcSettings};
use sabir_protocol::{PlantTruth, ServicePrefix, Topic};

/// A subscriber to the plant's ground truth.
pub struct TruthWatch {
    _node: IpcNode,
    truth: Subscriber<IpcService, PlantTruth, ()>,
}

/// The distance between two points, mm.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

impl TruthWatch {
    /// Subscribes to the truth of the rig on `prefix`, with the rig's queue `settings`.
    pub fn connect(prefix: &str, settings: &IpcSettings) -> Self {
        let node = ipc::create_node("e2e-truth").expect("node");
        let truth = ipc::open_topic::<PlantTruth>(
            &node,
            &ServicePrefix::new(prefix).expect("prefix"),
            Topic::Truth,
            settings,
        )
        .expect("the plant's truth topic")
        .subscriber_builder()
        .create()
        .expect("truth subscriber");
        Self { _node: node, truth }
    }

    /// The newest truth published since the last call (older ones are dropped), if any.
    pub fn latest(&self) -> Option<PlantTruth> {
        let mut last = None;
        while let Some(t) = self.truth.receive().expect("receive truth") {
            last = Some(*t);
        }
        last
    }

    /// Waits up to `timeout` for a truth that satisfies `done`; returns it.
    pub fn wait_for(
        &self,
        timeout: Duration,
        mut done: impl FnMut(&PlantTruth) -> bool,
    ) -> Option<PlantTruth> {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            while let Some(t) = self.truth.receive().expect("receive truth") {
                if done(&t) {
                    return Some(*t);
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }

    /// Reads every truth for `how_long` and returns the largest distance of the tip from
    /// `from`, mm, with the last truth seen (`None` if none came: no plant, nothing moved).
    pub fn largest_move(&self, from: [f64; 3], how_long: Duration) -> (f64, Option<PlantTruth>) {
        let deadline = Instant::now() + how_long;
        let mut largest = 0.0f64;
        let mut last = None;
        while Instant::now() < deadline {
            while let Some(t) = self.truth.receive().expect("receive truth") {
                largest = largest.max(distance(from, t.tip_position));
                last = Some(*t);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        (largest, last)
    }
}

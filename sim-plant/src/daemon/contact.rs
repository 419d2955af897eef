//! `sim-plant contact`: follows the plant's ground truth for a while and reports how close the
//! needle tip came to the tissue and whether it touched it (a test rig's witness: the monitor
//! and the controller never see the truth).

use std::time::{Duration, Instant};

use sabir_config::SabirConfig;
use sabir_protocol::{PlantTruth, Topic, ipc};

use super::{DaemonError, runtime};

/// What the ground truth showed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactReport {
    /// Truth samples read.
    pub samples: u64,
    /// Smallest distance of the true tip from the outer block's entry face (x), mm; negative
    /// once past it.
    pub closest_mm: f64,
    /// First tick the needle touched the tissue (surface force, needle inside, or a
    /// puncture), if it did.
    pub first_touch_tick: Option<u64>,
    /// The true tip where it first touched.
    pub first_touch_tip: Option<[f64; 3]>,
    /// Newest tick seen.
    pub last_tick: u64,
}

/// Follows `config.prefix`'s truth topic for `duration` (or until `until_tick` is seen).
pub fn follow(
    config: &SabirConfig,
    duration: Duration,
    until_tick: Option<u64>,
) -> Result<ContactReport, DaemonError> {
    let node = ipc::create_node_with("sim-plant-contact", &config.ipc)?;
    // The service's own buffer size (its creator set the most a subscriber may ask for); read
    // every millisecond, far within it.
    let subscriber =
        ipc::open_topic::<PlantTruth>(&node, &config.prefix, Topic::Truth, &config.ipc)?
            .subscriber_builder()
            .create()
            .map_err(runtime("creating the truth subscriber"))?;
    let face = config.plant.tissue.outer.min[0];
    let mut report = ContactReport {
        samples: 0,
        closest_mm: f64::INFINITY,
        first_touch_tick: None,
        first_touch_tip: None,
        last_tick: 0,
    };
    let end = Instant::now() + duration;
    while Instant::now() < end && until_tick.is_none_or(|t| report.last_tick < t) {
        while let Some(t) = subscriber
            .receive()
            .map_err(runtime("receiving truth samples"))?
        {
            report.samples += 1;
            report.last_tick = report.last_tick.max(t.header.tick);
            report.closest_mm = report.closest_mm.min(face - t.tip_position[0]);
            let touches = t.punctured != 0
                || t.inserted_length.iter().any(|&l| l > 0.0)
                || t.contact_force.iter().any(|&f| f > 0.0);
            if touches && report.first_touch_tick.is_none() {
                report.first_touch_tick = Some(t.header.tick);
                report.first_touch_tip = Some(t.tip_position);
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(report)
}

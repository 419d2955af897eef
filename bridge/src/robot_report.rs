//! The delegator's state on Zenoh (`sabir/<rig>/robot`, [`crate::wire::robot`]): a thread of
//! the bridge asks the controller's operator socket for its status every
//! [`ROBOT_REPORT_PERIOD`] (a read-only request, the one `controller status` sends) and
//! publishes the answer, or that there was none and why. A remote console draws the robot's
//! panel from it; a controller slow to answer holds up only this thread.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use controller::daemon::client::ControlClient;
use sabir_protocol::ControlCommand;
use tracing::{debug, info, warn};
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::qos::CongestionControl;

use crate::error::BridgeError;
use crate::wire;
use crate::worker::Worker;

/// How often the delegator is asked for its state.
pub const ROBOT_REPORT_PERIOD: Duration = Duration::from_millis(100);

/// How long the delegator has to answer one status request.
const REQUEST_TIMEOUT: Duration = Duration::from_millis(300);

/// The reporting thread; dropping it undeclares the publisher.
pub struct RobotReport {
    _worker: Worker,
}

impl RobotReport {
    /// Declares `sabir/<rig>/robot` on `session` and starts asking `controller` for its state.
    pub fn start(
        session: &zenoh::Session,
        rig: &str,
        controller: ControlClient,
    ) -> Result<Self, BridgeError> {
        let key = wire::key(rig, "robot");
        let publisher = session
            .declare_publisher(key.clone())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| BridgeError::Zenoh(format!("publishing robot: {e}")))?;
        let rig_name = rig.to_owned();
        let worker = Worker::spawn("robot-report", move |stopping| {
            // Said once per change between answering and not, not every 100 ms.
            let mut reachable = None;
            let mut next = Instant::now();
            while !stopping.load(Ordering::Acquire) {
                let v = match controller.request(
                    ControlCommand::Status,
                    0,
                    [0.0; 8],
                    REQUEST_TIMEOUT,
                ) {
                    Ok(r) => {
                        if reachable != Some(true) {
                            info!("the delegator answers: its state goes on {key}");
                        }
                        reachable = Some(true);
                        wire::robot(&rig_name, &r)
                    }
                    Err(e) => {
                        if reachable != Some(false) {
                            warn!("the delegator does not answer the bridge: {e}");
                        }
                        reachable = Some(false);
                        wire::robot_unreachable(&rig_name, &e.to_string())
                    }
                };
                if let Err(e) = publisher.put(v.to_string()).wait() {
                    debug!("zenoh robot: {e}");
                }
                next += ROBOT_REPORT_PERIOD;
                let now = Instant::now();
                if next < now {
                    next = now;
                }
                // Short naps, so a stop is seen within 20 ms.
                while !stopping.load(Ordering::Acquire) && Instant::now() < next {
                    std::thread::sleep(
                        next.saturating_duration_since(Instant::now())
                            .min(Duration::from_millis(20)),
                    );
                }
            }
            let _ = publisher.undeclare().wait();
        })
        .map_err(|e| BridgeError::Zenoh(format!("starting the robot report thread: {e}")))?;
        Ok(Self { _worker: worker })
    }
}

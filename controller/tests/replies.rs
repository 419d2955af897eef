//! Every refusal an operator can get fits in a control reply's message
//! ([`sabir_protocol::CONTROL_MESSAGE_LEN`] bytes): a longer one would reach the operator cut.

use controller::{AckRefusal, Controller, Refusal, Task};

fn assert_fits(text: &str) {
    assert!(
        text.len() <= sabir_protocol::CONTROL_MESSAGE_LEN,
        "{} bytes, more than a reply holds: {text}",
        text.len()
    );
}

#[test]
fn every_acknowledgement_refusal_fits_in_a_reply() {
    for refusal in [
        AckRefusal::NotHalted,
        AckRefusal::NothingToDo,
        AckRefusal::NoMonitor,
        AckRefusal::AlarmRaised(u64::MAX),
        AckRefusal::AlarmsRaised,
        AckRefusal::InheritedAlarms,
        AckRefusal::PoseUnknown,
        AckRefusal::DrivesOff,
        AckRefusal::NotInTissue,
    ] {
        assert_fits(&refusal.to_string());
    }
}

#[test]
fn every_task_refusal_fits_in_a_reply() {
    for refusal in [
        Refusal::NotFinite("pitch"),
        Refusal::DepthOutOfRange {
            depth: -123_456.789,
            min: 0.5,
            max: 30.0,
        },
        Refusal::Busy,
        Refusal::Halted,
        Refusal::NoMonitor,
        Refusal::AlarmRaised(u64::MAX),
        Refusal::AlarmsRaised,
        Refusal::InheritedAlarms,
    ] {
        assert_fits(&refusal.to_string());
    }
    // The unreachable waypoint, as the delegator words it for a target far out of reach.
    let config = sabir_config::load_or_default(None).unwrap().config;
    let mut c = Controller::at_home(&config).unwrap();
    c.set_monitor_alive(true);
    for pose in [[200.0, 0.0, 0.0, 0.0, 0.0], [95.0, 80.0, -80.0, 1.5, -1.5]] {
        let refusal = c.submit(&Task::Move(pose)).unwrap_err();
        assert!(matches!(refusal, Refusal::Unreachable { .. }), "{refusal}");
        assert_fits(&refusal.to_string());
    }
}

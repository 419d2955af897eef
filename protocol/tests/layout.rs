//! The byte layouts documented on each payload are a contract with clients in other languages:
//! these tests hold the compiler's layout to the documented tables.

use std::mem::{align_of, offset_of, size_of};

use sabir_protocol::*;

#[test]
fn header_layout_matches_its_table() {
    assert_eq!(size_of::<MessageHeader>(), 32);
    assert_eq!(align_of::<MessageHeader>(), 8);
    assert_eq!(offset_of!(MessageHeader, version), 0);
    assert_eq!(offset_of!(MessageHeader, kind), 2);
    assert_eq!(offset_of!(MessageHeader, flags), 4);
    assert_eq!(offset_of!(MessageHeader, tick), 8);
    assert_eq!(offset_of!(MessageHeader, sim_time_ns), 16);
    assert_eq!(offset_of!(MessageHeader, mono_ns), 24);
}

#[test]
fn hardware_sample_layout_matches_its_table() {
    assert_eq!(size_of::<HardwareSample>(), 168);
    assert_eq!(offset_of!(HardwareSample, joint_position), 32);
    assert_eq!(offset_of!(HardwareSample, joint_speed), 72);
    assert_eq!(offset_of!(HardwareSample, motor_torque), 112);
    assert_eq!(offset_of!(HardwareSample, applied_command_tick), 152);
    assert_eq!(offset_of!(HardwareSample, late_commands), 160);
    assert_eq!(offset_of!(HardwareSample, deadline_misses), 164);
}

#[test]
fn motor_command_layout_matches_its_table() {
    assert_eq!(size_of::<MotorCommand>(), 80);
    assert_eq!(offset_of!(MotorCommand, voltage), 32);
    assert_eq!(offset_of!(MotorCommand, enable), 72);
    assert_eq!(offset_of!(MotorCommand, reserved), 76);
}

#[test]
fn software_sample_layout_matches_its_table() {
    assert_eq!(size_of::<SoftwareSample>(), 32 + 8 * SOFTWARE_SAMPLE_LEN);
    assert_eq!(size_of::<SoftwareSample>(), 1136);
    assert_eq!(offset_of!(SoftwareSample, values), 32);
}

#[test]
fn planned_motion_layout_matches_its_table() {
    assert_eq!(size_of::<PlannedMotion>(), 168);
    assert_eq!(offset_of!(PlannedMotion, task_id), 32);
    assert_eq!(offset_of!(PlannedMotion, motion_index), 40);
    assert_eq!(offset_of!(PlannedMotion, motion_kind), 44);
    assert_eq!(offset_of!(PlannedMotion, start_tick), 48);
    assert_eq!(offset_of!(PlannedMotion, start_pose), 56);
    assert_eq!(offset_of!(PlannedMotion, end_pose), 96);
    assert_eq!(offset_of!(PlannedMotion, max_speed), 136);
    assert_eq!(offset_of!(PlannedMotion, max_accel), 144);
    assert_eq!(offset_of!(PlannedMotion, max_angular_speed), 152);
    assert_eq!(offset_of!(PlannedMotion, duration_s), 160);
}

#[test]
fn alarm_layout_matches_its_table() {
    assert_eq!(size_of::<Alarm>(), 232);
    assert_eq!(offset_of!(Alarm, alarm_id), 32);
    assert_eq!(offset_of!(Alarm, onset_tick), 40);
    assert_eq!(offset_of!(Alarm, kind), 48);
    assert_eq!(offset_of!(Alarm, severity), 52);
    assert_eq!(offset_of!(Alarm, state), 56);
    assert_eq!(offset_of!(Alarm, horizon_ticks), 60);
    assert_eq!(offset_of!(Alarm, score), 64);
    assert_eq!(offset_of!(Alarm, threshold), 72);
    assert_eq!(offset_of!(Alarm, lead_time_s), 80);
    assert_eq!(offset_of!(Alarm, contributor_index), 88);
    assert_eq!(offset_of!(Alarm, contributor_count), 104);
    assert_eq!(offset_of!(Alarm, predicted_deviation_mm), 108);
    assert_eq!(offset_of!(Alarm, contributor_nll), 112);
    assert_eq!(offset_of!(Alarm, cause), 176);
    assert_eq!(offset_of!(Alarm, reserved), 180);
    assert_eq!(offset_of!(Alarm, sequence), 184);
    assert_eq!(offset_of!(Alarm, boot_nonce), 192);
    assert_eq!(offset_of!(Alarm, mac), 200);
}

#[test]
fn status_and_heartbeat_layouts_match_their_tables() {
    assert_eq!(size_of::<MonitorStatus>(), 152);
    assert_eq!(offset_of!(MonitorStatus, samples_seen), 32);
    assert_eq!(offset_of!(MonitorStatus, samples_lost), 40);
    assert_eq!(offset_of!(MonitorStatus, invalid_samples), 48);
    assert_eq!(offset_of!(MonitorStatus, model_hash), 56);
    assert_eq!(offset_of!(MonitorStatus, score), 64);
    assert_eq!(offset_of!(MonitorStatus, threshold), 72);
    assert_eq!(offset_of!(MonitorStatus, prediction_score), 80);
    assert_eq!(offset_of!(MonitorStatus, prediction_threshold), 88);
    assert_eq!(offset_of!(MonitorStatus, prediction_lead_s), 96);
    assert_eq!(offset_of!(MonitorStatus, prediction_refresh_s), 104);
    assert_eq!(offset_of!(MonitorStatus, proc_p50_ns), 112);
    assert_eq!(offset_of!(MonitorStatus, proc_p99_ns), 116);
    assert_eq!(offset_of!(MonitorStatus, proc_p999_ns), 120);
    assert_eq!(offset_of!(MonitorStatus, proc_max_ns), 124);
    assert_eq!(offset_of!(MonitorStatus, active_alarms), 128);
    assert_eq!(offset_of!(MonitorStatus, reserved), 132);
    assert_eq!(offset_of!(MonitorStatus, ticks_behind), 136);
    assert_eq!(offset_of!(MonitorStatus, uptime_ms), 144);

    assert_eq!(size_of::<Heartbeat>(), 96);
    assert_eq!(offset_of!(Heartbeat, sequence), 32);
    assert_eq!(offset_of!(Heartbeat, component), 40);
    assert_eq!(offset_of!(Heartbeat, health), 44);
    assert_eq!(offset_of!(Heartbeat, pid), 48);
    assert_eq!(offset_of!(Heartbeat, armed), 52);
    assert_eq!(offset_of!(Heartbeat, boot_nonce), 56);
    assert_eq!(offset_of!(Heartbeat, mac), 64);
}

#[test]
fn fault_layouts_match_their_tables() {
    assert_eq!(size_of::<FaultRequest>(), 80);
    assert_eq!(offset_of!(FaultRequest, request_id), 32);
    assert_eq!(offset_of!(FaultRequest, onset_tick), 40);
    assert_eq!(offset_of!(FaultRequest, duration_ticks), 48);
    assert_eq!(offset_of!(FaultRequest, fault_kind), 56);
    assert_eq!(offset_of!(FaultRequest, motor), 60);
    assert_eq!(offset_of!(FaultRequest, mode), 64);
    assert_eq!(offset_of!(FaultRequest, reserved), 68);
    assert_eq!(offset_of!(FaultRequest, magnitude), 72);

    assert_eq!(size_of::<FaultReply>(), 56);
    assert_eq!(offset_of!(FaultReply, request_id), 32);
    assert_eq!(offset_of!(FaultReply, onset_tick), 40);
    assert_eq!(offset_of!(FaultReply, status), 48);
    assert_eq!(offset_of!(FaultReply, reserved), 52);
}

#[test]
fn truth_layout_matches_its_table() {
    assert_eq!(size_of::<PlantTruth>(), 224);
    assert_eq!(offset_of!(PlantTruth, joint_angle), 32);
    assert_eq!(offset_of!(PlantTruth, tip_position), 72);
    assert_eq!(offset_of!(PlantTruth, needle_axis), 96);
    assert_eq!(offset_of!(PlantTruth, tissue_force), 120);
    assert_eq!(offset_of!(PlantTruth, tissue_moment), 144);
    assert_eq!(offset_of!(PlantTruth, inserted_length), 168);
    assert_eq!(offset_of!(PlantTruth, punctured), 184);
    assert_eq!(offset_of!(PlantTruth, active_faults), 188);
    assert_eq!(offset_of!(PlantTruth, first_fault_onset_tick), 192);
    assert_eq!(offset_of!(PlantTruth, first_fault_kind), 200);
    assert_eq!(offset_of!(PlantTruth, fault_limited), 204);
    assert_eq!(offset_of!(PlantTruth, contact_force), 208);
}

#[test]
fn raw_enum_values_round_trip() {
    for k in [
        FaultKind::EncoderFailure,
        FaultKind::TendonSlip,
        FaultKind::TorqueSaturation,
        FaultKind::NoiseBurst,
        FaultKind::ClearAll,
    ] {
        assert_eq!(FaultKind::from_raw(k as u32), Some(k));
    }
    assert_eq!(FaultKind::from_raw(7), None);
    for k in 1..=6 {
        assert_eq!(AlarmKind::from_raw(k).map(|a| a as u32), Some(k));
    }
    for k in 1..=12u16 {
        assert_eq!(PayloadKind::from_raw(k).map(|p| p as u16), Some(k));
    }
    assert!(Severity::Critical > Severity::Warning);
}

#[test]
fn header_check_refuses_other_versions_and_kinds() {
    let mut h = MessageHeader::new(PayloadKind::Hardware, 3, 1_500_000, 0);
    assert!(h.check(PayloadKind::Hardware).is_ok());
    assert!(matches!(
        h.check(PayloadKind::Alarm),
        Err(HeaderError::Kind { .. })
    ));
    h.version += 1;
    assert!(matches!(
        h.check(PayloadKind::Hardware),
        Err(HeaderError::Version { .. })
    ));
}

#[test]
fn control_layouts_match_their_tables() {
    assert_eq!(size_of::<ControlRequest>(), 112);
    assert_eq!(offset_of!(ControlRequest, request_id), 32);
    assert_eq!(offset_of!(ControlRequest, command), 40);
    assert_eq!(offset_of!(ControlRequest, decision), 44);
    assert_eq!(offset_of!(ControlRequest, params), 48);

    assert_eq!(size_of::<ControlReply>(), 312);
    assert_eq!(offset_of!(ControlReply, request_id), 32);
    assert_eq!(offset_of!(ControlReply, task_id), 40);
    assert_eq!(offset_of!(ControlReply, halt_alarm_id), 48);
    assert_eq!(offset_of!(ControlReply, halt_tick), 56);
    assert_eq!(offset_of!(ControlReply, completed_tasks), 64);
    assert_eq!(offset_of!(ControlReply, accepted), 72);
    assert_eq!(offset_of!(ControlReply, state), 76);
    assert_eq!(offset_of!(ControlReply, phase), 80);
    assert_eq!(offset_of!(ControlReply, step_index), 84);
    assert_eq!(offset_of!(ControlReply, step_count), 88);
    assert_eq!(offset_of!(ControlReply, halt_reason), 92);
    assert_eq!(offset_of!(ControlReply, halt_alarm_kind), 96);
    assert_eq!(offset_of!(ControlReply, halt_severity), 100);
    assert_eq!(offset_of!(ControlReply, progress), 104);
    assert_eq!(offset_of!(ControlReply, reference), 112);
    assert_eq!(offset_of!(ControlReply, monitor_alive), 152);
    assert_eq!(offset_of!(ControlReply, message_len), 156);
    assert_eq!(offset_of!(ControlReply, message), 160);
    assert_eq!(offset_of!(ControlReply, ticks_seen), 288);
    assert_eq!(offset_of!(ControlReply, fault_injection), 296);
    assert_eq!(offset_of!(ControlReply, fault_motion), 300);
    assert_eq!(offset_of!(ControlReply, fault_onset_tick), 304);
}

#[test]
fn control_reply_messages_are_cut_at_character_boundaries() {
    let mut r: ControlReply = unsafe { std::mem::zeroed() };
    r.set_message("depth 40 mm is outside [2, 20] mm");
    assert_eq!(r.message(), "depth 40 mm is outside [2, 20] mm");
    let long = "é".repeat(100);
    r.set_message(&long);
    assert!(r.message().len() <= CONTROL_MESSAGE_LEN && r.message().chars().all(|c| c == 'é'));
}

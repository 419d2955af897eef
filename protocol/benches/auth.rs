//! The cost of authenticating the monitor's streams: signing (monitor) and verifying
//! (controller) one heartbeat and one alarm with HMAC-SHA256. Paid per heartbeat (100 Hz) and
//! per alarm, never per 2 kHz tick.
//!
//! Run with `cargo bench -p sabir-protocol --bench auth`. Prints the median of 11 repeats of
//! 20,000 messages each.

use std::hint::black_box;
use std::time::Instant;

use sabir_protocol::auth::{KEY_LEN, MAC_LEN, StreamKey};
use sabir_protocol::*;

const MESSAGES: usize = 20_000;
const REPEATS: usize = 11;

fn median_ns(mut f: impl FnMut()) -> f64 {
    let mut per = Vec::with_capacity(REPEATS);
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        for _ in 0..MESSAGES {
            f();
        }
        per.push(t0.elapsed().as_nanos() as f64 / MESSAGES as f64);
    }
    per.sort_by(f64::total_cmp);
    per[REPEATS / 2]
}

fn main() {
    let key = StreamKey::from_bytes(&[5; KEY_LEN]);
    let mut hb = Heartbeat {
        header: MessageHeader::new(PayloadKind::Heartbeat, 1, 0, 2),
        sequence: 1,
        component: Component::Monitor as u32,
        health: Health::Ok as u32,
        pid: 1,
        armed: 1,
        boot_nonce: 3,
        mac: [0; MAC_LEN],
    };
    let mut alarm = Alarm {
        header: MessageHeader::new(PayloadKind::Alarm, 1, 0, 2),
        alarm_id: 1,
        onset_tick: 1,
        kind: AlarmKind::Detection as u32,
        severity: Severity::Critical as u32,
        state: AlarmState::Raised as u32,
        horizon_ticks: 0,
        score: 1.0,
        threshold: 0.5,
        lead_time_s: f64::NAN,
        contributor_index: [0; ALARM_CONTRIBUTORS],
        contributor_count: 0,
        predicted_deviation_mm: f32::NAN,
        contributor_nll: [0.0; ALARM_CONTRIBUTORS],
        cause: 0,
        reserved: 0,
        sequence: 1,
        boot_nonce: 3,
        mac: [0; MAC_LEN],
    };
    let sign_hb = median_ns(|| {
        hb.sequence += 1;
        key.sign(black_box(&mut hb));
    });
    let verify_hb = median_ns(|| {
        black_box(key.verify(black_box(&hb)));
    });
    let sign_alarm = median_ns(|| {
        alarm.sequence += 1;
        key.sign(black_box(&mut alarm));
    });
    let verify_alarm = median_ns(|| {
        black_box(key.verify(black_box(&alarm)));
    });
    println!("HMAC-SHA256, median of {REPEATS} x {MESSAGES} messages:");
    println!(
        "  heartbeat ({} bytes signed): sign {sign_hb:.0} ns, verify {verify_hb:.0} ns",
        std::mem::offset_of!(Heartbeat, mac)
    );
    println!(
        "  alarm     ({} bytes signed): sign {sign_alarm:.0} ns, verify {verify_alarm:.0} ns",
        std::mem::offset_of!(Alarm, mac)
    );
    println!(
        "  at 100 heartbeats/s: {:.3} % of one core for the monitor, {:.3} % for the controller",
        sign_hb * 100.0 / 1e9 * 100.0,
        verify_hb * 100.0 / 1e9 * 100.0
    );
}

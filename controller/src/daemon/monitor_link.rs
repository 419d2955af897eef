//! The delegator's link to the monitor: which heartbeats and alarms it believes. A heartbeat or
//! alarm counts only when it comes from the publisher the link accepted (the first it heard, or
//! the one an operator accepted since), carries a valid HMAC of the services' key, the accepted
//! monitor run's boot nonce, and the next sequence number. A gap, a repeat, another boot nonce
//! or another publisher breaks the link: nothing counts until an operator accepts the monitor
//! that publishes now (`controller ack --accept-monitor`), so the dead-man stops motion. A
//! message that fails authentication is dropped without breaking the link (a forger cannot
//! make the delegator distrust the real monitor, only fail to be believed).

use iceoryx2::identifiers::UniquePublisherId;
use sabir_protocol::auth::StreamKey;
use sabir_protocol::ipc::{Admission, SoleSource};
use sabir_protocol::{Alarm, Heartbeat};

/// Why the link stopped believing the monitor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Distrust {
    /// Another publisher sends heartbeats or alarms (a restarted monitor, or an impostor).
    NewPublisher,
    /// The accepted publisher's boot nonce changed.
    NewBoot,
    /// Sequence numbers skipped: heartbeats or alarms were lost.
    Gap,
    /// A sequence number came again or went back: a replay.
    Replay,
}

impl Distrust {
    /// What an operator reads in the status line.
    pub fn describe(self) -> &'static str {
        match self {
            Distrust::NewPublisher => "a new monitor publishes",
            Distrust::NewBoot => "the monitor's boot nonce changed",
            Distrust::Gap => "the monitor's heartbeats or alarms skipped a sequence number",
            Distrust::Replay => "a heartbeat or alarm was replayed",
        }
    }
}

/// Counters of what the link refused, reported at exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    /// Heartbeats and alarms from a publisher other than the accepted monitor.
    pub foreign: u64,
    /// Heartbeats and alarms whose HMAC did not verify.
    pub unauthenticated: u64,
    /// Heartbeats and alarms refused because the link was broken (gap, replay, new boot).
    pub out_of_sequence: u64,
}

/// The heartbeat and alarm streams the delegator believes.
#[derive(Debug)]
pub struct MonitorLink {
    key: StreamKey,
    heartbeat_source: SoleSource,
    alarm_source: SoleSource,
    nonce: Option<u64>,
    /// The newest heartbeat and alarm sequence numbers believed.
    heartbeats: Option<u64>,
    alarms: Option<u64>,
    distrust: Option<Distrust>,
    /// What was refused.
    pub counters: LinkCounters,
}

impl MonitorLink {
    /// A link that believes the first authenticated monitor it hears from.
    pub fn new(key: StreamKey) -> Self {
        Self {
            key,
            heartbeat_source: SoleSource::strict(),
            alarm_source: SoleSource::strict(),
            nonce: None,
            heartbeats: None,
            alarms: None,
            distrust: None,
            counters: LinkCounters::default(),
        }
    }

    /// Why the link does not believe the monitor now, if it does not.
    pub fn distrust(&self) -> Option<Distrust> {
        self.distrust
    }

    /// The operator accepted the monitor that publishes now: the next authenticated heartbeat
    /// and alarm are latched afresh. Refused when nothing waits to be accepted.
    pub fn accept(&mut self) -> Result<(), &'static str> {
        if self.distrust.is_none() {
            return Err("the monitor link is not broken: there is no new monitor to accept");
        }
        self.heartbeat_source.forget();
        self.alarm_source.forget();
        self.nonce = None;
        self.heartbeats = None;
        self.alarms = None;
        self.distrust = None;
        Ok(())
    }

    /// `ControlReply::monitor_alive`: 1 vouching, 2 the link waits for an operator, 0 neither.
    pub fn reply_code(&self, alive: bool) -> u32 {
        match (alive, self.distrust.is_some()) {
            (true, _) => 1,
            (false, true) => 2,
            (false, false) => 0,
        }
    }

    /// Whether to believe `hb` from publisher `origin` (received at `now_ns`).
    pub fn heartbeat(&mut self, origin: UniquePublisherId, hb: &Heartbeat, now_ns: u64) -> bool {
        let admission = self.heartbeat_source.admit(origin, now_ns);
        self.judge(admission, hb, hb.boot_nonce, hb.sequence, Stream::Heartbeat)
    }

    /// Whether to believe `alarm` from publisher `origin` (received at `now_ns`).
    pub fn alarm(&mut self, origin: UniquePublisherId, alarm: &Alarm, now_ns: u64) -> bool {
        let admission = self.alarm_source.admit(origin, now_ns);
        self.judge(
            admission,
            alarm,
            alarm.boot_nonce,
            alarm.sequence,
            Stream::Alarm,
        )
    }

    fn judge<T: sabir_protocol::auth::Signed>(
        &mut self,
        admission: Admission,
        payload: &T,
        nonce: u64,
        sequence: u64,
        stream: Stream,
    ) -> bool {
        if admission != Admission::Writer {
            self.counters.foreign += 1;
            self.distrust.get_or_insert(Distrust::NewPublisher);
            return false;
        }
        if !self.key.verify(payload) {
            self.counters.unauthenticated += 1;
            return false;
        }
        if self.distrust.is_some() {
            self.counters.out_of_sequence += 1;
            return false;
        }
        if *self.nonce.get_or_insert(nonce) != nonce {
            self.counters.out_of_sequence += 1;
            self.distrust = Some(Distrust::NewBoot);
            return false;
        }
        let position = match stream {
            Stream::Heartbeat => &mut self.heartbeats,
            Stream::Alarm => &mut self.alarms,
        };
        match *position {
            Some(last) if sequence <= last => {
                self.counters.out_of_sequence += 1;
                self.distrust = Some(Distrust::Replay);
                false
            }
            Some(last) if sequence > last + 1 => {
                self.counters.out_of_sequence += 1;
                self.distrust = Some(Distrust::Gap);
                false
            }
            _ => {
                *position = Some(sequence);
                true
            }
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Stream {
    Heartbeat,
    Alarm,
}

#[cfg(test)]
mod tests {
    use super::*;
    use sabir_protocol::auth::{KEY_LEN, MAC_LEN};
    use sabir_protocol::{Component, Health, MessageHeader, PayloadKind};

    fn key() -> StreamKey {
        StreamKey::from_bytes(&[3; KEY_LEN])
    }

    fn heartbeat(sequence: u64, nonce: u64) -> Heartbeat {
        let mut hb = Heartbeat {
            header: MessageHeader::new(PayloadKind::Heartbeat, 0, 0, 0),
            sequence,
            component: Component::Monitor as u32,
            health: Health::Ok as u32,
            pid: 1,
            armed: 1,
            boot_nonce: nonce,
            mac: [0; MAC_LEN],
        };
        key().sign(&mut hb);
        hb
    }

    fn judge(link: &mut MonitorLink, hb: &Heartbeat) -> bool {
        link.judge(
            Admission::Writer,
            hb,
            hb.boot_nonce,
            hb.sequence,
            Stream::Heartbeat,
        )
    }

    #[test]
    fn an_unbroken_authenticated_stream_is_believed() {
        let mut link = MonitorLink::new(key());
        assert!((5..20).all(|s| judge(&mut link, &heartbeat(s, 9))));
        assert_eq!(link.distrust(), None);
        assert_eq!(
            link.accept(),
            Err("the monitor link is not broken: there is no new monitor to accept")
        );
    }

    #[test]
    fn a_forgery_is_dropped_without_breaking_the_link() {
        let mut link = MonitorLink::new(key());
        assert!(judge(&mut link, &heartbeat(1, 9)));
        let mut forged = heartbeat(2, 9);
        forged.sequence = 3;
        assert!(!judge(&mut link, &forged));
        let mut unsigned = heartbeat(2, 9);
        unsigned.mac = [0; MAC_LEN];
        assert!(!judge(&mut link, &unsigned));
        assert_eq!(link.counters.unauthenticated, 2);
        assert!(judge(&mut link, &heartbeat(2, 9)), "the real one goes on");
    }

    #[test]
    fn a_gap_a_replay_or_a_new_boot_breaks_the_link_until_accepted() {
        for (second, why) in [
            (heartbeat(3, 9), Distrust::Gap),
            (heartbeat(1, 9), Distrust::Replay),
            (heartbeat(2, 10), Distrust::NewBoot),
        ] {
            let mut link = MonitorLink::new(key());
            assert!(judge(&mut link, &heartbeat(1, 9)));
            assert!(!judge(&mut link, &second));
            assert_eq!(link.distrust(), Some(why));
            assert!(
                !judge(&mut link, &heartbeat(2, 9)),
                "nothing counts while broken"
            );
            assert_eq!(link.reply_code(false), 2);
            link.accept().unwrap();
            assert!(judge(&mut link, &heartbeat(40, 11)), "latched afresh");
        }
    }

    #[test]
    fn another_publisher_breaks_the_link() {
        let mut link = MonitorLink::new(key());
        let hb = heartbeat(1, 9);
        assert!(!link.judge(Admission::Foreign, &hb, 9, 1, Stream::Heartbeat));
        assert_eq!(link.distrust(), Some(Distrust::NewPublisher));
        assert_eq!(link.counters.foreign, 1);
    }
}

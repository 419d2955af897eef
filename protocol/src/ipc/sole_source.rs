//! Who writes a topic, as a subscriber remembers it: the first publisher it hears from, checked
//! on every sample.

/// A subscriber's memory of who writes its topic. The first publisher it hears from is the
/// topic's writer; a sample from any other publisher is [`Admission::Foreign`] and must be
/// refused. With one publisher per service a second one cannot exist beside the first: a
/// different one appears only after the first has gone (a crashed and restarted peer, or an
/// impostor that took the free slot). Neither takes over a stream silently: a new writer is
/// accepted ([`Admission::Handover`]) only when the subscriber allows handovers and the old
/// writer has been silent for the handover time (long enough for a stale-input alarm and a halt,
/// so a resume needs an operator), or after [`SoleSource::forget`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SoleSource {
    writer: Option<u128>,
    last_seen_ns: u64,
    handover_after_ns: Option<u64>,
}

/// What a [`SoleSource`] makes of a sample's publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// The topic's writer (latched now if it is the first sample).
    Writer,
    /// A new writer after the old one fell silent for the handover time; now latched.
    Handover,
    /// Not the topic's writer: refuse the sample.
    Foreign,
}

impl SoleSource {
    /// A source that never hands over: only [`SoleSource::forget`] lets a new writer in.
    pub fn strict() -> Self {
        Self {
            writer: None,
            last_seen_ns: 0,
            handover_after_ns: None,
        }
    }

    /// A source that accepts a new writer once the old one has been silent for
    /// `silence_ns` (by `CLOCK_MONOTONIC`).
    pub fn with_handover(silence_ns: u64) -> Self {
        Self {
            handover_after_ns: Some(silence_ns),
            ..Self::strict()
        }
    }

    /// Judges a sample from publisher `origin` received at `now_ns`.
    pub fn admit(
        &mut self,
        origin: iceoryx2::identifiers::UniquePublisherId,
        now_ns: u64,
    ) -> Admission {
        self.admit_id(origin.value(), now_ns)
    }

    fn admit_id(&mut self, id: u128, now_ns: u64) -> Admission {
        match self.writer {
            None => {
                self.writer = Some(id);
                self.last_seen_ns = now_ns;
                Admission::Writer
            }
            Some(w) if w == id => {
                self.last_seen_ns = now_ns;
                Admission::Writer
            }
            Some(_) => match self.handover_after_ns {
                Some(silence) if now_ns.saturating_sub(self.last_seen_ns) >= silence => {
                    self.writer = Some(id);
                    self.last_seen_ns = now_ns;
                    Admission::Handover
                }
                _ => Admission::Foreign,
            },
        }
    }

    /// Whether a writer has been latched.
    pub fn is_latched(&self) -> bool {
        self.writer.is_some()
    }

    /// Forgets the writer, so the next sample's publisher is latched (an operator accepted a
    /// restarted peer).
    pub fn forget(&mut self) {
        self.writer = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_strict_source_refuses_every_writer_but_the_first_until_forgotten() {
        let mut s = SoleSource::strict();
        assert!(!s.is_latched());
        assert_eq!(s.admit_id(7, 0), Admission::Writer);
        assert_eq!(s.admit_id(7, 10), Admission::Writer);
        assert_eq!(s.admit_id(8, 10), Admission::Foreign);
        assert_eq!(
            s.admit_id(8, u64::MAX),
            Admission::Foreign,
            "no silence is long enough"
        );
        s.forget();
        assert_eq!(s.admit_id(8, 20), Admission::Writer);
        assert_eq!(s.admit_id(7, 20), Admission::Foreign);
    }

    #[test]
    fn a_new_writer_takes_over_only_after_the_old_one_fell_silent() {
        let mut s = SoleSource::with_handover(100);
        assert_eq!(s.admit_id(1, 1_000), Admission::Writer);
        assert_eq!(
            s.admit_id(2, 1_050),
            Admission::Foreign,
            "the old one spoke 50 ago"
        );
        assert_eq!(s.admit_id(1, 1_090), Admission::Writer);
        assert_eq!(s.admit_id(2, 1_189), Admission::Foreign);
        assert_eq!(s.admit_id(2, 1_190), Admission::Handover);
        assert_eq!(s.admit_id(2, 1_191), Admission::Writer);
        assert_eq!(
            s.admit_id(1, 1_200),
            Admission::Foreign,
            "the old one is now foreign"
        );
    }
}

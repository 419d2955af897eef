//! Plant-side faults: validated requests, a schedule with onset and end ticks, and what is active
//! at a tick. Faults are ground truth: the plant records them, but they reach the monitor only
//! through their effects on the hardware samples.

use sabir_protocol::{FaultKind, FaultRequest, FaultStatus, ONSET_NEXT_TICK};

use crate::kinematics::JOINTS;

/// How many faults can be scheduled at once.
pub const MAX_SCHEDULED: usize = 8;

/// How a failed encoder reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncoderMode {
    /// The reading freezes at its last good value.
    Freeze,
    /// The count register resets to zero, so the reading jumps to the home angle.
    Zero,
}

/// How a [`FaultKind::CorruptSample`] fault corrupts the published hardware sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleCorruption {
    /// NaN in this motor's joint position.
    Nan(usize),
    /// The tick moved this many ticks ahead.
    TickAhead(u64),
    /// The tick moved this many ticks back.
    TickBehind(u64),
    /// A protocol version this build does not speak.
    ForeignVersion,
}

/// The largest tick offset a [`SampleCorruption`] may apply.
pub const MAX_CORRUPT_TICK_OFFSET: f64 = 1e12;

/// A validated fault with its timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// What fails.
    pub kind: FaultKind,
    /// Which motor.
    pub motor: usize,
    /// Encoder mode (encoder failures only).
    pub encoder_mode: EncoderMode,
    /// Kind-specific magnitude: slip (rad, motor side), saturation fraction, noise std (rad).
    pub magnitude: f64,
    /// What a sample corruption does (corrupt-sample faults only).
    pub corruption: Option<SampleCorruption>,
    /// First tick at which it acts.
    pub onset: u64,
    /// First tick at which it no longer acts (`u64::MAX`: until cleared).
    pub end: u64,
}

/// What the active faults do at one tick, per motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveFaults {
    /// Failed encoders.
    pub encoder: [Option<EncoderMode>; JOINTS],
    /// Tendon slip offsets, rad of motor angle.
    pub slip: [f64; JOINTS],
    /// Voltage limit as a fraction of the nominal one.
    pub voltage_fraction: [f64; JOINTS],
    /// Extra encoder noise std, rad (joint side).
    pub noise: [f64; JOINTS],
    /// The corruption of the published sample, if one acts.
    pub corruption: Option<SampleCorruption>,
    /// One bit per active kind ([`FaultKind::bit`]).
    pub bits: u32,
}

impl Default for ActiveFaults {
    fn default() -> Self {
        Self {
            encoder: [None; JOINTS],
            slip: [0.0; JOINTS],
            voltage_fraction: [1.0; JOINTS],
            noise: [0.0; JOINTS],
            corruption: None,
            bits: 0,
        }
    }
}

/// Checks a request against the rules of its kind, resolving "next tick" against `next_tick`.
pub fn validate(req: &FaultRequest, next_tick: u64) -> Result<Option<Fault>, FaultStatus> {
    let kind = FaultKind::from_raw(req.fault_kind).ok_or(FaultStatus::UnknownKind)?;
    if kind == FaultKind::ClearAll {
        return Ok(None);
    }
    if req.motor as usize >= JOINTS {
        return Err(FaultStatus::BadMotor);
    }
    let m = req.magnitude;
    let encoder_mode = match (kind, req.mode) {
        (FaultKind::EncoderFailure, 0) => EncoderMode::Freeze,
        (FaultKind::EncoderFailure, 1) => EncoderMode::Zero,
        (FaultKind::EncoderFailure, _) => return Err(FaultStatus::BadMode),
        (FaultKind::CorruptSample, 0..=3) => EncoderMode::Freeze,
        (_, 0) => EncoderMode::Freeze,
        (_, _) => return Err(FaultStatus::BadMode),
    };
    let magnitude_ok = match kind {
        FaultKind::EncoderFailure => m.is_finite(),
        FaultKind::TendonSlip => m.is_finite() && m != 0.0 && m.abs() <= 100.0,
        FaultKind::TorqueSaturation => m.is_finite() && m > 0.0 && m <= 1.0,
        FaultKind::NoiseBurst => m.is_finite() && m > 0.0 && m <= 1.0,
        FaultKind::CorruptSample => match req.mode {
            1 | 2 => (1.0..=MAX_CORRUPT_TICK_OFFSET).contains(&m),
            _ => m.is_finite(),
        },
        FaultKind::ClearAll => true,
    };
    if !magnitude_ok {
        return Err(FaultStatus::BadMagnitude);
    }
    let corruption = (kind == FaultKind::CorruptSample).then_some(match req.mode {
        0 => SampleCorruption::Nan(req.motor as usize),
        1 => SampleCorruption::TickAhead(m as u64),
        2 => SampleCorruption::TickBehind(m as u64),
        _ => SampleCorruption::ForeignVersion,
    });
    let onset = if req.onset_tick == ONSET_NEXT_TICK {
        next_tick
    } else if req.onset_tick < next_tick {
        return Err(FaultStatus::OnsetInPast);
    } else {
        req.onset_tick
    };
    let end = if req.duration_ticks == 0 {
        u64::MAX
    } else {
        onset.saturating_add(req.duration_ticks)
    };
    Ok(Some(Fault {
        kind,
        motor: req.motor as usize,
        encoder_mode,
        magnitude: m,
        corruption,
        onset,
        end,
    }))
}

/// The faults scheduled in one plant, and the ground truth of the first one that started.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultSchedule {
    faults: [Option<Fault>; MAX_SCHEDULED],
    first: Option<(FaultKind, u64)>,
}

impl FaultSchedule {
    /// Adds a fault; fails when the schedule is full.
    pub fn schedule(&mut self, fault: Fault) -> Result<(), FaultStatus> {
        let slot = self
            .faults
            .iter_mut()
            .find(|f| f.is_none())
            .ok_or(FaultStatus::TooManyFaults)?;
        *slot = Some(fault);
        Ok(())
    }

    /// Removes every fault (the ground truth of the first one stays).
    pub fn clear(&mut self) {
        self.faults = [None; MAX_SCHEDULED];
    }

    /// Every scheduled fault.
    pub fn faults(&self) -> impl Iterator<Item = &Fault> {
        self.faults.iter().flatten()
    }

    /// The kind and onset tick of the first fault that became active, if any.
    pub fn first_onset(&self) -> Option<(FaultKind, u64)> {
        self.first
    }

    /// What acts at `tick`; records the first onset. Faults that have ended are dropped.
    pub fn active_at(&mut self, tick: u64) -> ActiveFaults {
        let mut a = ActiveFaults::default();
        for slot in self.faults.iter_mut() {
            let Some(f) = *slot else { continue };
            if tick >= f.end {
                *slot = None;
                continue;
            }
            if tick < f.onset {
                continue;
            }
            if self.first.is_none_or(|(_, t)| f.onset < t) {
                self.first = Some((f.kind, f.onset));
            }
            a.bits |= f.kind.bit();
            match f.kind {
                FaultKind::EncoderFailure => a.encoder[f.motor] = Some(f.encoder_mode),
                FaultKind::TendonSlip => a.slip[f.motor] += f.magnitude,
                FaultKind::TorqueSaturation => {
                    a.voltage_fraction[f.motor] = a.voltage_fraction[f.motor].min(f.magnitude)
                }
                FaultKind::NoiseBurst => a.noise[f.motor] = a.noise[f.motor].max(f.magnitude),
                FaultKind::CorruptSample => a.corruption = f.corruption,
                FaultKind::ClearAll => {}
            }
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sabir_protocol::{MessageHeader, PayloadKind};

    fn req(kind: u32, motor: u32, mode: u32, magnitude: f64, onset: u64) -> FaultRequest {
        FaultRequest {
            header: MessageHeader::new(PayloadKind::FaultRequest, 0, 0, 0),
            request_id: 1,
            onset_tick: onset,
            duration_ticks: 0,
            fault_kind: kind,
            motor,
            mode,
            reserved: 0,
            magnitude,
        }
    }

    #[test]
    fn bad_requests_get_their_own_status() {
        assert_eq!(
            validate(&req(42, 0, 0, 0.0, 10), 5),
            Err(FaultStatus::UnknownKind)
        );
        assert_eq!(
            validate(&req(1, 5, 0, 0.0, 10), 5),
            Err(FaultStatus::BadMotor)
        );
        assert_eq!(
            validate(&req(1, 0, 2, 0.0, 10), 5),
            Err(FaultStatus::BadMode)
        );
        assert_eq!(
            validate(&req(3, 0, 0, 1.5, 10), 5),
            Err(FaultStatus::BadMagnitude)
        );
        assert_eq!(
            validate(&req(4, 0, 0, f64::NAN, 10), 5),
            Err(FaultStatus::BadMagnitude)
        );
        assert_eq!(
            validate(&req(1, 0, 0, 0.0, 3), 5),
            Err(FaultStatus::OnsetInPast)
        );
        let f = validate(&req(1, 2, 1, 0.0, ONSET_NEXT_TICK), 5)
            .unwrap()
            .unwrap();
        assert_eq!(
            (f.onset, f.motor, f.encoder_mode),
            (5, 2, EncoderMode::Zero)
        );
    }

    #[test]
    fn faults_act_from_onset_to_end_and_the_first_onset_is_recorded() {
        let mut s = FaultSchedule::default();
        let mut r = req(3, 1, 0, 0.25, 10);
        r.duration_ticks = 5;
        s.schedule(validate(&r, 0).unwrap().unwrap()).unwrap();
        assert_eq!(s.active_at(9).bits, 0);
        assert_eq!(s.first_onset(), None);
        let a = s.active_at(10);
        assert_eq!(a.voltage_fraction[1], 0.25);
        assert_eq!(a.bits, FaultKind::TorqueSaturation.bit());
        assert_eq!(s.first_onset(), Some((FaultKind::TorqueSaturation, 10)));
        assert_eq!(s.active_at(15).bits, 0);
        assert_eq!(s.faults().count(), 0);
    }

    #[test]
    fn sample_corruptions_are_validated_by_mode() {
        let ok = |mode, magnitude| validate(&req(5, 1, mode, magnitude, 10), 0);
        assert_eq!(
            ok(0, 0.0).unwrap().unwrap().corruption,
            Some(SampleCorruption::Nan(1))
        );
        assert_eq!(
            ok(1, 1e6).unwrap().unwrap().corruption,
            Some(SampleCorruption::TickAhead(1_000_000))
        );
        assert_eq!(
            ok(2, 500.0).unwrap().unwrap().corruption,
            Some(SampleCorruption::TickBehind(500))
        );
        assert_eq!(
            ok(3, 0.0).unwrap().unwrap().corruption,
            Some(SampleCorruption::ForeignVersion)
        );
        assert_eq!(ok(1, 0.5), Err(FaultStatus::BadMagnitude));
        assert_eq!(ok(2, f64::INFINITY), Err(FaultStatus::BadMagnitude));
        assert_eq!(ok(4, 0.0), Err(FaultStatus::BadMode));
    }
}

//! Diagnostic trouble codes and their status bits (ISO 14229-1 Annex D.2),
//! as a pure store: the caller reports each test's result and the start of
//! each operation cycle; the store keeps the status byte of every DTC and
//! serialises to bytes for the shell to persist.
//!
//! Status handling, per bit of ISO 14229-1 D.2:
//! * a failed test sets testFailed, testFailedThisOperationCycle,
//!   pendingDTC, confirmedDTC (the confirmation threshold is one failing
//!   cycle), testFailedSinceLastClear and warningIndicatorRequested, and
//!   clears both testNotCompleted bits;
//! * a passed test clears testFailed, warningIndicatorRequested and both
//!   testNotCompleted bits;
//! * a new operation cycle clears testFailedThisOperationCycle and sets
//!   testNotCompletedThisOperationCycle; pendingDTC is cleared when the
//!   cycle that ended completed the test without a failure, and a
//!   confirmedDTC ages out after [`AGING_CYCLES`] such cycles;
//! * ClearDiagnosticInformation leaves every DTC at 0x50
//!   (testNotCompletedSinceLastClear and testNotCompletedThisOperationCycle).

use inertiad_estimator::input::InputRole;
use thiserror::Error;

/// testFailed (bit 0).
pub const TEST_FAILED: u8 = 0x01;
/// testFailedThisOperationCycle (bit 1).
pub const TEST_FAILED_THIS_OPERATION_CYCLE: u8 = 0x02;
/// pendingDTC (bit 2).
pub const PENDING_DTC: u8 = 0x04;
/// confirmedDTC (bit 3).
pub const CONFIRMED_DTC: u8 = 0x08;
/// testNotCompletedSinceLastClear (bit 4).
pub const TEST_NOT_COMPLETED_SINCE_LAST_CLEAR: u8 = 0x10;
/// testFailedSinceLastClear (bit 5).
pub const TEST_FAILED_SINCE_LAST_CLEAR: u8 = 0x20;
/// testNotCompletedThisOperationCycle (bit 6).
pub const TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE: u8 = 0x40;
/// warningIndicatorRequested (bit 7).
pub const WARNING_INDICATOR_REQUESTED: u8 = 0x80;
/// The bits this server supports: all eight (DTCStatusAvailabilityMask).
pub const STATUS_AVAILABILITY_MASK: u8 = 0xFF;
/// The status of a DTC after a clear (ISO 14229-1 D.2).
pub const STATUS_AFTER_CLEAR: u8 =
    TEST_NOT_COMPLETED_SINCE_LAST_CLEAR | TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE;
/// Operation cycles without a failure after which a confirmed DTC is
/// cleared (aged out).
pub const AGING_CYCLES: u8 = 40;
/// groupOfDTC for all groups (ISO 14229-1 Annex D.1).
pub const ALL_GROUPS: u32 = 0xFF_FFFF;

/// The faults inertiad tests for. Their numbers are SAE J2012 codes of the
/// manufacturer-controlled ranges (C1xxx chassis, U1xxx network), each with
/// a J2012 failure type byte, in the 3-byte form of ISO 14229-1 DTC format
/// 0x01.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dtc {
    /// U1100-87: no suspension frame for too long (missing message).
    SuspensionStale,
    /// U1101-87: no acceleration frame for too long.
    AccelerationStale,
    /// U1100-82: the suspension message failed its E2E checks (alive
    /// counter, length).
    SuspensionE2e,
    /// U1101-82: the acceleration message failed its E2E checks.
    AccelerationE2e,
    /// U1102-82: the vehicle status message failed its E2E checks.
    VehicleStatusE2e,
    /// U1103-82: the seat-belt message failed its E2E checks.
    SeatBeltsE2e,
    /// U1100-83: the suspension message keeps failing its SecOC
    /// verification (a protection calculation incorrect: a forged or
    /// replayed frame, or the wrong key).
    SuspensionSecOc,
    /// U1101-83: the acceleration message keeps failing SecOC.
    AccelerationSecOc,
    /// U1102-83: the vehicle status message keeps failing SecOC.
    VehicleStatusSecOc,
    /// U1103-83: the seat-belt message keeps failing SecOC.
    SeatBeltsSecOc,
    /// C1200-29: a displacement lies beyond its spring table (signal invalid).
    DisplacementOutOfRange,
    /// C1201-29: the specific force is out of range (not about 1 g).
    SpecificForceOutOfRange,
    /// C1210-64: the load is implausible (payload or COG; signal
    /// plausibility failure).
    LoadImplausible,
    /// C1220-54: the ride-height sensors were never calibrated (missing
    /// calibration).
    CalibrationNeverDone,
    /// U1300-46: the state file is unusable (calibration/parameter memory
    /// failure).
    StateFileUnusable,
}

impl Dtc {
    /// Every DTC, in the order they are reported.
    pub const ALL: [Self; 15] = [
        Self::SuspensionStale,
        Self::AccelerationStale,
        Self::SuspensionE2e,
        Self::AccelerationE2e,
        Self::VehicleStatusE2e,
        Self::SeatBeltsE2e,
        Self::SuspensionSecOc,
        Self::AccelerationSecOc,
        Self::VehicleStatusSecOc,
        Self::SeatBeltsSecOc,
        Self::DisplacementOutOfRange,
        Self::SpecificForceOutOfRange,
        Self::LoadImplausible,
        Self::CalibrationNeverDone,
        Self::StateFileUnusable,
    ];

    /// The 3-byte DTC number (high byte first on the wire).
    #[must_use]
    pub fn number(self) -> u32 {
        // J2012: the letter in the top two bits (C = 01, U = 11), then the
        // four digits, then the failure type byte.
        match self {
            Self::SuspensionStale => 0xD1_0087,
            Self::AccelerationStale => 0xD1_0187,
            Self::SuspensionE2e => 0xD1_0082,
            Self::AccelerationE2e => 0xD1_0182,
            Self::VehicleStatusE2e => 0xD1_0282,
            Self::SeatBeltsE2e => 0xD1_0382,
            Self::SuspensionSecOc => 0xD1_0083,
            Self::AccelerationSecOc => 0xD1_0183,
            Self::VehicleStatusSecOc => 0xD1_0283,
            Self::SeatBeltsSecOc => 0xD1_0383,
            Self::DisplacementOutOfRange => 0x52_0029,
            Self::SpecificForceOutOfRange => 0x52_0129,
            Self::LoadImplausible => 0x52_1064,
            Self::CalibrationNeverDone => 0x52_2054,
            Self::StateFileUnusable => 0xD3_0046,
        }
    }

    /// The E2E DTC of an input message (U110r-82, r the role's digit:
    /// suspension 0, acceleration 1, vehicle status 2, seat belts 3).
    #[must_use]
    pub fn e2e(input: InputRole) -> Self {
        match input {
            InputRole::Suspension => Self::SuspensionE2e,
            InputRole::Acceleration => Self::AccelerationE2e,
            InputRole::VehicleStatus => Self::VehicleStatusE2e,
            InputRole::SeatBelts => Self::SeatBeltsE2e,
        }
    }

    /// The SecOC DTC of an input message (U110r-83).
    #[must_use]
    pub fn secoc(input: InputRole) -> Self {
        match input {
            InputRole::Suspension => Self::SuspensionSecOc,
            InputRole::Acceleration => Self::AccelerationSecOc,
            InputRole::VehicleStatus => Self::VehicleStatusSecOc,
            InputRole::SeatBelts => Self::SeatBeltsSecOc,
        }
    }

    /// The DTC of a number.
    #[must_use]
    pub fn from_number(number: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|d| d.number() == number)
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Why stored DTC bytes cannot be read back.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum DtcStoreError {
    /// The bytes do not start with this version's format byte.
    #[error("DTC store: format {found}, expected {expected}")]
    Format {
        /// The byte found.
        found: u8,
        /// The byte this version writes.
        expected: u8,
    },
    /// The length is not the format byte and whole records.
    #[error("DTC store: {0} bytes is not a whole number of records")]
    Length(usize),
    /// A record names a DTC this version does not know.
    #[error("DTC store: unknown DTC 0x{0:06X}")]
    UnknownDtc(u32),
}

/// One DTC's record: its status byte and its aging counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Record {
    status: u8,
    aging: u8,
}

const CLEARED: Record = Record {
    status: STATUS_AFTER_CLEAR,
    aging: 0,
};

/// The status of every DTC.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DtcStore {
    records: [Record; Dtc::ALL.len()],
}

impl Default for DtcStore {
    fn default() -> Self {
        Self::new()
    }
}

/// The format byte of [`DtcStore::to_bytes`].
const FORMAT: u8 = 1;
/// Bytes per record: DTC number (3), status, aging counter.
const RECORD_LEN: usize = 5;

impl DtcStore {
    /// Every DTC as after a clear.
    #[must_use]
    pub fn new() -> Self {
        Self {
            records: [CLEARED; Dtc::ALL.len()],
        }
    }

    /// The status byte of `dtc`.
    #[must_use]
    pub fn status(&self, dtc: Dtc) -> u8 {
        self.records[dtc.index()].status
    }

    /// Report the result of the test behind `dtc`: `failed` or passed.
    pub fn report(&mut self, dtc: Dtc, failed: bool) {
        let r = &mut self.records[dtc.index()];
        r.status &=
            !(TEST_NOT_COMPLETED_SINCE_LAST_CLEAR | TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE);
        if failed {
            r.status |= TEST_FAILED
                | TEST_FAILED_THIS_OPERATION_CYCLE
                | PENDING_DTC
                | CONFIRMED_DTC
                | TEST_FAILED_SINCE_LAST_CLEAR
                | WARNING_INDICATOR_REQUESTED;
            r.aging = 0;
        } else {
            r.status &= !(TEST_FAILED | WARNING_INDICATOR_REQUESTED);
        }
    }

    /// A new operation cycle starts (ignition on, the daemon started).
    pub fn start_operation_cycle(&mut self) {
        for r in &mut self.records {
            let completed = r.status & TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE == 0;
            let failed = r.status & TEST_FAILED_THIS_OPERATION_CYCLE != 0;
            if completed && !failed {
                r.status &= !PENDING_DTC;
                if r.status & CONFIRMED_DTC != 0 {
                    r.aging = r.aging.saturating_add(1);
                    if r.aging >= AGING_CYCLES {
                        r.status &= !CONFIRMED_DTC;
                        r.aging = 0;
                    }
                }
            }
            r.status &= !TEST_FAILED_THIS_OPERATION_CYCLE;
            r.status |= TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE;
        }
    }

    /// Clear the DTCs of `group` (ISO 14229-1 service 0x14): [`ALL_GROUPS`]
    /// or one DTC's number. False for a group this server does not know.
    pub fn clear(&mut self, group: u32) -> bool {
        if group == ALL_GROUPS {
            self.records = [CLEARED; Dtc::ALL.len()];
            return true;
        }
        match Dtc::from_number(group) {
            Some(dtc) => {
                self.records[dtc.index()] = CLEARED;
                true
            }
            None => false,
        }
    }

    /// Every DTC with its status, in [`Dtc::ALL`]'s order.
    pub fn iter(&self) -> impl Iterator<Item = (Dtc, u8)> + '_ {
        Dtc::ALL.into_iter().map(|d| (d, self.status(d)))
    }

    /// The DTCs whose status has any bit of `mask` set (ISO 14229-1
    /// `(status & mask) != 0`).
    pub fn matching(&self, mask: u8) -> impl Iterator<Item = (Dtc, u8)> + '_ {
        self.iter().filter(move |&(_, s)| s & mask != 0)
    }

    /// The store as bytes to persist: a format byte, then per DTC its
    /// 3-byte number, status and aging counter.
    #[must_use]
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(1 + RECORD_LEN * Dtc::ALL.len());
        out.push(FORMAT);
        for (dtc, r) in Dtc::ALL.iter().zip(&self.records) {
            out.extend_from_slice(&dtc.number().to_be_bytes()[1..]);
            out.push(r.status);
            out.push(r.aging);
        }
        out
    }

    /// A store read back from [`DtcStore::to_bytes`]. DTCs the bytes do
    /// not name (written by an older version) start as after a clear.
    ///
    /// # Errors
    /// When the format byte is another, the length is not whole records
    /// or a record names an unknown DTC.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, DtcStoreError> {
        let (&format, rest) = bytes.split_first().ok_or(DtcStoreError::Length(0))?;
        if format != FORMAT {
            return Err(DtcStoreError::Format {
                found: format,
                expected: FORMAT,
            });
        }
        if !rest.len().is_multiple_of(RECORD_LEN) {
            return Err(DtcStoreError::Length(bytes.len()));
        }
        let mut store = Self::new();
        for chunk in rest.chunks_exact(RECORD_LEN) {
            let number = u32::from_be_bytes([0, chunk[0], chunk[1], chunk[2]]);
            let dtc = Dtc::from_number(number).ok_or(DtcStoreError::UnknownDtc(number))?;
            store.records[dtc.index()] = Record {
                status: chunk[3],
                aging: chunk[4],
            };
        }
        Ok(store)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failure_sets_the_failure_bits_and_a_pass_clears_test_failed() {
        let mut s = DtcStore::new();
        assert_eq!(s.status(Dtc::SuspensionStale), 0x50);
        s.report(Dtc::SuspensionStale, true);
        // All but the two testNotCompleted bits (ISO 14229-1 D.2).
        assert_eq!(s.status(Dtc::SuspensionStale), 0xAF);
        s.report(Dtc::SuspensionStale, false);
        assert_eq!(s.status(Dtc::SuspensionStale), 0x2E);
        s.start_operation_cycle();
        // Completed without failure this cycle? No: it failed, so pending stays.
        assert_eq!(s.status(Dtc::SuspensionStale), 0x6C);
        s.report(Dtc::SuspensionStale, false);
        s.start_operation_cycle();
        // A cycle that completed and passed clears pendingDTC.
        assert_eq!(s.status(Dtc::SuspensionStale), 0x68);
    }

    #[test]
    fn a_confirmed_dtc_ages_out_after_forty_passing_cycles() {
        let mut s = DtcStore::new();
        s.report(Dtc::LoadImplausible, true);
        s.start_operation_cycle();
        for _ in 0..AGING_CYCLES - 1 {
            s.report(Dtc::LoadImplausible, false);
            s.start_operation_cycle();
            assert_ne!(s.status(Dtc::LoadImplausible) & CONFIRMED_DTC, 0);
        }
        s.report(Dtc::LoadImplausible, false);
        s.start_operation_cycle();
        assert_eq!(s.status(Dtc::LoadImplausible) & CONFIRMED_DTC, 0);
        assert_ne!(
            s.status(Dtc::LoadImplausible) & TEST_FAILED_SINCE_LAST_CLEAR,
            0
        );
    }

    #[test]
    fn the_store_reads_back_what_it_wrote_and_refuses_bad_bytes() {
        let mut s = DtcStore::new();
        s.report(Dtc::CalibrationNeverDone, true);
        s.report(Dtc::StateFileUnusable, false);
        let bytes = s.to_bytes();
        assert_eq!(bytes.len(), 1 + 5 * Dtc::ALL.len());
        assert_eq!(DtcStore::from_bytes(&bytes), Ok(s));
        assert_eq!(DtcStore::from_bytes(&[]), Err(DtcStoreError::Length(0)));
        assert!(matches!(
            DtcStore::from_bytes(&[2]),
            Err(DtcStoreError::Format { found: 2, .. })
        ));
        assert_eq!(
            DtcStore::from_bytes(&[1, 0, 0]),
            Err(DtcStoreError::Length(3))
        );
        assert_eq!(
            DtcStore::from_bytes(&[1, 0x12, 0x34, 0x56, 0, 0]),
            Err(DtcStoreError::UnknownDtc(0x12_3456))
        );
    }

    /// SAE J2012's 2-byte code by hand: the letter in the top two bits
    /// (U = 0b11), the first digit in the next two, then three hex digits;
    /// the failure type byte after.
    fn j2012(letter: char, digits: &str, failure_type: u8) -> u32 {
        let letter = match letter {
            'P' => 0,
            'C' => 1,
            'B' => 2,
            'U' => 3,
            _ => panic!("{letter}"),
        };
        let d = u32::from_str_radix(digits, 16).unwrap();
        ((letter << 14 | d) << 8) | u32::from(failure_type)
    }

    #[test]
    fn each_inputs_e2e_and_secoc_dtcs_are_its_u110x_82_and_83() {
        for (role, digits) in [
            (InputRole::Suspension, "1100"),
            (InputRole::Acceleration, "1101"),
            (InputRole::VehicleStatus, "1102"),
            (InputRole::SeatBelts, "1103"),
        ] {
            assert_eq!(
                Dtc::e2e(role).number(),
                j2012('U', digits, 0x82),
                "{role:?}"
            );
            assert_eq!(
                Dtc::secoc(role).number(),
                j2012('U', digits, 0x83),
                "{role:?}"
            );
        }
        assert_eq!(Dtc::CalibrationNeverDone.number(), j2012('C', "1220", 0x54));
        // No two DTCs share a number.
        let mut numbers: Vec<u32> = Dtc::ALL.iter().map(|d| d.number()).collect();
        numbers.sort_unstable();
        numbers.dedup();
        assert_eq!(numbers.len(), Dtc::ALL.len());
    }

    #[test]
    fn a_store_written_before_the_e2e_and_secoc_dtcs_reads_back_with_them_cleared() {
        // The nine DTCs of the first version, each failed once.
        let mut old = vec![1_u8];
        for n in [
            0xD1_0087_u32,
            0xD1_0187,
            0xD1_0082,
            0xD1_0182,
            0x52_0029,
            0x52_0129,
            0x52_1064,
            0x52_2054,
            0xD3_0046,
        ] {
            old.extend_from_slice(&n.to_be_bytes()[1..]);
            old.extend_from_slice(&[0xAF, 0]);
        }
        let s = DtcStore::from_bytes(&old).unwrap();
        assert_eq!(s.status(Dtc::SuspensionE2e), 0xAF);
        assert_eq!(s.status(Dtc::SeatBeltsSecOc), STATUS_AFTER_CLEAR);
    }

    #[test]
    fn clearing_one_dtc_leaves_the_others() {
        let mut s = DtcStore::new();
        s.report(Dtc::SuspensionE2e, true);
        s.report(Dtc::AccelerationE2e, true);
        assert!(s.clear(Dtc::SuspensionE2e.number()));
        assert_eq!(s.status(Dtc::SuspensionE2e), STATUS_AFTER_CLEAR);
        assert_eq!(s.status(Dtc::AccelerationE2e), 0xAF);
        assert!(!s.clear(0x00_0001));
        assert!(s.clear(ALL_GROUPS));
        assert!(s.iter().all(|(_, st)| st == STATUS_AFTER_CLEAR));
    }
}

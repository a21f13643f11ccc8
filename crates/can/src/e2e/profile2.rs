//! E2E Profiles 2 and 22 (AUTOSAR E2E Protocol Specification): the
//! CRC-8H2F (polynomial 0x2F, the catalogue's CRC-8/AUTOSAR) in one byte, a
//! 4-bit counter in the low nibble of the next, and one data ID of a list
//! of 16, chosen by the counter, appended to the CRC's input.
//!
//! Profile 2 has the CRC in byte 0 and the counter in byte 1; Profile 22
//! the same header at a byte offset. The CRC runs over the payload but its
//! CRC byte, then the data ID (E2E_P02Protect: `Crc_CalculateCRC8H2F` over
//! `Data[1..]`, then over the data ID), as cantools'
//! `cantools.autosar.compute_profile2_crc` computes it
//! (tests/e2e_cantools.rs).

use super::{CheckStatus, CounterState, E2eError, check_max_delta, judge_counter};
use crc::{CRC_8_AUTOSAR, Crc, Table};

/// CRC-8H2F of the CRC library (`Crc_CalculateCRC8H2F`).
const CRC8H2F: Crc<u8, Table<16>> = Crc::<u8, Table<16>>::new(&CRC_8_AUTOSAR);

/// The counter's range: 0 to 15.
const COUNTER_RANGE: u16 = 16;

/// A Profile 2 or 22 configuration (E2E_P02ConfigType, E2E_P22ConfigType,
/// the payload's length being the data length).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Profile2 {
    /// DataIDList: the data ID for each counter value.
    pub data_ids: [u8; 16],
    /// Where the header (CRC byte, then counter byte) starts, in bytes: 0
    /// in Profile 2.
    pub offset: usize,
    /// The largest counter step still `OkSomeLost`, 1 to 15.
    pub max_delta_counter: u8,
}

/// Profile 22 is Profile 2 with the header at [`Profile2::offset`].
pub type Profile22 = Profile2;

impl Profile2 {
    /// Profile 2's layout (CRC in byte 0, counter in byte 1) with a maximum
    /// delta counter of 1.
    #[must_use]
    pub fn new(data_ids: [u8; 16]) -> Self {
        Self {
            data_ids,
            offset: 0,
            max_delta_counter: 1,
        }
    }

    /// The largest counter: 15.
    pub const MAX_COUNTER: u8 = 15;

    /// The configuration checked: a maximum delta counter from 1 to 15.
    ///
    /// # Errors
    /// [`E2eError::BadConfig`].
    pub fn validate(&self) -> Result<(), E2eError> {
        check_max_delta(self.max_delta_counter, COUNTER_RANGE)
    }

    /// The shortest payload this layout fits in.
    #[must_use]
    pub fn min_len(&self) -> usize {
        self.offset + 2
    }

    /// The CRC of `payload`, its CRC byte skipped, with the data ID of
    /// `counter`.
    #[must_use]
    fn crc(&self, payload: &[u8], counter: u8) -> u8 {
        let mut digest = CRC8H2F.digest();
        digest.update(&payload[..self.offset]);
        digest.update(&payload[self.offset + 1..]);
        digest.update(&[self.data_ids[usize::from(counter & 0x0F)]]);
        digest.finalize()
    }

    /// Protect a payload for sending: write `counter` (0 to 15; the sender
    /// counts) into the low nibble of the counter byte, then the CRC.
    ///
    /// # Errors
    /// [`E2eError::PayloadTooShort`], [`E2eError::CounterOutOfRange`].
    pub fn protect(&self, payload: &mut [u8], counter: u8) -> Result<(), E2eError> {
        if payload.len() < self.min_len() {
            return Err(E2eError::PayloadTooShort {
                len: payload.len(),
                min: self.min_len(),
            });
        }
        if counter > Self::MAX_COUNTER {
            return Err(E2eError::CounterOutOfRange {
                counter,
                max: Self::MAX_COUNTER,
            });
        }
        let c = &mut payload[self.offset + 1];
        *c = (*c & 0xF0) | counter;
        payload[self.offset] = self.crc(payload, counter);
        Ok(())
    }

    /// Check a received payload (`None`: nothing received this cycle)
    /// against the receiver's state.
    pub fn check(&self, payload: Option<&[u8]>, state: &mut CounterState) -> CheckStatus {
        let Some(payload) = payload else {
            return CheckStatus::NoNewData;
        };
        match self.verify(payload) {
            Ok(counter) => self.judge(counter, state),
            Err(status) => status,
        }
    }

    /// What the payload says on its own: its counter, or its error.
    pub(crate) fn verify(&self, payload: &[u8]) -> Result<u8, CheckStatus> {
        if payload.len() < self.min_len() {
            return Err(CheckStatus::WrongLength);
        }
        let counter = payload[self.offset + 1] & 0x0F;
        if payload[self.offset] != self.crc(payload, counter) {
            return Err(CheckStatus::WrongCrc);
        }
        Ok(counter)
    }

    /// A verified counter against the receiver's state.
    pub(crate) fn judge(&self, counter: u8, state: &mut CounterState) -> CheckStatus {
        judge_counter(state, counter, COUNTER_RANGE, self.max_delta_counter)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bitwise CRC-8 with polynomial 0x2F, register from 0xFF, final XOR
    /// 0xFF: the definition written out.
    fn crc8_2f(bytes: &[u8]) -> u8 {
        super::super::bitwise_crc8(0x2F, 0xFF, 0xFF, bytes)
    }

    const IDS: [u8; 16] = [
        0x10, 0x21, 0x32, 0x43, 0x54, 0x65, 0x76, 0x87, 0x98, 0xA9, 0xBA, 0xCB, 0xDC, 0xED, 0xFE,
        0x0F,
    ];

    #[test]
    fn the_library_crc_is_the_catalogues_crc_8h2f() {
        // The catalogue's check value of CRC-8/AUTOSAR on "123456789".
        assert_eq!(CRC8H2F.checksum(b"123456789"), 0xDF);
    }

    #[test]
    fn the_crc_covers_the_payload_after_byte_0_then_the_counters_data_id() {
        let p = Profile2::new(IDS);
        let mut frame = [0u8, 0xA0, 1, 2, 3, 4, 5, 6];
        p.protect(&mut frame, 9).unwrap();
        assert_eq!(frame[1], 0xA9, "the high nibble of byte 1 is kept");
        let mut input = frame[1..].to_vec();
        input.push(IDS[9]);
        assert_eq!(frame[0], crc8_2f(&input));
    }

    #[test]
    fn profile_22_skips_its_crc_byte_at_the_offset() {
        let mut p = Profile22::new(IDS);
        p.offset = 2;
        let mut frame = [0xEEu8, 0xDD, 0, 0, 1, 2];
        p.protect(&mut frame, 3).unwrap();
        let mut input = vec![0xEE, 0xDD];
        input.extend_from_slice(&frame[3..]);
        input.push(IDS[3]);
        assert_eq!(frame[2], crc8_2f(&input));
        assert_eq!(frame[3], 0x03);
        // A first counter of 3 is 4 past the initial 15: beyond a delta of 1.
        assert_eq!(
            p.check(Some(&frame), &mut CounterState::default()),
            CheckStatus::WrongSequence
        );
    }

    #[test]
    fn a_receiver_judges_each_counter_by_its_delta() {
        let mut p = Profile2::new(IDS);
        p.max_delta_counter = 3;
        let mut state = CounterState::default();
        let sent = [
            (0, CheckStatus::Ok),
            (2, CheckStatus::OkSomeLost),
            (2, CheckStatus::Repeated),
            (15, CheckStatus::WrongSequence),
            (0, CheckStatus::Ok),
            (3, CheckStatus::OkSomeLost),
            (7, CheckStatus::WrongSequence),
        ];
        for (counter, status) in sent {
            let mut frame = [0x33u8; 8];
            p.protect(&mut frame, counter).unwrap();
            assert_eq!(
                p.check(Some(&frame), &mut state),
                status,
                "counter {counter}"
            );
        }
    }

    #[test]
    fn a_frame_checked_with_another_data_id_list_is_a_wrong_crc() {
        let p = Profile2::new(IDS);
        let mut frame = [0u8; 8];
        p.protect(&mut frame, 5).unwrap();
        let mut ids = IDS;
        ids[5] ^= 0x80;
        let q = Profile2::new(ids);
        let mut state = CounterState::default();
        assert_eq!(q.check(Some(&frame), &mut state), CheckStatus::WrongCrc);
        assert_eq!(
            q.check(Some(&frame[..1]), &mut state),
            CheckStatus::WrongLength
        );
        assert_eq!(
            p.protect(&mut [0u8; 8], 16),
            Err(E2eError::CounterOutOfRange {
                counter: 16,
                max: 15
            })
        );
    }
}

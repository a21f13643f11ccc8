//! E2E Profile 5 (AUTOSAR E2E Protocol Specification, E2E Profile 5): a
//! 16-bit CRC (CRC-16/CCITT-FALSE, the catalogue's CRC-16/IBM-3740) in two
//! bytes, little endian, then an 8-bit counter, at a byte offset; the data
//! ID (16 bits) implicit, appended to the CRC's input low byte first.
//!
//! E2E_P05Protect: `Crc_CalculateCRC16` over the payload before the
//! header, then after the CRC (the counter included), then over the data
//! ID's low and high bytes; with offset 0 that is cantools'
//! `cantools.autosar.compute_profile5_crc` (tests/e2e_cantools.rs).

use super::{CheckStatus, CounterState, E2eError, check_max_delta, judge_counter};
use crc::{CRC_16_IBM_3740, Crc, Table};

/// CRC-16/CCITT-FALSE of the CRC library (`Crc_CalculateCRC16`).
const CRC16: Crc<u16, Table<16>> = Crc::<u16, Table<16>>::new(&CRC_16_IBM_3740);

/// The counter's range: 0 to 255.
const COUNTER_RANGE: u16 = 256;

/// A Profile 5 configuration (E2E_P05ConfigType, the payload's length
/// being the data length).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Profile5 {
    /// The data ID that identifies the protected data.
    pub data_id: u16,
    /// Where the header (CRC low byte, CRC high byte, counter) starts, in
    /// bytes.
    pub offset: usize,
    /// The largest counter step still `OkSomeLost`, 1 to 255.
    pub max_delta_counter: u8,
}

impl Profile5 {
    /// The header at byte 0, a maximum delta counter of 1.
    #[must_use]
    pub fn new(data_id: u16) -> Self {
        Self {
            data_id,
            offset: 0,
            max_delta_counter: 1,
        }
    }

    /// The configuration checked: a maximum delta counter of at least 1.
    ///
    /// # Errors
    /// [`E2eError::BadConfig`].
    pub fn validate(&self) -> Result<(), E2eError> {
        check_max_delta(self.max_delta_counter, COUNTER_RANGE)
    }

    /// The shortest payload this layout fits in.
    #[must_use]
    pub fn min_len(&self) -> usize {
        self.offset + 3
    }

    /// The CRC of `payload`, its two CRC bytes skipped, with the data ID.
    fn crc(&self, payload: &[u8]) -> u16 {
        let mut digest = CRC16.digest();
        digest.update(&payload[..self.offset]);
        digest.update(&payload[self.offset + 2..]);
        digest.update(&self.data_id.to_le_bytes());
        digest.finalize()
    }

    /// Protect a payload for sending: write `counter` (the sender counts,
    /// wrapping from 255 to 0), then the CRC.
    ///
    /// # Errors
    /// [`E2eError::PayloadTooShort`].
    pub fn protect(&self, payload: &mut [u8], counter: u8) -> Result<(), E2eError> {
        if payload.len() < self.min_len() {
            return Err(E2eError::PayloadTooShort {
                len: payload.len(),
                min: self.min_len(),
            });
        }
        payload[self.offset + 2] = counter;
        let crc = self.crc(payload).to_le_bytes();
        payload[self.offset..self.offset + 2].copy_from_slice(&crc);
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
        let received = u16::from_le_bytes([payload[self.offset], payload[self.offset + 1]]);
        if received != self.crc(payload) {
            return Err(CheckStatus::WrongCrc);
        }
        Ok(payload[self.offset + 2])
    }

    /// A verified counter against the receiver's state.
    pub(crate) fn judge(&self, counter: u8, state: &mut CounterState) -> CheckStatus {
        judge_counter(state, counter, COUNTER_RANGE, self.max_delta_counter)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bitwise CRC-16 with polynomial 0x1021, register from 0xFFFF, no
    /// reflection, no final XOR: the definition written out.
    fn crc16_ccitt_false(bytes: &[u8]) -> u16 {
        let mut r = 0xFFFFu16;
        for &b in bytes {
            r ^= u16::from(b) << 8;
            for _ in 0..8 {
                r = if r & 0x8000 != 0 {
                    (r << 1) ^ 0x1021
                } else {
                    r << 1
                };
            }
        }
        r
    }

    #[test]
    fn the_library_crc_is_the_catalogues_ccitt_false() {
        // The catalogue's check value of CRC-16/IBM-3740 on "123456789".
        assert_eq!(CRC16.checksum(b"123456789"), 0x29B1);
        assert_eq!(crc16_ccitt_false(b"123456789"), 0x29B1);
    }

    #[test]
    fn the_crc_is_little_endian_over_the_rest_then_the_data_id_low_byte_first() {
        let p = Profile5::new(0x1234);
        let mut frame = [0u8, 0, 0, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE];
        p.protect(&mut frame, 0x42).unwrap();
        assert_eq!(frame[2], 0x42);
        let mut input = frame[2..].to_vec();
        input.extend_from_slice(&[0x34, 0x12]);
        assert_eq!(
            u16::from_le_bytes([frame[0], frame[1]]),
            crc16_ccitt_false(&input)
        );
    }

    #[test]
    fn an_offset_header_leaves_the_bytes_before_it_in_the_crc() {
        let mut p = Profile5::new(0xBEEF);
        p.offset = 3;
        let mut frame = [1u8, 2, 3, 0, 0, 0, 9, 9];
        p.protect(&mut frame, 7).unwrap();
        let mut input = vec![1, 2, 3];
        input.extend_from_slice(&frame[5..]);
        input.extend_from_slice(&[0xEF, 0xBE]);
        assert_eq!(
            u16::from_le_bytes([frame[3], frame[4]]),
            crc16_ccitt_false(&input)
        );
        assert_eq!(
            p.check(Some(&frame), &mut CounterState::default()),
            CheckStatus::WrongSequence
        );
    }

    #[test]
    fn a_receiver_follows_the_counter_through_its_wrap() {
        let mut p = Profile5::new(0x0101);
        p.max_delta_counter = 3;
        let mut state = CounterState::default();
        let sent = [
            (0, CheckStatus::Ok),
            (1, CheckStatus::Ok),
            (4, CheckStatus::OkSomeLost),
            (4, CheckStatus::Repeated),
            (253, CheckStatus::WrongSequence),
            (255, CheckStatus::OkSomeLost),
            (0, CheckStatus::Ok),
        ];
        for (counter, status) in sent {
            let mut frame = [0u8; 16];
            p.protect(&mut frame, counter).unwrap();
            assert_eq!(
                p.check(Some(&frame), &mut state),
                status,
                "counter {counter}"
            );
        }
        let mut frame = [0u8; 16];
        p.protect(&mut frame, 1).unwrap();
        frame[15] = 1;
        assert_eq!(p.check(Some(&frame), &mut state), CheckStatus::WrongCrc);
        assert_eq!(
            p.check(Some(&frame[..2]), &mut state),
            CheckStatus::WrongLength
        );
        assert_eq!(p.check(None, &mut state), CheckStatus::NoNewData);
        assert_eq!(state.last_counter(), Some(0));
        assert_eq!(
            p.protect(&mut [0u8; 2], 0),
            Err(E2eError::PayloadTooShort { len: 2, min: 3 })
        );
    }
}

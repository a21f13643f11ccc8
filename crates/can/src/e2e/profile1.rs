//! E2E Profile 1 (AUTOSAR E2E Protocol Specification, E2E Profile 1): an
//! 8-bit CRC (the SAE J1850 polynomial 0x1D) over the data ID and the
//! payload but its CRC byte, and a 4-bit counter from 0 to 14.
//!
//! The CRC is computed as the specification's E2E_P01Protect does: each
//! call of `Crc_CalculateCRC8` after the first starts from its start value
//! XOR 0xFF, and the result is XORed with 0xFF again at the end, so the
//! register runs from 0x00 to the end with no final XOR (the catalogue's
//! SAE J1850 with an initial value of 0x00, the library's XOR undone).

use super::{
    CheckStatus, CounterState, E2eError, check_max_delta, judge_counter, read_nibble, write_nibble,
};
use crc::{CRC_8_SAE_J1850, Crc, Table};

/// The SAE J1850 CRC of the CRC library (`Crc_CalculateCRC8`).
const CRC8: Crc<u8, Table<16>> = Crc::<u8, Table<16>>::new(&CRC_8_SAE_J1850);

/// Profile 1's counter: 0 to 14 (15 is not a counter value).
const COUNTER_RANGE: u16 = 15;

/// How the 16-bit data ID enters the CRC (E2E_P01DataIDMode).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DataIdMode {
    /// Both bytes, low then high (E2E variant 1A).
    Both,
    /// The low byte for an even counter, the high byte for an odd one
    /// (variant 1B).
    Alt,
    /// The low byte only; the high byte is never used.
    Low,
    /// The low byte and a 0x00 byte in the CRC, the low nibble of the high
    /// byte sent in the payload at `data_id_nibble_offset_bits` (variant
    /// 1C, for 12-bit data IDs).
    Nibble,
}

/// A Profile 1 configuration (E2E_P01ConfigType, the payload's length
/// being the data length).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Profile1 {
    /// The data ID that identifies the protected data.
    pub data_id: u16,
    /// How the data ID enters the CRC.
    pub mode: DataIdMode,
    /// Where the CRC byte is, in bits (a multiple of 8).
    pub crc_offset_bits: usize,
    /// Where the counter's 4 bits are, in bits (a multiple of 4).
    pub counter_offset_bits: usize,
    /// Where the data ID nibble is in [`DataIdMode::Nibble`], in bits (a
    /// multiple of 4); unused in the other modes.
    pub data_id_nibble_offset_bits: usize,
    /// The largest counter step still `OkSomeLost`, 1 to 14.
    pub max_delta_counter: u8,
}

impl Profile1 {
    /// The specification's usual layout (variant 1A/1C): the CRC in byte 0,
    /// the counter in the low nibble of byte 1, the data ID nibble in the
    /// high nibble of byte 1; a maximum delta counter of 1.
    #[must_use]
    pub fn new(data_id: u16, mode: DataIdMode) -> Self {
        Self {
            data_id,
            mode,
            crc_offset_bits: 0,
            counter_offset_bits: 8,
            data_id_nibble_offset_bits: 12,
            max_delta_counter: 1,
        }
    }

    /// The largest counter a sender may use: 14.
    pub const MAX_COUNTER: u8 = 14;

    /// The configuration checked: offsets on byte or nibble boundaries, not
    /// overlapping, and a maximum delta counter from 1 to 14.
    ///
    /// # Errors
    /// [`E2eError::BadConfig`] saying what is wrong.
    pub fn validate(&self) -> Result<(), E2eError> {
        check_max_delta(self.max_delta_counter, COUNTER_RANGE)?;
        if !self.crc_offset_bits.is_multiple_of(8) {
            return Err(E2eError::BadConfig(
                "the CRC offset must be a multiple of 8 bits",
            ));
        }
        if !self.counter_offset_bits.is_multiple_of(4)
            || !self.data_id_nibble_offset_bits.is_multiple_of(4)
        {
            return Err(E2eError::BadConfig(
                "the counter and data ID nibble offsets must be multiples of 4 bits",
            ));
        }
        let crc = self.crc_offset_bits / 4;
        let counter = self.counter_offset_bits / 4;
        let nibble = self.data_id_nibble_offset_bits / 4;
        if counter == crc || counter == crc + 1 {
            return Err(E2eError::BadConfig("the counter overlaps the CRC"));
        }
        if self.mode == DataIdMode::Nibble
            && (nibble == crc || nibble == crc + 1 || nibble == counter)
        {
            return Err(E2eError::BadConfig(
                "the data ID nibble overlaps the CRC or the counter",
            ));
        }
        Ok(())
    }

    /// The shortest payload this layout fits in.
    #[must_use]
    pub fn min_len(&self) -> usize {
        let mut end = (self.crc_offset_bits / 8).max(self.counter_offset_bits / 8);
        if self.mode == DataIdMode::Nibble {
            end = end.max(self.data_id_nibble_offset_bits / 8);
        }
        end + 1
    }

    /// The CRC of `payload` (its CRC byte skipped) with the counter it
    /// carries.
    fn crc(&self, payload: &[u8], counter: u8) -> u8 {
        let [low, high] = self.data_id.to_le_bytes();
        let mut digest = CRC8.digest_with_initial(0x00);
        match self.mode {
            DataIdMode::Both => digest.update(&[low, high]),
            DataIdMode::Low => digest.update(&[low]),
            DataIdMode::Alt => digest.update(&[if counter.is_multiple_of(2) { low } else { high }]),
            DataIdMode::Nibble => digest.update(&[low, 0x00]),
        }
        let at = self.crc_offset_bits / 8;
        digest.update(&payload[..at]);
        digest.update(&payload[at + 1..]);
        digest.finalize() ^ 0xFF
    }

    /// Protect a payload for sending (E2E_P01Protect): write `counter`
    /// (0 to 14; the sender counts), the data ID nibble in
    /// [`DataIdMode::Nibble`], then the CRC.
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
        write_nibble(payload, self.counter_offset_bits, counter);
        if self.mode == DataIdMode::Nibble {
            write_nibble(
                payload,
                self.data_id_nibble_offset_bits,
                (self.data_id >> 8).to_le_bytes()[0],
            );
        }
        let crc = self.crc(payload, counter);
        payload[self.crc_offset_bits / 8] = crc;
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
        let counter = read_nibble(payload, self.counter_offset_bits);
        if payload[self.crc_offset_bits / 8] != self.crc(payload, counter) {
            return Err(CheckStatus::WrongCrc);
        }
        if self.mode == DataIdMode::Nibble
            && read_nibble(payload, self.data_id_nibble_offset_bits)
                != (self.data_id >> 8).to_le_bytes()[0] & 0x0F
        {
            return Err(CheckStatus::WrongCrc);
        }
        if counter > Self::MAX_COUNTER {
            return Err(CheckStatus::WrongSequence);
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

    /// A bitwise CRC-8 with polynomial 0x1D, no reflection, register from
    /// 0x00, no final XOR: the definition written out, independent of the
    /// `crc` crate's tables.
    fn crc8_1d(bytes: &[u8]) -> u8 {
        super::super::bitwise_crc8(0x1D, 0x00, 0x00, bytes)
    }

    #[test]
    fn the_library_crc_is_the_catalogues_sae_j1850() {
        // The catalogue's check value of CRC-8/SAE-J1850 on "123456789".
        assert_eq!(CRC8.checksum(b"123456789"), 0x4B);
    }

    #[test]
    fn each_data_id_mode_puts_the_documented_bytes_into_the_crc() {
        let payload = [0u8, 0, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66];
        let rest = &payload[1..];
        let cases = [
            (DataIdMode::Both, 3, vec![0x34, 0x12]),
            (DataIdMode::Low, 3, vec![0x34]),
            (DataIdMode::Alt, 2, vec![0x34]),
            (DataIdMode::Alt, 3, vec![0x12]),
            (DataIdMode::Nibble, 3, vec![0x34, 0x00]),
        ];
        for (mode, counter, id_bytes) in cases {
            let p = Profile1::new(0x1234, mode);
            let mut frame = payload;
            p.protect(&mut frame, counter).unwrap();
            let mut expected = frame[1..].to_vec();
            expected.splice(0..0, id_bytes);
            assert_eq!(frame[0], crc8_1d(&expected), "{mode:?}, counter {counter}");
            assert_eq!(frame[1] & 0x0F, counter);
            assert_eq!(&frame[2..], &rest[1..]);
        }
    }

    #[test]
    fn nibble_mode_sends_the_high_bytes_low_nibble_and_checks_it() {
        let p = Profile1::new(0x0A34, DataIdMode::Nibble);
        let mut frame = [0u8; 8];
        p.protect(&mut frame, 0).unwrap();
        assert_eq!(frame[1], 0xA0);
        let mut state = CounterState::default();
        assert_eq!(p.check(Some(&frame), &mut state), CheckStatus::Ok);
        let other = Profile1::new(0x0B34, DataIdMode::Nibble);
        assert_eq!(
            other.check(Some(&frame), &mut CounterState::default()),
            CheckStatus::WrongCrc
        );
    }

    #[test]
    fn a_receiver_follows_a_senders_counter_through_its_wrap_at_14() {
        let mut p = Profile1::new(0x0123, DataIdMode::Both);
        p.max_delta_counter = 2;
        let mut state = CounterState::default();
        // Sent counters and the statuses a receiver of every one expects.
        let sent = [
            (0, CheckStatus::Ok),
            (1, CheckStatus::Ok),
            (1, CheckStatus::Repeated),
            (3, CheckStatus::OkSomeLost),
            (13, CheckStatus::WrongSequence),
            (14, CheckStatus::Ok),
            (0, CheckStatus::Ok),
            (2, CheckStatus::OkSomeLost),
        ];
        for (counter, status) in sent {
            let mut frame = [0x5Au8; 8];
            p.protect(&mut frame, counter).unwrap();
            assert_eq!(
                p.check(Some(&frame), &mut state),
                status,
                "counter {counter}"
            );
        }
        assert_eq!(p.check(None, &mut state), CheckStatus::NoNewData);
        assert_eq!(state.last_counter(), Some(2));
    }

    #[test]
    fn a_corrupt_frame_is_a_wrong_crc_and_leaves_the_state_alone() {
        let p = Profile1::new(0x0123, DataIdMode::Both);
        let mut frame = [0u8; 8];
        p.protect(&mut frame, 4).unwrap();
        frame[5] ^= 0x01;
        let mut state = CounterState::default();
        assert_eq!(p.check(Some(&frame), &mut state), CheckStatus::WrongCrc);
        assert_eq!(state.last_counter(), None);
        assert_eq!(
            p.check(Some(&frame[..1]), &mut state),
            CheckStatus::WrongLength
        );
    }

    #[test]
    fn counter_15_and_short_payloads_are_refused() {
        let p = Profile1::new(1, DataIdMode::Both);
        assert_eq!(
            p.protect(&mut [0u8; 8], 15),
            Err(E2eError::CounterOutOfRange {
                counter: 15,
                max: 14
            })
        );
        assert_eq!(
            p.protect(&mut [0u8; 1], 0),
            Err(E2eError::PayloadTooShort { len: 1, min: 2 })
        );
        // A frame with counter 15 and a good CRC (made by hand).
        let mut frame = [0u8; 8];
        frame[1] = 0x0F;
        frame[0] = p.crc(&frame, 15);
        assert_eq!(
            p.check(Some(&frame), &mut CounterState::default()),
            CheckStatus::WrongSequence
        );
    }

    #[test]
    fn overlapping_layouts_are_refused() {
        let mut p = Profile1::new(1, DataIdMode::Nibble);
        assert_eq!(p.validate(), Ok(()));
        p.counter_offset_bits = 4;
        assert!(p.validate().is_err());
        p.counter_offset_bits = 8;
        p.data_id_nibble_offset_bits = 8;
        assert!(p.validate().is_err());
        p.data_id_nibble_offset_bits = 12;
        p.max_delta_counter = 15;
        assert!(p.validate().is_err());
    }
}

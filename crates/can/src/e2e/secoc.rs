//! AUTOSAR SecOC (Specification of Secure Onboard Communication): a
//! secured PDU is the authentic payload, then the freshness value's last
//! bits, then the authenticator's first bits, packed most significant bit
//! first; the authenticator is AES-128-CMAC (RFC 4493) over the data ID
//! (16 bits, big endian), the payload and the complete freshness value
//! (its bits most significant first, padded with zeros to whole bytes).
//! That is the layout of cantools' `cantools.autosar.apply_authenticator`.
//!
//! The receiver rebuilds the complete freshness value from its truncated
//! part and the last one it accepted, as SecOC's freshness value manager
//! does: the smallest value above the last accepted whose last bits are
//! the received ones, accepted if it is at most
//! [`SecOcConfig::acceptance_window`] beyond the last accepted and the
//! authenticator matches.
//!
//! Toyota's layout ([`SecOcConfig::toyota`], [`ToyotaFreshness`]; opendbc's
//! `opendbc/car/secoc.py`): a 4-byte payload, a 48-bit freshness value
//! (trip counter 16 bits, reset counter 20, message counter 8, reset flag
//! 2, padding 2), its 4 bits above the padding in the frame, and a 28-bit
//! authenticator: an 8-byte frame. The padding is the zero fill of a
//! 46-bit freshness value.
//!
//! Keys are passed in by the caller; nothing here reads one.

use aes::Aes128;
use cmac::digest::KeyInit;
use cmac::{Cmac, Mac};

/// A SecOC configuration of one secured PDU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SecOcConfig {
    /// The data ID authenticated with the payload (Toyota: the CAN
    /// identifier).
    pub data_id: u16,
    /// The authentic payload's length in bytes.
    pub payload_len: usize,
    /// The complete freshness value's length in bits, 1 to 64.
    pub freshness_bits: u32,
    /// How many of its last bits the PDU carries, 0 to `freshness_bits`.
    pub freshness_tx_bits: u32,
    /// How many of the authenticator's first bits the PDU carries, 1 to
    /// 128.
    pub mac_bits: u32,
    /// How far beyond the last accepted freshness value a received one may
    /// be, in freshness units, at least 1.
    pub acceptance_window: u64,
}

/// Why a configuration or a sender's input is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SecOcError {
    /// A configuration value outside its range.
    #[error("invalid SecOC configuration: {0}")]
    BadConfig(&'static str),
    /// The payload is not the configured length.
    #[error("a payload of {len} bytes, the configuration says {expected}")]
    PayloadLength {
        /// The payload's length.
        len: usize,
        /// The configured length.
        expected: usize,
    },
    /// The output buffer cannot hold the secured PDU.
    #[error("a buffer of {len} bytes cannot hold the secured PDU of {needed}")]
    BufferTooShort {
        /// The buffer's length.
        len: usize,
        /// The secured PDU's length.
        needed: usize,
    },
    /// The freshness value has more bits than configured.
    #[error("freshness value {value:#x} is wider than {bits} bits")]
    FreshnessTooWide {
        /// The value passed in.
        value: u64,
        /// The configured width.
        bits: u32,
    },
}

/// Why a received secured PDU is not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum VerifyError {
    /// The PDU is shorter than the configuration's secured PDU.
    #[error("a secured PDU of {len} bytes, the configuration needs {needed}")]
    TooShort {
        /// The PDU's length.
        len: usize,
        /// The configured secured PDU's length.
        needed: usize,
    },
    /// The authenticator does not match at the rebuilt freshness value (nor
    /// at an older one).
    #[error("the authenticator does not match")]
    MacMismatch,
    /// The authenticator matches an already accepted or older freshness
    /// value: a replay.
    #[error("freshness value {freshness:#x} is not newer than the last accepted: replayed")]
    Replayed {
        /// The old freshness value the authenticator matched.
        freshness: u64,
    },
    /// The rebuilt freshness value lies beyond the acceptance window (or
    /// past the freshness value's width).
    #[error("the freshness value is outside the acceptance window")]
    OutsideWindow,
}

/// A receiver's freshness memory: the smallest freshness value it will
/// accept next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FreshnessState {
    /// The smallest acceptable value; `None` once the largest value has
    /// been accepted.
    next: Option<u64>,
    latest: Option<u64>,
}

impl FreshnessState {
    /// A receiver that accepts `first` or later (after a start, or after a
    /// synchronisation message: Toyota's trip and reset counters with a
    /// message counter of 0).
    #[must_use]
    pub fn expecting(first: u64) -> Self {
        Self {
            next: Some(first),
            latest: None,
        }
    }

    /// A receiver whose last accepted freshness value was `latest`.
    #[must_use]
    pub fn after(latest: u64) -> Self {
        Self {
            next: latest.checked_add(1),
            latest: Some(latest),
        }
    }

    /// The last freshness value accepted, if any.
    #[must_use]
    pub fn latest_accepted(&self) -> Option<u64> {
        self.latest
    }
}

/// A verified PDU: its complete freshness value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verified {
    /// The complete freshness value the authenticator matched.
    pub freshness: u64,
}

impl SecOcConfig {
    /// Toyota's layout for the message of CAN identifier `id`: 4 payload
    /// bytes, a 46-bit freshness value, 4 of its bits and 28 bits of
    /// authenticator in the frame; a window of 3 message counter steps (a
    /// step is 4 freshness units, see [`ToyotaFreshness::value`]).
    #[must_use]
    pub fn toyota(id: u16) -> Self {
        Self {
            data_id: id,
            payload_len: 4,
            freshness_bits: 46,
            freshness_tx_bits: 4,
            mac_bits: 28,
            acceptance_window: 3 * 4,
        }
    }

    /// The configuration checked.
    ///
    /// # Errors
    /// [`SecOcError::BadConfig`] saying which value is out of range.
    pub fn validate(&self) -> Result<(), SecOcError> {
        if !(1..=64).contains(&self.freshness_bits) {
            return Err(SecOcError::BadConfig(
                "the freshness value has 1 to 64 bits",
            ));
        }
        if self.freshness_tx_bits > self.freshness_bits {
            return Err(SecOcError::BadConfig(
                "the truncated freshness value is wider than the complete one",
            ));
        }
        if !(1..=128).contains(&self.mac_bits) {
            return Err(SecOcError::BadConfig(
                "the truncated authenticator has 1 to 128 bits",
            ));
        }
        if self.payload_len > usize::from(u16::MAX) {
            return Err(SecOcError::BadConfig(
                "the payload has at most 65,535 bytes (a PDU length)",
            ));
        }
        if self.acceptance_window == 0 {
            return Err(SecOcError::BadConfig("the acceptance window is at least 1"));
        }
        Ok(())
    }

    /// The secured PDU's length: the payload, then the truncated freshness
    /// value and authenticator rounded up to whole bytes.
    #[must_use]
    pub fn secured_len(&self) -> usize {
        self.payload_len + (self.freshness_tx_bits + self.mac_bits).div_ceil(8) as usize
    }
}

/// Toyota's freshness value (opendbc `opendbc/car/secoc.py`), as the 46
/// bits above its padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ToyotaFreshness {
    /// The trip counter.
    pub trip: u16,
    /// The reset counter, 20 bits; its last 2 bits are the reset flag.
    pub reset: u32,
    /// The message counter.
    pub message: u8,
}

impl ToyotaFreshness {
    /// The 46-bit value: trip counter, reset counter, message counter,
    /// reset flag, most significant first.
    #[must_use]
    pub fn value(&self) -> u64 {
        let reset = u64::from(self.reset & 0xF_FFFF);
        (u64::from(self.trip) << 30)
            | (reset << 10)
            | (u64::from(self.message) << 2)
            | (reset & 0b11)
    }

    /// The counters of a 46-bit value (the reset flag being the reset
    /// counter's last bits, it is not kept).
    #[must_use]
    pub fn from_value(value: u64) -> Self {
        Self {
            trip: u16::try_from((value >> 30) & 0xFFFF).unwrap_or(0),
            reset: u32::try_from((value >> 10) & 0xF_FFFF).unwrap_or(0),
            message: ((value >> 2) & 0xFF).to_le_bytes()[0],
        }
    }
}

/// A SecOC sender or receiver of one PDU: its configuration and its key's
/// AES-128 schedule, made once.
#[derive(Clone)]
pub struct SecOc {
    config: SecOcConfig,
    cmac: Cmac<Aes128>,
}

impl std::fmt::Debug for SecOc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The key schedule is the key: never printed.
        f.debug_struct("SecOc")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

/// Write the `bits` low bits of `value` into `buf` from bit `start`, most
/// significant first (bit 0 the most significant bit of byte 0).
fn put_bits(buf: &mut [u8], start: usize, bits: u32, value: u128) {
    for i in 0..bits {
        let bit = (value >> (bits - 1 - i)) & 1 == 1;
        let at = start + i as usize;
        let mask = 0x80u8 >> (at % 8);
        if bit {
            buf[at / 8] |= mask;
        } else {
            buf[at / 8] &= !mask;
        }
    }
}

/// Read `bits` bits of `buf` from bit `start`, as [`put_bits`] writes
/// them.
fn get_bits(buf: &[u8], start: usize, bits: u32) -> u128 {
    (0..bits).fold(0u128, |acc, i| {
        let at = start + i as usize;
        (acc << 1) | u128::from((buf[at / 8] >> (7 - at % 8)) & 1)
    })
}

impl SecOc {
    /// A sender or receiver with the caller's 128-bit key.
    ///
    /// # Errors
    /// [`SecOcError::BadConfig`] from [`SecOcConfig::validate`].
    pub fn new(config: SecOcConfig, key: &[u8; 16]) -> Result<Self, SecOcError> {
        config.validate()?;
        Ok(Self {
            config,
            cmac: Cmac::<Aes128>::new(key.into()),
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &SecOcConfig {
        &self.config
    }

    /// AES-128-CMAC of the concatenated `parts`.
    fn cmac(&self, parts: &[&[u8]]) -> u128 {
        let mut mac = self.cmac.clone();
        for part in parts {
            mac.update(part);
        }
        u128::from_be_bytes(mac.finalize().into_bytes().into())
    }

    /// The truncated authenticator of `payload` (the configured length) at
    /// the complete `freshness` value: the CMAC's first
    /// [`SecOcConfig::mac_bits`] bits.
    #[must_use]
    pub fn authenticator(&self, payload: &[u8], freshness: u64) -> u128 {
        let c = &self.config;
        let bytes = c.freshness_bits.div_ceil(8);
        let pad = 8 * bytes - c.freshness_bits;
        let n = bytes as usize;
        let fv = (freshness << pad).to_be_bytes();
        let full = self.cmac(&[&c.data_id.to_be_bytes(), payload, &fv[8 - n..]]);
        full >> (128 - c.mac_bits)
    }

    /// The secured PDU of `payload` at the complete `freshness` value into
    /// `out`; returns its length ([`SecOcConfig::secured_len`]). Bytes of
    /// `out` past it are left alone; the last byte's spare bits are zero.
    ///
    /// # Errors
    /// [`SecOcError::PayloadLength`], [`SecOcError::BufferTooShort`],
    /// [`SecOcError::FreshnessTooWide`].
    pub fn protect(
        &self,
        payload: &[u8],
        freshness: u64,
        out: &mut [u8],
    ) -> Result<usize, SecOcError> {
        let c = &self.config;
        if payload.len() != c.payload_len {
            return Err(SecOcError::PayloadLength {
                len: payload.len(),
                expected: c.payload_len,
            });
        }
        let needed = c.secured_len();
        if out.len() < needed {
            return Err(SecOcError::BufferTooShort {
                len: out.len(),
                needed,
            });
        }
        if c.freshness_bits < 64 && freshness >> c.freshness_bits != 0 {
            return Err(SecOcError::FreshnessTooWide {
                value: freshness,
                bits: c.freshness_bits,
            });
        }
        out[..c.payload_len].copy_from_slice(payload);
        out[c.payload_len..needed].fill(0);
        let start = 8 * c.payload_len;
        let truncated = u128::from(freshness) & low_mask(c.freshness_tx_bits);
        put_bits(out, start, c.freshness_tx_bits, truncated);
        put_bits(
            out,
            start + c.freshness_tx_bits as usize,
            c.mac_bits,
            self.authenticator(payload, freshness),
        );
        Ok(needed)
    }

    /// Verify a received secured PDU (its first
    /// [`SecOcConfig::secured_len`] bytes): rebuild the complete freshness
    /// value, check it against the window and the authenticator, and on
    /// success remember it in `state`. The payload is the PDU's first
    /// [`SecOcConfig::payload_len`] bytes.
    ///
    /// # Errors
    /// Why it is not accepted ([`VerifyError`]); `state` is then unchanged.
    pub fn verify(&self, pdu: &[u8], state: &mut FreshnessState) -> Result<Verified, VerifyError> {
        let c = &self.config;
        let needed = c.secured_len();
        if pdu.len() < needed {
            return Err(VerifyError::TooShort {
                len: pdu.len(),
                needed,
            });
        }
        let start = 8 * c.payload_len;
        let received_fv =
            u64::try_from(get_bits(pdu, start, c.freshness_tx_bits)).unwrap_or(u64::MAX);
        let received_mac = get_bits(pdu, start + c.freshness_tx_bits as usize, c.mac_bits);
        let payload = &pdu[..c.payload_len];
        let (fresh, old) = self.candidates(received_fv, state);
        if let Some(fv) = fresh
            && self.authenticator(payload, fv) == received_mac
        {
            state.next = fv.checked_add(1);
            state.latest = Some(fv);
            return Ok(Verified { freshness: fv });
        }
        if let Some(fv) = old
            && self.authenticator(payload, fv) == received_mac
        {
            return Err(VerifyError::Replayed { freshness: fv });
        }
        if fresh.is_none() {
            return Err(VerifyError::OutsideWindow);
        }
        Err(VerifyError::MacMismatch)
    }

    /// The freshness values a truncated one stands for: the smallest
    /// acceptable one with those last bits, if inside the window and the
    /// width; and the largest older one, for telling a replay.
    fn candidates(&self, truncated: u64, state: &FreshnessState) -> (Option<u64>, Option<u64>) {
        let c = &self.config;
        let width = low_mask(c.freshness_bits);
        let mask = u64::try_from(low_mask(c.freshness_tx_bits)).unwrap_or(u64::MAX);
        let Some(next) = state.next else {
            // Every value has been used: only replays are left.
            let old = state
                .latest
                .map(|l| (l & !mask) | truncated)
                .filter(|&v| state.latest.is_some_and(|l| v <= l));
            return (None, old);
        };
        let step = if c.freshness_tx_bits >= 64 {
            None
        } else {
            Some(1u64 << c.freshness_tx_bits)
        };
        let mut fresh = Some((next & !mask) | truncated);
        if let Some(v) = fresh
            && v < next
        {
            fresh = step.and_then(|s| v.checked_add(s));
        }
        let old = match (fresh, step) {
            (Some(v), Some(s)) => v.checked_sub(s),
            (None, Some(_)) => Some((next & !mask) | truncated).filter(|&v| v < next),
            (Some(_), None) => None,
            (None, None) => Some(truncated),
        }
        .filter(|&v| v < next);
        let in_window = |v: &u64| u128::from(*v) <= width && *v - next < c.acceptance_window;
        (fresh.filter(in_window), old)
    }
}

/// The `bits` low bits set (all 128 for 128).
fn low_mask(bits: u32) -> u128 {
    if bits >= 128 {
        u128::MAX
    } else {
        (1u128 << bits) - 1
    }
}

/// The counters a Toyota synchronisation message carries: the trip counter
/// and the reset counter (20 bits). Ordered as the freshness value orders
/// them: trip first, then reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub struct SyncCounters {
    /// The trip counter.
    pub trip: u16,
    /// The reset counter, 20 bits.
    pub reset: u32,
}

/// Toyota's synchronisation message (opendbc `opendbc/car/secoc.py`,
/// `build_sync_mac`; `SECOC_SYNCHRONIZATION`, identifier 0x0F, in its
/// `toyota_secoc_pt.dbc`): 8 bytes, the trip counter (16 bits), the reset
/// counter (20 bits) and a 28-bit authenticator, most significant first.
/// The authenticator is the first 28 bits of AES-128-CMAC over the data ID
/// (16 bits, the identifier), the trip counter and the reset counter
/// zero-padded to 24 bits: exactly a [`SecOc`] PDU whose payload is the
/// trip counter and whose 20-bit freshness value, sent whole, is the reset
/// counter. A receiver checks the authenticator only; which counters it
/// takes is the caller's rule (newer than the last ones).
#[derive(Debug, Clone)]
pub struct ToyotaSync {
    secoc: SecOc,
}

impl ToyotaSync {
    /// The message's length.
    pub const LEN: usize = 8;

    /// The synchronisation message of data ID `data_id` (Toyota: 0x0F)
    /// with the caller's key.
    #[must_use]
    pub fn new(data_id: u16, key: &[u8; 16]) -> Self {
        let config = SecOcConfig {
            data_id,
            payload_len: 2,
            freshness_bits: 20,
            freshness_tx_bits: 20,
            mac_bits: 28,
            acceptance_window: 1,
        };
        Self {
            // The constants above are in range.
            secoc: SecOc {
                config,
                cmac: Cmac::<Aes128>::new(key.into()),
            },
        }
    }

    /// The data ID.
    #[must_use]
    pub fn data_id(&self) -> u16 {
        self.secoc.config.data_id
    }

    /// The message of `counters`, as the sender writes it.
    ///
    /// # Errors
    /// [`SecOcError::FreshnessTooWide`] for a reset counter beyond 20 bits.
    pub fn frame(&self, counters: SyncCounters) -> Result<[u8; Self::LEN], SecOcError> {
        let mut out = [0u8; Self::LEN];
        self.secoc.protect(
            &counters.trip.to_be_bytes(),
            u64::from(counters.reset),
            &mut out,
        )?;
        Ok(out)
    }

    /// The counters of a received message whose authenticator matches.
    ///
    /// # Errors
    /// [`VerifyError::TooShort`] for fewer than 8 bytes,
    /// [`VerifyError::MacMismatch`] when the authenticator does not match.
    pub fn verify(&self, data: &[u8]) -> Result<SyncCounters, VerifyError> {
        if data.len() < Self::LEN {
            return Err(VerifyError::TooShort {
                len: data.len(),
                needed: Self::LEN,
            });
        }
        let trip = u16::from_be_bytes([data[0], data[1]]);
        let reset = u32::try_from(get_bits(data, 16, 20)).unwrap_or(u32::MAX);
        let mac = get_bits(data, 36, 28);
        if self.secoc.authenticator(&data[..2], u64::from(reset)) != mac {
            return Err(VerifyError::MacMismatch);
        }
        Ok(SyncCounters { trip, reset })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    /// RFC 4493 section 4: the key and the messages of its examples.
    const RFC_KEY: [u8; 16] = [
        0x2b, 0x7e, 0x15, 0x16, 0x28, 0xae, 0xd2, 0xa6, 0xab, 0xf7, 0x15, 0x88, 0x09, 0xcf, 0x4f,
        0x3c,
    ];
    const RFC_M: &str = "6bc1bee22e409f96e93d7e117393172aae2d8a571e03ac9c9eb76fac45af8e5130c81c46a35ce411e5fbc1191a0a52eff69f2445df4f9b17ad2b417be66c3710";

    #[test]
    fn aes_cmac_gives_rfc_4493s_four_examples() {
        let secoc = SecOc::new(SecOcConfig::toyota(0), &RFC_KEY).unwrap();
        let m = hex(RFC_M);
        let examples = [
            (0, "bb1d6929e95937287fa37d129b756746"),
            (16, "070a16b46b4d4144f79bdd9dd04a287c"),
            (40, "dfa66747de9ae63030ca32611497c827"),
            (64, "51f0bebf7e3b9d92fc49741779363cfe"),
        ];
        for (len, tag) in examples {
            let expected = u128::from_be_bytes(hex(tag).try_into().unwrap());
            assert_eq!(secoc.cmac(&[&m[..len]]), expected, "example of {len} bytes");
            // In pieces, as the authenticator feeds it.
            let (a, b) = m[..len].split_at(len / 3);
            assert_eq!(secoc.cmac(&[a, b]), expected);
        }
    }

    #[test]
    fn toyotas_freshness_value_is_opendbcs_48_bits_without_the_padding() {
        let f = ToyotaFreshness {
            trip: 0x1234,
            reset: 0xABCDE,
            message: 0x5A,
        };
        // opendbc: pack('>HI', trip, reset << 12 | msg << 4 | (reset & 3) << 2).
        let opendbc: u64 =
            (0x1234u64 << 32) | (0xABCDEu64 << 12) | (0x5Au64 << 4) | ((0xABCDE & 3) << 2);
        assert_eq!(f.value() << 2, opendbc);
        assert_eq!(ToyotaFreshness::from_value(f.value()), f);
    }

    #[test]
    fn a_toyota_frame_is_payload_then_counter_and_reset_flags_then_28_mac_bits() {
        let key = [0x11u8; 16];
        let secoc = SecOc::new(SecOcConfig::toyota(0x131), &key).unwrap();
        let f = ToyotaFreshness {
            trip: 7,
            reset: 0x00123,
            message: 0x2E,
        };
        let payload = [0xDE, 0xAD, 0xBE, 0xEF];
        let mut frame = [0u8; 8];
        assert_eq!(secoc.protect(&payload, f.value(), &mut frame), Ok(8));
        assert_eq!(frame[..4], payload);
        // The nibble: message counter's last 2 bits, then the reset flag.
        assert_eq!(frame[4] >> 4, ((0x2E & 3) << 2) | (0x123u32 & 3) as u8);
        // opendbc's input: id (16, big endian), payload, 6 freshness bytes.
        let mut input = vec![0x01, 0x31];
        input.extend_from_slice(&payload);
        input.extend_from_slice(&(f.value() << 2).to_be_bytes()[2..]);
        let mac = secoc.cmac(&[&input]) >> 100;
        let sent = u128::from(u32::from_be_bytes(frame[4..8].try_into().unwrap()) & 0x0FFF_FFFF);
        assert_eq!(sent, mac);
    }

    fn toyota_frame(secoc: &SecOc, message: u8) -> [u8; 8] {
        let f = ToyotaFreshness {
            trip: 3,
            reset: 0x10,
            message,
        };
        let mut frame = [0u8; 8];
        secoc.protect(&[1, 2, 3, 4], f.value(), &mut frame).unwrap();
        frame
    }

    #[test]
    fn a_receiver_rebuilds_the_message_counter_and_refuses_replays() {
        let secoc = SecOc::new(SecOcConfig::toyota(0x2E4), &[7u8; 16]).unwrap();
        let first = ToyotaFreshness {
            trip: 3,
            reset: 0x10,
            message: 0,
        }
        .value();
        let mut state = FreshnessState::expecting(first);
        for message in [0u8, 1, 2, 5, 6] {
            let v = secoc
                .verify(&toyota_frame(&secoc, message), &mut state)
                .unwrap();
            assert_eq!(ToyotaFreshness::from_value(v.freshness).message, message);
        }
        // Message 6 again, and the older 5: replays.
        for message in [6u8, 5] {
            let expected = ToyotaFreshness {
                trip: 3,
                reset: 0x10,
                message,
            }
            .value();
            assert_eq!(
                secoc.verify(&toyota_frame(&secoc, message), &mut state),
                Err(VerifyError::Replayed {
                    freshness: expected
                })
            );
        }
        // 4 messages ahead: its last bits are message 6's, and the next
        // value with them (message 10) is 16 units ahead, past the window.
        assert_eq!(
            secoc.verify(&toyota_frame(&secoc, 10), &mut state),
            Err(VerifyError::OutsideWindow)
        );
        assert_eq!(
            state.latest_accepted(),
            Some(
                ToyotaFreshness {
                    trip: 3,
                    reset: 0x10,
                    message: 6
                }
                .value()
            )
        );
        let mut tampered = toyota_frame(&secoc, 7);
        tampered[0] ^= 1;
        assert_eq!(
            secoc.verify(&tampered, &mut state),
            Err(VerifyError::MacMismatch)
        );
        assert!(secoc.verify(&toyota_frame(&secoc, 7), &mut state).is_ok());
        assert_eq!(
            secoc.verify(&[0u8; 7], &mut state),
            Err(VerifyError::TooShort { len: 7, needed: 8 })
        );
    }

    #[test]
    fn a_full_freshness_value_outside_the_window_is_refused() {
        let config = SecOcConfig {
            data_id: 0x0042,
            payload_len: 3,
            freshness_bits: 16,
            freshness_tx_bits: 16,
            mac_bits: 24,
            acceptance_window: 10,
        };
        let secoc = SecOc::new(config, &[9u8; 16]).unwrap();
        assert_eq!(config.secured_len(), 8);
        let mut state = FreshnessState::after(100);
        let mut pdu = [0u8; 8];
        secoc.protect(&[1, 2, 3], 111, &mut pdu).unwrap();
        assert_eq!(
            secoc.verify(&pdu, &mut state),
            Err(VerifyError::OutsideWindow)
        );
        secoc.protect(&[1, 2, 3], 110, &mut pdu).unwrap();
        assert_eq!(
            secoc.verify(&pdu, &mut state),
            Ok(Verified { freshness: 110 })
        );
        assert_eq!(
            secoc.verify(&pdu, &mut state),
            Err(VerifyError::Replayed { freshness: 110 })
        );
        assert_eq!(
            secoc.protect(&[1, 2, 3], 0x1_0000, &mut pdu),
            Err(SecOcError::FreshnessTooWide {
                value: 0x1_0000,
                bits: 16
            })
        );
    }

    #[test]
    fn a_truncated_value_past_the_width_is_outside_the_window() {
        let config = SecOcConfig {
            data_id: 1,
            payload_len: 1,
            freshness_bits: 8,
            freshness_tx_bits: 4,
            mac_bits: 12,
            acceptance_window: 16,
        };
        let secoc = SecOc::new(config, &[1u8; 16]).unwrap();
        let mut state = FreshnessState::after(0xFE);
        let mut pdu = [0u8; 3];
        secoc.protect(&[0], 0xFF, &mut pdu).unwrap();
        assert!(secoc.verify(&pdu, &mut state).is_ok());
        // Nothing is left above 0xFF: the same frame is a replay, another
        // with the same last bits would be 0x10F, past the 8 bits.
        assert_eq!(
            secoc.verify(&pdu, &mut state),
            Err(VerifyError::Replayed { freshness: 0xFF })
        );
        secoc.protect(&[0], 0x0F, &mut pdu).unwrap();
        assert_eq!(
            secoc.verify(&pdu, &mut state),
            Err(VerifyError::OutsideWindow)
        );
    }

    #[test]
    fn configurations_out_of_range_are_refused() {
        let ok = SecOcConfig::toyota(1);
        for bad in [
            SecOcConfig {
                freshness_bits: 0,
                ..ok
            },
            SecOcConfig {
                freshness_bits: 65,
                ..ok
            },
            SecOcConfig {
                freshness_tx_bits: 47,
                ..ok
            },
            SecOcConfig { mac_bits: 0, ..ok },
            SecOcConfig {
                mac_bits: 129,
                ..ok
            },
            SecOcConfig {
                acceptance_window: 0,
                ..ok
            },
            SecOcConfig {
                payload_len: usize::MAX,
                ..ok
            },
        ] {
            assert!(SecOc::new(bad, &[0; 16]).is_err(), "{bad:?}");
        }
        let secoc = SecOc::new(ok, &[0; 16]).unwrap();
        assert_eq!(
            secoc.protect(&[0; 3], 0, &mut [0; 8]),
            Err(SecOcError::PayloadLength {
                len: 3,
                expected: 4
            })
        );
        assert_eq!(
            secoc.protect(&[0; 4], 0, &mut [0; 7]),
            Err(SecOcError::BufferTooShort { len: 7, needed: 8 })
        );
        assert!(!format!("{secoc:?}").contains("cmac"));
    }

    /// The synchronisation message by hand: opendbc's `build_sync_mac` is
    /// the CMAC of 0x000F, the trip counter and the reset counter shifted
    /// left by 4 in 3 bytes; the frame is the trip counter, the reset
    /// counter and the first 28 bits of it. Written out here with the
    /// CMAC of RFC 4493's key, then the message read back; a flipped bit
    /// anywhere is a mismatch.
    #[test]
    fn the_toyota_sync_message_is_trip_reset_and_the_cmac_of_both() {
        let key: [u8; 16] = hex("2b7e151628aed2a6abf7158809cf4f3c").try_into().unwrap();
        let sync = ToyotaSync::new(0x0F, &key);
        let counters = SyncCounters {
            trip: 0x1234,
            reset: 0xA_BCDE,
        };
        let frame = sync.frame(counters).unwrap();
        let mut cmac = Cmac::<Aes128>::new((&key).into());
        cmac.update(&[0x00, 0x0F, 0x12, 0x34, 0xAB, 0xCD, 0xE0]);
        let full = cmac.finalize().into_bytes();
        let mac = u32::from_be_bytes([full[0], full[1], full[2], full[3]]) >> 4;
        let expected = (u64::from(0x1234u16) << 48) | (0xA_BCDEu64 << 28) | u64::from(mac);
        assert_eq!(u64::from_be_bytes(frame), expected);
        assert_eq!(sync.verify(&frame), Ok(counters));
        for bit in 0..64 {
            let mut bad = frame;
            bad[bit / 8] ^= 0x80 >> (bit % 8);
            assert_eq!(
                sync.verify(&bad),
                Err(VerifyError::MacMismatch),
                "bit {bit}"
            );
        }
        assert_eq!(
            sync.verify(&frame[..7]),
            Err(VerifyError::TooShort { len: 7, needed: 8 })
        );
        assert!(matches!(
            sync.frame(SyncCounters {
                trip: 0,
                reset: 1 << 20
            }),
            Err(SecOcError::FreshnessTooWide { .. })
        ));
        // Another data ID, another authenticator.
        assert_eq!(
            ToyotaSync::new(0x10, &key).verify(&frame),
            Err(VerifyError::MacMismatch)
        );
        assert!(SyncCounters { trip: 2, reset: 0 } > SyncCounters { trip: 1, reset: 9 });
    }
}

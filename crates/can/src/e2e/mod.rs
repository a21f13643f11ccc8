//! AUTOSAR end-to-end protection (E2E) and secure onboard communication
//! (SecOC), pure: bytes in, bytes or a verdict out; keys, counters and
//! freshness values are the caller's (docs/e2e.md).
//!
//! * [`profile1`], [`profile2`] (with Profile 22) and [`profile5`]: the E2E
//!   profiles of the AUTOSAR E2E Protocol Specification (CP/FO), each a
//!   configuration with `protect` for a sender and `check` for a receiver;
//! * [`state_machine`]: the E2E state machine (E2E_SM) of the AUTOSAR E2E
//!   library, which turns a run of check results into NODATA, INIT, VALID
//!   or INVALID;
//! * [`secoc`]: SecOC's AES-128-CMAC authenticator, truncated, and the
//!   freshness value rebuilt from its truncated part (Toyota's layout as
//!   one configuration).
//!
//! Every profile's `check` follows the counter rules of Profiles 4, 5, 6,
//! 7, 11 and 22 of the specification (a check is judged by the delta from
//! the last counter received with a good CRC), and a length or CRC error is
//! a status, never a panic.

pub mod profile1;
pub mod profile2;
pub mod profile5;
pub mod secoc;
pub mod state_machine;

pub use profile1::{DataIdMode, Profile1};
pub use profile2::{Profile2, Profile22};
pub use profile5::Profile5;
pub use state_machine::{SmConfig, SmState, StateMachine};

/// Any of the profiles, for a caller that configures them per message (a
/// DBC or configuration file naming the profile).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Profile {
    /// E2E Profile 1.
    P1(Profile1),
    /// E2E Profile 2, or 22 with a header offset.
    P2(Profile2),
    /// E2E Profile 5.
    P5(Profile5),
}

impl Profile {
    /// The configuration checked.
    ///
    /// # Errors
    /// [`E2eError::BadConfig`] saying what is wrong.
    pub fn validate(&self) -> Result<(), E2eError> {
        match self {
            Self::P1(p) => p.validate(),
            Self::P2(p) => p.validate(),
            Self::P5(p) => p.validate(),
        }
    }

    /// The shortest payload the profile's layout fits in.
    #[must_use]
    pub fn min_len(&self) -> usize {
        match self {
            Self::P1(p) => p.min_len(),
            Self::P2(p) => p.min_len(),
            Self::P5(p) => p.min_len(),
        }
    }

    /// The largest counter a sender uses: 14, 15 or 255.
    #[must_use]
    pub fn max_counter(&self) -> u8 {
        match self {
            Self::P1(_) => Profile1::MAX_COUNTER,
            Self::P2(_) => Profile2::MAX_COUNTER,
            Self::P5(_) => u8::MAX,
        }
    }

    /// A sender's counter after `counter`: one more, wrapping to 0 after
    /// [`Profile::max_counter`].
    #[must_use]
    pub fn next_counter(&self, counter: u8) -> u8 {
        if counter >= self.max_counter() {
            0
        } else {
            counter + 1
        }
    }

    /// The profile's `protect`.
    ///
    /// # Errors
    /// [`E2eError::PayloadTooShort`], [`E2eError::CounterOutOfRange`].
    pub fn protect(&self, payload: &mut [u8], counter: u8) -> Result<(), E2eError> {
        match self {
            Self::P1(p) => p.protect(payload, counter),
            Self::P2(p) => p.protect(payload, counter),
            Self::P5(p) => p.protect(payload, counter),
        }
    }

    /// The part of [`Profile::check`] that needs no receiver state (the
    /// length, the CRC, the data ID, the counter's range), to be done apart
    /// from the rest (in another thread, say): `judge(verify(p), state)` is
    /// `check(Some(p), state)`.
    #[must_use]
    pub fn verify(&self, payload: &[u8]) -> Verified {
        Verified(match self {
            Self::P1(p) => p.verify(payload),
            Self::P2(p) => p.verify(payload),
            Self::P5(p) => p.verify(payload),
        })
    }

    /// The rest of [`Profile::check`] for a payload this profile verified:
    /// its counter against the receiver's state.
    pub fn judge(&self, verified: Verified, state: &mut CounterState) -> CheckStatus {
        let counter = match verified.0 {
            Ok(counter) => counter,
            Err(status) => return status,
        };
        match self {
            Self::P1(p) => p.judge(counter, state),
            Self::P2(p) => p.judge(counter, state),
            Self::P5(p) => p.judge(counter, state),
        }
    }

    /// The profile's `check`.
    pub fn check(&self, payload: Option<&[u8]>, state: &mut CounterState) -> CheckStatus {
        match self {
            Self::P1(p) => p.check(payload, state),
            Self::P2(p) => p.check(payload, state),
            Self::P5(p) => p.check(payload, state),
        }
    }
}

/// A payload's check without the receiver's state ([`Profile::verify`]):
/// its counter, or the error it shows on its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verified(Result<u8, CheckStatus>);

/// What a receiver's check found in one cycle (the profile status of the
/// AUTOSAR E2E Protocol Specification, Profiles 4 to 22).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CheckStatus {
    /// CRC good, counter one more than the last one: the next frame.
    Ok,
    /// CRC good, the same counter as the last one: the same data again.
    Repeated,
    /// CRC good, counter ahead by 2 up to the maximum delta: some frames
    /// were lost, within what the configuration tolerates.
    OkSomeLost,
    /// CRC good, counter ahead by more than the maximum delta (or, in
    /// Profile 1, the invalid value 15).
    WrongSequence,
    /// The CRC (or Profile 1's data ID nibble) does not match: the
    /// specification's ERROR.
    WrongCrc,
    /// The payload is too short for the profile's layout: also the
    /// specification's ERROR.
    WrongLength,
    /// No data was received in this cycle.
    NoNewData,
}

impl CheckStatus {
    /// Whether the data may be used: `Ok` or `OkSomeLost`.
    #[must_use]
    pub fn is_ok(self) -> bool {
        matches!(self, Self::Ok | Self::OkSomeLost)
    }
}

/// A receiver's memory between checks: the counter of the last frame whose
/// CRC was good. `Default` is the state before the first frame, which the
/// specification initialises to the counter's largest value (0xFF in
/// Profile 5, 0xF in Profile 22), so that a first counter of 0 is `Ok`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CounterState {
    last: Option<u8>,
}

impl CounterState {
    /// The counter of the last frame with a good CRC, if any.
    #[must_use]
    pub fn last_counter(&self) -> Option<u8> {
        self.last
    }
}

/// Why a sender could not protect a payload, or a configuration is
/// unusable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum E2eError {
    /// The payload is shorter than the profile's header needs.
    #[error("a payload of {len} bytes is too short: the profile needs at least {min}")]
    PayloadTooShort {
        /// The payload's length in bytes.
        len: usize,
        /// The shortest payload the configuration accepts.
        min: usize,
    },
    /// The counter is beyond the profile's range.
    #[error("counter {counter} is out of the profile's range 0..={max}")]
    CounterOutOfRange {
        /// The counter passed in.
        counter: u8,
        /// The profile's largest counter.
        max: u8,
    },
    /// A configuration value the specification does not allow.
    #[error("invalid E2E configuration: {0}")]
    BadConfig(&'static str),
}

/// The counter rule of the specification (e.g. E2E_P05Check's delta
/// counter): the delta from the last good counter, modulo the counter's
/// range `modulus`; 0 is `Repeated`, 1 `Ok`, up to `max_delta`
/// `OkSomeLost`, beyond `WrongSequence`. The state takes the new counter
/// whatever the delta, as the specification's state does.
fn judge_counter(
    state: &mut CounterState,
    received: u8,
    modulus: u16,
    max_delta: u8,
) -> CheckStatus {
    let last = state.last.map_or(modulus - 1, u16::from);
    let delta = (u16::from(received) + modulus - last) % modulus;
    state.last = Some(received);
    match delta {
        0 => CheckStatus::Repeated,
        1 => CheckStatus::Ok,
        d if d <= u16::from(max_delta) => CheckStatus::OkSomeLost,
        _ => CheckStatus::WrongSequence,
    }
}

/// A configuration's maximum delta counter, checked: at least 1 and below
/// the counter's range.
fn check_max_delta(max_delta: u8, modulus: u16) -> Result<(), E2eError> {
    if max_delta == 0 || u16::from(max_delta) >= modulus {
        return Err(E2eError::BadConfig(
            "the maximum delta counter must be at least 1 and below the counter's range",
        ));
    }
    Ok(())
}

/// The 4 bits at `bit_offset` (a multiple of 4, counted from bit 0 of
/// byte 0 upwards, as the specification counts offsets): the low nibble of
/// a byte at an offset that is a multiple of 8, the high one otherwise.
fn read_nibble(payload: &[u8], bit_offset: usize) -> u8 {
    let byte = payload[bit_offset / 8];
    if bit_offset.is_multiple_of(8) {
        byte & 0x0F
    } else {
        byte >> 4
    }
}

/// Write `value` (4 bits) at `bit_offset`, as [`read_nibble`] reads it.
fn write_nibble(payload: &mut [u8], bit_offset: usize, value: u8) {
    let byte = &mut payload[bit_offset / 8];
    if bit_offset.is_multiple_of(8) {
        *byte = (*byte & 0xF0) | (value & 0x0F);
    } else {
        *byte = (*byte & 0x0F) | ((value & 0x0F) << 4);
    }
}

/// A bitwise CRC-8, not reflected: the definition written out, independent
/// of the `crc` crate's tables, for the profiles' tests.
#[cfg(test)]
fn bitwise_crc8(poly: u8, init: u8, xor_out: u8, bytes: &[u8]) -> u8 {
    let mut r = init;
    for &b in bytes {
        r ^= b;
        for _ in 0..8 {
            r = if r & 0x80 != 0 {
                (r << 1) ^ poly
            } else {
                r << 1
            };
        }
    }
    r ^ xor_out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_first_counter_of_zero_is_ok_and_later_ones_are_judged_by_their_delta() {
        let mut s = CounterState::default();
        // Profile 5's range (256), maximum delta 2.
        let expected = [
            (0, CheckStatus::Ok),
            (0, CheckStatus::Repeated),
            (1, CheckStatus::Ok),
            (3, CheckStatus::OkSomeLost),
            (7, CheckStatus::WrongSequence),
            (8, CheckStatus::Ok),
            (255, CheckStatus::WrongSequence),
            (0, CheckStatus::Ok),
        ];
        for (counter, status) in expected {
            assert_eq!(
                judge_counter(&mut s, counter, 256, 2),
                status,
                "counter {counter}"
            );
        }
    }

    /// The check in two parts, the payload's own (`verify`, stateless)
    /// and the counter's (`judge`): a good frame is Ok, the same again
    /// Repeated, a corrupted one a wrong CRC that leaves the state alone
    /// (the next good frame is judged from the last good one), a short one
    /// a wrong length, a gap of one frame a wrong sequence (the default
    /// maximum delta is 1), for every profile.
    #[test]
    fn verify_then_judge_gives_each_frames_status_and_keeps_the_state_on_errors() {
        let profiles = [
            Profile::P1(Profile1::new(0x0ABC, DataIdMode::Nibble)),
            Profile::P2(Profile2::new([7; 16])),
            Profile::P5(Profile5::new(0xCAFE)),
        ];
        for profile in profiles {
            let frame = |counter: u8| {
                let mut f = [0x3C; 8];
                profile.protect(&mut f, counter).unwrap();
                f
            };
            let mut corrupted = frame(2);
            corrupted[7] ^= 0x01;
            let cases: [(&[u8], CheckStatus); 7] = [
                (&frame(0), CheckStatus::Ok),
                (&frame(0), CheckStatus::Repeated),
                (&frame(1), CheckStatus::Ok),
                (&corrupted, CheckStatus::WrongCrc),
                (&frame(2)[..profile.min_len() - 1], CheckStatus::WrongLength),
                (&frame(2), CheckStatus::Ok),
                (&frame(4), CheckStatus::WrongSequence),
            ];
            let mut state = CounterState::default();
            for (k, (payload, expected)) in cases.into_iter().enumerate() {
                let verified = profile.verify(payload);
                assert_eq!(
                    profile.judge(verified, &mut state),
                    expected,
                    "{profile:?}, frame {k}"
                );
            }
            assert_eq!(state.last_counter(), Some(4));
        }
    }

    #[test]
    fn a_sender_counting_with_next_counter_is_ok_at_every_frame_through_two_wraps() {
        let profiles = [
            Profile::P1(Profile1::new(0x0ABC, DataIdMode::Nibble)),
            Profile::P2(Profile2::new([7; 16])),
            Profile::P5(Profile5::new(0xCAFE)),
        ];
        for profile in profiles {
            assert_eq!(profile.validate(), Ok(()));
            let mut state = CounterState::default();
            let mut counter = 0;
            let frames = 2 * (usize::from(profile.max_counter()) + 1) + 1;
            for i in 0..frames {
                let mut frame = [i as u8; 8];
                profile.protect(&mut frame, counter).unwrap();
                assert_eq!(
                    profile.check(Some(&frame), &mut state),
                    CheckStatus::Ok,
                    "{profile:?}, frame {i}"
                );
                counter = profile.next_counter(counter);
            }
            assert_eq!(state.last_counter(), Some(0));
            assert_eq!(
                profile.check(Some(&[0]), &mut state),
                CheckStatus::WrongLength
            );
            assert!(
                profile
                    .protect(&mut vec![0; profile.min_len() - 1], 0)
                    .is_err()
            );
        }
    }

    #[test]
    fn counters_wrap_at_the_profiles_range() {
        let mut s = CounterState::default();
        assert_eq!(judge_counter(&mut s, 14, 15, 1), CheckStatus::Repeated);
        assert_eq!(judge_counter(&mut s, 0, 15, 1), CheckStatus::Ok);
        let mut s = CounterState::default();
        assert_eq!(judge_counter(&mut s, 15, 16, 3), CheckStatus::Repeated);
        assert_eq!(judge_counter(&mut s, 2, 16, 3), CheckStatus::OkSomeLost);
    }

    #[test]
    fn nibbles_sit_low_at_whole_bytes_and_high_between() {
        let mut p = [0u8; 2];
        write_nibble(&mut p, 8, 0xA);
        write_nibble(&mut p, 12, 0x5);
        write_nibble(&mut p, 4, 0xF);
        assert_eq!(p, [0xF0, 0x5A]);
        assert_eq!((read_nibble(&p, 8), read_nibble(&p, 12)), (0xA, 0x5));
    }
}

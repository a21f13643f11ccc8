//! AUTOSAR E2E on the `VIPE_*` broadcasts (docs/e2e.md): which profile and
//! data IDs protect an output message, and the check of its header that
//! anyone reading the output DBC (the gateway when it builds its map,
//! `monitor` when it reads the broadcasts) makes the same way.
//!
//! The output contract 2.0 (docs/design.md section 4): a classic message
//! carries Profile 2 (CRC-8H2F in byte 0, the 4-bit counter in the low
//! nibble of byte 1; DataIDList\[c\] = 16 × (ID mod 16) + c), a CAN FD message
//! Profile 5 (CRC-16 in bytes 0–1, the 8-bit counter in byte 2; the data ID
//! is the identifier). The counter is the update's number, the same in every
//! message of one update. In the DBC the header is two signals, `Crc` and
//! `AliveCounter`, at exactly those places.

use inertiad_can::codec::{ByteOrder, Message, ValueType};
use inertiad_can::e2e::{Profile, Profile2, Profile5};

/// The name of the CRC signal of every output message.
pub const CRC_SIGNAL: &str = "Crc";
/// The name of the counter signal of every output message.
pub const COUNTER_SIGNAL: &str = "AliveCounter";

/// Profile 2's data ID list for an output identifier: 16 × (ID mod 16) + c
/// for the counter value c, so that the messages of one block of sixteen
/// identifiers never share a data ID.
#[must_use]
pub fn output_data_ids(id: u32) -> [u8; 16] {
    #[expect(
        clippy::cast_possible_truncation,
        reason = "16 × (id mod 16) + c is at most 255"
    )]
    std::array::from_fn(|c| ((id % 16) * 16 + c as u32) as u8)
}

/// The E2E profile of an output message (Profile 2 on classic CAN, 5 on CAN
/// FD, header at byte 0), its header checked against the DBC's `Crc` and
/// `AliveCounter` signals.
///
/// # Errors
/// What is wrong with the message's header signals, in words.
pub fn output_profile(m: &Message) -> Result<Profile, String> {
    let (profile, crc_bits, counter_start, counter_bits) = if m.is_fd() {
        // Profile 5's data ID is 16 bits: an output's 11-bit identifier.
        let id = u16::try_from(m.id() & 0xFFFF).unwrap_or(u16::MAX);
        (Profile::P5(Profile5::new(id)), 16, 16, 8)
    } else {
        (Profile::P2(Profile2::new(output_data_ids(m.id()))), 8, 8, 4)
    };
    let plain = |name: &str, start: u16, bits: u8| -> Result<(), String> {
        let s = m
            .signal(name)
            .ok_or_else(|| format!("no signal `{name}` (the E2E header)"))?;
        #[expect(
            clippy::float_cmp,
            reason = "a header signal's factor and offset must be exactly 1 and 0"
        )]
        let ok = s.start_bit() == start
            && s.size() == bits
            && s.byte_order() == ByteOrder::LittleEndian
            && s.value_type() == ValueType::Unsigned
            && s.factor() == 1.0
            && s.offset() == 0.0;
        if ok {
            Ok(())
        } else {
            Err(format!(
                "signal `{name}` must be {start}|{bits}@1+ (1,0): the E2E Profile {} header",
                if m.is_fd() { 5 } else { 2 }
            ))
        }
    };
    plain(CRC_SIGNAL, 0, crc_bits)?;
    plain(COUNTER_SIGNAL, counter_start, counter_bits)?;
    if m.size() < profile.min_len() {
        return Err(format!("{} bytes are too few for its E2E header", m.size()));
    }
    Ok(profile)
}

/// The name of the SecOC truncated freshness value's signal (CAN FD).
pub const SECOC_FRESHNESS_SIGNAL: &str = "SecOcFreshness";
/// The name of the SecOC truncated authenticator's signal (CAN FD).
pub const SECOC_MAC_SIGNAL: &str = "SecOcMac";

/// The authentic PDU's length of an output message: the bytes before its
/// `SecOcFreshness` signal (a big endian signal starts at its most
/// significant bit, in its first byte), else the whole frame. The E2E
/// header protects those bytes; SecOC's fields follow them.
#[must_use]
pub fn authentic_len(m: &Message) -> usize {
    m.signal(SECOC_FRESHNESS_SIGNAL)
        .map_or(m.size(), |s| usize::from(s.start_bit() / 8).min(m.size()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_data_ids_differ_between_the_messages_of_a_block_and_between_counters() {
        let mut seen = std::collections::HashSet::new();
        for id in 0x6A0..0x6B0 {
            for d in output_data_ids(id) {
                assert!(seen.insert(d), "{id:#x}: data ID {d} twice");
            }
        }
        assert_eq!(output_data_ids(0x6A0)[0], 0x00);
        assert_eq!(output_data_ids(0x6A7)[3], 0x73);
        assert_eq!(output_data_ids(0x5B4)[15], 0x4F);
    }
}

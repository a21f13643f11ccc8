//! SecOC on the `VIPE_*` broadcasts (`[can.output_secoc]`, docs/e2e.md): a
//! step after [`crate::mapping::OutputMap::encode`], which has set each
//! frame's E2E header over its authentic PDU. On the CAN FD output DBC this
//! appends the truncated freshness value and authenticator (AUTOSAR's
//! secured PDU, the layout of [`SecOc::protect`]) in the frame's bytes
//! after it, where the DBC has its `SecOcFreshness` and `SecOcMac` signals.
//! A classic frame is full: it goes unchanged and is followed by its
//! cryptographic PDU (AUTOSAR's secured I-PDU collection) on the identifier
//! `crypto_id_offset` above it: byte 0 the authentic identifier's low byte
//! (the message link), then the freshness bits and the MAC bits packed most
//! significant first, zeros after; the MAC over data ID, the 8 authentic
//! bytes and the complete freshness value, exactly as on FD.

use crate::mapping::Broadcast;
use crate::protection::{SECOC_FRESHNESS_SIGNAL, SECOC_MAC_SIGNAL, authentic_len};
use inertiad_can::codec::{ByteOrder, Database, Message, ValueType};
use inertiad_can::e2e::secoc::{SecOc, SecOcConfig};
use inertiad_can::frame::{CanFrame, FrameKind};
use inertiad_config::SecOcOutputConfig;

/// The length of a classic message's cryptographic PDU.
pub const CRYPTO_PDU_LEN: usize = 8;

/// The secured layout of one output message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputLayout {
    /// The message's identifier.
    pub id: u32,
    /// The secured PDU: on FD the frame itself; on classic the 8
    /// authentic bytes followed by the cryptographic PDU's fields.
    pub config: SecOcConfig,
    /// A classic message's cryptographic PDU identifier; `None` on FD.
    pub crypto_id: Option<u32>,
}

impl OutputLayout {
    /// The message link, byte 0 of the cryptographic PDU: the authentic
    /// identifier's low byte.
    #[must_use]
    pub fn link(&self) -> u8 {
        self.id.to_be_bytes()[3]
    }

    /// The cryptographic PDU of the secured PDU `secured` (classic).
    #[must_use]
    pub fn crypto_pdu(&self, secured: &[u8]) -> [u8; CRYPTO_PDU_LEN] {
        let n = self.config.payload_len;
        let mut out = [0u8; CRYPTO_PDU_LEN];
        out[0] = self.link();
        let fields = &secured[n..self.config.secured_len()];
        out[1..=fields.len()].copy_from_slice(fields);
        out
    }

    /// The secured PDU a receiver verifies: the authentic frame's bytes
    /// followed by the cryptographic PDU's fields (classic).
    ///
    /// # Errors
    /// A cryptographic PDU of another length or whose message link is not
    /// the authentic identifier's, in words.
    pub fn secured_pdu(&self, authentic: &[u8], crypto: &[u8]) -> Result<Vec<u8>, &'static str> {
        let n = self.config.payload_len;
        if crypto.len() != CRYPTO_PDU_LEN || authentic.len() != n {
            return Err("length");
        }
        if crypto[0] != self.link() {
            return Err("link");
        }
        let fields = self.config.secured_len() - n;
        let mut pdu = authentic.to_vec();
        pdu.extend_from_slice(&crypto[1..=fields]);
        Ok(pdu)
    }
}

/// The DBC start bit of a big endian signal whose most significant bit is
/// bit `p` of the PDU counted most significant first (SecOC's order).
fn motorola_start(p: usize) -> usize {
    8 * (p / 8) + 7 - p % 8
}

/// The secured layout of each output message of `db` under `config`, by
/// identifier, checked against the DBC's `SecOcFreshness` and `SecOcMac`
/// signals (FD) or for room in the cryptographic PDU and free companion
/// identifiers (classic).
///
/// # Errors
/// A message whose signals are not where the layout puts them, a layout
/// too wide, a companion identifier that is a message's, in words naming
/// it.
pub fn output_layouts(
    db: &Database,
    config: &SecOcOutputConfig,
) -> Result<Vec<OutputLayout>, String> {
    db.messages()
        .iter()
        .filter(|m| m.name().starts_with("VIPE_"))
        .map(|m| layout(db, m, config))
        .collect()
}

fn classic(db: &Database, m: &Message, config: &SecOcOutputConfig) -> Result<OutputLayout, String> {
    let at = format!("{}: {}", db.source_name(), m.name());
    let c = config.secoc_config(m.id(), m.size());
    let bits = c.freshness_tx_bits + c.mac_bits;
    if bits as usize > 8 * (CRYPTO_PDU_LEN - 1) {
        return Err(format!(
            "{at}: {} + {} SecOC bits do not fit the classic cryptographic PDU's {} bits              after its message link",
            c.freshness_tx_bits,
            c.mac_bits,
            8 * (CRYPTO_PDU_LEN - 1)
        ));
    }
    let crypto_id = m.id() + config.crypto_id_offset;
    if crypto_id > 0x7FF || m.is_extended() {
        return Err(format!(
            "{at}: the cryptographic PDU's identifier {crypto_id:#x}              (can.output_secoc.crypto_id_offset) is not a standard identifier"
        ));
    }
    if let Some(other) = db.messages().iter().find(|o| o.id() == crypto_id) {
        return Err(format!(
            "{at}: the cryptographic PDU's identifier {crypto_id:#x}              (can.output_secoc.crypto_id_offset) is {}'s",
            other.name()
        ));
    }
    c.validate().map_err(|e| format!("{at}: {e}"))?;
    Ok(OutputLayout {
        id: m.id(),
        config: c,
        crypto_id: Some(crypto_id),
    })
}

fn layout(db: &Database, m: &Message, config: &SecOcOutputConfig) -> Result<OutputLayout, String> {
    if !m.is_fd() {
        return classic(db, m, config);
    }
    let at = format!("{}: {}", db.source_name(), m.name());
    let payload = authentic_len(m);
    let c = config.secoc_config(m.id(), payload);
    if c.secured_len() > m.size() {
        return Err(format!(
            "{at}: {} authentic bytes and {} + {} SecOC bits need {} bytes, the frame has {}",
            payload,
            c.freshness_tx_bits,
            c.mac_bits,
            c.secured_len(),
            m.size()
        ));
    }
    let want = |name: &str, p: usize, bits: u32| -> Result<(), String> {
        let s = m
            .signal(name)
            .ok_or_else(|| format!("{at}: no signal `{name}` (SecOC's secured PDU)"))?;
        let start = motorola_start(p);
        let ok = usize::from(s.start_bit()) == start
            && u32::from(s.size()) == bits
            && s.byte_order() == ByteOrder::BigEndian
            && s.value_type() == ValueType::Unsigned;
        if ok {
            Ok(())
        } else {
            Err(format!(
                "{at}: signal `{name}` must be {start}|{bits}@0+ for the configured layout \
                 (can.output_secoc)"
            ))
        }
    };
    want(SECOC_FRESHNESS_SIGNAL, 8 * payload, c.freshness_tx_bits)?;
    want(
        SECOC_MAC_SIGNAL,
        8 * payload + c.freshness_tx_bits as usize,
        c.mac_bits,
    )?;
    c.validate().map_err(|e| format!("{at}: {e}"))?;
    Ok(OutputLayout {
        id: m.id(),
        config: c,
        crypto_id: None,
    })
}

/// The sender of the secured broadcasts: one SecOC instance per output
/// message and the trip counter.
#[derive(Debug, Clone)]
pub struct OutputSecOc {
    by_id: Vec<(OutputLayout, SecOc)>,
    trip: u16,
}

impl OutputSecOc {
    /// The sender for the output messages of `db`, with `key`, in trip
    /// `trip`.
    ///
    /// # Errors
    /// As [`output_layouts`].
    pub fn new(
        db: &Database,
        config: &SecOcOutputConfig,
        key: &[u8; 16],
        trip: u16,
    ) -> Result<Self, String> {
        let by_id = output_layouts(db, config)?
            .into_iter()
            .map(|l| {
                SecOc::new(l.config, key)
                    .map(|s| (l, s))
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { by_id, trip })
    }

    /// The complete freshness value of update `update`.
    #[must_use]
    pub fn freshness(&self, update: u64) -> u64 {
        SecOcOutputConfig::freshness(self.trip, update)
    }

    /// Secure every frame of `broadcast`, the `update`-th: on FD append the
    /// secured PDU's fields, on classic send the cryptographic PDU right
    /// after the frame. A frame that cannot be secured (not of the map's
    /// DBC) is taken out and counted as failed.
    pub fn sign(&self, broadcast: &mut Broadcast, update: u64) {
        let freshness = self.freshness(update);
        let before = broadcast.frames.len();
        let mut out = Vec::with_capacity(2 * before);
        for f in broadcast.frames.drain(..) {
            let Some((l, s)) = self.by_id.iter().find(|(l, _)| l.id == f.id) else {
                continue;
            };
            let mut data = [0u8; inertiad_can::frame::CANFD_MAX_LEN];
            let len = f.len();
            data[..len].copy_from_slice(f.data());
            let n = s.config().payload_len;
            let payload = data;
            let secured_len = s.config().secured_len();
            let room = if l.crypto_id.is_some() {
                secured_len
            } else {
                len
            };
            if n > len
                || s.protect(&payload[..n], freshness, &mut data[..room])
                    .is_err()
            {
                continue;
            }
            match l.crypto_id {
                None => {
                    if let Some(signed) = CanFrame::new(f.id, f.extended, &data[..len], f.kind) {
                        out.push(signed);
                    }
                }
                Some(crypto_id) => {
                    let pdu = l.crypto_pdu(&data[..secured_len]);
                    if let Some(crypto) = CanFrame::new(crypto_id, false, &pdu, FrameKind::Classic)
                    {
                        out.push(f);
                        out.push(crypto);
                    }
                }
            }
        }
        let authentic = out
            .iter()
            .filter(|f| self.by_id.iter().any(|(l, _)| l.id == f.id))
            .count();
        broadcast.failed += (before - authentic) as u64;
        broadcast.frames = out;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use inertiad_can::e2e::secoc::FreshnessState;
    use inertiad_can::frame::FrameKind;

    fn fd() -> Database {
        Database::from_dbc_str(&inertiad_testkit::output_fd_dbc_text(), "inertiad_fd.dbc").unwrap()
    }

    /// The configuration's defaults (crates/config/src/secoc.rs).
    fn defaults() -> SecOcOutputConfig {
        SecOcOutputConfig {
            freshness_tx_bits: 8,
            mac_bits: 24,
            data_id_base: 0,
            crypto_id_offset: 0x10,
            key: "inertiad-secoc-key".into(),
        }
    }

    #[test]
    fn the_fd_dbc_fits_the_default_layout_in_its_frames() {
        let layouts = output_layouts(&fd(), &defaults()).unwrap();
        assert_eq!(layouts.len(), 7);
        for l in &layouts {
            // 12 authentic bytes, 8 + 24 bits: the 16-byte frame; the data
            // ID the identifier.
            let c = l.config;
            assert_eq!(
                (c.payload_len, c.secured_len(), u32::from(c.data_id)),
                (12, 16, l.id)
            );
            assert_eq!(l.crypto_id, None);
        }
    }

    fn classic() -> Database {
        Database::from_dbc_str(&inertiad_testkit::output_dbc_text(), "inertiad.dbc").unwrap()
    }

    #[test]
    fn a_classic_frame_is_followed_by_its_cryptographic_pdu_which_verifies_with_it() {
        let db = classic();
        let layouts = output_layouts(&db, &defaults()).unwrap();
        assert_eq!(layouts[0].crypto_id, Some(0x6B0));
        // 8 authentic bytes, 8 + 24 bits after them.
        assert_eq!(layouts[0].config.secured_len(), 12);
        let key = [9u8; 16];
        let sender = OutputSecOc::new(&db, &defaults(), &key, 2).unwrap();
        let data = [1, 2, 3, 4, 5, 6, 7, 8];
        let mut b = Broadcast {
            frames: vec![CanFrame::new(0x6A1, false, &data, FrameKind::Classic).unwrap()],
            ..Broadcast::default()
        };
        sender.sign(&mut b, 0x105);
        assert_eq!((b.frames.len(), b.failed), (2, 0));
        assert_eq!((b.frames[0].data(), b.frames[1].id), (&data[..], 0x6B1));
        let crypto = b.frames[1].data();
        // The message link, the update's last 8 bits, 3 MAC bytes, zeros.
        assert_eq!(
            (crypto[0], crypto[1], &crypto[5..]),
            (0xA1, 0x05, &[0u8; 3][..])
        );
        let l = layouts.iter().find(|l| l.id == 0x6A1).unwrap();
        let receiver = SecOc::new(l.config, &key).unwrap();
        let pdu = l.secured_pdu(&data, crypto).unwrap();
        let mut state = FreshnessState::expecting(SecOcOutputConfig::freshness(2, 0x100));
        assert_eq!(
            receiver.verify(&pdu, &mut state).unwrap().freshness,
            (2 << 32) | 0x105
        );
        // One authentic bit flipped: refused; another message's link too.
        let mut bad = data;
        bad[7] ^= 1;
        let pdu = l.secured_pdu(&bad, crypto).unwrap();
        let mut state = FreshnessState::expecting(SecOcOutputConfig::freshness(2, 0x100));
        assert!(receiver.verify(&pdu, &mut state).is_err());
        assert_eq!(layouts[0].secured_pdu(&data, crypto), Err("link"));
    }

    #[test]
    fn a_companion_identifier_that_is_a_messages_or_too_wide_a_layout_is_refused() {
        let mut clash = defaults();
        // 0x6A0 + 1 = 0x6A1, VIPE_Cog.
        clash.crypto_id_offset = 1;
        let e = output_layouts(&classic(), &clash).unwrap_err();
        assert!(e.contains("0x6a1") && e.contains("VIPE_Cog's"), "{e}");
        let mut wide = defaults();
        wide.mac_bits = 49;
        let e = output_layouts(&classic(), &wide).unwrap_err();
        assert!(e.contains("8 + 49 SecOC bits do not fit"), "{e}");
    }

    #[test]
    fn a_layout_the_dbc_does_not_describe_is_refused_naming_the_signal() {
        let mut narrow = defaults();
        narrow.mac_bits = 16;
        let e = output_layouts(&fd(), &narrow).unwrap_err();
        assert!(e.contains("signal `SecOcMac` must be 111|16@0+"), "{e}");
        let mut wide = defaults();
        wide.freshness_tx_bits = 16;
        wide.mac_bits = 24;
        // 12 + (16 + 24) / 8 = 17 bytes: more than the frame.
        let e = output_layouts(&fd(), &wide).unwrap_err();
        assert!(e.contains("need 17 bytes, the frame has 16"), "{e}");
    }

    #[test]
    fn signed_frames_verify_at_the_trips_freshness_and_a_stranger_is_dropped_and_counted() {
        let db = fd();
        let key = [7u8; 16];
        let sender = OutputSecOc::new(&db, &defaults(), &key, 3).unwrap();
        let kind = FrameKind::Fd {
            brs: true,
            esi: false,
        };
        let mut data = [0u8; 16];
        data[3] = 0x42;
        let mut b = Broadcast {
            frames: vec![
                CanFrame::new(0x6A0, false, &data, kind).unwrap(),
                CanFrame::new(0x123, false, &data, kind).unwrap(),
            ],
            ..Broadcast::default()
        };
        sender.sign(&mut b, 5);
        assert_eq!((b.frames.len(), b.failed), (1, 1));
        let signed = b.frames[0].data();
        // The authentic PDU untouched, the truncated freshness the
        // update's last 8 bits.
        assert_eq!((&signed[..12], signed[12]), (&data[..12], 5));
        let layout = output_layouts(&db, &defaults()).unwrap()[0].config;
        let receiver = SecOc::new(layout, &key).unwrap();
        let mut state = FreshnessState::expecting(SecOcOutputConfig::freshness(3, 0));
        assert_eq!(
            receiver.verify(signed, &mut state).unwrap().freshness,
            (3 << 32) | 5
        );
        // In trip 4 the same frame does not verify.
        let mut later = FreshnessState::expecting(SecOcOutputConfig::freshness(4, 0));
        assert!(receiver.verify(signed, &mut later).is_err());
    }
}

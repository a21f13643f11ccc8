//! SecOC on the `VIPE_*` broadcasts (`[can.output_secoc]`, docs/e2e.md): a
//! step after [`crate::mapping::OutputMap::encode`], which has set each
//! frame's E2E header over its authentic PDU; this appends the truncated
//! freshness value and authenticator (AUTOSAR's secured PDU, the layout of
//! [`SecOc::protect`]) in the frame's bytes after it, where the CAN FD
//! output DBC has its `SecOcFreshness` and `SecOcMac` signals. Classic
//! frames are full: refused.

use crate::mapping::Broadcast;
use crate::protection::{SECOC_FRESHNESS_SIGNAL, SECOC_MAC_SIGNAL, authentic_len};
use inertiad_can::codec::{ByteOrder, Database, Message, ValueType};
use inertiad_can::e2e::secoc::{SecOc, SecOcConfig};
use inertiad_can::frame::CanFrame;
use inertiad_config::SecOcOutputConfig;

/// The DBC start bit of a big endian signal whose most significant bit is
/// bit `p` of the PDU counted most significant first (SecOC's order).
fn motorola_start(p: usize) -> usize {
    8 * (p / 8) + 7 - p % 8
}

/// The secured layout of each output message of `db` under `config`, by
/// identifier, checked against the DBC's `SecOcFreshness` and `SecOcMac`
/// signals.
///
/// # Errors
/// A message that is not CAN FD or whose signals are not where the layout
/// puts them, in words naming it.
pub fn output_layouts(
    db: &Database,
    config: &SecOcOutputConfig,
) -> Result<Vec<(u32, SecOcConfig)>, String> {
    db.messages()
        .iter()
        .filter(|m| m.name().starts_with("VIPE_"))
        .map(|m| layout(db, m, config).map(|c| (m.id(), c)))
        .collect()
}

fn layout(db: &Database, m: &Message, config: &SecOcOutputConfig) -> Result<SecOcConfig, String> {
    let at = format!("{}: {}", db.source_name(), m.name());
    if !m.is_fd() {
        return Err(format!(
            "{at} is a classic CAN frame, full with its signals: SecOC on the broadcasts \
             needs the CAN FD output DBC (dbc/inertiad_fd.dbc); remove [can.output_secoc]"
        ));
    }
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
    Ok(c)
}

/// The sender of the secured broadcasts: one SecOC instance per output
/// message and the trip counter.
#[derive(Debug, Clone)]
pub struct OutputSecOc {
    by_id: Vec<(u32, SecOc)>,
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
            .map(|(id, c)| {
                SecOc::new(c, key)
                    .map(|s| (id, s))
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

    /// Append the secured PDU's fields to every frame of `broadcast`, the
    /// `update`-th. A frame that cannot be secured (not of the map's DBC)
    /// is taken out and counted as failed.
    pub fn sign(&self, broadcast: &mut Broadcast, update: u64) {
        let freshness = self.freshness(update);
        let before = broadcast.frames.len();
        broadcast.frames.retain_mut(|f| {
            let Some((_, s)) = self.by_id.iter().find(|(id, _)| *id == f.id) else {
                return false;
            };
            let mut data = [0u8; inertiad_can::frame::CANFD_MAX_LEN];
            let len = f.len();
            data[..len].copy_from_slice(f.data());
            let n = s.config().payload_len;
            let payload = data;
            if s.protect(&payload[..n], freshness, &mut data[..len])
                .is_err()
            {
                return false;
            }
            match CanFrame::new(f.id, f.extended, &data[..len], f.kind) {
                Some(signed) => {
                    *f = signed;
                    true
                }
                None => false,
            }
        });
        broadcast.failed += (before - broadcast.frames.len()) as u64;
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
            key: "inertiad-secoc-key".into(),
        }
    }

    #[test]
    fn the_fd_dbc_fits_the_default_layout_and_a_classic_one_is_refused_by_name() {
        let layouts = output_layouts(&fd(), &defaults()).unwrap();
        assert_eq!(layouts.len(), 7);
        for (id, c) in &layouts {
            // 12 authentic bytes, 8 + 24 bits: the 16-byte frame; the data
            // ID the identifier.
            assert_eq!(
                (c.payload_len, c.secured_len(), u32::from(c.data_id)),
                (12, 16, *id)
            );
        }
        let classic =
            Database::from_dbc_str(&inertiad_testkit::output_dbc_text(), "inertiad.dbc").unwrap();
        let e = output_layouts(&classic, &defaults()).unwrap_err();
        assert!(e.contains("VIPE_Mass is a classic CAN frame"), "{e}");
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
        let layout = output_layouts(&db, &defaults()).unwrap()[0].1;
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

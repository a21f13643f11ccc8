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

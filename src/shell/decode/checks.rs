//! `decode --config FILE --json`: each frame of a configured input's
//! message with its E2E verdict (`[can.<role>.e2e]`: profile, whether the
//! CRC is right, the counter) and its SecOC verdict (`[can.<role>.secoc]`,
//! with `--secoc-key`), as the gateway checks them: SecOC first, E2E on a
//! frame that passed it (docs/e2e.md). Each message keeps its own counter
//! and freshness state through the log. The `VIPE_*` broadcasts get their
//! SecOC verdict too where `[can.output_secoc]` secures them.

use crate::config::Config;
use crate::estimator::input::{InputRole, PerInput};
use crate::frame::{CanFrame, FrameKind};
use crate::gateway::SecOcKeys;
use crate::gateway::mapping::InputMap;
use crate::gateway::output_secoc::OutputLayout;
use inertiad_can::codec::Database;
use inertiad_can::e2e::secoc::{FreshnessState, SecOc, VerifyError};
use inertiad_can::e2e::{CheckStatus, CounterState, Profile};
use std::io::Write as _;

/// One secured broadcast's receiver.
struct Output {
    layout: OutputLayout,
    receiver: Option<(SecOc, FreshnessState)>,
    held: Option<Vec<u8>>,
}

/// The receivers of the configured inputs, and what they counted.
pub struct Checks {
    map: InputMap,
    counters: PerInput<CounterState>,
    secoc: PerInput<Option<(SecOc, FreshnessState)>>,
    /// The secured broadcasts' receivers by identifier (`None`: no key),
    /// and a classic message's last authentic bytes awaiting its
    /// cryptographic PDU.
    outputs: Vec<Output>,
    /// Secured frames seen.
    pub secured: u64,
    /// Secured frames that failed verification.
    pub failed: u64,
}

impl Checks {
    /// The checks of `config`'s inputs, resolved against its input DBC;
    /// `keys` (with their trip) for the secured ones, none: every secured
    /// frame fails (`no_key`).
    ///
    /// # Errors
    /// The inputs do not fit the DBC.
    pub fn new(
        config: &Config,
        db: Database,
        output_db: &Database,
        keys: Option<&SecOcKeys>,
    ) -> Result<Self, String> {
        let mut outputs = Vec::new();
        if let Some(c) = &config.can.output_secoc {
            let layouts = crate::gateway::output_secoc::output_layouts(output_db, c)
                .map_err(|e| format!("can.output_secoc: {e}"))?;
            for layout in layouts {
                let receiver = keys.and_then(|k| {
                    let secoc = SecOc::new(layout.config, k.get(&c.key)?).ok()?;
                    let first = crate::config::SecOcOutputConfig::freshness(k.trip, 0);
                    Some((secoc, FreshnessState::expecting(first)))
                });
                outputs.push(Output {
                    layout,
                    receiver,
                    held: None,
                });
            }
        }
        let map = InputMap::new(config, db).map_err(|e| e.to_string())?;
        let secoc = PerInput::from_fn(|role| {
            let c = config.can.input(role)?.secoc?;
            let layout = map.secoc(role)?;
            let keys = keys?;
            let secoc = SecOc::new(layout, keys.get(&c.key)?).ok()?;
            let first = c.first_freshness(&layout, keys.trip);
            Some((secoc, FreshnessState::expecting(first)))
        });
        Ok(Self {
            map,
            counters: PerInput::default(),
            secoc,
            outputs,
            secured: 0,
            failed: 0,
        })
    }

    /// Append the verdicts of the frame `(id, extended, data)` as JSON
    /// fields (`,"secoc":{…},"e2e":{…}`), where its message has them.
    pub fn append(&mut self, id: u32, extended: bool, data: &[u8], out: &mut Vec<u8>) {
        let kind = if data.len() <= 8 {
            FrameKind::Classic
        } else {
            FrameKind::Fd {
                brs: false,
                esi: false,
            }
        };
        let Some(frame) = CanFrame::new(id, extended, data, kind) else {
            return;
        };
        if !extended
            && let Some(o) = self
                .outputs
                .iter_mut()
                .find(|o| o.layout.crypto_id.is_some() && o.layout.id == id)
        {
            // A classic broadcast: verified with its cryptographic PDU.
            o.held = Some(data.to_vec());
            return;
        }
        let crypto = (!extended)
            .then(|| {
                self.outputs
                    .iter_mut()
                    .find(|o| o.layout.crypto_id == Some(id))
            })
            .flatten();
        let mut pdu = None;
        let mut bad_pdu = false;
        if let Some(o) = crypto {
            match o.held.take().map(|a| o.layout.secured_pdu(&a, data)) {
                Some(Ok(p)) => pdu = Some(p),
                _ => bad_pdu = true,
            }
        }
        let output = (!extended)
            .then(|| {
                self.outputs
                    .iter_mut()
                    .find(|o| o.layout.id == id || o.layout.crypto_id == Some(id))
            })
            .flatten();
        let (receiver, is_output) = match (output, self.map.secured(&frame)) {
            (Some(o), _) => (o.receiver.as_mut(), true),
            (None, Some((role, _))) => (self.secoc[role].as_mut(), false),
            (None, None) => (None, false),
        };
        if is_output || self.map.secured(&frame).is_some() {
            self.secured += 1;
            let has_key = receiver.is_some();
            if has_key && bad_pdu {
                // No authentic frame before it, or another's link byte.
                self.failed += 1;
                out.extend_from_slice(b",\"secoc\":{\"verified\":false,\"error\":\"unpaired\"}");
                return;
            }
            let verdict = match receiver {
                Some((s, state)) => s
                    .verify(pdu.as_deref().unwrap_or(data), state)
                    .map(|v| v.freshness),
                None => Err(VerifyError::MacMismatch),
            };
            match verdict {
                Ok(fv) => {
                    let _ = write!(out, ",\"secoc\":{{\"verified\":true,\"freshness\":{fv}}}");
                }
                Err(e) => {
                    self.failed += 1;
                    let why = match (has_key, e) {
                        (false, _) => "no_key",
                        (_, VerifyError::MacMismatch) => "mac",
                        (_, VerifyError::OutsideWindow) => "freshness",
                        (_, VerifyError::Replayed { .. }) => "replayed",
                        (_, VerifyError::TooShort { .. }) => "length",
                    };
                    let _ = write!(out, ",\"secoc\":{{\"verified\":false,\"error\":\"{why}\"}}");
                    // Not checked further, as the gateway does not.
                    return;
                }
            }
        }
        if let Some((role, profile, len)) = self.map.protection(&frame) {
            self.e2e(role, profile, len, data, out);
        }
    }

    fn e2e(
        &mut self,
        role: InputRole,
        profile: Profile,
        len: usize,
        data: &[u8],
        out: &mut Vec<u8>,
    ) {
        let number = match profile {
            Profile::P1(_) => 1,
            Profile::P2(_) => 2,
            Profile::P5(_) => 5,
        };
        let state = &mut self.counters[role];
        let status = if data.len() < len {
            CheckStatus::WrongLength
        } else {
            profile.check(Some(&data[..len]), state)
        };
        let crc_ok = !matches!(status, CheckStatus::WrongCrc | CheckStatus::WrongLength);
        let status_name = match status {
            CheckStatus::Ok => "ok",
            CheckStatus::OkSomeLost => "ok_some_lost",
            CheckStatus::Repeated => "repeated",
            CheckStatus::WrongSequence => "wrong_sequence",
            CheckStatus::WrongCrc => "wrong_crc",
            CheckStatus::WrongLength => "wrong_length",
            CheckStatus::NoNewData => "no_new_data",
        };
        let _ = write!(
            out,
            ",\"e2e\":{{\"profile\":{number},\"crc_ok\":{crc_ok},\"counter\":"
        );
        match state.last_counter().filter(|_| crc_ok) {
            Some(c) => {
                let _ = write!(out, "{c}");
            }
            None => out.extend_from_slice(b"null"),
        }
        let _ = write!(out, ",\"status\":\"{status_name}\"}}");
    }
}

//! The SecOC protection of an input message (`[can.<role>.secoc]`,
//! docs/e2e.md): the secured PDU's layout (Toyota's, or one given field by
//! field), the acceptance window, and the name of the key's credential.
//! The key itself is never in the configuration: the shell reads it from
//! `$CREDENTIALS_DIRECTORY/<key>` (or a file named on the command line) and
//! hands it to the gateway.

use inertiad_can::e2e::secoc::{SecOcConfig, ToyotaFreshness};
use serde::{Deserialize, Serialize};

/// The credential name of the packaged unit's `LoadCredential=`.
pub const DEFAULT_SECOC_KEY_CREDENTIAL: &str = "inertiad-secoc-key";

fn default_key() -> String {
    DEFAULT_SECOC_KEY_CREDENTIAL.to_owned()
}

/// Which secured PDU layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SecOcLayout {
    /// Toyota's ([`SecOcConfig::toyota`]): 4 payload bytes, a 46-bit
    /// freshness value of trip, reset and message counters, 4 of its bits
    /// and a 28-bit authenticator in the frame.
    Toyota,
    /// Every field given: `payload_bytes`, `freshness_bits`,
    /// `freshness_tx_bits`, `mac_bits`.
    Generic,
}

/// The SecOC protection of one input message.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecOcInputConfig {
    /// The layout.
    pub layout: SecOcLayout,
    /// The 16-bit data ID authenticated with the payload; by default the
    /// message's CAN identifier (Toyota's rule), which must then fit 16
    /// bits.
    #[serde(default)]
    pub data_id: Option<u16>,
    /// The authentic payload's length in bytes (generic layout).
    #[serde(default)]
    pub payload_bytes: Option<u16>,
    /// The complete freshness value's length in bits, 1 to 64 (generic).
    #[serde(default)]
    pub freshness_bits: Option<u32>,
    /// How many of its last bits the frame carries (generic).
    #[serde(default)]
    pub freshness_tx_bits: Option<u32>,
    /// How many of the authenticator's first bits the frame carries, 1 to
    /// 128 (generic).
    #[serde(default)]
    pub mac_bits: Option<u32>,
    /// How far beyond the last accepted freshness value a received one may
    /// be, in freshness units; by default Toyota's 12 (3 message counter
    /// steps), in the generic layout half the range of the freshness bits
    /// the frame carries (at most 65,536).
    #[serde(default)]
    pub acceptance_window: Option<u64>,
    /// The generic freshness value's most significant bits that hold the
    /// trip counter (the receivers start each trip at the trip counter
    /// followed by zeros); 0 to 16, by default the lesser of 16 and half
    /// the freshness value.
    #[serde(default)]
    pub trip_counter_bits: Option<u32>,
    /// The systemd credential the 128-bit key is read from
    /// (`$CREDENTIALS_DIRECTORY/<name>`): its name, never the key.
    #[serde(default = "default_key")]
    pub key: String,
}

impl SecOcInputConfig {
    /// Toyota's layout with the default window and key.
    #[must_use]
    pub fn toyota() -> Self {
        Self {
            layout: SecOcLayout::Toyota,
            data_id: None,
            payload_bytes: None,
            freshness_bits: None,
            freshness_tx_bits: None,
            mac_bits: None,
            acceptance_window: None,
            trip_counter_bits: None,
            key: default_key(),
        }
    }

    /// The codec's configuration for the message of CAN identifier
    /// `can_id` (the data ID's default).
    ///
    /// # Errors
    /// (field, what is wrong).
    pub fn secoc_config(&self, can_id: u32) -> Result<SecOcConfig, (&'static str, String)> {
        let data_id = match self.data_id {
            Some(id) => id,
            None => u16::try_from(can_id).map_err(|_| {
                (
                    "data_id",
                    format!("the identifier {can_id:#x} does not fit the 16-bit data ID: give one"),
                )
            })?,
        };
        let generic = [
            ("payload_bytes", self.payload_bytes.map(u32::from)),
            ("freshness_bits", self.freshness_bits),
            ("freshness_tx_bits", self.freshness_tx_bits),
            ("mac_bits", self.mac_bits),
            ("trip_counter_bits", self.trip_counter_bits),
        ];
        let mut config = match self.layout {
            SecOcLayout::Toyota => {
                if let Some((field, _)) = generic.iter().find(|(_, v)| v.is_some()) {
                    return Err((field, "is fixed by the Toyota layout: leave it out".into()));
                }
                SecOcConfig::toyota(data_id)
            }
            SecOcLayout::Generic => {
                let need = |field: &'static str, v: Option<u32>| {
                    v.ok_or((field, "the generic layout needs it".to_owned()))
                };
                SecOcConfig {
                    data_id,
                    payload_len: usize::from(
                        self.payload_bytes
                            .ok_or(("payload_bytes", "the generic layout needs it".to_owned()))?,
                    ),
                    freshness_bits: need("freshness_bits", self.freshness_bits)?,
                    freshness_tx_bits: need("freshness_tx_bits", self.freshness_tx_bits)?,
                    mac_bits: need("mac_bits", self.mac_bits)?,
                    acceptance_window: 0,
                }
            }
        };
        match (self.acceptance_window, self.layout) {
            (Some(w), _) => config.acceptance_window = w,
            // Half the range the frame's bits tell apart: frames lost on
            // the way (up to that many) do not put the receiver out of
            // step, and an old value is still told from a new one.
            (None, SecOcLayout::Generic) => {
                config.acceptance_window =
                    1u64 << config.freshness_tx_bits.clamp(1, 17).saturating_sub(1);
            }
            (None, SecOcLayout::Toyota) => {}
        }
        if config.acceptance_window == 0 {
            return Err(("acceptance_window", "must be at least 1".into()));
        }
        if let Some(b) = self.trip_counter_bits
            && (b > 16 || b > config.freshness_bits)
        {
            return Err((
                "trip_counter_bits",
                format!(
                    "{b}: at most 16 and at most the freshness value's {} bits",
                    config.freshness_bits
                ),
            ));
        }
        let c = &config;
        if !(1..=64).contains(&c.freshness_bits) {
            return Err((
                "freshness_bits",
                format!("{}: 1 to 64 bits", c.freshness_bits),
            ));
        }
        if c.freshness_tx_bits > c.freshness_bits {
            return Err((
                "freshness_tx_bits",
                format!(
                    "{}: at most the freshness value's {} bits",
                    c.freshness_tx_bits, c.freshness_bits
                ),
            ));
        }
        if !(1..=128).contains(&c.mac_bits) {
            return Err(("mac_bits", format!("{}: 1 to 128 bits", c.mac_bits)));
        }
        config.validate().map_err(|e| ("layout", e.to_string()))?;
        Ok(config)
    }

    /// The first freshness value a receiver accepts in trip `trip` (the
    /// daemon's trip counter, one more at each start): Toyota's trip
    /// counter with reset and message counters 0; in the generic layout the
    /// trip counter in the value's top `trip_counter_bits` bits (modulo
    /// their range), zeros below.
    #[must_use]
    pub fn first_freshness(&self, config: &SecOcConfig, trip: u16) -> u64 {
        match self.layout {
            SecOcLayout::Toyota => ToyotaFreshness {
                trip,
                reset: 0,
                message: 0,
            }
            .value(),
            SecOcLayout::Generic => {
                let bits = self
                    .trip_counter_bits
                    .unwrap_or_else(|| (config.freshness_bits / 2).min(16));
                if bits == 0 {
                    return 0;
                }
                let trip = u64::from(trip) & ((1u64 << bits) - 1);
                trip << (config.freshness_bits - bits)
            }
        }
    }

    /// The checks that need no DBC: the layout's fields (with a stand-in
    /// data ID where the DBC gives it) and the key's name.
    ///
    /// # Errors
    /// (field, what is wrong).
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        self.secoc_config(0)?;
        let k = &self.key;
        // A credential name is a file name in $CREDENTIALS_DIRECTORY.
        if k.is_empty() || k.contains('/') || k == "." || k == ".." || k.len() > 255 {
            return Err((
                "key",
                format!("`{k}` is not a credential name (a file name, no '/')"),
            ));
        }
        Ok(())
    }
}

/// Toyota's synchronisation message ID (opendbc's
/// `SECOC_SYNCHRONIZATION`).
pub const DEFAULT_SYNC_ID: u32 = 0x0F;

fn default_sync_id() -> u32 {
    DEFAULT_SYNC_ID
}

/// Toyota's SecOC synchronisation message (`[can.secoc_sync]`,
/// docs/e2e.md): the sender's trip and reset counters, authenticated with
/// the key of the inputs secured in Toyota's layout
/// ([`inertiad_can::e2e::secoc::ToyotaSync`]). The gateway verifies it and
/// starts those inputs' freshness at the counters it carries when they are
/// newer than the last ones.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecOcSyncConfig {
    /// Its standard CAN identifier (default 0x0F).
    #[serde(default = "default_sync_id")]
    pub id: u32,
    /// The 16-bit data ID authenticated with the counters; by default the
    /// identifier.
    #[serde(default)]
    pub data_id: Option<u16>,
    /// The credential of the key (its name, never the key).
    #[serde(default = "default_key")]
    pub key: String,
}

impl SecOcSyncConfig {
    /// Toyota's: identifier 0x0F, the default key.
    #[must_use]
    pub fn toyota() -> Self {
        Self {
            id: DEFAULT_SYNC_ID,
            data_id: None,
            key: default_key(),
        }
    }

    /// The data ID: the configured one, else the identifier.
    #[must_use]
    pub fn data_id(&self) -> u16 {
        // A standard identifier (checked) fits 16 bits.
        self.data_id
            .unwrap_or_else(|| u16::try_from(self.id).unwrap_or(u16::MAX))
    }

    /// The values checked.
    ///
    /// # Errors
    /// (field, what is wrong).
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if self.id > 0x7FF {
            return Err((
                "id",
                format!("{:#x} is not a standard (11-bit) identifier", self.id),
            ));
        }
        SecOcInputConfig {
            key: self.key.clone(),
            ..SecOcInputConfig::toyota()
        }
        .check()
    }
}

/// The SecOC protection of the `VIPE_*` broadcasts (`[can.output_secoc]`,
/// docs/e2e.md), on a CAN FD output DBC only (a classic frame has no room):
/// after the authentic PDU (the E2E-protected bytes before the DBC's
/// `SecOcFreshness` signal) the last `freshness_tx_bits` of the 48-bit
/// freshness value (the trip counter, 16 bits, then the update's number
/// modulo 2^32) and the first `mac_bits` of AES-128-CMAC over the data ID,
/// the authentic PDU and the complete freshness value.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecOcOutputConfig {
    /// How many of the freshness value's last bits a frame carries (the
    /// DBC's `SecOcFreshness` width); default 8.
    #[serde(default = "default_output_freshness_tx_bits")]
    pub freshness_tx_bits: u32,
    /// How many of the authenticator's first bits a frame carries (the
    /// DBC's `SecOcMac` width); default 24 (AUTOSAR's 24-bit CMAC with an
    /// 8-bit freshness value).
    #[serde(default = "default_output_mac_bits")]
    pub mac_bits: u32,
    /// Added to a message's identifier (modulo 2^16) to make its 16-bit
    /// data ID; default 0: the identifier.
    #[serde(default)]
    pub data_id_base: u16,
    /// On a classic output DBC (whose 8-byte frames are full): added to
    /// each message's identifier to make the identifier of its
    /// cryptographic PDU, the 8-byte frame sent right after it with the
    /// identifier's low byte (AUTOSAR's message link), the freshness bits
    /// and the MAC bits; default 0x10 (0x6A0 → 0x6B0). Unused on CAN FD.
    #[serde(default = "default_crypto_id_offset")]
    pub crypto_id_offset: u32,
    /// The credential the 128-bit key is read from (its name, never the
    /// key).
    #[serde(default = "default_key")]
    pub key: String,
}

fn default_output_freshness_tx_bits() -> u32 {
    8
}

fn default_output_mac_bits() -> u32 {
    24
}

fn default_crypto_id_offset() -> u32 {
    0x10
}

impl SecOcOutputConfig {
    /// The complete freshness value's width: 16 trip counter bits above 32
    /// bits of the update's number.
    pub const FRESHNESS_BITS: u32 = 48;

    /// The complete freshness value of update `update` in trip `trip`.
    #[must_use]
    pub fn freshness(trip: u16, update: u64) -> u64 {
        (u64::from(trip) << 32) | (update & 0xFFFF_FFFF)
    }

    /// The data ID of the message of identifier `id`.
    #[must_use]
    pub fn data_id(&self, id: u32) -> u16 {
        #[expect(
            clippy::cast_possible_truncation,
            reason = "the data ID is the identifier plus the base modulo 2^16"
        )]
        let low = id as u16;
        low.wrapping_add(self.data_id_base)
    }

    /// The codec's configuration of a message of identifier `id` whose
    /// authentic PDU is `payload_len` bytes.
    #[must_use]
    pub fn secoc_config(&self, id: u32, payload_len: usize) -> SecOcConfig {
        SecOcConfig {
            data_id: self.data_id(id),
            payload_len,
            freshness_bits: Self::FRESHNESS_BITS,
            freshness_tx_bits: self.freshness_tx_bits,
            mac_bits: self.mac_bits,
            // A sender's configuration: the receivers choose their own.
            acceptance_window: 1 << self.freshness_tx_bits.clamp(1, 17).saturating_sub(1),
        }
    }

    /// The checks that need no DBC.
    ///
    /// # Errors
    /// (field, what is wrong).
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if !(1..=Self::FRESHNESS_BITS).contains(&self.freshness_tx_bits) {
            return Err((
                "freshness_tx_bits",
                format!(
                    "{}: 1 to the freshness value's {} bits",
                    self.freshness_tx_bits,
                    Self::FRESHNESS_BITS
                ),
            ));
        }
        if !(1..=128).contains(&self.mac_bits) {
            return Err(("mac_bits", format!("{}: 1 to 128 bits", self.mac_bits)));
        }
        if self.crypto_id_offset == 0 || self.crypto_id_offset > 0x7FF {
            return Err((
                "crypto_id_offset",
                format!(
                    "{:#x}: 1 to 0x7ff (a standard identifier's range)",
                    self.crypto_id_offset
                ),
            ));
        }
        SecOcInputConfig {
            key: self.key.clone(),
            ..SecOcInputConfig::toyota()
        }
        .check()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn generic() -> SecOcInputConfig {
        SecOcInputConfig {
            layout: SecOcLayout::Generic,
            payload_bytes: Some(8),
            freshness_bits: Some(32),
            freshness_tx_bits: Some(8),
            mac_bits: Some(56),
            ..SecOcInputConfig::toyota()
        }
    }

    #[test]
    fn the_toyota_layout_takes_the_identifier_as_its_data_id_and_a_12_unit_window() {
        let c = SecOcInputConfig::toyota().secoc_config(0x2E4).unwrap();
        assert_eq!(c, SecOcConfig::toyota(0x2E4));
        assert_eq!(c.secured_len(), 8);
        let mut wide = SecOcInputConfig::toyota();
        wide.acceptance_window = Some(40);
        assert_eq!(wide.secoc_config(0x2E4).unwrap().acceptance_window, 40);
        // An extended identifier has no 16-bit data ID of its own.
        assert_eq!(
            SecOcInputConfig::toyota()
                .secoc_config(0x18FE_F100)
                .unwrap_err()
                .0,
            "data_id"
        );
    }

    #[test]
    fn a_generic_layout_needs_every_field_and_the_toyota_one_takes_none() {
        let c = generic().secoc_config(0x200).unwrap();
        // 8 payload bytes, 8 + 56 bits: a 16-byte frame.
        assert_eq!((c.payload_len, c.secured_len(), c.data_id), (8, 16, 0x200));
        // 8 freshness bits in the frame: a window of 128.
        assert_eq!(c.acceptance_window, 128);
        for field in [
            "payload_bytes",
            "freshness_bits",
            "freshness_tx_bits",
            "mac_bits",
        ] {
            let mut g = generic();
            match field {
                "payload_bytes" => g.payload_bytes = None,
                "freshness_bits" => g.freshness_bits = None,
                "freshness_tx_bits" => g.freshness_tx_bits = None,
                _ => g.mac_bits = None,
            }
            assert_eq!(g.check().unwrap_err().0, field);
        }
        let mut t = SecOcInputConfig::toyota();
        t.mac_bits = Some(28);
        assert_eq!(t.check().unwrap_err().0, "mac_bits");
    }

    #[test]
    fn out_of_range_fields_and_a_key_path_are_refused_with_their_field() {
        let refused = |f: fn(&mut SecOcInputConfig)| {
            let mut g = generic();
            f(&mut g);
            g.check().unwrap_err().0
        };
        assert_eq!(refused(|g| g.freshness_bits = Some(65)), "freshness_bits");
        assert_eq!(
            refused(|g| g.freshness_tx_bits = Some(33)),
            "freshness_tx_bits"
        );
        assert_eq!(refused(|g| g.mac_bits = Some(0)), "mac_bits");
        assert_eq!(refused(|g| g.mac_bits = Some(129)), "mac_bits");
        assert_eq!(
            refused(|g| g.acceptance_window = Some(0)),
            "acceptance_window"
        );
        assert_eq!(
            refused(|g| g.trip_counter_bits = Some(17)),
            "trip_counter_bits"
        );
        assert_eq!(refused(|g| g.key = "/etc/inertiad/secoc-key".into()), "key");
        assert_eq!(refused(|g| g.key = String::new()), "key");
        assert_eq!(generic().check(), Ok(()));
    }

    #[test]
    fn the_broadcasts_freshness_is_the_trip_above_the_update_and_bad_widths_are_refused() {
        let c: SecOcOutputConfig = toml::from_str("").unwrap();
        assert_eq!(
            (c.freshness_tx_bits, c.mac_bits, c.data_id(0x6A0)),
            (8, 24, 0x6A0)
        );
        // Trip 3, update 2^32 + 5: the update wraps at 32 bits.
        assert_eq!(
            SecOcOutputConfig::freshness(3, (1 << 32) + 5),
            0x0003_0000_0005
        );
        let s = c.secoc_config(0x6A0, 12);
        // 12 bytes, 8 + 24 bits: the 16-byte FD frame.
        assert_eq!(s.secured_len(), 16);
        let based = SecOcOutputConfig {
            data_id_base: 0xFF00,
            ..c.clone()
        };
        assert_eq!(based.data_id(0x6A0), 0x05A0);
        let refused = |f: fn(&mut SecOcOutputConfig)| {
            let mut o = c.clone();
            f(&mut o);
            o.check().unwrap_err().0
        };
        assert_eq!(refused(|o| o.freshness_tx_bits = 0), "freshness_tx_bits");
        assert_eq!(refused(|o| o.freshness_tx_bits = 49), "freshness_tx_bits");
        assert_eq!(refused(|o| o.mac_bits = 129), "mac_bits");
        assert_eq!(refused(|o| o.crypto_id_offset = 0), "crypto_id_offset");
        assert_eq!(refused(|o| o.crypto_id_offset = 0x800), "crypto_id_offset");
        assert_eq!(c.crypto_id_offset, 0x10);
        assert_eq!(refused(|o| o.key = "../k".into()), "key");
        assert_eq!(c.check(), Ok(()));
    }

    #[test]
    fn a_trip_starts_at_its_counter_above_zeros() {
        let t = SecOcInputConfig::toyota();
        let c = t.secoc_config(0x100).unwrap();
        // opendbc's layout: the trip counter above 20 reset and 8 message
        // bits and the 2-bit flag.
        assert_eq!(t.first_freshness(&c, 5), 5 << 30);
        let g = generic();
        let c = g.secoc_config(0x100).unwrap();
        // 32 bits: the trip counter in the top 16.
        assert_eq!(g.first_freshness(&c, 7), 7 << 16);
        let mut narrow = generic();
        narrow.trip_counter_bits = Some(4);
        // Trip 18 modulo 16 is 2, in the top 4 of 32 bits.
        assert_eq!(narrow.first_freshness(&c, 18), 2 << 28);
        narrow.trip_counter_bits = Some(0);
        assert_eq!(narrow.first_freshness(&c, 18), 0);
    }
}

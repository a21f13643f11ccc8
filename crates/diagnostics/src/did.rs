//! The data identifiers (ISO 14229-1 section 11.2 and Annex C.1): the
//! standard's identification DIDs and inertiad's data DIDs in the
//! vehicle-manufacturer-specific range 0x0100–0xA5FF. docs/diagnostics.md
//! documents them; docs/diagnostics-dids.json is the same table for
//! testers, checked against [`DIDS`] by this crate's tests.
//!
//! A number's raw value is `physical / factor`, rounded to the nearest, big
//! endian; a value that is not finite or not known yet reads as the type's
//! "not available" pattern (0xFF.. unsigned, 0x80.. signed) and values
//! beyond the range saturate one short of it.

use inertiad_estimator::estimate::{Estimate, StateReason};

/// Who may do what with a DID.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Read in every session.
    Read,
    /// Read in every session; written in the extended session, unlocked.
    ReadWrite,
}

impl Access {
    /// The name in docs/diagnostics-dids.json.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Read => "read",
            Self::ReadWrite => "read_write",
        }
    }
}

/// How a DID's bytes are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// ASCII text of a fixed length, or of the configured text's when
    /// `None`.
    Ascii(Option<usize>),
    /// `count` unsigned bytes.
    U8(usize),
    /// `count` big-endian signed 16-bit numbers.
    I16(usize),
    /// `count` big-endian unsigned 16-bit numbers.
    U16(usize),
    /// `count` big-endian unsigned 32-bit numbers.
    U32(usize),
}

impl Encoding {
    /// The type's name in docs/diagnostics-dids.json.
    #[must_use]
    pub fn type_name(self) -> &'static str {
        match self {
            Self::Ascii(_) => "ascii",
            Self::U8(_) => "u8",
            Self::I16(_) => "i16",
            Self::U16(_) => "u16",
            Self::U32(_) => "u32",
        }
    }

    /// How many numbers (1 for text).
    #[must_use]
    pub fn count(self) -> usize {
        match self {
            Self::Ascii(_) => 1,
            Self::U8(n) | Self::I16(n) | Self::U16(n) | Self::U32(n) => n,
        }
    }

    /// The length in bytes; `None` for text of the configured length.
    #[must_use]
    pub fn length(self) -> Option<usize> {
        match self {
            Self::Ascii(n) => n,
            Self::U8(n) => Some(n),
            Self::I16(n) | Self::U16(n) => Some(2 * n),
            Self::U32(n) => Some(4 * n),
        }
    }
}

/// One DID as documented.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DidInfo {
    /// The identifier.
    pub id: u16,
    /// Its name (docs/diagnostics.md).
    pub name: &'static str,
    /// Its layout.
    pub encoding: Encoding,
    /// Physical value per raw count (1 for counters, codes and text).
    pub factor: f64,
    /// The physical unit ("" for codes, counters and text).
    pub unit: &'static str,
    /// Who may write it.
    pub access: Access,
}

const fn did(
    id: u16,
    name: &'static str,
    encoding: Encoding,
    factor: f64,
    unit: &'static str,
) -> DidInfo {
    DidInfo {
        id,
        name,
        encoding,
        factor,
        unit,
        access: Access::Read,
    }
}

/// ActiveDiagnosticSessionDataIdentifier (ISO 14229-1 Annex C.1).
pub const ACTIVE_SESSION: u16 = 0xF186;
/// VehicleManufacturerSparePartNumberDataIdentifier.
pub const SPARE_PART_NUMBER: u16 = 0xF187;
/// ECUSerialNumberDataIdentifier.
pub const SERIAL_NUMBER: u16 = 0xF18C;
/// VINDataIdentifier (17 characters, ISO 3779), when configured.
pub const VIN: u16 = 0xF190;
/// SystemSupplierECUSoftwareVersionNumberDataIdentifier.
pub const SOFTWARE_VERSION: u16 = 0xF195;
/// The estimate's state and reason codes.
pub const ESTIMATE_STATE: u16 = 0x0100;
/// The ride-height sensors' offsets, writable.
pub const SENSOR_OFFSETS: u16 = 0x0140;

/// Every DID the server knows, in the order of docs/diagnostics.md.
pub const DIDS: [DidInfo; 26] = [
    did(ACTIVE_SESSION, "active_session", Encoding::U8(1), 1.0, ""),
    did(
        SPARE_PART_NUMBER,
        "spare_part_number",
        Encoding::Ascii(None),
        1.0,
        "",
    ),
    did(
        SERIAL_NUMBER,
        "serial_number",
        Encoding::Ascii(None),
        1.0,
        "",
    ),
    did(VIN, "vin", Encoding::Ascii(Some(17)), 1.0, ""),
    did(
        SOFTWARE_VERSION,
        "software_version",
        Encoding::Ascii(None),
        1.0,
        "",
    ),
    did(
        ESTIMATE_STATE,
        "estimate_state_and_reason",
        Encoding::U8(2),
        1.0,
        "",
    ),
    did(0x0101, "vehicle_mass", Encoding::U16(1), 0.1, "kg"),
    did(0x0102, "payload_mass", Encoding::I16(1), 0.1, "kg"),
    did(0x0103, "cog_x", Encoding::I16(1), 0.001, "m"),
    did(0x0104, "cog_y", Encoding::I16(1), 0.001, "m"),
    did(0x0105, "cog_z", Encoding::I16(1), 0.001, "m"),
    did(0x0106, "inertia_xx", Encoding::U32(1), 0.01, "kg m2"),
    did(0x0107, "inertia_yy", Encoding::U32(1), 0.01, "kg m2"),
    did(0x0108, "inertia_zz", Encoding::U32(1), 0.01, "kg m2"),
    did(0x0111, "vehicle_mass_sigma", Encoding::U16(1), 0.1, "kg"),
    did(0x0112, "payload_mass_sigma", Encoding::U16(1), 0.1, "kg"),
    did(0x0113, "cog_x_sigma", Encoding::U16(1), 0.001, "m"),
    did(0x0114, "cog_y_sigma", Encoding::U16(1), 0.001, "m"),
    did(0x0115, "cog_z_sigma", Encoding::U16(1), 0.001, "m"),
    did(0x0116, "inertia_xx_sigma", Encoding::U32(1), 0.01, "kg m2"),
    did(0x0117, "inertia_yy_sigma", Encoding::U32(1), 0.01, "kg m2"),
    did(0x0118, "inertia_zz_sigma", Encoding::U32(1), 0.01, "kg m2"),
    did(0x0120, "seat_masses", Encoding::I16(SEAT_SLOTS), 0.1, "kg"),
    did(
        0x0121,
        "seat_mass_sigmas",
        Encoding::U16(SEAT_SLOTS),
        0.1,
        "kg",
    ),
    did(0x0130, "input_statistics", Encoding::U32(5), 1.0, ""),
    DidInfo {
        access: Access::ReadWrite,
        ..did(
            SENSOR_OFFSETS,
            "sensor_offsets",
            Encoding::I16(4),
            0.01,
            "mm",
        )
    },
];

/// Allocation points in the seat DIDs: the estimator's most
/// (`inertiad_estimator::allocation::MAX_POINTS`).
pub const SEAT_SLOTS: usize = inertiad_estimator::allocation::MAX_POINTS;

/// The DID of an identifier.
#[must_use]
pub fn info(id: u16) -> Option<&'static DidInfo> {
    DIDS.iter().find(|d| d.id == id)
}

/// The code of a state reason in [`ESTIMATE_STATE`]'s second byte; 0xFF
/// for none (docs/diagnostics.md lists them).
#[must_use]
pub fn reason_code(reason: Option<StateReason>) -> u8 {
    let Some(reason) = reason else { return 0xFF };
    match reason {
        StateReason::WaitingForInputs => 0,
        StateReason::Settling => 1,
        StateReason::Moving => 2,
        StateReason::DoorOpen => 3,
        StateReason::LoadChange => 4,
        StateReason::InputResumed => 5,
        StateReason::SuspensionStale => 6,
        StateReason::AccelerationStale => 7,
        StateReason::SuspensionInvalid => 8,
        StateReason::AccelerationInvalid => 9,
        StateReason::DisplacementOutOfRange => 10,
        StateReason::SpecificForceImplausible => 11,
        StateReason::PayloadImplausible => 12,
        StateReason::CogImplausible => 13,
        StateReason::BalanceFailed => 14,
        StateReason::NotFinite => 15,
        StateReason::Restored => 16,
        StateReason::E2eFailed => 17,
        StateReason::UnexplainedLoad => 18,
        StateReason::SecOcFailed => 19,
    }
}

/// The inputs' counters ([`InputStatistics`] DID 0x0130, each sent as a
/// u32 that saturates).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputStatistics {
    /// Frames received.
    pub frames: u64,
    /// Frames that failed to decode.
    pub decode_errors: u64,
    /// Frames that failed their E2E checks (alive counter; CRC, repeated
    /// or out-of-sequence counter).
    pub e2e_failures: u64,
    /// Times the estimate went stale for want of an input.
    pub stale_events: u64,
    /// Estimates published.
    pub estimates: u64,
}

/// The four ride-height sensors' offsets, in 0.01 mm (front left, front
/// right, rear left, rear right), as DID 0x0140 carries them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SensorOffsets(pub [i16; 4]);

impl SensorOffsets {
    /// The offsets in mm.
    #[must_use]
    pub fn mm(self) -> [f64; 4] {
        self.0.map(|v| f64::from(v) * 0.01)
    }

    /// Offsets in mm, rounded to 0.01 mm ("not available" 0x8000 for one
    /// that is not finite, saturating otherwise).
    #[must_use]
    pub fn from_mm(mm: [f64; 4]) -> Self {
        Self(mm.map(|v| scaled_i16(v, 0.01)))
    }
}

/// The raw number for `value` in steps of `factor`, clamped to `lo..=hi`;
/// `None` when not finite.
fn raw(value: f64, factor: f64, lo: f64, hi: f64) -> Option<f64> {
    let r = (value / factor).round();
    r.is_finite().then(|| r.clamp(lo, hi))
}

#[allow(clippy::cast_possible_truncation)] // clamped to the type's range
fn scaled_i16(value: f64, factor: f64) -> i16 {
    raw(value, factor, -32767.0, 32767.0).map_or(i16::MIN, |r| r as i16)
}

#[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // clamped
fn scaled_u16(value: f64, factor: f64) -> u16 {
    raw(value, factor, 0.0, 65534.0).map_or(u16::MAX, |r| r as u16)
}

#[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // clamped
fn scaled_u32(value: f64, factor: f64) -> u32 {
    raw(value, factor, 0.0, 4_294_967_294.0).map_or(u32::MAX, |r| r as u32)
}

/// What the DIDs are read from.
pub(crate) struct Sources<'a> {
    pub session: u8,
    pub spare_part_number: &'a str,
    pub serial_number: &'a str,
    pub vin: Option<&'a str>,
    pub software_version: &'a str,
    pub estimate: Option<&'a Estimate>,
    pub statistics: InputStatistics,
    pub offsets: SensorOffsets,
}

/// The data record of DID `id`, or `None` when the server does not
/// support it (an unknown DID, the VIN when none is configured).
pub(crate) fn read(id: u16, s: &Sources<'_>) -> Option<Vec<u8>> {
    let d = info(id)?;
    let mut out = Vec::new();
    let number = |out: &mut Vec<u8>, v: Option<f64>| {
        let v = v.unwrap_or(f64::NAN);
        match d.encoding {
            Encoding::I16(_) => out.extend_from_slice(&scaled_i16(v, d.factor).to_be_bytes()),
            Encoding::U16(_) => out.extend_from_slice(&scaled_u16(v, d.factor).to_be_bytes()),
            Encoding::U32(_) => out.extend_from_slice(&scaled_u32(v, d.factor).to_be_bytes()),
            // Text and codes are not scaled numbers.
            Encoding::Ascii(_) | Encoding::U8(_) => {}
        }
    };
    let e = s.estimate;
    let seats = |out: &mut Vec<u8>, values: Option<&[f64]>| {
        for i in 0..SEAT_SLOTS {
            number(out, values.and_then(|v| v.get(i).copied()));
        }
    };
    match id {
        ACTIVE_SESSION => out.push(s.session),
        SPARE_PART_NUMBER => out.extend_from_slice(s.spare_part_number.as_bytes()),
        SERIAL_NUMBER => out.extend_from_slice(s.serial_number.as_bytes()),
        VIN => out.extend_from_slice(s.vin?.as_bytes()),
        SOFTWARE_VERSION => out.extend_from_slice(s.software_version.as_bytes()),
        ESTIMATE_STATE => match e {
            Some(e) => out.extend_from_slice(&[e.state.code(), reason_code(e.reason)]),
            // INIT, waiting for inputs: no estimate handed over yet.
            None => out.extend_from_slice(&[0, 0]),
        },
        0x0101 => number(&mut out, e.map(|e| e.vehicle_mass_kg)),
        0x0102 => number(&mut out, e.map(|e| e.payload_mass_kg)),
        0x0103 => number(&mut out, e.map(|e| e.cog_x_m)),
        0x0104 => number(&mut out, e.map(|e| e.cog_y_m)),
        0x0105 => number(&mut out, e.map(|e| e.cog_z_m)),
        0x0106 => number(&mut out, e.map(|e| e.inertia_xx_kgm2)),
        0x0107 => number(&mut out, e.map(|e| e.inertia_yy_kgm2)),
        0x0108 => number(&mut out, e.map(|e| e.inertia_zz_kgm2)),
        0x0111 => number(&mut out, e.map(|e| e.sigma.vehicle_mass)),
        0x0112 => number(&mut out, e.map(|e| e.sigma.payload_mass)),
        0x0113 => number(&mut out, e.map(|e| e.sigma.cog_x)),
        0x0114 => number(&mut out, e.map(|e| e.sigma.cog_y)),
        0x0115 => number(&mut out, e.map(|e| e.sigma.cog_z)),
        0x0116 => number(&mut out, e.map(|e| e.sigma.inertia_xx)),
        0x0117 => number(&mut out, e.map(|e| e.sigma.inertia_yy)),
        0x0118 => number(&mut out, e.map(|e| e.sigma.inertia_zz)),
        0x0120 => seats(&mut out, e.map(|e| e.seats.values())),
        0x0121 => seats(&mut out, e.map(|e| e.sigma.seats.values())),
        0x0130 => {
            let st = s.statistics;
            for n in [
                st.frames,
                st.decode_errors,
                st.e2e_failures,
                st.stale_events,
                st.estimates,
            ] {
                out.extend_from_slice(&u32::try_from(n).unwrap_or(u32::MAX).to_be_bytes());
            }
        }
        SENSOR_OFFSETS => {
            for v in s.offsets.0 {
                out.extend_from_slice(&v.to_be_bytes());
            }
        }
        // The tests read every DID of the table.
        _ => return None,
    }
    Some(out)
}

//! The vehicle and estimator configuration: TOML text in, a validated
//! [`Config`] out.
//!
//! Owns: the schema (serde, unknown keys rejected), the checks of every value
//! (positive masses, monotonic tables, points inside the vehicle, priors that
//! are distributions) and the error that names the key and the reason. Does
//! not read files: the shell reads the text and passes it in
//! ([`Config::from_toml_str`]).
//!
//! Positions are in the reporting convention of docs/design.md section 2 (x behind
//! the front axle); [`Position::to_iso`] converts to the internal ISO 8855 frame.

// Unit tests read their fixtures, print diagnostics and compare exact
// floats on purpose; the library itself is linted without these allowances
// (the non-test build of `cargo clippy --all-targets`).
#![cfg_attr(
    test,
    allow(
        clippy::disallowed_methods,
        clippy::disallowed_macros,
        clippy::float_cmp,
        clippy::cast_lossless,
        clippy::cast_possible_truncation,
        clippy::cast_possible_wrap,
        clippy::cast_sign_loss,
        clippy::items_after_statements
    )
)]

mod diagnostics;
pub mod e2e;
pub mod secoc;
mod validate;

pub use diagnostics::{DEFAULT_KEY_CREDENTIAL, DiagnosticsConfig};
pub use e2e::{E2eInputConfig, StateMachineConfig};
pub use secoc::{
    DEFAULT_SECOC_KEY_CREDENTIAL, SecOcInputConfig, SecOcLayout, SecOcOutputConfig, SecOcSyncConfig,
};

use inertiad_estimator::input::{InputRole, PerInput};
use inertiad_estimator::params::fixed_len;
use inertiad_estimator::params::{InputMessage, InputParams, Params};
use serde::{Deserialize, Serialize};

/// The estimator's parameter types, which the schema embeds (their checks
/// are here, in the configuration layer).
pub use inertiad_estimator::params::{
    AllocationConfig, AllocatorChoice, AxleConfig, EmptyVehicleConfig, EstimatorConfig, FUEL,
    FuelConfig, FuelMode, HITCH, HitchConfig, InertiaTensor, KinematicsConfig, LUGGAGE,
    LuggageConfig, OccupantConfig, Position, PriorComponentConfig, ROOF, RoofConfig, SeatConfig,
    SeatEvidenceConfig, Seats, StateConfig, SuspensionConfig, VehicleConfig,
};

/// The default configuration: the reference vehicle, embedded in the binary.
pub const REFERENCE_TOML: &str = include_str!("../../../config/inertiad.toml");

/// An error in a TOML file (configuration or scenario): where, which key, and
/// what is wrong with it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The text is not TOML, or does not match the schema (unknown key,
    /// missing key, wrong type).
    #[error("{source_name}:{line}:{column}: {message}")]
    Syntax {
        /// Where the text came from (a path, or `<builtin>`).
        source_name: String,
        /// 1-based line of the offending text.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser says.
        message: String,
    },
    /// A value parsed but is not acceptable.
    #[error("{source_name}: {key}: {reason}")]
    Invalid {
        /// Where the text came from.
        source_name: String,
        /// Dotted path of the key, e.g. `suspension.front.spring_table[3]`.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// The whole configuration as parsed, not yet checked: the schema. Only a
/// [`Config`] (checked, read-only) reaches the core.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncheckedConfig {
    /// Geometry and the empty vehicle.
    pub vehicle: VehicleConfig,
    /// Spring, anti-roll bar, damper and tyre per axle.
    pub suspension: SuspensionConfig,
    /// Allocation points and their priors.
    pub allocation: AllocationConfig,
    /// The occupant model.
    pub occupant: OccupantConfig,
    /// Filter, allocator, uncertainty and state settings.
    pub estimator: EstimatorConfig,
    /// CAN inputs and outputs.
    pub can: CanConfig,
    /// The live daemon.
    #[serde(default)]
    pub daemon: DaemonConfig,
    /// The UDS server for the workshop's tester; absent: none.
    #[serde(default)]
    pub diagnostics: Option<DiagnosticsConfig>,
}

/// CAN inputs and outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanConfig {
    /// DBC describing the inputs (relative to the config file's folder).
    pub input_dbc: String,
    /// DBC describing the outputs.
    pub output_dbc: String,
    /// Interfaces to read.
    pub input_interfaces: Vec<String>,
    /// Interface to broadcast on.
    pub output_interface: String,
    /// Suspension displacement message.
    pub suspension: SuspensionInputConfig,
    /// Acceleration message.
    pub acceleration: AccelerationInputConfig,
    /// Vehicle status message.
    pub vehicle_status: StatusInputConfig,
    /// Seat-belt message (optional).
    #[serde(default)]
    pub seat_belts: Option<SeatBeltsInputConfig>,
    /// Whether the inputs' E2E protection (`[can.<role>.e2e]`) is checked;
    /// false for logs recorded without it.
    #[serde(default = "e2e_on")]
    pub e2e: bool,
    /// Toyota's SecOC synchronisation message, if the car sends one.
    #[serde(default)]
    pub secoc_sync: Option<SecOcSyncConfig>,
    /// SecOC on the broadcasts (CAN FD output DBC only); absent: off.
    #[serde(default)]
    pub output_secoc: Option<secoc::SecOcOutputConfig>,
}

fn e2e_on() -> bool {
    true
}

/// Where the four displacements come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuspensionInputConfig {
    /// DBC message name.
    pub message: String,
    /// Nominal cycle time, s.
    pub cycle_s: f64,
    /// Signals for FL, FR, RL, RR.
    #[serde(deserialize_with = "fixed_len::array")]
    pub signals: [String; 4],
    /// Factor applied after conversion to m.
    #[serde(deserialize_with = "fixed_len::array")]
    pub scale: [f64; 4],
    /// Added after scaling, m.
    #[serde(deserialize_with = "fixed_len::array")]
    pub offset_m: [f64; 4],
    /// Alive counter signal, if any.
    #[serde(default)]
    pub alive_counter: Option<String>,
    /// The message's E2E protection, if it has one.
    #[serde(default)]
    pub e2e: Option<E2eInputConfig>,
    /// The message's SecOC protection, if it has one.
    #[serde(default)]
    pub secoc: Option<SecOcInputConfig>,
}

/// Where the three accelerations come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelerationInputConfig {
    /// DBC message name.
    pub message: String,
    /// Nominal cycle time, s.
    pub cycle_s: f64,
    /// Signals for longitudinal, lateral, vertical.
    #[serde(deserialize_with = "fixed_len::array")]
    pub signals: [String; 3],
    /// Factor applied after conversion to m/s².
    #[serde(deserialize_with = "fixed_len::array")]
    pub scale: [f64; 3],
    /// Added after scaling, m/s².
    #[serde(deserialize_with = "fixed_len::array")]
    pub offset_mps2: [f64; 3],
    /// Alive counter signal, if any.
    #[serde(default)]
    pub alive_counter: Option<String>,
    /// The message's E2E protection, if it has one.
    #[serde(default)]
    pub e2e: Option<E2eInputConfig>,
    /// The message's SecOC protection, if it has one.
    #[serde(default)]
    pub secoc: Option<SecOcInputConfig>,
}

/// Where speed and the door switches come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatusInputConfig {
    /// DBC message name.
    pub message: String,
    /// Nominal cycle time, s.
    pub cycle_s: f64,
    /// Vehicle speed signal.
    pub speed_signal: String,
    /// The "any door, tailgate or boot lid open" signal; without it, any of
    /// `doors` open.
    #[serde(default)]
    pub door_signal: Option<String>,
    /// Per-door switches (optional): each door's signal and the allocation
    /// points it serves.
    #[serde(default)]
    pub doors: Vec<DoorConfig>,
    /// The fuel level signal (optional), a volume (l, L): the fuel point's
    /// mass is then measured (docs/new-vehicle.md).
    #[serde(default)]
    pub fuel_level_signal: Option<String>,
    /// The roof-rack-fitted switch (optional), 1 when a rack is on: without
    /// it the roof point (`allocation.roof`) may take a load at any time.
    #[serde(default)]
    pub roof_rack_signal: Option<String>,
    /// The trailer-connected switch (optional), 1 when a trailer is on the
    /// hitch: without it the hitch point (`allocation.hitch`) may take a
    /// load at any time.
    #[serde(default)]
    pub trailer_signal: Option<String>,
    /// Alive counter signal, if any.
    #[serde(default)]
    pub alive_counter: Option<String>,
    /// The message's E2E protection, if it has one.
    #[serde(default)]
    pub e2e: Option<E2eInputConfig>,
    /// The message's SecOC protection, if it has one.
    #[serde(default)]
    pub secoc: Option<SecOcInputConfig>,
}

/// One door (or the tailgate, or the boot lid) and whom it lets in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoorConfig {
    /// Its open switch, 1 when open.
    pub signal: String,
    /// The allocation points reached through it (`allocation.*` names).
    pub serves: Vec<String>,
}

/// Where the seat-belt buckle switches come from (optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeatBeltsInputConfig {
    /// DBC message name.
    pub message: String,
    /// Nominal cycle time, s.
    pub cycle_s: f64,
    /// Each buckle switch and the seat it belongs to.
    pub belts: Vec<BeltConfig>,
    /// Alive counter signal, if any.
    #[serde(default)]
    pub alive_counter: Option<String>,
    /// The message's E2E protection, if it has one.
    #[serde(default)]
    pub e2e: Option<E2eInputConfig>,
    /// The message's SecOC protection, if it has one.
    #[serde(default)]
    pub secoc: Option<SecOcInputConfig>,
}

/// One belt buckle switch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltConfig {
    /// Its switch, 1 when buckled.
    pub signal: String,
    /// The seat it belongs to (an `allocation.*` seat name).
    pub seat: String,
}

/// What every input message's section says, whatever its role.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputMessageConfig<'a> {
    /// The role.
    pub role: InputRole,
    /// DBC message name.
    pub message: &'a str,
    /// Nominal cycle time, s.
    pub cycle_s: f64,
    /// Alive counter signal, if any.
    pub alive_counter: Option<&'a str>,
    /// The E2E protection, where configured and `can.e2e` is on.
    pub e2e: Option<&'a E2eInputConfig>,
    /// The SecOC protection, where configured.
    pub secoc: Option<&'a SecOcInputConfig>,
}

impl InputMessageConfig<'_> {
    /// The configuration key of a field of the section, e.g.
    /// `can.suspension.message`.
    #[must_use]
    pub fn key(&self, field: &str) -> String {
        format!("can.{}.{field}", self.role.name())
    }
}

impl CanConfig {
    /// The section of an input role; `None` for an optional role that is
    /// not configured.
    #[must_use]
    pub fn input(&self, role: InputRole) -> Option<InputMessageConfig<'_>> {
        let (message, cycle_s, alive_counter, e2e, secoc) = match role {
            InputRole::Suspension => {
                let s = &self.suspension;
                (&s.message, s.cycle_s, &s.alive_counter, &s.e2e, &s.secoc)
            }
            InputRole::Acceleration => {
                let a = &self.acceleration;
                (&a.message, a.cycle_s, &a.alive_counter, &a.e2e, &a.secoc)
            }
            InputRole::VehicleStatus => {
                let v = &self.vehicle_status;
                (&v.message, v.cycle_s, &v.alive_counter, &v.e2e, &v.secoc)
            }
            InputRole::SeatBelts => {
                let b = self.seat_belts.as_ref()?;
                (&b.message, b.cycle_s, &b.alive_counter, &b.e2e, &b.secoc)
            }
        };
        Some(InputMessageConfig {
            role,
            message,
            cycle_s,
            alive_counter: alive_counter.as_deref(),
            e2e: e2e.as_ref().filter(|_| self.e2e),
            secoc: secoc.as_ref(),
        })
    }

    /// The configured input roles.
    pub fn inputs(&self) -> impl Iterator<Item = InputMessageConfig<'_>> {
        InputRole::ALL.into_iter().filter_map(|r| self.input(r))
    }
}

/// Live-daemon settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Where the last good estimate is kept.
    pub state_directory: String,
    /// How often it is written, s.
    pub persist_period_s: f64,
}

impl Default for DaemonConfig {
    fn default() -> Self {
        Self {
            state_directory: "/var/lib/inertiad".into(),
            persist_period_s: 60.0,
        }
    }
}

/// A checked configuration. It is read-only: its sections are read through
/// `Deref`, and a changed copy is made with [`Config::modified`], which checks
/// it again, so nothing downstream sees a value that was not validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Config(UncheckedConfig);

impl std::ops::Deref for Config {
    type Target = UncheckedConfig;

    fn deref(&self) -> &UncheckedConfig {
        &self.0
    }
}

impl Config {
    /// Parse and validate TOML text; `source_name` names it in errors.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self, ConfigError> {
        Self::checked(parse_toml(text, source_name)?, source_name)
    }

    /// Validate a parsed configuration; `source_name` names it in errors.
    pub fn checked(unchecked: UncheckedConfig, source_name: &str) -> Result<Self, ConfigError> {
        unchecked
            .validate()
            .map_err(|(key, reason)| ConfigError::Invalid {
                source_name: source_name.to_owned(),
                key,
                reason,
            })?;
        Ok(Self(unchecked))
    }

    /// A copy with `change` applied, checked again.
    pub fn modified(&self, change: impl FnOnce(&mut UncheckedConfig)) -> Result<Self, ConfigError> {
        let mut unchecked = self.0.clone();
        change(&mut unchecked);
        Self::checked(unchecked, "<modified>")
    }

    /// The same vehicle without its per-door switches and belts: the
    /// balance's information alone (docs/seat-evidence.md).
    ///
    /// # Errors
    /// Cannot fail for a checked configuration (removing optional inputs
    /// leaves it valid); the check runs again all the same.
    pub fn without_seat_signals(&self) -> Result<Self, ConfigError> {
        self.modified(|c| {
            c.can.vehicle_status.doors.clear();
            c.can.seat_belts = None;
        })
    }

    /// The estimator's parameters: the vehicle sections as they are, and
    /// what the estimator needs of the CAN inputs (cycle times, the doors'
    /// and belts' seats, the ride-height offsets).
    #[must_use]
    pub fn params(&self) -> Params {
        let can = &self.can;
        Params {
            vehicle: self.vehicle.clone(),
            suspension: self.suspension.clone(),
            allocation: self.allocation.clone(),
            occupant: self.occupant.clone(),
            estimator: self.estimator.clone(),
            inputs: InputParams {
                messages: PerInput::from_fn(|role| {
                    can.input(role).map(|i| InputMessage {
                        message: i.message.to_owned(),
                        cycle_s: i.cycle_s,
                    })
                }),
                door_serves: can
                    .vehicle_status
                    .doors
                    .iter()
                    .map(|d| d.serves.clone())
                    .collect(),
                belt_seats: can
                    .seat_belts
                    .iter()
                    .flat_map(|b| b.belts.iter().map(|b| b.seat.clone()))
                    .collect(),
                suspension_offset_m: can.suspension.offset_m,
            },
        }
    }

    /// The embedded reference vehicle.
    #[must_use]
    pub fn reference() -> Self {
        Self::from_toml_str(REFERENCE_TOML, "<builtin>")
            .expect("the embedded reference config is valid (tested)")
    }

    /// A stable 64-bit tag of the vehicle-describing parts of the config
    /// (FNV-1a over their canonical JSON, fields in declaration order), to
    /// match persisted estimates.
    #[must_use]
    pub fn vehicle_hash(&self) -> u64 {
        let canonical = serde_json::to_string(&(
            &self.vehicle,
            &self.suspension,
            &self.allocation,
            &self.occupant,
        ))
        .expect("plain data structs always serialise to JSON");
        canonical.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        })
    }
}

/// Parse TOML text into `T` (the schema's serde types), reporting a syntax or
/// schema error with its line and column. Shared by every TOML file the crate
/// reads (configuration, scenarios).
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    source_name: &str,
) -> Result<T, ConfigError> {
    let syntax = |e: &toml::de::Error, key: Option<String>| {
        let (line, column) = e.span().map_or((1, 1), |s| line_column(text, s.start));
        let message = e.message().trim();
        ConfigError::Syntax {
            source_name: source_name.to_owned(),
            line,
            column,
            message: key.map_or_else(|| message.to_owned(), |k| format!("{k}: {message}")),
        }
    };
    let document = toml::Deserializer::parse(text).map_err(|e| syntax(&e, None))?;
    // The schema error's dotted key (`vehicle.empty.cog_m`), beside the line
    // and column toml gives.
    serde_path_to_error::deserialize(document).map_err(|e| {
        let key = e.path().to_string();
        syntax(e.inner(), (key != ".").then_some(key))
    })
}

fn line_column(text: &str, byte: usize) -> (usize, usize) {
    let before = &text[..byte.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, str::len) + 1;
    (line, column)
}

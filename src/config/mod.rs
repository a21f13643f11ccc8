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

mod fixed_len;
mod validate;

use crate::estimator::input::InputRole;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The default configuration: the reference vehicle, embedded in the binary.
pub const REFERENCE_TOML: &str = include_str!("../../config/inertiad.toml");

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

/// A point in the reporting convention: x behind the front axle, y left, z up, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Position(pub [f64; 3]);

impl<'de> Deserialize<'de> for Position {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        fixed_len::array(deserializer).map(Self)
    }
}

impl Position {
    /// The same point in the internal ISO 8855 frame (x forward).
    #[must_use]
    pub fn to_iso(self) -> Vector3<f64> {
        Vector3::new(-self.0[0], self.0[1], self.0[2])
    }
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
}

/// Geometry and the empty vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// A name for logs and reports.
    pub name: String,
    /// Wheelbase, m.
    pub wheelbase_m: f64,
    /// Front track, m.
    pub track_front_m: f64,
    /// Rear track, m.
    pub track_rear_m: f64,
    /// Height of the wheel centres (loaded radius), m.
    pub wheel_centre_height_m: f64,
    /// Interior extent along x (behind the front axle), m: [front, rear].
    #[serde(deserialize_with = "fixed_len::array")]
    pub interior_x_m: [f64; 2],
    /// Interior half-width, m.
    pub interior_half_width_m: f64,
    /// Interior height (roof above ground), m.
    pub interior_height_m: f64,
    /// The empty vehicle (K&C data).
    pub empty: EmptyVehicleConfig,
}

/// The empty vehicle as measured on a K&C rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmptyVehicleConfig {
    /// Total mass, unsprung masses included, kg.
    pub mass_kg: f64,
    /// Centre of gravity, reporting convention, m.
    pub cog_m: Position,
    /// Inertia tensor about the COG, ISO axes, kg·m².
    pub inertia_kgm2: InertiaTensor,
    /// Unsprung mass per front corner, kg.
    pub unsprung_mass_front_kg: f64,
    /// Unsprung mass per rear corner, kg.
    pub unsprung_mass_rear_kg: f64,
}

/// An inertia tensor by its components in ISO 8855 axes, kg·m².
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertiaTensor {
    /// Roll moment.
    pub xx: f64,
    /// Pitch moment.
    pub yy: f64,
    /// Yaw moment.
    pub zz: f64,
    /// Product of inertia I_xz = ∫x·z dm, as K&C rigs and the NHTSA database
    /// tabulate it; the tensor holds −I_xz off the diagonal.
    #[serde(default)]
    pub xz: f64,
    /// Product of inertia x–y.
    #[serde(default)]
    pub xy: f64,
    /// Product of inertia y–z.
    #[serde(default)]
    pub yz: f64,
}

impl InertiaTensor {
    /// The symmetric tensor: products enter off the diagonal with a minus sign.
    #[must_use]
    pub fn to_matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(
            self.xx, -self.xy, -self.xz, //
            -self.xy, self.yy, -self.yz, //
            -self.xz, -self.yz, self.zz,
        )
    }
}

/// Front and rear suspension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuspensionConfig {
    /// Front axle.
    pub front: AxleConfig,
    /// Rear axle.
    pub rear: AxleConfig,
}

/// One axle's wheel-referred suspension characteristics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxleConfig {
    /// [compression m, spring force N] rows, strictly increasing in both.
    #[serde(deserialize_with = "fixed_len::rows")]
    pub spring_table: Vec<[f64; 2]>,
    /// Anti-roll bar rate per unit left-minus-right compression, N/m.
    pub anti_roll_bar_n_per_m: f64,
    /// Damper rate, N·s/m: the estimator adds the damper force at the
    /// filtered compression rate (docs/design.md 3.2), the simulator too.
    pub damper_n_s_per_m: f64,
    /// Tyre vertical stiffness (simulator only), N/m.
    pub tyre_stiffness_n_per_m: f64,
    /// Tyre vertical damping (simulator only), N·s/m.
    pub tyre_damping_n_s_per_m: f64,
}

/// The allocation points: the seats, each a table `[allocation.<name>]` in
/// the order the file gives them (the allocation order, and the order of the
/// seats in `VIPE_Occupancy`), then the luggage and the fuel tank.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AllocationConfig {
    /// Luggage compartment.
    pub luggage: LuggageConfig,
    /// Fuel tank.
    pub fuel: FuelConfig,
    /// The seats: every other table of the section (`driver`,
    /// `front_passenger`, ... on the reference vehicle).
    #[serde(flatten)]
    pub seats: Seats,
}

impl AllocationConfig {
    /// The seats' names, in allocation order.
    #[must_use]
    pub fn seat_names(&self) -> Vec<&str> {
        self.seats.iter().map(|(name, _)| name).collect()
    }

    /// Every allocation point's name, in allocation order: the seats, the
    /// luggage and, where it is estimated, the fuel.
    #[must_use]
    pub fn point_names(&self) -> Vec<&str> {
        let mut names = self.seat_names();
        names.push(LUGGAGE);
        if self.fuel.mode == FuelMode::Estimated {
            names.push(FUEL);
        }
        names
    }
}

/// The luggage compartment's allocation point name.
pub const LUGGAGE: &str = "luggage";
/// The fuel tank's allocation point name.
pub const FUEL: &str = "fuel";

/// The seats of the allocation section, in the file's order.
///
/// A map in the file (one table a seat); kept as a list because the order
/// is the allocation order. Written by hand rather than with an ordered-map
/// crate: serde's map visitor already sees the file's order, and a list is
/// all the estimator needs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Seats(Vec<(String, SeatConfig)>);

impl Seats {
    /// The seats from (name, seat) pairs, in allocation order.
    #[must_use]
    pub fn new(seats: Vec<(String, SeatConfig)>) -> Self {
        Self(seats)
    }

    /// (name, seat) in allocation order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = (&str, &SeatConfig)> + Clone {
        self.0.iter().map(|(n, s)| (n.as_str(), s))
    }

    /// How many seats.
    #[must_use]
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// No seats at all.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The seat of that name.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<&SeatConfig> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, s)| s)
    }

    /// The seat of that name, to change (tests and tools that derive a
    /// configuration).
    pub fn get_mut(&mut self, name: &str) -> Option<&mut SeatConfig> {
        self.0.iter_mut().find(|(n, _)| n == name).map(|(_, s)| s)
    }
}

impl Serialize for Seats {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (name, seat) in &self.0 {
            map.serialize_entry(name, seat)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for Seats {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = Seats;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("seat tables [allocation.<name>]")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Seats, A::Error> {
                let mut seats = Vec::new();
                while let Some((name, seat)) = map.next_entry::<String, SeatConfig>()? {
                    seats.push((name, seat));
                }
                Ok(Seats(seats))
            }
        }
        deserializer.deserialize_map(Visitor)
    }
}

/// A seat: its H-point and the prior of the mass on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeatConfig {
    /// H-point, reporting convention, m.
    pub h_point_m: Position,
    /// Prior mixture.
    pub prior: Vec<PriorComponentConfig>,
}

/// The luggage compartment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LuggageConfig {
    /// Centre of the compartment floor, reporting convention, m.
    pub floor_center_m: Position,
    /// Interior box: length (x), width (y), height (z), m.
    #[serde(deserialize_with = "fixed_len::array")]
    pub box_m: [f64; 3],
    /// COG height above the floor of light luggage, m.
    pub cog_height_light_m: f64,
    /// COG height above the floor at `full_mass_kg`, m.
    pub cog_height_full_m: f64,
    /// Mass at which the COG reaches `cog_height_full_m`, kg.
    pub full_mass_kg: f64,
    /// Prior mixture.
    pub prior: Vec<PriorComponentConfig>,
}

/// How the fuel tank is treated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FuelMode {
    /// The level is taken to be as in the empty data.
    Ignored,
    /// `level_l` is the current level.
    Known,
    /// An allocation point with a Gaussian prior about the empty data's level.
    Estimated,
}

/// The fuel tank.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuelConfig {
    /// How the tank is treated.
    pub mode: FuelMode,
    /// Centre of the tank, reporting convention, m.
    pub tank_center_m: Position,
    /// Capacity, L.
    pub capacity_l: f64,
    /// Fuel density, kg/L.
    pub density_kg_per_l: f64,
    /// Level contained in the empty-vehicle data, L.
    pub level_in_empty_data_l: f64,
    /// Current level when `mode = "known"`, L.
    pub level_l: f64,
    /// Prior 1-sigma when `mode = "estimated"`, kg.
    pub sigma_kg: f64,
}

impl FuelConfig {
    /// Fuel mass relative to the empty data for `mode = "known"`, kg.
    #[must_use]
    pub fn known_delta_kg(&self) -> f64 {
        (self.level_l - self.level_in_empty_data_l) * self.density_kg_per_l
    }

    /// Range of the fuel mass relative to the empty data, kg: [empty tank, full].
    #[must_use]
    pub fn delta_range_kg(&self) -> [f64; 2] {
        [
            -self.level_in_empty_data_l * self.density_kg_per_l,
            (self.capacity_l - self.level_in_empty_data_l) * self.density_kg_per_l,
        ]
    }
}

/// One component of an allocation point's prior mixture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PriorComponentConfig {
    /// No mass at this point.
    Empty {
        /// Prior probability of this component.
        weight: f64,
    },
    /// A Gaussian truncated to [min_kg, max_kg].
    Normal {
        /// A name for reports ("adult", "child").
        #[serde(default)]
        label: String,
        /// Prior probability of this component.
        weight: f64,
        /// Mean, kg.
        mean_kg: f64,
        /// Standard deviation, kg.
        sigma_kg: f64,
        /// Lower bound, kg.
        min_kg: f64,
        /// Upper bound, kg.
        max_kg: f64,
    },
}

/// The occupant model's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OccupantConfig {
    /// Body mass index that relates stature to mass, kg/m².
    pub bmi_kg_m2: f64,
    /// Back angle rearward of vertical, degrees.
    pub back_angle_deg: f64,
    /// Thigh angle above horizontal, degrees.
    pub thigh_angle_deg: f64,
    /// Knee angle between thigh and shank, degrees.
    pub knee_angle_deg: f64,
}

/// Which allocator distributes the payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AllocatorChoice {
    /// Exact maximum a posteriori over occupancy patterns.
    Exact,
    /// The paper's Monte Carlo method.
    MonteCarlo,
}

/// Estimator settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Butterworth cutoff, Hz.
    pub filter_cutoff_hz: f64,
    /// Allocator.
    pub allocator: AllocatorChoice,
    /// Monte Carlo experiments per update.
    pub monte_carlo_experiments: usize,
    /// Seed of the Monte Carlo generator.
    pub seed: u64,
    /// Period of estimate updates and broadcasts, s.
    pub update_period_s: f64,
    /// 1-sigma of each corner's spring force, N.
    pub corner_force_sigma_n: f64,
    /// 1-sigma of each filtered specific-force axis, m/s².
    pub specific_force_sigma_mps2: f64,
    /// 1-sigma of an occupant's horizontal position about the modelled COG, m.
    pub occupant_position_sigma_m: f64,
    /// Relative 1-sigma of an occupant's inertia about its COG.
    pub occupant_inertia_sigma_rel: f64,
    /// 1-sigma of an occupant's COG height, m.
    pub occupant_cog_height_sigma_m: f64,
    /// Estimate state settings.
    pub state: StateConfig,
    /// Boarding ledger and belt settings (docs/seat-evidence.md); defaults
    /// when absent.
    #[serde(default)]
    pub seat_evidence: SeatEvidenceConfig,
}

/// How boarding steps and belt switches are read (docs/seat-evidence.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SeatEvidenceConfig {
    /// P(buckled | seat empty): a belt latched behind an empty seat.
    pub belt_buckled_empty_probability: f64,
    /// P(unbuckled | seat occupied): a passenger who does not buckle up.
    pub belt_unbuckled_occupied_probability: f64,
    /// Smallest load step the ledger records, kg.
    pub step_min_kg: f64,
    /// A corner whose 0.1 s mean departs this far from the settled load's
    /// starts a step, m.
    pub step_displacement_m: f64,
    /// Settled: every corner's 0.1 s means within this band over
    /// `step_quiet_time_s`, m.
    pub step_quiet_band_m: f64,
    /// How long a load must be still to be settled, s.
    pub step_quiet_time_s: f64,
    /// 1-sigma of a step's mass: a floor, kg, and a share of the step.
    pub step_mass_sigma_kg: f64,
    /// Relative part of a step's mass 1-sigma.
    pub step_mass_sigma_rel: f64,
    /// A settled payload within this of zero is the empty vehicle: the
    /// ledger starts (or starts again) from every point empty, kg.
    pub empty_payload_kg: f64,
    /// After doors close on load changes that were each observed and
    /// settled, VALID once the mass has been steady this long, s.
    pub observed_hold_time_s: f64,
}

impl Default for SeatEvidenceConfig {
    fn default() -> Self {
        Self {
            belt_buckled_empty_probability: 0.05,
            belt_unbuckled_occupied_probability: 0.1,
            step_min_kg: 8.0,
            step_displacement_m: 0.001,
            step_quiet_band_m: 0.0005,
            step_quiet_time_s: 0.8,
            step_mass_sigma_kg: 1.5,
            step_mass_sigma_rel: 0.02,
            empty_payload_kg: 12.0,
            observed_hold_time_s: 1.0,
        }
    }
}

/// Estimate state settings (docs/design.md 3.8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateConfig {
    /// Filter settling time before leaving INIT, s.
    pub settle_time_s: f64,
    /// Band the estimated mass must stay within for `hold_time_s` to be
    /// steady, kg.
    pub steady_band_kg: f64,
    /// How long it must stay steady to be VALID, s.
    pub hold_time_s: f64,
    /// Mean displacement step that signals a load change, m.
    pub load_change_displacement_m: f64,
    /// How long the step must persist, s.
    pub load_change_time_s: f64,
    /// Cycle times without a frame before an input is stale.
    pub timeout_cycles: f64,
    /// Allowed departure of |specific force| from standard gravity, m/s².
    pub max_specific_force_error_mps2: f64,
    /// Lowest plausible payload, kg.
    pub payload_min_kg: f64,
    /// Highest plausible payload, kg.
    pub payload_max_kg: f64,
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
    /// Alive counter signal, if any.
    #[serde(default)]
    pub alive_counter: Option<String>,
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
        let (message, cycle_s, alive_counter) = match role {
            InputRole::Suspension => {
                let s = &self.suspension;
                (&s.message, s.cycle_s, &s.alive_counter)
            }
            InputRole::Acceleration => {
                let a = &self.acceleration;
                (&a.message, a.cycle_s, &a.alive_counter)
            }
            InputRole::VehicleStatus => {
                let v = &self.vehicle_status;
                (&v.message, v.cycle_s, &v.alive_counter)
            }
            InputRole::SeatBelts => {
                let b = self.seat_belts.as_ref()?;
                (&b.message, b.cycle_s, &b.alive_counter)
            }
        };
        Some(InputMessageConfig {
            role,
            message,
            cycle_s,
            alive_counter: alive_counter.as_deref(),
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

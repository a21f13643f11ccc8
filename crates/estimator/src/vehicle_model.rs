//! The loaded-vehicle model: from filtered inputs to the inertial parameters,
//! one pass of the paper's pipeline (fig. 1), without state.
//!
//! Owns: the chain corner forces → moment balance → payload → allocation →
//! occupant and luggage models → parallel-axis composition (paper sections
//! 3.1–3.4), and the propagation of uncertainty through it. Does not own
//! filtering, timing or the estimate state ([`super::Estimator`]).

use super::allocation::{
    Allocation, AllocationPoint, Allocator, Alternatives, BeltReliability, MAX_POINTS,
    PayloadMeasurement, PointEvidence, PointKind, PriorComponent,
};
use super::corner_force::SuspensionModel;
use super::corners::Corners;
use super::estimate::{PointNames, SeatMasses, Sigma};
use super::luggage::LuggageBox;
use super::mass_properties::MassProperties;
use super::moment_balance::{self, BalanceError, Geometry};
use super::occupant::{OccupantModel, OccupantParams, SeatedPosture};
use crate::params::{self, AllocatorChoice, FuelMode, Params};
use nalgebra::{Matrix3, SMatrix, Vector3};
use rand_chacha::ChaCha8Rng;

/// The model cannot be built from the configuration.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The occupant model rejected its parameters.
    #[error("occupant model: {0}")]
    Occupant(#[from] super::occupant::OccupantError),
    /// The luggage box is invalid.
    #[error("luggage: {0}")]
    Luggage(#[from] super::luggage::LuggageError),
    /// The allocation points are invalid.
    #[error("allocation: {0}")]
    Allocation(#[from] super::allocation::AllocationError),
}

/// The measured whole vehicle: mass and horizontal COG with their covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weighing {
    /// Vehicle mass, kg.
    pub mass_kg: f64,
    /// COG x (ISO frame), m.
    pub cog_x_m: f64,
    /// COG y, m.
    pub cog_y_m: f64,
    /// Covariance of (mass, x, y).
    pub covariance: Matrix3<f64>,
}

/// The propagated outputs: z, Ixx, Iyy, Izz.
type Outputs = SMatrix<f64, 4, 1>;

/// How far below the best pattern's J the allocation keeps the patterns it
/// cannot tell from it, nats: exp(−4.5) = 1.1 % of the best's posterior
/// weight (χ² = 9, three sigmas).
pub const AMBIGUITY_MARGIN_NATS: f64 = 4.5;

/// What the patterns near the best add to the published (z, Ixx, Iyy,
/// Izz) ([`VehicleModel::solve`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ambiguity {
    /// Variance added to the best pattern's own (m², (kg·m²)²).
    pub variance: SMatrix<f64, 4, 1>,
    /// The between-pattern part of the mixture's variance alone,
    /// Σ_k w_k·(y_k − y_best)².
    pub between: SMatrix<f64, 4, 1>,
    /// Patterns beside the best.
    pub patterns: usize,
}

/// The loaded vehicle as the model sees it after one pass.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The measurement that drove it.
    pub weighing: Weighing,
    /// The composed loaded vehicle (ISO frame).
    pub loaded: MassProperties,
    /// Masses at the allocation points.
    pub seats: SeatMasses,
    /// 1-sigma of every output within the best allocation pattern.
    pub sigma: Sigma,
    /// What the patterns near the best add to the height's and the
    /// moments' variance.
    pub ambiguity: Ambiguity,
}

#[derive(Debug, Clone, Copy)]
struct Uncertainty {
    corner_force_sigma_n: f64,
    specific_force_sigma_mps2: f64,
    occupant_position_sigma_m: f64,
    occupant_inertia_sigma_rel: f64,
    occupant_cog_height_sigma_m: f64,
}

/// Everything known about the vehicle, built once from the configuration.
#[derive(Debug, Clone)]
pub struct VehicleModel {
    geometry: Geometry,
    suspension: SuspensionModel,
    empty: MassProperties,
    occupants: OccupantModel,
    /// The seats' H-points in allocation order; the luggage follows them
    /// in the allocation order, then the fuel where estimated.
    h_points_m: Vec<Vector3<f64>>,
    names: PointNames,
    luggage: LuggageBox,
    fuel_mode: FuelMode,
    fuel_tank_m: Vector3<f64>,
    fuel_known_delta_kg: f64,
    /// The roof point: its index, its load's COG (ISO) and that height's
    /// 1-sigma, m.
    roof: Option<(usize, Vector3<f64>, f64)>,
    /// A roof load's own moments per kilogram about its COG, m² (x, y, z):
    /// a load spread evenly over the rack's area and twice its COG's height
    /// above the top (a box or bicycles fill much of the rack; a point mass
    /// would leave out some 16 kg·m² of Izz for a 55 kg box).
    roof_own_m2: [f64; 3],
    /// The hitch point: its index and the ball (ISO).
    hitch: Option<(usize, Vector3<f64>)>,
    /// The fuel point's index, where fuel is estimated.
    fuel_index: Option<usize>,
    points: Vec<AllocationPoint>,
    allocator: Allocator,
    allocator_choice: AllocatorChoice,
    monte_carlo_experiments: usize,
    /// The per-point evidence the allocator was last built with.
    evidence: [PointEvidence; MAX_POINTS],
    uncertainty: Uncertainty,
}

fn prior_of(components: &[params::PriorComponentConfig]) -> Vec<PriorComponent> {
    components
        .iter()
        .map(|c| match *c {
            params::PriorComponentConfig::Empty { weight } => PriorComponent::Empty { weight },
            params::PriorComponentConfig::Normal {
                weight,
                mean_kg,
                sigma_kg,
                min_kg,
                max_kg,
                ..
            } => PriorComponent::Gaussian {
                weight,
                mean_kg,
                sigma_kg,
                min_kg,
                max_kg,
            },
        })
        .collect()
}

/// Mean of the occupied components of a prior, weighted: where the model
/// places an occupant's COG for the allocation (paper section 3.3: COG fixed
/// relative to the seat).
fn occupied_mean_kg(prior: &[params::PriorComponentConfig]) -> f64 {
    let (mut w, mut wm) = (0.0, 0.0);
    for c in prior {
        if let params::PriorComponentConfig::Normal {
            weight, mean_kg, ..
        } = c
        {
            w += weight;
            wm += weight * mean_kg;
        }
    }
    if w > 0.0 { wm / w } else { 75.0 }
}

impl VehicleModel {
    /// Build from a validated configuration.
    pub fn from_params(c: &Params) -> Result<Self, ModelError> {
        let o = &c.occupant;
        let occupants = OccupantModel::new(&OccupantParams {
            bmi_kg_m2: o.bmi_kg_m2,
            posture: SeatedPosture {
                back_angle_deg: o.back_angle_deg,
                thigh_angle_deg: o.thigh_angle_deg,
                knee_angle_deg: o.knee_angle_deg,
            },
        })?;
        let a = &c.allocation;
        let h_points_m: Vec<_> = a.seats.iter().map(|(_, s)| s.h_point_m.to_iso()).collect();
        let mut points = Vec::with_capacity(a.seats.len() + 2);
        for ((name, seat), h) in a.seats.iter().zip(&h_points_m) {
            let cog = h + occupants.cog_offset_m(occupied_mean_kg(&seat.prior));
            points.push(AllocationPoint {
                name: name.to_owned(),
                kind: PointKind::Seat,
                x_m: cog.x,
                y_m: cog.y,
                prior: prior_of(&seat.prior),
            });
        }
        let l = &a.luggage;
        let luggage = LuggageBox::new(
            l.floor_center_m.to_iso(),
            l.box_m[0],
            l.box_m[1],
            l.box_m[2],
            l.cog_height_light_m,
            l.cog_height_full_m,
            l.full_mass_kg,
        )?;
        points.push(AllocationPoint {
            name: params::LUGGAGE.to_owned(),
            kind: PointKind::Luggage,
            x_m: luggage.floor_center_m.x,
            y_m: luggage.floor_center_m.y,
            prior: prior_of(&l.prior),
        });
        let roof = a.roof.as_ref().map(|r| {
            let at = r.load_cog_m().to_iso();
            points.push(AllocationPoint {
                name: params::ROOF.to_owned(),
                kind: PointKind::Roof,
                x_m: at.x,
                y_m: at.y,
                prior: prior_of(&r.prior),
            });
            (points.len() - 1, at, r.load_cog_sigma_m)
        });
        let roof_own_m2 = a.roof.as_ref().map_or([0.0; 3], |r| {
            let [l, w] = r.size_m;
            let h = 2.0 * r.load_cog_above_top_m;
            [
                (w * w + h * h) / 12.0,
                (l * l + h * h) / 12.0,
                (l * l + w * w) / 12.0,
            ]
        });
        let hitch = a.hitch.as_ref().map(|h| {
            let at = h.ball_m.to_iso();
            points.push(AllocationPoint {
                name: params::HITCH.to_owned(),
                kind: PointKind::Hitch,
                x_m: at.x,
                y_m: at.y,
                prior: prior_of(&h.prior),
            });
            (points.len() - 1, at)
        });
        let f = &a.fuel;
        let fuel_tank_m = f.tank_center_m.to_iso();
        let fuel_index = (f.mode == FuelMode::Estimated).then_some(points.len());
        if f.mode == FuelMode::Estimated {
            let [lo, hi] = f.delta_range_kg();
            points.push(AllocationPoint {
                name: params::FUEL.to_owned(),
                kind: PointKind::Fuel,
                x_m: fuel_tank_m.x,
                y_m: fuel_tank_m.y,
                prior: vec![PriorComponent::Gaussian {
                    weight: 1.0,
                    mean_kg: 0.0,
                    sigma_kg: f.sigma_kg,
                    min_kg: lo,
                    max_kg: hi,
                }],
            });
        }
        let e = &c.estimator;
        let allocator = match e.allocator {
            AllocatorChoice::Exact => Allocator::exact(&points)?,
            AllocatorChoice::MonteCarlo => {
                Allocator::monte_carlo(&points, e.monte_carlo_experiments)?
            }
        };
        let empty = &c.vehicle.empty;
        Ok(Self {
            geometry: Geometry::from_params(&c.vehicle).with_kinematics(&c.suspension.kinematics),
            suspension: SuspensionModel::from_params(&c.suspension),
            empty: MassProperties {
                mass_kg: empty.mass_kg,
                cog_m: empty.cog_m.to_iso(),
                inertia_kgm2: empty.inertia_kgm2.to_matrix(),
            },
            occupants,
            h_points_m,
            names: PointNames::new(a.point_names()),
            luggage,
            fuel_mode: f.mode,
            fuel_tank_m,
            fuel_known_delta_kg: if f.mode == FuelMode::Known {
                f.known_delta_kg()
            } else {
                0.0
            },
            roof,
            roof_own_m2,
            hitch,
            fuel_index,
            points,
            allocator,
            allocator_choice: e.allocator,
            monte_carlo_experiments: e.monte_carlo_experiments,
            evidence: [PointEvidence::default(); MAX_POINTS],
            uncertainty: Uncertainty {
                corner_force_sigma_n: e.corner_force_sigma_n,
                specific_force_sigma_mps2: e.specific_force_sigma_mps2,
                occupant_position_sigma_m: e.occupant_position_sigma_m,
                occupant_inertia_sigma_rel: e.occupant_inertia_sigma_rel,
                occupant_cog_height_sigma_m: e.occupant_cog_height_sigma_m,
            },
        })
    }

    /// The empty vehicle (ISO frame).
    #[must_use]
    pub fn empty(&self) -> &MassProperties {
        &self.empty
    }

    /// Geometry used by the moment balance.
    #[must_use]
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The springs and anti-roll bars.
    #[must_use]
    pub fn suspension(&self) -> &SuspensionModel {
        &self.suspension
    }

    /// The allocation points in allocation order.
    #[must_use]
    pub fn allocation_points(&self) -> &[AllocationPoint] {
        &self.points
    }

    /// The allocation points' names in allocation order.
    #[must_use]
    pub fn point_names(&self) -> &PointNames {
        &self.names
    }

    /// True when the fuel tank is an allocation point.
    #[must_use]
    pub fn fuel_estimated(&self) -> bool {
        self.fuel_mode == FuelMode::Estimated
    }

    /// The corner forces the balance weighs: springs, anti-roll bars and
    /// dampers at `compression_rate_mps`, N.
    #[must_use]
    pub fn corner_forces_n(
        &self,
        compression_m: Corners<f64>,
        compression_rate_mps: Corners<f64>,
    ) -> Corners<f64> {
        let (springs, _) = self.suspension.corner_forces_n(compression_m);
        let dampers = self.suspension.damper_forces_n(compression_rate_mps);
        Corners::from_fn(|c| springs[c] + dampers[c])
    }

    /// Weigh the vehicle: corner forces (springs, anti-roll bars, dampers at
    /// `compression_rate_mps`), eqs. (1') and (2'), unsprung masses,
    /// and the covariance of (mass, x, y) by first-order propagation of the
    /// corner-force, specific-force and COG-height uncertainties.
    ///
    /// Returns the weighing and whether a compression lay outside its table.
    pub fn weigh(
        &self,
        compression_m: Corners<f64>,
        compression_rate_mps: Corners<f64>,
        specific_force_mps2: [f64; 3],
        sprung_cog_height_m: f64,
        sprung_cog_height_sigma_m: f64,
    ) -> Result<(Weighing, bool), BalanceError> {
        let (springs, outside) = self.suspension.corner_forces_n(compression_m);
        let dampers = self.suspension.damper_forces_n(compression_rate_mps);
        let forces = Corners::from_fn(|c| springs[c] + dampers[c]);
        let g = &self.geometry;
        let solve = |u: &[f64; 8]| -> Result<Vector3<f64>, BalanceError> {
            let corners = Corners::from([u[0], u[1], u[2], u[3]]);
            let s = moment_balance::sprung_body(g, corners, [u[4], u[5], u[6]], u[7])?;
            let w = moment_balance::whole_vehicle(g, &s);
            let [x, y] = w.cog_m();
            Ok(Vector3::new(w.mass_kg, x, y))
        };
        let f = specific_force_mps2;
        let u0 = [
            forces.fl,
            forces.fr,
            forces.rl,
            forces.rr,
            f[0],
            f[1],
            f[2],
            sprung_cog_height_m,
        ];
        let y0 = solve(&u0)?;
        let u = &self.uncertainty;
        let sigmas = [
            u.corner_force_sigma_n,
            u.corner_force_sigma_n,
            u.corner_force_sigma_n,
            u.corner_force_sigma_n,
            u.specific_force_sigma_mps2,
            u.specific_force_sigma_mps2,
            u.specific_force_sigma_mps2,
            sprung_cog_height_sigma_m,
        ];
        // Σ_y = Σ_k (∂y/∂u_k·σ_k)², inputs independent; central differences of
        // one σ are exact for the linear terms and good for the rest.
        let mut covariance = Matrix3::zeros();
        for (k, &s) in sigmas.iter().enumerate() {
            if s == 0.0 {
                continue;
            }
            let (mut up, mut down) = (u0, u0);
            up[k] += s;
            down[k] -= s;
            let d = (solve(&up)? - solve(&down)?) / 2.0;
            covariance += d * d.transpose();
        }
        Ok((
            Weighing {
                mass_kg: y0.x,
                cog_x_m: y0.y,
                cog_y_m: y0.z,
                covariance,
            },
            outside,
        ))
    }

    /// The payload (loaded − empty, docs/design.md 3.4) as the allocator sees it:
    /// mass and first moments, less a known fuel change, with its covariance.
    #[must_use]
    pub fn payload(&self, w: &Weighing) -> PayloadMeasurement {
        let e = &self.empty;
        let fuel = self.fuel_known_delta_kg;
        let mass_kg = w.mass_kg - e.mass_kg - fuel;
        let moment_x_kgm =
            w.mass_kg * w.cog_x_m - e.mass_kg * e.cog_m.x - fuel * self.fuel_tank_m.x;
        let moment_y_kgm =
            w.mass_kg * w.cog_y_m - e.mass_kg * e.cog_m.y - fuel * self.fuel_tank_m.y;
        // d(m_p, M_x, M_y)/d(m, x, y).
        let j = Matrix3::new(
            1.0, 0.0, 0.0, w.cog_x_m, w.mass_kg, 0.0, w.cog_y_m, 0.0, w.mass_kg,
        );
        let mut covariance = j * w.covariance * j.transpose();
        // Where each kilogram of payload really sits is known only to
        // occupant_position_sigma_m: widen the moments accordingly.
        let spread = libm::pow(
            mass_kg.abs() * self.uncertainty.occupant_position_sigma_m,
            2.0,
        );
        covariance[(1, 1)] += spread;
        covariance[(2, 2)] += spread;
        PayloadMeasurement {
            mass_kg,
            moment_x_kgm,
            moment_y_kgm,
            covariance,
        }
    }

    /// The loaded vehicle for masses at the allocation points (allocation
    /// order), by the parallel-axis theorem (paper section 3.4).
    #[must_use]
    pub fn compose(&self, masses_kg: &[f64]) -> MassProperties {
        MassProperties::combine(&self.bodies(masses_kg)[..=1 + self.fuel_slot()])
    }

    /// The slot of the fuel's body among the points': its point's, or its
    /// own after every point when it is not one.
    fn fuel_slot(&self) -> usize {
        self.fuel_index.unwrap_or(self.points.len())
    }

    /// The bodies [`VehicleModel::compose`] sums: the empty vehicle, then
    /// one per point up to the fuel's slot (the seats, the luggage and the
    /// fuel, in that order: the order of the sums, so of the rounding).
    fn bodies(&self, masses_kg: &[f64]) -> [MassProperties; MAX_POINTS + 1] {
        let mut bodies = [MassProperties::ZERO; MAX_POINTS + 1];
        bodies[0] = self.empty;
        for i in 0..=self.fuel_slot() {
            bodies[1 + i] = self.point_body(masses_kg, i);
        }
        bodies
    }

    /// The body at point `i` for `masses_kg` (zero for no mass): an
    /// occupant at a seat, the luggage, a point mass at a roof load's COG
    /// or at the tow ball, and in the fuel's slot the fuel change as a point
    /// mass at the tank centre (negative when the tank holds less than in
    /// the empty data), each later kind taking the slot over from an
    /// earlier one.
    fn point_body(&self, masses_kg: &[f64], i: usize) -> MassProperties {
        let m = masses_kg.get(i).copied().unwrap_or(0.0);
        let mut body = MassProperties::ZERO;
        if let Some(h) = self.h_points_m.get(i)
            && m > 0.0
        {
            body = self.occupants.occupant(m, *h);
        }
        if i == self.h_points_m.len() && m > 0.0 {
            body = self.luggage.mass_properties(m);
        }
        // A roof load spread over the rack (its own moments, per kg
        // `roof_own_m2`) and a tow bar's load, a point mass at the ball.
        if let Some((j, at, _)) = self.roof
            && j == i
            && m > 0.0
        {
            let [kx, ky, kz] = self.roof_own_m2;
            body = MassProperties::with_principal(m, at, m * kx, m * ky, m * kz);
        }
        if let Some((j, at)) = self.hitch
            && j == i
            && m > 0.0
        {
            body = MassProperties::point(m, at);
        }
        if i == self.fuel_slot() {
            let fuel_kg = match self.fuel_index {
                Some(_) => m,
                None => self.fuel_known_delta_kg,
            };
            if fuel_kg != 0.0 {
                body = MassProperties::point(fuel_kg, self.fuel_tank_m);
            }
        }
        body
    }

    /// The fuel change from the empty data that the fuel gauge shows, kg
    /// (`can.vehicle_status.fuel_level_signal`): where fuel is `"ignored"` or
    /// `"known"` it replaces the configured level (the gauge is the current
    /// one); where it is `"estimated"` the estimator gives it to the fuel
    /// point as evidence instead ([`crate::Estimator::update`]).
    pub fn set_fuel_gauge_kg(&mut self, fuel_kg: f64) {
        if self.fuel_mode != FuelMode::Estimated {
            self.fuel_known_delta_kg = fuel_kg;
        }
    }

    /// Where the fuel is `"ignored"`: the fuel change from the empty data
    /// that the empty vehicle's weighing showed (the boarding ledger,
    /// docs/seat-evidence.md 2), taken as known from now on, kg.
    pub fn set_measured_fuel_kg(&mut self, fuel_kg: f64) {
        if self.fuel_mode == FuelMode::Ignored {
            self.fuel_known_delta_kg = fuel_kg;
        }
    }

    /// Allocate with per-point evidence beside the priors (the boarding
    /// ledger and the belts, docs/seat-evidence.md): the allocator is
    /// rebuilt on the updated priors when the evidence changed. Without
    /// evidence it is the allocator of the configured priors, bit for bit.
    ///
    /// # Errors
    /// The updated priors are rejected (cannot happen for priors that
    /// passed the configuration's checks; the old allocator is kept).
    pub fn set_evidence(
        &mut self,
        evidence: &[PointEvidence; MAX_POINTS],
        belts: &BeltReliability,
    ) -> Result<(), super::allocation::AllocationError> {
        if *evidence == self.evidence {
            return Ok(());
        }
        let points = super::allocation::evidence::updated_points(&self.points, evidence, belts);
        self.allocator = match self.allocator_choice {
            AllocatorChoice::Exact => Allocator::exact(&points)?,
            AllocatorChoice::MonteCarlo => {
                Allocator::monte_carlo(&points, self.monte_carlo_experiments)?
            }
        };
        self.evidence = *evidence;
        Ok(())
    }

    /// One pass from a weighing to the loaded vehicle and its uncertainty.
    pub fn solve(&self, weighing: &Weighing, rng: &mut ChaCha8Rng) -> Solution {
        let payload = self.payload(weighing);
        let (allocation, alternatives) =
            self.allocator
                .allocate_near_best(&payload, rng, AMBIGUITY_MARGIN_NATS);
        let n = self.points.len();
        let masses = &allocation.masses_kg[..n];
        let (loaded, y0, var) = self.propagate(&allocation);
        let ambiguity = self.ambiguity(&allocation, &alternatives, &y0, &var);
        let cov = weighing.covariance;
        let sigma_seats = SeatMasses::from_values(self.names.clone(), &allocation.sigma_kg[..n]);
        let sigma = Sigma {
            vehicle_mass: cov[(0, 0)].sqrt(),
            payload_mass: cov[(0, 0)].sqrt(),
            cog_x: cov[(1, 1)].sqrt(),
            cog_y: cov[(2, 2)].sqrt(),
            cog_z: var[0].sqrt(),
            inertia_xx: var[1].sqrt(),
            inertia_yy: var[2].sqrt(),
            inertia_zz: var[3].sqrt(),
            seats: sigma_seats,
        };
        Solution {
            weighing: *weighing,
            loaded,
            seats: SeatMasses::from_values(self.names.clone(), masses),
            sigma,
            ambiguity,
        }
    }

    /// The loaded vehicle of `allocation`, its (z, Ixx, Iyy, Izz) and their
    /// variance within its pattern: first-order propagation of the
    /// allocation's posterior covariance through the composition (J Σ Jᵀ),
    /// plus the occupant model's own errors, independent per occupant, and
    /// a roof load's height and shape.
    fn propagate(&self, allocation: &Allocation) -> (MassProperties, Outputs, Outputs) {
        let n = self.points.len();
        let masses = &allocation.masses_kg[..n];
        let bodies = self.bodies(masses);
        let summed = ..=1 + self.fuel_slot();
        let loaded = MassProperties::combine(&bodies[summed]);
        let outputs = |p: &MassProperties| {
            Outputs::new(
                p.cog_m.z,
                p.inertia_kgm2[(0, 0)],
                p.inertia_kgm2[(1, 1)],
                p.inertia_kgm2[(2, 2)],
            )
        };
        let y0 = outputs(&loaded);
        // The summed bodies without the empty ones: an empty body adds an
        // exact zero (±0) to every sum of the composition, which leaves
        // the (z, Ixx, Iyy, Izz) of a column the same bits (they are not
        // zeros), so the columns compose only these.
        let mut live = [MassProperties::ZERO; MAX_POINTS + 1];
        let mut live_slot = [usize::MAX; MAX_POINTS + 1];
        let mut n_live = 0;
        for (j, b) in bodies[summed].iter().enumerate() {
            if *b != MassProperties::ZERO {
                live[n_live] = *b;
                live_slot[j] = n_live;
                n_live += 1;
            }
        }
        let mut jac = [Outputs::zeros(); MAX_POINTS];
        for (i, col) in jac.iter_mut().enumerate().take(n) {
            // A point with no covariance (an empty one) has a column the sum
            // below never reads (it skips zero covariances): leave it zero
            // and save the composition.
            let cov = &allocation.covariance;
            if (0..n).all(|k| cov[i][k] == 0.0 && cov[k][i] == 0.0) {
                continue;
            }
            let step = allocation.sigma_kg[i].max(0.5);
            let mut up = [0.0; MAX_POINTS];
            up[..n].copy_from_slice(masses);
            up[i] += step;
            // Only point i's body moves: the others are the same bodies,
            // so the same sum as composing `up` afresh, bit for bit.
            let body = self.point_body(&up[..n], i);
            let moved = match live_slot.get(1 + i) {
                Some(&k) if k < n_live => {
                    let kept = live[k];
                    live[k] = body;
                    let moved = MassProperties::combine(&live[..n_live]);
                    live[k] = kept;
                    moved
                }
                _ => {
                    let mut all = bodies;
                    all[1 + i] = body;
                    MassProperties::combine(&all[summed])
                }
            };
            *col = (outputs(&moved) - y0) / step;
        }
        let mut var = Outputs::zeros();
        for i in 0..n {
            for k in 0..n {
                let c = allocation.covariance[i][k];
                if c != 0.0 {
                    var += jac[i].component_mul(&jac[k]) * c;
                }
            }
        }
        let u = &self.uncertainty;
        for (i, h) in self.h_points_m.iter().enumerate() {
            let m = masses[i];
            if m <= 0.0 {
                continue;
            }
            // Where the point's body is the occupant (not a roof load, a
            // tow-ball load or the fuel taking the slot over), it is the one
            // composed.
            let taken_over = self.roof.is_some_and(|(j, _, _)| j == i)
                || self.hitch.is_some_and(|(j, _)| j == i)
                || i == self.fuel_slot();
            let occ = if taken_over {
                self.occupants.occupant(m, *h)
            } else {
                bodies[1 + i]
            };
            let dz = m * u.occupant_cog_height_sigma_m / loaded.mass_kg;
            // Moving the occupant up by σ_h changes Ixx and Iyy by about
            // 2·m·(z_occ − z)·σ_h (parallel axis), Izz not at all.
            let lever = 2.0 * m * (occ.cog_m.z - loaded.cog_m.z) * u.occupant_cog_height_sigma_m;
            let rel = u.occupant_inertia_sigma_rel;
            var[0] += dz * dz;
            var[1] += lever * lever + libm::pow(rel * occ.inertia_kgm2[(0, 0)], 2.0);
            var[2] += lever * lever + libm::pow(rel * occ.inertia_kgm2[(1, 1)], 2.0);
            var[3] += libm::pow(rel * occ.inertia_kgm2[(2, 2)], 2.0);
        }
        if let Some((i, at, sigma_h)) = self.roof {
            // What stands on the rack: its height known to sigma_h.
            let m = masses[i];
            if m > 0.0 {
                let dz = m * sigma_h / loaded.mass_kg;
                let lever = 2.0 * m * (at.z - loaded.cog_m.z) * sigma_h;
                // Its own moments: anything from a compact load (none) to
                // twice the modelled spread, uniform: 1-sigma of 1/√3 of
                // them.
                let own = |k: usize| m * self.roof_own_m2[k] / 3f64.sqrt();
                var[0] += dz * dz;
                var[1] += lever * lever + own(0) * own(0);
                var[2] += lever * lever + own(1) * own(1);
                var[3] += own(2) * own(2);
            }
        }
        (loaded, y0, var)
    }

    /// The published (z, Ixx, Iyy, Izz) are the best pattern's; what the
    /// patterns the measurement cannot tell from it add (docs/design.md,
    /// "The allocation's ambiguity"). Pattern k's posterior weight is
    /// w_k = exp(J_k − J_best)/Σ_j exp(J_j − J_best) (the best among them,
    /// J the allocation's log posterior, `log_score`); about the published
    /// y_best the mixture's variance is
    /// Σ_k w_k·(V_k + (y_k − y_best)²) (the law of total variance, about
    /// the published value rather than the mixture's mean), and the
    /// ambiguity is what it adds to the best's own V_best:
    /// max(0, Σ_k w_k·(V_k + (y_k − y_best)²) − V_best), variance.
    fn ambiguity(
        &self,
        best: &Allocation,
        alternatives: &Alternatives,
        y_best: &Outputs,
        var_best: &Outputs,
    ) -> Ambiguity {
        if alternatives.is_empty() {
            return Ambiguity::default();
        }
        let mut total_w = 1.0;
        let mut within = *var_best;
        let mut between = Outputs::zeros();
        for a in alternatives.iter() {
            let w = libm::exp(a.log_score - best.log_score);
            if !(w.is_finite() && w > 0.0) {
                continue;
            }
            let (_, y, v) = self.propagate(a);
            let d = y - y_best;
            total_w += w;
            within += v * w;
            between += d.component_mul(&d) * w;
        }
        let mixture = (within + between) / total_w;
        Ambiguity {
            variance: (mixture - var_best).map(|v| v.max(0.0)),
            between: between / total_w,
            patterns: alternatives.len(),
        }
    }

    /// The roof point, if configured: its index among the points and where
    /// its load's COG is taken to be (ISO), m.
    #[must_use]
    pub fn roof_load_cog_m(&self) -> Option<(usize, Vector3<f64>)> {
        self.roof.map(|(i, at, _)| (i, at))
    }

    /// The sprung COG height (for eqs. (1') and (2')) of a loaded vehicle.
    #[must_use]
    pub fn sprung_cog_height_m(&self, loaded: &MassProperties) -> f64 {
        moment_balance::sprung_cog_height_m(&self.geometry, loaded.mass_kg, loaded.cog_m.z)
    }
}

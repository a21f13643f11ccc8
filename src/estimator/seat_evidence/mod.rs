//! Per-seat evidence beyond eqs. (3)–(5): the boarding ledger built from
//! load steps seen while the vehicle stands, attributed through the doors
//! open during them, and the belt buckle switches (docs/seat-evidence.md).
//!
//! Owns: which points each door serves and each belt belongs to, the step
//! detector, the ledger and its life (start from a settled empty vehicle,
//! forget on a change it cannot explain), and whether every change since
//! the doors opened was observed (for the quick VALID after boarding). The
//! likelihood terms themselves are [`crate::estimator::allocation::evidence`].

pub mod ledger;
pub mod steps;

use crate::config::{Config, FUEL, FuelMode, SeatEvidenceConfig};
use crate::estimator::allocation::{
    BeltReliability, MAX_POINTS, PayloadMeasurement, PointEvidence,
};
use crate::estimator::input::Switches;
use ledger::{Attribution, Ledger, step_covariance};
use steps::{StepDetector, StepEvent, StepSettings};

/// What the estimator must do after a step event.
#[derive(Debug, Clone, PartialEq)]
pub enum Booked {
    /// Nothing to report.
    Nothing,
    /// A step was booked on these points (index, kg).
    Put(Vec<(usize, f64)>),
    /// The ledger started from the empty vehicle.
    StartedEmpty,
    /// The ledger forgot everything: a change it cannot explain.
    Forgot,
}

/// The seat evidence of one vehicle (see the module docs).
#[derive(Debug, Clone)]
pub struct SeatEvidence {
    settings: SeatEvidenceConfig,
    position_sigma_m: f64,
    /// Whether any per-door switch or belt is mapped: without, the ledger
    /// stays off and the estimates are those of eqs. (3)–(5) alone.
    enabled: bool,
    /// Per configured door: the points it serves (bit i: point i).
    door_serves: Vec<u32>,
    /// Per configured belt: its point.
    belt_point: Vec<usize>,
    /// Points a step may go to when no door says which (all but fuel).
    coverable: u32,
    /// (1, x_i, y_i) per point.
    columns: Vec<[f64; 3]>,
    /// Fuel point index and its range (kg), when fuel is estimated.
    fuel: Option<(usize, f64, f64, [f64; 2])>,
    detector: StepDetector,
    ledger: Ledger,
    /// Doors open at any time since the load last settled (bit k: door k).
    doors_seen: u32,
    doors_now: u32,
    any_open: bool,
    /// Every change since the doors opened was observed and booked.
    observed: bool,
    /// The ledger was checked against a settled payload since it was
    /// restored (a restored ledger is checked before it is used).
    checked: bool,
}

impl SeatEvidence {
    /// From the configuration: door and belt maps, point positions.
    #[must_use]
    pub fn new(config: &Config, points: &[crate::estimator::allocation::AllocationPoint]) -> Self {
        let names: Vec<&str> = points.iter().map(|p| p.name.as_str()).collect();
        let index = |name: &str| names.iter().position(|n| *n == name);
        let door_serves: Vec<u32> = config
            .can
            .vehicle_status
            .doors
            .iter()
            .map(|d| {
                d.serves
                    .iter()
                    .filter_map(|s| index(s))
                    .fold(0, |m, i| m | 1 << i)
            })
            .collect();
        let belt_point: Vec<usize> = config
            .can
            .seat_belts
            .as_ref()
            .map(|b| b.belts.iter().filter_map(|b| index(&b.seat)).collect())
            .unwrap_or_default();
        let fuel = (config.allocation.fuel.mode == FuelMode::Estimated)
            .then(|| index(FUEL))
            .flatten()
            .map(|i| {
                let [lo, hi] = config.allocation.fuel.delta_range_kg();
                (i, lo, hi, [points[i].x_m, points[i].y_m])
            });
        let coverable = (0..points.len())
            .filter(|&i| fuel.is_none_or(|(f, ..)| f != i))
            .fold(0, |m, i| m | 1 << i);
        let s = config.estimator.seat_evidence.clone();
        Self {
            enabled: !door_serves.is_empty() || !belt_point.is_empty(),
            detector: StepDetector::new(StepSettings {
                displacement_m: s.step_displacement_m,
                quiet_band_m: s.step_quiet_band_m,
                quiet_time_s: s.step_quiet_time_s,
            }),
            settings: s,
            position_sigma_m: config.estimator.occupant_position_sigma_m,
            door_serves,
            belt_point,
            coverable,
            columns: points.iter().map(|p| [1.0, p.x_m, p.y_m]).collect(),
            fuel,
            ledger: Ledger::unknown(points.len()),
            doors_seen: 0,
            doors_now: 0,
            any_open: false,
            observed: false,
            checked: true,
        }
    }

    /// Whether the ledger is in use at all.
    #[must_use]
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// The ledger (for persistence and reports).
    #[must_use]
    pub fn ledger(&self) -> &Ledger {
        &self.ledger
    }

    /// Start from a persisted ledger: it is evidence like any other, but it
    /// is checked against the first settled payload before it is used.
    pub fn restore(&mut self, ledger: Ledger) {
        if ledger.records.len() == self.columns.len() {
            self.ledger = ledger;
            self.checked = false;
        }
    }

    /// The vehicle moves, or an input was interrupted: steps cannot be
    /// followed until the load settles again, and whatever happened meanwhile
    /// was not observed.
    pub fn interrupt(&mut self) {
        self.detector.reset();
        self.observed = false;
    }

    /// The per-door switches and the "any door" flag as reported.
    pub fn doors(&mut self, doors: Switches, any_open: bool) {
        let now = (0..doors.len())
            .filter(|&k| doors.is_on(k))
            .fold(0, |m, k| m | 1 << k);
        let open = any_open || now != 0;
        if !self.any_open && open {
            // Doors open: from here on, every change must be seen.
            self.observed = self.enabled
                && self.ledger.any_known()
                && self.checked
                && self.detector.settled_m().is_some();
        }
        self.any_open = open;
        self.doors_now = now;
        self.doors_seen |= now;
    }

    /// How long the mass must be steady after doors close on observed
    /// changes, s.
    #[must_use]
    pub fn observed_hold_time_s(&self) -> f64 {
        self.settings.observed_hold_time_s
    }

    /// Whether every change since the doors last opened was observed live,
    /// booked, and has settled: the estimate needs no long re-convergence.
    #[must_use]
    pub fn observed_and_settled(&self) -> bool {
        self.observed && self.detector.settled_m().is_some()
    }

    /// Feed a raw suspension sample at standstill; `payload` weighs a set
    /// of settled compressions (the estimator's balance).
    pub fn sample(
        &mut self,
        t_s: f64,
        compression_m: [f64; 4],
        payload: impl Fn([f64; 4]) -> Option<PayloadMeasurement>,
    ) -> Booked {
        if !self.enabled {
            return Booked::Nothing;
        }
        match self.detector.sample(t_s, compression_m) {
            None => {
                if !self.detector.changing() && self.detector.settled_m().is_some() {
                    // Settled and nothing moved: doors opened and closed
                    // again without a load change say nothing about the next.
                    self.doors_seen = self.doors_now;
                }
                Booked::Nothing
            }
            Some(StepEvent::Started) => Booked::Nothing,
            Some(StepEvent::Settled { compression_m }) => {
                self.doors_seen = self.doors_now;
                let Some(p) = payload(compression_m) else {
                    return Booked::Nothing;
                };
                self.check_settled(&p)
            }
            Some(StepEvent::Step { before_m, after_m }) => {
                let (Some(before), Some(after)) = (payload(before_m), payload(after_m)) else {
                    self.observed = false;
                    return Booked::Nothing;
                };
                let booked = self.book(&before, &after);
                self.doors_seen = self.doors_now;
                booked
            }
        }
    }

    /// A first settled load: the empty vehicle starts the ledger; a payload
    /// the ledger does not add up to means it missed something.
    fn check_settled(&mut self, p: &PayloadMeasurement) -> Booked {
        if self.is_empty_vehicle(p, 0.0) {
            let var = libm::pow(self.settings.step_mass_sigma_kg, 2.0);
            self.ledger = Ledger::empty(self.columns.len(), self.coverable, var);
            self.checked = true;
            return Booked::StartedEmpty;
        }
        let (total, _) = self.ledger.total();
        if self.ledger.any_known() && !self.is_empty_vehicle(p, total) {
            self.ledger.forget();
            self.checked = true;
            return Booked::Forgot;
        }
        self.checked = true;
        Booked::Nothing
    }

    /// Whether `p`, less `booked_kg` on the seats, is only fuel (within the
    /// fuel range) to `empty_payload_kg`, in mass and in moment (a mass at
    /// the tank, not on a seat).
    fn is_empty_vehicle(&self, p: &PayloadMeasurement, booked_kg: f64) -> bool {
        let tol = self.settings.empty_payload_kg;
        let rest = p.mass_kg - booked_kg;
        let (fuel_kg, tank) = match self.fuel {
            Some((_, lo, hi, at)) => (rest.clamp(lo, hi), at),
            None => (0.0, [0.0, 0.0]),
        };
        if (rest - fuel_kg).abs() > tol {
            return false;
        }
        if booked_kg != 0.0 {
            // The ledger's own moments are not checked here: its total is.
            return true;
        }
        let mx = p.moment_x_kgm - fuel_kg * tank[0];
        let my = p.moment_y_kgm - fuel_kg * tank[1];
        // A tolerance-sized mass half a metre away from the tank.
        libm::hypot(mx, my) <= 0.5 * tol.max(1.0) + fuel_kg.abs() * 0.1
    }

    fn book(&mut self, before: &PayloadMeasurement, after: &PayloadMeasurement) -> Booked {
        let step = PayloadMeasurement {
            mass_kg: after.mass_kg - before.mass_kg,
            moment_x_kgm: after.moment_x_kgm - before.moment_x_kgm,
            moment_y_kgm: after.moment_y_kgm - before.moment_y_kgm,
            covariance: nalgebra::Matrix3::zeros(),
        };
        if !self.ledger.any_known() {
            // Nothing to add to; an empty vehicle may start it.
            return self.check_settled(after);
        }
        let candidates = if self.door_serves.is_empty() {
            self.coverable
        } else {
            (0..self.door_serves.len())
                .filter(|&k| self.doors_seen >> k & 1 == 1)
                .fold(0, |m, k| m | self.door_serves[k])
        };
        let min_kg = self.settings.step_min_kg;
        if step.mass_kg.abs() < min_kg {
            // A shift inside the car: harmless unless a step's worth of mass
            // moved half a metre (someone changed seats with the doors shut).
            let moved = libm::hypot(step.moment_x_kgm, step.moment_y_kgm);
            if moved > 0.5 * min_kg {
                return self.forget();
            }
            return Booked::Nothing;
        }
        if candidates == 0 {
            // A load change with every door shut: who, and where, is unknown.
            return self.forget();
        }
        let cov = step_covariance(
            &step,
            self.settings.step_mass_sigma_kg,
            self.settings.step_mass_sigma_rel,
            self.position_sigma_m,
        );
        match self
            .ledger
            .book(&step, &cov, candidates, &self.columns, min_kg)
        {
            Attribution::Put(put) => {
                if self.is_empty_vehicle(after, 0.0) {
                    // Everyone left: start clean rather than carry rounding.
                    let var = libm::pow(self.settings.step_mass_sigma_kg, 2.0);
                    self.ledger = Ledger::empty(self.columns.len(), self.coverable, var);
                }
                Booked::Put(put)
            }
            Attribution::Ignored => Booked::Nothing,
            Attribution::Unexplained => self.forget(),
        }
    }

    fn forget(&mut self) -> Booked {
        self.ledger.forget();
        self.observed = false;
        Booked::Forgot
    }

    /// The evidence per point for the allocators: the ledger's records (once
    /// checked) and, when `belts` is fresh, the belt switches.
    #[must_use]
    pub fn point_evidence(&self, belts: Option<Switches>) -> [PointEvidence; MAX_POINTS] {
        let mut out = [PointEvidence::default(); MAX_POINTS];
        if !self.enabled {
            return out;
        }
        if self.checked {
            for (o, r) in out.iter_mut().zip(&self.ledger.records) {
                o.mass = r.map(|r| (r.mass_kg, r.var_kg2));
            }
        }
        if let Some(b) = belts {
            for (k, &i) in self.belt_point.iter().enumerate() {
                if k < b.len() && i < MAX_POINTS {
                    out[i].belt = Some(b.is_on(k));
                }
            }
        }
        out
    }

    /// The belts' reliability.
    #[must_use]
    pub fn belt_reliability(&self) -> BeltReliability {
        BeltReliability {
            buckled_empty: self.settings.belt_buckled_empty_probability,
            unbuckled_occupied: self.settings.belt_unbuckled_occupied_probability,
        }
    }
}

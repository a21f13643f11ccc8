//! The estimator core (paper section 3, docs/design.md section 3) as a pure,
//! deterministic state machine.
//!
//! Owns: filtering of the inputs, the feedback of the COG height, load-change
//! detection, and input supervision by time, whose events drive the estimate
//! state ([`state`]). The physics of one pass is [`vehicle_model`]; the
//! numbers published are [`estimate`].
//!
//! Driving it (sans-IO, in the manner of quinn-proto): feed timestamped samples
//! with [`Estimator::handle_sample`], report message validity with
//! [`Estimator::set_input_valid`], and call [`Estimator::update`] every
//! `estimator.update_period_s` of input time to get an [`Estimate`]. Time is
//! seconds on the input's time base and must not run backwards; nothing here
//! reads a clock, and the Monte Carlo generator is the caller's, passed in at
//! construction, so the same inputs give the same estimates to the bit.
//!
//! Known shortcuts: the body's sinking under load is not applied to the COG
//! height (the K&C reference data are at their own ride height), and roll and
//! pitch centres are taken at ground level, as for the reference vehicle.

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

pub mod allocation;
pub mod calibration;
pub mod corner_force;
pub mod corners;
pub mod estimate;
pub mod height;
pub mod height_fusion;
pub mod input;
pub mod limits;
pub mod lowpass;
pub mod luggage;
pub mod mass_properties;
pub mod moment_balance;
pub mod normal;
pub mod occupant;
pub mod params;
pub mod roll_observer;
pub mod seat_evidence;
pub mod state;
pub mod vehicle_model;

use corners::Corners;
use estimate::{Estimate, EstimateState, SeatMasses, Sigma, StateReason};
use height_fusion::HeightEvidence;
use input::{InputRole, PerInput, Sample, Switches, VehicleStatus};
use limits::{Implausible, Limits};
use lowpass::LowPass;
use params::{Params, StateConfig};
use rand_chacha::ChaCha8Rng;
use roll_observer::{RollObservation, RollObserver, RollObserverSettings, RollSample};
use seat_evidence::SeatEvidence;
use seat_evidence::ledger::Ledger;
use state::{Convergence, Event, Observations, Outcome};
use vehicle_model::{ModelError, Solution, VehicleModel};

/// Standard gravity, m/s² (the nominal specific force at rest, and the
/// fallback when the accelerometer is missing).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// Cutoff of the fast filter that watches for load changes, Hz. Fast enough to
/// see a passenger leave within a second, slow enough to ignore body bounce
/// at standstill.
const LOAD_CHANGE_CUTOFF_HZ: f64 = 1.0;

/// Below this speed a load may change (people get in and out), m/s.
const STANDSTILL_SPEED_MPS: f64 = 1.0;

/// Below this speed the vehicle is parked for the accelerometer calibration, m/s.
const PARKED_SPEED_MPS: f64 = 0.05;

/// Time constant of the accelerometer's gravity calibration while parked, s.
const GRAVITY_CALIBRATION_TAU_S: f64 = 2.0;

/// The estimator cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum EstimatorError {
    /// The vehicle model rejected the configuration.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A filter cannot be designed for the configured cycle time.
    #[error("filter: {0}")]
    Filter(#[from] lowpass::DesignError),
}

/// The online estimator.
#[derive(Debug, Clone)]
pub struct Estimator {
    model: VehicleModel,
    settings: StateConfig,
    limits: Limits,
    /// Nominal cycle time of each configured input, s.
    cycle_s: PerInput<Option<f64>>,
    rng: ChaCha8Rng,
    suspension: LowPass<4>,
    suspension_fast: LowPass<4>,
    acceleration: LowPass<3>,
    acceleration_fast: LowPass<3>,
    last_seen_s: PerInput<Option<f64>>,
    /// When each input last fed its filters (a frame that passed its checks).
    last_fed_s: PerInput<Option<f64>>,
    /// An input's frames were interrupted (invalid frames, a link lost)
    /// since it last fed its filters.
    interrupted: PerInput<bool>,
    input_valid: PerInput<bool>,
    /// Inputs whose E2E state machine is INVALID.
    e2e_failed: PerInput<bool>,
    secoc_failed: PerInput<bool>,
    speed_mps: Option<f64>,
    door_open: bool,
    doors: Switches,
    seat_belts: Option<Switches>,
    sprung_cog_height_m: f64,
    sprung_cog_height_sigma_m: f64,
    last: Option<Solution>,
    restored: Option<Estimate>,
    /// The estimate state's facts: settling, restarts, steadiness.
    convergence: Convergence,
    load_step_since_s: Option<f64>,
    parked_since_s: Option<f64>,
    last_update_s: Option<f64>,
    /// Learned offset of the accelerometer's vertical axis, m/s².
    vertical_bias_mps2: f64,
    /// Per-seat evidence: the boarding ledger and the belts.
    seat_evidence: SeatEvidence,
    /// The fuel tank's configuration (the gauge's range and scale).
    fuel: params::FuelConfig,
    /// The last plausible fuel gauge reading, L (`None` before one, or
    /// after one out of range).
    fuel_level_l: Option<f64>,
    /// Fuel gauge readings refused as out of range.
    pub fuel_level_rejected: u64,
    /// Where an unexplained mass may sit ([`height`]).
    height_span: height::HeightSpan,
    /// Where a roof rack's load may stand, where a rack is configured.
    roof_span: Option<height::HeightSpan>,
    /// Convergence restarts after load changes and closed doors.
    pub load_changes: u64,
    /// Load steps the ledger booked.
    pub ledger_steps: u64,
    /// The COG height from the body's roll, fitted since the last load
    /// change (`load_changes` when it started).
    roll_observer: RollObserver,
    roll_observer_load_changes: u64,
    /// The published height's steadiness over the hold window.
    height_steadiness: height::HeightSteadiness,
}

impl Estimator {
    /// An estimator for `config`, drawing Monte Carlo samples from `rng`.
    pub fn new(config: &Params, rng: ChaCha8Rng) -> Result<Self, EstimatorError> {
        let model = VehicleModel::from_params(config)?;
        let fc = config.estimator.filter_cutoff_hz;
        let cycle_s = PerInput::from_fn(|role| config.inputs.input(role).map(|i| i.cycle_s));
        // The filtered inputs are required roles: their cycle times exist.
        let cycle = |role| cycle_s[role].unwrap_or(0.01);
        let h0 = model.sprung_cog_height_m(model.empty());
        let e = model.empty().cog_m;
        let seat_evidence = SeatEvidence::new(config, model.allocation_points(), [e.x, e.y]);
        Ok(Self {
            settings: config.estimator.state.clone(),
            limits: Limits::of(config),
            cycle_s,
            rng,
            suspension: LowPass::new(fc, cycle(InputRole::Suspension))?,
            suspension_fast: LowPass::new(LOAD_CHANGE_CUTOFF_HZ, cycle(InputRole::Suspension))?,
            acceleration: LowPass::new(fc, cycle(InputRole::Acceleration))?,
            acceleration_fast: LowPass::new(LOAD_CHANGE_CUTOFF_HZ, cycle(InputRole::Acceleration))?,
            last_seen_s: PerInput::default(),
            last_fed_s: PerInput::default(),
            interrupted: PerInput::default(),
            input_valid: PerInput::from_fn(|_| true),
            e2e_failed: PerInput::from_fn(|_| false),
            secoc_failed: PerInput::from_fn(|_| false),
            speed_mps: None,
            door_open: false,
            doors: Switches::default(),
            seat_belts: None,
            sprung_cog_height_m: h0,
            sprung_cog_height_sigma_m: 0.02,
            last: None,
            restored: None,
            convergence: Convergence::new(&config.estimator.state),
            load_step_since_s: None,
            parked_since_s: None,
            last_update_s: None,
            vertical_bias_mps2: 0.0,
            seat_evidence,
            fuel: config.allocation.fuel.clone(),
            fuel_level_l: None,
            fuel_level_rejected: 0,
            height_span: height::HeightSpan {
                floor_m: config.allocation.luggage.floor_center_m.0[2],
                // Above the roof, or above a configured rack's top.
                top_m: config
                    .allocation
                    .roof
                    .as_ref()
                    .map_or(config.vehicle.interior_height_m, |r| r.top_height_m)
                    .max(config.vehicle.interior_height_m)
                    + height::ABOVE_ROOF_M,
            },
            roof_span: config.allocation.roof.as_ref().map(|r| height::HeightSpan {
                floor_m: r.top_height_m,
                top_m: r.top_height_m + height::ABOVE_ROOF_M,
            }),
            load_changes: 0,
            ledger_steps: 0,
            roll_observer: RollObserver::new(RollObserverSettings::from_params(config)),
            roll_observer_load_changes: 0,
            height_steadiness: height::HeightSteadiness::new(config.estimator.state.hold_time_s),
            model,
        })
    }

    /// The vehicle model behind the estimator.
    #[must_use]
    pub fn model(&self) -> &VehicleModel {
        &self.model
    }

    /// The roll observer's sprung COG height since the last load change,
    /// once the drive has cornered enough ([`roll_observer`]).
    #[must_use]
    pub fn roll_observation(&self) -> Option<RollObservation> {
        self.roll_observer.observation()
    }

    /// The roll observer itself (its fit, for `calibrate`).
    #[must_use]
    pub fn roll_observer(&self) -> &RollObserver {
        &self.roll_observer
    }

    /// Feed one input sample taken at `t_s`.
    pub fn handle_sample(&mut self, t_s: f64, sample: Sample) {
        let role = sample.role();
        let resumed = self.resumes(role, t_s);
        self.last_seen_s[role] = Some(t_s);
        self.last_fed_s[role] = Some(t_s);
        self.interrupted[role] = false;
        match sample {
            Sample::Suspension { compression_m } => {
                self.convergence.handle(Event::Suspension { t_s });
                if resumed {
                    // Only what arrives from now on counts: the filters
                    // start at this sample, as at a cold start.
                    self.suspension.reset(t_s, compression_m);
                    self.suspension_fast.reset(t_s, compression_m);
                    self.resume(t_s);
                } else {
                    self.suspension.update(t_s, compression_m);
                    self.suspension_fast.update(t_s, compression_m);
                }
                self.watch_for_load_change(t_s);
                self.watch_for_steps(t_s, compression_m.into(), resumed);
            }
            Sample::Acceleration {
                specific_force_mps2,
            } => {
                if resumed {
                    self.acceleration.reset(t_s, specific_force_mps2);
                    self.acceleration_fast.reset(t_s, specific_force_mps2);
                    self.resume(t_s);
                } else {
                    self.acceleration.update(t_s, specific_force_mps2);
                    self.acceleration_fast.update(t_s, specific_force_mps2);
                }
            }
            Sample::VehicleStatus(VehicleStatus {
                speed_mps,
                door_open,
                doors,
                fuel_level_l,
                roof_rack_fitted,
                trailer_connected,
            }) => {
                if !speed_mps.is_finite() {
                    return;
                }
                self.seat_evidence
                    .carriers(roof_rack_fitted, trailer_connected);
                if let Some(level_l) = fuel_level_l {
                    self.fuel_gauge(level_l);
                }
                self.speed_mps = Some(speed_mps);
                if speed_mps.abs() < PARKED_SPEED_MPS && !door_open {
                    self.parked_since_s.get_or_insert(t_s);
                } else {
                    self.parked_since_s = None;
                }
                self.seat_evidence.doors(doors, door_open);
                if self.door_open && !door_open {
                    // Doors closed: whatever changed, changed; converge afresh.
                    let observed = self.seat_evidence.observed();
                    self.restart(t_s, StateReason::DoorOpen);
                    if observed {
                        // Each change was seen and booked: once the last has
                        // settled, the fast filters hold the new load
                        // (docs/seat-evidence.md 4).
                        let hold = self.seat_evidence.observed_hold_time_s();
                        self.convergence
                            .handle(Event::ObservedChanges { from_s: t_s + hold });
                    }
                }
                self.door_open = door_open;
                self.doors = doors;
            }
            Sample::SeatBelts(belts) => self.seat_belts = Some(belts),
        }
    }

    /// A fuel gauge reading: within the tank it measures the fuel (the
    /// model's fuel change and the ledger's empty test); out of range it
    /// is refused, counted, and the configured fuel mode stands until a
    /// plausible reading comes.
    fn fuel_gauge(&mut self, level_l: f64) {
        if self.fuel.gauge_plausible(level_l) {
            let level_l = level_l.clamp(0.0, self.fuel.capacity_l);
            self.fuel_level_l = Some(level_l);
            let kg = self.fuel.delta_at_level_kg(level_l);
            self.model.set_fuel_gauge_kg(kg);
            self.seat_evidence.set_fuel_gauge_kg(Some(kg));
        } else {
            self.fuel_level_rejected += 1;
            self.fuel_level_l = None;
            self.seat_evidence.set_fuel_gauge_kg(None);
        }
    }

    /// The fuel gauge's last plausible reading while `VEH_Status` is fresh,
    /// L.
    #[must_use]
    pub fn fuel_level_l(&self, now_s: f64) -> Option<f64> {
        self.fuel_level_l
            .filter(|_| !self.stale(InputRole::VehicleStatus, now_s))
    }

    /// Mass the boarding ledger could not place, kg ([`height`]).
    #[must_use]
    pub fn unexplained_kg(&self) -> f64 {
        self.seat_evidence.unexplained_kg()
    }

    /// The configured per-door switches as last reported (open = on).
    #[must_use]
    pub fn door_switches(&self) -> Switches {
        self.doors
    }

    /// The configured belt buckle switches as last reported, if any came.
    #[must_use]
    pub fn seat_belts(&self) -> Option<Switches> {
        self.seat_belts
    }

    /// Start from a persisted estimate (the last good one of a previous run):
    /// it is published, CONVERGING, until the filters have settled, and its COG
    /// height seeds the feedback of eqs. (1) and (2).
    ///
    /// # Errors
    /// The estimate breaks the configuration's limits ([`Limits::restorable`]);
    /// it is not used.
    pub fn restore(&mut self, estimate: &Estimate) -> Result<(), Implausible> {
        self.limits.restorable(estimate)?;
        if estimate.vehicle_mass_kg <= self.model.geometry().unsprung_mass_kg() {
            // No sprung mass to seed the COG height with (a payload range
            // reaching below the unsprung masses lets it through).
            return Err(Implausible::Payload {
                mass_kg: estimate.vehicle_mass_kg,
                payload_kg: estimate.payload_mass_kg,
                min_kg: self.settings.payload_min_kg,
                max_kg: self.settings.payload_max_kg,
            });
        }
        // An estimate of other allocation points (the configuration's seats
        // changed since it was saved) says nothing about these.
        if estimate.seats.names() != self.model.point_names() {
            return Err(Implausible::Seats);
        }
        self.sprung_cog_height_m = moment_balance::sprung_cog_height_m(
            self.model.geometry(),
            estimate.vehicle_mass_kg,
            estimate.cog_z_m,
        );
        self.restored = Some(estimate.clone());
        Ok(())
    }

    /// Mark an input's frames valid or not (alive counter, length checks done
    /// by the caller). An invalid input degrades the estimate until valid again.
    pub fn set_input_valid(&mut self, input: InputRole, valid: bool) {
        self.input_valid[input] = valid;
    }

    /// An input message's E2E state machine went INVALID (`failed`) or
    /// VALID again at `t_s`: while any is INVALID the estimate is DEGRADED
    /// (`e2e_failed`); the message's frames arrive (it is not stale) but
    /// are not used, so its next sample restarts convergence as after a gap.
    pub fn set_e2e_failed(&mut self, t_s: f64, input: InputRole, failed: bool) {
        if failed {
            self.last_seen_s[input] = Some(t_s);
            self.interrupted[input] = true;
        }
        self.e2e_failed[input] = failed;
    }

    /// An input message's SecOC verification keeps failing (`failed`) or
    /// has recovered: while any fails the estimate is DEGRADED
    /// (`secoc_failed`). Its verified frames are still used: they are
    /// authentic and fresh.
    pub fn set_secoc_failed(&mut self, input: InputRole, failed: bool) {
        self.secoc_failed[input] = failed;
    }

    /// Whether `input`'s frames pass their own checks (alive counter,
    /// length): false from a frame that fails until one passes.
    #[must_use]
    pub fn input_valid(&self, input: InputRole) -> bool {
        self.input_valid[input]
    }

    /// Whether `input`'s E2E state machine is INVALID
    /// ([`Self::set_e2e_failed`]).
    #[must_use]
    pub fn e2e_failed(&self, input: InputRole) -> bool {
        self.e2e_failed[input]
    }

    /// Whether `input`'s SecOC verification keeps failing
    /// ([`Self::set_secoc_failed`]).
    #[must_use]
    pub fn secoc_failed(&self, input: InputRole) -> bool {
        self.secoc_failed[input]
    }

    /// A frame of `input` arrived at `t_s` but failed its checks (an alive
    /// counter that did not advance): the message is present, so it is not
    /// stale, but it is invalid, and its values are not used, until a frame
    /// passes again. Reported as `*Invalid` rather than, a few cycles later,
    /// `*Stale`.
    pub fn handle_invalid_frame(&mut self, t_s: f64, input: InputRole) {
        self.last_seen_s[input] = Some(t_s);
        self.input_valid[input] = false;
        self.interrupted[input] = true;
    }

    /// The inputs' frames may have been lost (a link went down or away):
    /// the next sample of each filtered input restarts its convergence, as
    /// after a gap ([`Estimator::handle_sample`]).
    pub fn interrupt(&mut self) {
        self.interrupted = PerInput::from_fn(|_| true);
        self.seat_evidence.interrupt();
    }

    /// The boarding ledger, when seat evidence is configured (for the state
    /// file).
    #[must_use]
    pub fn ledger(&self) -> Option<&Ledger> {
        self.seat_evidence
            .enabled()
            .then(|| self.seat_evidence.ledger())
    }

    /// Start from a persisted ledger (docs/seat-evidence.md 3): used once the
    /// first settled load agrees with it; a ledger of other allocation
    /// points is ignored.
    pub fn restore_ledger(&mut self, ledger: Ledger) {
        self.seat_evidence.restore(ledger);
    }

    /// Feed the step detector while parked; anything else interrupts it.
    fn watch_for_steps(&mut self, t_s: f64, compression_m: Corners<f64>, resumed: bool) {
        let parked = self.speed_mps.is_some_and(|v| v.abs() < PARKED_SPEED_MPS);
        if self.speed_mps.is_some() && !parked {
            self.seat_evidence.vehicle_moved();
        }
        if !parked || resumed {
            self.seat_evidence.interrupt();
            if !parked {
                return;
            }
        }
        let model = &self.model;
        let accel = self.acceleration_fast.output();
        let (h, h_sigma) = (self.sprung_cog_height_m, self.sprung_cog_height_sigma_m);
        let booked = self.seat_evidence.sample(t_s, compression_m, |c| {
            // Parked and settled, the accelerometer feels gravity alone: its
            // vertical bias is |f| − g now, not only once the slow gravity
            // calibration has run (a load weighed in the first seconds, as
            // from the wake, needs it: 0.05 m/s² is 9 kg on this car).
            let mut f = accel?;
            let norm = f.iter().map(|v| v * v).sum::<f64>().sqrt();
            f[2] -= norm - STANDARD_GRAVITY_MPS2;
            let (w, _) = model.weigh(c, Corners::splat(0.0), f, h, h_sigma).ok()?;
            Some(model.payload(&w))
        });
        if let seat_evidence::Booked::Put(_) = booked {
            self.ledger_steps += 1;
        }
    }

    /// Whether a sample of `role` at `t_s` resumes a filtered input after
    /// an interruption (docs/design.md 3.8): its frames were invalid or a
    /// link was lost since it last fed the filters, or it has not fed them
    /// for longer than it takes to go stale (including an accelerometer
    /// that first arrives that long after the suspension). The first
    /// suspension sample is a cold start, not a resumption.
    fn resumes(&self, role: InputRole, t_s: f64) -> bool {
        if !matches!(role, InputRole::Suspension | InputRole::Acceleration) {
            return false;
        }
        let Some(since) = self.last_fed_s[role].or(self.convergence.first_suspension_s()) else {
            return false;
        };
        let limit = self.cycle_s[role].map_or(0.0, |c| self.settings.timeout_cycles * c);
        (self.interrupted[role] && self.last_fed_s[role].is_some()) || t_s - since > limit
    }

    /// Restart convergence on fresh inputs: nothing is VALID until the mass
    /// has been steady, on samples from `t_s` on, by the cold start's rule
    /// (`settle_time_s + hold_time_s` at least).
    fn resume(&mut self, t_s: f64) {
        self.convergence.handle(Event::Resume { t_s });
        self.load_step_since_s = None;
    }

    /// A load change is a lasting step of the fast mean compression away from
    /// the slow one while the vehicle stands (docs/design.md 3.8): restart the slow
    /// filters from the fast ones rather than wait out the 0.3 Hz filter.
    fn watch_for_load_change(&mut self, t_s: f64) {
        let standing = self
            .speed_mps
            .is_none_or(|v| v.abs() < STANDSTILL_SPEED_MPS);
        let (Some(slow), Some(fast)) = (self.suspension.output(), self.suspension_fast.output())
        else {
            return;
        };
        let step = fast.iter().sum::<f64>() / 4.0 - slow.iter().sum::<f64>() / 4.0;
        if !standing || self.door_open || step.abs() < self.settings.load_change_displacement_m {
            self.load_step_since_s = None;
            return;
        }
        let since = *self.load_step_since_s.get_or_insert(t_s);
        if t_s - since >= self.settings.load_change_time_s {
            self.restart(t_s, StateReason::LoadChange);
        }
    }

    fn restart(&mut self, t_s: f64, reason: StateReason) {
        if let Some(fast) = self.suspension_fast.output() {
            self.suspension.reset(t_s, fast);
        }
        if let Some(fast) = self.acceleration_fast.output() {
            self.acceleration.reset(t_s, fast);
        }
        self.convergence.handle(Event::Restart { t_s, reason });
        self.load_step_since_s = None;
        self.load_changes += 1;
    }

    fn stale(&self, input: InputRole, now_s: f64) -> bool {
        let Some(cycle_s) = self.cycle_s[input] else {
            return true;
        };
        let limit = self.settings.timeout_cycles * cycle_s;
        self.last_seen_s[input].is_none_or(|t| now_s - t > limit)
    }

    /// Recompute the estimate at `now_s` (call every update period).
    pub fn update(&mut self, now_s: f64) -> Estimate {
        let Some(compression) = self.suspension.output() else {
            return self.publish(now_s, Outcome::NoSuspension);
        };
        let accel_ok =
            self.acceleration.is_started() && !self.stale(InputRole::Acceleration, now_s);
        let mut specific_force = match self.acceleration.output() {
            Some(f) if accel_ok => f,
            _ => [0.0, 0.0, STANDARD_GRAVITY_MPS2],
        };
        if accel_ok {
            self.calibrate_gravity(now_s, specific_force);
            // m = ΣF/f_z makes the mass as sensitive to a vertical bias as to
            // the springs: 0.05 m/s² is 0.5 % of the mass.
            specific_force[2] -= self.vertical_bias_mps2;
        }
        self.last_update_s = Some(now_s);
        let mut degraded = None;
        if self.stale(InputRole::Suspension, now_s) {
            degraded = Some(StateReason::SuspensionStale);
        } else if self.e2e_failed.iter().any(|(_, &f)| f) {
            degraded = Some(StateReason::E2eFailed);
        } else if self.secoc_failed.iter().any(|(_, &f)| f) {
            degraded = Some(StateReason::SecOcFailed);
        } else if !self.input_valid[InputRole::Suspension] {
            degraded = Some(StateReason::SuspensionInvalid);
        } else if !accel_ok {
            degraded = Some(StateReason::AccelerationStale);
        } else if !self.input_valid[InputRole::Acceleration] {
            degraded = Some(StateReason::AccelerationInvalid);
        }
        if degraded.is_none() {
            degraded = self.limits.specific_force(specific_force);
        }

        // A stale suspension holds the last estimate: new numbers would come
        // from a frozen filter.
        if degraded != Some(StateReason::SuspensionStale) {
            let belts = self
                .seat_belts
                .filter(|_| !self.stale(InputRole::SeatBelts, now_s));
            // A stale gauge says nothing about a refuelling meanwhile: the
            // ledger's empty test falls back to the tank's range (the
            // model keeps the last reading: fuel changes slowly).
            let gauge_kg = self
                .fuel_level_l(now_s)
                .map(|l| self.fuel.delta_at_level_kg(l));
            self.seat_evidence.set_fuel_gauge_kg(gauge_kg);
            if gauge_kg.is_none()
                && let Some(fuel_kg) = self.seat_evidence.measured_fuel_kg()
            {
                self.model.set_measured_fuel_kg(fuel_kg);
            }
            let mut evidence = self.seat_evidence.point_evidence(belts);
            if let (Some(kg), Some(i)) = (
                gauge_kg,
                self.model
                    .point_names()
                    .index_of_kind(allocation::PointKind::Fuel),
            ) && let Some(e) = evidence.get_mut(i)
            {
                // The fuel point's mass is the gauge's (eq. 5's prior times
                // the reading's likelihood).
                let sigma = self.fuel.gauge_sigma_l * self.fuel.density_kg_per_l;
                e.mass = Some((kg, sigma * sigma));
            }
            // Priors that passed the configuration's checks stay valid when
            // multiplied by evidence; were they not, the old allocator stays.
            let _ = self
                .model
                .set_evidence(&evidence, &self.seat_evidence.belt_reliability());
            let compression_rate = self
                .suspension
                .rate()
                .map_or(Corners::splat(0.0), Corners::from);
            match self.model.weigh(
                compression.into(),
                compression_rate,
                specific_force,
                self.sprung_cog_height_m,
                self.sprung_cog_height_sigma_m,
            ) {
                Ok((weighing, outside)) => {
                    if outside && degraded.is_none() {
                        degraded = Some(StateReason::DisplacementOutOfRange);
                    }
                    let solution = self.model.solve(&weighing, &mut self.rng);
                    if !solution_is_finite(&solution) {
                        return self.publish(now_s, Outcome::NotFinite);
                    }
                    self.observe_roll(
                        now_s,
                        compression.into(),
                        compression_rate,
                        specific_force,
                        &solution,
                    );
                    self.feed_back(&solution);
                    self.convergence.handle(Event::Mass {
                        t_s: now_s,
                        mass_kg: solution.weighing.mass_kg,
                    });
                    self.last = Some(solution);
                }
                Err(_) => degraded = degraded.or(Some(StateReason::BalanceFailed)),
            }
        }
        if let Some(s) = &self.last
            && degraded.is_none()
        {
            // The published COG: horizontal as weighed, height as composed.
            let cog = [-s.weighing.cog_x_m, s.weighing.cog_y_m, s.loaded.cog_m.z];
            degraded = self
                .limits
                .payload(s.weighing.mass_kg)
                .or_else(|| self.limits.cog(cog))
                .or_else(|| {
                    // The payload the points share: less the fuel the
                    // model takes as known (the gauge's, or the configured
                    // level), which is on no point (a refuelled tank is not
                    // an implausible payload).
                    let payload_kg = self.model.payload(&s.weighing).mass_kg;
                    Limits::allocation_of(payload_kg, &s.seats, &s.sigma)
                });
        }

        self.publish(now_s, Outcome::Estimated { degraded })
    }

    /// Parked, the accelerometer feels gravity alone, so |f| must be g: its
    /// excess is the bias along the (near-vertical) specific force, learned
    /// with a first-order filter and removed from f_z. Horizontal biases are
    /// not observable from a parked car (they look like a slope) and stay.
    fn calibrate_gravity(&mut self, now_s: f64, f: [f64; 3]) {
        let settled = self.settings.settle_time_s;
        // Parked with the doors shut, or with a door open but the load
        // settled (boarding pauses: the body is still, g is g).
        let parked = self.parked_since_s.is_some_and(|t| now_s - t >= settled)
            || self.seat_evidence.settled_for_s(now_s) >= settled;
        let restarting = self
            .convergence
            .restarted_s()
            .is_some_and(|t| now_s - t < settled);
        let Some(last) = self.last_update_s else {
            return;
        };
        let settling = self
            .convergence
            .first_suspension_s()
            .is_none_or(|t| now_s - t < settled);
        if !parked || restarting || settling {
            return;
        }
        let norm = f.iter().map(|v| v * v).sum::<f64>().sqrt();
        let alpha = ((now_s - last) / GRAVITY_CALIBRATION_TAU_S).clamp(0.0, 1.0);
        self.vertical_bias_mps2 += alpha * (norm - STANDARD_GRAVITY_MPS2 - self.vertical_bias_mps2);
    }

    /// One update of the roll observer with the filtered inputs the balance
    /// weighed; a load change or an open door starts its fit again.
    fn observe_roll(
        &mut self,
        now_s: f64,
        compression: Corners<f64>,
        compression_rate: Corners<f64>,
        specific_force: [f64; 3],
        s: &Solution,
    ) {
        if self.door_open || self.load_changes != self.roll_observer_load_changes {
            self.roll_observer_load_changes = self.load_changes;
            self.roll_observer.reset();
        }
        let forces = self.model.corner_forces_n(compression, compression_rate);
        let sprung_kg = s.weighing.mass_kg - self.model.geometry().unsprung_mass_kg();
        let g = self.model.geometry();
        // The sprung COG x from the whole vehicle's (unsprung at the axles).
        let x_behind =
            -(s.weighing.mass_kg * s.weighing.cog_x_m - g.unsprung_first_moment().x) / sprung_kg;
        self.roll_observer.observe(&RollSample {
            t_s: now_s,
            corner_force_n: [forces.fl, forces.fr, forces.rl, forces.rr],
            compression_rate_mps: [
                compression_rate.fl,
                compression_rate.fr,
                compression_rate.rl,
                compression_rate.rr,
            ],
            specific_force_mps2: specific_force,
            sprung_mass_kg: sprung_kg,
            sprung_cog_x_behind_m: x_behind,
            speed_mps: self.speed_mps,
            door_open: self.door_open,
        });
    }

    /// On a car whose empty roll gain is calibrated, the published COG
    /// height is the inverse-variance combination of the seat model's and
    /// the roll observer's, and the moments those of the loaded vehicle with
    /// the unexplained payload (what the ledger did not book through a door)
    /// moved to the height that reconciles them ([`height_fusion`]). An
    /// uncalibrated observer's sigma (the K&C stiffness's) is too wide to
    /// move the seat model's height, so it is left out and the estimates of
    /// such cars keep their bits.
    fn fuse_roll_height(&self, e: &mut Estimate, s: &Solution, observed: HeightEvidence) {
        let payload = s.loaded.minus(self.model.empty());
        let booked: f64 = self
            .ledger()
            .map_or(0.0, |l| l.records.iter().flatten().map(|r| r.mass_kg).sum());
        let unexplained = (payload.mass_kg - booked).clamp(0.0, payload.mass_kg.max(0.0));
        // The seat model's height with its sigma as published: widened
        // for an unexplained load already ([`height::height_verdict`]).
        let (seat, movable_kg) = height_fusion::reconciled_seat_model(
            e.cog_z_m,
            e.sigma.cog_z,
            observed,
            unexplained,
            payload.mass_kg,
        );
        // A roof load's height is the rack's prior, not a measurement: the
        // observer may move it even where the ledger booked every kilogram.
        let roof = self.model.roof_load_cog_m().and_then(|(i, at)| {
            let kg = s.seats.values().get(i).copied().unwrap_or(0.0);
            (kg > 0.0).then_some((kg, at))
        });
        let (movable_kg, placed_at, rigid) = match roof {
            Some((kg, at)) if movable_kg < kg => (kg, at, true),
            _ => (movable_kg, payload.cog_m, false),
        };
        if movable_kg <= 0.0 {
            // No mass the evidence could move: the combined height could
            // not be published, nor its sigma; the seat model's stand.
            return;
        }
        let c = height_fusion::combine(seat, &[observed]);
        // The rack carries its load whole: the booked roof load moves
        // rigidly, not part of it to the end of the height range.
        let at = |z: f64| {
            if rigid {
                let r = height_fusion::reconcile(&s.loaded, movable_kg, placed_at, z);
                (r, nalgebra::Vector3::zeros())
            } else {
                height_fusion::reconcile_with_spread(&s.loaded, movable_kg, placed_at, z)
            }
        };
        let (r, shape) = at(c.cog_z_m);
        // The height's own sigma moves the moments too.
        let ((hi, _), (lo, _)) = (at(c.cog_z_m + c.sigma_m), at(c.cog_z_m - c.sigma_m));
        let spread = |k: usize| {
            let height = (hi.inertia_kgm2[(k, k)] - lo.inertia_kgm2[(k, k)]).abs() / 2.0;
            libm::hypot(height, shape[k])
        };
        e.cog_z_m = r.cog_m.z;
        e.sigma.cog_z = c.sigma_m;
        e.inertia_xx_kgm2 = r.inertia_kgm2[(0, 0)];
        e.inertia_yy_kgm2 = r.inertia_kgm2[(1, 1)];
        e.inertia_zz_kgm2 = r.inertia_kgm2[(2, 2)];
        e.sigma.inertia_xx = libm::hypot(e.sigma.inertia_xx, spread(0));
        e.sigma.inertia_yy = libm::hypot(e.sigma.inertia_yy, spread(1));
        e.sigma.inertia_zz = libm::hypot(e.sigma.inertia_zz, spread(2));
    }

    /// Eq. (1), (2): the COG height in the balance is the previous estimate's.
    fn feed_back(&mut self, s: &Solution) {
        self.sprung_cog_height_m = self.model.sprung_cog_height_m(&s.loaded);
        let sprung_share =
            s.loaded.mass_kg / (s.loaded.mass_kg - self.model.geometry().unsprung_mass_kg());
        self.sprung_cog_height_sigma_m = s.sigma.cog_z * sprung_share;
    }

    /// The estimate of this update: the state from the convergence and
    /// what the update found; a restored estimate while the filters settle.
    fn publish(&mut self, now_s: f64, outcome: Outcome) -> Estimate {
        let (state, reason) = self.convergence.state(&Observations {
            now_s,
            outcome,
            door_open: self.door_open,
            changes_observed: self.seat_evidence.observed(),
            changes_settled: self.seat_evidence.observed_and_settled(),
            restored: self.restored.is_some(),
        });
        let mut e = match (&self.last, &self.restored) {
            (_, Some(r)) if reason == Some(StateReason::Restored) => r.clone(),
            (Some(s), _) => estimate_of(&self.model, s),
            (None, Some(r)) => r.clone(),
            (None, None) => empty_estimate(&self.model, &self.settings),
        };
        let fused = self
            .last
            .as_ref()
            .filter(|_| reason != Some(StateReason::Restored));
        let observed = fused.and_then(|s| self.roll_height_evidence(s));
        e.t_s = Some(now_s);
        e.state = state;
        e.reason = reason;
        // The height's state and sigmas on the seat model's height first;
        // the roll observer's height then narrows it.
        let verdict = height::height_verdict(
            &height::HeightInputs {
                state,
                reason,
                vehicle_mass_kg: e.vehicle_mass_kg,
                cog_z_m: e.cog_z_m,
                sigma: [e.sigma.cog_z, e.sigma.inertia_xx, e.sigma.inertia_yy],
                unexplained_kg: self.seat_evidence.unexplained_kg(),
            },
            self.height_span,
            observed.map(|o| height::HeightObservation {
                cog_z_m: o.cog_z_m,
                sigma_m: o.sigma_m,
            }),
        );
        // A roof rack's load: booked, but its height the rack's prior.
        let roof = self.roof_span.zip(self.model.roof_load_cog_m());
        let verdict = match roof {
            Some((span, (i, at))) if fused.is_some() => height::roof_load_verdict(
                &height::HeightInputs {
                    state: verdict.state,
                    reason: verdict.reason,
                    vehicle_mass_kg: e.vehicle_mass_kg,
                    cog_z_m: e.cog_z_m,
                    sigma: verdict.sigma,
                    unexplained_kg: e.seats.values().get(i).copied().unwrap_or(0.0).max(0.0),
                },
                at.z,
                span,
                observed.map(|o| height::HeightObservation {
                    cog_z_m: o.cog_z_m,
                    sigma_m: o.sigma_m,
                }),
            ),
            _ => verdict,
        };
        e.height_state = verdict.state;
        e.height_reason = verdict.reason;
        [e.sigma.cog_z, e.sigma.inertia_xx, e.sigma.inertia_yy] = verdict.sigma;
        if let (Some(s), Some(o)) = (fused, observed) {
            self.fuse_roll_height(&mut e, s, o);
        }
        let steady = self.height_steadiness.steady(
            now_s,
            e.state,
            [
                e.cog_z_m,
                e.inertia_xx_kgm2,
                e.inertia_yy_kgm2,
                e.inertia_zz_kgm2,
            ],
            [
                e.sigma.cog_z,
                e.sigma.inertia_xx,
                e.sigma.inertia_yy,
                e.sigma.inertia_zz,
            ],
        );
        if !steady && e.height_state == EstimateState::Valid {
            e.height_state = EstimateState::Converging;
            e.height_reason = Some(StateReason::Moving);
        }
        e
    }

    /// The roll observer's loaded COG height, on a car whose empty roll
    /// gain is calibrated (an uncalibrated observer's sigma, the K&C
    /// stiffness's, is too wide to move the seat model's height: such cars
    /// keep their bits), m.
    fn roll_height_evidence(&self, s: &Solution) -> Option<HeightEvidence> {
        self.roll_observer.settings().kinematics.empty_roll_gain?;
        let o = self.roll_observer.observation()?;
        let g = self.model.geometry();
        let m = s.weighing.mass_kg;
        let ms = m - g.unsprung_mass_kg();
        Some(HeightEvidence {
            cog_z_m: (ms * o.sprung_cog_height_m + g.unsprung_first_moment().z) / m,
            sigma_m: o.sigma_m * ms / m,
        })
    }
}

fn solution_is_finite(s: &Solution) -> bool {
    s.loaded.mass_kg.is_finite()
        && s.loaded.cog_m.iter().all(|v| v.is_finite())
        && s.loaded.inertia_kgm2.iter().all(|v| v.is_finite())
        && s.weighing.covariance.iter().all(|v| v.is_finite())
}

/// The published form of a solution: mass and horizontal COG as weighed,
/// height and moments from the composition (reporting convention).
#[must_use]
pub fn estimate_of(model: &VehicleModel, s: &Solution) -> Estimate {
    let i = &s.loaded.inertia_kgm2;
    Estimate {
        t_s: None,
        state: EstimateState::Valid,
        reason: None,
        height_state: EstimateState::Valid,
        height_reason: None,
        vehicle_mass_kg: s.weighing.mass_kg,
        payload_mass_kg: s.weighing.mass_kg - model.empty().mass_kg,
        cog_x_m: -s.weighing.cog_x_m,
        cog_y_m: s.weighing.cog_y_m,
        cog_z_m: s.loaded.cog_m.z,
        inertia_xx_kgm2: i[(0, 0)],
        inertia_yy_kgm2: i[(1, 1)],
        inertia_zz_kgm2: i[(2, 2)],
        seats: s.seats.clone(),
        sigma: published_sigma(s),
    }
}

/// The solution's sigmas with the allocation's ambiguity added in
/// quadrature to the height's and the moments' (the mixture over the
/// patterns near the best, [`vehicle_model::Ambiguity`]).
fn published_sigma(s: &Solution) -> Sigma {
    let v = &s.ambiguity.variance;
    let widen = |sigma: f64, k: usize| (sigma * sigma + v[k]).sqrt();
    Sigma {
        cog_z: widen(s.sigma.cog_z, 0),
        inertia_xx: widen(s.sigma.inertia_xx, 1),
        inertia_yy: widen(s.sigma.inertia_yy, 2),
        inertia_zz: widen(s.sigma.inertia_zz, 3),
        ..s.sigma.clone()
    }
}

/// Before any suspension sample: the empty vehicle, with nothing measured.
/// Its mass is then uncertain by the whole plausible payload range, taken
/// as uniform: σ = (payload_max_kg − payload_min_kg)/√12 (277 kg for the
/// reference configuration), not the 0 a measured estimate would never
/// claim. (The COG and moments keep σ = 0 here: INIT says they are not
/// estimates yet.)
fn empty_estimate(model: &VehicleModel, settings: &StateConfig) -> Estimate {
    let e = model.empty();
    let mass_sigma = (settings.payload_max_kg - settings.payload_min_kg) / 12f64.sqrt();
    Estimate {
        t_s: None,
        state: EstimateState::Init,
        reason: None,
        height_state: EstimateState::Init,
        height_reason: None,
        vehicle_mass_kg: e.mass_kg,
        payload_mass_kg: 0.0,
        cog_x_m: -e.cog_m.x,
        cog_y_m: e.cog_m.y,
        cog_z_m: e.cog_m.z,
        inertia_xx_kgm2: e.inertia_kgm2[(0, 0)],
        inertia_yy_kgm2: e.inertia_kgm2[(1, 1)],
        inertia_zz_kgm2: e.inertia_kgm2[(2, 2)],
        seats: SeatMasses::zero(model.point_names().clone()),
        sigma: Sigma {
            vehicle_mass: mass_sigma,
            payload_mass: mass_sigma,
            seats: SeatMasses::zero(model.point_names().clone()),
            ..Sigma::default()
        },
    }
}

/// The steady-state estimate from four compressions and a specific force, as
/// on a K&C rig (the paper's validation set-up): the COG-height feedback of
/// eqs. (1) and (2) is iterated to its fixed point.
pub fn steady_state(
    model: &VehicleModel,
    compression_m: [f64; 4],
    specific_force_mps2: [f64; 3],
    rng: &mut ChaCha8Rng,
) -> Result<Estimate, moment_balance::BalanceError> {
    let mut h = model.sprung_cog_height_m(model.empty());
    let mut h_sigma = 0.02;
    let mut outside = false;
    let mut solution = None;
    for _ in 0..50 {
        let (w, out) = model.weigh(
            compression_m.into(),
            Corners::splat(0.0),
            specific_force_mps2,
            h,
            h_sigma,
        )?;
        outside = out;
        let s = model.solve(&w, rng);
        let h_next = model.sprung_cog_height_m(&s.loaded);
        h_sigma = s.sigma.cog_z;
        solution = Some(s);
        if (h_next - h).abs() < 1e-9 {
            break;
        }
        h = h_next;
    }
    let s = solution.expect("the loop runs at least once");
    let mut e = estimate_of(model, &s);
    if outside {
        e.state = EstimateState::Degraded;
        e.reason = Some(StateReason::DisplacementOutOfRange);
    }
    Ok(e)
}

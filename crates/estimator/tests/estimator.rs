//! The estimator end to end against independent expectations: a known loaded
//! vehicle is turned into static corner forces and compressions by hand-written
//! statics (not the estimator's own balance), then estimated back.

// Tests and benchmarks read and write their own files and print what they
// measure (clippy.toml keeps that out of the core); their casts are on small
// known values.
#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_macros,
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_sign_loss,
    clippy::float_cmp
)]

use inertiad_config::{AllocatorChoice, Config};
use inertiad_estimator::estimate::{EstimateState, StateReason};
use inertiad_estimator::input::{Sample, VehicleStatus};
use inertiad_estimator::mass_properties::MassProperties;
use inertiad_estimator::vehicle_model::VehicleModel;
use inertiad_estimator::{Estimator, STANDARD_GRAVITY_MPS2, steady_state};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// Compressions (FL, FR, RL, RR) that hold `loaded` still under specific force
/// `f` (body axes), by the statics of a rigid body on four springs:
/// rear axle load R = m_s·(f_z·x_s + f_x·h_s)/WB, front F = m_s·f_z − R, roll
/// moment m_s·(f_z·y_s − f_y·h_s) shared 60/40 front/rear, then each axle's
/// two corners solved for spring + anti-roll bar by fixed-point iteration.
fn static_compressions(
    config: &Config,
    model: &VehicleModel,
    loaded: &MassProperties,
    f: [f64; 3],
) -> [f64; 4] {
    let v = &config.vehicle;
    let e = &v.empty;
    let (muf, mur) = (e.unsprung_mass_front_kg, e.unsprung_mass_rear_kg);
    let mu = 2.0 * (muf + mur);
    let ms = loaded.mass_kg - mu;
    // Sprung COG: the loaded vehicle less the unsprung masses at the wheel
    // centres (front at x = 0, rear at WB behind; heights at the wheel centre).
    let x_rear = (loaded.mass_kg * -loaded.cog_m.x - 2.0 * mur * v.wheelbase_m) / ms;
    let y = loaded.mass_kg * loaded.cog_m.y / ms;
    let h = (loaded.mass_kg * loaded.cog_m.z - mu * v.wheel_centre_height_m) / ms;
    let rear = ms * (f[2] * x_rear + f[0] * h) / v.wheelbase_m;
    let front = ms * f[2] - rear;
    let roll = ms * (f[2] * y - f[1] * h);
    let d_front = 2.0 * 0.6 * roll / v.track_front_m;
    let d_rear = 2.0 * 0.4 * roll / v.track_rear_m;
    let (spring_f, spring_r) = model.suspension().springs();
    let axle = |spring: &inertiad_estimator::corner_force::SpringCharacteristic,
                k: f64,
                total: f64,
                diff: f64| {
        let (fl, fr) = ((total + diff) / 2.0, (total - diff) / 2.0);
        let (mut zl, mut zr) = (spring.compression_m(fl), spring.compression_m(fr));
        for _ in 0..200 {
            zl = spring.compression_m(fl - k * (zl - zr));
            zr = spring.compression_m(fr + k * (zl - zr));
        }
        (zl, zr)
    };
    let (fl, fr) = axle(
        spring_f,
        config.suspension.front.anti_roll_bar_n_per_m,
        front,
        d_front,
    );
    let (rl, rr) = axle(
        spring_r,
        config.suspension.rear.anti_roll_bar_n_per_m,
        rear,
        d_rear,
    );
    [fl, fr, rl, rr]
}

fn grade(percent: f64) -> [f64; 3] {
    let theta = libm::atan(percent / 100.0);
    [
        STANDARD_GRAVITY_MPS2 * libm::sin(theta),
        0.0,
        STANDARD_GRAVITY_MPS2 * libm::cos(theta),
    ]
}

/// Round trip: compose a known loaded vehicle → static compressions on an 8 %
/// grade → steady-state estimate → the same vehicle. Configurations whose
/// payload is determined by eqs. (3)–(5) (one to three occupied points) must
/// come back to within round-off of the solver's tolerances: mass 0.01 kg,
/// COG 0.1 mm, moments 0.5 kg·m², seat masses 0.5 kg. The measurement model
/// is made nearly exact for this (1 N corner forces, no occupant position
/// spread): with the default 25 N the payload is known to about ±5 kg and the
/// prior rightly pulls the seats by a few kg (see `noisy_measurement_...`).
#[test]
fn round_trip_on_a_grade() {
    let config = Config::reference()
        .modified(|c| {
            c.estimator.corner_force_sigma_n = 1.0;
            c.estimator.specific_force_sigma_mps2 = 0.001;
            c.estimator.occupant_position_sigma_m = 0.0;
        })
        .unwrap();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let cases: [(&str, [f64; 6]); 3] = [
        ("A", [82.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ("C", [82.0, 68.0, 0.0, 0.0, 0.0, 0.0]),
        ("D", [82.0, 68.0, 0.0, 0.0, 0.0, 0.0]),
    ];
    let mut cases = cases;
    cases[2].1[2] = 60.0; // D: rear left passenger, 210 kg payload as in the paper
    for (name, seats) in cases {
        let truth = model.compose(&seats);
        let f = grade(8.0);
        let z = static_compressions(&config, &model, &truth, f);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let e = steady_state(&model, z, f, &mut rng).unwrap();
        assert_eq!(e.state, EstimateState::Valid, "{name}");
        assert!(
            (e.vehicle_mass_kg - truth.mass_kg).abs() < 0.01,
            "{name}: mass {} vs {}",
            e.vehicle_mass_kg,
            truth.mass_kg
        );
        assert!(
            (e.cog_x_m + truth.cog_m.x).abs() < 1e-4,
            "{name}: x {} vs {}",
            e.cog_x_m,
            -truth.cog_m.x
        );
        assert!(
            (e.cog_y_m - truth.cog_m.y).abs() < 1e-4,
            "{name}: y {} vs {}",
            e.cog_y_m,
            truth.cog_m.y
        );
        assert!(
            (e.cog_z_m - truth.cog_m.z).abs() < 1e-4,
            "{name}: z {} vs {}",
            e.cog_z_m,
            truth.cog_m.z
        );
        let d = truth.diagonal();
        for (got, want) in [
            (e.inertia_xx_kgm2, d.x),
            (e.inertia_yy_kgm2, d.y),
            (e.inertia_zz_kgm2, d.z),
        ] {
            assert!((got - want).abs() < 0.5, "{name}: inertia {got} vs {want}");
        }
        for (got, want) in e.seats.values().iter().zip(seats) {
            assert!(
                (got - want).abs() < 0.5,
                "{name}: seats {:?} vs {seats:?}",
                e.seats
            );
        }
    }
}

/// With the default measurement noise the same loads still come back within
/// their stated 1-sigma, times 3 (a 0.3 % chance per value of a false alarm
/// for a Gaussian), and the seat masses within 3 sigma as well.
#[test]
fn noisy_measurement_model_stays_within_its_sigma() {
    let config = Config::reference();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let seats = [82.0, 68.0, 60.0, 0.0, 0.0, 0.0];
    let truth = model.compose(&seats);
    let g = [0.0, 0.0, STANDARD_GRAVITY_MPS2];
    let z = static_compressions(&config, &model, &truth, g);
    let e = steady_state(&model, z, g, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
    let s = &e.sigma;
    assert!(
        s.vehicle_mass > 1.0 && s.inertia_xx > 0.5,
        "sigmas are not vacuous: {s:?}"
    );
    assert!(
        (e.cog_z_m - truth.cog_m.z).abs() < 3.0 * s.cog_z,
        "{} vs {} ± {}",
        e.cog_z_m,
        truth.cog_m.z,
        s.cog_z
    );
    let d = truth.diagonal();
    for (got, want, sigma) in [
        (e.inertia_xx_kgm2, d.x, s.inertia_xx),
        (e.inertia_yy_kgm2, d.y, s.inertia_yy),
        (e.inertia_zz_kgm2, d.z, s.inertia_zz),
    ] {
        assert!(
            (got - want).abs() < 3.0 * sigma,
            "{got} vs {want} ± {sigma}"
        );
    }
    let sigma_seats = s.seats.values();
    for ((got, want), sigma) in e.seats.values().iter().zip(seats).zip(sigma_seats) {
        assert!(
            (got - want).abs() < 3.0 * sigma.max(0.1),
            "{got} vs {want} ± {sigma}"
        );
    }
}

/// The empty vehicle at its own static ride height estimates as itself:
/// docs/reference-vehicle.md gives about −3.4 mm front and −13.6 mm rear.
#[test]
fn empty_vehicle_sits_where_the_reference_says() {
    let config = Config::reference();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let z = static_compressions(
        &config,
        &model,
        model.empty(),
        [0.0, 0.0, STANDARD_GRAVITY_MPS2],
    );
    // Axle means within 0.1 mm (the reference figures are rounded to 0.1 mm);
    // the 4 mm COG offset to the left makes the left corners sit lower.
    assert!(((z[0] + z[1]) / 2.0 * 1e3 + 3.4).abs() < 0.1, "{z:?}");
    assert!(((z[2] + z[3]) / 2.0 * 1e3 + 13.6).abs() < 0.1, "{z:?}");
    assert!(z[0] > z[1] && z[2] > z[3], "{z:?}");
    let e = steady_state(
        &model,
        z,
        [0.0, 0.0, STANDARD_GRAVITY_MPS2],
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    assert!(e.payload_mass_kg.abs() < 0.01);
    assert!(
        e.seats.values().iter().all(|&m| m.abs() < 1e-9),
        "{:?}",
        e.seats
    );
}

fn drive(allocator: AllocatorChoice, seed: u64) -> Vec<String> {
    let config = Config::reference()
        .modified(|c| {
            c.estimator.allocator = allocator;
            c.estimator.monte_carlo_experiments = 2000;
        })
        .unwrap();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let truth = model.compose(&[80.0, 70.0, 0.0, 0.0, 65.0, 20.0]);
    let z = static_compressions(&config, &model, &truth, [0.0, 0.0, STANDARD_GRAVITY_MPS2]);
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let mut out = Vec::new();
    for k in 0..2000u32 {
        let t = f64::from(k) * 0.01;
        // A deterministic wobble so the filters have something to do.
        let w = 0.002 * libm::sin(f64::from(k) * 0.37);
        est.handle_sample(
            t,
            Sample::Suspension {
                compression_m: z.map(|v| v + w),
            },
        );
        est.handle_sample(
            t,
            Sample::Acceleration {
                specific_force_mps2: [0.1 * w, 0.0, STANDARD_GRAVITY_MPS2],
            },
        );
        if k % 10 == 0 {
            out.push(serde_json::to_string(&est.update(t)).unwrap());
        }
    }
    out
}

/// Same inputs and seed, same bits; another seed changes Monte Carlo draws.
#[test]
fn determinism() {
    assert_eq!(
        drive(AllocatorChoice::MonteCarlo, 3),
        drive(AllocatorChoice::MonteCarlo, 3)
    );
    assert_eq!(
        drive(AllocatorChoice::Exact, 3),
        drive(AllocatorChoice::Exact, 9)
    );
    assert_ne!(
        drive(AllocatorChoice::MonteCarlo, 3),
        drive(AllocatorChoice::MonteCarlo, 4)
    );
}

/// States: INIT while settling, VALID when steady, DEGRADED with a reason when
/// the suspension stops (10 cycles), VALID again after it resumes; a load
/// change at standstill restarts convergence and the new load is reached
/// within 3 s instead of the 0.3 Hz filter's ~5 s.
#[test]
fn states_timeouts_and_load_change() {
    let config = Config::reference();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let before = model.compose(&[80.0, 70.0, 75.0, 0.0, 0.0, 0.0]);
    let after = model.compose(&[80.0, 70.0, 0.0, 0.0, 0.0, 0.0]);
    let g = [0.0, 0.0, STANDARD_GRAVITY_MPS2];
    let z_before = static_compressions(&config, &model, &before, g);
    let z_after = static_compressions(&config, &model, &after, g);
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(1)).unwrap();
    let mut t = 0.0;
    let step = |est: &mut Estimator, t: &mut f64, z: [f64; 4], susp: bool| {
        if susp {
            est.handle_sample(*t, Sample::Suspension { compression_m: z });
        }
        est.handle_sample(
            *t,
            Sample::Acceleration {
                specific_force_mps2: g,
            },
        );
        est.handle_sample(*t, Sample::VehicleStatus(VehicleStatus::new(0.0, false)));
        let e = est.update(*t);
        *t += 0.01;
        e
    };
    let e = step(&mut est, &mut t, z_before, true);
    assert_eq!(e.state, EstimateState::Init);
    let mut e = e;
    for _ in 0..1000 {
        e = step(&mut est, &mut t, z_before, true);
    }
    assert_eq!(e.state, EstimateState::Valid, "{e:?}");
    assert!((e.vehicle_mass_kg - before.mass_kg).abs() < 0.5);

    // Suspension silent for 0.11 s (11 cycles): DEGRADED; back: not degraded.
    for _ in 0..12 {
        e = step(&mut est, &mut t, z_before, false);
    }
    assert_eq!(
        (e.state, e.reason),
        (EstimateState::Degraded, Some(StateReason::SuspensionStale))
    );
    for _ in 0..10 {
        e = step(&mut est, &mut t, z_before, true);
    }
    assert_ne!(e.state, EstimateState::Degraded);

    // The rear-left passenger leaves.
    let t_change = t;
    let mut reached = None;
    for _ in 0..1000 {
        e = step(&mut est, &mut t, z_after, true);
        if reached.is_none() && (e.vehicle_mass_kg - after.mass_kg).abs() < 2.0 {
            reached = Some(t - t_change);
        }
    }
    assert!(est.load_changes >= 1);
    let reached = reached.expect("the new load is reached");
    assert!(reached < 3.0, "reached after {reached} s");
    assert_eq!(e.state, EstimateState::Valid);
}

/// A restored estimate is published CONVERGING while the filters settle,
/// then the live estimate takes over.
#[test]
fn restored_estimate_bridges_the_start() {
    let config = Config::reference();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let truth = model.compose(&[80.0, 70.0, 0.0, 0.0, 0.0, 0.0]);
    let g = [0.0, 0.0, STANDARD_GRAVITY_MPS2];
    let z = static_compressions(&config, &model, &truth, g);
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(1)).unwrap();
    let mut saved = steady_state(&model, z, g, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    saved.vehicle_mass_kg += 3.0; // so we can tell it from a fresh estimate
    est.restore(&saved).unwrap();
    est.handle_sample(0.0, Sample::Suspension { compression_m: z });
    est.handle_sample(
        0.0,
        Sample::Acceleration {
            specific_force_mps2: g,
        },
    );
    let e = est.update(0.0);
    assert_eq!(
        (e.state, e.reason),
        (EstimateState::Converging, Some(StateReason::Restored))
    );
    assert_eq!(e.vehicle_mass_kg, saved.vehicle_mass_kg);
    let mut t = 0.0;
    let mut e = e;
    for _ in 0..600 {
        t += 0.01;
        est.handle_sample(t, Sample::Suspension { compression_m: z });
        est.handle_sample(
            t,
            Sample::Acceleration {
                specific_force_mps2: g,
            },
        );
        e = est.update(t);
    }
    assert_ne!(e.reason, Some(StateReason::Restored));
    assert!((e.vehicle_mass_kg - truth.mass_kg).abs() < 0.5);
}

/// docs/design.md 3.8: an accelerometer that stops for 0.5 s (more than
/// `timeout_cycles` × 10 ms) while the suspension goes on leaves the
/// estimate DEGRADED (`AccelerationStale`), and on its return CONVERGING
/// (`InputResumed`) for `settle_time_s + hold_time_s` = 5 s of fresh
/// samples before VALID again; the numbers are then the cold start's.
#[test]
fn accelerometer_gap_restarts_convergence_on_its_return() {
    let config = Config::reference();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let truth = model.compose(&[80.0, 70.0, 0.0, 0.0, 0.0, 0.0]);
    let g = [0.0, 0.0, STANDARD_GRAVITY_MPS2];
    let z = static_compressions(&config, &model, &truth, g);
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(1)).unwrap();
    let mut states = Vec::new();
    // 10 ms samples for 16 s (integer ms, so the instants are exact); no
    // accelerometer in [8.00 s, 8.50 s); an update every 100 ms.
    for ms in (0..16_000u32).step_by(10) {
        let t = f64::from(ms) * 1e-3;
        est.handle_sample(t, Sample::Suspension { compression_m: z });
        if !(8000..8500).contains(&ms) {
            est.handle_sample(
                t,
                Sample::Acceleration {
                    specific_force_mps2: g,
                },
            );
        }
        if ms % 100 == 0 {
            let e = est.update(t);
            states.push((ms, e.state, e.reason, e.vehicle_mass_kg));
        }
    }
    let at = |ms: u32| *states.iter().find(|s| s.0 == ms).unwrap();
    assert_eq!(at(7900).1, EstimateState::Valid);
    assert_eq!(
        (at(8400).1, at(8400).2),
        (
            EstimateState::Degraded,
            Some(StateReason::AccelerationStale)
        )
    );
    assert_eq!(
        (at(8500).1, at(8500).2),
        (EstimateState::Converging, Some(StateReason::InputResumed))
    );
    let first_valid = states
        .iter()
        .find(|s| s.0 > 8500 && s.1 == EstimateState::Valid)
        .expect("VALID again");
    // 8.5 s + 5 s; one update later where the seconds round 5 s down.
    assert!(
        (13_500..=13_600).contains(&first_valid.0),
        "VALID again at {} ms",
        first_valid.0
    );
    assert!(
        (first_valid.3 - truth.mass_kg).abs() < 0.5,
        "{} kg against {} kg",
        first_valid.3,
        truth.mass_kg
    );
}

/// The estimator standing 20 s on `z` with the gauge reading `level_l`
/// (or no gauge), its last estimate and the readings it refused.
fn stand_with_gauge(
    config: &Config,
    z: [f64; 4],
    level_l: Option<f64>,
) -> (inertiad_estimator::estimate::Estimate, u64) {
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(1)).unwrap();
    let mut last = None;
    for k in 0..2000u32 {
        let t = f64::from(k) * 0.01;
        est.handle_sample(t, Sample::Suspension { compression_m: z });
        est.handle_sample(
            t,
            Sample::Acceleration {
                specific_force_mps2: [0.0, 0.0, STANDARD_GRAVITY_MPS2],
            },
        );
        if k % 10 == 0 {
            let mut status = VehicleStatus::new(0.0, false);
            status.fuel_level_l = level_l;
            est.handle_sample(t, Sample::VehicleStatus(status));
            last = Some(est.update(t));
        }
    }
    (last.unwrap(), est.fuel_level_rejected)
}

/// A driver (80 kg) and a full tank (70 L, 26.1 kg over the empty data's
/// 35 L at 0.745 kg/L, at the tank centre 2.55 m behind the front axle),
/// on the reference vehicle (fuel "ignored"): with the gauge the fuel is
/// measured and the payload left to the seats is the driver's 80 kg, and
/// the COG is the truth's; a reading beyond the tank (150 L) is refused,
/// counted, and the tank is as configured (everything on the seats).
#[test]
fn the_fuel_gauge_measures_the_tank() {
    let config = Config::reference();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let fuel = &config.allocation.fuel;
    let extra_kg = (70.0 - fuel.level_in_empty_data_l) * fuel.density_kg_per_l;
    let seats = model.compose(&[80.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let tank = MassProperties::point(extra_kg, fuel.tank_center_m.to_iso());
    let truth = MassProperties::combine(&[seats, tank]);
    let g = [0.0, 0.0, STANDARD_GRAVITY_MPS2];
    let z = static_compressions(&config, &model, &truth, g);

    let (e, rejected) = stand_with_gauge(&config, z, Some(70.0));
    assert_eq!(rejected, 0);
    assert_eq!(e.state, EstimateState::Valid);
    assert!((e.vehicle_mass_kg - truth.mass_kg).abs() < 1.0, "{e:?}");
    let on_seats: f64 = e.seats.values().iter().sum();
    assert!((on_seats - 80.0).abs() < 1.0, "{:?}", e.seats);
    assert!(
        (e.seats.get("driver").unwrap() - 80.0).abs() < 2.0,
        "{:?}",
        e.seats
    );
    assert!((e.cog_z_m - truth.cog_m.z).abs() < 1e-3, "{e:?} {truth:?}");

    let (e, rejected) = stand_with_gauge(&config, z, Some(150.0));
    assert!(rejected > 100, "{rejected}");
    let on_seats: f64 = e.seats.values().iter().sum();
    assert!((on_seats - 80.0 - extra_kg).abs() < 1.0, "{:?}", e.seats);
}

/// A roof box (55 kg, its centre 1.74 m up, over the rear seats) loaded on
/// the parked reference car with every door shut: the mass and planar COG
/// converge (VALID); the ledger cannot place the step, so the COG height
/// and the moments are CONVERGING (`unexplained_load`) with sigmas that
/// cover where the box could be (crates/estimator/src/height.rs): the
/// seat model's height is off by about 55·(1.74 − 0.6)/1790 = 35 mm, and
/// the truth lies within 3 of the published sigmas in COG z, Ixx and Iyy.
/// Before the step, the empty car's height was VALID.
#[test]
fn a_load_with_every_door_shut_leaves_the_height_unexplained() {
    let config = Config::reference();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let empty = *model.empty();
    let roof_box = MassProperties::point(55.0, nalgebra::Vector3::new(-2.0, 0.0, 1.74));
    let loaded = MassProperties::combine(&[empty, roof_box]);
    let g = [0.0, 0.0, STANDARD_GRAVITY_MPS2];
    let z0 = static_compressions(&config, &model, &empty, g);
    let z1 = static_compressions(&config, &model, &loaded, g);
    let doors = config.can.vehicle_status.doors.len();
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(1)).unwrap();
    let mut before = None;
    let mut after = None;
    for k in 0..4000u32 {
        let t = f64::from(k) * 0.01;
        let z = if t < 20.0 { z0 } else { z1 };
        est.handle_sample(t, Sample::Suspension { compression_m: z });
        est.handle_sample(
            t,
            Sample::Acceleration {
                specific_force_mps2: g,
            },
        );
        if k % 10 == 0 {
            let mut status = VehicleStatus::new(0.0, false);
            status.doors = inertiad_estimator::input::Switches::new(doors);
            status.fuel_level_l = Some(config.allocation.fuel.level_in_empty_data_l);
            est.handle_sample(t, Sample::VehicleStatus(status));
            let e = est.update(t);
            if k == 1990 {
                before = Some(e);
            } else if k == 3990 {
                after = Some(e);
            }
        }
    }
    let (before, after) = (before.unwrap(), after.unwrap());
    assert_eq!(before.height_state, EstimateState::Valid, "{before:?}");
    assert_eq!(after.state, EstimateState::Valid, "{after:?}");
    assert_eq!(after.height_state, EstimateState::Converging);
    assert_eq!(after.height_reason, Some(StateReason::UnexplainedLoad));
    assert!(
        (est.unexplained_kg() - 55.0).abs() < 2.0,
        "{}",
        est.unexplained_kg()
    );
    let i = &loaded.inertia_kgm2;
    let checks = [
        ("COG z", after.cog_z_m, loaded.cog_m.z, after.sigma.cog_z),
        (
            "Ixx",
            after.inertia_xx_kgm2,
            i[(0, 0)],
            after.sigma.inertia_xx,
        ),
        (
            "Iyy",
            after.inertia_yy_kgm2,
            i[(1, 1)],
            after.sigma.inertia_yy,
        ),
    ];
    for (name, est_v, truth, sigma) in checks {
        assert!(
            (est_v - truth).abs() <= 3.0 * sigma,
            "{name}: {est_v} vs {truth}, sigma {sigma}"
        );
    }
    // The seat model alone was sure of itself: its COG z error is many of
    // the sigma it had before the widening (well below 1 cm).
    assert!((after.cog_z_m - loaded.cog_m.z).abs() > 0.02, "{after:?}");
    assert!(before.sigma.cog_z < 0.01, "{before:?}");
}

/// The reference car with a roof rack (top 1.50 m, over the rear seats, a
/// load's COG 0.24 m above it) and a tow bar (ball 0.95 m behind the
/// tailgate's 4.2 m, 0.45 m up), both mapped as points.
fn with_roof_and_hitch() -> Config {
    use inertiad_config::{HitchConfig, Position, PriorComponentConfig, RoofConfig};
    let prior = |mean_kg: f64, max_kg: f64| {
        vec![
            PriorComponentConfig::Normal {
                label: "load".into(),
                weight: 0.2,
                mean_kg,
                sigma_kg: 0.5 * mean_kg,
                min_kg: 2.0,
                max_kg,
            },
            PriorComponentConfig::Empty { weight: 0.8 },
        ]
    };
    Config::reference()
        .modified(|c| {
            c.allocation.roof = Some(RoofConfig {
                top_height_m: 1.50,
                center_m: [2.0, 0.0],
                size_m: [1.2, 1.0],
                load_cog_above_top_m: 0.24,
                load_cog_sigma_m: 0.1,
                prior: prior(40.0, 100.0),
            });
            c.allocation.hitch = Some(HitchConfig {
                ball_m: Position([4.4, 0.0, 0.45]),
                prior: prior(60.0, 100.0),
            });
        })
        .unwrap()
}

/// Stand `config` on `z0` for 20 s, then on `z1` with every door shut for
/// 20 s more; the last estimate and what the ledger could not place.
fn shut_doors_step(
    config: &Config,
    z0: [f64; 4],
    z1: [f64; 4],
) -> (inertiad_estimator::estimate::Estimate, f64) {
    let g = [0.0, 0.0, STANDARD_GRAVITY_MPS2];
    let doors = config.can.vehicle_status.doors.len();
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(1)).unwrap();
    let mut last = None;
    for k in 0..4000u32 {
        let t = f64::from(k) * 0.01;
        let z = if t < 20.0 { z0 } else { z1 };
        est.handle_sample(t, Sample::Suspension { compression_m: z });
        est.handle_sample(
            t,
            Sample::Acceleration {
                specific_force_mps2: g,
            },
        );
        if k % 10 == 0 {
            let mut status = VehicleStatus::new(0.0, false);
            status.doors = inertiad_estimator::input::Switches::new(doors);
            status.fuel_level_l = Some(config.allocation.fuel.level_in_empty_data_l);
            est.handle_sample(t, Sample::VehicleStatus(status));
            last = Some(est.update(t));
        }
    }
    (last.unwrap(), est.unexplained_kg())
}

/// With a roof point configured, a roof box (55 kg, centre 1.74 m, over
/// the rear seats) loaded with every door shut goes to the roof: nothing
/// is unexplained, but on a standing car no roll has measured its height,
/// so the height is CONVERGING (`UnexplainedLoad`) with a COG z sigma that
/// covers the rack's range (1.50–2.10 m, uniform, about the 1.74 m the
/// seat model put it at: at least 55/1735·√(0.6²/12 + 0.06²) = 5.8 mm,
/// where the rack's prior alone says 55/1735·0.1 = 3.2 mm), and the
/// targets for roof loads hold
/// against the truth composed by hand (the empty car plus a 55 kg point):
/// mass within 0.3 %, COG z within 1 %, Ixx within 2 % (the box is a point
/// in both, its 1.74 m against the rack's 1.74 m). A 75 kg load on the tow
/// ball (4.4 m behind the front axle, 1.55 m behind the rear axle) goes to
/// the hitch, not the roof.
#[test]
fn a_load_with_every_door_shut_goes_to_the_roof_or_the_hitch() {
    let config = with_roof_and_hitch();
    let model = VehicleModel::from_params(&config.params()).unwrap();
    let empty = *model.empty();
    let g = [0.0, 0.0, STANDARD_GRAVITY_MPS2];
    let z0 = static_compressions(&config, &model, &empty, g);

    let roof_box = MassProperties::point(55.0, nalgebra::Vector3::new(-2.0, 0.0, 1.74));
    let loaded = MassProperties::combine(&[empty, roof_box]);
    let z1 = static_compressions(&config, &model, &loaded, g);
    let (e, unexplained) = shut_doors_step(&config, z0, z1);
    assert_eq!(unexplained, 0.0);
    assert_eq!(e.state, EstimateState::Valid, "{e:?}");
    assert_eq!(e.height_state, EstimateState::Converging, "{e:?}");
    assert_eq!(e.height_reason, Some(StateReason::UnexplainedLoad), "{e:?}");
    let rack_rms = (0.6_f64 * 0.6 / 12.0 + 0.06 * 0.06).sqrt();
    assert!(
        e.sigma.cog_z >= 0.99 * 55.0 / loaded.mass_kg * rack_rms,
        "{e:?}"
    );
    let roof = e.seats.get("roof").unwrap();
    assert!((roof - 55.0).abs() < 2.0, "{:?}", e.seats);
    let rel = |a: f64, b: f64| 100.0 * (a - b).abs() / b;
    assert!(rel(e.vehicle_mass_kg, loaded.mass_kg) < 0.3, "{e:?}");
    assert!(rel(e.cog_z_m, loaded.cog_m.z) < 1.0, "{e:?} {loaded:?}");
    assert!(
        rel(e.inertia_xx_kgm2, loaded.inertia_kgm2[(0, 0)]) < 2.0,
        "{e:?}"
    );

    let nose = MassProperties::point(75.0, nalgebra::Vector3::new(-4.4, 0.0, 0.45));
    let towing = MassProperties::combine(&[empty, nose]);
    let z1 = static_compressions(&config, &model, &towing, g);
    let (e, unexplained) = shut_doors_step(&config, z0, z1);
    assert_eq!(unexplained, 0.0);
    assert_eq!(e.height_state, EstimateState::Valid, "{e:?}");
    let hitch = e.seats.get("hitch").unwrap();
    assert!((hitch - 75.0).abs() < 2.0, "{:?}", e.seats);
    assert!(e.seats.get("roof").unwrap() < 1.0, "{:?}", e.seats);
    assert!(rel(e.cog_z_m, towing.cog_m.z) < 1.0, "{e:?}");
    assert!(
        rel(e.inertia_yy_kgm2, towing.inertia_kgm2[(1, 1)]) < 1.0,
        "{e:?}"
    );
}

//! The roll observer end to end (docs/design.md, "The COG height from the
//! body's roll"): the simulator's drives with corners, whose roll dynamics
//! (dampers, the body's roll inertia, tyre compliance, road roll input, roll
//! centres on the MPV) are its own, through the estimator; the observer's
//! COG height against the truth.

#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_macros,
    clippy::cast_possible_truncation,
    clippy::cast_precision_loss,
    clippy::float_cmp
)]

use inertiad_config::Config;
use inertiad_estimator::Estimator;
use inertiad_estimator::estimate::Estimate;
use inertiad_estimator::moment_balance;
use inertiad_sim::truth::TruthValues;
use inertiad_sim::{Scenario, Simulation};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

fn root(p: &str) -> String {
    format!("{}/../../{p}", env!("CARGO_MANIFEST_DIR"))
}

fn scenario(file: &str) -> Scenario {
    let path = root(&format!("tests/scenarios/roll/{file}"));
    let text = std::fs::read_to_string(&path).unwrap();
    Scenario::from_toml_str(&text, &path).unwrap()
}

fn mpv7() -> Config {
    let path = root("config/mpv7.toml");
    Config::from_toml_str(&std::fs::read_to_string(&path).unwrap(), &path).unwrap()
}

/// The estimator (configured by `config`) over the whole drive of the car
/// `truth_config` describes, updated every update period.
fn drive_on(
    truth_config: &Config,
    config: &Config,
    s: &Scenario,
) -> (Estimator, Estimate, TruthValues) {
    let sim = Simulation::new(truth_config, s).unwrap();
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(7)).unwrap();
    let period = config.estimator.update_period_s;
    let mut next = period;
    let mut last = None;
    for r in sim.run(0) {
        let t = r.t_ns as f64 * 1e-9;
        while t >= next {
            last = Some(est.update(next));
            next += period;
        }
        est.handle_sample(t, r.value.sample);
    }
    (est, last.unwrap(), sim.truth().values)
}

/// The observer's whole-vehicle COG height and its sigma: the sprung
/// height with the unsprung masses at the wheel centres, weighed mass.
fn observed_cog_z(est: &Estimator, e: &Estimate) -> (f64, f64) {
    let o = est.roll_observation().expect("the drive corners enough");
    let g = est.model().geometry();
    let m = e.vehicle_mass_kg;
    let ms = m - g.unsprung_mass_kg();
    (
        (ms * o.sprung_cog_height_m + g.unsprung_first_moment().z) / m,
        o.sigma_m * ms / m,
    )
}

/// The empty roll gain from the calibration drive: the driver alone, whose
/// sprung COG height the seat model gives (the estimate's own, at the end).
fn calibrated(truth_config: &Config, config: &Config) -> Config {
    let (est, e, _) = drive_on(truth_config, config, &scenario("calibration_driver.toml"));
    let g = est.model().geometry();
    let known = moment_balance::sprung_cog_height_m(g, e.vehicle_mass_kg, e.cog_z_m);
    let (gain, sigma) = est.roll_observer().roll_gain_for(known).unwrap();
    eprintln!("calibration: gain {gain:.5} ± {sigma:.5}");
    config
        .modified(|c| {
            c.suspension.kinematics.empty_roll_gain = Some(gain);
            c.suspension.kinematics.empty_roll_gain_sigma = sigma;
        })
        .unwrap()
}

/// The observer's COG z on `file` within `max_error` (relative) of the
/// truth and within 2 of its sigmas; its relative error.
fn check_on(truth_config: &Config, config: &Config, file: &str, max_error: f64) -> f64 {
    let (est, e, truth) = drive_on(truth_config, config, &scenario(file));
    let (z, sigma) = observed_cog_z(&est, &e);
    let err = z - truth.cog_z;
    eprintln!(
        "{file}: observer {z:.4} ± {sigma:.4} m, published {:.4} ± {:.4}, truth {:.4}: error {:+.2} % ({:.1} sigma)",
        e.cog_z_m,
        e.sigma.cog_z,
        truth.cog_z,
        100.0 * err / truth.cog_z,
        err.abs() / sigma
    );
    assert!(
        err.abs() <= max_error * truth.cog_z,
        "{file}: {:+.2} %",
        100.0 * err / truth.cog_z
    );
    assert!(
        err.abs() <= 2.0 * sigma,
        "{file}: error {err} beyond 2 sigma {sigma}"
    );
    err / truth.cog_z
}

/// The published estimate at the end of `file`: COG z and Ixx, Iyy errors
/// relative to the truth, and in their own sigmas.
fn published(config: &Config, file: &str) -> [(f64, f64); 3] {
    let (_, e, t) = drive_on(config, config, &scenario(file));
    let rel =
        |est: f64, truth: f64, sigma: f64| ((est - truth) / truth, (est - truth).abs() / sigma);
    let out = [
        rel(e.cog_z_m, t.cog_z, e.sigma.cog_z),
        rel(e.inertia_xx_kgm2, t.inertia_xx, e.sigma.inertia_xx),
        rel(e.inertia_yy_kgm2, t.inertia_yy, e.sigma.inertia_yy),
    ];
    eprintln!(
        "{file} published: COG z {:+.2} % ({:.1} σ), Ixx {:+.2} % ({:.1} σ), Iyy {:+.2} % ({:.1} σ), state {:?}",
        100.0 * out[0].0,
        out[0].1,
        100.0 * out[1].0,
        out[1].1,
        100.0 * out[2].0,
        out[2].1,
        e.state
    );
    out
}

fn check(config: &Config, file: &str, max_error: f64) -> f64 {
    check_on(config, config, file, max_error)
}

const LOADS: [&str; 3] = [
    "roof_box_55kg.toml",
    "bicycles_34kg.toml",
    "three_adults_luggage.toml",
];

/// Calibrated on the driver's drive, the roof box, the bicycles and the
/// loaded car without a roof load: the observer's COG z within 1 % and 2
/// sigmas (measured 0.06, 0.16 and 0.05 %), and the published estimate,
/// which combines it with the seat model's, COG z within 1 %, Ixx within
/// 2 % and Iyy within 1 %, each within 3 of its sigmas (measured: roof box
/// +0.06 %, +1.43 %, +0.10 %; bicycles +0.15 %, +0.06 %, −0.18 %; three
/// adults −0.06 %, +0.57 %, +0.70 %; the seat model alone read the roof box
/// −4.7 % at 11 sigma).
#[test]
fn calibrated_on_its_empty_self_the_reference_car_reads_its_roof_loads_within_one_percent() {
    let reference = Config::reference();
    let cfg = calibrated(&reference, &reference);
    for file in LOADS {
        check(&cfg, file, 0.01);
        published_within_targets(&cfg, file);
    }
}

/// The published COG z within 1 %, Ixx within 2 %, Iyy within 1 %, each
/// within 3 of its sigmas.
fn published_within_targets(cfg: &Config, file: &str) {
    let [z, ixx, iyy] = published(cfg, file);
    for ((rel, sigmas), (what, max)) in
        [z, ixx, iyy]
            .into_iter()
            .zip([("COG z", 0.01), ("Ixx", 0.02), ("Iyy", 0.01)])
    {
        assert!(rel.abs() <= max, "{file}: {what} {:+.2} %", 100.0 * rel);
        assert!(sigmas <= 3.0, "{file}: {what} {sigmas:.1} sigma off");
    }
}

/// Uncalibrated, the K&C data's own sigmas (5 % of the roll stiffness,
/// 10 mm of roll-centre height) bound the error: within 2 sigmas, and
/// within 1 % here where the tables are the car's.
#[test]
fn uncalibrated_the_sigma_is_that_of_the_kc_data() {
    let cfg = Config::reference();
    check(&cfg, "roof_box_55kg.toml", 0.01);
}

/// The configured roll stiffness 8 % stiffer than the car's (a K&C roll
/// test that is wrong, with its sigma of 10 %): uncalibrated the observer
/// reads the moment, and the height above the roll axis, 8 % long, 7.6 % of
/// COG z, and says so in its sigma (0.7 sigma); calibrated on the driver's
/// drive (gain 0.926) the error is gone, within 1 % again (0.06 %).
#[test]
fn a_wrong_roll_stiffness_is_calibrated_out() {
    let truth = Config::reference();
    let tables = 2.0 * (30_000.0 * 1.6 * 1.6 / 2.0 + 18_000.0 * 1.6 * 1.6) / 2.0
        + 34_000.0 * 1.58 * 1.58 / 2.0
        + 8_000.0 * 1.58 * 1.58;
    let wrong = truth
        .modified(|c| {
            c.suspension.kinematics.roll_stiffness_nm_per_rad = Some(1.08 * tables);
            c.suspension.kinematics.roll_stiffness_sigma = 0.10;
        })
        .unwrap();
    let uncalibrated = check_on(&truth, &wrong, "roof_box_55kg.toml", 0.10);
    assert!(uncalibrated > 0.05, "{uncalibrated}");
    let cfg = calibrated(&truth, &wrong);
    let after = check_on(&truth, &cfg, "roof_box_55kg.toml", 0.01);
    assert!(after.abs() < 0.005, "{after}");
}

/// The MPV, whose roll centres stand 70 and 140 mm above the ground (the
/// links carry part of the load transfer): calibrated on its driver's
/// drive, its roof box (observer +0.03 %; published COG z +0.02 %, Ixx
/// +1.19 %, Iyy +0.05 %) and five adults with a roof box at 1.95 m
/// (−0.13 %; −0.14 %, −0.69 %, −0.12 %) within the targets.
#[test]
fn the_mpv_with_roll_centres_above_ground_reads_its_roof_box() {
    let mpv = mpv7();
    let cfg = calibrated(&mpv, &mpv);
    for file in ["roof_box_55kg.toml", "mpv7_five_adults.toml"] {
        check(&cfg, file, 0.01);
        published_within_targets(&cfg, file);
    }
}

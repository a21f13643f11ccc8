//! Never VALID outside its own sigma: in every scenario of the project's
//! (tests/scenarios, its boarding/ and the MPV's mpv7/), from 30 s into
//! the drive on, no estimate whose `height_state` is VALID has its COG z or
//! any moment of inertia more than 3 of its own published sigmas from the
//! truth in force at its time (crates/estimator/src/height.rs). It holds on
//! the boarding drives, where the ledger saw every change, and on the loads
//! that change with every door shut (tests/scenarios/height), and on the
//! drives that start loaded, whose sigmas carry the allocation's ambiguity
//! (the patterns near the best).
//! With a roof rack configured and the roll gain calibrated, the roof box,
//! the bicycles and the whole range of roof loads (30–80 kg at 1.6–2.1 m)
//! meet the roof-load targets.
//! Children boarding first are held to every seat within 5 kg by
//! tests/validation_boarding.rs.

#![allow(clippy::disallowed_methods, clippy::disallowed_macros)]

use inertiad::codec::Database;
use inertiad::config::{AllocatorChoice, Config};
use inertiad::sim::Scenario;
use inertiad::validation::run_scenario;

use inertiad_testkit::{reference_dbs, repo};

/// Every scenario file of `dir` (not its sub-folders), by name.
fn scenarios(dir: &str) -> Vec<(String, Scenario)> {
    let mut files: Vec<_> = std::fs::read_dir(repo(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            let name = p.display().to_string();
            let s = Scenario::from_toml_str(&text, &name).unwrap();
            (name, s)
        })
        .collect()
}

fn check(config: &Config, dir: &str, input: &Database, output: &Database) {
    let mut misses = Vec::new();
    for (file, scenario) in scenarios(dir) {
        let r = run_scenario(config, input, output, &scenario, AllocatorChoice::Exact).unwrap();
        if let Some(m) = r.worst_height {
            println!(
                "{file}: worst VALID height {} at {:.1} s: {:.2} sigma ({:+.4} / {:.4})",
                m.output, m.t_s, m.sigmas, m.error, m.sigma
            );
            if m.sigmas > 3.0 {
                misses.push(format!("{file}: {m:?}"));
            }
        }
    }
    assert!(misses.is_empty(), "{misses:#?}");
}

/// The drives that start loaded, with no boarding seen: the allocation
/// cannot tell some patterns apart (a child on the rear seat or a bag in
/// the boot weigh alike and differ by tens of kg·m² in Izz), so the
/// published sigmas are the mixture's over the patterns near the best
/// (crates/estimator/src/vehicle_model.rs, `ambiguity`). Before it,
/// configuration F's Ixx was 4.3 of the best pattern's own sigmas off at
/// 166 s (−12.0 kg·m², sigma 2.8) and hard braking's Izz 3.5 (+113, sigma
/// 32).
#[test]
fn the_reference_vehicles_valid_heights_lie_within_three_sigma() {
    let (input, output) = reference_dbs();
    check(&Config::reference(), "tests/scenarios", &input, &output);
}

/// The load changes with every door shut (tests/scenarios/height: a roof
/// box and bicycles lifted on, a trailer coupled, refuelling) and a cargo
/// box on a seat with its belt open, on the reference vehicle as shipped
/// (no roof or hitch point: the roof and trailer loads stay unexplained and
/// their height is not VALID).
#[test]
fn the_door_shut_loads_valid_heights_lie_within_three_sigma() {
    let (input, output) = reference_dbs();
    check(
        &Config::reference(),
        "tests/scenarios/height",
        &input,
        &output,
    );
}

/// On the reference vehicle as shipped (no roof or hitch point), the roof
/// box, the bicycles and the trailer's nose load, put on with every door
/// shut, stay unexplained: the mass is weighed (within 0.3 %) and VALID,
/// the height and moments CONVERGING with `unexplained_load` at the end.
/// The refuelled tank (7 L to 70 L, read by the gauge) is weighed and
/// VALID, height and all, within 2 s of the driver's door closing.
#[test]
fn door_shut_loads_without_a_point_leave_the_height_converging_and_refuelling_is_valid() {
    use inertiad::estimator::estimate::{EstimateState, StateReason};
    let (input, output) = reference_dbs();
    let config = Config::reference();
    for file in [
        "tests/scenarios/height/roof_box_doors_shut.toml",
        "tests/scenarios/height/bicycles_roof_rack.toml",
        "tests/scenarios/height/tow_bar_75kg.toml",
        "tests/scenarios/height/refuelling.toml",
    ] {
        let r = run_scenario(
            &config,
            &input,
            &output,
            &scenario(file),
            AllocatorChoice::Exact,
        )
        .unwrap();
        let e = &r.last;
        println!(
            "{file}: mass {:+.2} %, {:?}/{:?}, height {:?}/{:?}, VALID {:?} s after the last change",
            r.errors.mass.relative_percent,
            e.state,
            e.reason,
            e.height_state,
            e.height_reason,
            r.converged_after_s
        );
        assert!(r.errors.mass.relative_percent.abs() <= 0.3, "{file}");
        assert_eq!(e.state, EstimateState::Valid, "{file}");
        if file.ends_with("refuelling.toml") {
            assert_eq!(e.height_state, EstimateState::Valid, "{file}");
            assert!(r.converged_after_s.is_some_and(|t| t <= 2.0), "{file}");
        } else {
            assert_eq!(e.height_state, EstimateState::Converging, "{file}");
            assert_eq!(
                e.height_reason,
                Some(StateReason::UnexplainedLoad),
                "{file}"
            );
        }
    }
}

#[test]
fn the_boarding_drives_valid_heights_lie_within_three_sigma() {
    let (input, output) = reference_dbs();
    check(
        &Config::reference(),
        "tests/scenarios/boarding",
        &input,
        &output,
    );
}

/// The MPV's seven seats and its boot: the same mixture over the patterns
/// near the best (before it the family's Izz was 22 of the best pattern's
/// sigmas off at 114 s, −139 kg·m² on a sigma of 6.2), and the height's
/// own steadiness (crates/estimator/src/height.rs, `HeightSteadiness`): at
/// the onset of each 9 m/s² stop the allocation reads the second-row
/// passenger on the third row for a few updates while the mass stands
/// (Izz +190 kg·m², 6.6 sigma), and those updates are not VALID.
#[test]
fn the_mpvs_valid_heights_lie_within_three_sigma() {
    let file = |p: &str| repo(p).display().to_string();
    let text = |p: &str| std::fs::read_to_string(repo(p)).unwrap();
    let config =
        Config::from_toml_str(&text("config/mpv7.toml"), &file("config/mpv7.toml")).unwrap();
    let input = Database::from_dbc_str(&text("dbc/mpv7_vehicle.dbc"), "mpv7_vehicle.dbc").unwrap();
    let output =
        Database::from_dbc_str(&text("dbc/mpv7_inertiad.dbc"), "mpv7_inertiad.dbc").unwrap();
    check(&config, "tests/scenarios/mpv7", &input, &output);
}

/// The reference vehicle with a roof rack configured (`[allocation.roof]`
/// as docs/new-vehicle.md describes it: top 1.50 m, a load's COG 0.24 m
/// above it to 0.10 m) and its empty roll gain calibrated on the driver's
/// drive (tests/scenarios/roll/calibration_driver.toml), as `calibrate`
/// would learn it.
fn with_roof_rack() -> Config {
    use inertiad::estimator::{Estimator, moment_balance};
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::SeedableRng;
    let path = repo("config/inertiad.toml");
    let text = std::fs::read_to_string(&path).unwrap()
        + r#"
[allocation.roof]
top_height_m = 1.50
center_m = [1.40, 0.0]
size_m = [1.6, 1.0]
load_cog_above_top_m = 0.24
load_cog_sigma_m = 0.10
prior = [
  { kind = "normal", label = "roof load", weight = 0.2, mean_kg = 40.0, sigma_kg = 20.0, min_kg = 2.0, max_kg = 100.0 },
  { kind = "empty", weight = 0.8 },
]
"#;
    let config = Config::from_toml_str(&text, &path.display().to_string()).unwrap();
    let file = "tests/scenarios/roll/calibration_driver.toml";
    let s = Scenario::from_toml_str(&std::fs::read_to_string(repo(file)).unwrap(), file).unwrap();
    let sim = inertiad::sim::Simulation::new(&config, &s).unwrap();
    let mut est = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(7)).unwrap();
    let period = config.estimator.update_period_s;
    let (mut next, mut last) = (period, None);
    for r in sim.run(0) {
        #[allow(clippy::cast_precision_loss)]
        let t = r.t_ns as f64 * 1e-9;
        while t >= next {
            last = Some(est.update(next));
            next += period;
        }
        est.handle_sample(t, r.value.sample);
    }
    let e = last.unwrap();
    let known =
        moment_balance::sprung_cog_height_m(est.model().geometry(), e.vehicle_mass_kg, e.cog_z_m);
    let (gain, sigma) = est.roll_observer().roll_gain_for(known).unwrap();
    config
        .modified(|c| {
            c.suspension.kinematics.empty_roll_gain = Some(gain);
            c.suspension.kinematics.empty_roll_gain_sigma = sigma;
        })
        .unwrap()
}

/// The roof-load targets of docs/validation.md on `scenario`: mass within
/// 0.3 %, COG z within 1 %, Ixx within 2 %, every other COG coordinate and
/// moment within 1 %, and no VALID height beyond 3 sigmas; `Err` lists the
/// misses.
fn roof_targets(config: &Config, name: &str, scenario: &Scenario) -> Result<(), String> {
    let (input, output) = reference_dbs();
    let r = run_scenario(config, &input, &output, scenario, AllocatorChoice::Exact).unwrap();
    let e = &r.errors;
    let mut misses = Vec::new();
    let names = ["COG x", "COG y", "COG z", "Ixx", "Iyy", "Izz"];
    let limits = [1.0, 1.0, 1.0, 2.0, 1.0, 1.0];
    let values = e.cog.iter().chain(&e.inertia).map(|v| v.relative_percent);
    println!(
        "{name}: mass {:+.2} %, {}",
        e.mass.relative_percent,
        names
            .iter()
            .zip(values.clone())
            .map(|(n, v)| format!("{n} {v:+.2} %"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if e.mass.relative_percent.abs() > 0.3 {
        misses.push(format!("mass {:+.2} %", e.mass.relative_percent));
    }
    for ((n, v), limit) in names.iter().zip(values).zip(limits) {
        if v.abs() > limit {
            misses.push(format!("{n} {v:+.2} % beyond {limit} %"));
        }
    }
    if let Some(m) = r.worst_height.as_ref().filter(|m| m.sigmas > 3.0) {
        misses.push(format!("{m:?}"));
    }
    println!("  worst VALID height: {:?}", r.worst_height);
    if misses.is_empty() {
        Ok(())
    } else {
        Err(format!("{name}: {misses:?}"))
    }
}

fn scenario(file: &str) -> Scenario {
    Scenario::from_toml_str(&std::fs::read_to_string(repo(file)).unwrap(), file).unwrap()
}

/// With a roof rack configured and the roll gain calibrated: the roof box
/// (55 kg at 1.74 m) and the bicycles (34 kg at 2.0 m), put on with every
/// door shut before the people board (tests/scenarios/height) or aboard
/// from the start (tests/scenarios/roll), within the roof-load targets.
#[test]
fn with_a_roof_rack_the_roof_box_and_the_bicycles_meet_the_roof_load_targets() {
    let config = with_roof_rack();
    let misses: Vec<String> = [
        "tests/scenarios/height/roof_box_doors_shut.toml",
        "tests/scenarios/height/bicycles_roof_rack.toml",
        "tests/scenarios/roll/roof_box_55kg.toml",
        "tests/scenarios/roll/bicycles_34kg.toml",
    ]
    .into_iter()
    .filter_map(|f| roof_targets(&config, f, &scenario(f)).err())
    .collect();
    assert!(misses.is_empty(), "{misses:#?}");
}

/// The roof box's drive with the load's mass and height at the corners of
/// the targets' range (30–80 kg, 1.6–2.1 m) and its middle. Before the
/// observer has measured it, the roof load's height is where a rack's load
/// can stand (the rack's top to 0.6 m above it), so the height is not VALID
/// at the first corner (31 s), where it was about 4 sigma off for the loads
/// at 2.1 m; the observer then moves the load whole (the rack carries it),
/// which brings 80 kg at 1.6 m from Ixx +2.10 % within its 2 %.
#[test]
fn with_a_roof_rack_roof_loads_of_30_to_80_kg_at_1_6_to_2_1_m_meet_the_targets() {
    let config = with_roof_rack();
    let file = "tests/scenarios/height/roof_box_doors_shut.toml";
    let text = std::fs::read_to_string(repo(file)).unwrap();
    let mut misses = Vec::new();
    for (mass, z) in [
        (30.0, 1.6),
        (30.0, 2.1),
        (80.0, 1.6),
        (80.0, 2.1),
        (55.0, 1.85),
    ] {
        let varied = text
            .replace("mass_kg = 55.0", &format!("mass_kg = {mass:.1}"))
            .replace(
                "centre_m = [1.30, 0.00, 1.74]",
                &format!("centre_m = [1.30, 0.00, {z:.2}]"),
            );
        assert_ne!(varied, text);
        let s = Scenario::from_toml_str(&varied, file).unwrap();
        if let Err(m) = roof_targets(&config, &format!("{mass} kg at {z} m"), &s) {
            misses.push(m);
        }
    }
    assert!(misses.is_empty(), "{misses:#?}");
}

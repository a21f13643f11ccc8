//! Tests against independent expectations: hand calculations, closed forms
//! computed here with nalgebra, and the paper's loading configurations
//! (Table 3) on the reference vehicle (`docs/reference-vehicle.md`).

use super::*;
use nalgebra::{DMatrix, DVector, Matrix3};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The reference vehicle's points, for the fixtures below.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Driver,
    FrontPassenger,
    RearLeft,
    RearCenter,
    RearRight,
    Luggage,
    Fuel,
}
use Kind::*;

impl Kind {
    fn name(self) -> String {
        format!("{self:?}")
    }
}

// ---------------------------------------------------------------- fixtures

/// Occupant COG 0.12 m forward of the H-point, internal frame
/// x = −x_rear + 0.12 (H-points 1.500 m and 2.380 m behind the front axle);
/// luggage at its floor centre (3.600 m); fuel at the tank centre (2.550 m).
const POSITIONS: [(Kind, f64, f64); 7] = [
    (Driver, -1.38, 0.37),
    (FrontPassenger, -1.38, -0.37),
    (RearLeft, -2.26, 0.40),
    (RearCenter, -2.26, 0.0),
    (RearRight, -2.26, -0.40),
    (Luggage, -3.60, 0.0),
    (Fuel, -2.55, 0.0),
];

fn adult(w: f64) -> PriorComponent {
    PriorComponent::gaussian(w, 78.0, 14.0, 35.0, 160.0)
}

fn child(w: f64) -> PriorComponent {
    PriorComponent::gaussian(w, 25.0, 8.0, 9.0, 45.0)
}

/// The priors of the tests. Luggage is N(40, 35) on [1, 150]: the scenarios'
/// luggage is 10–100 kg and a prior must cover the population it is used on
/// (with N(20, 20), 100 kg is a 4σ event and the MAP rightly prefers two
/// children in the rear and lighter luggage).
fn prior_of(kind: Kind) -> Vec<PriorComponent> {
    match kind {
        Driver => vec![adult(1.0)],
        FrontPassenger => vec![PriorComponent::empty(0.5), adult(0.4), child(0.1)],
        RearLeft | RearCenter | RearRight => {
            vec![PriorComponent::empty(0.6), adult(0.25), child(0.15)]
        }
        Luggage => vec![
            PriorComponent::empty(0.5),
            PriorComponent::gaussian(0.5, 40.0, 35.0, 1.0, 150.0),
        ],
        Fuel => vec![PriorComponent::gaussian(1.0, 0.0, 10.0, -26.0, 26.0)],
    }
}

fn reference_points(with_fuel: bool) -> Vec<AllocationPoint> {
    POSITIONS[..if with_fuel { 7 } else { 6 }]
        .iter()
        .map(|&(kind, x_m, y_m)| AllocationPoint {
            name: kind.name(),
            kind: PointKind::of_name(&kind.name()),
            x_m,
            y_m,
            prior: prior_of(kind),
        })
        .collect()
}

/// R from independent corner-force errors of 1.5 kg (σ_F/g) per corner:
/// m = ΣF/g, M_x = −WB·(F_RL + F_RR)/g, M_y = ±(t/2)·F/g with WB 2.85 m and
/// tracks 1.60/1.58 m: σ_m = 3 kg, σ_Mx = 6.05 kg·m, σ_My = 2.38 kg·m, m and
/// M_x correlated −0.71.
fn reference_r() -> Matrix3<f64> {
    let j = nalgebra::Matrix3x4::new(
        1.0, 1.0, 1.0, 1.0, //
        0.0, 0.0, -2.85, -2.85, //
        0.80, -0.80, 0.79, -0.79,
    );
    1.5 * 1.5 * j * j.transpose()
}

/// b = A·m exactly (eqs. 3–5), with R = `reference_r()`.
fn measure(points: &[AllocationPoint], masses: &[f64]) -> PayloadMeasurement {
    let mut b = [0.0; 3];
    for (p, m) in points.iter().zip(masses) {
        b[0] += m;
        b[1] += m * p.x_m;
        b[2] += m * p.y_m;
    }
    PayloadMeasurement {
        mass_kg: b[0],
        moment_x_kgm: b[1],
        moment_y_kgm: b[2],
        covariance: reference_r(),
    }
}

/// `measure` plus noise drawn from N(0, R).
fn measure_noisy(
    points: &[AllocationPoint],
    masses: &[f64],
    rng: &mut ChaCha8Rng,
) -> PayloadMeasurement {
    let mut m = measure(points, masses);
    let l = m.covariance.cholesky().unwrap().l();
    let z = nalgebra::Vector3::from_fn(|_, _| {
        // Box–Muller: test code, libm is fine here.
        let (u, v): (f64, f64) = (rng.random(), rng.random());
        (-2.0 * libm::log(1.0 - u)).sqrt() * libm::cos(std::f64::consts::TAU * v)
    });
    let e = l * z;
    m.mass_kg += e[0];
    m.moment_x_kgm += e[1];
    m.moment_y_kgm += e[2];
    m
}

/// A configuration of Table 3 with masses drawn from the scenario ranges:
/// adults 70–100 kg, children 15–35 kg, luggage 10–100 kg. Returns the six
/// seat/luggage masses.
fn table3(config: char, rng: &mut ChaCha8Rng) -> [f64; 6] {
    let mut adult = || rng.random_range(70.0..100.0);
    let (d, fp, rl) = (adult(), adult(), adult());
    let mut child = || rng.random_range(15.0..35.0);
    let (c1, c2, c3) = (child(), child(), child());
    let luggage = rng.random_range(10.0..100.0);
    match config {
        'A' => [d, 0.0, 0.0, 0.0, 0.0, 0.0],
        'B' => [d, 0.0, 0.0, 0.0, 0.0, luggage],
        'C' => [d, fp, 0.0, 0.0, 0.0, 0.0],
        'D' => [d, fp, rl, 0.0, 0.0, 0.0],
        'E' => [d, fp, c1, c2, c3, 0.0],
        'F' => [d, fp, c1, c2, c3, luggage],
        _ => unreachable!(),
    }
}

/// Components of `prior_of` in the caller's order.
const EMPTY: u8 = 0;
const ADULT: u8 = 1;
const LUGGAGE: u8 = 1;

/// The true pattern of a Table 3 allocation (A–D: adults, luggage).
fn true_components(masses: &[f64; 6]) -> [u8; 6] {
    let mut c = [EMPTY; 6];
    c[0] = 0; // the driver's only component: adult
    for i in 1..5 {
        if masses[i] > 0.0 {
            c[i] = ADULT;
        }
    }
    if masses[5] > 0.0 {
        c[5] = LUGGAGE;
    }
    c
}

/// The MAP of one pattern without bounds, from the closed form
/// m = μ + Σ·Aᵀ·(A·Σ·Aᵀ + R)⁻¹·(b − A·μ) (nalgebra, dynamic sizes):
/// an implementation independent of the solvers'.
fn closed_form_map(
    points: &[AllocationPoint],
    components: &[u8],
    meas: &PayloadMeasurement,
) -> Vec<f64> {
    let occupied: Vec<(usize, f64, f64)> = components
        .iter()
        .enumerate()
        .filter_map(|(i, &c)| match points[i].prior[c as usize] {
            PriorComponent::Gaussian {
                mean_kg, sigma_kg, ..
            } => Some((i, mean_kg, sigma_kg)),
            PriorComponent::Empty { .. } => None,
        })
        .collect();
    let k = occupied.len();
    let a = DMatrix::from_fn(3, k, |r, c| {
        let p = &points[occupied[c].0];
        [1.0, p.x_m, p.y_m][r]
    });
    let mu = DVector::from_fn(k, |i, _| occupied[i].1);
    let sigma = DMatrix::from_diagonal(&DVector::from_fn(k, |i, _| libm::pow(occupied[i].2, 2.0)));
    let r = DMatrix::from_fn(3, 3, |i, j| meas.covariance[(i, j)]);
    let b = DVector::from_vec(vec![meas.mass_kg, meas.moment_x_kgm, meas.moment_y_kgm]);
    let s = &a * &sigma * a.transpose() + r;
    let m = &mu + &sigma * a.transpose() * s.try_inverse().unwrap() * (b - &a * &mu);
    let mut out = vec![0.0; points.len()];
    for (j, &(i, ..)) in occupied.iter().enumerate() {
        out[i] = m[j];
    }
    out
}

// ------------------------------------------------------- hand calculations

fn single_point(prior: PriorComponent) -> Vec<AllocationPoint> {
    vec![AllocationPoint {
        name: Driver.name(),
        kind: PointKind::of_name(&Driver.name()),
        x_m: -1.38,
        y_m: 0.37,
        prior: vec![prior],
    }]
}

/// One occupied Gaussian point, a = (1, −1.38, 0.37), prior N(78, 14²),
/// R = diag(9, 36, 4), b = (82, −110.4, 29.6). By hand, in information form
/// (the closed form m = μ + σ²aᵀ(σ²aaᵀ + R)⁻¹(b − aμ) reduces to it):
///   aᵀR⁻¹a = 1/9 + 1.9044/36 + 0.1369/4 = 0.111111 + 0.052900 + 0.034225 = 0.198236
///   aᵀR⁻¹b = 82/9 + 152.352/36 + 10.952/4 = 9.111111 + 4.232 + 2.738 = 16.081111
///   m = (78/196 + 16.081111)/(1/196 + 0.198236) = 16.479070/0.203338 = 81.0427 kg
///   σ = 1/√0.203338 = 2.21764 kg.
/// Tolerance 1e-4 kg: the hand arithmetic's six digits.
#[test]
fn hand_calculated_single_point() {
    let points = single_point(PriorComponent::gaussian(1.0, 78.0, 14.0, 35.0, 160.0));
    let meas = PayloadMeasurement {
        mass_kg: 82.0,
        moment_x_kgm: -110.4,
        moment_y_kgm: 29.6,
        covariance: Matrix3::from_diagonal(&nalgebra::Vector3::new(9.0, 36.0, 4.0)),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for alloc in [
        ExactAllocator::new(&points).unwrap().allocate(&meas),
        MonteCarloAllocator::new(&points, 10)
            .unwrap()
            .allocate(&meas, &mut rng),
    ] {
        assert!(
            (alloc.masses_kg[0] - 81.0427).abs() < 1e-4,
            "{}",
            alloc.masses_kg[0]
        );
        assert!(
            (alloc.sigma_kg[0] - 2.21764).abs() < 1e-4,
            "{}",
            alloc.sigma_kg[0]
        );
        assert_eq!(alloc.status, AllocationStatus::Estimated);
    }
}

/// Eqs. (3)–(5) as equality constraints (R = 0) with three occupied points
/// in general position: the system is square, so m = A⁻¹·b whatever the
/// prior — 85, 70 and 40 kg back. Tolerance 1e-5 kg: the solver adds a
/// numerical jitter of ≤ 2e-7 kg² to R, whose pull on m is below 1e-7 kg.
#[test]
fn equality_constraints_three_points() {
    let points: Vec<_> = [
        (Driver, -1.38, 0.37),
        (FrontPassenger, -1.38, -0.37),
        (Luggage, -3.6, 0.0),
    ]
    .into_iter()
    .map(|(kind, x_m, y_m)| AllocationPoint {
        name: kind.name(),
        kind: PointKind::of_name(&kind.name()),
        x_m,
        y_m,
        prior: vec![PriorComponent::gaussian(1.0, 60.0, 30.0, 1.0, 200.0)],
    })
    .collect();
    let mut meas = measure(&points, &[85.0, 70.0, 40.0]);
    meas.covariance = Matrix3::zeros();
    let a = ExactAllocator::new(&points).unwrap().allocate(&meas);
    for (got, want) in a.masses().iter().zip([85.0, 70.0, 40.0]) {
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    }
    // Fully determined: the posterior variance vanishes with R.
    assert!(
        a.sigma_kg[..3].iter().all(|s| *s < 1e-2),
        "{:?}",
        a.sigma_kg
    );
}

/// A child's prior [9, 45] kg and data that say 60 kg: the MAP sits on the
/// bound, exactly (1e-12 kg).
#[test]
fn bound_is_respected_single_point() {
    let points = single_point(child(1.0));
    let meas = PayloadMeasurement {
        covariance: reference_r(),
        ..measure(&single_point(child(1.0)), &[60.0])
    };
    let a = ExactAllocator::new(&points).unwrap().allocate(&meas);
    assert!((a.masses_kg[0] - 45.0).abs() < 1e-12, "{}", a.masses_kg[0]);
}

/// Two occupied points (driver, luggage) and a payload that wants −5 kg of
/// luggage: the active-set solution (luggage on its 1 kg bound, driver
/// re-optimised) is checked against an independent brute force: the
/// objective ½Σz² + ½rᵀR⁻¹r (nalgebra) on a 0.01 kg grid around it is
/// nowhere lower (within 1e-9 for rounding).
#[test]
fn active_set_matches_brute_force() {
    let points = vec![
        AllocationPoint {
            name: Driver.name(),
            kind: PointKind::of_name(&Driver.name()),
            x_m: -1.38,
            y_m: 0.37,
            prior: vec![adult(1.0)],
        },
        AllocationPoint {
            name: Luggage.name(),
            kind: PointKind::of_name(&Luggage.name()),
            x_m: -3.6,
            y_m: 0.0,
            prior: vec![PriorComponent::gaussian(1.0, 40.0, 35.0, 1.0, 150.0)],
        },
    ];
    let meas = measure(&points, &[88.0, -5.0]);
    let a = ExactAllocator::new(&points).unwrap().allocate(&meas);
    assert_eq!(a.masses_kg[1], 1.0, "luggage on its bound");
    let r_inv = meas.covariance.try_inverse().unwrap();
    let f = |d: f64, l: f64| {
        let r = nalgebra::Vector3::new(
            meas.mass_kg - d - l,
            meas.moment_x_kgm + 1.38 * d + 3.6 * l,
            meas.moment_y_kgm - 0.37 * d,
        );
        0.5 * (libm::pow((d - 78.0) / 14.0, 2.0) + libm::pow((l - 40.0) / 35.0, 2.0))
            + 0.5 * (r.transpose() * r_inv * r)[0]
    };
    let best = f(a.masses_kg[0], a.masses_kg[1]);
    for i in -300..=300 {
        for j in 0..=300 {
            let (d, l) = (
                a.masses_kg[0] + 0.01 * f64::from(i),
                1.0 + 0.01 * f64::from(j),
            );
            assert!(f(d, l) >= best - 1e-9, "({d}, {l}) beats the solver");
        }
    }
}

// ------------------------------------------------- the paper's Table 3

/// Runs `n` random mass sets of each configuration A–D through the exact
/// solver and checks them (see the three tests below); `min_rate` is the
/// least fraction of true patterns recovered, per configuration.
fn check_recovery(with_fuel: bool, noisy: bool, n: usize, seed: u64, min_rate: [f64; 4]) {
    let points = reference_points(with_fuel);
    let exact = ExactAllocator::new(&points).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut misses = Vec::new();
    for (ci, config) in ['A', 'B', 'C', 'D'].into_iter().enumerate() {
        let mut missed = 0_u32;
        for _ in 0..n {
            let seats = table3(config, &mut rng);
            let mut truth = vec![0.0; points.len()];
            truth[..6].copy_from_slice(&seats);
            if with_fuel {
                truth[6] = rng.random_range(-20.0..20.0);
            }
            let meas = if noisy {
                measure_noisy(&points, &truth, &mut rng)
            } else {
                measure(&points, &truth)
            };
            let a = exact.allocate(&meas);
            let what = format!("{config} {truth:.1?} -> {:.1?}", a.masses());
            // Whatever the pattern: the payload is explained and the total
            // is right: within 3 kg without noise, within 4.5 posterior
            // sigmas of the total with noise (a 4.5σ miss has probability
            // 7e-6 per case).
            assert_eq!(a.status, AllocationStatus::Estimated, "{what}");
            let total_err = (a.total_kg() - truth.iter().sum::<f64>()).abs();
            let total_sd = a.covariance.iter().flatten().sum::<f64>().sqrt();
            assert!(
                if noisy {
                    total_err <= 4.5 * total_sd
                } else {
                    total_err < 3.0
                },
                "{what}"
            );
            if a.components[..6] != true_components(&seats) {
                missed += 1;
                misses.push(what);
                continue;
            }
            if !noisy && !with_fuel {
                let closed = closed_form_map(&points, &a.components[..points.len()], &meas);
                for i in 0..points.len() {
                    assert!(
                        (a.masses_kg[i] - closed[i]).abs() < 1e-6,
                        "{what}: closed form {closed:?}"
                    );
                }
            }
            for i in 0..points.len() {
                let err = (a.masses_kg[i] - truth[i]).abs();
                let k = if noisy { 4.5 } else { 3.0 };
                assert!(
                    err <= k * a.sigma_kg[i] + 1e-9,
                    "{what}: point {i} off by {err}"
                );
                if !noisy && !with_fuel {
                    assert!(err < 5.0, "{what}: point {i} off by {err}");
                }
            }
        }
        // Identifiable up to the noise: see the tests' docs for the rates.
        let rate = 1.0 - f64::from(missed) / n as f64;
        assert!(
            rate >= min_rate[ci],
            "{config}: pattern recovered in {rate:.2} of cases: {misses:#?}"
        );
    }
}

/// Configurations A–D (one to three adults, luggage), 50 random mass sets
/// each, b = A·m exactly. What is identifiable: these patterns are over- or
/// exactly determined by eqs. (3)–(5), so the true pattern is recovered —
/// except where another pattern explains b within R. The one to know: a
/// rear-row occupant is, in (m_p, M_x), the same as 60 % of its mass on the
/// front row and 40 % in the boot (x = −2.26 between −1.38 and −3.60), so
/// only M_y (σ = 2.4 kg·m) tells "heavy driver + bag" from "lighter driver +
/// child behind" (98 + 10 kg vs 81 + 25 kg). Observed over 200 sets each:
/// A, B, C 100 %, D 99 %. Asserted: at least 95 % per configuration; when
/// recovered, the masses equal the closed-form MAP of the pattern
/// (nalgebra, 1e-6 kg: same formula, two implementations) and lie within 3
/// posterior sigmas and 5 kg of the truth (noise-free b, so the only error
/// is the prior's pull P·Σ⁻¹·(μ − m), at most (5.4/14)²·22 ≈ 3.3 kg for a
/// 100 kg occupant in D); always, the payload is explained (status
/// Estimated) and the total is within 3 kg.
#[test]
fn table3_a_to_d_recover_pattern_and_masses() {
    check_recovery(false, false, 50, 2011, [0.95; 4]);
}

/// The same with measurement noise drawn from R: the M_y discrimination
/// above now decides B in only 84 % of cases (observed over 200 sets: A
/// 99.5 %, B 84.5 %, C 97 %, D 99 %). Asserted: at least 90 % (B: 70 %);
/// recovered masses within 4.5 posterior sigmas; total within 4.5 posterior
/// sigmas of the total.
#[test]
fn table3_a_to_d_with_noise() {
    check_recovery(false, true, 50, 1949, [0.9, 0.7, 0.9, 0.9]);
}

/// Fuel as a 7th point, N(0, 10) on [−26, 26] kg (relative to the half tank
/// of the empty data), true fuel −20…+20 kg, on configurations A–D, no
/// noise. The tank (x = −2.55 m, centre line) is 0.29 m behind the rear
/// row: 20 kg of extra fuel moves M_x by 5.8 kg·m from a 20 kg rear-centre
/// occupant, within σ_Mx = 6 kg·m, so extra fuel and a child in the rear
/// centre are the same payload to eqs. (3)–(5). Observed over 200 sets: A
/// 98.5 %, B 95.5 %, C 91 %, D 92.5 % (misses: fuel above +13 kg read as
/// "child in the rear centre, fuel ≈ 0"). Asserted: at least 85 % (C, D:
/// 80 %), and then every mass, fuel included, within 3 posterior sigmas;
/// always, payload explained and total within 3 kg.
#[test]
fn fuel_as_a_seventh_point() {
    check_recovery(true, false, 50, 35, [0.85, 0.85, 0.8, 0.8]);
}

/// Configuration E (two adults in front, three children in the rear). What
/// the three equations identify: with the luggage empty, eqs. (3) and (4)
/// with two distinct row positions pin the front-row and rear-row sums; the
/// split within the rows is one lateral moment (5) for two unknown splits,
/// so it is the prior's call. Three children are not identifiable either:
/// (25, 25, 25) kg and one 75 kg adult in the centre give the same b (see
/// `three_children_or_one_adult_is_the_priors_call`), and with these priors
/// (rear adult 0.25, child 0.15 per seat) the single adult wins. Asserted:
/// adults in front, luggage empty, rear row occupied, row sums within 3
/// posterior sigmas and 5 kg, each front adult within 3 posterior sigmas.
#[test]
fn table3_e_rows_are_identified() {
    let points = reference_points(false);
    let exact = ExactAllocator::new(&points).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..15 {
        let truth = table3('E', &mut rng);
        let a = exact.allocate(&measure(&points, &truth));
        assert_eq!(
            a.components[..2],
            [0, ADULT],
            "{truth:?} -> {:?}",
            a.masses()
        );
        assert_eq!(a.components[5], EMPTY);
        assert!(a.occupied[2..5].iter().any(|&o| o));
        for (rows, what) in [(0..2, "front"), (2..5, "rear")] {
            let sum: f64 = a.masses_kg[rows.clone()].iter().sum();
            let want: f64 = truth[rows.clone()].iter().sum();
            let var: f64 = rows
                .clone()
                .flat_map(|i| rows.clone().map(move |j| (i, j)))
                .map(|(i, j)| a.covariance[i][j])
                .sum();
            let err = (sum - want).abs();
            assert!(
                err <= 3.0 * var.sqrt() && err < 5.0,
                "{what} row {sum} vs {want} ({truth:?})"
            );
        }
        for i in 0..2 {
            assert!(
                (a.masses_kg[i] - truth[i]).abs() <= 3.0 * a.sigma_kg[i],
                "{i}: {truth:?} -> {:?}",
                a.masses()
            );
        }
    }
}

/// Configuration F (E plus luggage): with three occupied row positions
/// (front, rear, luggage) and two longitudinal equations, moving Δ kg out of
/// the rear row into 0.60·Δ front and 0.40·Δ luggage leaves (m_p, M_x)
/// unchanged, so not even the row sums are identifiable; the paper's own
/// largest errors are in F (Table 4). Asserted: the allocation reproduces
/// the payload — total mass within 1 kg and residual inside the
/// measurement's χ² bound (status Estimated) — and the masses respect
/// their bounds.
#[test]
fn table3_f_reproduces_the_payload() {
    let points = reference_points(false);
    let exact = ExactAllocator::new(&points).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for _ in 0..15 {
        let truth = table3('F', &mut rng);
        let a = exact.allocate(&measure(&points, &truth));
        assert_eq!(a.status, AllocationStatus::Estimated);
        assert!((a.total_kg() - truth.iter().sum::<f64>()).abs() < 1.0);
        assert_bounds(&points, &a);
    }
}

/// Three 25 kg children in the rear and one 75 kg adult in the rear centre
/// give the same b to the last bit of arithmetic (same row, symmetric), so
/// no solver can tell them apart: the prior decides. With the default
/// priors the adult wins; with a prior that expects children (child 0.5,
/// adult 0.05 per rear seat) the three children win. Both explain b.
#[test]
fn three_children_or_one_adult_is_the_priors_call() {
    let points = reference_points(false);
    let children = measure(&points, &[80.0, 75.0, 25.0, 25.0, 25.0, 0.0]);
    let one_adult = measure(&points, &[80.0, 75.0, 0.0, 75.0, 0.0, 0.0]);
    assert!((children.mass_kg - one_adult.mass_kg).abs() < 1e-12);
    assert!((children.moment_x_kgm - one_adult.moment_x_kgm).abs() < 1e-12);
    assert!((children.moment_y_kgm - one_adult.moment_y_kgm).abs() < 1e-12);

    let a = ExactAllocator::new(&points).unwrap().allocate(&children);
    assert_eq!(a.components[2..5], [EMPTY, ADULT, EMPTY]);

    let mut family = points.clone();
    for p in &mut family[2..5] {
        p.prior = vec![PriorComponent::empty(0.45), adult(0.05), child(0.5)];
    }
    let a = ExactAllocator::new(&family).unwrap().allocate(&children);
    assert_eq!(a.components[2..5], [2, 2, 2], "{:?}", a.masses());
    for p in &a.masses_kg[2..5] {
        assert!((p - 25.0).abs() < 3.0, "{:?}", a.masses());
    }
    assert_eq!(a.status, AllocationStatus::Estimated);
}

// ------------------------------------------- Monte Carlo against exact

/// Monte Carlo (10,000 experiments, seed 1) and exact on the same payloads,
/// all six configurations: the exact solver is the global maximum of the
/// shared objective, so J_mc ≤ J_exact (1e-9 for rounding); the same
/// pattern; masses within 0.5 posterior sigma + 0.5 kg (the best of ~60
/// experiments in the winning pattern lands that close; patterns of up to
/// three occupied points are solved in closed form and agree to rounding),
/// and J within 0.5 nats.
#[test]
fn monte_carlo_matches_exact_on_table3() {
    let points = reference_points(false);
    let exact = ExactAllocator::new(&points).unwrap();
    let mc = MonteCarloAllocator::new(&points, 10_000).unwrap();
    let mut gen_rng = ChaCha8Rng::seed_from_u64(3);
    for config in ['A', 'B', 'C', 'D', 'E', 'F'] {
        for _ in 0..4 {
            let truth = table3(config, &mut gen_rng);
            let meas = measure(&points, &truth);
            let e = exact.allocate(&meas);
            let m = mc.allocate(&meas, &mut ChaCha8Rng::seed_from_u64(1));
            assert_close(&e, &m, &format!("{config} {truth:?}"));
        }
    }
}

fn assert_close(e: &Allocation, m: &Allocation, what: &str) {
    assert!(
        m.log_score <= e.log_score + 1e-9,
        "{what}: MC {} beats exact {}",
        m.log_score,
        e.log_score
    );
    assert!(
        e.log_score - m.log_score < 0.5,
        "{what}: J {} vs {}",
        m.log_score,
        e.log_score
    );
    assert_eq!(
        m.components,
        e.components,
        "{what}: {:?} vs {:?}",
        m.masses(),
        e.masses()
    );
    for i in 0..e.len {
        let tol = 0.5 * e.sigma_kg[i] + 0.5;
        assert!(
            (m.masses_kg[i] - e.masses_kg[i]).abs() <= tol,
            "{what} point {i}: {:?} vs {:?}",
            m.masses(),
            e.masses()
        );
    }
}

/// Same seed, same bits; the exact solver does not touch the generator.
#[test]
fn monte_carlo_is_deterministic() {
    let points = reference_points(true);
    let mc = MonteCarloAllocator::new(&points, 2_000).unwrap();
    let meas = measure(&points, &[74.0, 100.0, 31.0, 35.0, 20.0, 100.0, -12.0]);
    let bits = |a: &Allocation| {
        let mut v: Vec<u64> = a
            .masses_kg
            .iter()
            .chain(&a.sigma_kg)
            .map(|x| x.to_bits())
            .collect();
        v.push(a.log_score.to_bits());
        v.extend(a.covariance.iter().flatten().map(|x| x.to_bits()));
        v
    };
    let a = mc.allocate(&meas, &mut ChaCha8Rng::seed_from_u64(42));
    let b = mc.allocate(&meas, &mut ChaCha8Rng::seed_from_u64(42));
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.components, b.components);

    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let before = rng.clone();
    let _ = Allocator::exact(&points).unwrap().allocate(&meas, &mut rng);
    assert_eq!(rng, before);
}

/// Golden bits for seed 42 on configuration F with fuel: the promise is the
/// same bits on every platform (only IEEE basic operations, sqrt and the
/// libm crate are used), so this must pass unchanged on x86-64, AArch64,
/// ARMv7, glibc, musl, macOS and Windows. A deliberate change of the sampling or the objective
/// changes it (and every replay output): update it then, and only then.
#[test]
fn monte_carlo_golden_bits() {
    let points = reference_points(true);
    let mc = MonteCarloAllocator::new(&points, 1_000).unwrap();
    let meas = measure(&points, &[74.0, 100.0, 31.0, 35.0, 20.0, 100.0, -12.0]);
    let a = mc.allocate(&meas, &mut ChaCha8Rng::seed_from_u64(42));
    let got: Vec<String> = a
        .masses()
        .iter()
        .chain([&a.log_score])
        .map(|x| format!("{:016x}", x.to_bits()))
        .collect();
    println!("{got:?}");
    assert_eq!(got, GOLDEN);
}

const GOLDEN: [&str; 8] = [
    "40544c073c0abaa1",
    "40577c6930d5492c",
    "0000000000000000",
    "4052ca5a434e60b0",
    "0000000000000000",
    "4058afacec3cbb0b",
    "bff7a4716914e48a",
    "c032496a63ff5afc",
];

/// Ten other seeds: each still lands on the exact pattern, within the same
/// tolerances as above.
#[test]
fn monte_carlo_other_seeds_stay_close() {
    let points = reference_points(false);
    let exact = ExactAllocator::new(&points).unwrap();
    let mc = MonteCarloAllocator::new(&points, 10_000).unwrap();
    let meas = measure(&points, &[74.0, 100.0, 31.0, 35.0, 20.0, 60.0]);
    let e = exact.allocate(&meas);
    for seed in 100..110 {
        let m = mc.allocate(&meas, &mut ChaCha8Rng::seed_from_u64(seed));
        assert_close(&e, &m, &format!("seed {seed}"));
    }
}

// ------------------------------------------------------ robustness

fn assert_bounds(points: &[AllocationPoint], a: &Allocation) {
    assert_eq!(a.len, points.len());
    for (i, p) in points.iter().enumerate() {
        let m = a.masses_kg[i];
        assert!(m.is_finite() && a.sigma_kg[i].is_finite() && a.sigma_kg[i] >= 0.0);
        match p.prior[a.components[i] as usize] {
            PriorComponent::Empty { .. } => {
                assert!(m == 0.0 && !a.occupied[i] && a.sigma_kg[i] == 0.0);
            }
            PriorComponent::Gaussian { min_kg, max_kg, .. } => {
                assert!(
                    a.occupied[i] && (min_kg..=max_kg).contains(&m),
                    "point {i}: {m} outside [{min_kg}, {max_kg}]"
                );
            }
        }
    }
    assert!(a.log_score.is_finite());
    assert!(a.residual.iter().all(|r| r.is_finite()));
    assert!(a.covariance.iter().flatten().all(|c| c.is_finite()));
}

/// A payload of −300 kg: nothing explains it (fuel can remove at most 26
/// kg). The solvers still return the most probable allocation — everything
/// empty, the fuel at its lower bound — flagged Implausible, finite.
#[test]
fn unexplainable_payload_still_allocates() {
    let points = reference_points(true);
    let mut meas = measure(&points, &[0.0; 7]);
    meas.mass_kg = -300.0;
    meas.moment_x_kgm = 700.0;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for a in [
        Allocator::exact(&points).unwrap().allocate(&meas, &mut rng),
        Allocator::monte_carlo(&points, 1_000)
            .unwrap()
            .allocate(&meas, &mut rng),
    ] {
        assert_eq!(a.status, AllocationStatus::Implausible);
        assert_bounds(&points, &a);
        assert_eq!(
            a.occupied[..6],
            [true, false, false, false, false, false],
            "driver only: {:?}",
            a.masses()
        );
        assert_eq!(a.masses_kg[6], -26.0);
    }
}

/// NaN, infinite or absurd inputs and a covariance that is not positive
/// semi-definite: the prior's most probable pattern, flagged, finite.
#[test]
fn invalid_measurements_fall_back_to_the_prior() {
    let points = reference_points(true);
    let good = measure(&points, &[80.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let mut not_psd = good;
    not_psd.covariance[(1, 1)] = -5.0;
    let bad = [
        PayloadMeasurement {
            mass_kg: f64::NAN,
            ..good
        },
        PayloadMeasurement {
            moment_y_kgm: f64::INFINITY,
            ..good
        },
        PayloadMeasurement {
            moment_x_kgm: 1e300,
            ..good
        },
        PayloadMeasurement {
            covariance: Matrix3::from_element(f64::NAN),
            ..good
        },
        not_psd,
    ];
    let exact = ExactAllocator::new(&points).unwrap();
    let mc = MonteCarloAllocator::new(&points, 100).unwrap();
    for m in &bad {
        for a in [
            exact.allocate(m),
            mc.allocate(m, &mut ChaCha8Rng::seed_from_u64(1)),
        ] {
            assert_eq!(a.status, AllocationStatus::InvalidMeasurement);
            assert_bounds(&points, &a);
            assert_eq!(a.masses_kg[0], 78.0, "driver at the prior mean");
            assert_eq!(a.masses_kg[1..6], [0.0; 5]);
        }
    }
}

/// Branch and bound prunes: configuration A reaches a fraction of the 162
/// patterns, and the full load F still far from all of them with the
/// active-set solve in only a few.
#[test]
fn branch_and_bound_prunes() {
    let points = reference_points(false);
    let exact = ExactAllocator::new(&points).unwrap();
    let (_, a, _) =
        exact.allocate_with_stats(&measure(&points, &[85.0, 0.0, 0.0, 0.0, 0.0, 0.0]), 0.0);
    assert!(a.leaves < 40, "{a:?}");
    let (_, f, _) = exact.allocate_with_stats(
        &measure(&points, &[74.0, 100.0, 31.0, 35.0, 20.0, 100.0]),
        0.0,
    );
    assert!(f.leaves < 162 && f.bounded_solves < 10, "{f:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

    /// Random measurements — any payload mass and moments, any covariance
    /// J·Jᵀ·s (rank 0 to 3) — never panic, never NaN, always in bounds.
    #[test]
    fn random_measurements_are_safe(
        mass in -2000.0..3000.0_f64,
        mx in -10000.0..10000.0_f64,
        my in -3000.0..3000.0_f64,
        j in proptest::collection::vec(-3.0..3.0_f64, 9),
        scale in prop_oneof![Just(0.0), 1e-6..1e4_f64],
        fuel in any::<bool>(),
    ) {
        let points = reference_points(fuel);
        let jm = Matrix3::from_row_slice(&j);
        let meas = PayloadMeasurement { mass_kg: mass, moment_x_kgm: mx, moment_y_kgm: my, covariance: scale * jm * jm.transpose() };
        let e = ExactAllocator::new(&points).unwrap().allocate(&meas);
        assert_bounds(&points, &e);
        let m = MonteCarloAllocator::new(&points, 200).unwrap().allocate(&meas, &mut ChaCha8Rng::seed_from_u64(9));
        assert_bounds(&points, &m);
        if e.status != AllocationStatus::InvalidMeasurement {
            prop_assert!(m.log_score <= e.log_score + 1e-6 * e.log_score.abs().max(1.0));
        }
    }
}

/// The patterns near the best against an exhaustive enumeration: every
/// pattern of the six reference points (162) scored on its own, as the
/// exact allocator of single-component priors (its J less the pattern's
/// prior log weights, which a single component of weight 1 leaves out).
/// `allocate_near_best` must give the best of them (the same as
/// `allocate`) and then, best first, every other pattern within the
/// margin, at most `MAX_ALTERNATIVES`, with the same J (to 1e-6 nats: the
/// numerical jitter of R is the model's, which the single-component
/// models set apart, about 2e-8 nats here).
#[test]
fn the_patterns_near_the_best_are_those_an_exhaustive_enumeration_finds() {
    let points = reference_points(false);
    let exact = ExactAllocator::new(&points).unwrap();
    let normalised = |i: usize, c: usize| {
        let total: f64 = points[i].prior.iter().map(PriorComponent::weight).sum();
        (points[i].prior[c].weight() / total).ln()
    };
    for masses in [
        [78.0, 0.0, 25.0, 25.0, 25.0, 0.0],
        [74.0, 100.0, 31.0, 35.0, 20.0, 100.0],
        [80.0, 0.0, 0.0, 23.0, 0.0, 30.0],
    ] {
        let m = measure(&points, &masses);
        let mut all: Vec<(f64, Vec<u8>)> = Vec::new();
        let sizes: Vec<usize> = points.iter().map(|p| p.prior.len()).collect();
        let count: usize = sizes.iter().product();
        for code in 0..count {
            let mut rest = code;
            let mut pattern = Vec::new();
            let mut single = points.clone();
            let mut ln_p = 0.0;
            for (i, &n) in sizes.iter().enumerate() {
                let c = rest % n;
                rest /= n;
                pattern.push(u8::try_from(c).unwrap());
                let mut comp = points[i].prior[c];
                comp = match comp {
                    PriorComponent::Empty { .. } => PriorComponent::empty(1.0),
                    PriorComponent::Gaussian {
                        mean_kg,
                        sigma_kg,
                        min_kg,
                        max_kg,
                        ..
                    } => PriorComponent::gaussian(1.0, mean_kg, sigma_kg, min_kg, max_kg),
                };
                single[i].prior = vec![comp];
                ln_p += normalised(i, c);
            }
            let a = ExactAllocator::new(&single).unwrap().allocate(&m);
            all.push((a.log_score + ln_p, pattern));
        }
        all.sort_by(|a, b| b.0.total_cmp(&a.0));
        let margin = 4.5;
        let (best, near) = exact.allocate_near_best(&m, margin);
        assert_eq!(best, exact.allocate(&m), "the best is allocate's");
        assert_eq!(best.components[..6], all[0].1[..], "{masses:?}");
        assert!(
            (best.log_score - all[0].0).abs() < 1e-6,
            "{}",
            best.log_score
        );
        let expected: Vec<_> = all[1..]
            .iter()
            .filter(|(j, _)| *j >= all[0].0 - margin)
            .take(MAX_ALTERNATIVES)
            .collect();
        assert_eq!(near.len(), expected.len(), "{masses:?}: {all:?}");
        for (a, (j, pattern)) in near.iter().zip(&expected) {
            assert_eq!(a.components[..6], pattern[..], "{masses:?}");
            assert!((a.log_score - j).abs() < 1e-6, "{} vs {j}", a.log_score);
        }
    }
}

//! Scenario tests: the paper's loading configurations on the reference vehicle.

use super::*;
use nalgebra::Matrix3;
use rand::SeedableRng;

use AllocationPointKind::*;

/// Occupant COG 0.12 m forward of the H-point (`reference_vehicle.md`), in
/// the internal frame x = −x_rear + 0.12; luggage at the floor centre.
const POSITIONS: [(AllocationPointKind, f64, f64); 7] = [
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

fn prior_of(kind: AllocationPointKind) -> Vec<PriorComponent> {
    match kind {
        Driver => vec![adult(1.0)],
        FrontPassenger => vec![PriorComponent::empty(0.5), adult(0.4), child(0.1)],
        RearLeft | RearCenter | RearRight => {
            vec![PriorComponent::empty(0.6), adult(0.25), child(0.15)]
        }
        Luggage => vec![
            PriorComponent::empty(0.5),
            PriorComponent::gaussian(0.5, 20.0, 20.0, 1.0, 150.0),
        ],
        Fuel => vec![PriorComponent::gaussian(1.0, 0.0, 10.0, -26.0, 26.0)],
    }
}

pub(super) fn reference_points(with_fuel: bool) -> Vec<AllocationPoint> {
    POSITIONS[..if with_fuel { 7 } else { 6 }]
        .iter()
        .map(|&(kind, x_m, y_m)| AllocationPoint {
            kind,
            x_m,
            y_m,
            prior: prior_of(kind),
        })
        .collect()
}

/// R from independent corner-force errors of 1.5 kg (σ_F/g) per corner:
/// m = ΣF/g, M_x = −WB·(F_RL + F_RR)/g, M_y = (t/2)·(±F)/g, WB 2.85 m, tracks
/// 1.60/1.58 m. σ_m = 3 kg, σ_Mx = 6.05 kg·m, σ_My = 2.38 kg·m, m and M_x
/// correlated −0.71.
pub(super) fn reference_r() -> Matrix3<f64> {
    let j = nalgebra::Matrix3x4::new(
        1.0, 1.0, 1.0, 1.0, //
        0.0, 0.0, -2.85, -2.85, //
        0.80, -0.80, 0.79, -0.79,
    );
    1.5 * 1.5 * j * j.transpose()
}

pub(super) fn measure(points: &[AllocationPoint], masses: &[f64]) -> PayloadMeasurement {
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

/// Smoke test: configuration D (driver, front passenger, rear left) through
/// the common entry point, both solvers, same pattern.
#[test]
fn both_solvers_allocate_configuration_d() {
    let points = reference_points(false);
    let m = measure(&points, &[85.0, 70.0, 55.0, 0.0, 0.0, 0.0]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let e = Allocator::exact(&points).unwrap().allocate(&m, &mut rng);
    let mc = Allocator::monte_carlo(&points, 10_000)
        .unwrap()
        .allocate(&m, &mut rng);
    assert_eq!(e.occupied[..6], [true, true, true, false, false, false]);
    assert_eq!(mc.occupied, e.occupied);
}

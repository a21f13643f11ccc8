//! Payload mass allocation (paper section 3.2; docs/design.md section 3, step 5).
//!
//! Owns: distributing the measured payload — mass m_p and first moments
//! M_x = Σ m_i·x_i, M_y = Σ m_i·y_i (eqs. 3–5), with a 3×3 covariance R — over
//! up to [`MAX_POINTS`] allocation points (seats, luggage, optionally fuel),
//! each with a mixture prior of "empty" (exactly 0 kg) and truncated Gaussian
//! components. Does not own where the payload measurement comes from, nor
//! what an allocated mass means for inertia (occupant and luggage models).
//!
//! # The posterior both solvers maximise
//!
//! A *pattern* c picks one component per point; O is the set of points whose
//! component is Gaussian, A_O the 3×|O| matrix of columns a_i = (1, x_i, y_i),
//! Σ_O = diag(σ_i²), and b = (m_p, M_x, M_y). The model is
//! m_i ~ N(μ_i, σ_i²) truncated to [min_i, max_i] for i in O, m_i = 0 otherwise,
//! and b ~ N(A_O·m_O, R): eqs. (3)–(5) as a Gaussian likelihood, so a pattern
//! that cannot fit exactly still has a finite score. Both solvers maximise
//!
//! ```text
//! J(c, m) = ln P(c) − Σ_O ln Z_i − ½ ln det(2π·S_c)
//!           − ½ [ Σ_O ((m_i − μ_i)/σ_i)² + (b − A_O m_O)ᵀ R⁻¹ (b − A_O m_O) ]
//! S_c = A_O·Σ_O·A_Oᵀ + R,   Z_i = probability of N(μ_i, σ_i²) inside the bounds
//! ```
//!
//! over patterns c and masses m within the bounds. For a fixed pattern J is
//! the log posterior density of the masses plus a constant, so its maximiser
//! is the pattern's MAP allocation. Its maximum over unbounded m is exactly
//! ln[P(c)·p(b | c)] with the closed-form evidence b ~ N(A_O·μ_O, S_c), divided
//! by the truncation normalisers Z_i: the constant ½ ln det(2π·P_c) (P_c the
//! posterior covariance) that turns a density into an evidence is what makes a
//! point-mass "empty" comparable with a continuous density (Occam's factor:
//! an occupied point only wins if the data need it). When the untruncated
//! posterior mode violates a bound, J's bounded maximum penalises the pattern
//! by the posterior density lost between the mode and the bound — a Laplace
//! approximation of the truncated evidence (whose exact value, a correlated
//! Gaussian's box probability, has no closed form). `log_score` reports J in
//! nats (units: b in kg, kg·m, kg·m), so the two solvers' results compare
//! directly.
//!
//! # The two solvers
//!
//! * [`ExactAllocator`]: branch and bound over patterns, components in order
//!   of prior weight, bounded by ln P − ½ ln det(2π·S) (an upper bound of J
//!   for every completion of a partial pattern) and, at the leaves, by the
//!   closed-form evidence; a primal active-set method for the bounds in the
//!   few patterns that survive. The global maximum of J.
//! * [`MonteCarloAllocator`]: the paper's experiment (fig. 3) on the same J:
//!   draw a pattern and masses for all occupied points but a well-conditioned
//!   triple, solve eqs. (3)–(5) for the triple, score, keep the best.
//!   See [`monte_carlo`] for how it differs from J's exact maximum.
//!
//! Both report the Laplace covariance P_c of the chosen pattern's masses
//! (ignoring the bounds) as the per-point uncertainty.
//!
//! # Determinism
//!
//! Everything here uses only IEEE basic operations, `sqrt` and the `libm`
//! crate's `log` (through `crate::normal` for Φ, Φ⁻¹ and the draws), so
//! results — Monte Carlo included, for a given `ChaCha8Rng` state — are the
//! same bits on every platform.

// The solvers walk several parallel fixed-size arrays (columns, components,
// masses) by point index; index loops say that more plainly than zips.
#![allow(clippy::needless_range_loop)]

pub mod evidence;
pub mod exact;
mod linalg;
pub mod monte_carlo;
mod objective;
pub mod prior;

#[cfg(test)]
mod tests;

use crate::moment_balance::MassMoments;
use nalgebra::Matrix3;
use rand_chacha::ChaCha8Rng;

pub use evidence::{BeltReliability, PointEvidence};
pub use exact::{Alternatives, ExactAllocator, MAX_ALTERNATIVES};
pub use monte_carlo::MonteCarloAllocator;
pub use prior::{AllocationError, AllocationPoint, PointKind, PriorComponent};

/// Most allocation points: up to 8 seats (three rows), luggage and fuel.
pub const MAX_POINTS: usize = 10;

/// Most mixture components per point (e.g. empty, child, adult, and one more).
pub const MAX_COMPONENTS: usize = 4;

/// Residual Mahalanobis distance² above which an allocation is
/// [`AllocationStatus::Implausible`]: the 0.9999 quantile of χ² with 3 degrees
/// of freedom.
pub const IMPLAUSIBLE_RESIDUAL_CHI2: f64 = 21.108;

/// The payload (loaded − empty vehicle) as eqs. (3)–(5) see it, ISO 8855
/// internal frame (x forward, y left, origin at the front axle centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadMeasurement {
    /// Payload mass m_p, kg (eq. 3).
    pub mass_kg: f64,
    /// First moment M_x = m_p·x_p, kg·m (eq. 4); negative for a payload behind
    /// the front axle.
    pub moment_x_kgm: f64,
    /// First moment M_y = m_p·y_p, kg·m (eq. 5).
    pub moment_y_kgm: f64,
    /// Covariance R of (m_p, M_x, M_y), kg², kg²·m, kg²·m²; symmetric positive
    /// semi-definite. R = 0 means eqs. (3)–(5) hold exactly.
    pub covariance: Matrix3<f64>,
}

impl PayloadMeasurement {
    /// The mass and first moments, without their covariance.
    #[must_use]
    pub fn moments(&self) -> MassMoments {
        MassMoments {
            mass_kg: self.mass_kg,
            moment_x_kgm: self.moment_x_kgm,
            moment_y_kgm: self.moment_y_kgm,
        }
    }
}

/// How much to trust an [`Allocation`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AllocationStatus {
    /// The allocation explains the measurement within its covariance.
    Estimated,
    /// The best allocation leaves a residual beyond
    /// [`IMPLAUSIBLE_RESIDUAL_CHI2`]: no pattern can explain the measurement
    /// (a negative payload beyond what fuel allows, say). The allocation is
    /// still the most probable one.
    Implausible,
    /// The measurement was not finite, not physically sized (beyond 1e9) or
    /// its covariance was not positive semi-definite: the allocation is the
    /// prior's most probable pattern at the prior means, and `log_score` is
    /// that pattern's prior log-probability.
    InvalidMeasurement,
}

/// The allocated payload: one mass per allocation point, in the caller's order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Mass per point, kg; 0 for empty points and beyond `len`.
    pub masses_kg: [f64; MAX_POINTS],
    /// 1-sigma of each mass within the chosen pattern, kg (0 for empty points).
    pub sigma_kg: [f64; MAX_POINTS],
    /// Posterior covariance of the masses within the chosen pattern, kg²
    /// (Laplace, bounds ignored; does not include pattern uncertainty).
    pub covariance: [[f64; MAX_POINTS]; MAX_POINTS],
    /// Chosen prior component per point: its index in the point's `prior`.
    pub components: [u8; MAX_POINTS],
    /// Whether each point is occupied (its component is Gaussian).
    pub occupied: [bool; MAX_POINTS],
    /// Number of points.
    pub len: usize,
    /// The objective J at this allocation, nats (see the module docs).
    pub log_score: f64,
    /// b − A·m: what the allocation leaves unexplained, (kg, kg·m, kg·m).
    pub residual: [f64; 3],
    /// How much to trust it.
    pub status: AllocationStatus,
}

impl Allocation {
    /// The masses of the `len` points, kg.
    #[must_use]
    pub fn masses(&self) -> &[f64] {
        &self.masses_kg[..self.len]
    }

    /// Sum of the allocated masses, kg.
    #[must_use]
    pub fn total_kg(&self) -> f64 {
        self.masses().iter().sum()
    }
}

/// Either solver behind one entry point (configuration chooses). Boxed: the
/// solvers' fixed-size tables are a few kB each.
#[derive(Debug, Clone)]
pub enum Allocator {
    /// Exact maximum a posteriori.
    Exact(Box<ExactAllocator>),
    /// The paper's Monte Carlo method.
    MonteCarlo(Box<MonteCarloAllocator>),
}

impl Allocator {
    /// The exact solver for `points`.
    ///
    /// # Errors
    /// See [`ExactAllocator::new`].
    pub fn exact(points: &[AllocationPoint]) -> Result<Self, AllocationError> {
        Ok(Self::Exact(Box::new(ExactAllocator::new(points)?)))
    }

    /// The Monte Carlo solver for `points` with `experiments` experiments.
    ///
    /// # Errors
    /// See [`MonteCarloAllocator::new`].
    pub fn monte_carlo(
        points: &[AllocationPoint],
        experiments: usize,
    ) -> Result<Self, AllocationError> {
        Ok(Self::MonteCarlo(Box::new(MonteCarloAllocator::new(
            points,
            experiments,
        )?)))
    }

    /// Allocates `measurement`. `rng` is used only by the Monte Carlo solver;
    /// the exact solver leaves it untouched.
    #[must_use]
    pub fn allocate(&self, measurement: &PayloadMeasurement, rng: &mut ChaCha8Rng) -> Allocation {
        match self {
            Self::Exact(e) => e.allocate(measurement),
            Self::MonteCarlo(m) => m.allocate(measurement, rng),
        }
    }

    /// As [`Self::allocate`], with the patterns within `margin_nats` of
    /// the best beside it ([`ExactAllocator::allocate_near_best`]); the
    /// Monte Carlo solver keeps no runner-up and gives none.
    #[must_use]
    pub fn allocate_near_best(
        &self,
        measurement: &PayloadMeasurement,
        rng: &mut ChaCha8Rng,
        margin_nats: f64,
    ) -> (Allocation, Alternatives) {
        match self {
            Self::Exact(e) => e.allocate_near_best(measurement, margin_nats),
            Self::MonteCarlo(m) => (m.allocate(measurement, rng), Alternatives::default()),
        }
    }
}

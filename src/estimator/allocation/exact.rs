//! Exact maximum a posteriori allocation: branch and bound over occupancy
//! patterns, an active-set method for the bounds.
//!
//! Depth-first over points (single-component points first: they do not
//! branch), components in order of prior weight, so the first leaves are the
//! a-priori likely patterns. Two bounds prune:
//!
//! * at an inner node, every completion c' has J ≤ ln P(c')/Z − ½ ln det(2π·S_c'),
//!   and S_c' ⪰ S (adding points only adds σ²·a·aᵀ), so the node's
//!   prior term, plus the best prior term of each remaining point, minus
//!   ½ ln det(2π·S_node) bounds the whole subtree;
//! * at a leaf, the closed-form evidence (the unbounded maximum of J,
//!   ln P(c)/Z − ½ ln det(2π·S_c) − ½ (b − Aμ)ᵀ S_c⁻¹ (b − Aμ)) bounds the
//!   bounded maximum, and its quadratic part is checked first against the
//!   parent's determinant, before the logarithm is taken.
//!
//! A surviving leaf whose unbounded posterior mode violates a bound is first
//! bounded by the profile of its Gaussian posterior along the worst violated
//! coordinate; only if it still beats the incumbent does it get the
//! active-set solve ([`super::objective::Posterior::bounded_map`]).
//! Ties keep the first pattern found, so the result is deterministic.

use super::linalg::{Sym3, dot3};
use super::objective::{HALF_LN_2PI_CUBED, Posterior, fallback};
use super::prior::Model;
use super::{Allocation, AllocationError, AllocationPoint, MAX_POINTS, PayloadMeasurement};

/// The exact MAP allocator (see the module docs).
#[derive(Debug, Clone)]
pub struct ExactAllocator {
    model: Model,
    /// Search order of the points.
    order: [usize; MAX_POINTS],
    /// suffix_best[d] = Σ over order[d..] of each point's best prior term.
    suffix_best: [f64; MAX_POINTS + 1],
}

/// What one search did (for tests and tuning).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct SearchStats {
    /// Inner nodes visited.
    pub(crate) nodes: u32,
    /// Inner nodes pruned by their bound.
    pub(crate) pruned_nodes: u32,
    /// Leaves (complete patterns) reached.
    pub(crate) leaves: u32,
    /// Leaves whose evidence beat the incumbent.
    pub(crate) candidates: u32,
    /// Active-set solves.
    pub(crate) bounded_solves: u32,
}

impl ExactAllocator {
    /// Validates the points and prepares the search.
    ///
    /// # Errors
    /// [`AllocationError`] naming the point and the reason.
    pub fn new(points: &[AllocationPoint]) -> Result<Self, AllocationError> {
        let model = Model::new(points)?;
        let n = model.n;
        let mut order = [0; MAX_POINTS];
        for (i, o) in order.iter_mut().enumerate().take(n) {
            *o = i;
        }
        order[..n].sort_by_key(|&i| model.n_comps[i]);
        let mut suffix_best = [0.0; MAX_POINTS + 1];
        for d in (0..n).rev() {
            suffix_best[d] = suffix_best[d + 1] + model.best_prior_term[order[d]];
        }
        Ok(Self {
            model,
            order,
            suffix_best,
        })
    }

    /// The most probable allocation of `measurement` (the global maximum of J).
    #[must_use]
    pub fn allocate(&self, measurement: &PayloadMeasurement) -> Allocation {
        self.allocate_with_stats(measurement).0
    }

    pub(crate) fn allocate_with_stats(
        &self,
        measurement: &PayloadMeasurement,
    ) -> (Allocation, SearchStats) {
        let Some(post) = Posterior::new(&self.model, measurement) else {
            return (fallback(&self.model), SearchStats::default());
        };
        let mut search = Search {
            post: &post,
            exact: self,
            pattern: [0; MAX_POINTS],
            best_score: f64::NEG_INFINITY,
            best: None,
            stats: SearchStats::default(),
        };
        search.node(0, 0.0, post.r, [0.0; 3], f64::NEG_INFINITY);
        let stats = search.stats;
        match search.best {
            Some((pattern, masses)) => (post.finish(&pattern, &masses), stats),
            None => (fallback(&self.model), stats),
        }
    }
}

struct Search<'a> {
    post: &'a Posterior<'a>,
    exact: &'a ExactAllocator,
    /// The pattern being built (component index per point).
    pattern: [u8; MAX_POINTS],
    best_score: f64,
    best: Option<([u8; MAX_POINTS], [f64; MAX_POINTS])>,
    stats: SearchStats,
}

impl Search<'_> {
    /// `prior_term`, `s` = R + Σ σ²·a·aᵀ and `amu` = Σ a·μ over the points
    /// assigned so far; `ln_det_lb` ≤ ln det S of every completion.
    fn node(&mut self, depth: usize, prior_term: f64, s: Sym3, amu: [f64; 3], ln_det_lb: f64) {
        let model = &self.exact.model;
        if depth == model.n {
            self.leaf(prior_term, &s, &amu, ln_det_lb);
            return;
        }
        self.stats.nodes += 1;
        let Some(ldl) = s.ldl() else { return };
        let ln_det = ldl.ln_det();
        let bound = prior_term + self.exact.suffix_best[depth] - HALF_LN_2PI_CUBED - 0.5 * ln_det;
        if bound <= self.best_score {
            self.stats.pruned_nodes += 1;
            return;
        }
        let p = self.exact.order[depth];
        let a = model.a[p];
        for ci in 0..model.n_comps[p] {
            let c = model.comps[p][ci];
            self.pattern[p] = ci as u8;
            if c.occupied {
                let amu_c = [
                    amu[0] + a[0] * c.mean,
                    amu[1] + a[1] * c.mean,
                    amu[2] + a[2] * c.mean,
                ];
                self.node(
                    depth + 1,
                    prior_term + c.prior_term,
                    s.add_outer(c.var, &a),
                    amu_c,
                    ln_det,
                );
            } else {
                self.node(depth + 1, prior_term + c.prior_term, s, amu, ln_det);
            }
        }
    }

    fn leaf(&mut self, prior_term: f64, s: &Sym3, amu: &[f64; 3], ln_det_lb: f64) {
        self.stats.leaves += 1;
        let post = self.post;
        let model = post.model;
        let Some(ldl) = s.ldl() else { return };
        let r = [post.b[0] - amu[0], post.b[1] - amu[1], post.b[2] - amu[2]];
        // Evidence: ln P/Z − ½ ln det(2π S) − ½ rᵀ S⁻¹ r, r = b − A·μ.
        let base = prior_term - HALF_LN_2PI_CUBED - 0.5 * ldl.quad(&r);
        if base - 0.5 * ln_det_lb <= self.best_score {
            return;
        }
        let ln_det = ldl.ln_det();
        let evidence = base - 0.5 * ln_det;
        if evidence <= self.best_score {
            return;
        }
        self.stats.candidates += 1;
        // Unbounded posterior mode m = μ + Σ·Aᵀ·S⁻¹·(b − A·μ).
        let v = ldl.solve(&r);
        let mut masses = [0.0; MAX_POINTS];
        let mut inside = true;
        for (i, mi) in masses.iter_mut().enumerate().take(model.n) {
            let c = model.comp(&self.pattern, i);
            if c.occupied {
                *mi = c.mean + c.var * dot3(&model.a[i], &v);
                inside &= *mi >= c.min && *mi <= c.max;
            }
        }
        let score = if inside {
            evidence
        } else {
            // Profile bound: over the slab min_i ≤ m_i ≤ max_i alone, the
            // Gaussian posterior peaks d_i²/(2·P_ii) below its mode (d_i the
            // mode's distance outside, P_ii its marginal variance), and the
            // feasible box lies inside every such slab.
            let mut drop = 0.0_f64;
            for (i, &mi) in masses.iter().enumerate().take(model.n) {
                let c = model.comp(&self.pattern, i);
                if !c.occupied {
                    continue;
                }
                let d = (c.min - mi).max(mi - c.max);
                if d > 0.0 {
                    let a = &model.a[i];
                    let p_ii = c.var - c.var * c.var * dot3(a, &ldl.solve(a));
                    if p_ii > 0.0 {
                        drop = drop.max(0.5 * d * d / p_ii);
                    }
                }
            }
            if evidence - drop <= self.best_score {
                return;
            }
            self.stats.bounded_solves += 1;
            masses = post.bounded_map(&self.pattern);
            post.score(&self.pattern, &masses, ln_det)
        };
        if score > self.best_score {
            self.best_score = score;
            self.best = Some((self.pattern, masses));
        }
    }
}

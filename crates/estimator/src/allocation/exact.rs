//! Exact maximum a posteriori allocation: branch and bound over occupancy
//! patterns, an active-set method for the bounds.
//!
//! Depth-first over points — single-component points first (they do not
//! branch), the largest row of points on one line in the (x, y) plane last.
//! At each node every child (one per component) gets an upper bound of J
//! over its subtree; children are visited best bound first (ties in order of
//! prior weight), and dropped once their bound is below the incumbent. The
//! bounds:
//!
//! * an inner child: every completion c' has
//!   J ≤ ln P(c')/Z − ½ ln det(2π·S_c') − ½ q_c', q_c' = r_c'ᵀ S_c'⁻¹ r_c',
//!   r_c' = b − A·μ_c'. With S_c' ⪰ S_child (adding points only adds
//!   σ²·a·aᵀ), the child's prior term plus the best prior term of each
//!   remaining point, minus ½ ln det(2π·S_child), bounds the subtree. When
//!   the remaining points lie on one line (the rear row: same x), their
//!   columns a = (1, x, y) span a plane with normal n, so nᵀr is the same
//!   for every completion, and by Cauchy–Schwarz q_c' ≥ (nᵀr)²/(nᵀ S_max n),
//!   S_max = S_child plus every remaining point at its largest σ²: the part
//!   of the payload's moment that the remaining row cannot produce (for the
//!   rear row, the moment about the row's axis) bounds the subtree too;
//! * a leaf (a complete pattern): the closed-form evidence, the unbounded
//!   maximum of J, ln P(c)/Z − ½ ln det(2π·S_c) − ½ (b − Aμ)ᵀ S_c⁻¹ (b − Aμ).
//!
//! Each bound is first tried with the parent's ln det (a lower bound of the
//! child's), so most children are dropped before a factorisation or a
//! logarithm. A leaf that survives and whose unbounded posterior mode
//! violates a bound is bounded again by Lagrange duality (along each
//! violated coordinate, and along all of them at once); only if it still
//! beats the incumbent does it get the active-set solve
//! (`Posterior::bounded_map` in `objective.rs`), warm-started from the
//! violated bounds. Ties keep the first pattern found, so the result is
//! deterministic.

use super::linalg::{Ldl3, Sym3, dot3};
use super::objective::{HALF_LN_2PI_CUBED, Posterior, fallback};
use super::prior::Model;
use super::{
    Allocation, AllocationError, AllocationPoint, MAX_COMPONENTS, MAX_POINTS, PayloadMeasurement,
};

/// The exact MAP allocator (see the module docs).
#[derive(Debug, Clone)]
pub struct ExactAllocator {
    model: Model,
    /// Search order of the points.
    order: [usize; MAX_POINTS],
    /// suffix_best[d] = Σ over order[d..] of each point's best prior term.
    suffix_best: [f64; MAX_POINTS + 1],
    /// spread[d] = Σ over order[d..] of max σ²·a·aᵀ.
    spread: [Sym3; MAX_POINTS + 1],
    /// normal[d]: n with nᵀa_j = 0 for every j in order[d..], if they lie on
    /// one line.
    normal: [Option<[f64; 3]>; MAX_POINTS + 1],
}

/// What one search did (for tests and tuning).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct SearchStats {
    /// Inner nodes expanded.
    pub(crate) nodes: u32,
    /// Children (inner or leaf) dropped by their bound.
    pub(crate) pruned: u32,
    /// Leaves (complete patterns) whose evidence beat the incumbent.
    pub(crate) leaves: u32,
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
        let order = search_order(&model);
        let mut suffix_best = [0.0; MAX_POINTS + 1];
        let mut spread = [Sym3::ZERO; MAX_POINTS + 1];
        let mut normal = [None; MAX_POINTS + 1];
        for d in (0..n).rev() {
            let p = order[d];
            suffix_best[d] = suffix_best[d + 1] + model.best_prior_term[p];
            let max_var = model.comps[p][..model.n_comps[p]]
                .iter()
                .map(|c| c.var)
                .fold(0.0, f64::max);
            spread[d] = spread[d + 1].add_outer(max_var, &model.a[p]);
            normal[d] = line_normal(&model, &order[d..n]);
        }
        Ok(Self {
            model,
            order,
            suffix_best,
            spread,
            normal,
        })
    }

    /// The most probable allocation of `measurement` (the global maximum of J).
    #[must_use]
    pub fn allocate(&self, measurement: &PayloadMeasurement) -> Allocation {
        self.allocate_with_stats(measurement, 0.0).0
    }

    /// The most probable allocation and, beside it, the next most probable
    /// patterns whose J is within `margin_nats` of it (at most
    /// [`MAX_ALTERNATIVES`], best first): the patterns the measurement
    /// cannot tell from the best (a child on the rear seat or a bag in the
    /// boot). The search prunes against the best score less the margin, so
    /// it finds every such pattern; the best is the same as
    /// [`Self::allocate`]'s, bit for bit.
    #[must_use]
    pub fn allocate_near_best(
        &self,
        measurement: &PayloadMeasurement,
        margin_nats: f64,
    ) -> (Allocation, Alternatives) {
        let (best, _, near) = self.allocate_with_stats(measurement, margin_nats.max(0.0));
        (best, near)
    }

    pub(crate) fn allocate_with_stats(
        &self,
        measurement: &PayloadMeasurement,
        margin_nats: f64,
    ) -> (Allocation, SearchStats, Alternatives) {
        let none = Alternatives::default();
        let Some(post) = Posterior::new(&self.model, measurement) else {
            return (fallback(&self.model), SearchStats::default(), none);
        };
        let mut search = Search {
            post: &post,
            exact: self,
            pattern: [0; MAX_POINTS],
            best_score: f64::NEG_INFINITY,
            best: None,
            stats: SearchStats::default(),
            margin: margin_nats,
            near: [None; MAX_ALTERNATIVES + 1],
        };
        let Some(ldl) = post.r.ldl() else {
            return (fallback(&self.model), SearchStats::default(), none);
        };
        search.expand(0, 0.0, &post.r, &ldl, ldl.ln_det(), &[0.0; 3]);
        let stats = search.stats;
        let Some((pattern, masses)) = search.best else {
            return (fallback(&self.model), stats, none);
        };
        let mut near = none;
        for (score, p, m) in search.near.iter().flatten() {
            if *p != pattern && *score >= search.best_score - margin_nats {
                near.push(post.finish(p, m));
            }
        }
        (post.finish(&pattern, &masses), stats, near)
    }
}

/// Most patterns [`ExactAllocator::allocate_near_best`] keeps beside the
/// best.
pub const MAX_ALTERNATIVES: usize = 4;

/// The patterns near the best, best first.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Alternatives {
    items: [Option<Allocation>; MAX_ALTERNATIVES],
    len: usize,
}

impl Alternatives {
    fn push(&mut self, a: Allocation) {
        if self.len < MAX_ALTERNATIVES {
            self.items[self.len] = Some(a);
            self.len += 1;
        }
    }

    /// The alternatives, best first.
    pub fn iter(&self) -> impl Iterator<Item = &Allocation> {
        self.items[..self.len].iter().flatten()
    }

    /// How many there are.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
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
    /// How far below the best a pattern is still kept, nats (0: only the
    /// best is searched for).
    margin: f64,
    /// The best patterns found so far with their J, best first (the best
    /// among them).
    near: [Option<Scored>; MAX_ALTERNATIVES + 1],
}

/// A complete pattern's J, the pattern and its MAP masses.
type Scored = (f64, [u8; MAX_POINTS], [f64; MAX_POINTS]);

/// A node's point set to one of its components, with the child's bound.
#[derive(Debug, Clone, Copy)]
struct Child {
    comp: u8,
    prior_term: f64,
    s: Sym3,
    ldl: Ldl3,
    ln_det: f64,
    amu: [f64; 3],
    /// Upper bound of J over the child's subtree (its evidence for a leaf).
    bound: f64,
}

impl Search<'_> {
    /// Expands the node at `depth`: the points order[..depth] are assigned,
    /// with `prior_term`, `s` = R + Σ σ²·a·aᵀ (factored: `ldl`, `ln_det`)
    /// and `amu` = Σ a·μ over them. Children are visited best bound first,
    /// and the rest dropped as soon as a bound falls below the incumbent.
    #[expect(
        clippy::cast_possible_truncation,
        reason = "components and children are at most MAX_COMPONENTS (4)"
    )]
    fn expand(
        &mut self,
        depth: usize,
        prior_term: f64,
        s: &Sym3,
        ldl: &Ldl3,
        ln_det: f64,
        amu: &[f64; 3],
    ) {
        let model = &self.exact.model;
        self.stats.nodes += 1;
        let p = self.exact.order[depth];
        let a = model.a[p];
        let leaf = depth + 1 == model.n;
        let mut kids = [None; MAX_COMPONENTS];
        let mut nk = 0;
        for ci in 0..model.n_comps[p] {
            let c = &model.comps[p][ci];
            let child_prior = prior_term + c.prior_term;
            let (s_c, amu_c) = if c.occupied {
                let amu_c = [
                    amu[0] + a[0] * c.mean,
                    amu[1] + a[1] * c.mean,
                    amu[2] + a[2] * c.mean,
                ];
                (s.add_outer(c.var, &a), amu_c)
            } else {
                (*s, *amu)
            };
            let r = self.residual(&amu_c);
            // A leaf needs S_c factored for its evidence; an inner child only
            // once it survives the cheap bound.
            let mut ldl_c = *ldl;
            if c.occupied && leaf {
                let Some(f) = s_c.ldl() else { continue };
                ldl_c = f;
            }
            let (base, quad) = if leaf {
                // The evidence: ln P/Z − ½ ln det(2π S) − ½ rᵀ S⁻¹ r.
                (child_prior - HALF_LN_2PI_CUBED, ldl_c.quad(&r))
            } else {
                let mut quad = 0.0;
                if let Some(n) = &self.exact.normal[depth + 1] {
                    let spread = s_c.add(&self.exact.spread[depth + 1]).quad_form(n);
                    if spread > 0.0 {
                        let nr = dot3(n, &r);
                        quad = nr * nr / spread;
                    }
                }
                (
                    child_prior + self.exact.suffix_best[depth + 1] - HALF_LN_2PI_CUBED,
                    quad,
                )
            };
            // The parent's ln det is a lower bound of the child's: prune
            // before factoring and taking the logarithm.
            if base - 0.5 * (ln_det + quad) <= self.cutoff() {
                self.stats.pruned += 1;
                continue;
            }
            if c.occupied && !leaf {
                let Some(f) = s_c.ldl() else { continue };
                ldl_c = f;
            }
            let ln_det_c = if c.occupied { ldl_c.ln_det() } else { ln_det };
            let bound = base - 0.5 * (ln_det_c + quad);
            // Insertion by bound, best first; ties keep prior-weight order.
            let child = Child {
                comp: ci as u8,
                prior_term: child_prior,
                s: s_c,
                ldl: ldl_c,
                ln_det: ln_det_c,
                amu: amu_c,
                bound,
            };
            let mut k = nk;
            while k > 0 && kids[k - 1].is_some_and(|o: Child| o.bound < bound) {
                kids[k] = kids[k - 1];
                k -= 1;
            }
            kids[k] = Some(child);
            nk += 1;
        }
        for (k, child) in kids[..nk].iter().flatten().enumerate() {
            if child.bound <= self.cutoff() {
                self.stats.pruned += (nk - k) as u32;
                break;
            }
            self.pattern[p] = child.comp;
            if leaf {
                self.leaf(child);
            } else {
                self.expand(
                    depth + 1,
                    child.prior_term,
                    &child.s,
                    &child.ldl,
                    child.ln_det,
                    &child.amu,
                );
            }
        }
    }

    fn residual(&self, amu: &[f64; 3]) -> [f64; 3] {
        let b = &self.post.b;
        [b[0] - amu[0], b[1] - amu[1], b[2] - amu[2]]
    }

    /// A complete pattern whose evidence beat the incumbent.
    fn leaf(&mut self, child: &Child) {
        self.stats.leaves += 1;
        let post = self.post;
        let model = post.model;
        let ldl = &child.ldl;
        let evidence = child.bound;
        // Unbounded posterior mode m = μ + Σ·Aᵀ·S⁻¹·(b − A·μ).
        let v = ldl.solve(&self.residual(&child.amu));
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
            // Dual bound of the bounded problem: J falls from the evidence by
            // min over the box of ½(m − m̂)ᵀ P⁻¹ (m − m̂), m̂ the unbounded mode,
            // P its posterior covariance. Lagrange duality along a direction
            // v ≥-signed towards the box gives min ≥ (Σ v_i d_i)²/(2 vᵀPv)
            // (d_i the distance outside the bounds). Directions: each
            // violated coordinate alone (the profile of the posterior along
            // it), and all of them together (catches a payload whose
            // well-measured total no pattern can reach).
            let mut w = [[0.0; 3]; MAX_POINTS];
            let mut dist = [0.0; MAX_POINTS];
            let mut sign = [0.0; MAX_POINTS];
            let mut violated = [0_usize; MAX_POINTS];
            let mut nv = 0;
            for (i, &mi) in masses.iter().enumerate().take(model.n) {
                let c = model.comp(&self.pattern, i);
                if !c.occupied {
                    continue;
                }
                if mi < c.min {
                    dist[nv] = c.min - mi;
                    sign[nv] = c.var;
                } else if mi > c.max {
                    dist[nv] = mi - c.max;
                    sign[nv] = -c.var;
                } else {
                    continue;
                }
                w[nv] = ldl.solve(&model.a[i]);
                violated[nv] = i;
                nv += 1;
            }
            // P_ij = σ_i² δ_ij − σ_i² σ_j² a_iᵀ S⁻¹ a_j; the signed σ² in
            // `sign` folds the direction's signs into the products.
            let p = |k: usize, l: usize| {
                let i = violated[k];
                let cross = -sign[k] * sign[l] * dot3(&model.a[i], &w[l]);
                if k == l { cross + sign[k].abs() } else { cross }
            };
            let mut drop = 0.0_f64;
            // Directions: unit weights, and weights d_i (the farther out,
            // the more it matters).
            let (mut c_unit, mut vpv_unit, mut c_dist, mut vpv_dist) = (0.0, 0.0, 0.0, 0.0);
            for k in 0..nv {
                let p_kk = p(k, k);
                if p_kk > 0.0 {
                    drop = drop.max(0.5 * dist[k] * dist[k] / p_kk);
                }
                c_unit += dist[k];
                c_dist += dist[k] * dist[k];
                for l in 0..nv {
                    let p_kl = p(k, l);
                    vpv_unit += p_kl;
                    vpv_dist += dist[k] * dist[l] * p_kl;
                }
            }
            if vpv_unit > 0.0 {
                drop = drop.max(0.5 * c_unit * c_unit / vpv_unit);
            }
            if vpv_dist > 0.0 {
                drop = drop.max(0.5 * c_dist * c_dist / vpv_dist);
            }
            if evidence - drop <= self.cutoff() {
                return;
            }
            self.stats.bounded_solves += 1;
            masses = post.bounded_map(&self.pattern, &masses);
            post.score(&self.pattern, &masses, child.ln_det)
        };
        if score > self.best_score {
            self.best_score = score;
            self.best = Some((self.pattern, masses));
        }
        if self.margin > 0.0 && score > self.cutoff() {
            // Insertion by score, best first; ties keep the order found.
            let mut k = self.near.len() - 1;
            while k > 0 && self.near[k - 1].is_none_or(|(s, _, _)| s < score) {
                self.near[k] = self.near[k - 1];
                k -= 1;
            }
            self.near[k] = Some((score, self.pattern, masses));
        }
    }

    /// The score a subtree's bound must beat: the best's, or with a margin
    /// the best's less the margin (or the last kept pattern's, once
    /// [`MAX_ALTERNATIVES`] besides the best are kept).
    fn cutoff(&self) -> f64 {
        if self.margin <= 0.0 {
            return self.best_score;
        }
        let last = self.near[MAX_ALTERNATIVES].map_or(f64::NEG_INFINITY, |(s, _, _)| s);
        (self.best_score - self.margin).max(last)
    }
}

/// Points with fewer components first; the largest set of (three or more)
/// points on one line in the (x, y) plane last, where the line bound of the
/// module docs applies to the deepest, most numerous subtrees. Ties keep the
/// caller's order.
fn search_order(model: &Model) -> [usize; MAX_POINTS] {
    let n = model.n;
    let on_line = |i: usize, j: usize, k: usize| {
        let (p, q, r) = (&model.a[i], &model.a[j], &model.a[k]);
        ((q[1] - p[1]) * (r[2] - p[2]) - (q[2] - p[2]) * (r[1] - p[1])).abs() < 1e-9
    };
    let mut row = 0_u32;
    for i in 0..n {
        for j in i + 1..n {
            let mask = (0..n)
                .filter(|&k| on_line(i, j, k))
                .fold(0_u32, |m, k| m | 1 << k);
            if mask.count_ones() > row.count_ones() {
                row = mask;
            }
        }
    }
    if row.count_ones() < 3 {
        row = 0;
    }
    let mut order = [0; MAX_POINTS];
    for (i, o) in order.iter_mut().enumerate().take(n) {
        *o = i;
    }
    order[..n].sort_by_key(|&i| (row & (1 << i) != 0, model.n_comps[i]));
    order
}

/// A normal n (unit length) with nᵀ(1, x, y) = 0 for every point in
/// `points` — they lie on the line −n₀ = n₁·x + n₂·y — or `None`.
fn line_normal(model: &Model, points: &[usize]) -> Option<[f64; 3]> {
    let p = &model.a[*points.first()?];
    // The line through the first two points; through the only one, x = const.
    let (alpha, beta) = match points.get(1) {
        Some(&j) => {
            let q = &model.a[j];
            (q[2] - p[2], p[1] - q[1])
        }
        None => (1.0, 0.0),
    };
    let n = [-(alpha * p[1] + beta * p[2]), alpha, beta];
    let norm = dot3(&n, &n).sqrt();
    if norm == 0.0 {
        return None;
    }
    let n = [n[0] / norm, n[1] / norm, n[2] / norm];
    let scale = (alpha * alpha + beta * beta).sqrt() / norm;
    points
        .iter()
        .all(|&j| dot3(&n, &model.a[j]).abs() <= 1e-9 * scale)
        .then_some(n)
}

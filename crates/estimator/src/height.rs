//! The state of the COG height and the moments of inertia, beside that of
//! the mass and the planar COG (docs/design.md 3.8, "The height's state").
//!
//! Eqs. (3)–(5) measure the payload's mass and planar moments; the height
//! and the moments come from where the seat model puts that mass. When the
//! boarding ledger saw a load change it could not explain (a step with every
//! door shut and no roof or hitch point to take it, a settled load the
//! ledger cannot add up), that mass may sit anywhere from the floor to above
//! the roof, and the seat model's height for it is a guess. This module is
//! the one rule for what is then published: every caller (the estimator
//! today, an observer of the height from the body's roll tomorrow) goes
//! through [`height_verdict`].
//!
//! The rule. Let m_u be the unexplained mass, M the loaded vehicle's mass,
//! z_G its published COG height, and the mass be uniform in height on the
//! span [a, b] ([`HeightSpan`]). The seat model put it at about z_G (the
//! seats' occupants and the loaded COG are within a few centimetres), so
//!
//! * COG z: its error is (m_u/M)·(z_u − z_G), whose RMS over the span is
//!   σ_z,u = (m_u/M)·√((b − a)²/12 + ((a + b)/2 − z_G)²);
//! * Ixx and Iyy (Izz does not depend on heights; the planar position of
//!   the mass is measured): the mass's share m_u·(z_u − z_G)², uncounted,
//!   whose RMS is σ_I,u = m_u·√E[(z_u − z_G)⁴] with
//!   E[(z − c)⁴] = ((b − c)⁵ − (a − c)⁵)/(5(b − a)) for z uniform on [a, b].
//!
//! Each is added in quadrature to the seat model's sigma. The height's state
//! is then not VALID (CONVERGING, [`StateReason::UnexplainedLoad`]) unless
//! an independent observation of the COG height ([`HeightObservation`])
//! has narrowed it: its sigma at most half of σ_z,u (it removed at least
//! three quarters of the unexplained variance). Without an unexplained load
//! the height's state is the mass's. It is never VALID where the mass's is
//! not.

use crate::estimate::{EstimateState, StateReason};
use std::collections::VecDeque;

/// Where an unexplained mass may sit, heights above the ground, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightSpan {
    /// The lowest: the luggage compartment's floor.
    pub floor_m: f64,
    /// The highest: the roof, plus what stands on a roof.
    pub top_m: f64,
}

/// How far above the roof an unexplained load may reach where no roof point
/// is configured, m: a roof box's or bicycles' centre stands up to 0.6 m
/// above the roof (a bicycle on a rack: about 0.55 m).
pub const ABOVE_ROOF_M: f64 = 0.6;

/// An independent measurement of the loaded COG height (the body's roll
/// under lateral specific force), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightObservation {
    /// COG height above the ground, m.
    pub cog_z_m: f64,
    /// Its 1-sigma, m.
    pub sigma_m: f64,
}

/// What the seat model gives and what is left unexplained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightInputs {
    /// State and reason of the mass and planar COG.
    pub state: EstimateState,
    /// Why `state` is not VALID.
    pub reason: Option<StateReason>,
    /// Loaded vehicle mass, kg.
    pub vehicle_mass_kg: f64,
    /// Published COG height, m.
    pub cog_z_m: f64,
    /// The seat model's sigmas: COG z (m), Ixx and Iyy (kg·m²).
    pub sigma: [f64; 3],
    /// Mass the ledger could not explain, kg (0: none).
    pub unexplained_kg: f64,
}

/// The height's state and its published sigmas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightVerdict {
    /// State of the COG height and the moments.
    pub state: EstimateState,
    /// Why it is not VALID.
    pub reason: Option<StateReason>,
    /// Sigmas of COG z (m), Ixx and Iyy (kg·m²), widened for the
    /// unexplained mass.
    pub sigma: [f64; 3],
}

/// RMS of z − c for z uniform on the span, m.
fn rms_offset_m(span: HeightSpan, c: f64) -> f64 {
    let (a, b) = (span.floor_m, span.top_m);
    let mid = 0.5 * (a + b);
    ((b - a) * (b - a) / 12.0 + (mid - c) * (mid - c)).sqrt()
}

/// RMS of (z − c)² − (p − c)² for z uniform on the span, m²: with
/// u = z − c and d = p − c, E[(u² − d²)²] = E[u⁴] − 2d²·E[u²] + d⁴,
/// E[uᵏ] = ((b − c)ᵏ⁺¹ − (a − c)ᵏ⁺¹)/((k + 1)(b − a)).
fn rms_square_offset_m2(span: HeightSpan, c: f64, p: f64) -> f64 {
    let (a, b) = (span.floor_m, span.top_m);
    let d2 = (p - c) * (p - c);
    if b - a < 1e-9 {
        return ((a - c) * (a - c) - d2).abs();
    }
    let moment =
        |k: f64| (libm::pow(b - c, k + 1.0) - libm::pow(a - c, k + 1.0)) / ((k + 1.0) * (b - a));
    (moment(4.0) - 2.0 * d2 * moment(2.0) + d2 * d2)
        .max(0.0)
        .sqrt()
}

/// The height's state and sigmas (see the module docs for the rule).
#[must_use]
pub fn height_verdict(
    inputs: &HeightInputs,
    span: HeightSpan,
    observation: Option<HeightObservation>,
) -> HeightVerdict {
    verdict_placed_at(inputs, inputs.cog_z_m, span, observation)
}

/// A roof rack's load, whose mass the ledger booked on the roof point but
/// whose height is the rack's prior, placed at `placed_m` (its COG as the
/// seat model put it): until the roll observer has measured the height,
/// the load may stand anywhere on `span` (the rack's top to
/// [`ABOVE_ROOF_M`] above it, a 30–80 kg box or bicycles from 1.6 to
/// 2.1 m on a 1.5 m rack), uniform. The same rule as an unexplained load's
/// with its offsets taken from where the seat model put it: for COG z
/// σ_z,r = (m_r/M)·RMS(z − p), for Ixx and Iyy
/// σ_I,r = m_r·RMS((z − z_G)² − (p − z_G)²) (the load's parallel-axis term
/// as it is against as it was placed), in quadrature, and the height is
/// CONVERGING ([`StateReason::UnexplainedLoad`]: its height is not
/// explained yet) until an observation's sigma is at most σ_z,r/2.
/// `inputs.unexplained_kg` is the roof load's mass here.
#[must_use]
pub fn roof_load_verdict(
    inputs: &HeightInputs,
    placed_m: f64,
    span: HeightSpan,
    observation: Option<HeightObservation>,
) -> HeightVerdict {
    verdict_placed_at(inputs, placed_m, span, observation)
}

/// The rule, with the unexplained mass placed at `placed_m` by the seat
/// model (the loaded COG height for an unexplained load).
fn verdict_placed_at(
    inputs: &HeightInputs,
    placed_m: f64,
    span: HeightSpan,
    observation: Option<HeightObservation>,
) -> HeightVerdict {
    let m_u = inputs.unexplained_kg.abs();
    if m_u <= 0.0 || inputs.vehicle_mass_kg.is_nan() || inputs.vehicle_mass_kg <= 0.0 {
        return HeightVerdict {
            state: inputs.state,
            reason: inputs.reason,
            sigma: inputs.sigma,
        };
    }
    let z_g = inputs.cog_z_m;
    let sigma_z_u = m_u / inputs.vehicle_mass_kg * rms_offset_m(span, placed_m);
    let sigma_i_u = m_u * rms_square_offset_m2(span, z_g, placed_m);
    let [sz, sxx, syy] = inputs.sigma;
    let sigma = [
        libm::hypot(sz, sigma_z_u),
        libm::hypot(sxx, sigma_i_u),
        libm::hypot(syy, sigma_i_u),
    ];
    let narrowed = observation.is_some_and(|o| o.sigma_m <= 0.5 * sigma_z_u);
    let (state, reason) = match inputs.state {
        EstimateState::Valid if !narrowed => (
            EstimateState::Converging,
            Some(StateReason::UnexplainedLoad),
        ),
        s => (s, inputs.reason),
    };
    HeightVerdict {
        state,
        reason,
        sigma,
    }
}

/// How far the published COG z and moments may wander over the hold
/// window, in their own sigmas, for the height to be steady
/// ([`HeightSteadiness`]): the 3 sigmas the published values are held to.
pub const STEADY_RANGE_SIGMAS: f64 = 3.0;

/// The height's own steadiness, beside the mass's (the state's
/// `steady_band_kg`): the mass can stand still while the allocation moves
/// its payload from one pattern to another (a passenger read on the third
/// row for the second at the onset of hard braking, whose moments differ
/// by 150 kg·m²). Over the VALID estimates of the last hold window (since
/// the mass last became VALID), each of COG z, Ixx, Iyy and Izz must lie
/// within a range of [`STEADY_RANGE_SIGMAS`] of its current sigma:
/// max − min ≤ 3σ. Where one does not, the height is moving: CONVERGING
/// ([`StateReason::Moving`]) until the window holds it again.
#[derive(Debug, Clone, Default)]
pub struct HeightSteadiness {
    hold_s: f64,
    /// (time, [z, Ixx, Iyy, Izz]) of the window's VALID estimates, oldest
    /// first.
    recent: VecDeque<(f64, [f64; 4])>,
}

impl HeightSteadiness {
    /// An empty window of `hold_s` seconds.
    #[must_use]
    pub fn new(hold_s: f64) -> Self {
        Self {
            hold_s,
            recent: VecDeque::new(),
        }
    }

    /// Takes in the estimate of `now_s` (its mass's state, the height's
    /// outputs and their sigmas) and says whether the height is steady.
    /// A mass that is not VALID empties the window.
    pub fn steady(
        &mut self,
        now_s: f64,
        mass_state: EstimateState,
        outputs: [f64; 4],
        sigmas: [f64; 4],
    ) -> bool {
        if mass_state != EstimateState::Valid {
            self.recent.clear();
            return true;
        }
        while self
            .recent
            .front()
            .is_some_and(|&(t, _)| now_s - t > self.hold_s)
        {
            self.recent.pop_front();
        }
        if self.recent.back().is_some_and(|&(t, _)| t >= now_s) {
            self.recent.pop_back();
        }
        self.recent.push_back((now_s, outputs));
        (0..4).all(|k| {
            let (lo, hi) = self
                .recent
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, y)| {
                    (lo.min(y[k]), hi.max(y[k]))
                });
            // min and max skip a NaN: it is not steady.
            outputs[k].is_finite() && hi - lo <= STEADY_RANGE_SIGMAS * sigmas[k]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPAN: HeightSpan = HeightSpan {
        floor_m: 0.6,
        top_m: 2.05,
    };

    fn inputs(unexplained_kg: f64) -> HeightInputs {
        HeightInputs {
            state: EstimateState::Valid,
            reason: None,
            vehicle_mass_kg: 1900.0,
            cog_z_m: 0.57,
            sigma: [0.002, 3.0, 10.0],
            unexplained_kg,
        }
    }

    /// Nothing unexplained: the mass's state and the seat model's sigmas.
    #[test]
    fn without_an_unexplained_load_the_height_follows_the_mass() {
        let v = height_verdict(&inputs(0.0), SPAN, None);
        assert_eq!(v.state, EstimateState::Valid);
        assert_eq!(v.reason, None);
        assert_eq!(v.sigma, [0.002, 3.0, 10.0]);
    }

    /// 55 kg unexplained in a 1900 kg car whose COG is at 0.57 m, on
    /// [0.6, 2.05] m: by hand, RMS offset √(1.45²/12 + 0.755²) = 0.8633 m,
    /// so σ_z,u = 55/1900·0.8633 = 25.0 mm; E[(z − 0.57)⁴] =
    /// (1.48⁵ − 0.03⁵)/(5·1.45) = 0.97942, σ_I,u = 55·0.98966 = 54.43 kg·m².
    /// A roof box at 1.74 m put on the seats moves the COG by
    /// 55·(1.74 − 0.57)/1900 = 33.9 mm: 1.35 of the published sigma, where
    /// the seat model alone claimed 2 mm. The height is CONVERGING.
    #[test]
    fn an_unexplained_load_widens_the_height_and_holds_its_state() {
        let v = height_verdict(&inputs(55.0), SPAN, None);
        assert_eq!(v.state, EstimateState::Converging);
        assert_eq!(v.reason, Some(StateReason::UnexplainedLoad));
        let sz = libm::hypot(0.002, 55.0 / 1900.0 * 0.863_27);
        assert!((v.sigma[0] - sz).abs() < 1e-4, "{:?}", v.sigma);
        assert!(
            (v.sigma[1] - libm::hypot(3.0, 54.43)).abs() < 0.05,
            "{:?}",
            v.sigma
        );
        assert!(
            (v.sigma[2] - libm::hypot(10.0, 54.43)).abs() < 0.05,
            "{:?}",
            v.sigma
        );
        let roof_box_error = 55.0 * (1.74 - 0.57) / 1900.0;
        assert!(roof_box_error / v.sigma[0] < 1.5);
    }

    /// An observation with sigma at most half the unexplained part narrows
    /// it: the height is VALID again (with the widened sigma, which the
    /// observer's fusion replaces); a coarser one does not. A mass that is
    /// not VALID keeps its own state and reason.
    #[test]
    fn an_observation_narrows_it_and_the_mass_state_bounds_it() {
        let sz_u = 55.0 / 1900.0 * 0.863_27;
        let fine = HeightObservation {
            cog_z_m: 0.60,
            sigma_m: 0.45 * sz_u,
        };
        let coarse = HeightObservation {
            sigma_m: 0.6 * sz_u,
            ..fine
        };
        let v = height_verdict(&inputs(55.0), SPAN, Some(fine));
        assert_eq!(v.state, EstimateState::Valid);
        let v = height_verdict(&inputs(55.0), SPAN, Some(coarse));
        assert_eq!(v.state, EstimateState::Converging);
        let mut degraded = inputs(55.0);
        degraded.state = EstimateState::Degraded;
        degraded.reason = Some(StateReason::SuspensionStale);
        let v = height_verdict(&degraded, SPAN, Some(fine));
        assert_eq!(v.state, EstimateState::Degraded);
        assert_eq!(v.reason, Some(StateReason::SuspensionStale));
    }

    /// Hand: Izz 40, 42, 41 with sigma 47 is steady (range 2 ≤ 141); a
    /// jump to 190 with sigma 30 is not (range 150 > 90), nor are the next
    /// estimates while 40 stays in the 2 s window; at 2.1 s past the jump,
    /// the values before it have left the window and it is steady again.
    /// A mass that is not VALID empties the window.
    #[test]
    fn a_jump_of_the_moments_beyond_three_sigma_is_not_steady_for_the_hold_window() {
        let mut w = HeightSteadiness::new(2.0);
        let s = |izz: f64| [0.002, 3.0, 30.0, izz];
        let y = |izz: f64| [0.7, 956.0, 4727.0, izz];
        assert!(w.steady(10.0, EstimateState::Valid, y(4845.0), s(47.0)));
        assert!(w.steady(10.1, EstimateState::Valid, y(4847.0), s(47.0)));
        assert!(w.steady(10.2, EstimateState::Valid, y(4846.0), s(47.0)));
        assert!(!w.steady(10.3, EstimateState::Valid, y(4995.0), s(30.0)));
        assert!(!w.steady(12.2, EstimateState::Valid, y(4994.0), s(30.0)));
        assert!(w.steady(12.4, EstimateState::Valid, y(4994.0), s(30.0)));
        assert!(w.steady(12.5, EstimateState::Converging, y(4800.0), s(30.0)));
        assert!(w.steady(12.6, EstimateState::Valid, y(4995.0), s(30.0)));
        assert!(!w.steady(12.7, EstimateState::Valid, y(f64::NAN), s(30.0)));
    }

    /// 80 kg on a 1.5 m rack, placed at 1.74 m, in a 1900 kg car whose COG
    /// is at 0.6 m, the load anywhere on [1.5, 2.1] m. By hand: RMS(z − p)
    /// = √(0.6²/12 + 0.06²) = 0.183 30 m, σ_z,r = 80/1900·0.183 30 =
    /// 7.718 mm; with u = z − 0.6 on [0.9, 1.5] and d² = 1.14² = 1.2996,
    /// E[u²] = (1.5³ − 0.9³)/1.8 = 1.47, E[u⁴] = (1.5⁵ − 0.9⁵)/3 =
    /// 2.334 42, E[(u² − d²)²] = 2.334 42 − 2·1.2996·1.47 + 1.2996² =
    /// 0.202 56, σ_I,r = 80·0.450 07 = 36.0 kg·m². The load at 2.1 m is
    /// 80·(1.5² − 1.14²) = 76.0 kg·m² more Ixx: 2.1 of that sigma. CONVERGING
    /// until an observation has a sigma of at most 3.86 mm.
    #[test]
    fn a_roof_loads_height_spans_the_rack_until_the_roll_narrows_it() {
        let rack = HeightSpan {
            floor_m: 1.5,
            top_m: 2.1,
        };
        let mut i = inputs(80.0);
        i.cog_z_m = 0.6;
        i.sigma = [0.0, 0.0, 0.0];
        let v = roof_load_verdict(&i, 1.74, rack, None);
        assert_eq!(v.state, EstimateState::Converging);
        assert_eq!(v.reason, Some(StateReason::UnexplainedLoad));
        assert!((v.sigma[0] - 0.007_718).abs() < 1e-6, "{:?}", v.sigma);
        assert!((v.sigma[1] - 36.006).abs() < 0.01, "{:?}", v.sigma);
        assert_eq!(v.sigma[1], v.sigma[2]);
        let o = |sigma_m| HeightObservation {
            cog_z_m: 0.62,
            sigma_m,
        };
        let v = roof_load_verdict(&i, 1.74, rack, Some(o(0.0038)));
        assert_eq!(v.state, EstimateState::Valid);
        let v = roof_load_verdict(&i, 1.74, rack, Some(o(0.0040)));
        assert_eq!(v.state, EstimateState::Converging);
    }
}

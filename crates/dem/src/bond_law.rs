//! Cohesive bond laws in the normal direction: linear rise to the strength S, then softening
//! to zero ("bilinear cohesive displacement-softening", the seed's model), with the variants
//! the seed names as the next step.
//!
//! Each law is set by the bond's stiffness k, strength S and *work to failure* W (J): the area
//! under the force–opening envelope, all of which is dissipated once the bond has failed. With
//! δ₀ = S/k the elastic limit, Δ = δc − δ₀ the softening length and W_s = W − ½Sδ₀:
//!
//! - linear: F = S(δc − δ)/Δ, so W = ½Sδc and Δ = 2W_s/S;
//! - bilinear with a kink at (δ₀ + r_w·Δ, r_s·S) (Petersson/Hillerborg: r_w = 2/9, r_s = 1/3):
//!   W_s = ½SΔ(r_w + r_s), so Δ = 2W_s/(S(r_w + r_s));
//! - exponential: F = S·exp(−(δ − δ₀)/λ), W_s = Sλ; the tail is cut where F = εS with
//!   ε = 1e-4 and λ scaled by 1/(1 − ε) so the cut law still dissipates exactly W.
//!
//! Unloading and reloading follow the secant to the origin (damage). Compression (δ < 0) is
//! elastic with k whatever the damage: a failed bond becomes a contact.
//!
//! Which W a bond needs so that a crack dissipates Gf per unit area depends on the packing and
//! the crack direction; that rule belongs with the specimen (`fracfit_specimen::fracture`).

use serde::{Deserialize, Serialize};

use crate::error::{DemError, require_positive};

/// Tail cut of the exponential law, as a fraction of the strength.
pub const EXPONENTIAL_TAIL: f64 = 1e-4;

/// Shape of the softening branch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum Softening {
    /// Straight line from (δ₀, S) to (δc, 0).
    #[default]
    Linear,
    /// Two lines with a kink at (δ₀ + r_w·Δ, r_s·S).
    Bilinear {
        /// Kink position along the softening branch, 0 < r_w < 1.
        kink_opening_ratio: f64,
        /// Force at the kink over the strength, 0 < r_s < 1.
        kink_force_ratio: f64,
    },
    /// Exponential decay, F = S·exp(−(δ − δ₀)/λ).
    Exponential,
}

impl Softening {
    /// Petersson's bilinear softening (σ₁ = σt/3 at w₁ = 0.8·Gf/σt, wc = 3.6·Gf/σt).
    pub const PETERSSON: Softening = Softening::Bilinear {
        kink_opening_ratio: 2.0 / 9.0,
        kink_force_ratio: 1.0 / 3.0,
    };
}

/// A normal cohesive law, ready to evaluate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CohesiveLaw {
    stiffness_n_per_m: f64,
    strength_n: f64,
    softening: Softening,
    /// Elastic limit δ₀ (m).
    elastic_limit_m: f64,
    /// Δ for linear and bilinear, λ for exponential (m).
    softening_length_m: f64,
    /// Opening at which the bond has failed (m).
    failure_opening_m: f64,
}

/// History of one bond: the largest opening it has seen.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BondState {
    /// Largest normal opening reached (m).
    pub max_opening_m: f64,
}

/// Inputs of [`CohesiveLaw::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CohesiveParameters {
    /// Normal stiffness k (N/m).
    pub stiffness_n_per_m: f64,
    /// Strength S (N).
    pub strength_n: f64,
    /// Work to failure W (J), the area under the envelope.
    pub work_to_failure_j: f64,
    /// Softening shape.
    pub softening: Softening,
}

impl CohesiveLaw {
    /// Builds the law; W must exceed the elastic energy ½S²/k, or the bond would snap back.
    pub fn new(p: CohesiveParameters) -> Result<Self, DemError> {
        let k = require_positive("bond_stiffness", p.stiffness_n_per_m)?;
        let s = require_positive("bond_strength", p.strength_n)?;
        let w = require_positive("bond_work_to_failure", p.work_to_failure_j)?;
        let d0 = s / k;
        let ws = w - 0.5 * s * d0;
        if ws <= 0.0 {
            return Err(DemError::invalid(
                "fracture_energy",
                format!(
                    "the work to failure per bond, {w:.3e} J, does not exceed the elastic energy \
                     at the strength, {:.3e} J: the bond would snap back; raise the fracture \
                     energy, lower the strength or refine the particles",
                    0.5 * s * d0
                ),
            ));
        }
        let (length, fail) = match p.softening {
            Softening::Linear => {
                let delta = 2.0 * ws / s;
                (delta, d0 + delta)
            }
            Softening::Bilinear {
                kink_opening_ratio: rw,
                kink_force_ratio: rs,
            } => {
                for (field, v) in [("kink_opening_ratio", rw), ("kink_force_ratio", rs)] {
                    if !(v > 0.0 && v < 1.0) {
                        return Err(DemError::invalid(
                            field,
                            format!("must lie in (0, 1), got {v}"),
                        ));
                    }
                }
                let delta = 2.0 * ws / (s * (rw + rs));
                (delta, d0 + delta)
            }
            Softening::Exponential => {
                let lambda = ws / (s * (1.0 - EXPONENTIAL_TAIL));
                (lambda, d0 + lambda * (1.0 / EXPONENTIAL_TAIL).ln())
            }
        };
        Ok(Self {
            stiffness_n_per_m: k,
            strength_n: s,
            softening: p.softening,
            elastic_limit_m: d0,
            softening_length_m: length,
            failure_opening_m: fail,
        })
    }

    /// Stiffness k (N/m).
    #[inline]
    pub fn stiffness_n_per_m(&self) -> f64 {
        self.stiffness_n_per_m
    }

    /// Shape of the softening branch.
    pub fn softening(&self) -> Softening {
        self.softening
    }

    /// Strength S (N).
    pub fn strength_n(&self) -> f64 {
        self.strength_n
    }

    /// Secant stiffness over k at this history: 1 while elastic, 0 once failed.
    #[inline]
    pub fn secant_ratio(&self, state: BondState) -> f64 {
        let max = state.max_opening_m;
        if max <= self.elastic_limit_m {
            return 1.0;
        }
        self.envelope_n(max) / (self.stiffness_n_per_m * max)
    }

    /// Opening at which the bond has fully failed (m).
    pub fn failure_opening_m(&self) -> f64 {
        self.failure_opening_m
    }

    /// Elastic limit δ₀ = S/k (m).
    pub fn elastic_limit_m(&self) -> f64 {
        self.elastic_limit_m
    }

    /// Envelope force at opening δ ≥ 0 (N).
    #[inline]
    pub fn envelope_n(&self, opening_m: f64) -> f64 {
        let (s, d0) = (self.strength_n, self.elastic_limit_m);
        if opening_m <= d0 {
            return self.stiffness_n_per_m * opening_m.max(0.0);
        }
        if opening_m >= self.failure_opening_m {
            return 0.0;
        }
        let x = opening_m - d0;
        let delta = self.softening_length_m;
        match self.softening {
            Softening::Linear => s * (1.0 - x / delta),
            Softening::Bilinear {
                kink_opening_ratio: rw,
                kink_force_ratio: rs,
            } => {
                let xk = rw * delta;
                if x <= xk {
                    s * (1.0 - (1.0 - rs) * x / xk)
                } else {
                    s * rs * (delta - x) / (delta - xk)
                }
            }
            Softening::Exponential => s * (-x / delta).exp(),
        }
    }

    /// Slope of the envelope dF/dδ at opening δ ≥ 0 (N/m); at a kink, the slope of the branch
    /// beyond it (the one a growing opening follows).
    #[inline]
    pub fn envelope_slope_n_per_m(&self, opening_m: f64) -> f64 {
        let (s, d0) = (self.strength_n, self.elastic_limit_m);
        if opening_m < d0 {
            return if opening_m < 0.0 {
                0.0
            } else {
                self.stiffness_n_per_m
            };
        }
        if opening_m >= self.failure_opening_m {
            return 0.0;
        }
        let x = opening_m - d0;
        let delta = self.softening_length_m;
        match self.softening {
            Softening::Linear => -s / delta,
            Softening::Bilinear {
                kink_opening_ratio: rw,
                kink_force_ratio: rs,
            } => {
                let xk = rw * delta;
                if x < xk {
                    -s * (1.0 - rs) / xk
                } else {
                    -s * rs / (delta - xk)
                }
            }
            Softening::Exponential => -s * (-x / delta).exp() / delta,
        }
    }

    /// Derivative of the secant ratio s(δ) = F(δ)/(kδ) where damage grows at δ (1/m): 0 while
    /// elastic, (F′δ − F)/(kδ²) on the softening branch.
    #[inline]
    pub fn secant_ratio_slope_per_m(&self, opening_m: f64) -> f64 {
        if opening_m < self.elastic_limit_m || opening_m >= self.failure_opening_m {
            return 0.0;
        }
        let f = self.envelope_n(opening_m);
        let df = self.envelope_slope_n_per_m(opening_m);
        (df * opening_m - f) / (self.stiffness_n_per_m * opening_m * opening_m)
    }

    /// Area under the envelope from 0 to δ (J), in closed form.
    pub fn envelope_work_j(&self, opening_m: f64) -> f64 {
        let (s, d0, k) = (
            self.strength_n,
            self.elastic_limit_m,
            self.stiffness_n_per_m,
        );
        let o = opening_m.clamp(0.0, self.failure_opening_m);
        if o <= d0 {
            return 0.5 * k * o * o;
        }
        let x = o - d0;
        let delta = self.softening_length_m;
        let soft = match self.softening {
            Softening::Linear => s * (x - 0.5 * x * x / delta),
            Softening::Bilinear {
                kink_opening_ratio: rw,
                kink_force_ratio: rs,
            } => {
                let xk = rw * delta;
                let a = x.min(xk);
                let first = s * (a - 0.5 * (1.0 - rs) * a * a / xk);
                let b = (x - xk).max(0.0);
                let second = s * rs * (b - 0.5 * b * b / (delta - xk));
                first + second
            }
            Softening::Exponential => s * delta * (1.0 - (-x / delta).exp()),
        };
        0.5 * s * d0 + soft
    }

    /// Normal force (N, positive in tension) at opening δ (m) and the updated history.
    pub fn force(&self, opening_m: f64, state: BondState) -> (f64, BondState) {
        if opening_m <= 0.0 {
            return (self.stiffness_n_per_m * opening_m, state);
        }
        let max = state.max_opening_m.max(opening_m);
        let next = BondState { max_opening_m: max };
        if max <= self.elastic_limit_m {
            return (self.stiffness_n_per_m * opening_m, next);
        }
        let secant = self.envelope_n(max) / max;
        (secant * opening_m, next)
    }

    /// True once the bond has failed completely.
    #[inline]
    pub fn is_failed(&self, state: BondState) -> bool {
        state.max_opening_m >= self.failure_opening_m
    }

    /// Energy dissipated by damage so far (J): envelope work to the largest opening minus what
    /// the secant stores there.
    #[inline]
    pub fn dissipated_j(&self, state: BondState) -> f64 {
        let max = state.max_opening_m;
        if max <= self.elastic_limit_m {
            return 0.0;
        }
        self.envelope_work_j(max) - 0.5 * self.envelope_n(max) * max
    }

    /// Elastic energy stored at opening δ (J).
    pub fn stored_j(&self, opening_m: f64, state: BondState) -> f64 {
        let (f, _) = self.force(opening_m, state);
        0.5 * f * opening_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAWS: [Softening; 3] = [
        Softening::Linear,
        Softening::PETERSSON,
        Softening::Exponential,
    ];

    fn law(softening: Softening) -> CohesiveLaw {
        CohesiveLaw::new(CohesiveParameters {
            stiffness_n_per_m: 1.0e9,
            strength_n: 100.0,
            work_to_failure_j: 2.0e-5,
            softening,
        })
        .unwrap()
    }

    /// Trapezoid work of the force along a path of openings, with the law's history.
    fn path_work(l: &CohesiveLaw, path: &[f64]) -> (f64, BondState) {
        const STEPS: usize = 20_000;
        let mut state = BondState::default();
        let (mut f_prev, mut o_prev, mut work) = (0.0, 0.0, 0.0);
        for &target in path {
            let step = (target - o_prev) / STEPS as f64;
            for _ in 0..STEPS {
                let o = o_prev + step;
                let (f, s) = l.force(o, state);
                state = s;
                work += 0.5 * (f + f_prev) * step;
                (f_prev, o_prev) = (f, o);
            }
        }
        (work, state)
    }

    #[test]
    fn every_law_dissipates_its_work_to_failure() {
        for s in LAWS {
            let l = law(s);
            assert!(
                (l.envelope_work_j(l.failure_opening_m()) - 2.0e-5).abs() < 1e-12,
                "{s:?}"
            );
            let (work, state) = path_work(&l, &[l.failure_opening_m() * 1.01]);
            assert!(l.is_failed(state));
            assert!((work - 2.0e-5).abs() < 2e-4 * 2.0e-5, "{s:?}: {work}");
            assert!((l.dissipated_j(state) - 2.0e-5).abs() < 1e-12);
        }
    }

    #[test]
    fn peak_force_is_the_strength_at_the_elastic_limit() {
        for s in LAWS {
            let l = law(s);
            assert!((l.envelope_n(l.elastic_limit_m()) - 100.0).abs() < 1e-9);
            assert!(l.envelope_n(0.5 * l.elastic_limit_m()) < 100.0);
            assert!(l.envelope_n(l.elastic_limit_m() * 1.5) < 100.0);
        }
    }

    #[test]
    fn unloading_follows_the_secant_and_energy_balances_on_any_path() {
        for s in LAWS {
            let l = law(s);
            let peak = l.elastic_limit_m();
            let path = [3.0 * peak, 0.5 * peak, -0.2 * peak, 5.0 * peak, 2.0 * peak];
            let (work, state) = path_work(&l, &path);
            let end = *path.last().unwrap();
            let balance = l.dissipated_j(state) + l.stored_j(end, state);
            assert!(
                (work - balance).abs() < 1e-4 * work,
                "{s:?}: {work} vs {balance}"
            );
            // Back at zero opening the damaged bond carries no force.
            assert_eq!(l.force(0.0, state).0, 0.0);
            // Compression stays elastic with the undamaged stiffness.
            assert!((l.force(-1e-9, state).0 + 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn a_too_small_fracture_energy_names_the_field() {
        let err = CohesiveLaw::new(CohesiveParameters {
            stiffness_n_per_m: 1.0e9,
            strength_n: 100.0,
            work_to_failure_j: 4.0e-6,
            softening: Softening::Linear,
        })
        .unwrap_err();
        assert!(err.to_string().contains("fracture_energy"), "{err}");
        let bad = CohesiveParameters {
            stiffness_n_per_m: 1.0e9,
            strength_n: 100.0,
            work_to_failure_j: 2e-5,
            softening: Softening::Bilinear {
                kink_opening_ratio: 1.5,
                kink_force_ratio: 0.3,
            },
        };
        let err = CohesiveLaw::new(bad).unwrap_err();
        assert!(err.to_string().contains("kink_opening_ratio"), "{err}");
    }
}

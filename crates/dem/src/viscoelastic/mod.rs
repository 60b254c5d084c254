//! A linear viscoelastic bulk: the material law and its time integration (the full and
//! reduced quasi-static levels run it over an assembly's bonds; the lazy one does not).
//!
//! Generalized Maxwell model (a Prony series): the relaxation modulus is
//! E(t) = E∞ + Σᵢ Eᵢ·e^(−t/τᵢ), an equilibrium spring E∞ beside Maxwell arms (spring Eᵢ,
//! dashpot ηᵢ = Eᵢ·τᵢ). The stress of a strain history is the hereditary integral
//! σ(t) = ∫ E(t − s) ε̇(s) ds. Each arm's stress hᵢ is advanced by the recursive exponential
//! update of Simo & Hughes (1998, §10.3; Taylor, Pister & Goudreau 1970): with the strain
//! linear over a step Δt,
//!
//! hᵢ ← e^(−Δt/τᵢ)·hᵢ + Eᵢ·(τᵢ/Δt)·(1 − e^(−Δt/τᵢ))·Δε,
//!
//! which is exact (not an approximation of the integral) for a piecewise-linear strain and
//! unconditionally stable. Over a step the stress is then affine in Δε with the constant
//! incremental modulus E∞ + Σ Eᵢ(τᵢ/Δt)(1 − e^(−Δt/τᵢ)): with a fixed Δt a condensed
//! operator built with it stays valid, and the arms' history enters as a load.

pub mod bulk;
pub mod fit;
mod shift;

pub use shift::Shift;

/// One Maxwell arm: its spring modulus and relaxation time.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PronyTerm {
    /// Spring modulus Eᵢ (Pa).
    pub modulus_pa: f64,
    /// Relaxation time τᵢ (s), at the reference temperature.
    pub tau_s: f64,
}

/// Why a Prony series was refused; each names the term.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ViscoelasticError {
    /// No Maxwell arm: the material would be elastic (use an elastic scene).
    #[error("prony: no term; a viscoelastic material needs at least one (Eᵢ, τᵢ)")]
    Empty,
    /// The equilibrium modulus is negative or not finite.
    #[error("equilibrium_modulus: {0} Pa is not ≥ 0 and finite")]
    Equilibrium(f64),
    /// A term's modulus is not positive and finite.
    #[error("prony[{index}].modulus: {value} Pa is not > 0 and finite")]
    Modulus {
        /// The term.
        index: usize,
        /// Its modulus (Pa).
        value: f64,
    },
    /// A term's relaxation time is not positive and finite.
    #[error("prony[{index}].tau: {value} s is not > 0 and finite")]
    Tau {
        /// The term.
        index: usize,
        /// Its relaxation time (s).
        value: f64,
    },
    /// A time–temperature shift that cannot be evaluated at the test temperature.
    #[error("shift: {0}")]
    Shift(String),
    /// A dynamic-modulus table that cannot be fitted.
    #[error("dynamic modulus table: {0}")]
    Table(String),
}

/// A generalized Maxwell model: E(t) = E∞ + Σ Eᵢ·e^(−t/τᵢ).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Prony {
    /// Equilibrium (long-time) modulus E∞ (Pa).
    pub equilibrium_pa: f64,
    /// The Maxwell arms.
    pub terms: Vec<PronyTerm>,
}

impl Prony {
    /// The series, checked: E∞ ≥ 0, every Eᵢ > 0 and τᵢ > 0, all finite, at least one arm.
    pub fn new(equilibrium_pa: f64, terms: Vec<PronyTerm>) -> Result<Self, ViscoelasticError> {
        if !(equilibrium_pa.is_finite() && equilibrium_pa >= 0.0) {
            return Err(ViscoelasticError::Equilibrium(equilibrium_pa));
        }
        if terms.is_empty() {
            return Err(ViscoelasticError::Empty);
        }
        for (index, t) in terms.iter().enumerate() {
            if !(t.modulus_pa.is_finite() && t.modulus_pa > 0.0) {
                return Err(ViscoelasticError::Modulus {
                    index,
                    value: t.modulus_pa,
                });
            }
            if !(t.tau_s.is_finite() && t.tau_s > 0.0) {
                return Err(ViscoelasticError::Tau {
                    index,
                    value: t.tau_s,
                });
            }
        }
        Ok(Self {
            equilibrium_pa,
            terms,
        })
    }

    /// An elastic material as a series without arms: E(t) = E∞ = `modulus_pa` (a phase of a
    /// viscoelastic bulk that does not relax).
    pub fn elastic(modulus_pa: f64) -> Self {
        Self {
            equilibrium_pa: modulus_pa,
            terms: Vec::new(),
        }
    }

    /// The glassy (instantaneous) modulus E∞ + Σ Eᵢ (Pa).
    pub fn glassy_pa(&self) -> f64 {
        self.equilibrium_pa + self.terms.iter().map(|t| t.modulus_pa).sum::<f64>()
    }

    /// The relaxation modulus E(t) (Pa).
    pub fn relaxation_pa(&self, t_s: f64) -> f64 {
        self.equilibrium_pa
            + self
                .terms
                .iter()
                .map(|t| t.modulus_pa * (-t_s / t.tau_s).exp())
                .sum::<f64>()
    }

    /// The same series with every relaxation time multiplied by a_T (a time–temperature
    /// shift: colder, a_T > 1 and the material relaxes slower; a test at temperature T and
    /// rate r sees the reference material at rate r·a_T).
    pub fn shifted(&self, a_t: f64) -> Self {
        Self {
            equilibrium_pa: self.equilibrium_pa,
            terms: self
                .terms
                .iter()
                .map(|t| PronyTerm {
                    modulus_pa: t.modulus_pa,
                    tau_s: t.tau_s * a_t,
                })
                .collect(),
        }
    }

    /// The incremental modulus of a step Δt with the strain linear over it (Pa):
    /// E∞ + Σ Eᵢ·g(Δt/τᵢ), g(x) = (1 − e^(−x))/x, from the glassy modulus (Δt → 0) to E∞
    /// (Δt → ∞).
    pub fn incremental_pa(&self, dt_s: f64) -> f64 {
        self.equilibrium_pa
            + self
                .terms
                .iter()
                .map(|t| t.modulus_pa * ramp_factor(dt_s / t.tau_s))
                .sum::<f64>()
    }
}

/// What a step of Δt does to each arm: its exponentials, computed once per step and shared
/// by every bond (they were two thirds of a viscoelastic reduced run's time).
#[derive(Debug, Clone, PartialEq)]
pub struct StepFactors {
    dt_s: f64,
    arms: Vec<ArmFactors>,
}

/// One arm's exponentials over a step, x = Δt/τ.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ArmFactors {
    /// e^(−x).
    decay: f64,
    /// g(x) = (1 − e^(−x))/x.
    ramp: f64,
    /// 1 − e^(−x).
    one_minus: f64,
    /// 1 − e^(−2x).
    one_minus_2: f64,
}

impl Prony {
    /// The exponentials of a step of `dt_s`.
    pub fn step_factors(&self, dt_s: f64) -> StepFactors {
        StepFactors {
            dt_s,
            arms: self
                .terms
                .iter()
                .map(|t| {
                    let x = dt_s / t.tau_s;
                    ArmFactors {
                        decay: (-x).exp(),
                        ramp: ramp_factor(x),
                        one_minus: -(-x).exp_m1(),
                        one_minus_2: -(-2.0 * x).exp_m1(),
                    }
                })
                .collect(),
        }
    }
}

impl StepFactors {
    /// The step's Δt (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Each arm's e^(−Δt/τ).
    pub fn decays(&self) -> impl Iterator<Item = f64> + '_ {
        self.arms.iter().map(|a| a.decay)
    }
}

/// g(x) = (1 − e^(−x))/x, with its limit 1 at x → 0 (computed with `exp_m1`, so small x
/// keep their digits).
fn ramp_factor(x: f64) -> f64 {
    if x < 1e-12 { 1.0 } else { -(-x).exp_m1() / x }
}

/// The arms' stresses of one element under a uniaxial strain history, with the viscous
/// energy dissipated so far.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PronyState {
    /// Strain (–).
    pub strain: f64,
    /// Each arm's stress hᵢ (Pa).
    pub arm_pa: Vec<f64>,
    /// Viscous energy dissipated per unit volume so far (J/m³).
    pub dissipated_j_m3: f64,
}

impl PronyState {
    /// At rest: zero strain, relaxed arms.
    pub fn new(prony: &Prony) -> Self {
        Self {
            strain: 0.0,
            arm_pa: vec![0.0; prony.terms.len()],
            dissipated_j_m3: 0.0,
        }
    }

    /// The stress (Pa): E∞·ε + Σ hᵢ.
    pub fn stress_pa(&self, prony: &Prony) -> f64 {
        prony.equilibrium_pa * self.strain + self.arm_pa.iter().sum::<f64>()
    }

    /// Energy stored per unit volume (J/m³): ½E∞ε² + Σ hᵢ²/(2Eᵢ).
    pub fn stored_j_m3(&self, prony: &Prony) -> f64 {
        0.5 * prony.equilibrium_pa * self.strain * self.strain
            + prony
                .terms
                .iter()
                .zip(&self.arm_pa)
                .map(|(t, h)| 0.5 * h * h / t.modulus_pa)
                .sum::<f64>()
    }

    /// The stress's mean over a step of `dt_s` with the strain growing linearly by
    /// `d_strain` (Pa), from this state: E∞·ε̄ + Σ [bᵢ + (hᵢ₀ − bᵢ)·g(Δt/τᵢ)], bᵢ = ηᵢ·ε̇,
    /// g(x) = (1 − e^(−x))/x. Its product with Δε is the step's exact work per unit volume.
    pub fn mean_stress_pa(&self, prony: &Prony, dt_s: f64, d_strain: f64) -> f64 {
        self.mean_stress_with(prony, &prony.step_factors(dt_s), d_strain)
    }

    /// [`PronyState::mean_stress_pa`] with the step's exponentials given.
    pub fn mean_stress_with(&self, prony: &Prony, step: &StepFactors, d_strain: f64) -> f64 {
        let dt_s = step.dt_s;
        let mean_strain = self.strain + 0.5 * d_strain;
        if dt_s <= 0.0 {
            // A jump: the arms' springs alone, linear over it.
            return prony.equilibrium_pa * mean_strain
                + self
                    .arm_pa
                    .iter()
                    .zip(&prony.terms)
                    .map(|(h, t)| h + 0.5 * t.modulus_pa * d_strain)
                    .sum::<f64>();
        }
        let rate = d_strain / dt_s;
        prony.equilibrium_pa * mean_strain
            + self
                .arm_pa
                .iter()
                .zip(&prony.terms)
                .zip(&step.arms)
                .map(|((h, t), f)| {
                    let b = t.modulus_pa * t.tau_s * rate;
                    b + (h - b) * f.ramp
                })
                .sum::<f64>()
    }

    /// Advances by `dt_s` with the strain growing linearly by `d_strain`: the exact
    /// recursion for each arm, and the exact dissipation ∫ hᵢ²/ηᵢ dt over the step (with
    /// hᵢ(s) = bᵢ + (hᵢ₀ − bᵢ)e^(−s/τᵢ), bᵢ = ηᵢ·ε̇).
    pub fn advance(&mut self, prony: &Prony, dt_s: f64, d_strain: f64) {
        self.advance_with(prony, &prony.step_factors(dt_s), d_strain);
    }

    /// [`PronyState::advance`] with the step's exponentials given.
    pub fn advance_with(&mut self, prony: &Prony, step: &StepFactors, d_strain: f64) {
        let dt_s = step.dt_s;
        if dt_s <= 0.0 {
            // An instantaneous jump: every arm responds with its spring alone.
            for (h, t) in self.arm_pa.iter_mut().zip(&prony.terms) {
                *h += t.modulus_pa * d_strain;
            }
            self.strain += d_strain;
            return;
        }
        let rate = d_strain / dt_s;
        for ((h, t), f) in self.arm_pa.iter_mut().zip(&prony.terms).zip(&step.arms) {
            let eta = t.modulus_pa * t.tau_s;
            let b = eta * rate;
            let c = *h - b;
            // ∫₀^Δt (b + c e^(−s/τ))² ds / η
            self.dissipated_j_m3 += (b * b * dt_s
                + 2.0 * b * c * t.tau_s * f.one_minus
                + 0.5 * c * c * t.tau_s * f.one_minus_2)
                / eta;
            *h = f.decay * *h + t.modulus_pa * f.ramp * d_strain;
        }
        self.strain += d_strain;
    }
}

/// The stress (Pa) at `t_s` of a piecewise-linear strain history through `points`
/// `(time_s, strain)` (times increasing, from strain 0), by the hereditary integral in closed
/// form segment by segment: each segment of rate r from t_a to t_b gives
/// r·[E∞(t_b − t_a) + Σ Eᵢτᵢ(e^(−(t−t_b)/τᵢ) − e^(−(t−t_a)/τᵢ))]. The independent reference
/// of [`PronyState::advance`].
pub fn hereditary_stress_pa(prony: &Prony, points: &[(f64, f64)], t_s: f64) -> f64 {
    let mut sigma = 0.0;
    let mut last = (0.0, 0.0);
    for &(tb, eb) in points.iter().filter(|p| p.0 <= t_s) {
        let (ta, ea) = last;
        if tb > ta {
            let r = (eb - ea) / (tb - ta);
            sigma += r * prony.equilibrium_pa * (tb - ta);
            for term in &prony.terms {
                let ret = |s: f64| (-(t_s - s) / term.tau_s).exp();
                sigma += r * term.modulus_pa * term.tau_s * (ret(tb) - ret(ta));
            }
        } else {
            // A jump at one instant.
            sigma += (eb - ea) * prony.relaxation_pa(t_s - tb);
        }
        last = (tb, eb);
    }
    sigma
}

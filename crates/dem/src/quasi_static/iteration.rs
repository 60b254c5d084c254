//! One load step under CMOD control: find displacements x and the load P with
//! f_int(x) = P·e and g·x = CMOD target.
//!
//! Each iteration linearises with the secant matrix K (positive definite through softening)
//! and borders it with the constraint (bordering algorithm, two solves with one factor):
//! K a = r, K b = e, ΔP = (c* − g·x − g·a)/(g·b), Δx = a + ΔP·b.

use super::system::{Evaluation, System};
use crate::anderson::Anderson;
use crate::element::ElementState;
use crate::error::DemError;
use crate::factor::Factor;

/// The linear CMOD functional in unknown space: CMOD = g·x + offset.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeVector {
    /// Coefficients on the unknowns.
    pub g: Vec<f64>,
    /// Contribution of prescribed DOFs (m).
    pub offset_m: f64,
}

impl GaugeVector {
    /// CMOD at unknowns `x` (m).
    pub fn value(&self, x: &[f64]) -> f64 {
        self.offset_m + dot(&self.g, x)
    }
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(crate) fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Residual r = P·e − f_int at an evaluation.
pub(crate) fn residual(force: &[f64], load_unknown: usize, p: f64) -> Vec<f64> {
    let mut r: Vec<f64> = force.iter().map(|f| -f).collect();
    r[load_unknown] += p;
    r
}

/// What one step needs.
#[derive(Debug)]
pub struct StepInput<'s> {
    /// Target CMOD (m).
    pub target_m: f64,
    /// Start values of the unknowns (a predictor).
    pub x: Vec<f64>,
    /// Start value of the load (N).
    pub load_n: f64,
    /// Committed element states from the last converged step.
    pub committed: &'s [ElementState],
    /// Force residual tolerance (N).
    pub tolerance_n: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

/// A converged step.
#[derive(Debug, Clone)]
pub struct StepOutput {
    /// Unknowns.
    pub x: Vec<f64>,
    /// Load on the load group (N).
    pub load_n: f64,
    /// Evaluation at the solution (the states to commit).
    pub eval: Evaluation,
    /// Iterations used.
    pub iterations: usize,
    /// Largest residual force at each iterate (N), the last the converged one's.
    pub residuals_n: Vec<f64>,
}

/// Why a step did not converge.
#[derive(Debug, Clone)]
pub enum StepFailure {
    /// Ran out of iterations with this residual (N).
    NotConverged {
        /// Largest residual force at the last iterate (N).
        residual_n: f64,
        /// The element where the residual is largest, when the iteration diverged.
        element: Option<usize>,
    },
    /// A hard error (singular matrix, non-finite value).
    Error(DemError),
}

/// Growth of the residual at which an iteration counts as diverged and its step stops at once
/// (–), over the larger of the step's first residual, the load and the tolerance. Diverging
/// iterations ran on to residuals of 10³⁹–10⁶³ N, every step cut taking its full iterations.
/// At 10⁶ the seed-scale DC(T)'s first step, whose iterate passes 5.6·10⁴ N (5·10⁶ times its
/// tolerance, from a zero start and load) on its way to converging, stopped.
pub const DIVERGENCE_GROWTH: f64 = 1e8;

/// True when `residual_n` has grown past [`DIVERGENCE_GROWTH`] times the larger of `first_n`,
/// `load_n` and `tolerance_n`, or is not finite.
pub(crate) fn diverged(residual_n: f64, first_n: f64, load_n: f64, tolerance_n: f64) -> bool {
    let scale = first_n.max(load_n.abs()).max(tolerance_n);
    !residual_n.is_finite() || residual_n > DIVERGENCE_GROWTH * scale
}

/// What a step's divergence test compares with: its first residual, its starting load and
/// the tolerance.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Watch {
    pub first_n: f64,
    pub start_load_n: f64,
    pub tolerance_n: f64,
}

impl Watch {
    /// The failure of an iterate at load `p` with residual `r` whose largest entry
    /// `residual_n` diverged (see [`diverged`]), naming the element where it is largest.
    pub(crate) fn divergence(
        &self,
        system: &System<'_>,
        r: &[f64],
        residual_n: f64,
        p: f64,
    ) -> Option<StepFailure> {
        let bad = !p.is_finite()
            || diverged(
                residual_n,
                self.first_n,
                self.start_load_n,
                self.tolerance_n,
            );
        bad.then(|| StepFailure::NotConverged {
            residual_n,
            element: argmax_abs(r).and_then(|dof| system.element_at_unknown(dof)),
        })
    }
}

/// True when the control's row holds: the gauge within 10⁻⁹ of its target.
pub(crate) fn on_target(gap_m: f64, target_m: f64) -> bool {
    gap_m.abs() <= 1e-9 * target_m.abs().max(1e-9)
}

/// Index of the largest |v|.
pub(crate) fn argmax_abs(v: &[f64]) -> Option<usize> {
    v.iter()
        .enumerate()
        .filter(|(_, x)| x.is_finite())
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .map(|(k, _)| k)
}

/// The iteration matrix's factor and K⁻¹e, kept across iterations and steps. Damage only
/// grows, so an older secant matrix is stiffer than the current one and the iteration with it
/// still converges (Anderson acceleration makes up the speed); it is refactored when a step
/// struggles.
#[derive(Debug, Default)]
pub struct FactorCache {
    factor: Option<(Factor, Vec<f64>)>,
    /// Factorisations made.
    pub factorisations: usize,
    /// Set to refactor before the next iteration.
    pub stale: bool,
}

/// Iterations with one factor before a step refactors and restarts the acceleration.
const ITERATIONS_PER_FACTOR: usize = 12;

/// Steps of history for Anderson acceleration.
const ANDERSON_DEPTH: usize = 6;

/// Solves one step.
pub fn solve_step(
    system: &System<'_>,
    load_unknown: usize,
    gauge: &GaugeVector,
    input: StepInput<'_>,
    cache: &mut FactorCache,
) -> Result<StepOutput, StepFailure> {
    let StepInput {
        target_m,
        mut x,
        load_n: mut p,
        committed,
        tolerance_n,
        max_iterations,
    } = input;
    let n = x.len();
    let mut residual_n = f64::INFINITY;
    let mut first_n = f64::INFINITY;
    let mut aa = Anderson::new(ANDERSON_DEPTH);
    let mut since_factor = 0;
    let mut last_element = None;
    // The divergence tests scale with the step's starting load: an iterate's load diverges
    // with its displacements (case 2 at R = 1.0 mm ended at 7·10³⁶ N, no element named).
    let start_load_n = p;
    let mut residuals_n = Vec::new();
    for it in 0..=max_iterations {
        let u = system.map().expand(&x);
        let eval = system.evaluate(&u, committed);
        let r = residual(&eval.force, load_unknown, p);
        residual_n = max_abs(&r);
        residuals_n.push(residual_n);
        if it == 0 {
            first_n = residual_n;
        }
        let watch = Watch {
            first_n,
            start_load_n,
            tolerance_n,
        };
        if let Some(failure) = watch.divergence(system, &r, residual_n, p) {
            return Err(failure);
        }
        let gap_m = target_m - gauge.value(&x);
        let tolerance_n = super::residual_tolerance_n(tolerance_n, p);
        if it > 0 && residual_n <= tolerance_n && on_target(gap_m, target_m) {
            return Ok(StepOutput {
                x,
                load_n: p,
                eval,
                iterations: it,
                residuals_n,
            });
        }
        if it == max_iterations {
            // A step that ran out of iterations far above its load has diverged too, only
            // from a first residual too large for the growth test: name where.
            if residual_n > DIVERGENCE_GROWTH * start_load_n.abs().max(tolerance_n) {
                last_element = argmax_abs(&r).and_then(|dof| system.element_at_unknown(dof));
            }
            break;
        }
        if cache.factor.is_none() || cache.stale || since_factor == ITERATIONS_PER_FACTOR {
            let factor = system.factor(&eval.responses).map_err(StepFailure::Error)?;
            let mut e = vec![0.0; n];
            e[load_unknown] = 1.0;
            let mut cols = [e];
            factor.solve(&mut cols);
            let [b] = cols;
            cache.factor = Some((factor, b));
            cache.factorisations += 1;
            cache.stale = false;
            since_factor = 0;
            aa.clear();
        }
        since_factor += 1;
        let Some((factor, b)) = cache.factor.as_ref() else {
            return Err(StepFailure::NotConverged {
                residual_n,
                element: None,
            });
        };
        let mut cols = [r];
        factor.solve(&mut cols);
        let [a] = cols;
        let gb = dot(&gauge.g, b);
        if gb.abs() <= f64::MIN_POSITIVE || !gb.is_finite() {
            return Err(StepFailure::Error(DemError::SingularSystem {
                detail: "the CMOD gauge does not respond to the load".into(),
            }));
        }
        let dp = (gap_m - dot(&gauge.g, &a)) / gb;
        // Fixed-point map on z = (x, P): G(z) = z + Δz.
        let mut f: Vec<f64> = a.iter().zip(b).map(|(ak, bk)| ak + dp * bk).collect();
        f.push(dp);
        let mut g: Vec<f64> = x.iter().zip(&f).map(|(xk, fk)| xk + fk).collect();
        g.push(p + dp);
        let mut z = aa.next(g, f);
        p = z.pop().unwrap_or(p);
        x = z;
    }
    Err(StepFailure::NotConverged {
        residual_n,
        element: last_element,
    })
}

//! One load step by Newton's method on the full system, with the consistent tangent.
//!
//! Unknowns x and the load P; residual r = P·e − f_int(x) and the control's row c·x = c*
//! (the CMOD gauge, or the followed bonds' dissipation). Each iteration factors the bordered
//! tangent system
//!
//! ```text
//! [ K_t  −e ] [Δx]   [ r          ]
//! [ cᵀ    0 ] [ΔP] = [ c* − c·x   ]
//! ```
//!
//! with K_t the elastic bonds plus each element's consistent tangent
//! ([`crate::contact::Response::tangent`]), by sparse LU ([`crate::lu`]): K_t is indefinite
//! once bonds soften and singular at a limit point of the load, where the bordered matrix is
//! still regular, so the secant iteration's bordering (two solves with K) does not carry
//! over. Every iterate is a trial from the committed states, so a backtracking line search on
//! ‖r‖₂ is valid: once the control's row holds (it is linear, so after the first full step)
//! a step is shortened until the residual falls, and a step along which it cannot fall ends
//! the try as not converged (the driver then cuts it) rather than wandering.

use super::iteration::{
    DIVERGENCE_GROWTH, GaugeVector, StepFailure, StepInput, StepOutput, Watch, argmax_abs, max_abs,
    on_target, residual,
};
use super::system::{STIFFNESS_FLOOR, Scatter, System, Triangle, local_dofs, scatter};
use crate::error::DemError;
use crate::lu::LuPattern;

/// Shortest step the line search tries before the step gives up (–).
const MIN_STEP_LENGTH: f64 = 1.0 / 16.0;

/// Sufficient decrease of ‖r‖₂ along a step of length α: ‖r(α)‖ ≤ (1 − ARMIJO·α)·‖r(0)‖.
const ARMIJO: f64 = 1e-4;

/// The tangent matrix on a fixed pattern (both triangles), bordered by the load's column
/// and the control's row; the LU analysis is redone only when the row's pattern changes.
#[derive(Debug)]
pub(crate) struct TangentMatrix {
    n: usize,
    entries: Vec<(usize, usize)>,
    elastic_values: Vec<f64>,
    /// Where each bond's entries end in `elastic_values`.
    bond_entries_end: Vec<usize>,
    element_scatter: Vec<Vec<Scatter>>,
    load_unknown: usize,
    /// The row's nonzero unknowns and the pattern analysed with them.
    bordered: Option<(Vec<usize>, LuPattern)>,
    /// The values the pattern's factor was made with: where an iterate's tangent is the
    /// same (every element on the branch it was on: the elastic ramp, a crack's stuck
    /// faces), the factor serves again and Newton costs a solve.
    factored_values: Vec<f64>,
    /// Numeric factorisations made.
    pub factorisations: usize,
}

impl TangentMatrix {
    /// The pattern and the elastic bonds' values of `system`.
    pub(crate) fn new(system: &System<'_>, load_unknown: usize) -> Self {
        let map = system.map();
        let mut entries = Vec::new();
        let mut elastic_values = Vec::new();
        let mut bond_entries_end = Vec::with_capacity(system.assembly.bonds.len());
        for (bond, g) in system.assembly.bonds.iter().zip(&system.bond_geoms) {
            let k = g.stiffness(bond.springs.kn_n_per_m, bond.springs.ks_n_per_m);
            let dofs = local_dofs(bond.i, bond.j);
            for s in scatter(map, &dofs, Triangle::Both, &mut entries) {
                elastic_values.push(s.factor * k[s.a as usize][s.b as usize]);
            }
            bond_entries_end.push(elastic_values.len());
        }
        let element_scatter = system
            .elements
            .iter()
            .map(|e| scatter(map, &local_dofs(e.i, e.j), Triangle::Both, &mut entries))
            .collect();
        Self {
            n: map.unknowns(),
            entries,
            elastic_values,
            bond_entries_end,
            element_scatter,
            load_unknown,
            bordered: None,
            factored_values: Vec::new(),
            factorisations: 0,
        }
    }

    /// The analysed pattern for a row with these nonzero unknowns.
    fn pattern(&mut self, row: &[usize]) -> Result<&mut LuPattern, DemError> {
        let fresh = self.bordered.as_ref().is_none_or(|(r, _)| r != row);
        if fresh {
            let n = self.n;
            let mut entries = self.entries.clone();
            entries.push((self.load_unknown, n));
            entries.extend(row.iter().map(|&j| (n, j)));
            self.bordered = Some((row.to_vec(), LuPattern::new(n + 1, &entries)?));
            self.factored_values.clear();
        }
        self.bordered
            .as_mut()
            .map(|(_, p)| p)
            .ok_or_else(|| DemError::invalid("tangent", "no tangent pattern"))
    }

    /// Factors the bordered tangent at the elements' `responses` with the control's row `g`.
    fn factor(
        &mut self,
        system: &System<'_>,
        responses: &[crate::contact::Response],
        g: &GaugeVector,
    ) -> Result<&mut LuPattern, DemError> {
        let mut values = self.elastic_values.clone();
        if let Some(b) = &system.bulk {
            let mut start = 0;
            for (k, &end) in self.bond_entries_end.iter().enumerate() {
                let scale = b.scale.of_bond(k);
                values[start..end].iter_mut().for_each(|v| *v *= scale);
                start = end;
            }
        }
        values.resize(self.entries.len(), 0.0);
        for ((e, r), sc) in system
            .elements
            .iter()
            .zip(responses)
            .zip(&self.element_scatter)
        {
            let (kn0, ks0) = e.nominal_stiffness();
            // A diagonal entry in [0, floor) gets the secant's floor: an open contact has no
            // tangent, and a particle held by it alone would make the system singular. A
            // softening bond's negative entry is kept.
            let mut t = r.tangent;
            for (d, k0) in [(0, kn0), (1, ks0)] {
                if (0.0..STIFFNESS_FLOOR * k0).contains(&t[d][d]) {
                    t[d][d] = STIFFNESS_FLOOR * k0;
                }
            }
            let k = e.geometry.tangent_stiffness(&t);
            for s in sc {
                values[s.entry] += s.factor * k[s.a as usize][s.b as usize];
            }
        }
        let row: Vec<usize> = (0..self.n).filter(|&j| g.g[j] != 0.0).collect();
        values.push(-1.0);
        values.extend(row.iter().map(|&j| g.g[j]));
        let pattern = self.pattern(&row)?;
        values.resize(pattern.entry_count(), 0.0);
        if values != self.factored_values {
            self.factored_values.clear();
            let pattern = self.pattern(&row)?;
            pattern.factor(&values)?;
            self.factorisations += 1;
            self.factored_values = values;
        }
        self.pattern(&row)
    }
}

fn l2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Solves one step by Newton's method from the predictor in `input`.
pub(crate) fn solve_step(
    system: &System<'_>,
    tangent: &mut TangentMatrix,
    gauge: &GaugeVector,
    input: StepInput<'_>,
) -> Result<StepOutput, StepFailure> {
    let StepInput {
        target_m,
        mut x,
        load_n: mut p,
        committed,
        tolerance_n,
        max_iterations,
    } = input;
    let load_unknown = tangent.load_unknown;
    let start_load_n = p;
    let mut eval = system.evaluate(&system.map().expand(&x), committed);
    let mut r = residual(&eval.force, load_unknown, p);
    let mut first_n = f64::NAN;
    let mut residuals_n = Vec::new();
    for it in 0..=max_iterations {
        let residual_n = max_abs(&r);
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
        let tol_n = super::residual_tolerance_n(tolerance_n, p);
        let on_row = on_target(gap_m, target_m);
        if it > 0 && residual_n <= tol_n && on_row {
            return Ok(StepOutput {
                x,
                load_n: p,
                eval,
                iterations: it,
                residuals_n,
            });
        }
        if it == max_iterations {
            let element = (residual_n > DIVERGENCE_GROWTH * start_load_n.abs().max(tolerance_n))
                .then(|| argmax_abs(&r).and_then(|dof| system.element_at_unknown(dof)))
                .flatten();
            return Err(StepFailure::NotConverged {
                residual_n,
                element,
            });
        }
        let factor = tangent
            .factor(system, &eval.responses, gauge)
            .map_err(StepFailure::Error)?;
        let mut d = r.clone();
        d.push(gap_m);
        factor.solve(&mut d).map_err(StepFailure::Error)?;
        if d.iter().any(|v| !v.is_finite()) {
            return Err(StepFailure::NotConverged {
                residual_n,
                element: None,
            });
        }
        let dp = d.pop().unwrap_or(0.0);
        let norm0 = l2(&r);
        let mut alpha = 1.0;
        loop {
            let xt: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + alpha * b).collect();
            let pt = p + alpha * dp;
            let et = system.evaluate(&system.map().expand(&xt), committed);
            let rt = residual(&et.force, load_unknown, pt);
            // Off the row the full step is taken: it is what puts the iterate on it.
            let accept =
                !on_row || l2(&rt) <= (1.0 - ARMIJO * alpha) * norm0 || residual_n <= tol_n;
            if accept {
                (x, p, eval, r) = (xt, pt, et, rt);
                break;
            }
            alpha *= 0.5;
            if alpha < MIN_STEP_LENGTH {
                return Err(StepFailure::NotConverged {
                    residual_n,
                    element: None,
                });
            }
        }
    }
    Err(StepFailure::NotConverged {
        residual_n: f64::NAN,
        element: None,
    })
}

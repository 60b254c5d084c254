//! One CMOD step of a condensed problem: Newton (then secant with Anderson acceleration)
//! iterations on the active set, the elements whose response differs from nominal.

use faer::Mat;
use faer::linalg::solvers::Solve;

use crate::anderson::Anderson;
use crate::element::{Element, ElementLaw, ElementState};
use crate::quasi_static::iteration::{StepFailure, argmax_abs, diverged};
use crate::quasi_static::system::STIFFNESS_FLOOR;
use crate::quasi_static::{Control, LevelInput, LevelOutput};

use super::operator::{Operator, axpy};

/// Newton iterations before a step falls back to secant iterations.
const NEWTON_ITERATIONS: usize = 8;
/// A chord step is taken while each iteration cuts the residual to at most this share.
const CHORD_CONTRACTION: f64 = 0.25;
/// Secant iterations with one factored system before it is refactored.
const SECANT_ITERATIONS_PER_FACTOR: usize = 12;

/// True when every element of `inner` (sorted) is in `outer` (sorted).
fn covers(outer: &[usize], inner: &[usize]) -> bool {
    let mut rest = outer.iter();
    inner.iter().all(|k| rest.any(|o| o == k))
}

/// The iteration's memory between steps: the last factored active-set system, reused while
/// it contracts (also into the next step), and how many were factored.
#[derive(Debug, Default)]
pub(crate) struct ActiveSet {
    /// Factorisations of the active-set system.
    pub factorisations: usize,
    /// The last factored system.
    pub chord: Option<Chord>,
    /// The last iterate of a step that did not converge: variables and trial states.
    pub unconverged: Option<(Vec<f64>, Vec<ElementState>)>,
}

/// What a viscoelastic bulk's history load f_h adds to the condensed relations: with
/// h = K0⁻¹f_h, δ = P·α − A·G − Bᵀh, CMOD = P·c0 − γᵀG − gᵀh and Δ = P·β0 − αᵀG − eᵀh.
/// Constant over a step, so the linearisation is the elastic one.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct HistoryOffset {
    /// Bᵀh, per element variable (m).
    pub delta_m: Vec<f64>,
    /// gᵀh (m).
    pub cmod_m: f64,
    /// eᵀh (m).
    pub load_point_m: f64,
}

/// Element forces, 2×2 iteration blocks (∂F/∂δ − D0) and trial states at δ.
struct Eval {
    force: Vec<f64>,
    blocks: Vec<[[f64; 2]; 2]>,
    states: Vec<ElementState>,
    stored_j: f64,
}

/// The bordered system's last row: the CMOD condition, or the followed bonds' dissipation.
#[derive(Debug, Clone, PartialEq)]
enum Row {
    /// P·c0 − γᵀG = CMOD.
    Cmod,
    /// Σ wₖ·δnₖ over these elements (sorted) and rates = target.
    Dissipation(Vec<usize>, Vec<f64>),
}

impl Row {
    fn of(control: &Control) -> Self {
        match control {
            Control::Cmod { .. } => Self::Cmod,
            Control::Dissipation { followed, .. } => {
                Self::Dissipation(followed.bonds.clone(), followed.rates_n.clone())
            }
        }
    }

    /// Element k's weight in the row, if it is followed.
    fn weight(&self, k: usize) -> Option<f64> {
        match self {
            Self::Cmod => None,
            Self::Dissipation(bonds, rates) => bonds.binary_search(&k).ok().map(|q| rates[q]),
        }
    }
}

/// How the active-set system is linearised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Linearisation {
    /// Consistent tangent by forward differences: quadratic convergence where smooth.
    Tangent,
    /// Secant stiffness: slower, but always positive.
    Secant,
}

fn evaluate(
    elements: &[Element],
    delta: &[f64],
    committed: &[ElementState],
    d0: &[f64],
    mode: Linearisation,
) -> Eval {
    let m = elements.len();
    let mut out = Eval {
        force: vec![0.0; 2 * m],
        blocks: vec![[[0.0; 2]; 2]; m],
        states: Vec::with_capacity(m),
        stored_j: 0.0,
    };
    for (k, (e, s)) in elements.iter().zip(committed).enumerate() {
        let (dn, ds) = (delta[2 * k], delta[2 * k + 1]);
        let (r, next) = e.evaluate_relative(dn, ds, *s);
        out.force[2 * k] = r.normal_n;
        out.force[2 * k + 1] = r.shear_n;
        out.stored_j += r.stored_j;
        out.states.push(next);
        let (kn0, ks0) = (d0[2 * k], d0[2 * k + 1]);
        let nominal = r.normal_n == kn0 * dn && r.shear_n == ks0 * ds;
        let block = if nominal {
            [[0.0; 2]; 2]
        } else if mode == Linearisation::Tangent {
            let eps = (1e-7 * (dn.abs() + ds.abs())).max(1e-14);
            let (rn, _) = e.evaluate_relative(dn + eps, ds, *s);
            let (rs, _) = e.evaluate_relative(dn, ds + eps, *s);
            // An open contact has no tangent: give it the floor stiffness in the iteration
            // matrix, as the full level does, or a particle held only by it makes the system
            // singular (the DC(T) at R = 0.7 mm, whose pin contacts opened at the first steps,
            // blew up to 10⁷ N). A softening bond's negative tangent is kept.
            let floored = |k: f64, k0: f64| {
                if (0.0..STIFFNESS_FLOOR * k0).contains(&k) {
                    STIFFNESS_FLOOR * k0
                } else {
                    k
                }
            };
            [
                [
                    floored((rn.normal_n - r.normal_n) / eps, kn0) - kn0,
                    (rs.normal_n - r.normal_n) / eps,
                ],
                [
                    (rn.shear_n - r.shear_n) / eps,
                    floored((rs.shear_n - r.shear_n) / eps, ks0) - ks0,
                ],
            ]
        } else {
            let kn = r.normal_stiffness_n_per_m.max(STIFFNESS_FLOOR * kn0);
            let ks = r.shear_stiffness_n_per_m.max(STIFFNESS_FLOOR * ks0);
            [[kn - kn0, 0.0], [0.0, ks - ks0]]
        };
        out.blocks[k] = block;
    }
    out
}

impl ActiveSet {
    /// Newton (then secant with Anderson) iterations of one step on the operator `c`, with a
    /// bulk's history `offset` if it has one; the residual is measured in force with the
    /// condensed nominal stiffnesses `scale`. The bulk's energy is in the output's
    /// `stored_j` for an elastic bulk only (a viscoelastic one's is its arms').
    pub(crate) fn iterate(
        &mut self,
        elements: &[Element],
        (c, offset): (&Operator, Option<&HistoryOffset>),
        scale: &[f64],
        input: LevelInput<'_>,
    ) -> Result<LevelOutput, StepFailure> {
        let n = c.size;
        let LevelInput {
            control,
            z: mut delta,
            load_n: mut p,
            committed,
            tolerance_n,
            max_iterations,
        } = input;
        let target_m = control.target();
        let row = Row::of(&control);
        if let Row::Dissipation(bonds, _) = &row
            && bonds.iter().any(|&k| k >= elements.len())
        {
            return Err(StepFailure::Error(crate::error::DemError::invalid(
                "control",
                "a followed bond is not an element of the condensed problem",
            )));
        }
        let mut aa = Anderson::new(6);
        let mut chord = self.chord.take();
        let mut mode = Linearisation::Tangent;
        let mut residual_n = f64::INFINITY;
        let mut first_n = f64::INFINITY;
        let mut rising = 0;
        let mut secant_uses = 0;
        let mut residuals_n = Vec::new();
        for it in 0..=max_iterations {
            let ev = evaluate(elements, &delta, committed, &c.d0, mode);
            let g: Vec<f64> = (0..n).map(|i| ev.force[i] - c.d0[i] * delta[i]).collect();
            let active: Vec<usize> = (0..elements.len())
                .filter(|&k| {
                    // A followed bond is iterated: the last row is written on its variable.
                    g[2 * k] != 0.0
                        || g[2 * k + 1] != 0.0
                        || ev.blocks[k] != [[0.0; 2]; 2]
                        || row.weight(k).is_some()
                })
                .collect();
            let vars: Vec<usize> = active.iter().flat_map(|&k| [2 * k, 2 * k + 1]).collect();
            // R1 = δ − Pα + A·G (over the active columns of G), R2 = P·c0 − γᵀG − c*
            // (or Σ δn − target over the followed bonds).
            let mut r1: Vec<f64> = (0..n).map(|i| delta[i] - p * c.alpha[i]).collect();
            if let Some(h) = offset {
                r1.iter_mut().zip(&h.delta_m).for_each(|(r, d)| *r += d);
            }
            for &j in &vars {
                axpy(&mut r1, g[j], c.column(j));
            }
            let cmod_m = p * c.c0
                - vars.iter().map(|&j| c.gamma[j] * g[j]).sum::<f64>()
                - offset.map_or(0.0, |h| h.cmod_m);
            let (r2, r2_tolerance) = match &row {
                Row::Cmod => (cmod_m - target_m, None),
                Row::Dissipation(bonds, rates) => (
                    bonds
                        .iter()
                        .zip(rates)
                        .map(|(&k, w)| w * delta[2 * k])
                        .sum::<f64>()
                        - target_m,
                    Some(1e-9 * target_m.abs()),
                ),
            };
            let previous_n = residual_n;
            let force = |i: usize| scale[i] * r1[i];
            residual_n = (0..n).map(|i| force(i).abs()).fold(0.0, f64::max);
            residuals_n.push(residual_n);
            if it == 0 {
                first_n = residual_n;
            }
            if !p.is_finite() || diverged(residual_n, first_n, p, tolerance_n) {
                // Open contacts at the diverged iterate are what a retry takes out.
                self.unconverged = Some((delta, ev.states));
                return Err(StepFailure::NotConverged {
                    residual_n,
                    element: argmax_abs(&(0..n).map(force).collect::<Vec<_>>()).map(|i| i / 2),
                });
            }
            // The CMOD condition is nonlinear here (through G): hold it to what the force
            // tolerance means in CMOD.
            let tolerance_n = crate::quasi_static::residual_tolerance_n(tolerance_n, p);
            let r2_tolerance =
                r2_tolerance.unwrap_or(1e-9 * target_m.abs() + tolerance_n * c.c0.abs());
            if it > 0 && residual_n <= tolerance_n && r2.abs() <= r2_tolerance {
                let load_point_m = p * c.beta0
                    - vars.iter().map(|&j| c.alpha[j] * g[j]).sum::<f64>()
                    - offset.map_or(0.0, |h| h.load_point_m);
                let bulk_j = if offset.is_some() {
                    0.0
                } else {
                    let dgd: f64 = (0..n).map(|i| delta[i] * (g[i] + c.d0[i] * delta[i])).sum();
                    0.5 * (p * load_point_m - dgd)
                };
                self.chord = chord;
                return Ok(LevelOutput {
                    z: delta,
                    cmod_m,
                    load_n: p,
                    states: ev.states,
                    stored_j: ev.stored_j + bulk_j,
                    viscous_j: 0.0,
                    work_defect_j: 0.0,
                    load_point_m,
                    iterations: it,
                    residuals_n,
                });
            }
            if it == max_iterations {
                self.unconverged = Some((delta, ev.states));
                break;
            }
            // Newton with the tangent until the residual stops falling, then secant steps
            // with Anderson acceleration.
            rising = if residual_n > previous_n {
                rising + 1
            } else {
                0
            };
            // (or cycles, as a contact flipping between open and closed makes it do).
            if mode == Linearisation::Tangent && (rising >= 2 || it >= NEWTON_ITERATIONS) {
                mode = Linearisation::Secant;
                continue;
            }
            // Within a step, a tangent that still contracts the residual well is kept (a
            // chord step): it saves refactoring the dense system on every iteration.
            let contracting = residual_n <= CHORD_CONTRACTION * previous_n;
            // Only over cohesive bonds: a contact opening or sliding is not smooth, and an old
            // tangent can then settle on another branch (a frictionless SE(B) did).
            let smooth = active
                .iter()
                .all(|&k| matches!(elements[k].law, ElementLaw::Cohesive(_)));
            let keep_tangent = mode == Linearisation::Tangent
                && smooth
                && contracting
                && chord
                    .as_ref()
                    .is_some_and(|c| c.active == active && c.row == row);
            // A secant system is kept for some iterations, as the full level keeps its factor,
            // while it covers every active element: Anderson then accelerates one fixed map
            // rather than one that changes at each iteration. (Alone it did not make the
            // DC(T)'s first step at R = 0.7 mm converge; the retry in `ReducedLevel` did.)
            let keep_secant = mode == Linearisation::Secant
                && secant_uses < SECANT_ITERATIONS_PER_FACTOR
                && chord
                    .as_ref()
                    .is_some_and(|c| c.row == row && covers(&c.active, &active));
            if keep_secant {
                secant_uses += 1;
            } else if !keep_tangent {
                chord = Some(self.factor_active(c, (&active, &row), &ev.blocks)?);
                if mode == Linearisation::Secant {
                    secant_uses = 1;
                    aa.clear();
                }
            }
            let Some(ch) = chord.as_ref() else {
                return Err(StepFailure::NotConverged {
                    residual_n,
                    element: None,
                });
            };
            let active = &ch.active;
            let vars: Vec<usize> = active.iter().flat_map(|&k| [2 * k, 2 * k + 1]).collect();
            let (ds, dp) = match ch.solve(active, &r1, r2) {
                Ok(step) => step,
                Err(e) => {
                    self.chord = None;
                    return Err(e);
                }
            };
            // Inactive rows: Δδ_N = −R1_N − A_NS·(H_S Δδ_S) + α_N·ΔP.
            let hd: Vec<(usize, f64)> = active
                .iter()
                .enumerate()
                .flat_map(|(q, &k)| {
                    let b = ch.blocks[q];
                    let (x, y) = (ds[2 * q], ds[2 * q + 1]);
                    [
                        (2 * k, b[0][0] * x + b[0][1] * y),
                        (2 * k + 1, b[1][0] * x + b[1][1] * y),
                    ]
                })
                .collect();
            let mut step: Vec<f64> = (0..n).map(|i| -r1[i] + c.alpha[i] * dp).collect();
            for &(j, v) in &hd {
                axpy(&mut step, -v, c.column(j));
            }
            for (&j, d) in vars.iter().zip(&ds) {
                step[j] = *d;
            }
            if mode == Linearisation::Tangent {
                for (x, s) in delta.iter_mut().zip(&step) {
                    *x += s;
                }
                p += dp;
            } else {
                step.push(dp);
                let mut gz: Vec<f64> = delta.iter().zip(&step).map(|(x, s)| x + s).collect();
                gz.push(p + dp);
                let mut next = aa.next(gz, step);
                p = next.pop().unwrap_or(p);
                delta = next;
            }
        }
        Err(StepFailure::NotConverged {
            residual_n,
            element: None,
        })
    }
}

/// The factored active-set system of one linearisation, kept while its tangent contracts.
#[derive(Debug)]
pub(crate) struct Chord {
    active: Vec<usize>,
    row: Row,
    /// The 2×2 blocks it was built with, by position in `active`.
    blocks: Vec<[[f64; 2]; 2]>,
    lu: faer::linalg::solvers::PartialPivLu<f64>,
}

impl Chord {
    /// (Δδ_S, ΔP) for residuals `r1`, `r2`.
    fn solve(&self, active: &[usize], r1: &[f64], r2: f64) -> Result<(Vec<f64>, f64), StepFailure> {
        let s = 2 * active.len();
        let var = |q: usize| 2 * active[q / 2] + q % 2;
        let mut rhs = Mat::<f64>::from_fn(s + 1, 1, |r, _| if r < s { -r1[var(r)] } else { -r2 });
        self.lu.solve_in_place(rhs.as_mut());
        let ds: Vec<f64> = (0..s).map(|r| rhs[(r, 0)]).collect();
        let dp = rhs[(s, 0)];
        if !dp.is_finite() || ds.iter().any(|v| !v.is_finite()) {
            return Err(StepFailure::NotConverged {
                residual_n: f64::INFINITY,
                element: None,
            });
        }
        Ok((ds, dp))
    }
}

impl ActiveSet {
    /// Factors the bordered active-set system for (Δδ_S, ΔP), H_S block-diagonal:
    /// (I + A_SS·H_S)Δδ_S − α_S ΔP = −R1_S,  −γ_Sᵀ·H_S·Δδ_S + c0 ΔP = −R2 (or, following
    /// bonds, Σ Δδn over them = −R2).
    fn factor_active(
        &mut self,
        c: &Operator,
        (active, row): (&[usize], &Row),
        blocks: &[[[f64; 2]; 2]],
    ) -> Result<Chord, StepFailure> {
        let s = 2 * active.len();
        let var = |q: usize| 2 * active[q / 2] + q % 2;
        let rows: Vec<usize> = (0..s).map(var).collect();
        let mut m = Mat::<f64>::zeros(s + 1, s + 1);
        // Column by column (faer is column-major); A's columns are read as its rows.
        for (q, &k) in active.iter().enumerate() {
            let b = blocks[k];
            let (a0, a1) = (c.column(2 * k), c.column(2 * k + 1));
            for (col, (h0, h1)) in [(2 * q, (b[0][0], b[1][0])), (2 * q + 1, (b[0][1], b[1][1]))] {
                let mut out = m.col_mut(col);
                for (r, &i) in rows.iter().enumerate() {
                    out[r] = a0[i] * h0 + a1[i] * h1;
                }
            }
        }
        for (r, &i) in rows.iter().enumerate() {
            m[(r, r)] += 1.0;
            m[(r, s)] = -c.alpha[i];
        }
        for (q, &k) in active.iter().enumerate() {
            if *row != Row::Cmod {
                m[(s, 2 * q)] = row.weight(k).unwrap_or(0.0);
                continue;
            }
            let b = blocks[k];
            let (g0, g1) = (c.gamma[2 * k], c.gamma[2 * k + 1]);
            m[(s, 2 * q)] = -(g0 * b[0][0] + g1 * b[1][0]);
            m[(s, 2 * q + 1)] = -(g0 * b[0][1] + g1 * b[1][1]);
        }
        m[(s, s)] = if *row == Row::Cmod { c.c0 } else { 0.0 };
        if m.col_iter().any(|col| col.iter().any(|v| !v.is_finite())) {
            return Err(StepFailure::NotConverged {
                residual_n: f64::INFINITY,
                element: None,
            });
        }
        self.factorisations += 1;
        Ok(Chord {
            active: active.to_vec(),
            row: row.clone(),
            blocks: active.iter().map(|&k| blocks[k]).collect(),
            lu: m.partial_piv_lu(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::FrictionalContact;
    use crate::model::Particles;

    /// The Newton tangent gave an open contact no stiffness at all, so a particle held only by
    /// contacts made the active-set system singular: the DC(T) at R = 0.7 mm, whose pin
    /// contacts open at the first steps, reached a residual of 1.6·10⁷ N.
    #[test]
    fn regression_an_open_contact_had_no_stiffness_in_the_reduced_tangent() {
        let mut particles = Particles::default();
        particles.push(0.0, 0.0, 1e-3);
        particles.push(2e-3, 0.0, 1e-3);
        let contact = FrictionalContact {
            kn_n_per_m: 1e8,
            ks_n_per_m: 4e7,
            friction: 0.5,
            gap_m: 0.0,
        };
        let e = Element::between(&particles, 0, 1, ElementLaw::Contact(contact)).expect("element");
        let d0 = [1e8, 4e7];
        let open = [1e-6, 0.0];
        let ev = evaluate(
            &[e],
            &open,
            &[e.initial_state()],
            &d0,
            Linearisation::Tangent,
        );
        let b = ev.blocks[0];
        assert_eq!(ev.force, vec![0.0, 0.0], "an open contact carries nothing");
        assert_eq!(b[0][0], (STIFFNESS_FLOOR - 1.0) * 1e8);
        assert_eq!(b[1][1], (STIFFNESS_FLOOR - 1.0) * 4e7);
        // Closed, it keeps its tangent (the nominal one here, so no block).
        let closed = evaluate(
            &[e],
            &[-1e-6, 0.0],
            &[e.initial_state()],
            &d0,
            Linearisation::Tangent,
        );
        assert_eq!(closed.blocks[0], [[0.0; 2]; 2]);
    }
}

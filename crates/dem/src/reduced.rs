//! Reduced level (DESIGN §3, level 3): everything but the nonlinear elements is linear, so it
//! is condensed once and only the elements are iterated.
//!
//! Let K0 be the stiffness with every element at its nominal (undamaged, closed) stiffness D0,
//! B the element gradients (δ = Bᵀu, two per element: normal and shear), e the load vector
//! and g the CMOD gauge. The element forces F(δ) deviate from nominal by G = F − D0·δ, so
//! equilibrium K_el·u + B·F = P·e reads K0·u = P·e − B·G, and with the condensed quantities
//!
//!   A = BᵀK0⁻¹B,  α = BᵀK0⁻¹e,  γ = BᵀK0⁻¹g,  c0 = gᵀK0⁻¹e,  β0 = eᵀK0⁻¹e
//!
//! the whole problem is, exactly,
//!
//!   δ = P·α − A·G(δ),   CMOD = P·c0 − γᵀG(δ),   Δ = P·β0 − αᵀG(δ),
//!
//! and the bulk's elastic energy is ½(P·Δ − δᵀG − δᵀD0δ). Only elements whose response
//! differs from nominal (softened, open or sliding) have G ≠ 0, so each iteration solves a
//! dense system on that active set alone. Condensing costs 2M + 1 solves with K0 (M elements);
//! the result depends on geometry, packing and elastic springs only, so a calibration that
//! changes strength or fracture energy reuses it.

use faer::Mat;
use faer::linalg::solvers::Solve;

use crate::DOFS_PER_PARTICLE;
use crate::SpringStiffness;
use crate::contact::Response;
use crate::dofs::{DofMap, Slot};
use crate::element::{Element, ElementLaw, ElementState};
use crate::error::DemError;
use crate::factor::Factor;
use crate::kinematics::BondGeometry;
use crate::quasi_static::anderson::Anderson;
use crate::quasi_static::iteration::StepFailure;
use crate::quasi_static::system::{STIFFNESS_FLOOR, System};
use crate::quasi_static::{Level, LevelInput, LevelOutput, Problem, gauge_vector};

/// Newton iterations before a step falls back to secant iterations.
const NEWTON_ITERATIONS: usize = 8;
/// A chord step is taken while each iteration cuts the residual to at most this share.
const CHORD_CONTRACTION: f64 = 0.25;

/// Columns solved together when condensing.
const BATCH: usize = 48;

/// The condensed operator of a problem.
#[derive(Debug, Clone)]
pub struct Condensed {
    /// Number of element variables, 2 per element.
    pub size: usize,
    /// Nominal stiffness of each variable (N/m).
    pub d0: Vec<f64>,
    /// A = BᵀK0⁻¹B, row-major (m/N).
    pub a: Vec<f64>,
    /// α = BᵀK0⁻¹e (m/N).
    pub alpha: Vec<f64>,
    /// γ = BᵀK0⁻¹g (m/N).
    pub gamma: Vec<f64>,
    /// c0 = gᵀK0⁻¹e (m/N).
    pub c0: f64,
    /// β0 = eᵀK0⁻¹e (m/N).
    pub beta0: f64,
    /// Unknowns of the full system.
    pub full_unknowns: usize,
    /// What it takes to recover the full displacement field.
    recovery: std::sync::Arc<Recovery>,
    /// K0⁻¹ of the recovery factor times this is the operator's K0⁻¹ (1 unless scaled).
    compliance_scale: f64,
}

/// K0's factor and the element gradients, to rebuild u = K0⁻¹(P·e − B·G).
#[derive(Debug, Clone)]
struct Recovery {
    factor: Factor,
    map: DofMap,
    grads: Vec<Vec<(usize, f64)>>,
    load: usize,
}

impl Condensed {
    /// Column `j` of the compliance A, read as its row: A = B·K0⁻¹·Bᵀ is symmetric, and rows
    /// are contiguous.
    pub fn column(&self, j: usize) -> &[f64] {
        &self.a[j * self.size..(j + 1) * self.size]
    }

    /// Global displacements at element variables `delta` and load `load_n`, the elements
    /// being in `states` (one sparse solve).
    pub fn displacement(
        &self,
        elements: &[Element],
        delta: &[f64],
        load_n: f64,
        states: &[ElementState],
    ) -> Vec<f64> {
        let r = &self.recovery;
        let mut rhs = vec![0.0; r.map.unknowns()];
        rhs[r.load] = load_n;
        for (k, (e, s)) in elements.iter().zip(states).enumerate() {
            let (resp, _) = e.evaluate_relative(delta[2 * k], delta[2 * k + 1], *s);
            let g = [
                resp.normal_n - self.d0[2 * k] * delta[2 * k],
                resp.shear_n - self.d0[2 * k + 1] * delta[2 * k + 1],
            ];
            for (v, gv) in g.iter().enumerate() {
                if *gv != 0.0 {
                    for (row, b) in &r.grads[2 * k + v] {
                        rhs[*row] -= b * gv;
                    }
                }
            }
        }
        let mut cols = [rhs];
        r.factor.solve(&mut cols);
        let [mut x] = cols;
        if self.compliance_scale != 1.0 {
            x.iter_mut().for_each(|v| *v *= self.compliance_scale);
        }
        r.map.expand(&x)
    }

    /// The operator of the same problem with every stiffness multiplied by `factor`: what
    /// scaling E of all phases together does (ν fixed), since every spring of eqs. (5)–(8)
    /// and every rigid contact is proportional to E. Compliances scale by 1/factor, nominal
    /// stiffnesses by factor; the sparse factor is shared, not copied.
    pub fn scaled(&self, factor: f64) -> Self {
        let c = 1.0 / factor;
        Self {
            size: self.size,
            d0: self.d0.iter().map(|v| v * factor).collect(),
            a: self.a.iter().map(|v| v * c).collect(),
            alpha: self.alpha.iter().map(|v| v * c).collect(),
            gamma: self.gamma.iter().map(|v| v * c).collect(),
            c0: self.c0 * c,
            beta0: self.beta0 * c,
            full_unknowns: self.full_unknowns,
            recovery: std::sync::Arc::clone(&self.recovery),
            compliance_scale: self.compliance_scale * c,
        }
    }
}

/// Bonds left out of the elements (condensed as elastic) whose utilisation is watched: the
/// largest effective force over strength, kn·δe/S, over the run.
#[derive(Debug, Clone)]
pub struct Monitor {
    /// Watched bonds: geometry, springs (N/m) and strength (N).
    pub bonds: Vec<(usize, usize, BondGeometry, SpringStiffness, f64)>,
    /// Largest utilisation of each so far.
    pub utilisation: Vec<f64>,
}

impl Monitor {
    /// Watches `bonds` (particle i, particle j, springs, strength S in N).
    pub fn new(
        particles: &crate::Particles,
        bonds: &[(usize, usize, SpringStiffness, f64)],
    ) -> Self {
        let bonds: Vec<_> = bonds
            .iter()
            .filter_map(|&(i, j, k, s)| {
                BondGeometry::new(
                    [particles.x_m[i], particles.y_m[i]],
                    [particles.x_m[j], particles.y_m[j]],
                    particles.radius_m[i],
                    particles.radius_m[j],
                )
                .map(|g| (i, j, g, k, s))
            })
            .collect();
        let utilisation = vec![0.0; bonds.len()];
        Self { bonds, utilisation }
    }

    fn update(&mut self, u: &[f64]) {
        for ((i, j, g, k, s), best) in self.bonds.iter().zip(self.utilisation.iter_mut()) {
            let (a, b) = (DOFS_PER_PARTICLE * i, DOFS_PER_PARTICLE * j);
            let q = [u[a], u[a + 1], u[a + 2], u[b], u[b + 1], u[b + 2]];
            let r = g.linear(&q);
            let t = r.normal_m.max(0.0);
            let de = (t * t + k.ks_n_per_m / k.kn_n_per_m * r.shear_m * r.shear_m).sqrt();
            *best = best.max(k.kn_n_per_m * de / s);
        }
    }
}

/// Gradient of element variable `v` (0 normal, 1 shear) in unknown space, as (index, value).
fn gradient(system: &System<'_>, e: &Element, v: usize) -> Vec<(usize, f64)> {
    let g = if v == 0 {
        e.geometry.normal_gradient()
    } else {
        e.geometry.shear_gradient()
    };
    let (a, b) = (DOFS_PER_PARTICLE * e.i, DOFS_PER_PARTICLE * e.j);
    let dofs = [a, a + 1, a + 2, b, b + 1, b + 2];
    let slots = system.map().slots();
    dofs.iter()
        .zip(g)
        .filter_map(|(&k, gk)| match slots[k] {
            Slot::Unknown(r, f) if gk != 0.0 => Some((r, f * gk)),
            _ => None,
        })
        .collect()
}

fn sparse_dot(b: &[(usize, f64)], x: &[f64]) -> f64 {
    b.iter().map(|(r, v)| v * x[*r]).sum()
}

/// Condenses a problem onto its elements.
pub fn condense(problem: &Problem<'_>) -> Result<Condensed, DemError> {
    faer::set_global_parallelism(faer::Par::Seq);
    if problem
        .constraints
        .dofs()
        .iter()
        .any(|d| matches!(d, crate::Dof::Prescribed(v) if *v != 0.0))
    {
        return Err(DemError::invalid(
            "constraints",
            "the reduced level needs every prescribed displacement to be zero",
        ));
    }
    let system = System::new(problem.assembly, problem.elements, problem.constraints)?;
    let n = system.map().unknowns();
    let load = system
        .map()
        .group_unknown(problem.load_group)
        .ok_or_else(|| DemError::invalid("load_group", "no DOF is tied to the load group"))?;
    let gauge = gauge_vector(&system, problem.gauge)?;
    let nominal: Vec<Response> = problem
        .elements
        .iter()
        .map(|e| {
            let (kn, ks) = e.nominal_stiffness();
            Response {
                normal_stiffness_n_per_m: kn,
                shear_stiffness_n_per_m: ks,
                ..Response::default()
            }
        })
        .collect();
    let factor = system.factor(&nominal)?;
    let grads: Vec<Vec<(usize, f64)>> = problem
        .elements
        .iter()
        .flat_map(|e| [gradient(&system, e, 0), gradient(&system, e, 1)])
        .collect();
    let d0: Vec<f64> = problem
        .elements
        .iter()
        .flat_map(|e| {
            let (kn, ks) = e.nominal_stiffness();
            [kn, ks]
        })
        .collect();
    let size = grads.len();
    // K0⁻¹e first, then K0⁻¹b_j in batches.
    let mut e = vec![0.0; n];
    e[load] = 1.0;
    let mut first = [e];
    factor.solve(&mut first);
    let [ke] = first;
    let alpha: Vec<f64> = grads.iter().map(|b| sparse_dot(b, &ke)).collect();
    let mut a = vec![0.0; size * size];
    let mut gamma = vec![0.0; size];
    for start in (0..size).step_by(BATCH) {
        let end = (start + BATCH).min(size);
        let mut cols: Vec<Vec<f64>> = (start..end)
            .map(|j| {
                let mut c = vec![0.0; n];
                for (r, v) in &grads[j] {
                    c[*r] += v;
                }
                c
            })
            .collect();
        factor.solve(&mut cols);
        for (j, z) in (start..end).zip(&cols) {
            gamma[j] = gauge.value(z) - gauge.offset_m;
            for (i, b) in grads.iter().enumerate() {
                a[i * size + j] = sparse_dot(b, z);
            }
        }
    }
    let recovery = Recovery {
        factor,
        map: system.map().clone(),
        grads,
        load,
    };
    Ok(Condensed {
        recovery: std::sync::Arc::new(recovery),
        compliance_scale: 1.0,
        size,
        d0,
        a,
        alpha,
        gamma,
        c0: gauge.value(&ke) - gauge.offset_m,
        beta0: ke[load],
        full_unknowns: n,
    })
}

/// The reduced level: iterates the elements of a condensed problem.
#[derive(Debug)]
pub struct ReducedLevel<'a> {
    condensed: &'a Condensed,
    /// The operator iterated: the condensed one, with the nominal springs of failed, open
    /// bonds taken out (rank-2 updates) so they leave the dense active-set system.
    operator: std::borrow::Cow<'a, Condensed>,
    /// Bonds taken out of `operator`.
    released: Vec<bool>,
    elements: &'a [Element],
    /// Condensed bonds to watch, if any.
    pub monitor: Option<Monitor>,
    /// Factorisations of the active-set system.
    factorisations: usize,
    /// The last factored system, reused while it contracts (also into the next step).
    chord: Option<Chord>,
}

impl<'a> ReducedLevel<'a> {
    /// A level over `elements`, which must be the condensed problem's elements, in order, with
    /// the same nominal stiffness (strengths and works may differ).
    pub fn new(condensed: &'a Condensed, elements: &'a [Element]) -> Result<Self, DemError> {
        let matches = elements.len() * 2 == condensed.size
            && elements.iter().enumerate().all(|(m, e)| {
                let (kn, ks) = e.nominal_stiffness();
                // A rescaled operator (another E) matches to rounding.
                let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
                same(kn, condensed.d0[2 * m]) && same(ks, condensed.d0[2 * m + 1])
            });
        if !matches {
            return Err(DemError::invalid(
                "condensed",
                "the elements do not match the condensed operator: condense again",
            ));
        }
        Ok(Self {
            condensed,
            operator: std::borrow::Cow::Borrowed(condensed),
            released: vec![false; elements.len()],
            elements,
            monitor: None,
            factorisations: 0,
            chord: None,
        })
    }
}

/// Element forces, 2×2 iteration blocks (∂F/∂δ − D0) and trial states at δ.
struct Eval {
    force: Vec<f64>,
    blocks: Vec<[[f64; 2]; 2]>,
    states: Vec<ElementState>,
    stored_j: f64,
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
            [
                [
                    (rn.normal_n - r.normal_n) / eps - kn0,
                    (rs.normal_n - r.normal_n) / eps,
                ],
                [
                    (rn.shear_n - r.shear_n) / eps,
                    (rs.shear_n - r.shear_n) / eps - ks0,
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

impl Level for ReducedLevel<'_> {
    fn state_len(&self) -> usize {
        self.condensed.size
    }

    fn unknowns(&self) -> usize {
        self.condensed.size
    }

    fn set_stale(&mut self, stale: bool) {
        if stale {
            self.chord = None;
        }
    }

    fn committed(&mut self, out: &LevelOutput) {
        self.release_failed(out);
        if let Some(m) = self.monitor.as_mut() {
            let u = self
                .condensed
                .displacement(self.elements, &out.z, out.load_n, &out.states);
            m.update(&u);
        }
    }

    fn factorisations(&self) -> usize {
        self.factorisations
    }

    fn displacement(&self, _z: &[f64], _load_n: f64) -> Option<Vec<f64>> {
        None
    }

    fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure> {
        // The residual in force with the condensed springs (a released bond's too).
        let scale = &self.condensed.d0;
        let op = std::mem::replace(
            &mut self.operator,
            std::borrow::Cow::Borrowed(self.condensed),
        );
        let result = self.iterate(&op, scale, input);
        self.operator = op;
        result
    }
}

impl ReducedLevel<'_> {
    /// Newton (then secant with Anderson) iterations of one step on the operator `c`; the
    /// residual is measured in force with the condensed nominal stiffnesses `scale`.
    fn iterate(
        &mut self,
        c: &Condensed,
        scale: &[f64],
        input: LevelInput<'_>,
    ) -> Result<LevelOutput, StepFailure> {
        let n = c.size;
        let LevelInput {
            target_m,
            z: mut delta,
            load_n: mut p,
            committed,
            tolerance_n,
            max_iterations,
        } = input;
        let mut aa = Anderson::new(6);
        let mut chord = self.chord.take();
        let mut mode = Linearisation::Tangent;
        let mut residual_n = f64::INFINITY;
        let mut rising = 0;
        for it in 0..=max_iterations {
            let ev = evaluate(self.elements, &delta, committed, &c.d0, mode);
            let g: Vec<f64> = (0..n).map(|i| ev.force[i] - c.d0[i] * delta[i]).collect();
            let active: Vec<usize> = (0..self.elements.len())
                .filter(|&k| {
                    g[2 * k] != 0.0 || g[2 * k + 1] != 0.0 || ev.blocks[k] != [[0.0; 2]; 2]
                })
                .collect();
            let vars: Vec<usize> = active.iter().flat_map(|&k| [2 * k, 2 * k + 1]).collect();
            // R1 = δ − Pα + A·G (over the active columns of G), R2 = P·c0 − γᵀG − c*.
            let mut r1: Vec<f64> = (0..n).map(|i| delta[i] - p * c.alpha[i]).collect();
            for &j in &vars {
                axpy(&mut r1, g[j], c.column(j));
            }
            let r2 = p * c.c0 - vars.iter().map(|&j| c.gamma[j] * g[j]).sum::<f64>() - target_m;
            let previous_n = residual_n;
            residual_n = (0..n).map(|i| (scale[i] * r1[i]).abs()).fold(0.0, f64::max);
            if !residual_n.is_finite() || !p.is_finite() {
                return Err(StepFailure::NotConverged { residual_n });
            }
            // The CMOD condition is nonlinear here (through G): hold it to what the force
            // tolerance means in CMOD.
            let cmod_tolerance_m = 1e-9 * target_m.abs() + tolerance_n * c.c0.abs();
            if it > 0 && residual_n <= tolerance_n && r2.abs() <= cmod_tolerance_m {
                let load_point_m =
                    p * c.beta0 - vars.iter().map(|&j| c.alpha[j] * g[j]).sum::<f64>();
                let dgd: f64 = (0..n).map(|i| delta[i] * (g[i] + c.d0[i] * delta[i])).sum();
                let bulk_j = 0.5 * (p * load_point_m - dgd);
                self.chord = chord;
                return Ok(LevelOutput {
                    z: delta,
                    load_n: p,
                    states: ev.states,
                    stored_j: ev.stored_j + bulk_j,
                    load_point_m,
                    iterations: it,
                });
            }
            if it == max_iterations {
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
                .all(|&k| matches!(self.elements[k].law, ElementLaw::Cohesive(_)));
            let keep = mode == Linearisation::Tangent
                && smooth
                && contracting
                && chord.as_ref().is_some_and(|c| c.active == active);
            if !keep {
                chord = Some(self.factor_active(c, &active, &ev.blocks)?);
            }
            let Some(ch) = chord.as_ref() else {
                return Err(StepFailure::NotConverged { residual_n });
            };
            let (ds, dp) = match ch.solve(&active, &r1, r2) {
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
        Err(StepFailure::NotConverged { residual_n })
    }
}

impl ReducedLevel<'_> {
    /// Takes the nominal springs of failed bonds and contacts that stand open out of the
    /// iterated operator: they carry nothing, so they would only grow the dense active-set
    /// system. One that closes again comes back as active, its spring then wholly its
    /// deviation.
    fn release_failed(&mut self, out: &LevelOutput) {
        let mut changed = false;
        for (k, (e, st)) in self.elements.iter().zip(&out.states).enumerate() {
            // Failed bonds and open contacts; an intact bond at zero opening carries nothing
            // either, but it will.
            let open = match e.law {
                ElementLaw::Cohesive(_) => e.is_failed(st),
                ElementLaw::Contact(_) => true,
            };
            if self.released[k] || !open {
                continue;
            }
            let (r, _) = e.evaluate_relative(out.z[2 * k], out.z[2 * k + 1], *st);
            if r.normal_n != 0.0 || r.shear_n != 0.0 {
                continue;
            }
            if release(self.operator.to_mut(), k) {
                self.released[k] = true;
                changed = true;
            }
        }
        if changed {
            self.chord = None;
        }
    }
}

/// Sets element `k`'s nominal springs in `c` to zero by Woodbury's identity: with E the
/// springs (those that are not zero already), A_k the columns of A on them and
/// M = (E⁻¹ − A_kk)⁻¹, A' = A + A_k·M·A_kᵀ, α' = α + A_k·M·α_k, γ' = γ + A_k·M·γ_k,
/// c0' = c0 + γ_kᵀ·M·α_k and β0' = β0 + α_kᵀ·M·α_k. Returns false (and changes nothing) if
/// the rest of the body would be unstable without them.
fn release(c: &mut Condensed, k: usize) -> bool {
    let n = c.size;
    let comps: Vec<usize> = [2 * k, 2 * k + 1]
        .into_iter()
        .filter(|&i| c.d0[i] > 0.0)
        .collect();
    let at = |i: usize, j: usize| c.a[i * n + j];
    // S = E⁻¹ − A_kk, inverted in closed form (1×1 or 2×2).
    let m: Vec<Vec<f64>> = match comps.as_slice() {
        [] => return false,
        &[p] => {
            let s = 1.0 / c.d0[p] - at(p, p);
            if !(s.is_finite() && s > 1e-12 / c.d0[p]) {
                return false;
            }
            vec![vec![1.0 / s]]
        }
        &[p, q] => {
            let s = [
                [1.0 / c.d0[p] - at(p, p), -at(p, q)],
                [-at(q, p), 1.0 / c.d0[q] - at(q, q)],
            ];
            let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
            if !(det.is_finite() && s[0][0] > 0.0 && det > 1e-12 * (s[0][0] * s[1][1]).abs()) {
                return false;
            }
            vec![
                vec![s[1][1] / det, -s[0][1] / det],
                vec![-s[1][0] / det, s[0][0] / det],
            ]
        }
        _ => return false,
    };
    let u: Vec<Vec<f64>> = comps.iter().map(|&p| c.column(p).to_vec()).collect();
    let times_m = |x: &[f64]| -> Vec<f64> {
        m.iter()
            .map(|row| row.iter().zip(x).map(|(a, b)| a * b).sum())
            .collect()
    };
    let alpha_k: Vec<f64> = comps.iter().map(|&p| c.alpha[p]).collect();
    let gamma_k: Vec<f64> = comps.iter().map(|&p| c.gamma[p]).collect();
    let (ma, mg) = (times_m(&alpha_k), times_m(&gamma_k));
    let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| x * y).sum() };
    for i in 0..n {
        let ui: Vec<f64> = u.iter().map(|col| col[i]).collect();
        let w = times_m(&ui);
        let row = &mut c.a[i * n..(i + 1) * n];
        for (col, wl) in u.iter().zip(&w) {
            axpy(row, *wl, col);
        }
        c.alpha[i] += dot(&ui, &ma);
        c.gamma[i] += dot(&ui, &mg);
    }
    c.c0 += dot(&gamma_k, &ma);
    c.beta0 += dot(&alpha_k, &ma);
    for p in comps {
        c.d0[p] = 0.0;
    }
    true
}

/// y += a·x.
fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// The factored active-set system of one linearisation, kept while its tangent contracts.
#[derive(Debug)]
struct Chord {
    active: Vec<usize>,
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
            });
        }
        Ok((ds, dp))
    }
}

impl ReducedLevel<'_> {
    /// Factors the bordered active-set system for (Δδ_S, ΔP), H_S block-diagonal:
    /// (I + A_SS·H_S)Δδ_S − α_S ΔP = −R1_S,  −γ_Sᵀ·H_S·Δδ_S + c0 ΔP = −R2.
    fn factor_active(
        &mut self,
        c: &Condensed,
        active: &[usize],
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
            let b = blocks[k];
            let (g0, g1) = (c.gamma[2 * k], c.gamma[2 * k + 1]);
            m[(s, 2 * q)] = -(g0 * b[0][0] + g1 * b[1][0]);
            m[(s, 2 * q + 1)] = -(g0 * b[0][1] + g1 * b[1][1]);
        }
        m[(s, s)] = c.c0;
        if m.col_iter().any(|col| col.iter().any(|v| !v.is_finite())) {
            return Err(StepFailure::NotConverged {
                residual_n: f64::INFINITY,
            });
        }
        self.factorisations += 1;
        Ok(Chord {
            active: active.to_vec(),
            blocks: active.iter().map(|&k| blocks[k]).collect(),
            lu: m.partial_piv_lu(),
        })
    }
}

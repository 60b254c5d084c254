//! Condensation: K0 (every element at its nominal stiffness) factored once, and the operator
//! of a set of elements from batched solves with it.

use std::sync::Arc;

use rayon::prelude::*;

use crate::DOFS_PER_PARTICLE;
use crate::contact::Response;
use crate::dofs::{DofMap, Slot};
use crate::element::{Element, ElementState};
use crate::error::DemError;
use crate::factor::Factor;
use crate::quasi_static::iteration::GaugeVector;
use crate::quasi_static::system::{BulkLoad, System};
use crate::quasi_static::{Problem, load_and_gauge};
use crate::viscoelastic::bulk::SpringScale;

use super::operator::Operator;
use super::woodbury::NewColumns;

/// Columns solved together when condensing.
const BATCH: usize = 48;

/// What one new variable's solve gives: γ, and A with the old and with the new variables.
struct ColumnReading {
    gamma: f64,
    old: Vec<f64>,
    new: Vec<f64>,
}

/// Sparse gradient of one element variable in unknown space, as (unknown, value).
pub(crate) type Gradient = Vec<(usize, f64)>;

/// K0's factor and what it takes to condense any set of elements of one problem onto it, or
/// to recover the full displacement u = K0⁻¹(P·e − B·G).
#[derive(Debug, Clone)]
pub struct Nominal {
    pub(crate) factor: Arc<Factor>,
    pub(crate) map: Arc<DofMap>,
    /// Gradients of every element's two variables (normal, shear).
    pub(crate) grads: Arc<Vec<Gradient>>,
    /// Nominal stiffness of every element variable (N/m).
    pub(crate) d0: Vec<f64>,
    pub(crate) load: usize,
    pub(crate) gauge: GaugeVector,
    /// K0⁻¹e.
    pub(crate) ke: Vec<f64>,
    /// K0⁻¹ of `factor` times this is the problem's K0⁻¹ (1 unless rescaled for another E).
    pub(crate) compliance_scale: f64,
}

/// Gradient of element variable `v` (0 normal, 1 shear) in unknown space.
fn gradient(system: &System<'_>, e: &Element, v: usize) -> Gradient {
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

#[inline]
pub(crate) fn sparse_dot(b: &[(usize, f64)], x: &[f64]) -> f64 {
    b.iter().map(|(r, v)| v * x[*r]).sum()
}

impl Nominal {
    /// Factors K0 of a problem (one sparse Cholesky and one solve).
    pub fn new(problem: &Problem<'_>) -> Result<Self, DemError> {
        Self::with_bulk_scale(problem, None)
    }

    /// Factors K0 with the elastic bonds' springs multiplied by `bulk_scale` and the elements
    /// nominal: a viscoelastic bulk's incremental stiffness over one Δt
    /// ([`crate::viscoelastic::bulk::Bulk::scale`]).
    pub(crate) fn with_bulk_scale(
        problem: &Problem<'_>,
        bulk_scale: Option<SpringScale>,
    ) -> Result<Self, DemError> {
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
        let mut system = System::new(problem.assembly, problem.elements, problem.constraints)?;
        system.bulk = bulk_scale.map(|scale| BulkLoad {
            scale,
            history_n: Vec::new(),
        });
        let (load, gauge) = load_and_gauge(&system, problem)?;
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
        let grads = problem
            .elements
            .iter()
            .flat_map(|e| [gradient(&system, e, 0), gradient(&system, e, 1)])
            .collect::<Vec<_>>()
            .into();
        let d0 = problem
            .elements
            .iter()
            .flat_map(|e| {
                let (kn, ks) = e.nominal_stiffness();
                [kn, ks]
            })
            .collect();
        let mut e = vec![0.0; system.map().unknowns()];
        e[load] = 1.0;
        let mut first = [e];
        factor.solve(&mut first);
        let [ke] = first;
        Ok(Self {
            factor: Arc::new(factor),
            map: Arc::new(system.map().clone()),
            grads,
            d0,
            load,
            gauge,
            ke,
            compliance_scale: 1.0,
        })
    }

    /// Unknowns of the full system.
    pub fn unknowns(&self) -> usize {
        self.map.unknowns()
    }

    /// Elements of the problem it was made for.
    pub fn element_count(&self) -> usize {
        self.grads.len() / 2
    }

    /// The same problem with every stiffness multiplied by `factor` (the factor is shared),
    /// its nominal stiffnesses those of `elements` ([`exact_d0`]).
    pub fn scaled(&self, factor: f64, elements: &[Element]) -> Self {
        Self {
            factor: Arc::clone(&self.factor),
            map: Arc::clone(&self.map),
            grads: Arc::clone(&self.grads),
            d0: exact_d0(&self.d0, factor, elements),
            load: self.load,
            gauge: self.gauge.clone(),
            ke: self.ke.iter().map(|v| v / factor).collect(),
            compliance_scale: self.compliance_scale / factor,
        }
    }

    /// Solves K0·x = b for each column, in place.
    pub(crate) fn solve(&self, cols: &mut [Vec<f64>]) {
        self.factor.solve(cols);
        if self.compliance_scale != 1.0 {
            for c in cols.iter_mut() {
                c.iter_mut().for_each(|v| *v *= self.compliance_scale);
            }
        }
    }

    /// K0⁻¹f of a load `f` in global DOF order, in unknown space (one sparse solve).
    pub(crate) fn solve_global(&self, f: &[f64]) -> Vec<f64> {
        let mut cols = [self.map.reduce(f)];
        self.solve(&mut cols);
        let [x] = cols;
        x
    }

    /// c0 = gᵀK0⁻¹e and β0 = eᵀK0⁻¹e.
    fn load_terms(&self) -> (f64, f64) {
        (
            self.gauge.value(&self.ke) - self.gauge.offset_m,
            self.ke[self.load],
        )
    }

    /// The nominal columns of variables `new` against themselves and the variables `old`
    /// (indices into the problem's element variables): 2 solves per new element.
    pub(crate) fn columns(&self, old: &[usize], new: &[usize]) -> NewColumns {
        let k = new.len();
        let mut out = NewColumns {
            old: Vec::with_capacity(k),
            new: vec![0.0; k * k],
            alpha: new
                .iter()
                .map(|&v| sparse_dot(&self.grads[v], &self.ke))
                .collect(),
            gamma: Vec::with_capacity(k),
            d0: new.iter().map(|&v| self.d0[v]).collect(),
        };
        // The batches' solves are independent: in parallel, each batch as it was (the same
        // columns solved together, so the same bits), reduced at once to what it gives; a
        // window of one batch per thread at a time bounds what waits to be copied.
        let starts: Vec<usize> = (0..k).step_by(BATCH).collect();
        let mut q = 0;
        for window in starts.chunks(rayon::current_num_threads().max(1)) {
            let readings: Vec<Vec<ColumnReading>> = window
                .par_iter()
                .map(|&start| self.batch_readings(old, new, start..(start + BATCH).min(k)))
                .collect();
            for reading in readings.into_iter().flatten() {
                out.gamma.push(reading.gamma);
                out.old.push(reading.old);
                for (p, v) in reading.new.into_iter().enumerate() {
                    out.new[p * k + q] = v;
                }
                q += 1;
            }
        }
        out
    }

    /// The solves of new variables `new[batch]` (one multi-column solve), read by the
    /// gauge, the `old` variables and every `new` one.
    fn batch_readings(
        &self,
        old: &[usize],
        new: &[usize],
        batch: std::ops::Range<usize>,
    ) -> Vec<ColumnReading> {
        let n = self.unknowns();
        let mut cols: Vec<Vec<f64>> = new[batch]
            .iter()
            .map(|&v| {
                let mut c = vec![0.0; n];
                for (r, b) in &self.grads[v] {
                    c[*r] += b;
                }
                c
            })
            .collect();
        self.solve(&mut cols);
        cols.iter()
            .map(|z| ColumnReading {
                gamma: self.gauge.value(z) - self.gauge.offset_m,
                old: old.iter().map(|&i| sparse_dot(&self.grads[i], z)).collect(),
                new: new.iter().map(|&i| sparse_dot(&self.grads[i], z)).collect(),
            })
            .collect()
    }

    /// The operator of the element variables `vars`.
    pub(crate) fn operator(&self, vars: &[usize]) -> Operator {
        let (c0, beta0) = self.load_terms();
        // Nothing released yet: the new block is the operator, as computed (no copy).
        let cols = self.columns(&[], vars);
        Operator {
            size: vars.len(),
            stride: vars.len(),
            d0: cols.d0,
            a: cols.new,
            alpha: cols.alpha,
            gamma: cols.gamma,
            c0,
            beta0,
        }
    }

    /// Global displacements at element variables `delta` of the elements `set` (the rest
    /// nominal) and load `load_n`, those elements being in `states` (one sparse solve).
    pub(crate) fn displacement(
        &self,
        (elements, set): (&[Element], &[usize]),
        delta: &[f64],
        load_n: f64,
        states: &[ElementState],
    ) -> Vec<f64> {
        let mut rhs = vec![0.0; self.unknowns()];
        rhs[self.load] = load_n;
        for (q, (&k, s)) in set.iter().zip(states).enumerate() {
            let (resp, _) = elements[k].evaluate_relative(delta[2 * q], delta[2 * q + 1], *s);
            let g = [
                resp.normal_n - self.d0[2 * k] * delta[2 * q],
                resp.shear_n - self.d0[2 * k + 1] * delta[2 * q + 1],
            ];
            for (v, gv) in g.iter().enumerate() {
                if *gv != 0.0 {
                    for (row, b) in &self.grads[2 * k + v] {
                        rhs[*row] -= b * gv;
                    }
                }
            }
        }
        let mut cols = [rhs];
        self.solve(&mut cols);
        let [x] = cols;
        x
    }
}

/// The condensed operator of a problem onto all its elements, with K0 to recover the
/// displacements.
#[derive(Debug, Clone)]
pub struct Condensed {
    /// The operator over every element's two variables.
    pub operator: Operator,
    /// K0 and the element gradients.
    pub nominal: Arc<Nominal>,
}

impl Condensed {
    /// Number of element variables, 2 per element.
    pub fn size(&self) -> usize {
        self.operator.size
    }

    /// Unknowns of the full system.
    pub fn full_unknowns(&self) -> usize {
        self.nominal.unknowns()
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
        let all: Vec<usize> = (0..elements.len()).collect();
        let x = self
            .nominal
            .displacement((elements, &all), delta, load_n, states);
        self.nominal.map.expand(&x)
    }

    /// The operator of the same problem with every stiffness multiplied by `factor`: what
    /// scaling E of all phases together does (ν fixed), since every spring of eqs. (5)–(8)
    /// and every rigid contact is proportional to E. The sparse factor is shared.
    /// `elements` are the problem's at the new E: their nominal stiffnesses replace the
    /// rescaled ones where they match to rounding ([`exact_d0`]).
    pub fn scaled(&self, factor: f64, elements: &[Element]) -> Self {
        let mut operator = self.operator.scaled(factor);
        operator.d0 = exact_d0(&self.operator.d0, factor, elements);
        Self {
            operator,
            nominal: Arc::new(self.nominal.scaled(factor, elements)),
        }
    }
}

/// `d0` times `factor`, each entry replaced by the nominal stiffness of its element in
/// `elements` where the two agree to rounding (10⁻⁹). The iterations take an element whose
/// force differs from d0·δ as nonlinear: a rescaled d0 one rounding off the element's own
/// stiffness made every element of a seed-scale DC(T) active, a run 2× slower and an
/// exponential one's first step unconvergeable. A released spring (0) stays 0, and an
/// entry that does not match stays rescaled, so the level's check still refuses it.
fn exact_d0(d0: &[f64], factor: f64, elements: &[Element]) -> Vec<f64> {
    d0.iter()
        .enumerate()
        .map(|(i, &v)| {
            let scaled = v * factor;
            let own = elements.get(i / 2).map(|e| {
                let (kn, ks) = e.nominal_stiffness();
                if i % 2 == 0 { kn } else { ks }
            });
            match own {
                Some(k) if v != 0.0 && (k - scaled).abs() <= 1e-9 * k.abs().max(scaled.abs()) => k,
                _ => scaled,
            }
        })
        .collect()
}

/// Condenses a problem onto all its elements: 2M + 1 solves with K0 (M elements).
pub fn condense(problem: &Problem<'_>) -> Result<Condensed, DemError> {
    condense_with_bulk_scale(problem, None)
}

/// [`condense`] with the elastic bonds' springs multiplied by `bulk_scale`
/// ([`Nominal::with_bulk_scale`]).
pub(crate) fn condense_with_bulk_scale(
    problem: &Problem<'_>,
    bulk_scale: Option<SpringScale>,
) -> Result<Condensed, DemError> {
    let nominal = Nominal::with_bulk_scale(problem, bulk_scale)?;
    let vars: Vec<usize> = (0..2 * problem.elements.len()).collect();
    Ok(Condensed {
        operator: nominal.operator(&vars),
        nominal: Arc::new(nominal),
    })
}

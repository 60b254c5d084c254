//! The discrete system in unknown space: internal forces of elastic bonds and nonlinear
//! elements, and the iteration matrix on a fixed sparsity pattern.

use crate::DOFS_PER_PARTICLE;
use crate::constraints::Constraints;
use crate::contact::Response;
use crate::dofs::{DofMap, Slot};
use crate::element::{Element, ElementState};
use crate::error::DemError;
use crate::factor::{Factor, Pattern};
use crate::kinematics::{BondGeometry, BondVector};
use crate::linear::bond_geometries;
use crate::model::Assembly;
use crate::viscoelastic::bulk::SpringScale;

/// Matrix stiffness given to an open contact or a failed bond, relative to its nominal
/// stiffness: only in the iteration matrix, never in the forces, so that a particle held only
/// by failed bonds keeps the matrix regular without changing the equilibrium.
pub const STIFFNESS_FLOOR: f64 = 1e-6;

/// Where one local matrix entry (a, b) of an element goes in the pattern's values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scatter {
    pub entry: usize,
    pub a: u8,
    pub b: u8,
    pub factor: f64,
}

/// Which entries of a local block a pattern keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Triangle {
    /// Row ≥ column (a symmetric matrix for Cholesky).
    Lower,
    /// Every entry (a general matrix for LU).
    Both,
}

/// Internal forces and what the elements would become at a trial displacement.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Internal generalised forces on the unknowns (N, N·m).
    pub force: Vec<f64>,
    /// Element responses.
    pub responses: Vec<Response>,
    /// Element states at the trial displacement.
    pub states: Vec<ElementState>,
    /// Elastic energy of all bonds and elements (J).
    pub stored_j: f64,
}

/// A viscoelastic bulk's step: the elastic bonds' springs scaled to their incremental
/// stiffness and the arms' history as forces ([`crate::viscoelastic::bulk`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BulkLoad {
    /// E_inc(Δt)/E_ref of each bond (–).
    pub scale: SpringScale,
    /// History forces in global DOF order (N, N·m).
    pub history_n: Vec<f64>,
}

/// Assembly, elements and constraints, prepared once.
#[derive(Debug)]
pub struct System<'a> {
    pub(crate) assembly: &'a Assembly,
    pub(crate) elements: &'a [Element],
    pub(crate) map: DofMap,
    pub(crate) bond_geoms: Vec<BondGeometry>,
    pattern: Pattern,
    elastic_values: Vec<f64>,
    /// Where each bond's entries end in `elastic_values`.
    bond_entries_end: Vec<usize>,
    element_scatter: Vec<Vec<Scatter>>,
    /// The bulk's step, when the bonds are viscoelastic; their energy is then the bulk's.
    pub(crate) bulk: Option<BulkLoad>,
}

pub(crate) fn local_dofs(i: usize, j: usize) -> [usize; 6] {
    let (a, b) = (DOFS_PER_PARTICLE * i, DOFS_PER_PARTICLE * j);
    [a, a + 1, a + 2, b, b + 1, b + 2]
}

fn local_matrix(g: &BondGeometry, kn: f64, ks: f64) -> [[f64; 6]; 6] {
    g.stiffness(kn, ks)
}

/// Scatter of one 6×6 block (the `triangle` of it) into unknown space.
pub(crate) fn scatter(
    map: &DofMap,
    dofs: &[usize; 6],
    triangle: Triangle,
    entries: &mut Vec<(usize, usize)>,
) -> Vec<Scatter> {
    let slots = map.slots();
    let mut out = Vec::new();
    for a in 0..6 {
        for b in 0..6 {
            if let (Slot::Unknown(ra, fa), Slot::Unknown(rb, fb)) = (slots[dofs[a]], slots[dofs[b]])
                && (triangle == Triangle::Both || ra >= rb)
            {
                out.push(Scatter {
                    entry: entries.len(),
                    a: a as u8,
                    b: b as u8,
                    factor: fa * fb,
                });
                entries.push((ra, rb));
            }
        }
    }
    out
}

impl<'a> System<'a> {
    /// Prepares the system and analyses the matrix pattern.
    pub fn new(
        assembly: &'a Assembly,
        elements: &'a [Element],
        constraints: &Constraints,
    ) -> Result<Self, DemError> {
        assembly.validate()?;
        if constraints.dofs().len() != assembly.dof_count() {
            return Err(DemError::invalid(
                "constraints",
                "constraints must cover every DOF of the assembly",
            ));
        }
        let n = assembly.particles.len();
        if let Some(e) = elements.iter().find(|e| e.i >= n || e.j >= n) {
            return Err(DemError::ParticleIndex {
                field: "elements".into(),
                index: e.i.max(e.j),
                count: n,
            });
        }
        let map = DofMap::new(constraints);
        let bond_geoms = bond_geometries(assembly)?;
        let mut entries = Vec::new();
        let mut elastic_values = Vec::new();
        let mut bond_entries_end = Vec::with_capacity(assembly.bonds.len());
        for (bond, g) in assembly.bonds.iter().zip(&bond_geoms) {
            let k = local_matrix(g, bond.springs.kn_n_per_m, bond.springs.ks_n_per_m);
            for s in scatter(
                &map,
                &local_dofs(bond.i, bond.j),
                Triangle::Lower,
                &mut entries,
            ) {
                elastic_values.push(s.factor * k[s.a as usize][s.b as usize]);
            }
            bond_entries_end.push(elastic_values.len());
        }
        let element_scatter = elements
            .iter()
            .map(|e| scatter(&map, &local_dofs(e.i, e.j), Triangle::Lower, &mut entries))
            .collect();
        let pattern = Pattern::new(map.unknowns(), &entries)?;
        elastic_values.resize(pattern.entry_count(), 0.0);
        Ok(Self {
            assembly,
            elements,
            map,
            bond_geoms,
            pattern,
            elastic_values,
            bond_entries_end,
            element_scatter,
            bulk: None,
        })
    }

    /// The DOF map.
    pub fn map(&self) -> &DofMap {
        &self.map
    }

    /// An element at a particle of unknown `unknown` (to name where an iteration diverged).
    pub fn element_at_unknown(&self, unknown: usize) -> Option<usize> {
        let dof = self
            .map
            .slots()
            .iter()
            .position(|s| matches!(s, Slot::Unknown(r, _) if *r == unknown))?;
        let particle = dof / DOFS_PER_PARTICLE;
        self.elements
            .iter()
            .position(|e| e.i == particle || e.j == particle)
    }

    /// Internal forces at global displacements `u` from committed element `states`.
    pub fn evaluate(&self, u: &[f64], states: &[ElementState]) -> Evaluation {
        let mut f = vec![0.0; u.len()];
        let mut stored_j = 0.0;
        let q_of = |dofs: &[usize; 6]| -> BondVector { std::array::from_fn(|k| u[dofs[k]]) };
        let scale = |k: usize| self.bulk.as_ref().map_or(1.0, |b| b.scale.of_bond(k));
        for (k, (bond, g)) in self.assembly.bonds.iter().zip(&self.bond_geoms).enumerate() {
            let scale = scale(k);
            let dofs = local_dofs(bond.i, bond.j);
            let r = g.linear(&q_of(&dofs));
            let fn_n = bond.springs.kn_n_per_m * scale * r.normal_m;
            let fs_n = bond.springs.ks_n_per_m * scale * r.shear_m;
            stored_j += 0.5 * (fn_n * r.normal_m + fs_n * r.shear_m);
            let fb = g.generalised_force(fn_n, fs_n);
            for k in 0..6 {
                f[dofs[k]] += fb[k];
            }
        }
        if let Some(b) = &self.bulk {
            // A viscoelastic bond's energy is its arms' (booked by the bulk), not ½kδ².
            stored_j = 0.0;
            f.iter_mut().zip(&b.history_n).for_each(|(f, h)| *f += h);
        }
        let mut responses = Vec::with_capacity(self.elements.len());
        let mut next = Vec::with_capacity(self.elements.len());
        for (e, s) in self.elements.iter().zip(states) {
            let dofs = local_dofs(e.i, e.j);
            let (r, n) = e.evaluate(&q_of(&dofs), *s);
            stored_j += r.stored_j;
            let fb = e.geometry.generalised_force(r.normal_n, r.shear_n);
            for k in 0..6 {
                f[dofs[k]] += fb[k];
            }
            responses.push(r);
            next.push(n);
        }
        Evaluation {
            force: self.map.reduce(&f),
            responses,
            states: next,
            stored_j,
        }
    }

    /// Factors the iteration matrix: elastic bonds plus each element at its response's
    /// stiffness (never below the floor).
    pub fn factor(&self, responses: &[Response]) -> Result<Factor, DemError> {
        let mut values = self.elastic_values.clone();
        if let Some(b) = &self.bulk {
            match b.scale.uniform() {
                Some(scale) => values.iter_mut().for_each(|v| *v *= scale),
                None => {
                    let mut start = 0;
                    for (k, &end) in self.bond_entries_end.iter().enumerate() {
                        let scale = b.scale.of_bond(k);
                        values[start..end].iter_mut().for_each(|v| *v *= scale);
                        start = end;
                    }
                }
            }
        }
        for ((e, r), sc) in self
            .elements
            .iter()
            .zip(responses)
            .zip(&self.element_scatter)
        {
            let (kn0, ks0) = e.nominal_stiffness();
            let kn = r.normal_stiffness_n_per_m.max(STIFFNESS_FLOOR * kn0);
            let ks = r.shear_stiffness_n_per_m.max(STIFFNESS_FLOOR * ks0);
            let k = local_matrix(&e.geometry, kn, ks);
            for s in sc {
                values[s.entry] += s.factor * k[s.a as usize][s.b as usize];
            }
        }
        self.pattern.factor(&values)
    }
}

//! Linear static solve of a bonded assembly: sparse assembly of K (3 DOFs per particle) and a
//! sparse Cholesky factorisation (faer).
//!
//! Constraints are applied by elimination: free DOFs and tied groups are the unknowns,
//! prescribed DOFs move to the right-hand side: K_ff u_f = f_f − K_fp u_p.

use crate::DOFS_PER_PARTICLE;
use crate::constraints::{Constraints, GroupId, Loads};
use crate::dofs::{DofMap, Slot};
use crate::error::DemError;
use crate::factor::Pattern;
use crate::kinematics::{BondGeometry, BondVector};
use crate::model::Assembly;

/// Displacements and reactions of a linear static solve.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSolution {
    /// Displacements in global DOF order (m, m, rad per particle).
    pub displacement: Vec<f64>,
    /// Internal force minus external load per DOF: the support reaction at prescribed DOFs, the
    /// tie force at tied DOFs, zero (to solver precision) at free DOFs.
    pub reaction: Vec<f64>,
    /// Displacement of each tied group.
    pub group_displacement: Vec<f64>,
    /// Number of unknowns solved for.
    pub unknowns: usize,
}

/// Reference geometry of every bond, in bond order.
pub fn bond_geometries(assembly: &Assembly) -> Result<Vec<BondGeometry>, DemError> {
    let p = &assembly.particles;
    assembly
        .bonds
        .iter()
        .enumerate()
        .map(|(b, bond)| {
            BondGeometry::new(
                [p.x_m[bond.i], p.y_m[bond.i]],
                [p.x_m[bond.j], p.y_m[bond.j]],
                p.radius_m[bond.i],
                p.radius_m[bond.j],
            )
            .ok_or_else(|| DemError::invalid(format!("bonds[{b}]"), "joins coincident centres"))
        })
        .collect()
}

/// The six global DOFs of a bond between particles i and j.
pub(crate) fn bond_dofs(i: usize, j: usize) -> [usize; 6] {
    let (a, b) = (DOFS_PER_PARTICLE * i, DOFS_PER_PARTICLE * j);
    [a, a + 1, a + 2, b, b + 1, b + 2]
}

/// Global stiffness matrix as (row, column, value) triplets over all 3·N DOFs, duplicates
/// summed by the consumer. Symmetric positive semi-definite.
pub fn stiffness_triplets(assembly: &Assembly) -> Result<Vec<(usize, usize, f64)>, DemError> {
    let geoms = bond_geometries(assembly)?;
    let mut out = Vec::with_capacity(36 * geoms.len());
    for (bond, g) in assembly.bonds.iter().zip(&geoms) {
        let k = g.stiffness(bond.springs.kn_n_per_m, bond.springs.ks_n_per_m);
        let dofs = bond_dofs(bond.i, bond.j);
        for a in 0..6 {
            for b in 0..6 {
                out.push((dofs[a], dofs[b], k[a][b]));
            }
        }
    }
    Ok(out)
}

/// Internal force vector K·u (N, N·m) for displacements `u` in global DOF order.
pub fn internal_forces(assembly: &Assembly, u: &[f64]) -> Result<Vec<f64>, DemError> {
    let geoms = bond_geometries(assembly)?;
    let mut f = vec![0.0; assembly.dof_count()];
    for (bond, g) in assembly.bonds.iter().zip(&geoms) {
        let dofs = bond_dofs(bond.i, bond.j);
        let q: BondVector = std::array::from_fn(|k| u[dofs[k]]);
        let r = g.linear(&q);
        let fb = g.generalised_force(
            bond.springs.kn_n_per_m * r.normal_m,
            bond.springs.ks_n_per_m * r.shear_m,
        );
        for k in 0..6 {
            f[dofs[k]] += fb[k];
        }
    }
    Ok(f)
}

/// Solves K u = f under `constraints` with `loads`.
pub fn solve(
    assembly: &Assembly,
    constraints: &Constraints,
    loads: &Loads,
) -> Result<LinearSolution, DemError> {
    assembly.validate()?;
    let ndof = assembly.dof_count();
    if constraints.dofs().len() != ndof || loads.dof_n.len() != ndof {
        return Err(DemError::invalid(
            "constraints",
            "constraints and loads must cover every DOF of the assembly",
        ));
    }
    let map = DofMap::new(constraints);
    let n = map.unknowns();
    let mut rhs = map.reduce(&loads.dof_n);
    for (g, load) in loads.group_n.iter().enumerate() {
        if let Some(r) = map.group_unknown(GroupId(g)) {
            rhs[r] += load;
        }
    }
    let slot = map.slots();
    let mut entries = Vec::new();
    let mut values = Vec::new();
    for (a, b, v) in stiffness_triplets(assembly)? {
        match (slot[a], slot[b]) {
            (Slot::Unknown(ra, fa), Slot::Unknown(rb, fb)) if ra >= rb => {
                entries.push((ra, rb));
                values.push(fa * fb * v);
            }
            (Slot::Unknown(ra, fa), Slot::Known(ub)) => rhs[ra] -= fa * v * ub,
            _ => {}
        }
    }
    if n > 0 {
        let pattern = Pattern::new(n, &entries)?;
        values.resize(pattern.entry_count(), 0.0);
        let mut cols = [rhs];
        pattern.factor(&values)?.solve(&mut cols);
        let [x] = cols;
        return finish(assembly, &map, &x, loads, constraints.group_count());
    }
    finish(assembly, &map, &[], loads, constraints.group_count())
}

fn finish(
    assembly: &Assembly,
    map: &DofMap,
    x: &[f64],
    loads: &Loads,
    groups: usize,
) -> Result<LinearSolution, DemError> {
    let displacement = map.expand(x);
    if let Some(dof) = displacement.iter().position(|v| !v.is_finite()) {
        return Err(DemError::NonFinite { dof });
    }
    let f = internal_forces(assembly, &displacement)?;
    let reaction = f.iter().zip(&loads.dof_n).map(|(a, b)| a - b).collect();
    let group_displacement = (0..groups)
        .map(|g| map.group_unknown(GroupId(g)).map_or(0.0, |r| x[r]))
        .collect();
    Ok(LinearSolution {
        displacement,
        reaction,
        group_displacement,
        unknowns: x.len(),
    })
}

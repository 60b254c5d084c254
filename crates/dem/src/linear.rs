//! Linear static solve of a bonded assembly: sparse assembly of K (3 DOFs per particle) and a
//! sparse Cholesky factorisation (faer).
//!
//! Constraints are applied by elimination: free DOFs and tied groups are the unknowns,
//! prescribed DOFs move to the right-hand side: K_ff u_f = f_f − K_fp u_p.

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};

use crate::DOFS_PER_PARTICLE;
use crate::constraints::{Constraints, Dof, Loads};
use crate::error::DemError;
use crate::kinematics::{BondGeometry, BondVector};
use crate::model::Assembly;

/// Where a global DOF goes in the reduced system.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    /// Reduced unknown index and the multiplier on it.
    Unknown(usize, f64),
    Known(f64),
}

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

fn bond_dofs(i: usize, j: usize) -> [usize; 6] {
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

fn slots(constraints: &Constraints) -> (Vec<Slot>, Vec<usize>, usize) {
    let mut group_slot: Vec<Option<usize>> = vec![None; constraints.group_count()];
    let mut next = 0;
    let mut out = Vec::with_capacity(constraints.dofs().len());
    for d in constraints.dofs() {
        let s = match *d {
            Dof::Free => {
                next += 1;
                Slot::Unknown(next - 1, 1.0)
            }
            Dof::Prescribed(v) => Slot::Known(v),
            Dof::Tied { group, factor } => {
                let r = *group_slot[group].get_or_insert_with(|| {
                    next += 1;
                    next - 1
                });
                Slot::Unknown(r, factor)
            }
        };
        out.push(s);
    }
    // A group with no members has no unknown: marked usize::MAX, its load is dropped.
    let groups = group_slot.iter().map(|s| s.unwrap_or(usize::MAX)).collect();
    (out, groups, next)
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
    let (slot, group_slot, n) = slots(constraints);
    let mut rhs = Mat::<f64>::zeros(n, 1);
    for (k, s) in slot.iter().enumerate() {
        if let Slot::Unknown(r, f) = s {
            rhs[(*r, 0)] += f * loads.dof_n[k];
        }
    }
    for (g, &r) in group_slot.iter().enumerate() {
        if r != usize::MAX {
            rhs[(r, 0)] += loads.group_n[g];
        }
    }
    let mut trips = Vec::new();
    for (a, b, v) in stiffness_triplets(assembly)? {
        match (slot[a], slot[b]) {
            (Slot::Unknown(ra, fa), Slot::Unknown(rb, fb)) if ra >= rb => {
                trips.push(Triplet::new(ra, rb, fa * fb * v));
            }
            (Slot::Unknown(ra, fa), Slot::Known(ub)) => rhs[(ra, 0)] -= fa * v * ub,
            _ => {}
        }
    }
    if n == 0 {
        return finish(assembly, &slot, &group_slot, &Mat::zeros(0, 1), loads);
    }
    let x = solve_scaled(n, &trips, rhs)?;
    finish(assembly, &slot, &group_slot, &x, loads)
}

/// Largest growth ‖y‖∞/‖b‖∞ of the Jacobi-scaled system (unit diagonal) that is still taken as
/// non-singular. A free rigid-body mode leaves only rounding-level pivots, giving ~1e15.
const MAX_SCALED_GROWTH: f64 = 1e12;

/// Solves K x = b for lower-triangle triplets of K: Jacobi-scaled (so metres and radians weigh
/// alike), sparse Cholesky, then a probe solve that rejects a (numerically) singular K, which a
/// Cholesky factorisation with rounding-level pivots would otherwise accept.
fn solve_scaled(
    n: usize,
    trips: &[Triplet<usize, usize, f64>],
    mut rhs: Mat<f64>,
) -> Result<Mat<f64>, DemError> {
    let mut diag = vec![0.0; n];
    for t in trips.iter().filter(|t| t.row == t.col) {
        diag[t.row] += t.val;
    }
    if let Some(r) = diag.iter().position(|d| d.is_nan() || *d <= 0.0) {
        return Err(DemError::SingularSystem {
            detail: format!("unknown {r} has no stiffness"),
        });
    }
    let scale: Vec<f64> = diag.iter().map(|d| 1.0 / d.sqrt()).collect();
    let scaled: Vec<_> = trips
        .iter()
        .map(|t| Triplet::new(t.row, t.col, t.val * scale[t.row] * scale[t.col]))
        .collect();
    let k = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &scaled).map_err(|e| {
        DemError::SingularSystem {
            detail: format!("{e:?}"),
        }
    })?;
    let llt = k
        .sp_cholesky(Side::Lower)
        .map_err(|e| DemError::SingularSystem {
            detail: format!("{e:?}"),
        })?;
    let mut probe = Mat::<f64>::from_fn(n, 1, |i, _| probe_entry(i));
    llt.solve_in_place(probe.as_mut());
    let growth = (0..n).map(|i| probe[(i, 0)].abs()).fold(0.0, f64::max);
    if growth.is_nan() || growth > MAX_SCALED_GROWTH {
        return Err(DemError::SingularSystem {
            detail: format!("scaled solution growth {growth:.1e}: a rigid-body mode or mechanism"),
        });
    }
    for i in 0..n {
        rhs[(i, 0)] *= scale[i];
    }
    llt.solve_in_place(rhs.as_mut());
    for i in 0..n {
        rhs[(i, 0)] *= scale[i];
    }
    Ok(rhs)
}

/// Deterministic ±1 pattern for the conditioning probe.
fn probe_entry(i: usize) -> f64 {
    let h = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    if (h >> 63) == 0 { 1.0 } else { -1.0 }
}

fn finish(
    assembly: &Assembly,
    slot: &[Slot],
    group_slot: &[usize],
    x: &Mat<f64>,
    loads: &Loads,
) -> Result<LinearSolution, DemError> {
    let displacement: Vec<f64> = slot
        .iter()
        .map(|s| match *s {
            Slot::Unknown(r, f) => f * x[(r, 0)],
            Slot::Known(v) => v,
        })
        .collect();
    if let Some(dof) = displacement.iter().position(|v| !v.is_finite()) {
        return Err(DemError::NonFinite { dof });
    }
    let f = internal_forces(assembly, &displacement)?;
    let reaction = f.iter().zip(&loads.dof_n).map(|(a, b)| a - b).collect();
    let group_displacement = group_slot
        .iter()
        .map(|&r| if r == usize::MAX { 0.0 } else { x[(r, 0)] })
        .collect();
    Ok(LinearSolution {
        displacement,
        reaction,
        group_displacement,
        unknowns: x.nrows(),
    })
}

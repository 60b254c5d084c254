//! Helpers shared by the cross-crate tests.

use fracfit_dem::{Assembly, SpringStiffness};
use fracfit_specimen::packing::bonded_assembly;
use fracfit_specimen::{Arrangement, Lattice};
use nalgebra::DMatrix;

/// A bonded block of the given arrangement, extent (diameters) and line count, d = 1 mm.
pub fn block(
    arrangement: Arrangement,
    extent: f64,
    lines: usize,
    springs: SpringStiffness,
) -> Assembly {
    let lattice = Lattice::block(arrangement, 1e-3, extent, lines);
    bonded_assembly(lattice.particles(), springs, 0.05)
}

/// Dense global stiffness matrix of an assembly.
pub fn dense_stiffness(assembly: &Assembly) -> DMatrix<f64> {
    let n = assembly.dof_count();
    let mut k = DMatrix::zeros(n, n);
    for (a, b, v) in fracfit_dem::linear::stiffness_triplets(assembly).expect("valid assembly") {
        k[(a, b)] += v;
    }
    k
}

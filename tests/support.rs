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

/// The text of a bundled example (`examples/NAME`).
pub fn example(name: &str) -> String {
    let path = format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A bundled example scene with `--set` overrides.
pub fn example_scene(name: &str, set: &[&str]) -> fracfit_specimen::Scene {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    fracfit_specimen::Scene::parse(&example(name), &set).expect("scene")
}

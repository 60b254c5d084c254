//! Invariants of the bonded-particle model, checked with proptest.

use fracfit_dem::constraints::{Component, Loads};
use fracfit_dem::kinematics::BondGeometry;
use fracfit_dem::linear::{internal_forces, solve};
use fracfit_dem::{Assembly, Bond, Constraints, DemError, Particles, SpringStiffness};
use fracfit_specimen::Arrangement;
use fracfit_tests::{block, dense_stiffness};
use proptest::prelude::*;

fn springs() -> impl Strategy<Value = SpringStiffness> {
    (1e3..1e9f64, 0.0..1.0f64).prop_map(|(kn, ratio)| SpringStiffness {
        kn_n_per_m: kn,
        ks_n_per_m: kn * ratio,
    })
}

fn arrangement() -> impl Strategy<Value = Arrangement> {
    prop_oneof![Just(Arrangement::Horizontal), Just(Arrangement::Vertical)]
}

/// A random bond: centres, radii, springs and bond DOFs of micro-displacement size.
fn bond_case() -> impl Strategy<Value = (BondGeometry, SpringStiffness, [f64; 6])> {
    (
        -1.0..1.0f64,
        -1.0..1.0f64,
        0.0..std::f64::consts::TAU,
        1e-4..1e-2f64,
        1e-4..1e-2f64,
        springs(),
        prop::array::uniform6(-1e-6..1e-6f64),
    )
        .prop_map(|(x, y, angle, ri, rj, k, q)| {
            let d = ri + rj;
            let g = BondGeometry::new([x, y], [x + d * angle.cos(), y + d * angle.sin()], ri, rj)
                .expect("distinct centres");
            (g, k, q)
        })
}

fn bond_forces(g: &BondGeometry, k: SpringStiffness, q: &[f64; 6]) -> [f64; 6] {
    let r = g.linear(q);
    g.generalised_force(k.kn_n_per_m * r.normal_m, k.ks_n_per_m * r.shear_m)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Forces on the two particles are equal and opposite, and the moments balance the couple
    /// of the shear force (angular momentum is conserved).
    #[test]
    fn bond_forces_are_equal_and_opposite((g, k, q) in bond_case()) {
        let f = bond_forces(&g, k, &q);
        let scale = f.iter().map(|v| v.abs()).fold(1e-30, f64::max);
        prop_assert!((f[0] + f[3]).abs() <= 1e-12 * scale);
        prop_assert!((f[1] + f[4]).abs() <= 1e-12 * scale);
        // Moment about particle i: M_i + M_j + (x_j − x_i) × F_j = 0.
        let (dx, dy) = (g.nx * g.length_m, g.ny * g.length_m);
        let total = f[2] + f[5] + dx * f[4] - dy * f[3];
        prop_assert!(total.abs() <= 1e-12 * scale * (1.0 + g.length_m));
    }

    /// Zero relative displacement (including any rigid translation) gives zero force.
    #[test]
    fn rigid_translation_gives_zero_force((g, k, _q) in bond_case(), ux in -1.0..1.0f64, uy in -1.0..1.0f64) {
        let f = bond_forces(&g, k, &[ux, uy, 0.0, ux, uy, 0.0]);
        // Translations up to 1 m: only rounding of the displacement difference remains.
        prop_assert!(f.iter().all(|v| v.abs() <= 1e-14 * k.kn_n_per_m));
        let zero = bond_forces(&g, k, &[0.0; 6]);
        prop_assert!(zero.iter().all(|v| *v == 0.0));
    }

    /// A rigid rotation, small (linear measure) or large (corotational measure), strains no bond.
    #[test]
    fn rigid_rotation_gives_zero_force((g, _k, _q) in bond_case(), omega in -3.0..3.0f64) {
        let (dx, dy) = (g.nx * g.length_m, g.ny * g.length_m);
        // Rotation of particle j's centre about particle i's centre.
        let (s, c) = omega.sin_cos();
        let big = [0.0, 0.0, omega, dx * c - dy * s - dx, dx * s + dy * c - dy, omega];
        let r = g.corotational(&big);
        prop_assert!(r.normal_m.abs() < 1e-12 * g.length_m);
        prop_assert!(r.shear_m.abs() < 1e-12 * g.length_m);
        let w = omega * 1e-6;
        let small = [0.0, 0.0, w, -w * dy, w * dx, w];
        let r = g.linear(&small);
        prop_assert!(r.shear_m.abs() < 1e-15 && r.normal_m.abs() < 1e-15);
    }

    /// Rigid translation and rotation of a whole bonded block gives zero force on every DOF.
    #[test]
    fn rigid_motion_of_an_assembly_gives_zero_force(
        arr in arrangement(), extent in 2usize..6, lines in 2usize..6, k in springs(),
        ux in -1e-6..1e-6f64, uy in -1e-6..1e-6f64, w in -1e-4..1e-4f64,
    ) {
        let asm = block(arr, extent as f64, lines, k);
        let p = &asm.particles;
        let u: Vec<f64> = (0..p.len())
            .flat_map(|i| [ux - w * p.y_m[i], uy + w * p.x_m[i], w])
            .collect();
        let f = internal_forces(&asm, &u).expect("valid");
        let tol = 1e-9 * k.kn_n_per_m * 1e-6;
        prop_assert!(f.iter().all(|v| v.abs() < tol), "max {}", f.iter().fold(0.0f64, |a, v| a.max(v.abs())));
    }

    /// K is symmetric, positive semi-definite, with exactly three zero modes (two translations,
    /// one rotation) for a free bonded assembly with Ks > 0.
    #[test]
    fn stiffness_is_symmetric_psd_with_three_zero_modes(
        arr in arrangement(), extent in 1usize..4, lines in 2usize..5, kn in 1.0..10.0f64, ratio in 0.05..1.0f64,
    ) {
        let k = SpringStiffness { kn_n_per_m: kn, ks_n_per_m: kn * ratio };
        let asm = block(arr, extent as f64, lines, k);
        let km = dense_stiffness(&asm);
        prop_assert!((&km - km.transpose()).amax() <= 1e-12 * km.amax());
        // Count modes on D·K·D (D = diag(1/√K_ii)): a congruence keeps definiteness and the null
        // space's dimension while putting metres and radians on one scale.
        let d = nalgebra::DVector::from_iterator(km.nrows(), km.diagonal().iter().map(|v| 1.0 / v.sqrt()));
        let scaled = nalgebra::DMatrix::from_diagonal(&d) * &km * nalgebra::DMatrix::from_diagonal(&d);
        let eig = scaled.symmetric_eigen();
        let top = eig.eigenvalues.amax();
        let zero = eig.eigenvalues.iter().filter(|l| l.abs() < 1e-9 * top).count();
        let min = eig.eigenvalues.iter().copied().fold(f64::MAX, f64::min);
        prop_assert!(min > -1e-9 * top, "negative eigenvalue {min}");
        prop_assert_eq!(zero, 3, "eigenvalues {:?}", eig.eigenvalues.as_slice());
    }

    /// Renumbering the particles (and reordering the bonds) changes nothing but the numbering.
    #[test]
    fn solution_is_invariant_to_particle_order(
        arr in arrangement(), extent in 2usize..6, lines in 3usize..7, k in springs(), seed in any::<u64>(),
    ) {
        let asm = block(arr, extent as f64, lines, k);
        let n = asm.particles.len();
        let perm = shuffle(n, seed);
        let permuted = permute(&asm, &perm);
        let a = cantilever_like(&asm);
        let b = cantilever_like(&permuted);
        for i in 0..n {
            for c in 0..3 {
                let (x, y) = (a[3 * i + c], b[3 * perm[i] + c]);
                prop_assert!((x - y).abs() <= 1e-9 * a.iter().fold(1e-30f64, |m, v| m.max(v.abs())));
            }
        }
    }
}

/// Deterministic Fisher–Yates permutation.
fn shuffle(n: usize, seed: u64) -> Vec<usize> {
    let mut rng = fracfit_specimen::rng::Rng::new(seed);
    let mut v: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
    v
}

/// The assembly with particle `i` renamed `perm[i]` and the bonds reversed in order.
fn permute(asm: &Assembly, perm: &[usize]) -> Assembly {
    let n = asm.particles.len();
    let mut inv = vec![0; n];
    for (i, &p) in perm.iter().enumerate() {
        inv[p] = i;
    }
    let mut particles = Particles::default();
    for &old in &inv {
        particles.push(
            asm.particles.x_m[old],
            asm.particles.y_m[old],
            asm.particles.radius_m[old],
        );
    }
    let bonds = asm
        .bonds
        .iter()
        .rev()
        .map(|b| Bond {
            i: perm[b.j],
            j: perm[b.i],
            springs: b.springs,
        })
        .collect();
    Assembly {
        particles,
        bonds,
        thickness_m: asm.thickness_m,
    }
}

/// Clamps the particles on the lowest line and pushes the highest ones sideways with a load
/// that depends on position only, so every numbering poses the same problem.
fn cantilever_like(asm: &Assembly) -> Vec<f64> {
    let p = &asm.particles;
    let y0 = p.y_m.iter().copied().fold(f64::MAX, f64::min);
    let y1 = p.y_m.iter().copied().fold(f64::MIN, f64::max);
    let mut c = Constraints::free(p.len());
    let mut loads = Loads::none(p.len(), 0);
    for i in 0..p.len() {
        if p.y_m[i] < y0 + 1e-9 {
            c.clamp(i).expect("index");
        }
        if p.y_m[i] > y1 - 1e-9 {
            loads.add(i, Component::Ux, 1.0 + p.x_m[i] * 100.0);
        }
    }
    solve(asm, &c, &loads).expect("solvable").displacement
}

/// faer's Cholesky accepted K with free rigid-body modes (rounding-level pivots) and returned a
/// solution; the solver now probes the scaled system's growth and reports the singularity.
#[test]
fn regression_unsupported_assembly_was_solved_silently() {
    let k = SpringStiffness {
        kn_n_per_m: 1.0,
        ks_n_per_m: 0.5,
    };
    let asm = block(Arrangement::Horizontal, 3.0, 3, k);
    let c = Constraints::free(asm.particles.len());
    let loads = Loads::none(asm.particles.len(), 0);
    let err = solve(&asm, &c, &loads).unwrap_err();
    assert!(matches!(err, DemError::SingularSystem { .. }), "{err:?}");
    // Supported against x and y but free to rotate: still singular.
    let mut c = Constraints::free(asm.particles.len());
    c.prescribe(0, Component::Ux, 0.0).expect("index");
    c.prescribe(0, Component::Uy, 0.0).expect("index");
    let mut loads = Loads::none(asm.particles.len(), 0);
    loads.add(3, Component::Uy, 1.0);
    let err = solve(&asm, &c, &loads).unwrap_err();
    assert!(matches!(err, DemError::SingularSystem { .. }), "{err:?}");
}

#[test]
fn a_bond_to_a_missing_particle_names_the_bond() {
    let k = SpringStiffness {
        kn_n_per_m: 1.0,
        ks_n_per_m: 0.5,
    };
    let mut asm = block(Arrangement::Vertical, 2.0, 2, k);
    asm.bonds.push(Bond {
        i: 0,
        j: 999,
        springs: k,
    });
    let err = asm.validate().unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("bonds[{}]", asm.bonds.len() - 1)) && msg.contains("999"),
        "{msg}"
    );
}

#[test]
fn bad_assembly_inputs_name_their_fields() {
    let k = SpringStiffness {
        kn_n_per_m: 1.0,
        ks_n_per_m: 0.5,
    };
    let base = block(Arrangement::Horizontal, 2.0, 2, k);
    let mut negative_radius = base.clone();
    negative_radius.particles.radius_m[1] = -1e-3;
    let mut self_bond = base.clone();
    self_bond.bonds[0].j = self_bond.bonds[0].i;
    let mut negative_kn = base.clone();
    negative_kn.bonds[2].springs.kn_n_per_m = -5.0;
    let mut zero_thickness = base.clone();
    zero_thickness.thickness_m = 0.0;
    let mut nan_position = base;
    nan_position.particles.x_m[0] = f64::NAN;
    let cases = [
        (negative_radius, "particles[1].radius"),
        (self_bond, "bonds[0]"),
        (negative_kn, "bonds[2].kn"),
        (zero_thickness, "thickness"),
        (nan_position, "particles[0].position"),
    ];
    for (asm, field) in cases {
        let msg = asm.validate().unwrap_err().to_string();
        assert!(msg.contains(field), "expected `{field}` in: {msg}");
    }
    let mut c = Constraints::free(2);
    assert!(
        c.prescribe(5, Component::Ux, 0.0)
            .unwrap_err()
            .to_string()
            .contains("constraints")
    );
    assert!(
        c.prescribe(0, Component::Ux, f64::NAN)
            .unwrap_err()
            .to_string()
            .contains("constraints.prescribed")
    );
}

/// A prescribed opening of a bonded pair gives the reaction Kn·δ, and a scaled tie moves its
/// DOF by the factor times the group's displacement.
#[test]
fn prescribed_displacement_and_scaled_tie_give_the_hand_computed_answer() {
    let k = SpringStiffness {
        kn_n_per_m: 2.0e6,
        ks_n_per_m: 1.0e6,
    };
    let mut particles = Particles::default();
    particles.push(0.0, 0.0, 0.5e-3);
    particles.push(1.0e-3, 0.0, 0.5e-3);
    particles.push(2.0e-3, 0.0, 0.5e-3);
    let bonds = vec![
        Bond {
            i: 0,
            j: 1,
            springs: k,
        },
        Bond {
            i: 1,
            j: 2,
            springs: k,
        },
    ];
    let asm = Assembly {
        particles,
        bonds,
        thickness_m: 0.05,
    };
    let mut c = Constraints::free(3);
    c.clamp(0).expect("index");
    let g = c.new_group();
    // Particle 1 moves half as far as particle 2 along x: the chain stays uniformly strained.
    c.tie_scaled(1, Component::Ux, g, 0.5).expect("index");
    c.tie(2, Component::Ux, g).expect("index");
    for p in [1, 2] {
        c.prescribe(p, Component::Uy, 0.0).expect("index");
        c.prescribe(p, Component::Theta, 0.0).expect("index");
    }
    let mut loads = Loads::none(3, 1);
    loads.add_group(g, 10.0);
    let sol = solve(&asm, &c, &loads).expect("solves");
    // Generalised stiffness of the group: Kn·(0.5)² + Kn·(0.5)² = Kn/2.
    let delta = sol.group_displacement[0];
    assert!(
        (delta - 10.0 / (0.5 * k.kn_n_per_m)).abs() < 1e-15,
        "{delta}"
    );
    assert!((sol.displacement[3] - 0.5 * delta).abs() < 1e-18);
    // Support reaction at the clamp: −Kn·(u1 − u0).
    assert!((sol.reaction[0] + k.kn_n_per_m * 0.5 * delta).abs() < 1e-9);

    // Prescribed displacement instead of a load: reaction Kn·δ at both ends.
    let mut c = Constraints::free(3);
    c.clamp(0).expect("index");
    c.clamp(2).expect("index");
    c.prescribe(2, Component::Ux, 1.0e-6).expect("index");
    let sol = solve(&asm, &c, &Loads::none(3, 0)).expect("solves");
    assert!((sol.displacement[3] - 0.5e-6).abs() < 1e-18);
    let expected = k.kn_n_per_m * 0.5e-6;
    assert!(
        (sol.reaction[6] - expected).abs() < 1e-9 * expected,
        "{}",
        sol.reaction[6]
    );
    assert!((sol.reaction[0] + expected).abs() < 1e-9 * expected);
}

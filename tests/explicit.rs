//! The explicit solver (issue 4): invariants of the dynamics on bonded blocks — momentum,
//! energy with and without damping, thread-count independence, forces that are equal and
//! opposite, vanish at zero displacement and match eqs. (3)–(4) for any block layout, an open
//! contact feels nothing — and the servo-controlled specimens against quasi-static.

use fracfit_dem::bond_law::{CohesiveLaw, CohesiveParameters, Softening};
use fracfit_dem::cohesive::CohesiveBond;
use fracfit_dem::contact::FrictionalContact;
use fracfit_dem::element::{Element, ElementLaw};
use fracfit_dem::explicit::{Dynamics, ExplicitSettings, forces};
use fracfit_dem::kinematics::BondGeometry;
use fracfit_dem::{Assembly, Particles, SpringStiffness};
use fracfit_specimen::Arrangement;
use fracfit_tests::block;
use proptest::prelude::*;

const SPRINGS: SpringStiffness = SpringStiffness {
    kn_n_per_m: 2.0e8,
    ks_n_per_m: 5.0e7,
};

fn assembly() -> Assembly {
    block(Arrangement::Horizontal, 8.0, 6, SPRINGS)
}

/// A deterministic pseudo-random field in [−1, 1).
fn field(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = fracfit_calib::halton::Rng::new(seed);
    (0..n).map(|_| 2.0 * rng.uniform() - 1.0).collect()
}

fn undamped() -> ExplicitSettings {
    ExplicitSettings {
        local_damping: 0.0,
        ..ExplicitSettings::default()
    }
}

/// Sets an initial displacement field of amplitude `a_m` (rotations a/R).
fn displace(d: &mut Dynamics<'_>, a_m: f64, seed: u64) {
    let n = d.mass_kg.len();
    let (fx, fy, ft) = (field(n, seed), field(n, seed + 1), field(n, seed + 2));
    for k in 0..n {
        d.u.x[k] = a_m * fx[k];
        d.u.y[k] = a_m * fy[k];
        d.u.theta[k] = a_m / 5e-4 * ft[k];
    }
}

#[test]
fn momentum_is_conserved_for_a_free_assembly_without_damping() {
    let a = assembly();
    let mut d = Dynamics::new(&a, &[], undamped()).expect("dynamics");
    let n = d.mass_kg.len();
    let (vx, vy) = (field(n, 3), field(n, 4));
    d.v.x = vx.iter().map(|v| 0.01 * v).collect();
    d.v.y = vy.iter().map(|v| 0.01 * v).collect();
    let p0 = d.momentum();
    let scale: f64 = d.mass_kg.iter().sum::<f64>() * 0.01;
    for _ in 0..2000 {
        d.step();
    }
    let p = d.momentum();
    for k in 0..2 {
        assert!(
            (p[k] - p0[k]).abs() <= 1e-12 * scale,
            "momentum {k}: {} → {}",
            p0[k],
            p[k]
        );
    }
}

#[test]
fn with_damping_the_mechanical_energy_decays_and_never_grows_past_its_start() {
    let a = assembly();
    let mut d = Dynamics::new(&a, &[], ExplicitSettings::default()).expect("dynamics");
    displace(&mut d, 1e-7, 7);
    d.step();
    let e0 = d.energy.mechanical_j();
    assert!(e0 > 0.0);
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        d.step();
        worst = worst.max(d.energy.mechanical_j() / e0);
    }
    let end = d.energy.mechanical_j() / e0;
    println!(
        "damped: dt {:.3e} s, largest E/E0 {worst:.4}, final E/E0 {end:.2e}, damping took {:.3e} J of {e0:.3e} J",
        d.dt_s, d.energy.damping_j
    );
    assert!(worst <= 1.0 + 1e-9, "energy grew to {worst} × its start");
    assert!(
        end < 1e-3,
        "energy left {end} of its start after 3000 steps"
    );
}

#[test]
fn without_any_damping_the_computed_step_is_stable_and_conserves_energy() {
    let a = assembly();
    let mut d = Dynamics::new(&a, &[], undamped()).expect("dynamics");
    displace(&mut d, 1e-7, 11);
    d.step();
    let e0 = d.energy.mechanical_j();
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for _ in 0..20_000 {
        d.step();
        let e = d.energy.mechanical_j() / e0;
        lo = lo.min(e);
        hi = hi.max(e);
    }
    println!(
        "undamped, 20,000 steps at dt {:.3e} s: E/E0 in [{lo:.4}, {hi:.4}]",
        d.dt_s
    );
    assert!(lo > 0.9 && hi < 1.1, "E/E0 ranged over [{lo}, {hi}]");
    assert!(d.u.x.iter().all(|u| u.is_finite() && u.abs() < 1e-5));
}

/// Every third bond of the block as a cohesive bond weak enough to soften under `displace`.
fn with_cohesive_bonds(mut a: Assembly) -> (Assembly, Vec<Element>) {
    let law = CohesiveLaw::new(CohesiveParameters {
        stiffness_n_per_m: SPRINGS.kn_n_per_m,
        strength_n: 2.0,
        work_to_failure_j: 1e-7,
        softening: Softening::Linear,
    })
    .expect("law");
    let bond = CohesiveBond {
        law,
        ks_n_per_m: SPRINGS.ks_n_per_m,
        friction: 0.5,
    };
    let (cohesive, linear): (Vec<_>, Vec<_>) =
        a.bonds.iter().enumerate().partition(|(k, _)| k % 3 == 0);
    let elements = cohesive
        .iter()
        .map(|(_, b)| Element::between(&a.particles, b.i, b.j, ElementLaw::Cohesive(bond)))
        .collect::<Result<Vec<_>, _>>()
        .expect("elements");
    a.bonds = linear.into_iter().map(|(_, b)| *b).collect();
    (a, elements)
}

#[test]
fn results_are_bit_identical_with_one_and_two_threads() {
    let (a, elements) = with_cohesive_bonds(assembly());
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            // Small blocks, so the force pass really splits and has bonds between blocks.
            let settings = ExplicitSettings {
                block_particles: 7,
                ..ExplicitSettings::default()
            };
            let mut d = Dynamics::new(&a, &elements, settings).expect("dynamics");
            assert!(d.lattice.blocks.len() > 4 && !d.lattice.cross.is_empty());
            assert!(elements.len() > 4 * 7, "the elements span several tasks");
            displace(&mut d, 1e-7, 5);
            for _ in 0..500 {
                d.step();
            }
            (d.u.clone(), d.energy, d.states())
        })
    };
    let (one, e1, s1) = run(1);
    let (two, e2, s2) = run(2);
    assert!(e1.dissipated_j > 0.0, "no bond softened: {e1:?}");
    assert_eq!(one, two, "displacements differ between 1 and 2 threads");
    assert_eq!(e1, e2);
    assert_eq!(s1, s2);
}

#[test]
fn a_pair_with_no_bond_and_no_overlap_feels_no_force() {
    let mut particles = Particles::default();
    particles.push(0.0, 0.0, 5e-4);
    particles.push(1.5e-3, 0.0, 5e-4);
    let a = Assembly {
        particles,
        bonds: Vec::new(),
        thickness_m: 0.05,
    };
    let contact = FrictionalContact {
        kn_n_per_m: SPRINGS.kn_n_per_m,
        ks_n_per_m: SPRINGS.ks_n_per_m,
        friction: 0.5,
        gap_m: 5e-4,
    };
    let e = [Element::between(&a.particles, 0, 1, ElementLaw::Contact(contact)).expect("element")];
    let mut d = Dynamics::new(&a, &e, undamped()).expect("dynamics");
    // Moving towards each other but not closing the 0.5 mm gap, and sliding.
    d.v.x = vec![0.5, -0.5];
    d.v.y = vec![0.3, -0.2];
    for _ in 0..50 {
        let f = forces::compute(&d);
        assert!(
            f.force
                .x
                .iter()
                .chain(&f.force.y)
                .chain(&f.force.theta)
                .all(|v| *v == 0.0),
            "force with the gap open at u = {:?}",
            d.u
        );
        d.step();
    }
    assert!(d.u.x[1] - d.u.x[0] > -5e-4, "the test closed the gap");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Internal forces sum to zero (equal and opposite) for any displacement, and vanish at
    /// zero displacement.
    #[test]
    fn internal_forces_are_equal_and_opposite_and_zero_at_rest(seed in 0u64..1000, amp in 1e-9..1e-6f64) {
        let a = assembly();
        let mut d = Dynamics::new(&a, &[], undamped()).expect("dynamics");
        let rest = forces::compute(&d);
        prop_assert!(rest.force.x.iter().chain(&rest.force.y).chain(&rest.force.theta).all(|v| *v == 0.0));
        displace(&mut d, amp, seed);
        let f = forces::compute(&d);
        let scale = SPRINGS.kn_n_per_m * amp * d.mass_kg.len() as f64;
        let sum = |v: &[f64]| v.iter().sum::<f64>();
        prop_assert!(sum(&f.force.x).abs() <= 1e-12 * scale);
        prop_assert!(sum(&f.force.y).abs() <= 1e-12 * scale);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// The blocked bond pass gives each particle the forces of eqs. (3)–(4) as the bond
    /// geometry states them, and the same strain energy, whatever the block size (reordering
    /// the sums changes only rounding).
    #[test]
    fn the_blocked_bond_pass_matches_the_bond_geometry_for_any_block_size(
        seed in 0u64..1000, block in 1usize..60,
    ) {
        let a = assembly();
        let settings = ExplicitSettings { block_particles: block, ..undamped() };
        let mut d = Dynamics::new(&a, &[], settings).expect("dynamics");
        prop_assert_eq!(d.lattice.len(), a.bonds.len());
        displace(&mut d, 1e-7, seed);
        let f = forces::compute(&d);
        let n = d.mass_kg.len();
        let (mut want, mut strain_j) = (vec![[0.0; 3]; n], 0.0);
        for b in &a.bonds {
            let p = &a.particles;
            let g = BondGeometry::new(
                [p.x_m[b.i], p.y_m[b.i]],
                [p.x_m[b.j], p.y_m[b.j]],
                p.radius_m[b.i],
                p.radius_m[b.j],
            )
            .expect("geometry");
            let q = [d.u.x[b.i], d.u.y[b.i], d.u.theta[b.i], d.u.x[b.j], d.u.y[b.j], d.u.theta[b.j]];
            let rel = g.linear(&q);
            let (fn_n, fs_n) = (b.springs.kn_n_per_m * rel.normal_m, b.springs.ks_n_per_m * rel.shear_m);
            let gf = g.generalised_force(fn_n, fs_n);
            for c in 0..3 {
                want[b.i][c] -= gf[c];
                want[b.j][c] -= gf[3 + c];
            }
            strain_j += 0.5 * (fn_n * rel.normal_m + fs_n * rel.shear_m);
        }
        let scale = SPRINGS.kn_n_per_m * 1e-7;
        for (k, w) in want.iter().enumerate() {
            let got = [f.force.x[k], f.force.y[k], f.force.theta[k]];
            for (c, (g, w)) in got.iter().zip(w).enumerate() {
                let tol = 1e-12 * scale * if c == 2 { 1e-3 } else { 1.0 };
                prop_assert!((g - w).abs() <= tol, "particle {} dof {}: {} vs {}", k, c, g, w);
            }
        }
        prop_assert!((f.totals.strain_j - strain_j).abs() <= 1e-12 * strain_j);
    }
}

fn contact_law() -> FrictionalContact {
    FrictionalContact {
        kn_n_per_m: SPRINGS.kn_n_per_m,
        ks_n_per_m: SPRINGS.ks_n_per_m,
        friction: 0.5,
        gap_m: 0.0,
    }
}

#[test]
fn the_cell_grid_finds_exactly_the_pairs_a_brute_force_search_finds() {
    for seed in 0..20u64 {
        let n = 300;
        let (fx, fy, fr) = (field(n, seed), field(n, seed + 100), field(n, seed + 200));
        let positions: Vec<[f64; 2]> = (0..n).map(|k| [0.02 * fx[k], 0.01 * fy[k]]).collect();
        let radius: Vec<f64> = fr.iter().map(|r| 4e-4 + 2e-4 * r).collect();
        let margin = 1e-4;
        let grid = fracfit_dem::explicit::contacts::near_pairs(&positions, &radius, margin);
        let mut brute = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let d =
                    (positions[j][0] - positions[i][0]).hypot(positions[j][1] - positions[i][1]);
                if d - radius[i] - radius[j] < margin {
                    brute.push((i, j));
                }
            }
        }
        assert_eq!(grid, brute, "seed {seed}");
        assert!(!brute.is_empty());
    }
}

#[test]
fn a_particle_flung_at_high_speed_bounces_off_another_without_tunnelling() {
    // A 0.5 mm particle at 200 m/s at a 5 mm one at rest; no damping, frictional contact.
    let mut particles = Particles::default();
    particles.push(0.0, 0.0, 5e-3);
    particles.push(-2e-2, 1e-4, 5e-4);
    let a = Assembly {
        particles,
        bonds: Vec::new(),
        thickness_m: 0.05,
    };
    let settings = ExplicitSettings {
        contact: Some(contact_law()),
        ..undamped()
    };
    let mut d = Dynamics::new(&a, &[], settings).expect("dynamics");
    d.v.x[1] = 200.0;
    let contact_distance = 5.5e-3;
    let mut closest = f64::MAX;
    let e0 = 0.5 * d.mass_kg[1] * 200.0 * 200.0;
    for _ in 0..20_000 {
        d.step();
        let dx = (a.particles.x_m[1] + d.u.x[1]) - (a.particles.x_m[0] + d.u.x[0]);
        let dy = (a.particles.y_m[1] + d.u.y[1]) - (a.particles.y_m[0] + d.u.y[0]);
        closest = closest.min(dx.hypot(dy));
    }
    let penetration = contact_distance - closest;
    println!(
        "flung at 200 m/s: dt {:.2e} s (critical {:.2e}), deepest overlap {:.1} % of the small radius, \
         kinetic after / before {:.3}, {} grid rebuilds",
        d.last_dt_s,
        d.dt_s,
        100.0 * penetration / 5e-4,
        d.energy.kinetic_j / e0,
        d.detector.rebuilds
    );
    assert!(penetration > 0.0, "they never touched");
    assert!(
        penetration < 0.5 * 5e-4,
        "overlap {penetration} m: it went through"
    );
    assert!(
        d.v.x[1] < 0.0,
        "the small particle did not bounce back: v = {}",
        d.v.x[1]
    );
    assert!(d.v.x[0] > 0.0, "the big one was not pushed");
    // Without damping nothing may be gained; the penalty contact resolved in ~10 steps of a
    // varying step loses some (reported).
    let after = d.energy.mechanical_j() + d.energy.friction_j;
    println!(
        "energy after the bounce, with friction work: {:.3} of before",
        after / e0
    );
    assert!(
        after <= 1.02 * e0,
        "energy grew in the bounce: {after} J against {e0} J"
    );
    let p = d.momentum();
    assert!(
        (p[0] - d.mass_kg[1] * 200.0).abs() < 1e-9 * d.mass_kg[1] * 200.0,
        "momentum {p:?}"
    );
}

/// The example `name` with `set`, run on the explicit and on the full quasi-static level.
fn explicit_and_full(
    name: &str,
    set: &[&str],
) -> (
    fracfit_specimen::simulate::Summary,
    fracfit_specimen::simulate::Summary,
) {
    use fracfit_specimen::scene::SolverLevel;
    let run = |level: SolverLevel| {
        let mut scene = fracfit_tests::example_scene(name, set);
        scene.solver.level = level;
        fracfit_specimen::simulate::simulate(&scene, &mut |_| {})
            .expect("run")
            .summary
    };
    (run(SolverLevel::Explicit), run(SolverLevel::Full))
}

/// Force of curve `c` at CMOD `x` (mm), linearly interpolated.
fn force_at(c: &[[f64; 2]], x: f64) -> f64 {
    let k = c
        .iter()
        .position(|p| p[0] >= x)
        .unwrap_or(c.len() - 1)
        .max(1);
    let (a, b) = (c[k - 1], c[k]);
    a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0])
}

/// The servo-controlled explicit DC(T) against the quasi-static one before the peak, at a
/// CI-sized scale (R = 1.5 mm, CMOD to 0.08 mm); the acceptance-size runs are in the note.
#[test]
fn servo_controlled_explicit_dct_follows_the_quasi_static_curve_before_the_peak() {
    let set = [
        "packing.radius_mm=1.5",
        "loading.max_cmod_mm=0.08",
        "explicit.cmod_per_step_um=0.0015",
    ];
    let (e, q) = explicit_and_full("dct_homogeneous.json", &set);
    let x = e.explicit.expect("explicit info");
    let worst = [0.02, 0.04, 0.06, 0.08]
        .iter()
        .map(|&c| (force_at(&e.curve, c) / force_at(&q.curve, c) - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "explicit DC(T), R = 1.5 mm to CMOD 0.08 mm: {} steps of {:.3e} s, worst force difference \
         {:.3} %, kinetic/strain {:.4} %, energy balance {:.3} %, damping {:.4} J of {:.4} J work",
        x.time_steps,
        x.dt_s,
        100.0 * worst,
        100.0 * x.kinetic_to_strain_max_pre_peak.unwrap_or(f64::NAN),
        100.0 * x.energy_balance_error,
        x.damping_j,
        e.energy.external_work_j
    );
    assert_eq!(e.solver, "explicit");
    assert!(
        worst < 0.03,
        "explicit differs by {worst} from quasi-static"
    );
    assert!(x.kinetic_to_strain_max_pre_peak.is_some_and(|k| k < 0.01));
    assert!(x.energy_balance_error < 0.02);
    assert_eq!(e.time_steps, Some(x.time_steps));
}

/// One acceptance-size comparison (issue 4): explicit against quasi-static at R = 1.0 mm to a
/// CMOD past the peak, with the bounds.
fn acceptance_case(name: &str, region: &str, cmod_mm: f64, rate_um: f64) {
    explicit_case(name, 1.0, region, cmod_mm, rate_um);
}

/// [`acceptance_case`] at radius `radius_mm`.
fn explicit_case(name: &str, radius_mm: f64, region: &str, cmod_mm: f64, rate_um: f64) {
    // The SE(B) reaches only 0.12 mm: finer records than the default 0.002 mm.
    let record_mm = if name.starts_with("seb") {
        0.0005
    } else {
        0.002
    };
    let set = [
        format!("packing.radius_mm={radius_mm}"),
        format!("fracture_region={region}"),
        format!("loading.max_cmod_mm={cmod_mm}"),
        format!("explicit.cmod_per_step_um={rate_um}"),
        format!("explicit.record_every_mm={record_mm}"),
    ];
    let set: Vec<&str> = set.iter().map(String::as_str).collect();
    let (e, q) = explicit_and_full(name, &set);
    let x = e.explicit.expect("explicit info");
    let peak = e.peak_force_n / q.peak_force_n - 1.0;
    let at_peak = e.cmod_at_peak_mm / q.cmod_at_peak_mm - 1.0;
    let gf = e.fracture_energy_astm_j_m2 / q.fracture_energy_astm_j_m2 - 1.0;
    println!(
        "{name} {region}: peak {:+.2} %, CMOD at peak {:+.2} %, Gf to CMOD {cmod_mm} mm \
         {:+.2} %, kinetic/strain {:.3} %, energy balance {:.3} %, {} steps, {:.1} s",
        100.0 * peak,
        100.0 * at_peak,
        100.0 * gf,
        100.0 * x.kinetic_to_strain_max_pre_peak.unwrap_or(f64::NAN),
        100.0 * x.energy_balance_error,
        x.time_steps,
        e.wall_s
    );
    assert!(
        e.cmod_at_peak_mm < 0.9 * cmod_mm,
        "the run must pass the peak"
    );
    assert!(peak.abs() <= 0.03, "peak {peak}");
    assert!(at_peak.abs() <= 0.05, "CMOD at peak {at_peak}");
    assert!(gf.abs() <= 0.05, "Gf {gf}");
    assert!(
        x.kinetic_to_strain_max_pre_peak
            .is_some_and(|k| k > 0.0 && k < 0.01)
    );
    assert!(x.energy_balance_error <= 0.02);
}

/// The pre-peak kinetic/strain maximum read 0: a dip of the start-up transient in the
/// interval-mean force counted as the peak, before the indicator began counting.
#[test]
fn regression_a_start_up_dip_ended_the_pre_peak_indicator_before_it_counted() {
    let set = [
        "packing.radius_mm=1.5",
        "loading.max_cmod_mm=0.03",
        "explicit.cmod_per_step_um=0.0015",
        "explicit.record_every_mm=0.0005",
    ];
    let mut scene = fracfit_tests::example_scene("dct_homogeneous.json", &set);
    scene.solver.level = fracfit_specimen::scene::SolverLevel::Explicit;
    let e = fracfit_specimen::simulate::simulate(&scene, &mut |_| {})
        .expect("run")
        .summary;
    let x = e.explicit.expect("explicit info");
    assert!(
        x.kinetic_to_strain_max_pre_peak.is_some_and(|k| k > 0.0),
        "pre-peak indicator {:?}",
        x.kinetic_to_strain_max_pre_peak
    );
}

/// The acceptance-size DC(T) with the ligament region: about a minute on one core, so it is in
/// the suite.
#[test]
fn explicit_matches_quasi_static_on_the_dct_ligament_at_r_1_0() {
    acceptance_case("dct_homogeneous.json", "ligament", 0.45, 0.001);
}

/// The SE(B) in the suite, coarse (R = 1.25 mm, about 20 s): the explicit reference against
/// the quasi-static full level past the peak (peak +0.9 %, CMOD at peak +0.3 %, Gf to
/// 0.09 mm +0.7 % when written), with the acceptance bounds.
#[test]
fn explicit_matches_quasi_static_on_a_coarse_seb_ligament() {
    explicit_case("seb_gregoire2013.json", 1.25, "ligament", 0.09, 0.0002);
}

/// The other acceptance-size cases: the DC(T) with bonds cohesive everywhere, and the SE(B)
/// example both ways. About 8 minutes on one core together, so they are not in the suite:
/// `cargo test --release -p fracfit-tests --test suite explicit -- --ignored --nocapture`.
#[test]
#[ignore = "about 8 minutes; run by hand with --ignored --nocapture, which prints the figures"]
fn explicit_matches_quasi_static_at_r_1_0_on_dct_everywhere_and_seb_both_regions() {
    acceptance_case("dct_homogeneous.json", "everywhere", 0.45, 0.001);
    acceptance_case("seb_gregoire2013.json", "ligament", 0.12, 0.0002);
    acceptance_case("seb_gregoire2013.json", "everywhere", 0.12, 0.0002);
}

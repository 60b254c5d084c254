//! The viscoelastic bulk over a bonded strip (issue 23's acceptance: "a uniaxial strip under
//! a strain ramp and under a step strain matches the closed-form viscoelastic response of
//! the Prony series within 1 % at all times"). Every bond relaxes alike, so the displacement
//! field stays the elastic one scaled by the end's displacement, and the end's reaction is
//! the elastic reaction per metre times the Prony series' hereditary stress for that
//! displacement history over E_ref, in closed form. The bulk steps with constant
//! incremental springs and carries its history as a load, so it must agree to the solve's
//! precision, far inside 1 %; its energy account must close; and a colder strip must be the
//! reference one pulled faster by the shift factor a_T (time–temperature superposition).

use fracfit_dem::constraints::{Component, Constraints, Loads};
use fracfit_dem::elastic::SpringStiffness;
use fracfit_dem::model::{Assembly, Bond, Particles};
use fracfit_dem::viscoelastic::bulk::{Bulk, BulkGroup};
use fracfit_dem::viscoelastic::{Prony, PronyTerm, Shift, hereditary_stress_pa};

/// Columns and rows of the square lattice.
const COLUMNS: usize = 16;
const ROWS: usize = 4;
/// Particle radius (m).
const RADIUS_M: f64 = 1e-3;

/// The series' reference modulus, at which the springs are given (Pa): its glassy one.
const REFERENCE_PA: f64 = 20e9;

fn asphalt() -> Prony {
    let term = |modulus_pa, tau_s| PronyTerm { modulus_pa, tau_s };
    Prony::new(
        0.1e9,
        vec![term(10e9, 0.1), term(6e9, 5.0), term(3.9e9, 100.0)],
    )
    .expect("series")
}

/// A square lattice bonded to its right and upper neighbours.
fn strip() -> Assembly {
    let mut particles = Particles::default();
    for r in 0..ROWS {
        for c in 0..COLUMNS {
            let step = 2.0 * RADIUS_M;
            particles.push(step * c as f64, step * r as f64, RADIUS_M);
        }
    }
    let at = |c: usize, r: usize| r * COLUMNS + c;
    let springs = SpringStiffness {
        kn_n_per_m: 1e9,
        ks_n_per_m: 0.4e9,
    };
    let mut bonds = Vec::new();
    for r in 0..ROWS {
        for c in 0..COLUMNS {
            if c + 1 < COLUMNS {
                bonds.push(Bond {
                    i: at(c, r),
                    j: at(c + 1, r),
                    springs,
                });
            }
            if r + 1 < ROWS {
                bonds.push(Bond {
                    i: at(c, r),
                    j: at(c, r + 1),
                    springs,
                });
            }
        }
    }
    Assembly {
        particles,
        bonds,
        thickness_m: 0.05,
    }
}

/// The left column clamped, the right one pulled to `end_m` along x.
fn pulled(a: &Assembly, end_m: f64) -> Constraints {
    let mut c = Constraints::free(a.particles.len());
    for r in 0..ROWS {
        c.clamp(r * COLUMNS).expect("clamp");
        c.prescribe(r * COLUMNS + COLUMNS - 1, Component::Ux, end_m)
            .expect("pull");
    }
    c
}

/// The right column's reaction along x (N).
fn end_reaction_n(reaction: &[f64]) -> f64 {
    (0..ROWS)
        .map(|r| reaction[3 * (r * COLUMNS + COLUMNS - 1)])
        .sum()
}

/// Steps the bulk through `(time_s, end_m)` points (from rest at t = 0) and returns, at each,
/// the reaction and what the closed form says, with the work done on the end, the energy
/// stored and the energy dissipated at the last.
fn run(points: &[(f64, f64)]) -> (Vec<(f64, f64, f64)>, f64, f64, f64) {
    run_with(&asphalt(), points)
}

/// [`run`] with another series.
fn run_with(prony: &Prony, points: &[(f64, f64)]) -> (Vec<(f64, f64, f64)>, f64, f64, f64) {
    let a = strip();
    let prony = prony.clone();
    let loads = Loads::none(a.particles.len(), 0);
    // The elastic reaction per metre of end displacement at the reference springs.
    let unit = fracfit_dem::linear::solve(&a, &pulled(&a, 1.0), &loads).expect("elastic");
    let per_m = end_reaction_n(&unit.reaction);
    let mut bulk = Bulk::new(&a, prony.clone(), REFERENCE_PA).expect("bulk");
    let (mut t, mut end, mut force) = (0.0, 0.0, 0.0);
    let (mut work_j, mut stored_j) = (0.0, 0.0);
    let mut out = Vec::new();
    let mut history = vec![(0.0, 0.0)];
    for &(t_next, end_next) in points {
        let step = bulk
            .step(&pulled(&a, end_next), &loads, t_next - t)
            .expect("step");
        let f = end_reaction_n(&step.solution.reaction);
        work_j += 0.5 * (force + f) * (end_next - end);
        stored_j = step.stored_j;
        (t, end, force) = (t_next, end_next, f);
        history.push((t, end));
        let expected = per_m * hereditary_stress_pa(&prony, &history, t) / REFERENCE_PA;
        out.push((t, f, expected));
    }
    (out, work_j, stored_j, bulk.dissipated_j)
}

fn worst_relative(rows: &[(f64, f64, f64)]) -> f64 {
    rows.iter()
        .map(|&(_, f, e)| (f - e).abs() / e.abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_strip_under_a_strain_ramp_follows_the_prony_closed_form() {
    // 0.1 mm over 20 s in uneven steps (fine first, where the fast arm relaxes).
    let rate_m_per_s = 5e-6;
    let mut times = vec![];
    let mut t: f64 = 0.0;
    let mut dt = 0.002;
    while t < 20.0 {
        t = (t + dt).min(20.0);
        times.push(t);
        dt *= 1.15;
    }
    let points: Vec<(f64, f64)> = times.iter().map(|&t| (t, rate_m_per_s * t)).collect();
    let (rows, ..) = run(&points);
    let worst = worst_relative(&rows);
    println!(
        "ramp: {} steps, worst {:.2e} of the closed form",
        rows.len(),
        worst
    );
    assert!(worst < 1e-8, "worst relative difference {worst}");
}

#[test]
fn a_strip_under_a_step_strain_relaxes_as_the_prony_series() {
    // A jump of 0.05 mm at t = 0 (a step of zero duration), then held.
    let mut points = vec![(0.0, 5e-5)];
    let mut t: f64 = 0.01;
    while t < 500.0 {
        points.push((t, 5e-5));
        t *= 1.3;
    }
    let (rows, ..) = run(&points);
    let worst = worst_relative(&rows);
    let (first, last) = (rows[0], rows[rows.len() - 1]);
    println!(
        "step: glassy {:.1} N, after {:.0} s {:.1} N, worst {:.2e}",
        first.1, last.0, last.1, worst
    );
    assert!(worst < 1e-8, "worst relative difference {worst}");
    // Glassy at once, relaxed towards E∞/E_glassy of it.
    assert!(last.1 < 0.05 * first.1, "{} against {}", last.1, first.1);
}

#[test]
fn the_strips_energy_account_closes_with_the_viscous_dissipation() {
    // A ramp up, a hold and a ramp back down, in small steps: the work on the end (by the
    // trapezoid rule) is what is stored plus what the arms dissipated.
    let mut points = Vec::new();
    let dt = 0.01;
    for k in 1..=400 {
        let t = dt * f64::from(k);
        let end = if t <= 2.0 {
            5e-5 * t
        } else if t <= 3.0 {
            1e-4
        } else {
            1e-4 - 5e-5 * (t - 3.0)
        };
        points.push((t, end));
    }
    let (_, work_j, stored_j, dissipated_j) = run(&points);
    let gap = (work_j - stored_j - dissipated_j).abs() / work_j.abs();
    println!(
        "work {work_j:.4e} J, stored {stored_j:.4e} J, dissipated {dissipated_j:.4e} J, gap {gap:.2e}"
    );
    assert!(dissipated_j > 0.1 * work_j, "the arms dissipate");
    assert!(gap < 1e-3, "energy gap {gap}");
}

#[test]
fn a_colder_strip_is_the_reference_strip_pulled_faster_by_a_t() {
    // WLF about −12 °C; the strip at −24 °C, 0.1 mm at 5 µm/s, against the reference series
    // at 5 µm/s × a_T: the same force at every end displacement.
    let shift = Shift::Wlf {
        c1: 19.0,
        c2_k: 92.0,
        reference_temperature_c: -12.0,
    };
    let a_t = shift.factor(-24.0).expect("a_T");
    assert!(a_t > 100.0, "colder relaxes slower: a_T {a_t}");
    let rate_m_per_s = 5e-6;
    let ends: Vec<f64> = (1..=40).map(|k| 2.5e-6 * f64::from(k)).collect();
    let cold: Vec<(f64, f64)> = ends.iter().map(|&u| (u / rate_m_per_s, u)).collect();
    let fast: Vec<(f64, f64)> = ends
        .iter()
        .map(|&u| (u / (rate_m_per_s * a_t), u))
        .collect();
    let (cold, ..) = run_with(&asphalt().shifted(a_t), &cold);
    let (fast, ..) = run_with(&asphalt(), &fast);
    let worst = cold
        .iter()
        .zip(&fast)
        .map(|(c, f)| (c.1 - f.1).abs() / f.1.abs())
        .fold(0.0, f64::max);
    println!("a_T = {a_t:.1}: worst {worst:.2e} between the cold and the fast strip");
    assert!(worst < 1e-9, "worst relative difference {worst}");
}

/// The end's reaction (N) at each of `points` for a bulk whose bond `k` follows
/// `groups[of_bond(k)]`, with the energy dissipated at the end (J).
fn grouped_reactions(
    groups: Vec<BulkGroup>,
    of_bond: impl Fn(usize) -> u8,
    points: &[(f64, f64)],
) -> (Vec<f64>, f64) {
    let a = strip();
    let loads = Loads::none(a.particles.len(), 0);
    let of_bond: Vec<u8> = (0..a.bonds.len()).map(of_bond).collect();
    let mut bulk = Bulk::grouped(&a, groups, of_bond.into()).expect("bulk");
    let mut t = 0.0;
    let mut out = Vec::new();
    for &(t_next, end_m) in points {
        let step = bulk
            .step(&pulled(&a, end_m), &loads, t_next - t)
            .expect("step");
        out.push(end_reaction_n(&step.solution.reaction));
        t = t_next;
    }
    (out, bulk.dissipated_j)
}

fn ramp_then_hold() -> Vec<(f64, f64)> {
    (1..=40)
        .map(|k| {
            let t = 0.5 * k as f64;
            (t, 1e-4 * (t / 10.0).min(1.0))
        })
        .collect()
}

#[test]
fn two_groups_with_one_series_are_the_one_group_bulk() {
    let group = || BulkGroup {
        prony: asphalt(),
        reference_pa: REFERENCE_PA,
    };
    let points = ramp_then_hold();
    let (one, one_j) = grouped_reactions(vec![group()], |_| 0, &points);
    let (two, two_j) = grouped_reactions(vec![group(), group()], |k| (k % 2) as u8, &points);
    for (a, b) in one.iter().zip(&two) {
        assert!((a - b).abs() <= 1e-12 * a.abs(), "{a} N against {b} N");
    }
    assert!(
        (one_j - two_j).abs() <= 1e-12 * one_j,
        "{one_j} J, {two_j} J"
    );
}

#[test]
fn an_elastic_group_does_not_relax_and_an_elastic_strip_is_the_linear_solve() {
    let a = strip();
    let loads = Loads::none(a.particles.len(), 0);
    let unit = fracfit_dem::linear::solve(&a, &pulled(&a, 1.0), &loads).expect("elastic");
    let per_m = end_reaction_n(&unit.reaction);
    let elastic = BulkGroup {
        prony: Prony::elastic(REFERENCE_PA),
        reference_pa: REFERENCE_PA,
    };
    let points = ramp_then_hold();
    let (all, dissipated_j) = grouped_reactions(vec![elastic.clone()], |_| 0, &points);
    for (f, (_, end_m)) in all.iter().zip(&points) {
        assert!(
            (f - per_m * end_m).abs() <= 1e-9 * (per_m * end_m).abs(),
            "{f} N"
        );
    }
    assert_eq!(dissipated_j, 0.0);
    // Half the bonds viscous: while the strain holds (t > 10 s) the force relaxes, but not
    // below what the elastic half carries alone, and the viscous half dissipates.
    let viscous = BulkGroup {
        prony: asphalt(),
        reference_pa: REFERENCE_PA,
    };
    let (mixed, mixed_j) = grouped_reactions(vec![elastic, viscous], |k| (k % 2) as u8, &points);
    let held = &mixed[19..];
    assert!(
        held.windows(2).all(|w| w[1] <= w[0]),
        "the held strip relaxes: {held:?}"
    );
    let (last, full) = (held[held.len() - 1], per_m * 1e-4);
    assert!(last < full && last > 0.2 * full, "{last} N of {full} N");
    assert!(mixed_j > 0.0);
}

//! Path following through snap-backs (issue "numerical stability on hard cases"): a brittle
//! DC(T) whose traced path turns back in CMOD. Two independent implementations of the same
//! dissipation control, the full level (secant iteration on every DOF) and the reduced level
//! (Newton on the condensed bonds), must trace the same path: the same snap-backs at the same
//! CMODs and forces, each with the energy balanced; and the machine's curve must be what a
//! CMOD-controlled machine records (CMOD never falling, a drop at each snap-back).

use fracfit_specimen::simulate::{Simulation, simulate};
use fracfit_tests::example_scene;

fn brittle(level: &str) -> Simulation {
    let scene = example_scene(
        "dct_homogeneous.json",
        &[
            "packing.radius_mm=1.5",
            "material.strength_mpa=10",
            "material.fracture_energy_j_m2=20",
            "loading.max_cmod_mm=0.065",
            &format!("solver.level={level}"),
        ],
    );
    simulate(&scene, &mut |_| {}).expect("a brittle DC(T) runs through its snap-backs")
}

#[test]
fn a_brittle_dct_snaps_back_at_the_same_points_on_the_full_and_the_reduced_level() {
    let (full, reduced) = (brittle("full"), brittle("reduced"));
    let (f, r) = (&full.summary, &reduced.summary);
    assert_eq!(
        (f.solver.as_str(), r.solver.as_str()),
        ("quasi-static full, secant", "quasi-static reduced")
    );
    println!(
        "full: {} steps, {} followed, {} snap-backs, balance {:.3} %, {:.1} s",
        f.steps,
        f.followed_steps,
        f.snap_backs.len(),
        100.0 * f.energy_balance_error,
        f.wall_s
    );
    println!(
        "reduced: {} steps, {} followed, {} snap-backs, balance {:.3} %, {:.2} s",
        r.steps,
        r.followed_steps,
        r.snap_backs.len(),
        100.0 * r.energy_balance_error,
        r.wall_s
    );
    for s in [f, r] {
        assert!(
            s.energy_balance_error <= 0.01,
            "{}: {}",
            s.solver,
            s.energy_balance_error
        );
        assert!(s.snap_backs.len() >= 3, "{}: {:?}", s.solver, s.snap_backs);
        assert!(s.followed_steps > 0);
    }
    assert_eq!(f.snap_backs.len(), r.snap_backs.len());
    for (a, b) in f.snap_backs.iter().zip(&r.snap_backs) {
        println!(
            "snap-back at {:.5} / {:.5} mm: {:.1} → {:.1} N / {:.1} → {:.1} N, {:.3e} / {:.3e} J",
            a.cmod_mm,
            b.cmod_mm,
            a.force_before_n,
            a.force_after_n,
            b.force_before_n,
            b.force_after_n,
            a.released_j,
            b.released_j
        );
        let close = |x: f64, y: f64, tol: f64| (x - y).abs() <= tol * x.abs().max(y.abs());
        assert!(close(a.cmod_mm, b.cmod_mm, 1e-3), "{a:?} {b:?}");
        assert!(
            close(a.force_before_n, b.force_before_n, 1e-3),
            "{a:?} {b:?}"
        );
        assert!(close(a.force_after_n, b.force_after_n, 1e-3), "{a:?} {b:?}");
        assert!(close(a.released_j, b.released_j, 1e-2), "{a:?} {b:?}");
    }
}

#[test]
fn the_machines_curve_never_falls_in_cmod_and_drops_at_each_snap_back() {
    let sim = brittle("reduced");
    let s = &sim.summary;
    assert!(
        s.curve.windows(2).all(|w| w[1][0] >= w[0][0]),
        "the machine's CMOD fell"
    );
    assert!(
        s.traced_curve.windows(2).any(|w| w[1][0] < w[0][0]),
        "the traced path never turned back"
    );
    assert_eq!(s.traced_curve.len(), sim.records.len());
    for j in &s.snap_backs {
        assert!(j.force_after_n < j.force_before_n, "{j:?}");
        assert!(j.released_j > 0.0, "{j:?}");
        // The machine's curve holds the CMOD through the drop: both forces at that CMOD.
        let at: Vec<f64> = s
            .curve
            .iter()
            .filter(|p| p[0] == j.cmod_mm)
            .map(|p| p[1])
            .collect();
        assert!(
            at.contains(&j.force_before_n) && at.contains(&j.force_after_n),
            "{j:?}: {at:?}"
        );
    }
    // The traced path's work is balanced at every step (the summary's figure is the largest).
    assert!(s.energy_balance_error <= 0.01);
}

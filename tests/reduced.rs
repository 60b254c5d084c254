//! The reduced level against the full quasi-static level (issue 5): on a ligament region the
//! condensation is exact, so the curves must agree to solver tolerance.

use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{Summary, curve_difference_pct, simulate};
use fracfit_tests::example;

fn summary(name: &str, level: &str, set: &[&str]) -> Summary {
    let mut all: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    all.push(format!("solver.level={level}"));
    // Same small steps for both, so the curves are compared point by point, not by sampling.
    all.push("solver.max_step_mm=0.005".into());
    let scene = Scene::parse(&example(name), &all).expect("scene");
    simulate(&scene, &mut |_| {}).expect("run").summary
}

#[test]
fn reduced_matches_full_on_the_ligament_of_dct_and_seb() {
    for (name, set) in [
        ("dct_homogeneous.json", vec!["packing.radius_mm=1.0"]),
        ("seb_gregoire2013.json", vec!["packing.radius_mm=1.0"]),
    ] {
        let full = summary(name, "full", &set);
        let reduced = summary(name, "reduced", &set);
        assert_eq!(full.solver, "quasi-static full, secant");
        assert_eq!(reduced.solver, "quasi-static reduced");
        let (rms, worst) = curve_difference_pct(&full.curve, &reduced.curve);
        let peak = (reduced.peak_force_n / full.peak_force_n - 1.0).abs() * 100.0;
        println!(
            "{name}: RMS {rms:.4} %, worst {worst:.4} % of peak, peak {peak:.4} %; full {:.2} s, reduced {:.2} s + setup {:.2} s",
            full.wall_s - full.setup_s,
            reduced.wall_s - reduced.setup_s,
            reduced.setup_s
        );
        // The README's figure (0.001 % RMS of peak) with a small margin.
        assert!(rms <= 0.001, "{name}: curves differ by {rms} % RMS of peak");
        assert!(peak <= 0.001, "{name}: peaks differ by {peak} %");
        let gf = (reduced.work_of_fracture_j_m2 / full.work_of_fracture_j_m2 - 1.0).abs();
        assert!(gf <= 1e-3, "{name}: work of fracture differs by {gf}");
    }
}

#[test]
fn auto_picks_reduced_for_a_ligament_and_full_everywhere() {
    let scene = Scene::parse(&example("dct_homogeneous.json"), &[]).expect("scene");
    assert_eq!(scene.level(), fracfit_specimen::scene::SolverLevel::Reduced);
    let scene = Scene::parse(
        &example("dct_homogeneous.json"),
        &["fracture_region=everywhere".into()],
    )
    .expect("scene");
    assert_eq!(scene.level(), fracfit_specimen::scene::SolverLevel::Full);
}

#[test]
fn everywhere_region_grows_until_no_condensed_bond_is_near_its_strength_and_matches_full() {
    let set = [
        "packing.radius_mm=1.5",
        "fracture_region=everywhere",
        "loading.max_cmod_mm=0.12",
    ];
    let full = summary("dct_homogeneous.json", "full", &set);
    let reduced = summary("dct_homogeneous.json", "reduced", &set);
    let worst = reduced
        .max_utilisation_outside
        .expect("a growing region reports its utilisation");
    println!(
        "everywhere, R = 1.5 mm: {} rounds, {} of {} bonds cohesive, worst condensed utilisation {worst:.3}; force {:.2} vs {:.2} N",
        reduced.growth_rounds,
        reduced.cohesive_bonds,
        full.cohesive_bonds,
        reduced.final_force_n,
        full.final_force_n
    );
    assert!(
        reduced.growth_rounds > 1,
        "the starting band alone should not be enough"
    );
    assert!(
        worst <= 0.8,
        "a condensed bond reached {worst} of its strength"
    );
    assert!(reduced.cohesive_bonds < full.cohesive_bonds);
    let (rms, _) = curve_difference_pct(&full.curve, &reduced.curve);
    println!("everywhere: RMS {rms:.5} % of peak");
    // The README's figure: within 0.005 % of the full level (0.0046 % when written).
    assert!(
        rms <= 0.006,
        "everywhere: curves differ by {rms} % RMS of peak"
    );
}

#[test]
fn condensation_cache_is_reused_for_strength_gf_and_e_and_invalidated_by_poisson_or_geometry() {
    use fracfit_specimen::simulate::{CondensationCache, simulate_cached};
    let base = ["packing.radius_mm=1.5", "loading.max_cmod_mm=0.3"];
    let scene = |extra: &[&str]| {
        let set: Vec<String> = base.iter().chain(extra).map(|s| s.to_string()).collect();
        Scene::parse(&example("dct_homogeneous.json"), &set).expect("scene")
    };
    let mut cache = CondensationCache::default();
    let run = |cache: &mut CondensationCache, extra: &[&str]| {
        simulate_cached(&scene(extra), cache, &mut |_| {})
            .expect("run")
            .summary
    };
    let first = run(&mut cache, &[]);
    let stronger = run(
        &mut cache,
        &[
            "material.strength_mpa=4.5",
            "material.fracture_energy_j_m2=500",
        ],
    );
    assert_eq!(
        (cache_counts(&cache)),
        (1, 1),
        "strength and Gf reuse the condensation"
    );
    // A reused operator gives what a fresh one gives.
    let fresh = simulate(
        &scene(&[
            "material.strength_mpa=4.5",
            "material.fracture_energy_j_m2=500",
        ]),
        &mut |_| {},
    )
    .expect("run")
    .summary;
    assert_eq!(stronger.curve, fresh.curve);
    assert!(stronger.peak_force_n > first.peak_force_n);
    // Another E is a rescaling of the operator, not a new condensation, and gives what a
    // fresh condensation gives.
    let stiffer = run(&mut cache, &["material.youngs_modulus_gpa=20"]);
    assert_eq!((cache.misses, cache.rescaled), (1, 1), "E rescales");
    let fresh = simulate(&scene(&["material.youngs_modulus_gpa=20"]), &mut |_| {})
        .expect("run")
        .summary;
    let (rms, worst) =
        fracfit_specimen::simulate::curve_difference_pct(&fresh.curve, &stiffer.curve);
    // Agreement to the solver's tolerance: the chord steps may take another path to it when
    // the operators differ by rounding (a wrong scaling would be off by percents).
    assert!(
        worst < 1e-3,
        "rescaled against fresh operator: RMS {rms} %, worst {worst} % of peak"
    );
    assert!(stiffer.peak_force_n != first.peak_force_n);
    for change in [
        "material.poisson_ratio=0.1",
        "packing.radius_mm=1.4",
        "specimen.notch_length_mm=30",
    ] {
        let misses = cache.misses;
        run(&mut cache, &[change]);
        assert_eq!(cache.misses, misses + 1, "{change} must condense again");
    }
}

fn cache_counts(cache: &fracfit_specimen::simulate::CondensationCache) -> (usize, usize) {
    (cache.hits, cache.misses)
}

/// At ν = 0.1 the pin contacts slide and the reduced iteration diverged (residual 1.8e18 N),
/// so `"auto"` fell back to the full level. Since contacts that a failed step leaves open are
/// taken out of the operator and the step retried, the reduced level runs there and matches
/// the full one.
#[test]
fn regression_reduced_level_diverged_with_sliding_pins_at_low_poisson_ratio() {
    let set = [
        "packing.radius_mm=1.5",
        "loading.max_cmod_mm=0.3",
        "material.poisson_ratio=0.1",
    ];
    let auto = summary("dct_homogeneous.json", "auto", &set);
    assert_eq!(auto.solver, "quasi-static reduced");
    let full = summary("dct_homogeneous.json", "full", &set);
    let (rms, _) = curve_difference_pct(&full.curve, &auto.curve);
    let peak = (auto.peak_force_n / full.peak_force_n - 1.0).abs() * 100.0;
    assert!(rms <= 0.1 && peak <= 0.1, "RMS {rms} %, peak {peak} %");
}

/// Issue 18: the reduced level converges on the default DC(T) and SE(B) at every radius
/// from 1.0 to 0.35 mm in steps of 0.05 mm (asked for by name, so a fallback would be an
/// error), with the energy balanced. A divergence test on the residual, tried and reverted,
/// had made the seed-scale DC(T) fall back to the full level (100 s instead of 5 s).
#[test]
fn the_reduced_level_converges_on_every_radius_from_one_to_the_seeds_0_35_mm() {
    for name in ["dct_homogeneous.json", "seb_gregoire2013.json"] {
        // Every 0.05 mm from 1.0 to 0.4, then the seed's 0.35 (the main job's level).
        for k in 0..=13 {
            let r = 1.0 - 0.05 * f64::from(k);
            let set = [
                format!("packing.radius_mm={r:.2}"),
                "solver.level=reduced".into(),
            ];
            let scene = Scene::parse(&example(name), &set).expect("scene");
            let s = simulate(&scene, &mut |_| {})
                .unwrap_or_else(|e| panic!("{name} at R = {r:.2} mm: {e}"))
                .summary;
            println!(
                "{name} R = {r:.2} mm: peak {:.1} N, balance {:.3} %, {:.2} s",
                s.peak_force_n,
                100.0 * s.energy_balance_error,
                s.wall_s
            );
            assert!(
                s.energy_balance_error <= 0.01,
                "{name} at R = {r:.2} mm: balance {:.3} %",
                100.0 * s.energy_balance_error
            );
        }
    }
}

/// A weak inclusion (a weak, brittle "aggregate" disk: 0.1 MPa, 0.3 J/m² of radius 4.5 mm centred 9 mm off the
/// crack line, 12.5 mm ahead of the notch tip) lies outside the starting band of 3 mm: the
/// reduced level must notice its bonds nearing their strength, grow there, and then match
/// the full level. The lazy level, whose iterated set starts empty, must follow it as well.
#[test]
fn a_weak_inclusion_off_the_ligament_makes_the_region_grow_and_the_result_matches_full() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("weak_inclusion.png");
    let (w, h) = (290u32, 300u32);
    image::RgbImage::from_fn(w, h, |px, py| {
        let x = -35.0 + (f64::from(px) + 0.5) * 0.5;
        let y = 75.0 - (f64::from(py) + 0.5) * 0.5;
        let grey = if (x - 40.0).hypot(y - 9.0) < 4.5 {
            230
        } else {
            90
        };
        image::Rgb([grey, grey, grey])
    })
    .save(&path)
    .expect("save");
    let mastic = r#"{"youngs_modulus_gpa": 11.4, "poisson_ratio": 0.2, "strength_mpa": 2.31, "fracture_energy_j_m2": 300.0}"#;
    let weak = r#"{"youngs_modulus_gpa": 11.4, "poisson_ratio": 0.2, "strength_mpa": 0.1, "fracture_energy_j_m2": 0.3}"#;
    let micro = format!(
        r#"microstructure={{"phases": {{"aggregate": {weak}, "mastic": {mastic}, "interface": {mastic}}}, "image": {{"path": "{}"}}}}"#,
        path.display()
    );
    let set = [
        "packing.radius_mm=1.5",
        "fracture_region=everywhere",
        "loading.max_cmod_mm=0.12",
        micro.as_str(),
    ];
    let run = |level: &str| {
        let mut all: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        all.push(format!("solver.level={level}"));
        all.push("solver.max_step_mm=0.005".into());
        let scene = Scene::parse(&example("dct_homogeneous.json"), &all).expect("scene");
        simulate(&scene, &mut |_| {}).expect("run")
    };
    let full = run("full");
    let reduced = run("reduced");
    let off_band = |sim: &fracfit_specimen::simulate::Simulation| {
        sim.crack_events
            .iter()
            .filter(|e| e.y_mm.abs() > 3.0 && e.phase.name() == "aggregate")
            .count()
    };
    let (r, f) = (&reduced.summary, &full.summary);
    let (rms, _) = curve_difference_pct(&f.curve, &r.curve);
    println!(
        "weak inclusion, R = 1.5 mm: {} rounds, {} of {} bonds cohesive, worst condensed \
         utilisation {:?}; inclusion bonds failed: reduced {}, full {}; RMS {rms:.3} % of peak",
        r.growth_rounds,
        r.cohesive_bonds,
        f.cohesive_bonds,
        r.max_utilisation_outside,
        off_band(&reduced),
        off_band(&full)
    );
    // Failures outside the band in the reduced run prove that growth made those bonds cohesive.
    assert!(
        off_band(&full) > 0,
        "the inclusion did not break in the full run"
    );
    assert!(r.growth_rounds > 1, "the region did not grow");
    assert_eq!(off_band(&reduced), off_band(&full));
    assert!(r.max_utilisation_outside.is_some_and(|u| u <= 0.8));
    assert!(rms <= 0.05, "curves differ by {rms} % RMS of peak");
    // The lazy level starts with no cohesive bond in its set and must find the inclusion too.
    let lazy = run("lazy");
    let (rms, _) = curve_difference_pct(&f.curve, &lazy.summary.curve);
    println!(
        "weak inclusion, lazy: inclusion bonds failed {}, {:?}, RMS {rms:.4} % of peak",
        off_band(&lazy),
        lazy.summary.lazy
    );
    assert_eq!(off_band(&lazy), off_band(&full));
    assert!(
        lazy.summary
            .max_utilisation_outside
            .is_some_and(|u| u < 0.95)
    );
    assert!(rms <= 0.1, "lazy: curves differ by {rms} % RMS of peak");
}

/// The reduced level's first step on the default DC(T) at R = 0.85, 0.75 and 0.7 mm never
/// converged (a residual of 5 N at every step size): pin contacts that open in the iteration
/// leave a variable whose compatibility row is nearly singular (1 − A·d0 ≈ 0), and `"auto"`
/// fell back to the full level (5–12 s instead of under 1 s). A step that fails now takes the
/// contacts its last iterate left open out of the operator (Woodbury) and is retried once.
#[test]
fn regression_the_reduced_level_fell_back_at_ordinary_radii() {
    let set = ["packing.radius_mm=0.85", "loading.max_cmod_mm=0.3"];
    let auto = summary("dct_homogeneous.json", "auto", &set);
    assert_eq!(auto.solver, "quasi-static reduced");
    let full = summary("dct_homogeneous.json", "full", &set);
    let (rms, _) = curve_difference_pct(&full.curve, &auto.curve);
    let peak = (auto.peak_force_n / full.peak_force_n - 1.0).abs() * 100.0;
    println!("R = 0.85 mm: reduced against full: RMS {rms:.4} % of peak, peak {peak:.4} %");
    assert!(rms <= 0.1 && peak <= 0.1, "RMS {rms} %, peak {peak} %");
}

/// The default DC(T) at R = 1.1 mm diverged on the reduced level from its second step on
/// (10¹¹ N at every step size) and `"auto"` fell back to the full level: a pin contact that
/// opened at the first step was released from the operator at its commit, with nothing left
/// along its variable. Releases now keep to the same guard as a retry's. The radius sweep
/// above stops at 1.0 mm; this covers 1.1 mm to the coarsest radius the notch allows.
#[test]
fn regression_the_reduced_level_diverged_after_releasing_a_pin_contact_at_r_1_1_mm() {
    for r in ["1.1", "1.2", "1.3", "1.4", "1.5"] {
        let set = [format!("packing.radius_mm={r}")];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        let auto = summary("dct_homogeneous.json", "auto", &set);
        assert_eq!(auto.solver, "quasi-static reduced", "R = {r} mm");
        let full = summary("dct_homogeneous.json", "full", &set);
        let (rms, _) = curve_difference_pct(&full.curve, &auto.curve);
        let peak = (auto.peak_force_n / full.peak_force_n - 1.0).abs() * 100.0;
        println!("R = {r} mm: reduced against full: RMS {rms:.4} % of peak, peak {peak:.4} %");
        assert!(
            rms <= 0.1 && peak <= 0.1,
            "R = {r} mm: RMS {rms} %, peak {peak} %"
        );
        assert!(auto.energy_balance_error <= 0.01, "R = {r} mm");
    }
}

/// Issue 18: past the sweep's 1.0 mm, the default SE(B) runs on the reduced level up to the
/// coarsest radius it accepts (1.25 mm; 1.5 mm leaves fewer than 10 particles across its
/// ligament and is refused), with the energy balanced.
#[test]
fn the_reduced_level_converges_on_the_seb_up_to_its_coarsest_radius() {
    for r in ["1.1", "1.2", "1.25"] {
        let set = [format!("packing.radius_mm={r}")];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        let s = summary("seb_gregoire2013.json", "auto", &set);
        println!(
            "SE(B) R = {r} mm: {}, peak {:.1} N, balance {:.3} %",
            s.solver,
            s.peak_force_n,
            100.0 * s.energy_balance_error
        );
        assert_eq!(s.solver, "quasi-static reduced", "R = {r} mm");
        assert!(s.energy_balance_error <= 0.01, "R = {r} mm");
    }
}

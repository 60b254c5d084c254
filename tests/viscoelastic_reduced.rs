//! The reduced level with a viscoelastic bulk (issue 23): condensed once per time step, the
//! arms' history a load, it gives the full level's curve and closes its energy account.
//!
//! The DC(T) at R = 1.5 mm with a published Prony series at −10 °C, both levels on their
//! own step control (the reduced level keeps its steps on a ladder of powers of 2).

use fracfit_specimen::scene::Scene;
use fracfit_specimen::simulate::{
    CondensationCache, Simulation, curve_difference_pct, simulate, simulate_cached,
};
use fracfit_tests::{same_steps_difference, worst_balance};

/// SBS-AC13 at 20 °C (Adv. Civ. Eng. 2022, article 9405338, table 2), as in
/// `examples/dct_viscoelastic.json`, whose scene these runs take at R = 1.5 mm.
fn scene(level: &str, more: &[&str]) -> Scene {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/dct_viscoelastic.json"
    ))
    .expect("scene");
    let mut set = vec![
        "packing.radius_mm=1.5".to_string(),
        format!("solver.level={level}"),
    ];
    set.extend(more.iter().map(|s| s.to_string()));
    Scene::parse(&text, &set).expect("scene parses")
}

fn run(level: &str, more: &[&str]) -> Simulation {
    simulate(&scene(level, more), &mut |_| {}).expect("runs")
}

#[test]
fn the_reduced_level_gives_the_full_levels_viscoelastic_dct_within_0_1_percent_of_peak() {
    let full = run("full", &[]);
    let reduced = run("reduced", &[]);
    let (rms, worst) = curve_difference_pct(&reduced.summary.curve, &full.summary.curve);
    let peak = 100.0 * (reduced.summary.peak_force_n / full.summary.peak_force_n - 1.0);
    println!(
        "reduced against full: RMS {rms:.3} %, worst {worst:.3} %, peak {peak:.3} % of peak; \
         {} and {} steps",
        reduced.records.len() - 1,
        full.records.len() - 1
    );
    assert!(rms <= 0.1, "RMS {rms} % of peak");
    assert!(peak.abs() <= 0.1, "peak {peak} %");
    // The bonds failed alike, and the dashpots dissipated alike.
    let (vr, vf) = (
        reduced.summary.energy.viscous_j.expect("viscous"),
        full.summary.energy.viscous_j.expect("viscous"),
    );
    assert!(
        (vr / vf - 1.0).abs() < 0.01,
        "viscous {vr} J against {vf} J"
    );
    assert!(
        reduced
            .summary
            .failed_bonds
            .abs_diff(full.summary.failed_bonds)
            <= 2,
        "failed bonds {} against {}",
        reduced.summary.failed_bonds,
        full.summary.failed_bonds
    );
}

#[test]
fn with_the_same_steps_the_reduced_level_is_the_full_levels_equilibrium() {
    // One fixed step, so both levels take the same time steps: what is left is the
    // iterations' tolerance.
    let fixed = [
        "solver.initial_step_mm=0.01",
        "solver.min_step_mm=0.01",
        "solver.max_step_mm=0.01",
        "loading.max_cmod_mm=0.3",
    ];
    let full = run("full", &fixed);
    let reduced = run("reduced", &fixed);
    let worst = same_steps_difference(&full, &reduced);
    println!("worst force difference {:.2e} of peak", worst);
    // The history read on the operator with the open pin contacts released, not on K0's:
    // read on K0's, the second step was 0.4 % off already.
    assert!(worst <= 1e-4, "worst {worst} of peak");
}

#[test]
fn the_reduced_levels_energy_account_closes_at_every_step_with_the_viscous_dissipation() {
    let sim = run("reduced", &[]);
    let worst = worst_balance(&sim);
    println!("worst balance {:.3} %", 100.0 * worst);
    assert!(worst <= 0.01, "energy balance {worst}");
    let last = sim.records.last().expect("records");
    assert!(
        last.viscous_j > 0.2 * last.external_work_j,
        "viscous {} J of {} J",
        last.viscous_j,
        last.external_work_j
    );
    assert!(
        sim.records
            .windows(2)
            .all(|w| w[1].viscous_j >= w[0].viscous_j),
        "viscous dissipation fell"
    );
}

#[test]
fn a_calibrations_second_run_reuses_the_condensations_and_gives_a_cold_runs_curve() {
    // Strength and fracture energy are not in the condensation: a second run with other
    // values takes every rung from the cache and matches a run that condensed its own.
    let mut cache = CondensationCache::default();
    simulate_cached(&scene("reduced", &[]), &mut cache, &mut |_| {}).expect("first run");
    let made = cache.misses;
    assert!(made >= 1, "the first run condensed");
    let other = [
        "material.strength_mpa=3.0",
        "material.fracture_energy_j_m2=420",
    ];
    let warm =
        simulate_cached(&scene("reduced", &other), &mut cache, &mut |_| {}).expect("warm run");
    let cold = run("reduced", &other);
    // The same steps, and the forces to rounding: a rung made mid-run releases the failed
    // bonds in one Woodbury update, a reused one as they fail.
    let cmods = |s: &Simulation| s.summary.curve.iter().map(|p| p[0]).collect::<Vec<_>>();
    assert_eq!(cmods(&warm), cmods(&cold));
    let (_, worst) = curve_difference_pct(&warm.summary.curve, &cold.summary.curve);
    assert!(worst <= 1e-7, "worst {worst} % of peak");
    let (vw, vc) = (
        warm.summary.energy.viscous_j.expect("viscous"),
        cold.summary.energy.viscous_j.expect("viscous"),
    );
    assert!(
        (vw / vc - 1.0).abs() <= 1e-9,
        "viscous {vw} J against {vc} J"
    );
    println!(
        "first run: {made} condensations; the second: {} new, {} reused",
        cache.misses - made,
        cache.hits
    );
    // Its ladder's rungs may differ a little (the crack grows otherwise): most are reused.
    assert!(
        cache.hits >= made / 2 && cache.hits >= 1,
        "{} hits",
        cache.hits
    );
    // Another relaxation time scale is another bulk: nothing is reused.
    let hits = cache.hits;
    let scaled = ["material.viscoelastic.relaxation_time_scale=2"];
    simulate_cached(&scene("reduced", &scaled), &mut cache, &mut |_| {}).expect("scaled");
    assert_eq!(cache.hits, hits);
}

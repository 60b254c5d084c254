//! Acceptance tests of the seed's validation Tables 1–5 (issue: bonded-particle core).
//!
//! Each test prints the figures it checks, so `cargo test -- --nocapture` shows them.

use fracfit_specimen::validation::{axial_rows, cantilever_rows, relative_error, table5_rows};

#[test]
fn axial_compression_matches_theory_at_seed_size_and_converges_at_four_times() {
    let rows = axial_rows().expect("axial scenes solve");
    assert_eq!(rows.len(), 12);
    for r in &rows {
        let e_err = relative_error(r.e_dem, r.e_theory);
        let nu_err = (r.nu_dem - r.nu_theory).abs();
        println!(
            "{} scale {} kn {} ks {}: E {:.4} vs {:.4} ({:.2}%), ν {:.4} vs {:.4} (Δ {:.4})",
            r.arrangement,
            r.scale,
            r.kn,
            r.ks,
            r.e_dem,
            r.e_theory,
            100.0 * e_err,
            r.nu_dem,
            r.nu_theory,
            nu_err
        );
        let (e_tol, nu_tol) = if r.scale == 1 {
            (0.03, 0.02)
        } else {
            (0.01, 0.005)
        };
        assert!(e_err <= e_tol, "E error {e_err} > {e_tol} for {r:?}");
        assert!(nu_err <= nu_tol, "ν error {nu_err} > {nu_tol} for {r:?}");
    }
    // We aim to beat the seed's PFC-2D figures (up to 4.2% in E and 0.046 in ν).
    let worst_seed_size = rows
        .iter()
        .filter(|r| r.scale == 1)
        .map(|r| (r.nu_dem - r.nu_theory).abs())
        .fold(0.0, f64::max);
    assert!(worst_seed_size < 0.046);
}

#[test]
fn cantilever_converges_to_the_timoshenko_deflection() {
    let rows = cantilever_rows().expect("cantilever scenes solve");
    assert_eq!(rows.len(), 18);
    for arr in ["horizontal", "vertical"] {
        for (kn, ks) in [(5.0, 5.0), (5.0, 2.5), (5.0, 0.005)] {
            let errs: Vec<f64> = [1, 2, 4]
                .iter()
                .map(|&refine| {
                    let r = rows
                        .iter()
                        .find(|r| {
                            r.arrangement == arr
                                && r.refinement == refine
                                && r.ks == ks
                                && r.kn == kn
                        })
                        .expect("row present");
                    relative_error(r.tip_displacement_dem, r.tip_displacement_timoshenko)
                })
                .collect();
            println!("{arr} kn {kn} ks {ks}: error vs Timoshenko at d, d/2, d/4 = {errs:.4?}");
            // Each halving of the particle size reduces the error, unless the error is already
            // below 0.5%, where the section-width and clamp-position definitions of the
            // staggered lattice decide the last digits.
            for w in errs.windows(2) {
                assert!(w[1] < w[0] || w[1] < 0.005, "{arr} ks {ks}: {errs:?}");
            }
            let limit = if arr == "horizontal" { 0.03 } else { 0.10 };
            assert!(errs[2] <= limit, "{arr} ks {ks}: {:.4} > {limit}", errs[2]);
        }
    }
}

#[test]
fn table5_rows_follow_the_formulas_and_flag_the_seeds_inconsistent_rows() {
    let rows = table5_rows().expect("table 5");
    assert_eq!(rows.len(), 9);
    for r in &rows {
        // S = σ·2R·t/√3 reproduces T5's bond strengths within 0.5%.
        assert!(
            relative_error(r.bond_strength_n, r.seed_bond_strength_n) < 0.005,
            "{r:?}"
        );
        let inconsistent = r.case >= 2 && r.phase != "aggregate";
        assert_eq!(r.matches_seed, !inconsistent, "{r:?}");
    }
    // Eq. (5) gives 0.457 GN/m for the case-2 mastic where T5 has 0.52.
    let mastic2 = rows
        .iter()
        .find(|r| r.case == 2 && r.phase == "mastic")
        .expect("row");
    assert!((mastic2.kn_n_per_m / 1e9 - 0.457).abs() < 0.001);
    // The row is flagged as the seed's inconsistency: eq. (5) and T5 differ by 12 %.
    assert!(!mastic2.matches_seed, "{mastic2:?}");
    assert!(
        relative_error(mastic2.kn_n_per_m, mastic2.seed_kn_n_per_m) > 0.1,
        "{mastic2:?}"
    );
}

/// The vertical cantilever first tied ux of tip particles at two heights, which fixed the tip's
/// slope (a guided end) and made the beam 44% too stiff. The load now goes to one level only.
#[test]
fn regression_vertical_cantilever_tip_tied_at_two_heights() {
    use fracfit_dem::SpringStiffness;
    use fracfit_specimen::Arrangement;
    use fracfit_specimen::validation::run_cantilever;
    let k = SpringStiffness {
        kn_n_per_m: 5.0,
        ks_n_per_m: 5.0,
    };
    let r = run_cantilever(Arrangement::Vertical, 1, k).expect("solves");
    // 7 columns: the top level holds the 4 even columns only.
    assert_eq!(r.loaded, 4);
    assert!(
        relative_error(r.tip_displacement_dem, r.tip_displacement_timoshenko) < 0.02,
        "{r:?}"
    );
}

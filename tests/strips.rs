//! Micro ↔ macro: pulled strips peak at σt and dissipate Gf per unit crack area, in both
//! packings and both crack orientations (issue 3 acceptance).

use fracfit_specimen::Scene;
use fracfit_specimen::validation::strip::{CrackOrientation, run_strip};

fn scene(arrangement: &str, softening: &str) -> Scene {
    Scene::parse(
        "{}",
        &[
            format!("packing.arrangement={arrangement}"),
            "packing.radius_mm=1.0".into(),
            format!("material.softening={softening}"),
        ],
    )
    .expect("valid scene")
}

#[test]
fn pulled_strips_peak_at_the_strength_and_dissipate_gf_in_both_packings_and_orientations() {
    for arrangement in ["horizontal", "vertical"] {
        for orientation in [CrackOrientation::AlongLines, CrackOrientation::AcrossLines] {
            let r =
                run_strip(&scene(arrangement, "linear"), orientation, 20, 24).expect("strip runs");
            println!("{arrangement} {orientation:?}: {r:?}");
            assert!(
                // The README: within 3.1 %.
                (r.strength_ratio - 1.0).abs() < 0.031,
                "{arrangement} {orientation:?}: peak/σt = {:.4}",
                r.strength_ratio
            );
            assert!(
                // The README: within 0.8 %.
                (r.energy_ratio - 1.0).abs() < 0.008,
                "{arrangement} {orientation:?}: dissipated/Gf = {:.4}",
                r.energy_ratio
            );
            assert_eq!(r.failed_bonds, r.cohesive_bonds, "the strip separates");
            assert!(r.energy_balance_error < 0.01, "{r:?}");
        }
    }
}

//! Microstructure realisations (issue 19): a forward evaluation over N generated
//! microstructures (seeds s, s + 1, …) answers their mean curve, and at the optimum the band
//! of their spread. With N = 4 the 95 % prediction band must hold a held-out fifth
//! realisation's curve over at least 90 % of its points; the realisations run in parallel
//! and give bit-identical curves on one thread or many. Case 2 at R = 1.5 mm to CMOD 0.5 mm.
//!
//! Print the figures with `cargo test --release -p fracfit-tests --test suite realisations -- --nocapture`.

use fracfit_calib::realisations::{ForwardModel, Realisations};
use fracfit_calib::residuals::interpolate;
use fracfit_calib::{Forward, Param, SceneForward, Space};
use fracfit_specimen::Scene;
use fracfit_tests::{case2_coarse, example_scene};

fn seed_of(scene: &Scene) -> u64 {
    scene
        .microstructure
        .as_ref()
        .and_then(|m| m.generated.as_ref())
        .map(|g| g.seed)
        .expect("a generated microstructure")
}

#[test]
fn four_realisations_give_a_band_that_holds_a_fifth() {
    let scene = case2_coarse();
    let fit = Param::parse_list("strength,fracture_energy").expect("names");
    let space = Space::new(&scene, &fit, &Default::default()).expect("space");
    let u = space.unbounded(&space.specs.iter().map(|s| s.initial).collect::<Vec<_>>());
    let four = Realisations {
        forwards: (0..4)
            .map(|k| {
                let mut s = scene.clone();
                if let Some(g) = s.microstructure.as_mut().and_then(|m| m.generated.as_mut()) {
                    g.seed += k;
                }
                SceneForward::new(&s, 0.5)
            })
            .collect(),
        seeds: (0..4).map(|k| seed_of(&scene) + k).collect(),
    };
    let band = four.band_at(&space, &u).expect("four runs");
    assert_eq!(band.realisations, 4);
    // The held-out fifth draw.
    let mut fifth = scene.clone();
    if let Some(g) = fifth
        .microstructure
        .as_mut()
        .and_then(|m| m.generated.as_mut())
    {
        g.seed += 4;
    }
    let held_out = SceneForward::new(&fifth, 0.5)
        .curve(&space, &u)
        .expect("the fifth run");
    let inside = band
        .curve
        .iter()
        .filter(|p| {
            let f = interpolate(&held_out, p[0]);
            p[2] <= f && f <= p[3]
        })
        .count();
    let share = inside as f64 / band.curve.len() as f64;
    let widest = band.curve.iter().map(|p| p[3] - p[2]).fold(0.0, f64::max);
    println!(
        "band of 4 realisations (seeds {:?}, peaks {:?} N): widest {widest:.0} N; the fifth \
         inside at {inside} of {} points ({:.1} %)",
        band.seeds,
        band.peak_force_n,
        band.curve.len(),
        100.0 * share
    );
    assert!(band.curve.len() >= 50, "{} points", band.curve.len());
    assert!(widest > 0.0, "four different draws differ");
    assert!(
        share >= 0.9,
        "the fifth realisation is inside at {:.1} %",
        100.0 * share
    );
    // The fitted curve is the band's mean.
    let mean = four.curve(&space, &u).expect("mean");
    assert_eq!(mean.len(), band.curve.len());
    for (m, b) in mean.iter().zip(&band.curve) {
        assert_eq!((m[0], m[1]), (b[0], b[1]));
    }
    // Bit-identical on one thread: the runs are independent and averaged in seed order.
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool")
        .install(|| four.curves(&space, &u))
        .expect("runs on one thread");
    let many = four.curves(&space, &u).expect("runs");
    assert_eq!(one_thread, many);
}

#[test]
fn realisations_need_a_generated_microstructure_and_a_count_in_range() {
    let homogeneous = example_scene("dct_homogeneous.json", &[]);
    for (scene, n, says) in [
        (&homogeneous, 4, "generated microstructure"),
        (&case2_coarse(), 0, "1..=16"),
        (&case2_coarse(), 17, "1..=16"),
    ] {
        let e = ForwardModel::new(scene, n, &[]).expect_err("refused");
        let text = e.to_string();
        assert!(
            text.starts_with("realisations:") && text.contains(says),
            "{text}"
        );
    }
    assert!(matches!(
        ForwardModel::new(&homogeneous, 1, &[]),
        Ok(ForwardModel::One(_))
    ));
}

//! Heterogeneous microstructure: phase counts against the seed's, image import, determinism,
//! and the physics of cracks through aggregate, mastic and interface.

use std::path::PathBuf;

use fracfit_specimen::Scene;
use fracfit_specimen::microstructure::Phase;
use fracfit_specimen::post::picture::Picture;
use fracfit_specimen::simulate::{Simulation, build, simulate};
use fracfit_tests::{example, example_scene};

fn case(n: usize, set: &[&str]) -> Scene {
    example_scene(&format!("dct_heterogeneous_case{n}.json"), set)
}

fn run(scene: &Scene) -> Simulation {
    simulate(scene, &mut |_| {}).expect("simulation")
}

#[test]
fn seed_scale_generated_dct_counts_particles_and_bonds_per_phase() {
    let model = build(&case(2, &[])).expect("model");
    let counts = model.phase_counts.expect("phase counts");
    let bonds = |name: &str| {
        model
            .bond_counts
            .iter()
            .find(|(p, _)| p.name() == name)
            .map_or(0, |(_, n)| *n)
    };
    let (agg, mastic, interface) = (bonds("aggregate"), bonds("mastic"), bonds("interface"));
    println!(
        "seed-scale case 2: {} particles ({} aggregate, {} mastic, {} aggregates placed), {} bonds \
         ({agg} aggregate, {mastic} mastic, {interface} interface); seed: 38,709 balls (18,674 \
         aggregate, 20,035 mastic), 114,958 contacts (48,749 aggregate, 52,674 mastic, 13,535 \
         interface)",
        model.particles,
        counts.aggregate_particles,
        counts.mastic_particles,
        counts.aggregates,
        model.bonds
    );
    // The packing is the seed's size to 2 % (ours fits 1.3 % fewer balls in the same disk);
    // the aggregate share is the seed's 48 % ± 4.
    assert!((model.particles as f64 / 38_709.0 - 1.0).abs() < 0.02);
    assert!((model.bonds as f64 / 114_958.0 - 1.0).abs() < 0.02);
    assert_eq!(
        counts.aggregate_particles + counts.mastic_particles,
        model.particles
    );
    let share = counts.aggregate_particles as f64 / model.particles as f64;
    assert!((share - 0.48).abs() < 0.04, "aggregate share {share}");
    assert_eq!(agg + mastic + interface, model.bonds);
    assert!(interface > 5_000 && agg > 30_000 && mastic > 30_000);
}

#[test]
fn the_same_seed_gives_the_same_microstructure_and_curve_and_another_seed_another() {
    let short = [
        "packing.radius_mm=1.0",
        "loading.max_cmod_mm=0.12",
        "microstructure.generated.air_voids=0.03",
    ];
    let a = case(2, &short);
    let b = case(2, &short);
    let mut other = short.to_vec();
    other.push("microstructure.generated.seed=2");
    let c = case(2, &other);
    let (ma, mc) = (build(&a).expect("a"), build(&c).expect("c"));
    assert_eq!(ma.particle_phase, build(&b).expect("b").particle_phase);
    assert_ne!(ma.particle_phase, mc.particle_phase);
    let voids = ma.phase_counts.expect("counts").void_particles;
    assert!(voids > 0, "3 % air voids removed no particle");
    let (ra, rb) = (run(&a), run(&b));
    assert_eq!(ra.summary.curve, rb.summary.curve);
    assert!(ra.summary.curve.len() > 10);
}

/// Case 2 at R = 0.7 mm to the stop force, and beside it (on the other core) the same
/// specimen homogeneous with the mastic's strength and Gf, to CMOD 1 mm.
#[test]
fn case2_at_r_0_7_runs_to_the_stop_force_more_tortuous_than_homogeneous_with_energy_balance() {
    let scene = case(2, &["packing.radius_mm=0.7"]);
    let mut homogeneous = case(2, &["packing.radius_mm=0.7", "loading.max_cmod_mm=1.0"]);
    homogeneous.microstructure = None;
    homogeneous.material.youngs_modulus_gpa = 20.0;
    homogeneous.material.strength_mpa = 2.31;
    homogeneous.material.fracture_energy_j_m2 = 300.0;
    let (sim, homo) = std::thread::scope(|s| {
        let h = s.spawn(|| run(&homogeneous));
        let sim = run(&scene);
        (sim, h.join().expect("homogeneous run"))
    });
    let s = &sim.summary;
    println!(
        "case 2, R = 0.7 mm: peak {:.1} N at CMOD {:.4} mm, Gf (ASTM) {:.1} J/m², energy balance \
         {:.3} %, {} steps, {:.1} s; crack {:?}; homogeneous crack {:?}",
        s.peak_force_n,
        s.cmod_at_peak_mm,
        s.fracture_energy_astm_j_m2,
        100.0 * s.energy_balance_error,
        s.steps,
        s.wall_s,
        s.crack,
        homo.summary.crack
    );
    assert_eq!(s.stop_reason, "force fell below the stop force");
    assert!(s.energy_balance_error < 0.01, "{}", s.energy_balance_error);
    let interface = s.crack.failed_by_phase.get("interface").copied();
    assert!(interface.unwrap_or(0) > 0, "{:?}", s.crack.failed_by_phase);
    // The crack crossed most of the 82.5 mm ligament.
    assert!(s.crack.main_crack_extent_mm > 50.0, "{:?}", s.crack);
    assert_eq!(sim.crack_events.len(), s.failed_bonds);
    let last = sim.records.last().expect("records");
    assert!(last.dissipated_j > 0.0 && last.dissipated_j < last.external_work_j);
    let (t_het, t_hom) = (s.crack.tortuosity, homo.summary.crack.tortuosity);
    assert!(
        homo.summary.crack.main_crack_extent_mm > 20.0,
        "{:?}",
        homo.summary.crack
    );
    assert!(t_hom >= 1.0 && t_het > t_hom + 0.02, "{t_het} vs {t_hom}");
    // The picture shows the phases and the failed bonds.
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let picture = Picture {
        model: &sim.model,
        events: &sim.crack_events,
        up_to_cmod_mm: s.final_cmod_mm,
        title: "heterogeneous case 2",
    };
    let png = dir.join("heterogeneous_case2_r0.7.png");
    picture.write(&png).expect("png");
    let img = image::open(&png).expect("decode").to_rgb8();
    let red = img.pixels().filter(|p| p.0 == [220, 30, 30]).count();
    let aggregate = img.pixels().filter(|p| p.0 == [196, 178, 140]).count();
    assert!(
        red > 0 && aggregate > 1000,
        "red {red}, aggregate {aggregate}"
    );
    assert_eq!(
        picture.svg().matches("<line").count(),
        sim.crack_events.len(),
        "one crack face per failed bond"
    );
}

/// A picture of the DC(T)'s bounding box (145 × 150 mm at 0.5 mm per pixel): mastic grey, one
/// light stone of radius 15 mm at (60, 40) mm, one black void of radius 4 mm at (60, −40) mm.
fn test_picture(path: &std::path::Path, size: (u32, u32)) {
    let (w, h) = size;
    let mm_per_px = 145.0 / f64::from(w);
    let img = image::RgbImage::from_fn(w, h, |px, py| {
        let x = -35.0 + (f64::from(px) + 0.5) * mm_per_px;
        let y = 75.0 - (f64::from(py) + 0.5) * (150.0 / f64::from(h));
        if (x - 60.0).hypot(y - 40.0) < 15.0 {
            image::Rgb([230, 230, 230])
        } else if (x - 60.0).hypot(y + 40.0) < 4.0 {
            image::Rgb([0, 0, 0])
        } else {
            image::Rgb([90, 90, 90])
        }
    });
    img.save(path).expect("save");
}

fn image_scene(path: &std::path::Path) -> Scene {
    let mut scene = case(2, &["packing.radius_mm=1.0"]);
    if let Some(m) = scene.microstructure.as_mut() {
        m.generated = None;
        m.image = Some(fracfit_specimen::microstructure::ImageSpec {
            path: path.display().to_string(),
            thresholds: None,
            palette: None,
            aspect_tolerance: 0.05,
        });
    }
    scene
}

#[test]
fn image_import_gives_each_particle_the_phase_of_its_pixel() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("microstructure_shapes.png");
    test_picture(&path, (290, 300));
    let model = build(&image_scene(&path)).expect("model");
    let p = &model.assembly.particles;
    let (mut inside, mut outside) = (0, 0);
    for k in 0..model.particles {
        let (x, y) = (1e3 * p.x_m[k], 1e3 * p.y_m[k]);
        let stone = (x - 60.0).hypot(y - 40.0);
        let void = (x - 60.0).hypot(y + 40.0);
        assert!(
            void > 3.0,
            "a particle at ({x:.1}, {y:.1}) mm sits in the void"
        );
        if stone < 14.0 {
            assert_eq!(model.particle_phase[k], Phase::Aggregate, "({x}, {y})");
            inside += 1;
        } else if stone > 16.0 {
            assert_eq!(model.particle_phase[k], Phase::Mastic, "({x}, {y})");
            outside += 1;
        }
    }
    assert!(inside > 100 && outside > 1000, "{inside} {outside}");
    let counts = model.phase_counts.expect("counts");
    assert!(counts.void_particles >= 10, "{counts:?}");
}

#[test]
fn bad_images_give_errors_naming_the_problem() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let message = |path: &std::path::Path| {
        let e = build(&image_scene(path)).expect_err("bad image accepted");
        assert!(e.field_name().starts_with("microstructure.image"), "{e}");
        e.to_string()
    };
    let missing = dir.join("no_such_picture.png");
    assert!(message(&missing).contains("cannot read"));
    let garbage = dir.join("garbage.png");
    std::fs::write(&garbage, b"not a picture").expect("write");
    assert!(message(&garbage).contains("cannot read"));
    let wide = dir.join("wide.png");
    test_picture(&wide, (600, 300));
    assert!(message(&wide).contains("aspect"));
    let tiny = dir.join("tiny.png");
    test_picture(&tiny, (29, 30));
    assert!(message(&tiny).contains("coarser than the particles"));
    let black = dir.join("black.png");
    image::RgbImage::from_pixel(290, 300, image::Rgb([0, 0, 0]))
        .save(&black)
        .expect("save");
    assert!(message(&black).contains("leaves the specimen empty"));
}

#[test]
fn a_bad_phase_names_its_field() {
    let text = example("dct_heterogeneous_case2.json");
    let e = Scene::parse(
        &text,
        &["microstructure.phases.mastic.poisson_ratio=0.3".into()],
    )
    .expect_err("ν = 0.3 in plane strain accepted");
    assert!(
        e.field_name().starts_with("microstructure.phases.mastic"),
        "{e}"
    );
    let e = Scene::parse(
        &text,
        &["microstructure.image={\"path\": \"x.png\"}".into()],
    )
    .expect_err("both generated and image accepted");
    assert_eq!(e.field_name(), "microstructure", "{e}");
    let e = Scene::parse(
        &text,
        &["microstructure.generated.aggregate_area_fraction=0.95".into()],
    )
    .expect_err("95 % aggregate accepted");
    assert_eq!(
        e.field_name(),
        "microstructure.generated.aggregate_area_fraction"
    );
}

/// The full level's secant iteration converges linearly (about ten iterations a step), and
/// the step control counted more than six as struggling: its steps never grew past the first
/// (254 steps to CMOD 0.4 mm here, the largest 0.005 mm). Now a step of up to 20 iterations
/// lets the next grow; the force and curve bounds still hold it where the curve turns.
#[test]
fn regression_the_full_levels_secant_steps_stayed_at_the_first_steps_size() {
    let scene = |set: &[&str]| {
        let mut all = vec![
            "packing.radius_mm=1.5",
            "loading.max_cmod_mm=0.4",
            "solver.level=full",
        ];
        all.extend(set);
        case(2, &all)
    };
    let own = run(&scene(&[])).summary;
    let fine = run(&scene(&["solver.max_step_mm=0.002"])).summary;
    let (rms, _) = fracfit_specimen::simulate::curve_difference_pct(&fine.curve, &own.curve);
    println!(
        "full level to 0.4 mm: {} steps (fine: {}), RMS {rms:.4} % of peak",
        own.steps, fine.steps
    );
    assert!(own.steps < 160, "{} steps", own.steps);
    assert!(rms <= 0.1, "curves differ by {rms} % RMS of peak");
    assert!((own.peak_force_n / fine.peak_force_n - 1.0).abs() <= 1e-3);
}

/// With 10–20 % air voids the generated DC(T) was singular at once ("the stiffness matrix is
/// singular"): voids left chains of particles with two bonds each, a rope that bends freely
/// (n particles: 3n motions, 2n + 2 constraints). Such particles, parts hanging on one bond,
/// and parts held only across the notch are now dropped with the detached ones.
#[test]
fn regression_voids_left_floppy_chains_that_made_the_stiffness_singular() {
    for voids in ["0.1", "0.2"] {
        for seed in ["1", "2"] {
            let scene = case(
                2,
                &[
                    "packing.radius_mm=1.0",
                    &format!("microstructure.generated.air_voids={voids}"),
                    &format!("microstructure.generated.seed={seed}"),
                    "loading.max_cmod_mm=0.05",
                ],
            );
            let s = simulate(&scene, &mut |_| {})
                .unwrap_or_else(|e| panic!("voids {voids}, seed {seed}: {e}"))
                .summary;
            let phases = s.phases.expect("phase counts");
            println!(
                "voids {voids}, seed {seed}: {} detached, peak {:.1} N",
                phases.detached_particles, s.peak_force_n
            );
            assert!(phases.detached_particles > 0, "voids {voids}, seed {seed}");
            assert!(s.peak_force_n > 0.0 && s.energy_balance_error <= 0.01);
        }
    }
}

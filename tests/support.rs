//! Helpers shared by the cross-crate tests.

use fracfit_dem::{Assembly, SpringStiffness};
use fracfit_specimen::packing::bonded_assembly;
use fracfit_specimen::{Arrangement, Lattice};
use nalgebra::DMatrix;

/// A bonded block of the given arrangement, extent (diameters) and line count, d = 1 mm.
pub fn block(
    arrangement: Arrangement,
    extent: f64,
    lines: usize,
    springs: SpringStiffness,
) -> Assembly {
    let lattice = Lattice::block(arrangement, 1e-3, extent, lines);
    bonded_assembly(lattice.particles(), springs, 0.05)
}

/// Dense global stiffness matrix of an assembly.
pub fn dense_stiffness(assembly: &Assembly) -> DMatrix<f64> {
    let n = assembly.dof_count();
    let mut k = DMatrix::zeros(n, n);
    for (a, b, v) in fracfit_dem::linear::stiffness_triplets(assembly).expect("valid assembly") {
        k[(a, b)] += v;
    }
    k
}

/// The text of a bundled example (`examples/NAME`).
pub fn example(name: &str) -> String {
    let path = format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A bundled example scene with `--set` overrides.
pub fn example_scene(name: &str, set: &[&str]) -> fracfit_specimen::Scene {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    fracfit_specimen::Scene::parse(&example(name), &set).expect("scene")
}

/// Heterogeneous case 2 coarse enough for a fit in the suite: R = 1.5 mm, to CMOD 0.5 mm, a
/// 10⁻³ solver tolerance (2.5–4 s a run).
pub fn case2_coarse() -> fracfit_specimen::Scene {
    example_scene(
        "dct_heterogeneous_case2.json",
        &[
            "packing.radius_mm=1.5",
            "loading.max_cmod_mm=0.5",
            "solver.tolerance_of_strength=1e-3",
        ],
    )
}

/// Elastic CMOD compliance of a three-point-bend beam of any span, Guinea, Pastor, Planas &
/// Elices (1998, Int. J. Fract. 89, 103–116): CMOD = 6PSa/(E′BW²)·V(α, β), α = a/W, β = S/W,
/// V = 0.8 − 1.7α + 2.4α² + 0.66/(1 − α)² + (4/β)(−0.04 − 0.58α + 1.47α² − 2.04α³);
/// at β = 4 it is Tada's V₁. Returns the slope P/CMOD (N/m).
pub fn guinea_slope_n_per_m(e_prime_pa: f64, (b, w, s, a): (f64, f64, f64, f64)) -> f64 {
    let (al, be) = (a / w, s / w);
    let v = 0.8 - 1.7 * al
        + 2.4 * al * al
        + 0.66 / (1.0 - al).powi(2)
        + 4.0 / be * (-0.04 - 0.58 * al + 1.47 * al * al - 2.04 * al.powi(3));
    e_prime_pa * b * w * w / (6.0 * s * a * v)
}

/// A twin "measured" curve of `scene` with this strength (MPa) and Gf (J/m²): 2 % Gaussian
/// noise on each force (seed `seed`), steps of at most 2 µm.
pub fn noisy_twin(
    scene: &fracfit_specimen::Scene,
    strength_mpa: f64,
    gf_j_m2: f64,
    seed: u64,
) -> fracfit_calib::MeasuredCurve {
    let mut truth = scene.clone();
    truth.material.strength_mpa = strength_mpa;
    truth.material.fracture_energy_j_m2 = gf_j_m2;
    fracfit_calib::twin::twin_curve(
        &truth,
        &fracfit_calib::twin::TwinOptions {
            relative_noise: 0.02,
            seed,
            max_step_mm: 0.002,
        },
    )
    .expect("twin curve")
}

/// Asserts that a fit's identifiability report and its recovery of `truths` (key, value)
/// agree: a fit reported as identifiable lands each truth within 5 % and within three
/// profile half-widths; one that is not says so in a warning naming every key. A tight
/// interval around a wrong value fails.
pub fn report_agrees_with_recovery(r: &fracfit_calib::Calibration, truths: &[(&str, f64)]) {
    let id = r
        .identifiability
        .as_ref()
        .expect("an identifiability report");
    let profile = id
        .profile
        .as_ref()
        .expect("every fit profiles its parameters");
    for &(key, truth) in truths {
        let e = (r.parameters[key].value / truth).ln();
        println!(
            "{key}: ln(fit/truth) {e:+.4}; profile ±{:?}, interval {:?}; sandwich ±{:?}",
            profile.relative_std_error[key],
            profile.interval[key],
            r.parameters[key]
                .std_error
                .map(|s| s / r.parameters[key].value)
        );
        if id.identifiable {
            let se = profile.relative_std_error[key].expect("determined, so bounded");
            assert!(
                e.abs() <= 0.05,
                "{key} reported as determined but off by {e:.4}"
            );
            assert!(
                e.abs() <= 3.0 * se,
                "{key}: off by {e:.4}, beyond 3 × ±{se:.4}"
            );
        }
    }
    if !id.identifiable {
        assert!(
            r.warnings.iter().any(|w| w.starts_with("not identifiable")
                && truths.iter().all(|(key, _)| w.contains(key))),
            "{:?}",
            r.warnings
        );
    }
}

/// A bundled example scene with `base` then `set` overrides, unparsed errors returned.
pub fn example_with(
    name: &str,
    base: &[&str],
    set: &[String],
) -> Result<fracfit_specimen::Scene, fracfit_specimen::scene::SceneError> {
    let mut all: Vec<String> = base.iter().map(|s| s.to_string()).collect();
    all.extend(set.iter().cloned());
    fracfit_specimen::Scene::parse(&example(name), &all)
}

/// The largest energy imbalance over a run's steps (–).
pub fn worst_balance(sim: &fracfit_specimen::simulate::Simulation) -> f64 {
    sim.records
        .iter()
        .map(|r| r.energy_balance_error())
        .fold(0.0, f64::max)
}

/// Asserts `a` within `pct` of `b`'s peak everywhere and at the peak; the RMS and worst
/// differences (% of peak).
pub fn assert_curves_close(
    what: &str,
    a: &fracfit_specimen::simulate::Simulation,
    b: &fracfit_specimen::simulate::Simulation,
    pct: f64,
) -> (f64, f64) {
    let (rms, worst) =
        fracfit_specimen::simulate::curve_difference_pct(&b.summary.curve, &a.summary.curve);
    let peak = 100.0 * (a.summary.peak_force_n / b.summary.peak_force_n - 1.0);
    println!("{what}: RMS {rms:.2e} %, worst {worst:.2e} %, peak {peak:.2e} % of peak");
    assert!(
        worst <= pct && peak.abs() <= pct,
        "{what}: worst {worst} %, peak {peak} % (limit {pct} %)"
    );
    (rms, worst)
}

/// Two runs over the same CMOD steps: the largest force difference as a share of `a`'s
/// peak (–).
pub fn same_steps_difference(
    a: &fracfit_specimen::simulate::Simulation,
    b: &fracfit_specimen::simulate::Simulation,
) -> f64 {
    assert_eq!(a.records.len(), b.records.len());
    a.records
        .iter()
        .zip(&b.records)
        .map(|(f, r)| {
            assert_eq!(f.cmod_m, r.cmod_m);
            (f.force_n - r.force_n).abs() / a.summary.peak_force_n
        })
        .fold(0.0, f64::max)
}

/// Compares `value` with the snapshot `tests/snapshots/NAME.json` by `same`, or writes it
/// there when `FRACFIT_UPDATE_SNAPSHOTS=1` (after a change that is meant to move it; the diff
/// of the file then shows by how much, for the commit to say why).
pub fn snapshot(
    name: &str,
    value: &serde_json::Value,
    same: impl Fn(&serde_json::Value, &serde_json::Value) -> Result<(), String>,
) {
    let path = format!("{}/snapshots/{name}.json", env!("CARGO_MANIFEST_DIR"));
    if std::env::var("FRACFIT_UPDATE_SNAPSHOTS").is_ok_and(|v| v == "1") {
        let text = serde_json::to_string_pretty(value).expect("serialises");
        std::fs::write(&path, text + "\n").expect("snapshot written");
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{path}: {e}; write it with FRACFIT_UPDATE_SNAPSHOTS=1"));
    let stored: serde_json::Value = serde_json::from_str(&text).expect("snapshot JSON");
    if let Err(why) = same(value, &stored) {
        panic!(
            "{name} differs from {path}: {why}\n(a change meant to move it: rerun with \
             FRACFIT_UPDATE_SNAPSHOTS=1 and say why in the commit)"
        );
    }
}

//! Writes `examples/dct_synthetic_lab.tsv`: a seed-scale DC(T) simulated from stated values
//! with 2% relative Gaussian noise on force (seed 2026), in the shape a lab machine writes —
//! preamble, tab separated, decimal comma, time column, force in kN recorded negative.
//!
//! `cargo run --release -p fracfit-calib --example make_synthetic_dct`

use fracfit_calib::halton::Rng;
use fracfit_specimen::Scene;
use fracfit_specimen::simulate::simulate;

const STRENGTH_MPA: f64 = 3.10;
const FRACTURE_ENERGY_J_M2: f64 = 420.0;
const NOISE: f64 = 0.02;
const SEED: u64 = 2026;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let text = std::fs::read_to_string(format!("{root}/examples/dct_homogeneous.json"))?;
    let mut scene = Scene::parse(&text, &[])?;
    scene.material.strength_mpa = STRENGTH_MPA;
    scene.material.fracture_energy_j_m2 = FRACTURE_ENERGY_J_M2;
    scene.solver.max_step_mm = 0.005;
    let sim = simulate(&scene, &mut |_| {})?;
    let mut rng = Rng::new(SEED);
    let rate = scene.loading.cmod_rate_mm_per_s;
    let mut out = String::new();
    out.push_str("SYNTHETIC DATA - not a lab test\n");
    out.push_str(&format!(
        "Simulated by fracfit: examples/dct_homogeneous.json with strength {STRENGTH_MPA} MPa \
         and fracture energy {FRACTURE_ENERGY_J_M2} J/m2\n"
    ));
    out.push_str(&format!(
        "Gaussian noise {:.0}% of force (seed {SEED}); regenerate with: cargo run --release -p \
         fracfit-calib --example make_synthetic_dct\n",
        100.0 * NOISE
    ));
    out.push_str("Specimen\tDC(T) ASTM D7313, 150 mm, 50 mm thick, -10 C\n");
    out.push_str("Time (s)\tCMOD (mm)\tForce (kN)\n");
    for [cmod, force] in &sim.summary.curve {
        let f = force * (1.0 + NOISE * rng.normal());
        let row = format!("{:.3}\t{:.5}\t{:.5}\n", cmod / rate, cmod, -f / 1e3);
        out.push_str(&row.replace('.', ","));
    }
    let path = format!("{root}/examples/dct_synthetic_lab.tsv");
    std::fs::write(&path, out)?;
    println!(
        "wrote {path}: {} points, peak {:.1} N",
        sim.summary.curve.len(),
        sim.summary.peak_force_n
    );
    Ok(())
}

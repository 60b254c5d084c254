//! Writes `examples/dct_lab_export.tsv`: the seed-scale DC(T) simulated from stated values
//! (E 20 GPa, 3.3 MPa, 400 J/m², a bilinear law with its kink at 0.3 of the opening and 0.35
//! of the strength), written as a test machine exports it by `twin::lab_record`: a 5 s
//! pre-load hold at 0.1 kN, a seating toe of 0.015 mm, a ±5 N ripple, force in kN recorded
//! negative, time, actuator and temperature (−16 °C) columns, 20 Hz.
//!
//! `cargo run --release -p fracfit-calib --example make_lab_export`

use fracfit_calib::twin::{LabRecord, lab_record};
use fracfit_specimen::Scene;
use fracfit_specimen::simulate::simulate;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let text = std::fs::read_to_string(format!("{root}/examples/dct_homogeneous.json"))?;
    let set: Vec<String> = [
        "material.youngs_modulus_gpa=20",
        "material.strength_mpa=3.3",
        "material.fracture_energy_j_m2=400",
        "material.softening=\"bilinear\"",
        "material.softening_kink.opening_ratio=0.3",
        "material.softening_kink.force_ratio=0.35",
        "loading.stop_force_n=50",
        "solver.max_step_mm=0.005",
    ]
    .map(String::from)
    .to_vec();
    let scene = Scene::parse(&text, &set)?;
    let sim = simulate(&scene, &mut |_| {})?;
    let record = LabRecord {
        sample_hz: 20.0,
        ..LabRecord::default()
    };
    let path = format!("{root}/examples/dct_lab_export.tsv");
    std::fs::write(&path, lab_record(&sim.summary.curve, &record))?;
    println!(
        "wrote {path}: peak {:.1} N, last CMOD {:.3} mm ({})",
        sim.summary.peak_force_n,
        sim.summary.curve.last().map_or(0.0, |p| p[0]),
        sim.summary.solver
    );
    Ok(())
}

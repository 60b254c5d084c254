//! Records as a DC(T) machine exports them (issue 37): a pre-load hold, a seating toe, a
//! ±5 N ripple, force in kN recorded negative, time and temperature columns, 10⁴–10⁵ rows.
//! The truth is a simulated curve written by `fracfit_calib::twin::lab_record`.

use fracfit_calib::curve::{D7313_END_FORCE_N, MAX_KEPT_POINTS, MeasuredCurve, ReadOptions};
use fracfit_calib::twin::{LabRecord, lab_record};
use fracfit_specimen::simulate::simulate;

use fracfit_tests::example_scene;

/// The truth: the bundled DC(T) at R = 1.0 mm with a bilinear law, run past 0.1 kN.
pub fn truth_curve(e_gpa: f64, bilinear: bool) -> Vec<[f64; 2]> {
    let youngs = format!("material.youngs_modulus_gpa={e_gpa}");
    let softening = if bilinear {
        "material.softening=\"bilinear\""
    } else {
        "material.softening=\"linear\""
    };
    let set = [
        "packing.radius_mm=1.0",
        youngs.as_str(),
        "material.strength_mpa=3.3",
        "material.fracture_energy_j_m2=400",
        softening,
        "material.softening_kink.opening_ratio=0.3",
        "material.softening_kink.force_ratio=0.35",
        "loading.stop_force_n=50",
        "solver.max_step_mm=0.005",
    ];
    let scene = example_scene("dct_homogeneous.json", &set);
    simulate(&scene, &mut |_| {})
        .expect("truth run")
        .summary
        .curve
}

fn peak(points: &[[f64; 2]]) -> [f64; 2] {
    points
        .iter()
        .copied()
        .max_by(|a, b| a[1].total_cmp(&b[1]))
        .expect("points")
}

#[test]
fn a_machine_export_with_hold_toe_and_ripple_reads_as_its_curve() {
    let truth = truth_curve(20.0, true);
    let options = LabRecord::default();
    let text = lab_record(&truth, &options);
    let curve = MeasuredCurve::read(&text, &ReadOptions::default()).expect("record reads");
    let s = &curve.source;
    println!("{:?}", s);
    assert!(s.sign_flipped, "force recorded negative");
    assert_eq!(s.time_column.as_deref(), Some("Time (s)"));
    assert_eq!(s.temperature_column.as_deref(), Some("Temperature (°C)"));
    let t = s.temperature_c.expect("temperature");
    assert!((t - options.temperature_c).abs() < 0.1, "{t} °C");
    assert_eq!(s.preamble.len(), 5);
    assert_eq!(s.specimen, Some(fracfit_calib::curve::SpecimenKind::Dct));
    assert!(s.preamble[0].contains("D7313"));
    let hold_rows = (options.hold_s * options.sample_hz) as usize;
    assert!(
        s.hold_rows >= hold_rows && s.hold_rows <= hold_rows + 5,
        "hold of {} rows, written {hold_rows}",
        s.hold_rows
    );
    assert!(s.toe_points_removed > 0, "the toe is compensated");
    assert!(
        (s.cmod_shift_mm + options.toe_mm).abs() < 0.05 * options.toe_mm,
        "shift {} mm for a toe of {} mm",
        s.cmod_shift_mm,
        options.toe_mm
    );
    // The ripple filter does not move the peak by more than 0.2 %.
    let [cp, fp] = peak(&truth);
    let got = curve.summary();
    let dp = (got.peak_force_n - fp) / fp;
    assert!(
        dp.abs() <= 0.002,
        "peak {} N against {fp} N",
        got.peak_force_n
    );
    assert!(
        (got.cmod_at_peak_mm - cp).abs() <= 0.02 * cp,
        "CMOD at peak {} mm against {cp} mm",
        got.cmod_at_peak_mm
    );
    // Every kept point lies on the truth: the filter and the toe compensation leave the
    // curve where it was, to the ripple's size.
    let worst = curve
        .points()
        .iter()
        .map(|&[c, f]| (f - fracfit_calib::residuals::interpolate(&truth, c)).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 0.01 * fp, "worst point off by {worst} N");
}

#[test]
fn a_record_of_a_hundred_thousand_rows_is_thinned_not_truncated() {
    let truth = truth_curve(20.0, true);
    let options = LabRecord {
        sample_hz: 600.0,
        ..LabRecord::default()
    };
    let text = lab_record(&truth, &options);
    let rows = text.lines().count();
    assert!(rows >= 100_000, "{rows} rows");
    let curve = MeasuredCurve::read(&text, &ReadOptions::default()).expect("record reads");
    assert!(
        curve.cmod_mm.len() <= MAX_KEPT_POINTS + 2,
        "{}",
        curve.cmod_mm.len()
    );
    let s = curve.summary();
    let last = truth.last().expect("points")[0];
    assert!(
        (s.final_cmod_mm - last).abs() < 0.01 * last,
        "{} mm",
        s.final_cmod_mm
    );
    let [_, fp] = peak(&truth);
    assert!(
        (s.peak_force_n - fp).abs() <= 0.002 * fp,
        "{} N",
        s.peak_force_n
    );
    assert!(
        curve.source.filter_rows > 10,
        "{}",
        curve.source.filter_rows
    );
    assert!(s.final_force_n < D7313_END_FORCE_N);
}

/// The truth's values, by result key.
const TRUTH: [(&str, f64); 5] = [
    ("youngs_modulus_gpa", 20.0),
    ("strength_mpa", 3.3),
    ("fracture_energy_j_m2", 400.0),
    ("softening_kink_opening_ratio", 0.3),
    ("softening_kink_force_ratio", 0.35),
];

/// `fit: auto` on a machine export of the truth, from the bundled scene's values at R = 1.0.
fn auto_fit(bilinear: bool) -> fracfit_calib::Calibration {
    use fracfit_calib::select::AutoFit;
    use fracfit_calib::{Control, SolverConfig};
    let truth = truth_curve(20.0, bilinear);
    let text = lab_record(&truth, &LabRecord::default());
    let measured = [MeasuredCurve::read(&text, &ReadOptions::default()).expect("record")];
    let scene = example_scene("dct_homogeneous.json", &["packing.radius_mm=1.0"]);
    let config = SolverConfig::default();
    let control = Control::new(config.max_evaluations, None);
    let (mut result, model) = AutoFit {
        scene: &scene,
        scene_name: "dct_homogeneous.json",
        realisations: 1,
        measured: &measured,
        config,
    }
    .run(
        &control,
        std::sync::Arc::new(|_: &fracfit_calib::Progress| {}),
    )
    .expect("auto fit");
    result.add_run(&measured[0], model.last_run());
    let s = result.selection.as_ref().expect("selection");
    for c in &s.candidates {
        println!(
            "{}: k {} RMS {:.3} % BIC {:.1} Δ {:.1} runs {} {:?}",
            c.law,
            c.free_parameters,
            c.rms_error_pct_of_peak,
            c.criterion,
            c.delta,
            c.evaluations,
            c.parameters
        );
    }
    println!("{:?}", result.modulus);
    result
}

#[test]
fn fit_auto_picks_the_bilinear_law_of_a_bilinear_export_and_recovers_all_five() {
    let r = auto_fit(true);
    let s = r.selection.as_ref().expect("selection");
    assert_eq!(s.chosen, "bilinear");
    let m = r.modulus.as_ref().expect("modulus");
    assert!(m.fitted, "the record determines E");
    assert!(
        (m.start_gpa - 20.0).abs() <= 0.05 * 20.0,
        "E from the slope {} GPa",
        m.start_gpa
    );
    for (key, want) in TRUTH {
        let got = r.parameters[key].value;
        assert!(
            (got - want).abs() <= 0.02 * want,
            "{key}: {got} against {want}"
        );
    }
    let run = r.run.as_ref().expect("run");
    assert_eq!(run.condensations, 1, "E free: condensed once");
    // The standard's figures of the data and of the fit.
    let st = r.standard.as_ref().expect("ASTM D7313 figures");
    let t = st.temperature_c.expect("temperature");
    assert!((t + 16.0).abs() < 0.1, "{t} °C");
    let dg = st.fitted.fracture_energy_j_m2 / st.measured.fracture_energy_j_m2 - 1.0;
    assert!(
        dg.abs() <= 0.02,
        "Gf of the fit against the data's: {:+.2} %",
        100.0 * dg
    );
}

#[test]
fn fit_auto_picks_the_linear_law_of_a_linear_export() {
    let r = auto_fit(false);
    let s = r.selection.as_ref().expect("selection");
    assert_eq!(
        s.chosen, "linear",
        "the criterion does not reward the kink's two parameters"
    );
    for (key, want) in &TRUTH[..3] {
        let got = r.parameters[*key].value;
        assert!(
            (got - want).abs() <= 0.02 * want,
            "{key}: {got} against {want}"
        );
    }
}

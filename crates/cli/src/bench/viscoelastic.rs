//! The viscoelastic bulk's group of `fracfit bench`: `examples/dct_viscoelastic.json` on the
//! full and reduced levels at their own steps, against its elastic twin (the same scene with
//! the bulk elastic at the glassy modulus) in the same run; and the seed's case 2 microfabric
//! on its ligament with the same series in its mastic and interface (the aggregate elastic)
//! on the reduced level, against its elastic twin.

use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{CondensationCache, Summary, simulate_cached};

use super::{Group, Row, Steps, run_scene};

/// The published Prony series at −10 °C.
const VISCOELASTIC: &str = include_str!("../../../../examples/dct_viscoelastic.json");

/// The scene without its `material.viscoelastic`: the bonds elastic at the scene's modulus.
fn elastic_twin() -> anyhow::Result<String> {
    let mut scene: serde_json::Value = serde_json::from_str(VISCOELASTIC)?;
    if let Some(material) = scene
        .get_mut("material")
        .and_then(serde_json::Value::as_object_mut)
    {
        material.remove("viscoelastic");
    }
    Ok(serde_json::to_string(&scene)?)
}

/// The seed's case 2 microfabric.
const CASE2: &str = include_str!("../../../../examples/dct_heterogeneous_case2.json");

/// Case 2 on its ligament at −10 °C with its mastic and interface at the series' glassy
/// modulus, relaxing by the series if `relaxing`.
fn phased(relaxing: bool) -> anyhow::Result<Vec<String>> {
    let series = serde_json::from_str::<serde_json::Value>(VISCOELASTIC)?
        .pointer("/material/viscoelastic")
        .cloned()
        .ok_or_else(|| anyhow::anyhow!("the example has no material.viscoelastic"))?;
    let glassy = Scene::parse(VISCOELASTIC, &[])?.material.youngs_modulus_gpa;
    let mut set = vec![
        "fracture_region=ligament".to_string(),
        "loading.temperature_c=-10".to_string(),
    ];
    for phase in ["mastic", "interface"] {
        set.push(format!(
            "microstructure.phases.{phase}.youngs_modulus_gpa={glassy}"
        ));
        if relaxing {
            set.push(format!(
                "microstructure.phases.{phase}.viscoelastic={series}"
            ));
        }
    }
    Ok(set)
}

/// A calibration's second run on the reduced level: the scene at `r` mm with its strength
/// 5 % up, after a run at the scene's own, whose condensations it reuses.
fn next_calibration_run(r: f64) -> anyhow::Result<Summary> {
    let scene = |strength: &[String]| -> anyhow::Result<Scene> {
        let mut set = vec![
            format!("packing.radius_mm={r}"),
            "solver.level=reduced".to_string(),
        ];
        set.extend_from_slice(strength);
        Ok(Scene::parse(VISCOELASTIC, &set)?)
    };
    let first = scene(&[])?;
    let stronger = format!(
        "material.strength_mpa={}",
        1.05 * first.material.strength_mpa
    );
    eprintln!("bench: R = {r} mm, reduced level, a calibration's first and next run …");
    let mut cache = CondensationCache::default();
    simulate_cached(&first, &mut cache, &mut |_| {})?;
    Ok(simulate_cached(&scene(&[stronger])?, &mut cache, &mut |_| {})?.summary)
}

/// The viscoelastic runs (the full level the reference), a calibration's next run on the
/// reduced level, and the elastic twin's, at `r` mm.
pub(super) fn groups(r: f64) -> anyhow::Result<[Group; 5]> {
    let elastic = elastic_twin()?;
    let run = |text: &str, level: &str| run_scene(text, r, level, Steps::Scene, &[]);
    let phased_run = |relaxing: bool, name: &str| -> anyhow::Result<Group> {
        let summary = run_scene(CASE2, r, "reduced", Steps::Scene, &phased(relaxing)?)?;
        Ok(Group {
            radius_mm: r,
            levels: vec![(name.to_string(), summary)],
            reference: name.to_string(),
            up_to_mm: f64::INFINITY,
        })
    };
    Ok([
        phased_run(true, PHASED_REDUCED)?,
        phased_run(false, PHASED_ELASTIC)?,
        Group {
            radius_mm: r,
            levels: vec![
                (VISCOUS_FULL.to_string(), run(VISCOELASTIC, "full")?),
                (VISCOUS_REDUCED.to_string(), run(VISCOELASTIC, "reduced")?),
            ],
            reference: VISCOUS_FULL.to_string(),
            up_to_mm: f64::INFINITY,
        },
        // Another strength: its own reference.
        Group {
            radius_mm: r,
            levels: vec![(VISCOUS_NEXT.to_string(), next_calibration_run(r)?)],
            reference: VISCOUS_NEXT.to_string(),
            up_to_mm: f64::INFINITY,
        },
        Group {
            radius_mm: r,
            levels: vec![
                (ELASTIC_FULL.to_string(), run(&elastic, "full")?),
                (ELASTIC_REDUCED.to_string(), run(&elastic, "reduced")?),
            ],
            reference: ELASTIC_FULL.to_string(),
            up_to_mm: f64::INFINITY,
        },
    ])
}

const VISCOUS_FULL: &str = "viscoelastic full, own steps";
const VISCOUS_REDUCED: &str = "viscoelastic reduced, own steps";
const VISCOUS_NEXT: &str = "viscoelastic reduced, a calibration's next run (σt + 5 %)";
const ELASTIC_FULL: &str = "viscoelastic's elastic twin, full, own steps";
const ELASTIC_REDUCED: &str = "viscoelastic's elastic twin, reduced, own steps";
const PHASED_REDUCED: &str = "case 2 ligament, mastic and interface viscoelastic, reduced";
const PHASED_ELASTIC: &str = "case 2 ligament, all elastic (its twin), reduced";

/// Each viscoelastic run's time (setup included) against its elastic twin's, and the
/// reduced against the full, per radius.
pub(super) fn print_ratios(rows: &[Row]) {
    let mut radii: Vec<f64> = rows.iter().map(|r| r.radius_mm).collect();
    radii.dedup();
    for r in radii {
        let time = |level: &str| {
            rows.iter()
                .find(|row| row.radius_mm == r && row.level == level)
                .map(|row| row.solve_s + row.setup_s)
        };
        for (viscous, elastic) in [
            (VISCOUS_FULL, ELASTIC_FULL),
            (VISCOUS_REDUCED, ELASTIC_REDUCED),
            (VISCOUS_NEXT, ELASTIC_REDUCED),
            (PHASED_REDUCED, PHASED_ELASTIC),
        ] {
            if let (Some(v), Some(e)) = (time(viscous), time(elastic)) {
                println!(
                    "R = {r} mm: {viscous} takes {v:.2} s, {:.1}× its elastic twin's {e:.2} s",
                    v / e.max(1e-9)
                );
            }
        }
        if let (Some(full), Some(reduced)) = (time(VISCOUS_FULL), time(VISCOUS_REDUCED)) {
            println!(
                "R = {r} mm: the viscoelastic reduced run is {:.1}× faster than the full one",
                full / reduced.max(1e-9)
            );
        }
    }
}

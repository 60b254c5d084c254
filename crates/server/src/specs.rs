//! Job requests: what a calibration or a simulation asks for, validated at submission so a
//! bad request is a 422 naming the field and never a failed job.

use std::collections::BTreeMap;

use fracfit_calib::defaults;
use fracfit_calib::select::plan_fit;
use fracfit_calib::{FitOptions, Param, ParamOverride, SolverConfig, Space};
use fracfit_specimen::Scene;
use serde::{Deserialize, Serialize};

use crate::problem::Problem;

/// Bundled scenes a request may name instead of sending one.
pub const EXAMPLES: [(&str, &str); 7] = [
    (
        "dct_homogeneous",
        include_str!("../../../examples/dct_homogeneous.json"),
    ),
    (
        "seb_gregoire2013",
        include_str!("../../../examples/seb_gregoire2013.json"),
    ),
    (
        "seb_asphalt",
        include_str!("../../../examples/seb_asphalt.json"),
    ),
    (
        "dct_heterogeneous_case1",
        include_str!("../../../examples/dct_heterogeneous_case1.json"),
    ),
    (
        "dct_heterogeneous_case2",
        include_str!("../../../examples/dct_heterogeneous_case2.json"),
    ),
    (
        "dct_heterogeneous_case3",
        include_str!("../../../examples/dct_heterogeneous_case3.json"),
    ),
    (
        "dct_viscoelastic",
        include_str!("../../../examples/dct_viscoelastic.json"),
    ),
];

/// A scene inline or by example name.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum SceneRef {
    /// An example's name.
    Example(String),
    /// A scene object.
    Inline(serde_json::Value),
}

impl SceneRef {
    /// The scene JSON text.
    fn text(&self) -> Result<String, Problem> {
        match self {
            Self::Example(name) => EXAMPLES
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, t)| t.to_string())
                .ok_or_else(|| {
                    Problem::field(
                        "scene",
                        format!(
                            "no example '{name}' (examples: {})",
                            EXAMPLES.map(|e| e.0).join(", ")
                        ),
                    )
                }),
            Self::Inline(v) => Ok(v.to_string()),
        }
    }

    /// The scene as it will run, before overrides: an example's name replaced by the
    /// example's JSON (the store keeps this, so the history says what ran after an upgrade
    /// changed the bundled examples).
    pub fn pinned(&self) -> Result<serde_json::Value, Problem> {
        match self {
            Self::Example(_) => serde_json::from_str(&self.text()?).map_err(Problem::internal),
            Self::Inline(v) => Ok(v.clone()),
        }
    }

    /// The parsed scene with overrides, within a particle budget.
    pub fn resolve(&self, set: &[String], max_particles: f64) -> Result<Scene, Problem> {
        let scene = Scene::parse(&self.text()?, set)?;
        if scene
            .microstructure
            .as_ref()
            .is_some_and(|m| m.image.is_some())
        {
            // The service does not open files named by a client on its own disk.
            return Err(Problem::field(
                "scene.microstructure.image.path",
                "this service does not read pictures from its disk; use a generated \
                 microstructure (`microstructure.generated`) or run `fracfit simulate` locally",
            ));
        }
        let estimate = estimated_particles(&scene);
        if estimate > max_particles {
            return Err(Problem::field(
                "scene.packing.radius_mm",
                format!(
                    "about {estimate:.0} particles at R = {} mm; this server takes at most {max_particles:.0}",
                    scene.packing.radius_mm
                ),
            ));
        }
        Ok(scene)
    }
}

/// Particles of a triangular packing filling the specimen's outline: area / (2√3 R²).
fn estimated_particles(scene: &Scene) -> f64 {
    use fracfit_specimen::scene::SpecimenSpec;
    let area_mm2 = match &scene.specimen {
        SpecimenSpec::Dct(g) => std::f64::consts::PI * g.diameter_mm * g.diameter_mm / 4.0,
        SpecimenSpec::Seb(g) => g.length_mm * g.depth_mm,
    };
    let r = scene.packing.radius_mm;
    area_mm2 / (2.0 * 3f64.sqrt() * r * r)
}

/// A calibration request (`POST /v1/calibrations`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CalibrationRequest {
    /// The measured curve (or give `experiment_ids`).
    #[serde(default)]
    pub experiment_id: Option<i64>,
    /// Replicate specimens' curves, fitted jointly and each alone (or give `experiment_id`).
    #[serde(default)]
    pub experiment_ids: Vec<i64>,
    /// The scene: an object, or an example's name.
    pub scene: SceneRef,
    /// Scene overrides (`dotted.path=value`).
    #[serde(default)]
    pub set: Vec<String>,
    /// Parameters to fit.
    #[serde(default = "default_fit")]
    pub fit: Vec<String>,
    /// The optimiser: `lm` or `nelder_mead`.
    #[serde(default = "default_optimizer")]
    pub optimizer: String,
    /// The deprecated name of `optimizer` (the scene's `solver` is the DEM's): read, and the
    /// result warns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<String>,
    /// Most forward runs.
    #[serde(default = "default_max_evals")]
    pub max_evals: usize,
    /// Starts.
    #[serde(default = "default_starts")]
    pub starts: usize,
    /// Seed of the start design.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Microstructure realisations per forward run (a generated microstructure only).
    #[serde(default = "default_realisations")]
    pub realisations: usize,
    /// Wall-time budget (s).
    #[serde(default)]
    pub time_budget_s: Option<f64>,
    /// Compared points.
    #[serde(default = "default_points")]
    pub points: usize,
    /// Peak-force residual weight.
    #[serde(default)]
    pub peak_weight: f64,
    /// Gf residual weight.
    #[serde(default)]
    pub gf_weight: f64,
    /// Bounds and initial guesses by parameter key.
    #[serde(default)]
    pub bounds: BTreeMap<String, ParamOverride>,
    /// Further specimens of the same material (an SE(B) beside the DC(T), another geometry),
    /// each with its own scene and curves; the fitted parameters are shared by all.
    #[serde(default)]
    pub other_specimens: Vec<OtherSpecimen>,
    /// With other specimens: parameters (of `fit`) free in each scene, one value per scene
    /// (`strength_mpa@0` the request's own scene, `@1` the first other specimen's, …).
    #[serde(default)]
    pub per_scene: Vec<String>,
    /// The example `scene` named before the worker replaced it by the scene pinned at
    /// submission (results still call it by that name).
    #[serde(skip)]
    pub scene_name: Option<String>,
}

/// A further specimen of a calibration's material: its scene and its measured curves.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OtherSpecimen {
    /// The scene: an object, or an example's name (stored as the example's JSON).
    pub scene: SceneRef,
    /// Its own overrides, after the request's `set`.
    #[serde(default)]
    pub set: Vec<String>,
    /// Its measured curves.
    pub experiment_ids: Vec<i64>,
    /// What results call it: the example's name, or `other_specimens[k]`.
    #[serde(default)]
    pub name: Option<String>,
}

// The defaults are the library's (`fracfit_calib::defaults`), one definition.
fn default_fit() -> Vec<String> {
    defaults::FIT.split(',').map(str::to_string).collect()
}
fn default_optimizer() -> String {
    defaults::OPTIMIZER.into()
}
fn default_max_evals() -> usize {
    defaults::MAX_EVALUATIONS
}
fn default_starts() -> usize {
    defaults::STARTS
}
fn default_seed() -> u64 {
    defaults::SEED
}
fn default_realisations() -> usize {
    defaults::REALISATIONS
}
fn default_points() -> usize {
    defaults::POINTS
}

/// What a validated calibration request turns into.
#[derive(Debug, Clone)]
pub struct CalibrationPlan {
    /// Every scene with its name: the request's own first (its values are the initial
    /// guess), then the other specimens'.
    pub scenes: Vec<(String, Scene)>,
    /// For each measured curve (in [`CalibrationRequest::experiments`]' order), its scene.
    pub curve_scenes: Vec<usize>,
    /// The parameter space.
    pub space: Space,
    /// Solver configuration.
    pub config: SolverConfig,
    /// `fit: [auto]` where candidate laws apply: the worker runs them.
    pub auto: bool,
    /// Warnings for the result: why `auto` fell back to strength and fracture energy, if it
    /// did; deprecated fields the request used.
    pub notes: Vec<String>,
}

/// Most replicate curves in one calibration: each adds its own fit.
pub const MAX_REPLICATES: usize = 16;

impl CalibrationRequest {
    /// The measured curves: `experiment_id`, or every one of `experiment_ids` (exactly one of
    /// the two), then each other specimen's; each id once, with the field that names it.
    pub fn experiments(&self) -> Result<Vec<(String, i64)>, Problem> {
        let mut out = self.own_experiments()?;
        for (k, other) in self.other_specimens.iter().enumerate() {
            if other.experiment_ids.is_empty() {
                return Err(Problem::field(
                    format!("other_specimens[{k}].experiment_ids"),
                    "names no curve: every specimen needs at least one",
                ));
            }
            for (j, &id) in other.experiment_ids.iter().enumerate() {
                let field = format!("other_specimens[{k}].experiment_ids[{j}]");
                if out.iter().any(|(_, seen)| *seen == id) {
                    return Err(Problem::field(
                        field,
                        format!("experiment {id} is listed twice"),
                    ));
                }
                out.push((field, id));
            }
        }
        if out.len() > MAX_REPLICATES {
            return Err(Problem::field(
                "other_specimens",
                format!("at most {MAX_REPLICATES} curves in all, got {}", out.len()),
            ));
        }
        Ok(out)
    }

    /// Which scene measured each curve of [`Self::experiments`]: 0 for the request's own,
    /// k + 1 for `other_specimens[k]`'s.
    pub fn curve_scenes(&self) -> Result<Vec<usize>, Problem> {
        let own = self.own_experiments()?.len();
        let mut out = vec![0; own];
        for (k, other) in self.other_specimens.iter().enumerate() {
            out.extend(std::iter::repeat_n(k + 1, other.experiment_ids.len()));
        }
        Ok(out)
    }

    /// Runs `scene` (the one pinned at submission) and keeps the example's name it replaces.
    pub fn pin_scene(&mut self, scene: SceneRef) {
        if let SceneRef::Example(name) = &self.scene {
            self.scene_name = Some(name.clone());
        }
        self.scene = scene;
    }

    /// The scenes' names in results: the example's name, else the field.
    fn scene_names(&self) -> Vec<String> {
        let own = match (&self.scene_name, &self.scene) {
            (Some(name), _) | (None, SceneRef::Example(name)) => name.clone(),
            (None, SceneRef::Inline(_)) => "scene".into(),
        };
        let others = self.other_specimens.iter().enumerate().map(|(k, o)| {
            o.name.clone().unwrap_or_else(|| match &o.scene {
                SceneRef::Example(name) => name.clone(),
                SceneRef::Inline(_) => format!("other_specimens[{k}]"),
            })
        });
        std::iter::once(own).chain(others).collect()
    }

    /// Each other specimen's scene stored as it will run (an example's name replaced by its
    /// JSON, the name kept in `name`), so the stored request says what ran.
    pub fn pin_other_specimens(&mut self) -> Result<(), Problem> {
        let names = self.scene_names();
        for (other, name) in self
            .other_specimens
            .iter_mut()
            .zip(names.into_iter().skip(1))
        {
            other.scene = SceneRef::Inline(other.scene.pinned()?);
            other.name = Some(name);
        }
        Ok(())
    }

    /// The request's own curves: `experiment_id` or `experiment_ids`.
    fn own_experiments(&self) -> Result<Vec<(String, i64)>, Problem> {
        match (self.experiment_id, self.experiment_ids.is_empty()) {
            (Some(id), true) => Ok(vec![("experiment_id".into(), id)]),
            (Some(_), false) => Err(Problem::field(
                "experiment_ids",
                "give experiment_id (one curve) or experiment_ids (replicates), not both",
            )),
            (None, true) => Err(Problem::field(
                "experiment_id",
                "is required (or experiment_ids for replicates)",
            )),
            (None, false) => {
                if self.experiment_ids.len() > MAX_REPLICATES {
                    return Err(Problem::field(
                        "experiment_ids",
                        format!(
                            "at most {MAX_REPLICATES} curves, got {}",
                            self.experiment_ids.len()
                        ),
                    ));
                }
                let mut out = Vec::with_capacity(self.experiment_ids.len());
                for (k, &id) in self.experiment_ids.iter().enumerate() {
                    if self.experiment_ids[..k].contains(&id) {
                        return Err(Problem::field(
                            format!("experiment_ids[{k}]"),
                            format!("experiment {id} is listed twice"),
                        ));
                    }
                    out.push((format!("experiment_ids[{k}]"), id));
                }
                Ok(out)
            }
        }
    }

    /// Validates everything but the experiments' existence.
    pub fn plan(&self, max_particles: f64) -> Result<CalibrationPlan, Problem> {
        self.experiments()?;
        let scene = self.scene.resolve(&self.set, max_particles)?;
        let fit = plan_fit(&self.fit.join(","), &scene, 1 + self.other_specimens.len())?;
        let shared = Space::new(&scene, &fit.params, &self.bounds)?;
        fracfit_calib::realisations::check(&scene, self.realisations)?;
        let names = self.scene_names();
        let mut scenes = vec![(names[0].clone(), scene)];
        for (k, (other, name)) in self.other_specimens.iter().zip(&names[1..]).enumerate() {
            let field = format!("other_specimens[{k}].scene");
            let set: Vec<String> = self.set.iter().chain(&other.set).cloned().collect();
            let s = other
                .scene
                .resolve(&set, max_particles)
                .map_err(|p| p.under(&format!("other_specimens[{k}]")))?;
            shared.admits(&s, &field)?;
            fracfit_calib::realisations::check(&s, self.realisations)
                .map_err(|e| Problem::field(&field, e.to_string()))?;
            scenes.push((name.clone(), s));
        }
        let config = FitOptions {
            optimizer: self.optimizer()?,
            max_evals: self.max_evals,
            starts: self.starts,
            seed: self.seed,
            time_budget_s: self.time_budget_s,
            points: self.points,
            peak_weight: self.peak_weight,
            gf_weight: self.gf_weight,
        }
        .config()?;
        let own = match self.per_scene.is_empty() {
            true => Vec::new(),
            false => Param::parse_field(&self.per_scene.join(","), "per_scene")?,
        };
        let refs: Vec<&Scene> = scenes.iter().map(|(_, s)| s).collect();
        let space = shared.per_scene(&own, &refs, &self.bounds)?;
        let notes = fit
            .note
            .into_iter()
            .chain(self.deprecations())
            .chain(scenes.iter().flat_map(|(_, s)| s.deprecations.clone()))
            .collect();
        Ok(CalibrationPlan {
            scenes,
            curve_scenes: self.curve_scenes()?,
            space,
            config,
            auto: fit.auto,
            notes,
        })
    }

    /// The optimiser asked for: `optimizer`, or the deprecated `solver` where only it is
    /// given; both and different is an error naming `solver`.
    fn optimizer(&self) -> Result<&str, Problem> {
        match self.solver.as_deref() {
            None => Ok(&self.optimizer),
            Some(s) if self.optimizer == defaults::OPTIMIZER || self.optimizer == s => {
                fracfit_calib::Method::parse(s).map(|_| s).map_err(|_| {
                    Problem::field(
                        "solver",
                        format!("unknown optimizer {s:?} (use lm or nelder_mead)"),
                    )
                })
            }
            Some(s) => Err(Problem::field(
                "solver",
                format!(
                    "is the deprecated name of optimizer, and says {s:?} where optimizer says {:?}",
                    self.optimizer
                ),
            )),
        }
    }

    /// Warnings for deprecated fields.
    fn deprecations(&self) -> Option<String> {
        self.solver.as_ref().map(|_| {
            "the request field `solver` is deprecated: name the optimiser `optimizer`".into()
        })
    }
}

/// A simulation request (`POST /v1/simulations`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimulationRequest {
    /// The scene: an object, or an example's name.
    pub scene: SceneRef,
    /// Scene overrides.
    #[serde(default)]
    pub set: Vec<String>,
}

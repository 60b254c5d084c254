//! The forward model a calibration calls: a scene with some material values replaced.

use std::sync::Mutex;

use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{CondensationCache, simulate_cached};

use crate::curve::MeasuredCurve;
use crate::params::Space;

/// Fewest steps a forward run takes over the measured CMOD range.
pub const STEPS_OVER_RANGE: f64 = 100.0;

/// The stop force of a forward run (N): far below any measured force, so the run goes on
/// to the record's last CMOD and every measured point has a simulated one (a scene's own
/// 100 N ended the run at 2.6 mm where a record ran on to 3.25 mm).
pub const FORWARD_STOP_FORCE_N: f64 = 1e-3;

/// Something that turns an unbounded parameter point into a force–CMOD curve.
pub trait Forward: Send + Sync {
    /// The simulated curve `[[cmod_mm, force_n], …]`, or why the run failed.
    fn curve(&self, space: &Space, u: &[f64]) -> Result<Vec<[f64; 2]>, String>;

    /// The spread of the curves behind [`Forward::curve`] at `u`, for a model that averages
    /// several (microstructure realisations); `None` for one that does not.
    fn band(&self, _space: &Space, _u: &[f64]) -> Option<Result<Band, String>> {
        None
    }

    /// The simulated curves at `u`, one per scene of the model (one for a model of one scene,
    /// several for specimens of one material, `crate::joint`).
    fn curves(&self, space: &Space, u: &[f64]) -> Result<Vec<Vec<[f64; 2]>>, String> {
        self.curve(space, u).map(|c| vec![c])
    }

    /// Which of [`Forward::curves`] the measured curve `k` (in the order given) is compared
    /// with.
    fn scene_of(&self, _curve: usize) -> usize {
        0
    }

    /// The scenes' names, for a model of several; empty for a model of one.
    fn scene_names(&self) -> Vec<String> {
        Vec::new()
    }
}

/// The spread of the curves a forward model averages (microstructure realisations,
/// `crate::realisations`) at the fitted parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Band {
    /// Realisations run.
    pub realisations: usize,
    /// Their microstructure seeds.
    pub seeds: Vec<u64>,
    /// What the band is.
    pub meaning: String,
    /// `[[cmod_mm, mean_n, lower_n, upper_n], …]`.
    pub curve: Vec<[f64; 4]>,
    /// Each realisation's peak force (N).
    pub peak_force_n: Vec<f64>,
}

/// What the last forward run was: the model's size and the solver level.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunInfo {
    /// `dct` or `seb`.
    pub specimen: String,
    /// Solver level used.
    pub solver: String,
    /// Particles.
    pub particles: usize,
    /// Bonds.
    pub bonds: usize,
    /// Cohesive bonds.
    pub cohesive_bonds: usize,
    /// Packing radius (mm).
    pub radius_mm: f64,
    /// `ligament` or `everywhere`.
    pub fracture_region: String,
    /// Ligament length (mm).
    #[serde(default)]
    pub ligament_mm: f64,
    /// Thickness (mm).
    #[serde(default)]
    pub thickness_mm: f64,
    /// Operators (or K0 factors) this forward model condensed so far, over all its runs: one
    /// for a fit that varies E, strength, fracture energy and softening only.
    #[serde(default)]
    pub condensations: usize,
    /// Of its runs' operator lookups, those answered by rescaling for another E.
    #[serde(default)]
    pub rescaled: usize,
    /// Every successful run of this forward model so far, counted by the solver level it
    /// used (`quasi-static reduced`, or a fallback with its reason).
    #[serde(default)]
    pub runs_by_level: std::collections::BTreeMap<String, usize>,
}

/// A scene run through the quasi-static solver, reusing condensed operators between runs.
#[derive(Debug)]
pub struct SceneForward {
    /// The scene with the run's stop set at the measured final CMOD.
    pub scene: Scene,
    /// Caches of condensed operators, one per run in flight: a run takes one and puts it
    /// back, so runs at several points go on in parallel.
    caches: Mutex<Vec<CondensationCache>>,
    /// Every operator condensed so far (shared): a run that finds no free cache starts from
    /// these instead of condensing again.
    known: Mutex<CondensationCache>,
    last: Mutex<Option<RunInfo>>,
}

impl SceneForward {
    /// A forward model of `scene` that stops at `final_cmod_mm` (not at the scene's stop
    /// force: [`FORWARD_STOP_FORCE_N`]), with steps no longer than
    /// the range over [`STEPS_OVER_RANGE`], so the curve is resolved wherever residuals are
    /// taken (at 50 the linear interpolation between steps biased a twin fit's strength by
    /// 0.23%, at 100 by 0.08%).
    pub fn new(scene: &Scene, final_cmod_mm: f64) -> Self {
        let mut scene = scene.clone();
        scene.loading.max_cmod_mm = final_cmod_mm;
        scene.loading.stop_force_n = FORWARD_STOP_FORCE_N;
        scene.solver.max_step_mm = scene
            .solver
            .max_step_mm
            .min(final_cmod_mm / STEPS_OVER_RANGE);
        Self {
            scene,
            caches: Mutex::new(Vec::new()),
            known: Mutex::new(CondensationCache::default()),
            last: Mutex::new(None),
        }
    }

    /// A forward model of `scene` that runs to the last CMOD of any of `curves` (the
    /// measured curves of one fit: one, or replicates).
    pub fn for_curves(scene: &Scene, curves: &[MeasuredCurve]) -> Self {
        let final_cmod_mm = curves
            .iter()
            .map(|c| c.summary().final_cmod_mm)
            .fold(0.0, f64::max);
        Self::new(scene, final_cmod_mm)
    }

    /// The last successful run's model and solver.
    pub fn last_run(&self) -> Option<RunInfo> {
        self.last.lock().ok().and_then(|l| l.clone())
    }

    /// Condensed-operator lookups answered from the cache, those of them answered by
    /// rescaling for another E, and those that condensed.
    pub fn cache_counts(&self) -> (usize, usize, usize) {
        self.caches
            .lock()
            .map(|all| {
                all.iter().fold((0, 0, 0), |(h, r, m), c| {
                    (h + c.hits, r + c.rescaled, m + c.misses)
                })
            })
            .unwrap_or((0, 0, 0))
    }

    fn take_cache(&self) -> Result<CondensationCache, String> {
        let mut all = self
            .caches
            .lock()
            .map_err(|_| "the condensation caches were poisoned by a panicked run".to_string())?;
        if let Some(cache) = all.pop() {
            return Ok(cache);
        }
        drop(all);
        self.known
            .lock()
            .map(|k| k.share())
            .map_err(|_| "the condensed operators were poisoned by a panicked run".to_string())
    }

    fn put_cache(&self, cache: CondensationCache) {
        if let Ok(mut known) = self.known.lock() {
            known.absorb(&cache);
        }
        if let Ok(mut all) = self.caches.lock() {
            all.push(cache);
        }
    }
}

impl Forward for SceneForward {
    fn curve(&self, space: &Space, u: &[f64]) -> Result<Vec<[f64; 2]>, String> {
        let scene = space.apply(&self.scene, u);
        scene.validate().map_err(|e| e.to_string())?;
        let mut cache = self.take_cache()?;
        let run = simulate_cached(&scene, &mut cache, &mut |_| {});
        self.put_cache(cache);
        let sim = run.map_err(|e| e.to_string())?;
        let (_, rescaled, condensations) = self.cache_counts();
        let s = sim.summary;
        if let Ok(mut last) = self.last.lock() {
            let mut runs_by_level = last
                .as_ref()
                .map(|l| l.runs_by_level.clone())
                .unwrap_or_default();
            *runs_by_level.entry(s.solver.clone()).or_insert(0) += 1;
            *last = Some(RunInfo {
                specimen: s.specimen,
                solver: s.solver,
                particles: s.particles,
                bonds: s.bonds,
                cohesive_bonds: s.cohesive_bonds,
                radius_mm: s.radius_mm,
                fracture_region: s.fracture_region,
                ligament_mm: s.ligament_mm,
                thickness_mm: scene.specimen.thickness_mm(),
                condensations,
                rescaled,
                runs_by_level,
            });
        }
        Ok(s.curve)
    }
}

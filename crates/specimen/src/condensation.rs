//! The cache of condensed operators and K0 factors across forward runs: a calibration that
//! varies strength, fracture energy or E condenses once.

use std::collections::HashMap;
use std::sync::Arc;

use fracfit_dem::DemError;
use fracfit_dem::reduced;
use fracfit_dem::viscoelastic::bulk::BulkSpec;
use serde::Serialize;

use crate::build::Growth;
use crate::model::Model;
use crate::scene::{Scene, SpecimenSpec};

/// Condensed operators of the scenes run so far, keyed by what they depend on: geometry,
/// packing, plane, ν, region and growth. Strength, fracture energy, softening and friction
/// are not in the key, so a calibration that varies them condenses once; nor is E, because
/// every stiffness is proportional to it and the operator of another E is a rescaling.
#[derive(Debug, Default)]
pub struct CondensationCache {
    entries: HashMap<String, (f64, Arc<reduced::Condensed>)>,
    /// K0 factors for the lazy level, keyed like `entries` without a growth.
    nominals: HashMap<String, (f64, Arc<reduced::Nominal>)>,
    /// A viscoelastic bulk's condensations by time step, keyed like `entries` and by the
    /// bulk and E (its operator is not proportional to E: the bulk's springs follow the
    /// series); the [`VISCOUS_KEPT`] last used, the last used last.
    viscous: Vec<(String, reduced::Condensations)>,
    /// Lookups answered from the cache.
    pub hits: usize,
    /// Of those, lookups answered by rescaling for another E.
    pub rescaled: usize,
    /// Lookups that condensed.
    pub misses: usize,
}

/// Viscoelastic bulks whose condensations a cache keeps: enough for each scene of a joint
/// fit at a few temperatures.
const VISCOUS_KEPT: usize = 4;

#[derive(Serialize)]
struct CacheKey<'a> {
    specimen: &'a SpecimenSpec,
    radius_mm: f64,
    arrangement: &'static str,
    plane: fracfit_dem::Plane,
    poisson_ratio: f64,
    region: &'static str,
    growth: Option<(f64, &'a std::collections::BTreeSet<(usize, usize)>)>,
    microstructure: Option<crate::microstructure::MicrostructureSpec>,
}

/// The microstructure as the operator sees it: strengths, energies and softening cleared,
/// moduli relative to the mastic's.
fn elastic_part(scene: &Scene) -> Option<crate::microstructure::MicrostructureSpec> {
    let mut m = scene.microstructure.clone()?;
    let e_ref = scene.reference_modulus_gpa();
    for (_, p) in m.phases.named_mut() {
        p.strength_mpa = 0.0;
        p.fracture_energy_j_m2 = 0.0;
        p.softening = None;
        p.youngs_modulus_gpa = p.youngs_modulus_gpa.map(|e| e / e_ref);
    }
    Some(m)
}

impl CondensationCache {
    /// A cache holding the same operators (shared, not copied) with its counters at zero:
    /// a forward run in parallel with this cache's starts warm.
    pub fn share(&self) -> Self {
        Self {
            entries: self.entries.clone(),
            nominals: self.nominals.clone(),
            viscous: self.viscous.clone(),
            ..Self::default()
        }
    }

    /// Takes in the operators of `other` this cache does not have.
    pub fn absorb(&mut self, other: &Self) {
        for (k, v) in &other.entries {
            self.entries.entry(k.clone()).or_insert_with(|| v.clone());
        }
        for (k, v) in &other.nominals {
            self.nominals.entry(k.clone()).or_insert_with(|| v.clone());
        }
        for (k, v) in &other.viscous {
            let mut known = self.viscous(k);
            for (dt_s, c) in v {
                if !known.iter().any(|(t, _)| t == dt_s) {
                    known.push((*dt_s, Arc::clone(c)));
                }
            }
            self.keep_viscous(k.clone(), known);
        }
    }

    /// The key of a scene (and its growth, for the reduced level on `"everywhere"`).
    pub fn key(scene: &Scene, growth: Option<&Growth>) -> String {
        let everywhere = scene.fracture_region == crate::scene::FractureRegion::Everywhere;
        let growth = growth.filter(|_| everywhere);
        let key = CacheKey {
            specimen: &scene.specimen,
            radius_mm: scene.packing.radius_mm,
            arrangement: scene.arrangement().name(),
            plane: scene.plane,
            poisson_ratio: scene.material.poisson_ratio,
            region: scene.fracture_region.name(),
            growth: growth.map(|g| (g.half_width_m, &g.extra)),
            microstructure: elastic_part(scene),
        };
        serde_json::to_string(&key).unwrap_or_default()
    }

    pub(crate) fn get_or_condense(
        &mut self,
        scene: &Scene,
        growth: &Growth,
        model: &Model,
    ) -> Result<Arc<reduced::Condensed>, DemError> {
        let key = (
            Self::key(scene, Some(growth)),
            scene.reference_modulus_gpa(),
        );
        let counts = (&mut self.hits, &mut self.rescaled, &mut self.misses);
        get_or_make(
            &mut self.entries,
            counts,
            key,
            || reduced::condense(&model.problem()),
            |c, factor| c.scaled(factor, &model.elements),
        )
    }
}

/// The cached entry under `key` (with the E it was made for), rescaled to `e_gpa` if it was
/// made for another, or a new one from `make`; `counts` are (hits, rescaled, misses).
fn get_or_make<T>(
    entries: &mut HashMap<String, (f64, Arc<T>)>,
    counts: (&mut usize, &mut usize, &mut usize),
    (key, e_gpa): (String, f64),
    make: impl FnOnce() -> Result<T, DemError>,
    rescale: impl FnOnce(&T, f64) -> T,
) -> Result<Arc<T>, DemError> {
    let (hits, rescaled, misses) = counts;
    if let Some((e_ref, c)) = entries.get(&key) {
        *hits += 1;
        if *e_ref == e_gpa {
            return Ok(Arc::clone(c));
        }
        *rescaled += 1;
        return Ok(Arc::new(rescale(c, e_gpa / e_ref)));
    }
    *misses += 1;
    let c = Arc::new(make()?);
    entries.insert(key, (e_gpa, Arc::clone(&c)));
    Ok(c)
}

impl CondensationCache {
    /// K0's factor of a scene's model with every region bond cohesive (the lazy level's).
    pub(crate) fn get_or_factor(
        &mut self,
        scene: &Scene,
        model: &Model,
    ) -> Result<Arc<reduced::Nominal>, DemError> {
        let key = (Self::key(scene, None), scene.reference_modulus_gpa());
        let counts = (&mut self.hits, &mut self.rescaled, &mut self.misses);
        get_or_make(
            &mut self.nominals,
            counts,
            key,
            || reduced::Nominal::new(&model.problem()),
            |n, factor| n.scaled(factor, &model.elements),
        )
    }
}

impl CondensationCache {
    /// The key of a viscoelastic scene's condensations: the scene's, its bulk's series and
    /// rate, and E (the scene fixes the bonds' groups).
    pub(crate) fn viscous_key(scene: &Scene, bulk: &BulkSpec) -> String {
        format!(
            "{} {:?} {} {}",
            Self::key(scene, None),
            bulk.groups,
            bulk.cmod_rate_m_per_s,
            scene.reference_modulus_gpa()
        )
    }

    /// The condensations known for `key` (none yet: empty).
    pub(crate) fn viscous(&self, key: &str) -> reduced::Condensations {
        self.viscous
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, c)| c.clone())
            .unwrap_or_default()
    }

    /// Keeps a run's condensations under `key`; `made` of them were new (misses), the
    /// others were reused (hits).
    pub(crate) fn keep_run(&mut self, key: String, all: reduced::Condensations, made: usize) {
        self.misses += made;
        self.hits += all.len().saturating_sub(made);
        self.keep_viscous(key, all);
    }

    /// Keeps `all` under `key` as the last used, dropping the oldest past [`VISCOUS_KEPT`]:
    /// a fit of the relaxation times makes a new bulk every run, and at the seed's scale
    /// one bulk's condensations take some 2 GB.
    fn keep_viscous(&mut self, key: String, all: reduced::Condensations) {
        self.viscous.retain(|(k, _)| *k != key);
        self.viscous.push((key, all));
        let excess = self.viscous.len().saturating_sub(VISCOUS_KEPT);
        self.viscous.drain(..excess);
    }
}

#[cfg(test)]
mod tests {
    use super::{CondensationCache, VISCOUS_KEPT};

    #[test]
    fn a_cache_keeps_the_last_used_viscous_bulks_only() {
        let mut cache = CondensationCache::default();
        for k in 0..=VISCOUS_KEPT {
            cache.keep_run(format!("bulk {k}"), Vec::new(), 1);
        }
        assert_eq!(cache.viscous.len(), VISCOUS_KEPT);
        assert!(
            cache.viscous.iter().all(|(k, _)| k != "bulk 0"),
            "the oldest is dropped"
        );
        // Using one again makes it the last used.
        cache.keep_run("bulk 1".into(), Vec::new(), 0);
        cache.keep_run("bulk new".into(), Vec::new(), 1);
        assert!(cache.viscous.iter().any(|(k, _)| k == "bulk 1"));
        assert!(cache.viscous.iter().all(|(k, _)| k != "bulk 2"));
        assert_eq!(cache.misses, VISCOUS_KEPT + 2);
    }
}

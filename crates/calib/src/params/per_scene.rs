//! Parameters free in each scene of a fit of several (a strength per test temperature) beside
//! the shared ones: each such parameter becomes one copy per scene, keyed `key@k`.

use std::collections::BTreeMap;

use fracfit_specimen::scene::Scene;

use super::{Param, ParamOverride, Space};
use crate::CalibError;

impl Space {
    /// This space with each of `own` (which must be fitted) split into one copy per scene of
    /// `scenes`: copy k starts from scene k's value (or the override's initial guess) with
    /// its bounds about it. Needs two scenes at least.
    pub fn per_scene(
        self,
        own: &[Param],
        scenes: &[&Scene],
        overrides: &BTreeMap<String, ParamOverride>,
    ) -> Result<Self, CalibError> {
        if own.is_empty() {
            return Ok(self);
        }
        if scenes.len() < 2 {
            return Err(CalibError::field(
                "per_scene",
                "needs several scenes (specimens): with one, every parameter is its own",
            ));
        }
        if let Some(p) = own
            .iter()
            .find(|p| !self.specs.iter().any(|s| s.param == **p))
        {
            return Err(CalibError::field(
                "per_scene",
                format!("{} is not a fitted parameter (add it to fit)", p.key()),
            ));
        }
        let mut specs = Vec::with_capacity(self.specs.len() + own.len() * scenes.len());
        for spec in self.specs {
            if !own.contains(&spec.param) {
                specs.push(spec);
                continue;
            }
            let only: BTreeMap<String, ParamOverride> = overrides
                .get(spec.param.key())
                .map(|o| (spec.param.key().to_string(), *o))
                .into_iter()
                .collect();
            for (k, scene) in scenes.iter().enumerate() {
                let mut copy = Space::new(scene, &[spec.param], &only)
                    .map_err(|e| match e {
                        CalibError::Field { field, reason } => {
                            CalibError::field(format!("{field}@{k}"), reason)
                        }
                        other => other,
                    })?
                    .specs[0];
                copy.scene = Some(k);
                specs.push(copy);
            }
        }
        Ok(Self { specs })
    }

    /// What scene `k` of the fit takes: the shared parameters and its own copies, and where
    /// their coordinates sit in a point of this space.
    pub fn for_scene(&self, k: usize) -> (Space, Vec<usize>) {
        let (index, specs): (Vec<usize>, Vec<_>) = self
            .specs
            .iter()
            .enumerate()
            .filter(|(_, s)| s.scene.is_none_or(|own| own == k))
            .map(|(i, s)| (i, *s))
            .unzip();
        (Space { specs }, index)
    }

    /// Whether some parameter is one scene's own.
    pub fn has_per_scene(&self) -> bool {
        self.specs.iter().any(|s| s.scene.is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dct(strength_mpa: f64) -> Scene {
        let text = include_str!("../../../../examples/dct_homogeneous.json");
        let mut s = Scene::parse(text, &[]).expect("scene");
        s.material.strength_mpa = strength_mpa;
        s
    }

    #[test]
    fn a_parameter_of_each_scene_starts_from_that_scenes_value_and_applies_only_there() {
        let (a, b) = (dct(3.0), dct(2.0));
        let shared = Space::new(
            &a,
            &[Param::Strength, Param::FractureEnergy],
            &BTreeMap::new(),
        )
        .expect("space");
        let space = shared
            .per_scene(&[Param::Strength], &[&a, &b], &BTreeMap::new())
            .expect("split");
        let keys: Vec<String> = space.specs.iter().map(|s| s.key()).collect();
        assert_eq!(
            keys,
            ["strength_mpa@0", "strength_mpa@1", "fracture_energy_j_m2"]
        );
        assert_eq!(space.specs[1].initial, 2.0);
        assert_eq!((space.specs[1].lower, space.specs[1].upper), (0.5, 8.0));
        let u = space.unbounded(&[3.3, 2.2, 400.0]);
        let (sub, index) = space.for_scene(1);
        assert_eq!(index, [1, 2]);
        let uk: Vec<f64> = index.iter().map(|&i| u[i]).collect();
        let applied = sub.apply(&b, &uk);
        assert!((applied.material.strength_mpa - 2.2).abs() < 1e-9);
        assert!((applied.material.fracture_energy_j_m2 - 400.0).abs() < 1e-9);
    }

    #[test]
    fn a_per_scene_parameter_needs_several_scenes_and_to_be_fitted() {
        let a = dct(3.0);
        let space = || Space::new(&a, &[Param::Strength], &BTreeMap::new()).expect("space");
        let e = space()
            .per_scene(&[Param::Strength], &[&a], &BTreeMap::new())
            .expect_err("one scene");
        assert!(
            e.to_string().starts_with("per_scene: needs several scenes"),
            "{e}"
        );
        let e = space()
            .per_scene(&[Param::FractureEnergy], &[&a, &a], &BTreeMap::new())
            .expect_err("not fitted");
        assert!(
            e.to_string()
                .contains("fracture_energy_j_m2 is not a fitted"),
            "{e}"
        );
    }
}

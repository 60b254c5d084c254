//! Specimens of one material: curves measured on different scenes (a DC(T) and an SE(B), or
//! two geometries) fitted with one parameter set, each curve against its own scene's run.
//! The scenes run in parallel; each runs to the last CMOD of its own curves.

use rayon::prelude::*;

use fracfit_specimen::Scene;
use fracfit_specimen::scene::SpecimenSpec;

use crate::CalibError;
use crate::curve::{MeasuredCurve, SpecimenKind};
use crate::forward::{Forward, RunInfo};
use crate::params::Space;
use crate::realisations::ForwardModel;

/// One scene of a joint fit.
#[derive(Debug)]
pub struct Member {
    /// What the caller called it (a file or example name).
    pub name: String,
    /// Its forward model (one run, or realisations).
    pub model: ForwardModel,
}

/// Several scenes as one forward model: [`Forward::curves`] gives one curve per scene.
#[derive(Debug)]
pub struct Joint {
    /// The scenes, in the order given.
    pub members: Vec<Member>,
    /// For each measured curve, the index of its scene.
    pub curve_scene: Vec<usize>,
}

impl Joint {
    /// The scenes `scenes` (name, scene), curve `k` of `curves` measured on scene
    /// `curve_scene[k]`, each with `realisations` microstructure draws. Every scene needs a
    /// curve; `space` (made on the first scene) must fit every other scene too.
    pub fn new(
        scenes: &[(String, Scene)],
        curve_scene: &[usize],
        realisations: usize,
        curves: &[MeasuredCurve],
        space: &Space,
    ) -> Result<Self, CalibError> {
        if curve_scene.len() != curves.len() {
            return Err(CalibError::field(
                "data",
                format!(
                    "{} curves but {} scene assignments",
                    curves.len(),
                    curve_scene.len()
                ),
            ));
        }
        if let Some(k) = curve_scene.iter().position(|&s| s >= scenes.len()) {
            return Err(CalibError::field(
                format!("data[{k}]"),
                format!(
                    "names scene {} of {} (scenes count from 0)",
                    curve_scene[k],
                    scenes.len()
                ),
            ));
        }
        let mut members = Vec::with_capacity(scenes.len());
        for (s, (name, scene)) in scenes.iter().enumerate() {
            let own: Vec<MeasuredCurve> = curves
                .iter()
                .zip(curve_scene)
                .filter(|(_, k)| **k == s)
                .map(|(c, _)| c.clone())
                .collect();
            if own.is_empty() {
                return Err(CalibError::field(
                    format!("scene[{s}]"),
                    format!("{name} has no measured curve"),
                ));
            }
            space.admits(scene, &format!("scene[{s}]"))?;
            members.push(Member {
                name: name.clone(),
                model: ForwardModel::new(scene, realisations, &own)?,
            });
        }
        Ok(Self {
            members,
            curve_scene: curve_scene.to_vec(),
        })
    }

    /// The first scene's last run.
    pub fn last_run(&self) -> Option<RunInfo> {
        self.members.first().and_then(|m| m.model.last_run())
    }
}

/// Scene `k`'s run at `u`: the shared parameters and its own copies (`Space::for_scene`).
fn member_curve(m: &Member, k: usize, space: &Space, u: &[f64]) -> Result<Vec<[f64; 2]>, String> {
    let (own, index) = space.for_scene(k);
    let uk: Vec<f64> = index.iter().map(|&i| u[i]).collect();
    m.model
        .forward()
        .curve(&own, &uk)
        .map_err(|e| format!("{}: {e}", m.name))
}

impl Forward for Joint {
    /// The first scene's curve.
    fn curve(&self, space: &Space, u: &[f64]) -> Result<Vec<[f64; 2]>, String> {
        let first = self.members.first().ok_or("a joint model without scenes")?;
        member_curve(first, 0, space, u)
    }

    fn curves(&self, space: &Space, u: &[f64]) -> Result<Vec<Vec<[f64; 2]>>, String> {
        self.members
            .par_iter()
            .enumerate()
            .map(|(k, m)| member_curve(m, k, space, u))
            .collect()
    }

    fn scene_of(&self, curve: usize) -> usize {
        self.curve_scene.get(curve).copied().unwrap_or(0)
    }

    fn scene_names(&self) -> Vec<String> {
        self.members.iter().map(|m| m.name.clone()).collect()
    }
}

/// The forward model of a whole fit: one scene (one curve, or replicates of it), or several
/// scenes of one material.
#[derive(Debug)]
pub enum FitModel {
    /// One scene.
    One(ForwardModel),
    /// Several scenes.
    Joint(Joint),
}

impl FitModel {
    /// One scene when `scenes` holds one (every curve its replicate), else a [`Joint`] model
    /// with `curve_scene` saying which scene measured each curve.
    pub fn new(
        scenes: &[(String, Scene)],
        curve_scene: &[usize],
        realisations: usize,
        curves: &[MeasuredCurve],
        space: &Space,
    ) -> Result<Self, CalibError> {
        if let Some((k, why)) = specimen_mismatch(curves, curve_scene, scenes) {
            return Err(CalibError::field(format!("data[{k}]"), why));
        }
        match scenes {
            [(_, scene)] if curve_scene.iter().all(|&s| s == 0) => {
                ForwardModel::new(scene, realisations, curves).map(Self::One)
            }
            _ => Joint::new(scenes, curve_scene, realisations, curves, space).map(Self::Joint),
        }
    }

    /// As a forward model.
    pub fn forward(&self) -> &dyn Forward {
        match self {
            Self::One(m) => m.forward(),
            Self::Joint(j) => j,
        }
    }

    /// The (first scene's) last run.
    pub fn last_run(&self) -> Option<RunInfo> {
        match self {
            Self::One(m) => m.last_run(),
            Self::Joint(j) => j.last_run(),
        }
    }
}

/// The first curve measured on another specimen type than its scene's (as its file or its
/// upload states), with why: `(curve index, reason)`.
pub fn specimen_mismatch(
    curves: &[MeasuredCurve],
    curve_scene: &[usize],
    scenes: &[(String, Scene)],
) -> Option<(usize, String)> {
    curves
        .iter()
        .zip(curve_scene)
        .enumerate()
        .find_map(|(k, (c, &s))| {
            let stated = c.source.specimen?;
            let (name, scene) = scenes.get(s)?;
            let kind = match scene.specimen {
                SpecimenSpec::Dct(_) => SpecimenKind::Dct,
                SpecimenSpec::Seb(_) => SpecimenKind::Seb,
            };
            (stated != kind).then(|| {
                (
                    k,
                    format!(
                        "was measured on a {} specimen (as its file or upload states) but its \
                     scene {name} is a {}; give it with a scene of its own specimen",
                        stated.as_str(),
                        kind.as_str()
                    ),
                )
            })
        })
}

//! The builder: a scene to a model ready to solve.
//!
//! - [`bonds`]: what both specimens share (the packed region, notch, bond classification,
//!   micro ↔ macro inputs);
//! - [`dct`], [`seb`]: each specimen's model, with its pins, rollers or nose;
//! - [`support`]: rotations that nothing resists, and the CMOD gauge.

pub mod bonds;
pub mod dct;
pub mod seb;
pub mod support;

pub use bonds::{BondRules, Bonds, Growth, Plan, Prepared, WorkRule, fracture_inputs, prepare};

use crate::error::SceneError;
use crate::model::Model;
use crate::scene::{Scene, SpecimenSpec};

/// Builds the model of a scene, every region bond cohesive.
pub fn build(scene: &Scene) -> Result<Model, SceneError> {
    build_with(scene, None)
}

/// Builds the model of a scene with a band-and-growth cohesive set (reduced `"everywhere"`).
pub fn build_with(scene: &Scene, growth: Option<&Growth>) -> Result<Model, SceneError> {
    match &scene.specimen {
        SpecimenSpec::Dct(g) => dct::build(scene, growth, g),
        SpecimenSpec::Seb(g) => seb::build(scene, growth, g),
    }
}

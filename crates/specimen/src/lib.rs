//! Specimens, particle packings, scenes and the seed paper's validation scenes.
//!
//! Modules, bottom-up (each uses only those above it in this list):
//!
//! - [`error`], [`units`]: errors naming the scene field; millimetres at the edges;
//! - [`rng`], [`peak`], [`disk`]: a seeded generator, the peak of a curve, rigid disks;
//! - [`packing`]: horizontal and vertical triangular arrangements (seed Fig. 4), filling a
//!   rectangle or any region given by a predicate, bonded at the initial contact distance;
//! - [`fracture`]: the micro ↔ macro rule for bond strength and work to failure;
//! - [`dct`], [`seb`], [`material`]: each specimen's geometry and its checks; the material;
//! - [`microstructure`]: aggregate, mastic, interface and voids (generated or from a picture);
//! - [`scene`]: the JSON scene (specimen, packing, material, region, loading, solver);
//! - [`model`]: a specimen ready to solve, and its crack line; [`rigidity`]: the part of a
//!   packing its bonds hold rigidly;
//! - [`build`]: a scene to a model (the DC(T), ASTM D7313, and the SE(B), with the pins,
//!   rollers and nose that load them);
//! - [`post`]: crack statistics and pictures of a finished run;
//! - [`simulate`]: a forward run and its summary ([`peak`]: the peak of its curve); [`condensation`]: the cache of condensed
//!   operators across runs; [`explicit`]: the explicit reference level;
//!   ([`simulate`] and [`condensation`] are the runner, on top, with [`summary`], what a
//!   finished run reports);
//! - [`validation`]: uniform axial compression (Tables 1–2), the cantilever (Tables 3–4) and the
//!   contact properties of Table 5.

pub mod build;
pub mod condensation;
pub mod dct;
pub mod disk;
pub mod error;
pub mod explicit;
pub mod fracture;
pub mod material;
pub mod microstructure;
pub mod model;
pub mod outcome;
pub mod packing;
pub mod peak;
pub mod post;
pub mod rigidity;
pub mod rng;
pub mod scene;
pub mod seb;
pub mod simulate;
pub mod summary;
pub mod units;
pub mod validation;
pub mod viscoelastic;

pub use error::SceneError;
pub use outcome::SimulateError;
pub use packing::{Arrangement, Lattice, LineSpec, Rect};
pub use scene::Scene;

//! Specimens, particle packings, scenes and the seed paper's validation scenes.
//!
//! - [`scene`]: the JSON scene (specimen, packing, material, region, loading, solver);
//! - [`packing`]: horizontal and vertical triangular arrangements (seed Fig. 4), filling a
//!   rectangle or any region given by a predicate, bonded at the initial contact distance;
//! - [`fracture`]: the micro ↔ macro rule for bond strength and work to failure;
//! - [`microstructure`]: aggregate, mastic, interface and voids, crack statistics, pictures;
//! - [`build`], [`disk`], [`dct`], [`seb`]: the DC(T) (ASTM D7313) and SE(B) models, and the
//!   pins, rollers and nose that load them;
//! - [`simulate`]: a forward run and its summary ([`peak`]: the peak of its curve); [`condensation`]: the cache of condensed
//!   operators across runs; [`explicit`]: the explicit reference level;
//! - [`validation`]: uniform axial compression (Tables 1–2), the cantilever (Tables 3–4) and the
//!   contact properties of Table 5.

pub mod build;
pub mod condensation;
pub mod dct;
pub mod disk;
pub mod explicit;
pub mod fracture;
pub mod microstructure;
pub mod packing;
pub mod peak;
pub mod rigidity;
pub mod rng;
pub mod scene;
pub mod seb;
pub mod simulate;
pub mod validation;

pub use packing::{Arrangement, Lattice, LineSpec, Rect};
pub use scene::{Scene, SceneError};

//! Specimens, particle packings and the seed paper's validation scenes.
//!
//! - [`packing`]: horizontal and vertical triangular arrangements (seed Fig. 4), filling a
//!   rectangle or any region given by a predicate, bonded at the initial contact distance;
//! - [`validation`]: uniform axial compression (Tables 1–2), the cantilever (Tables 3–4) and the
//!   contact properties of Table 5.

pub mod packing;
pub mod validation;

pub use packing::{Arrangement, Lattice, LineSpec, Rect};

//! After a run: what the model and its failed bonds say.
//!
//! - [`crack`]: bond-failure events and crack statistics;
//! - [`picture`]: the phases and failed bonds drawn as SVG or PNG.

pub mod crack;
pub mod picture;

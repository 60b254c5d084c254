//! The workspace's one seeded generator ([`fracfit_dem::rng::Rng`], SplitMix64), re-exported
//! here where the microstructures and synthetic curves draw from it.

pub use fracfit_dem::rng::Rng;

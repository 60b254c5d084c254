//! The cross-crate tests in one binary, one module per file beside this one (the hard
//! cases, whose runs have time caps, run alone in their own). One binary links once and runs
//! its tests on every core together; 26 binaries ran one after another, most of them one
//! long test on one core. Run one file's tests by its name:
//! `cargo test --release -p fracfit-tests --test suite viscoelastic_dct -- --nocapture`.

mod architecture;
mod calibration;
mod continuum;
mod elements;
mod explicit;
mod fuzz_scenes;
mod heterogeneous;
mod joint;
mod lab_records;
mod lazy;
mod modulus_scaling;
mod newton;
mod objectivity;
mod path_following;
mod phase_specimens;
mod phases;
mod properties;
mod realisations;
mod reduced;
mod replicates;
mod specimens;
mod strips;
mod tangents;
mod validation_tables;
mod viscoelastic;
mod viscoelastic_calibration;
mod viscoelastic_dct;
mod viscoelastic_phases;
mod viscoelastic_reduced;
mod viscoelastic_strip;

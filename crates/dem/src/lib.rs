//! Bonded-particle (distinct element) model of the seed paper (Kim & Buttlar).
//!
//! Disks of radius R and thickness t, three degrees of freedom each (ux, uy, θ), joined by
//! bonds with a normal secant stiffness Kn and a shear tangent stiffness Ks, eqs. (1)–(4).
//! The shear force acts at the contact point, so it produces moments on both disks.
//!
//! The crate is pure computation: no I/O, no async, no service types. Every bare float carries
//! its SI unit in its name.
//!
//! Stages, one module each:
//! - [`bond_law`]: cohesive softening laws of a bond (linear, bilinear with a kink, exponential);
//! - [`cohesive`]: mixed-mode cohesive bonds (one damage for opening and sliding);
//! - [`contact`]: unilateral frictional contact (slip model);
//! - [`element`]: the nonlinear elements (cohesive bonds, contacts);
//! - [`elastic`]: continuum ↔ spring constants, eqs. (5)–(8), and bond strength;
//! - [`model`]: particles and bonds (the assembly);
//! - [`kinematics`]: relative displacement of a bond and its generalised forces;
//! - [`constraints`]: fixed, prescribed and tied degrees of freedom;
//! - [`dofs`]: global DOFs ↔ unknowns of a constrained solve;
//! - [`factor`]: sparse Cholesky with a reusable symbolic analysis (faer);
//! - [`lu`]: sparse LU of a general (bordered, indefinite) matrix, likewise;
//! - [`linear`]: sparse assembly and the direct linear static solve;
//! - [`quasi_static`]: CMOD-controlled nonlinear equilibrium with energy bookkeeping;
//! - [`reduced`]: the same problem condensed onto its nonlinear elements: all of them, or
//!   (lazily) only those that load, for a crack path not known in advance;
//! - [`viscoelastic`]: a Prony-series bulk law and its exact recursive time update (run by
//!   the full quasi-static level).

pub mod anderson;
pub mod bond_law;
pub mod cohesive;
pub mod constraints;
pub mod contact;
pub mod dofs;
pub mod elastic;
pub mod element;
pub mod error;
pub mod explicit;
pub mod factor;
pub mod kinematics;
pub mod linear;
pub mod lu;
pub mod model;
pub mod quasi_static;
pub mod reduced;
pub mod rng;
pub mod viscoelastic;

pub use constraints::{Constraints, Dof};
pub use elastic::{ElasticProperties, Plane, SpringStiffness};
pub use error::DemError;
pub use model::{Assembly, Bond, Particles};

/// Degrees of freedom per particle: ux (m), uy (m), θ (rad).
pub const DOFS_PER_PARTICLE: usize = 3;

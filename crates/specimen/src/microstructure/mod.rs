//! Heterogeneous microstructure (the seed's "microfabric"): every particle of the packing is
//! aggregate, mastic or void (removed), and every bond takes the phase of its two particles:
//! aggregate–aggregate, mastic–mastic, or interface (aggregate–mastic), each with its own E, ν,
//! strength, fracture energy and softening law.
//!
//! - [`generate`]: random polygonal aggregates placed by a gradation, and air voids;
//! - [`image`]: phases read from a picture of a specimen face;

pub mod conditioning;
pub mod generate;
pub mod image;

use fracfit_dem::{ElasticProperties, Particles, Plane, SpringStiffness};
use serde::{Deserialize, Serialize};

use crate::error::SceneError;
use crate::material::SofteningName;
use crate::packing::Rect;
use crate::viscoelastic::ViscoelasticSpec;

/// Phase of a particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Coarse aggregate.
    Aggregate,
    /// Mastic: binder with the fines.
    Mastic,
    /// Air void: the particle is removed.
    Void,
}

/// Phase of a bond.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum BondPhase {
    /// A homogeneous scene's only material.
    Homogeneous,
    /// Aggregate–aggregate.
    Aggregate,
    /// Mastic–mastic.
    Mastic,
    /// Aggregate–mastic.
    Interface,
}

impl BondPhase {
    /// The scene object whose material values a bond of this phase takes.
    pub fn scene_path(self) -> &'static str {
        match self {
            Self::Homogeneous => "material",
            Self::Aggregate => "microstructure.phases.aggregate",
            Self::Mastic => "microstructure.phases.mastic",
            Self::Interface => "microstructure.phases.interface",
        }
    }

    /// The phase of a bond between particles of phases `a` and `b`.
    pub fn between(a: Phase, b: Phase) -> Self {
        match (a, b) {
            (Phase::Aggregate, Phase::Aggregate) => BondPhase::Aggregate,
            (Phase::Mastic, Phase::Mastic) => BondPhase::Mastic,
            _ => BondPhase::Interface,
        }
    }

    /// Index of this phase in [`Phases::named`] (aggregate, mastic, interface); none for
    /// the homogeneous material.
    pub fn index(self) -> Option<usize> {
        match self {
            BondPhase::Homogeneous => None,
            BondPhase::Aggregate => Some(0),
            BondPhase::Mastic => Some(1),
            BondPhase::Interface => Some(2),
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            BondPhase::Homogeneous => "homogeneous",
            BondPhase::Aggregate => "aggregate",
            BondPhase::Mastic => "mastic",
            BondPhase::Interface => "interface",
        }
    }
}

/// One phase's material. E and ν may be left out for the interface only: its springs are
/// then those of an aggregate and a mastic particle in series, eqs. (1)–(2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    /// Young's modulus E (GPa).
    #[serde(default)]
    pub youngs_modulus_gpa: Option<f64>,
    /// Poisson's ratio ν (–).
    #[serde(default)]
    pub poisson_ratio: Option<f64>,
    /// Tensile strength σt (MPa).
    pub strength_mpa: f64,
    /// Fracture energy Gf (J/m²).
    pub fracture_energy_j_m2: f64,
    /// Softening shape; default: `material.softening`.
    #[serde(default)]
    pub softening: Option<SofteningName>,
    /// The phase's bonds off the fracture region relax by this Prony series (see
    /// [`crate::viscoelastic`]); absent, they are elastic.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscoelastic: Option<ViscoelasticSpec>,
}

/// The three phases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Phases {
    /// Aggregate–aggregate bonds.
    pub aggregate: PhaseSpec,
    /// Mastic–mastic bonds.
    pub mastic: PhaseSpec,
    /// Aggregate–mastic bonds.
    pub interface: PhaseSpec,
}

impl Phases {
    /// The phases by name, for validation and scaling.
    pub fn named_mut(&mut self) -> [(&'static str, &mut PhaseSpec); 3] {
        [
            ("aggregate", &mut self.aggregate),
            ("mastic", &mut self.mastic),
            ("interface", &mut self.interface),
        ]
    }

    /// The phases by name.
    pub fn named(&self) -> [(&'static str, &PhaseSpec); 3] {
        [
            ("aggregate", &self.aggregate),
            ("mastic", &self.mastic),
            ("interface", &self.interface),
        ]
    }
}

/// One sieve of a gradation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sieve {
    /// Sieve opening (mm).
    pub sieve_mm: f64,
    /// Mass passing (%).
    pub passing_pct: f64,
}

/// A generated microstructure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratedSpec {
    /// Seed: the same seed gives the same microstructure bit for bit.
    pub seed: u64,
    /// Gradation, coarsest sieve first; default: a 19 mm NMAS dense gradation.
    pub gradation: Vec<Sieve>,
    /// Particles finer than this are part of the mastic (mm).
    pub smallest_aggregate_mm: f64,
    /// Target share of the specimen area in aggregate (–).
    pub aggregate_area_fraction: f64,
    /// Least mastic gap between two aggregates (mm).
    pub min_gap_mm: f64,
    /// Air voids as a share of the specimen area (–), removed from the mastic.
    pub air_voids: f64,
    /// Diameter of one void cluster (mm).
    pub void_cluster_mm: f64,
}

/// A 19 mm NMAS dense gradation (within the Superpave control points).
pub fn nmas_19mm_dense() -> Vec<Sieve> {
    [
        (25.0, 100.0),
        (19.0, 95.0),
        (12.5, 80.0),
        (9.5, 68.0),
        (4.75, 45.0),
        (2.36, 30.0),
        (1.18, 20.0),
        (0.6, 14.0),
        (0.3, 9.0),
        (0.15, 6.0),
        (0.075, 4.5),
    ]
    .into_iter()
    .map(|(sieve_mm, passing_pct)| Sieve {
        sieve_mm,
        passing_pct,
    })
    .collect()
}

impl Default for GeneratedSpec {
    fn default() -> Self {
        Self {
            seed: 1,
            gradation: nmas_19mm_dense(),
            smallest_aggregate_mm: 2.36,
            // The seed's DC(T): 18,674 of 38,709 balls are aggregate.
            aggregate_area_fraction: 0.48,
            min_gap_mm: 0.5,
            air_voids: 0.0,
            void_cluster_mm: 1.4,
        }
    }
}

/// Grey-level thresholds (0–255): darker than `void_below` is void, from `aggregate_from` up
/// is aggregate, mastic between.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thresholds {
    /// Grey levels below this are void.
    pub void_below: u8,
    /// Grey levels from this up are aggregate.
    pub aggregate_from: u8,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            void_below: 40,
            aggregate_from: 128,
        }
    }
}

/// One colour of a palette: pixels nearest to it take its phase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaletteEntry {
    /// Red, green, blue (0–255).
    pub rgb: [u8; 3],
    /// The phase.
    pub phase: Phase,
}

/// A microstructure read from a picture of the specimen face, scaled onto the specimen's
/// bounding box (DC(T): the disk's; SE(B): the beam's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSpec {
    /// Path of the picture (PNG, JPEG, BMP, TIFF); relative to the scene file.
    pub path: String,
    /// Grey-level thresholds (the default when no palette is given).
    #[serde(default)]
    pub thresholds: Option<Thresholds>,
    /// A colour palette instead of thresholds.
    #[serde(default)]
    pub palette: Option<Vec<PaletteEntry>>,
    /// Largest relative difference of the picture's aspect ratio from the box's (–).
    #[serde(default = "default_aspect_tolerance")]
    pub aspect_tolerance: f64,
}

fn default_aspect_tolerance() -> f64 {
    0.05
}

/// Phases of a heterogeneous scene and where the microstructure comes from: `generated` or
/// `image`, exactly one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MicrostructureSpec {
    /// Materials of the three phases.
    pub phases: Phases,
    /// A generated microstructure.
    #[serde(default)]
    pub generated: Option<GeneratedSpec>,
    /// A microstructure from a picture.
    #[serde(default)]
    pub image: Option<ImageSpec>,
}

const PREFIX: &str = "microstructure";

impl MicrostructureSpec {
    /// Range checks, naming the field.
    pub fn validate(&self, plane: Plane) -> Result<(), SceneError> {
        for (name, p) in self.phases.named() {
            let field = |f: &str| format!("{PREFIX}.phases.{name}.{f}");
            match (p.youngs_modulus_gpa, p.poisson_ratio, name) {
                (Some(e), Some(nu), _) => ElasticProperties {
                    youngs_modulus_pa: e * 1e9,
                    poisson_ratio: nu,
                }
                .validate(plane)
                .map_err(|e| SceneError::from_dem(e, &format!("{PREFIX}.phases.{name}")))?,
                (None, None, "interface") => {}
                (None, _, _) => {
                    return Err(SceneError::field(
                        field("youngs_modulus_gpa"),
                        "is required (only the interface may leave out both E and ν, to get \
                         its springs in series from the aggregate's and the mastic's)",
                    ));
                }
                (Some(_), None, _) => {
                    return Err(SceneError::field(field("poisson_ratio"), "is required"));
                }
            }
            positive(&field("strength_mpa"), p.strength_mpa)?;
            positive(&field("fracture_energy_j_m2"), p.fracture_energy_j_m2)?;
        }
        match (&self.generated, &self.image) {
            (Some(g), None) => g.validate(),
            (None, Some(i)) => i.validate(),
            _ => Err(SceneError::field(
                PREFIX,
                "give exactly one of `generated` and `image`",
            )),
        }
    }

    /// Springs per phase (N/m) for thickness `thickness_m`, and the E and ν each stands for.
    pub fn elastic(
        &self,
        plane: Plane,
        thickness_m: f64,
    ) -> Result<[(ElasticProperties, SpringStiffness); 3], SceneError> {
        let own = |p: &PhaseSpec| -> Option<ElasticProperties> {
            Some(ElasticProperties {
                youngs_modulus_pa: p.youngs_modulus_gpa? * 1e9,
                poisson_ratio: p.poisson_ratio?,
            })
        };
        let of = |p: &PhaseSpec, name: &str| -> Result<_, SceneError> {
            let e = own(p).ok_or_else(|| {
                SceneError::field(format!("{PREFIX}.phases.{name}"), "needs E and ν")
            })?;
            Ok((e, e.springs(plane, thickness_m)?))
        };
        let aggregate = of(&self.phases.aggregate, "aggregate")?;
        let mastic = of(&self.phases.mastic, "mastic")?;
        let interface = match own(&self.phases.interface) {
            Some(e) => (e, e.springs(plane, thickness_m)?),
            None => {
                let springs = fracfit_dem::elastic::contact_springs(aggregate.1, mastic.1);
                let per_thickness = SpringStiffness {
                    kn_n_per_m: springs.kn_n_per_m / thickness_m,
                    ks_n_per_m: springs.ks_n_per_m / thickness_m,
                };
                (
                    ElasticProperties::from_springs_per_thickness(per_thickness, plane)?,
                    springs,
                )
            }
        };
        Ok([aggregate, mastic, interface])
    }
}

impl GeneratedSpec {
    fn validate(&self) -> Result<(), SceneError> {
        let field = |f: &str| format!("{PREFIX}.generated.{f}");
        if self.gradation.len() < 2 {
            return Err(SceneError::field(
                field("gradation"),
                "needs at least two sieves",
            ));
        }
        for (k, w) in self.gradation.windows(2).enumerate() {
            if !(w[1].sieve_mm < w[0].sieve_mm && w[1].passing_pct <= w[0].passing_pct) {
                return Err(SceneError::field(
                    format!("{}[{}]", field("gradation"), k + 1),
                    "sieves must go from coarse to fine with the passing share not rising",
                ));
            }
        }
        for (k, s) in self.gradation.iter().enumerate() {
            if !(s.sieve_mm > 0.0 && (0.0..=100.0).contains(&s.passing_pct)) {
                return Err(SceneError::field(
                    format!("{}[{k}]", field("gradation")),
                    "needs sieve_mm > 0 and passing_pct in 0–100",
                ));
            }
        }
        positive(&field("smallest_aggregate_mm"), self.smallest_aggregate_mm)?;
        fraction(
            &field("aggregate_area_fraction"),
            self.aggregate_area_fraction,
            0.8,
        )?;
        fraction(&field("air_voids"), self.air_voids, 0.3)?;
        positive(&field("void_cluster_mm"), self.void_cluster_mm)?;
        if !(self.min_gap_mm.is_finite() && self.min_gap_mm >= 0.0) {
            return Err(SceneError::field(field("min_gap_mm"), "must be ≥ 0"));
        }
        Ok(())
    }
}

impl ImageSpec {
    fn validate(&self) -> Result<(), SceneError> {
        let field = |f: &str| format!("{PREFIX}.image.{f}");
        if self.path.trim().is_empty() {
            return Err(SceneError::field(field("path"), "is empty"));
        }
        if let Some(t) = self.thresholds
            && t.void_below > t.aggregate_from
        {
            return Err(SceneError::field(
                field("thresholds"),
                format!(
                    "void_below ({}) must not exceed aggregate_from ({})",
                    t.void_below, t.aggregate_from
                ),
            ));
        }
        match &self.palette {
            Some(_) if self.thresholds.is_some() => Err(SceneError::field(
                field("palette"),
                "give thresholds or a palette, not both",
            )),
            Some(p) if p.is_empty() => Err(SceneError::field(field("palette"), "is empty")),
            _ => positive(&field("aspect_tolerance"), self.aspect_tolerance),
        }
    }
}

fn positive(field: &str, v: f64) -> Result<(), SceneError> {
    fracfit_dem::error::require_positive(field, v)?;
    Ok(())
}

fn fraction(field: &str, v: f64, max: f64) -> Result<(), SceneError> {
    if !(v.is_finite() && (0.0..=max).contains(&v)) {
        return Err(SceneError::field(
            field,
            format!("must lie in 0–{max}, got {v}"),
        ));
    }
    Ok(())
}

/// What the phase assignment produced, for the summary.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PhaseCounts {
    /// Aggregate particles.
    pub aggregate_particles: usize,
    /// Mastic particles.
    pub mastic_particles: usize,
    /// Particles removed as voids.
    pub void_particles: usize,
    /// Particles removed because voids cut them off from the specimen.
    pub detached_particles: usize,
    /// Aggregates placed (generated) or 0 (image).
    pub aggregates: usize,
}

/// Phases of the particles of a packing, before voids are removed.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseMap {
    /// One per particle.
    pub phase: Vec<Phase>,
    /// Aggregates placed (generated microstructures).
    pub aggregates: usize,
}

/// Assigns a phase to every particle of `particles`, which fill `bounds`.
pub fn assign(
    spec: &MicrostructureSpec,
    particles: &Particles,
    bounds: Rect,
) -> Result<PhaseMap, SceneError> {
    let map = match (&spec.generated, &spec.image) {
        (Some(g), _) => generate::assign(g, particles, bounds),
        (None, Some(i)) => image::assign(i, particles, bounds)?,
        (None, None) => {
            return Err(SceneError::field(
                PREFIX,
                "give exactly one of `generated` and `image`",
            ));
        }
    };
    let voids = map.phase.iter().filter(|p| **p == Phase::Void).count();
    if 2 * voids > map.phase.len() {
        return Err(SceneError::field(
            if spec.image.is_some() {
                "microstructure.image.thresholds"
            } else {
                "microstructure.generated.air_voids"
            },
            format!(
                "the phase map leaves the specimen empty: {voids} of {} particles are void",
                map.phase.len()
            ),
        ));
    }
    Ok(map)
}

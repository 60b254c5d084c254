//! What the DC(T) and SE(B) builders share: the packing of the specimen's region, the notch,
//! bond classification and the micro ↔ macro inputs (the rigid bodies are in [`crate::disk`]).

use std::collections::{BTreeMap, BTreeSet};

use fracfit_dem::element::{Element, ElementLaw};
use fracfit_dem::{Bond, Particles, SpringStiffness};

use crate::error::SceneError;
use crate::fracture::FractureInputs;
use crate::microstructure::{self, BondPhase, Phase, PhaseCounts, PhaseSpec};
use crate::model::CrackLine;
use crate::packing::{Arrangement, CONTACT_TOLERANCE, Rect, touching_pairs};
use crate::scene::{FractureRegion, Scene};
use crate::units::mm;

/// How a particle pair is bonded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Elastic,
    Watched,
    Cohesive,
    Cut,
}

/// The bonds of a packing: elastic bonds, cohesive elements, and the count of each.
#[derive(Debug, Clone)]
pub struct Bonds {
    /// Elastic bonds.
    pub elastic: Vec<Bond>,
    /// Cohesive elements.
    pub cohesive: Vec<Element>,
    /// Elastic bonds that could fail, with springs and strength (N), for a growing region.
    pub watched: Vec<(usize, usize, SpringStiffness, f64)>,
    /// Largest bond strength (N).
    pub max_strength_n: f64,
    /// Phase of each cohesive element.
    pub cohesive_phase: Vec<BondPhase>,
    /// Phase of each elastic bond.
    pub elastic_phase: Vec<BondPhase>,
    /// Bonds (elastic and cohesive) per phase.
    pub counts: BTreeMap<BondPhase, usize>,
}

/// The bond rules of a packing: one material, or one per bond phase.
#[derive(Debug, Clone)]
pub enum BondRules {
    /// Every bond the same.
    Homogeneous(FractureInputs),
    /// By the phases of the two particles.
    Phased {
        /// Phase of each particle.
        phases: Vec<Phase>,
        /// Aggregate–aggregate, mastic–mastic, interface.
        rules: Box<[FractureInputs; 3]>,
    },
}

impl BondRules {
    /// The phase and rule of the bond between particles `i` and `j`.
    pub fn pick(&self, i: usize, j: usize) -> (BondPhase, &FractureInputs) {
        match self {
            BondRules::Homogeneous(r) => (BondPhase::Homogeneous, r),
            BondRules::Phased { phases, rules } => {
                let phase = BondPhase::between(phases[i], phases[j]);
                // `between` never gives the homogeneous phase.
                (phase, &rules[phase.index().unwrap_or(1)])
            }
        }
    }

    /// The rule of the matrix (the homogeneous material or the mastic): it sets the springs
    /// of the pins and rollers.
    pub fn reference(&self) -> &FractureInputs {
        match self {
            BondRules::Homogeneous(r) => r,
            BondRules::Phased { rules, .. } => &rules[1],
        }
    }

    fn all(&self) -> &[FractureInputs] {
        match self {
            BondRules::Homogeneous(r) => std::slice::from_ref(r),
            BondRules::Phased { rules, .. } => &rules[..],
        }
    }

    /// The particles' phases (empty for a homogeneous packing).
    pub fn into_phases(self) -> Vec<Phase> {
        match self {
            BondRules::Phased { phases, .. } => phases,
            BondRules::Homogeneous(_) => Vec::new(),
        }
    }

    /// True when no rule has a shear spring (ν at the packing's limit).
    pub fn shearless(&self) -> bool {
        self.all().iter().all(|r| r.springs.ks_n_per_m == 0.0)
    }
}

/// A packing ready to bond: the particles left after voids, the bond rules, and the phase
/// counts of a heterogeneous scene.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The particles.
    pub particles: Particles,
    /// Bond rules.
    pub rules: BondRules,
    /// Phase counts (heterogeneous scenes).
    pub counts: Option<PhaseCounts>,
}

/// Assigns phases to a packing filling `bounds` (heterogeneous scenes), removes the voids and
/// whatever they cut off from the specimen (with the notch of `crack`), and makes the bond
/// rules.
pub fn prepare(
    scene: &Scene,
    (particles, crack): (Particles, &CrackLine),
    bounds: Rect,
    thickness_m: f64,
) -> Result<Prepared, SceneError> {
    let Some(spec) = &scene.microstructure else {
        return Ok(Prepared {
            particles,
            rules: BondRules::Homogeneous(fracture_inputs(scene, thickness_m)?),
            counts: None,
        });
    };
    let map = microstructure::assign(spec, &particles, bounds)?;
    let solid: Vec<usize> = (0..particles.len())
        .filter(|&k| map.phase[k] != Phase::Void)
        .collect();
    let solid_particles = subset(&particles, &solid);
    let kept = crate::rigidity::largest_rigid_component(&solid_particles, crack);
    let keep: Vec<usize> = kept.iter().map(|&k| solid[k]).collect();
    let phases: Vec<Phase> = keep.iter().map(|&k| map.phase[k]).collect();
    let count = |p: Phase| phases.iter().filter(|q| **q == p).count();
    let counts = PhaseCounts {
        aggregate_particles: count(Phase::Aggregate),
        mastic_particles: count(Phase::Mastic),
        void_particles: particles.len() - solid.len(),
        detached_particles: solid.len() - keep.len(),
        aggregates: map.aggregates,
    };
    let elastic = spec.elastic(scene.plane, thickness_m)?;
    let p = &spec.phases;
    let rule = |k: usize, phase: &PhaseSpec| phase_inputs(scene, phase, elastic[k], thickness_m);
    Ok(Prepared {
        particles: subset(&particles, &keep),
        rules: BondRules::Phased {
            phases,
            rules: Box::new([
                rule(0, &p.aggregate),
                rule(1, &p.mastic),
                rule(2, &p.interface),
            ]),
        },
        counts: Some(counts),
    })
}

fn subset(particles: &Particles, keep: &[usize]) -> Particles {
    Particles {
        x_m: keep.iter().map(|&k| particles.x_m[k]).collect(),
        y_m: keep.iter().map(|&k| particles.y_m[k]).collect(),
        radius_m: keep.iter().map(|&k| particles.radius_m[k]).collect(),
    }
}

/// The micro ↔ macro rule's inputs of one phase.
fn phase_inputs(
    scene: &Scene,
    phase: &PhaseSpec,
    (elastic, springs): (fracfit_dem::ElasticProperties, SpringStiffness),
    thickness_m: f64,
) -> FractureInputs {
    FractureInputs {
        elastic,
        plane: scene.plane,
        strength_pa: phase.strength_mpa * 1e6,
        fracture_energy_j_m2: phase.fracture_energy_j_m2,
        softening: scene
            .material
            .softening_of(phase.softening.unwrap_or(scene.material.softening)),
        friction: scene.material.friction,
        radius_m: mm(scene.packing.radius_mm),
        thickness_m,
        springs,
    }
}

/// How the work to failure W of a cohesive bond is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorkRule {
    /// W = Gf·t/n_b, the straight-crack rule of [`crate::fracture`].
    PerCrossing,
    /// The N bonds across the ligament share its area: W = Gf·t·L/N, so that a finite
    /// ligament dissipates exactly Gf·t·L whatever its end effects (for `"ligament"`).
    ShareLigament,
}

/// For the reduced level on an `"everywhere"` region: the bonds that start cohesive (a band
/// about the crack line, plus those added by growth); the rest are condensed and watched.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Growth {
    /// Half-width of the initial band about the crack line (m).
    pub half_width_m: f64,
    /// Pairs added to the cohesive set.
    pub extra: BTreeSet<(usize, usize)>,
}

/// How to bond a packing.
#[derive(Debug, Clone, Copy)]
pub struct Plan<'g> {
    /// Where bonds may fail.
    pub region: FractureRegion,
    /// Packing.
    pub arrangement: Arrangement,
    /// Work-to-failure rule.
    pub work_rule: WorkRule,
    /// Band and growth for a reduced `"everywhere"` run; None makes every bond cohesive.
    pub growth: Option<&'g Growth>,
}

/// Bonds every touching pair: cut across the notch, cohesive per the region, else elastic.
pub fn bond_packing(
    particles: &Particles,
    crack: &CrackLine,
    rules: &BondRules,
    plan: &Plan<'_>,
) -> Result<Bonds, SceneError> {
    let Plan {
        region,
        arrangement,
        work_rule,
        growth,
    } = *plan;
    let max_strength = |r: &FractureInputs| r.max_bond_strength_n(arrangement, crack.normal);
    let max_strength_n = rules.all().iter().map(max_strength).fold(0.0, f64::max);
    let mut out = Bonds {
        elastic: Vec::new(),
        cohesive: Vec::new(),
        watched: Vec::new(),
        max_strength_n,
        cohesive_phase: Vec::new(),
        elastic_phase: Vec::new(),
        counts: BTreeMap::new(),
    };
    let pairs = touching_pairs(particles, CONTACT_TOLERANCE);
    let kinds: Vec<(Kind, bool)> = pairs
        .iter()
        .map(|&(i, j)| {
            let (xi, yi, xj, yj) = (
                particles.x_m[i],
                particles.y_m[i],
                particles.x_m[j],
                particles.y_m[j],
            );
            let crosses = crack.across(xi, yi) * crack.across(xj, yj) < 0.0;
            let kind = match (crosses, region) {
                (true, _) if crack.cuts(particles, i, j) => Kind::Cut,
                (true, _) => Kind::Cohesive,
                (false, FractureRegion::Everywhere) => match growth {
                    Some(g)
                        if crack.across(0.5 * (xi + xj), 0.5 * (yi + yj)).abs()
                            > g.half_width_m
                            && !g.extra.contains(&(i, j)) =>
                    {
                        Kind::Watched
                    }
                    _ => Kind::Cohesive,
                },
                (false, FractureRegion::Ligament) => Kind::Elastic,
            };
            (kind, crosses && kind == Kind::Cohesive)
        })
        .collect();
    let crossing = kinds.iter().filter(|k| k.1).count();
    let work_j = |r: &FractureInputs| match (region, work_rule) {
        (FractureRegion::Ligament, WorkRule::ShareLigament) if crossing > 0 => {
            r.fracture_energy_j_m2 * r.thickness_m * crack.ligament_m() / crossing as f64
        }
        _ => r.work_to_failure_j(arrangement, crack.normal),
    };
    for (&(i, j), &(kind, _)) in pairs.iter().zip(&kinds) {
        let (phase, rule) = rules.pick(i, j);
        if kind != Kind::Cut {
            *out.counts.entry(phase).or_default() += 1;
        }
        let elastic = Bond {
            i,
            j,
            springs: rule.springs,
        };
        match kind {
            Kind::Cut => {}
            Kind::Watched => {
                out.watched.push((i, j, rule.springs, max_strength(rule)));
                out.elastic.push(elastic);
                out.elastic_phase.push(phase);
            }
            Kind::Elastic => {
                out.elastic.push(elastic);
                out.elastic_phase.push(phase);
            }
            Kind::Cohesive => {
                let strength_n = match region {
                    FractureRegion::Ligament => {
                        let (dx, dy) = (
                            particles.x_m[j] - particles.x_m[i],
                            particles.y_m[j] - particles.y_m[i],
                        );
                        let cos = (dx * crack.normal[0] + dy * crack.normal[1]) / dx.hypot(dy);
                        rule.bond_strength_n(cos)
                    }
                    FractureRegion::Everywhere => max_strength(rule),
                };
                let bond = rule
                    .bond(strength_n, work_j(rule))
                    .map_err(|e| SceneError::from_dem(e, phase.scene_path()))?;
                out.cohesive.push(Element::between(
                    particles,
                    i,
                    j,
                    ElementLaw::Cohesive(bond),
                )?);
                out.cohesive_phase.push(phase);
            }
        }
    }
    Ok(out)
}

/// Index of the particle among the first `count` nearest to (x, y) satisfying `accept`.
pub fn nearest(
    particles: &Particles,
    count: usize,
    at: [f64; 2],
    accept: impl Fn(f64, f64) -> bool,
) -> Option<usize> {
    (0..count)
        .filter(|&k| accept(particles.x_m[k], particles.y_m[k]))
        .min_by(|&a, &b| {
            let da = (particles.x_m[a] - at[0]).hypot(particles.y_m[a] - at[1]);
            let db = (particles.x_m[b] - at[0]).hypot(particles.y_m[b] - at[1]);
            da.total_cmp(&db)
        })
}

/// The micro ↔ macro rule's inputs from a scene, for thickness `thickness_m`.
pub fn fracture_inputs(scene: &Scene, thickness_m: f64) -> Result<FractureInputs, SceneError> {
    let elastic = scene.material.elastic();
    Ok(FractureInputs {
        elastic,
        plane: scene.plane,
        strength_pa: scene.material.strength_mpa * 1e6,
        fracture_energy_j_m2: scene.material.fracture_energy_j_m2,
        softening: scene.material.softening(),
        friction: scene.material.friction,
        radius_m: mm(scene.packing.radius_mm),
        thickness_m,
        springs: elastic.springs(scene.plane, thickness_m)?,
    })
}

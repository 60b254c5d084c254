//! Path following through snap-backs: what a step holds fixed, the bonds a local arc length
//! follows, and the curve a CMOD-controlled machine records from the traced path.
//!
//! CMOD control stops where equilibrium needs the CMOD to fall (a brittle bond or inclusion
//! snapping back). The local arc length of May & Duan (1997) follows such a path by holding
//! the opening of the bonds that soften, which keeps growing through the snap-back, instead:
//! Σ δn over the softening bonds = target, a constraint as linear as the CMOD's. A machine
//! under CMOD control cannot follow the traced path where its CMOD falls: it jumps, at the
//! CMOD where the path turned back, to the force of the path's next point at that CMOD.

use super::Record;
use crate::element::{Element, ElementLaw, ElementState};

/// What a step holds fixed.
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// CMOD control: the CMOD reaches `target_m`.
    Cmod {
        /// Target CMOD (m).
        target_m: f64,
    },
    /// Local arc length: the sum of the normal openings of `bonds` (element indices) reaches
    /// `target_m`.
    Opening {
        /// Controlled elements (cohesive bonds), in increasing order.
        bonds: Vec<usize>,
        /// Target sum of normal openings (m).
        target_m: f64,
    },
}

impl Control {
    /// The target (m): CMOD, or the sum of openings.
    pub fn target_m(&self) -> f64 {
        match self {
            Self::Cmod { target_m } | Self::Opening { target_m, .. } => *target_m,
        }
    }
}

/// The bonds to follow at committed `states`: the cohesive bonds past their elastic limit and
/// not yet failed whose damage grew fastest in the last step (`before` the states it started
/// from), measured over each one's softening range: those within [`FOLLOWED_SHARE`] of the
/// fastest, the crack's process zone. Every softening bond if none grew. Following every
/// softening bond let the summed opening fall with the crack still growing (at the pins, or
/// unloading behind a branch, or weak inclusions breaking elsewhere).
pub fn followed_bonds(
    elements: &[Element],
    before: &[ElementState],
    states: &[ElementState],
) -> Vec<usize> {
    let rate = |k: usize| match (elements[k].law, &states[k]) {
        (ElementLaw::Cohesive(b), ElementState::Cohesive(st)) => {
            let (d0, df) = (b.law.elastic_limit_m(), b.law.failure_opening_m());
            let now = st.damage.max_opening_m;
            if now <= d0 || b.is_failed(st) {
                return None;
            }
            let was = match before.get(k) {
                Some(ElementState::Cohesive(p)) => p.damage.max_opening_m.max(d0),
                _ => d0,
            };
            Some((now - was) / (df - d0))
        }
        _ => None,
    };
    let all: Vec<(usize, f64)> = (0..elements.len().min(states.len()))
        .filter_map(|k| rate(k).map(|r| (k, r)))
        .collect();
    let fastest = all.iter().fold(0.0, |m: f64, &(_, r)| m.max(r));
    if fastest <= 0.0 {
        return all.into_iter().map(|(k, _)| k).collect();
    }
    all.into_iter()
        .filter(|&(_, r)| r >= FOLLOWED_SHARE * fastest)
        .map(|(k, _)| k)
        .collect()
}

/// Share of the fastest damage growth a bond must reach to be followed (–).
pub const FOLLOWED_SHARE: f64 = 0.5;

/// Share of the controlled bonds' softening range (failure opening less elastic limit) that
/// the first path-following step opens them by (–).
const FIRST_OPENING_SHARE: f64 = 0.05;

/// The first step of the summed opening over `bonds` (m).
pub fn first_opening_step_m(elements: &[Element], bonds: &[usize]) -> f64 {
    bonds
        .iter()
        .filter_map(|&k| match elements.get(k).map(|e| e.law) {
            Some(ElementLaw::Cohesive(b)) => {
                Some(b.law.failure_opening_m() - b.law.elastic_limit_m())
            }
            _ => None,
        })
        .sum::<f64>()
        * FIRST_OPENING_SHARE
}

/// A jump of the machine's curve where the traced path snapped back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnapBack {
    /// Step (of the traced path) where the CMOD turned back.
    pub step: usize,
    /// CMOD held through the jump (m).
    pub cmod_m: f64,
    /// Force before the jump (N).
    pub force_before_n: f64,
    /// Force after the jump, where the traced path passes this CMOD again (N); the last
    /// point's force if it never does.
    pub force_after_n: f64,
    /// Energy the bonds dissipate across the jump on the traced path, damage and friction (J).
    pub released_j: f64,
}

/// The records a CMOD-controlled machine would record along the traced path `records`, CMOD
/// never falling (each jump adds the point after it, interpolated on the path), and the jumps.
pub fn machine_records(records: &[Record]) -> (Vec<Record>, Vec<SnapBack>) {
    let Some(&first) = records.first() else {
        return (Vec::new(), Vec::new());
    };
    let mut machine = vec![first];
    let mut jumps = Vec::new();
    let mut i = 1;
    while i < records.len() {
        let before = machine[machine.len() - 1];
        if records[i].cmod_m >= before.cmod_m {
            machine.push(records[i]);
            i += 1;
            continue;
        }
        // The path turned back at step i − 1: the machine holds that CMOD until the path
        // passes it again, between records j − 1 and j.
        let held_m = before.cmod_m;
        let next = records[i..].iter().position(|r| r.cmod_m > held_m);
        let (after, resume) = match next {
            Some(p) => {
                let j = i + p;
                (at_cmod(records[j - 1], records[j], held_m), j)
            }
            None => {
                let end = records[records.len() - 1];
                (
                    Record {
                        cmod_m: held_m,
                        ..end
                    },
                    records.len(),
                )
            }
        };
        jumps.push(SnapBack {
            step: i - 1,
            cmod_m: held_m,
            force_before_n: before.force_n,
            force_after_n: after.force_n,
            released_j: after.dissipated_j + after.friction_j
                - before.dissipated_j
                - before.friction_j,
        });
        machine.push(after);
        i = resume;
    }
    (machine, jumps)
}

/// The point of segment a–b at CMOD `cmod_m` (between theirs), every quantity linear.
fn at_cmod(a: Record, b: Record, cmod_m: f64) -> Record {
    let t = if b.cmod_m > a.cmod_m {
        ((cmod_m - a.cmod_m) / (b.cmod_m - a.cmod_m)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let lerp = |x: f64, y: f64| x + t * (y - x);
    Record {
        cmod_m,
        force_n: lerp(a.force_n, b.force_n),
        load_point_m: lerp(a.load_point_m, b.load_point_m),
        external_work_j: lerp(a.external_work_j, b.external_work_j),
        stored_j: lerp(a.stored_j, b.stored_j),
        dissipated_j: lerp(a.dissipated_j, b.dissipated_j),
        friction_j: lerp(a.friction_j, b.friction_j),
        failed_bonds: b.failed_bonds,
        iterations: b.iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bond_law::{CohesiveLaw, CohesiveParameters, Softening};
    use crate::cohesive::{CohesiveBond, CohesiveState};
    use crate::model::Particles;

    /// Three bonds along a row: k = 10⁸ N/m, S = 100 N (δ₀ = 1 µm), W = 10⁻³ J (δc = 20 µm).
    fn row() -> Vec<Element> {
        let mut particles = Particles::default();
        for k in 0..4 {
            particles.push(2e-3 * f64::from(k), 0.0, 1e-3);
        }
        let law = CohesiveLaw::new(CohesiveParameters {
            stiffness_n_per_m: 1e8,
            strength_n: 100.0,
            work_to_failure_j: 1e-3,
            softening: Softening::Linear,
        })
        .expect("law");
        let bond = ElementLaw::Cohesive(CohesiveBond {
            law,
            ks_n_per_m: 4e7,
            friction: 0.5,
        });
        (0..3)
            .map(|k| Element::between(&particles, k, k + 1, bond).expect("element"))
            .collect()
    }

    fn at(max_opening_m: f64) -> ElementState {
        let mut s = CohesiveState::default();
        s.damage.max_opening_m = max_opening_m;
        ElementState::Cohesive(s)
    }

    #[test]
    fn the_followed_bonds_are_those_whose_damage_grew_fastest() {
        let e = row();
        // Bond 0 grew by 4 µm, bond 1 by 1 µm (under half as fast), bond 2 failed.
        let before = [at(2e-6), at(3e-6), at(15e-6)];
        let now = [at(6e-6), at(4e-6), at(25e-6)];
        assert_eq!(followed_bonds(&e, &before, &now), vec![0]);
        let now = [at(6e-6), at(5e-6), at(25e-6)];
        assert_eq!(followed_bonds(&e, &before, &now), vec![0, 1]);
        // None grew: every softening bond, the failed one left out.
        assert_eq!(followed_bonds(&e, &now, &now), vec![0, 1]);
        // Elastic everywhere: nothing to follow.
        let elastic = [at(0.5e-6), at(0.0), at(0.9e-6)];
        assert!(followed_bonds(&e, &elastic, &elastic).is_empty());
        // The first step opens them by a twentieth of their softening ranges (19 µm each).
        assert!((first_opening_step_m(&e, &[0, 1]) - 0.05 * 38e-6).abs() < 1e-15);
    }

    fn rec(cmod_m: f64, force_n: f64, dissipated_j: f64) -> Record {
        Record {
            cmod_m,
            force_n,
            dissipated_j,
            ..Record::default()
        }
    }

    #[test]
    fn a_path_whose_cmod_never_falls_is_the_machines_curve() {
        let path = [rec(0.0, 0.0, 0.0), rec(1.0, 5.0, 0.0), rec(2.0, 3.0, 1.0)];
        let (machine, jumps) = machine_records(&path);
        assert_eq!(machine, path.to_vec());
        assert!(jumps.is_empty());
    }

    #[test]
    fn a_snap_back_is_a_jump_at_the_cmod_where_the_path_turned() {
        // Up to CMOD 2 at 10 N, back to 1.5, then on past 2: the path passes CMOD 2 again
        // halfway between (1.5, 4 N) and (2.5, 2 N), at 3 N.
        let path = [
            rec(0.0, 0.0, 0.0),
            rec(2.0, 10.0, 1.0),
            rec(1.5, 4.0, 2.0),
            rec(2.5, 2.0, 4.0),
            rec(3.0, 1.0, 5.0),
        ];
        let (machine, jumps) = machine_records(&path);
        let cmods: Vec<f64> = machine.iter().map(|r| r.cmod_m).collect();
        assert_eq!(cmods, vec![0.0, 2.0, 2.0, 2.5, 3.0]);
        assert_eq!(jumps.len(), 1);
        let j = jumps[0];
        assert_eq!((j.step, j.cmod_m), (1, 2.0));
        assert_eq!((j.force_before_n, j.force_after_n), (10.0, 3.0));
        assert!((j.released_j - 2.0).abs() < 1e-12, "{}", j.released_j);
    }

    #[test]
    fn a_path_that_never_regains_its_cmod_ends_in_a_jump_to_its_last_force() {
        let path = [rec(0.0, 0.0, 0.0), rec(2.0, 10.0, 1.0), rec(1.0, 0.5, 3.0)];
        let (machine, jumps) = machine_records(&path);
        assert_eq!(machine.len(), 3);
        assert_eq!(machine[2].cmod_m, 2.0);
        assert_eq!(jumps[0].force_after_n, 0.5);
        assert_eq!(jumps[0].released_j, 2.0);
    }
}

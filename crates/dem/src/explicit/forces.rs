//! Forces of every bond and element at the current displacement, in parallel with rayon and
//! bit-identical for any thread count:
//! - linear bonds add straight into their block's slice of the force arrays ([`lattice`]);
//!   bonds joining two blocks follow in order;
//! - elements (cohesive bonds, contacts) likewise, block by block, their states updated in
//!   place, and the ones joining two blocks afterwards in order;
//! - detected contacts last, in the detector's order.
//!
//! Every energy sum runs in the same fixed chunks and is added up in chunk order.
//!
//! [`lattice`]: super::lattice

use rayon::prelude::*;

use super::lattice::{self, ForceSlice};
use super::{Dofs, Dynamics};
use crate::element::{Element, ElementState};
use crate::kinematics::BondGeometry;

/// What the force stage produces.
#[derive(Debug, Clone)]
pub struct Forces {
    /// Resultant on each particle (N, N·m).
    pub force: Dofs,
    /// The elements' new states, in the elements' order.
    pub states: Vec<ElementState>,
    /// Energy totals of the springs.
    pub totals: Totals,
    /// The detected contacts' new law states, in the detector's order.
    pub touch_states: Vec<crate::contact::ContactState>,
}

/// Energy totals of one force evaluation (J).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Totals {
    /// Elastic energy stored in bonds, elements and contacts.
    pub strain_j: f64,
    /// Dissipated by the elements' damage so far.
    pub dissipated_j: f64,
    /// Dissipated by the elements' friction so far.
    pub friction_j: f64,
}

impl Totals {
    fn add(self, o: Totals) -> Totals {
        Totals {
            strain_j: self.strain_j + o.strain_j,
            dissipated_j: self.dissipated_j + o.dissipated_j,
            friction_j: self.friction_j + o.friction_j,
        }
    }
}

fn on_particles(g: &BondGeometry, fn_n: f64, fs_n: f64) -> [f64; 6] {
    g.generalised_force(fn_n, fs_n).map(|v| -v)
}

/// Computes the forces at `d.u` from the committed element states, into new buffers.
pub fn compute(d: &Dynamics<'_>) -> Forces {
    let mut force = Dofs::zeros(d.mass_kg.len());
    let mut states = d.element_states.clone();
    let mut touch_states = Vec::new();
    let totals = evaluate(d, &mut force, &mut states, &mut touch_states);
    Forces {
        force,
        states: d.lattice.in_element_order(&states),
        totals,
        touch_states,
    }
}

/// Computes the forces at `d.u` into `d.force` and commits the new element and contact states
/// in place.
pub fn update(d: &mut Dynamics<'_>) -> Totals {
    let mut force = std::mem::take(&mut d.force);
    let mut states = std::mem::take(&mut d.element_states);
    let mut touch_states = Vec::new();
    let totals = evaluate(d, &mut force, &mut states, &mut touch_states);
    for (t, s) in d.detector.touches.iter_mut().zip(&touch_states) {
        t.state = *s;
    }
    d.force = force;
    d.element_states = states;
    totals
}

/// One block's share of the pass: its force slice, its bonds, its elements and their states.
type Block<'t> = (
    ForceSlice<'t>,
    &'t lattice::Springs,
    (&'t [Element], &'t mut [ElementState]),
);

/// The pass, with `states` (in the lattice's element order) updated in place: each state
/// depends on its own element only, so updating it where it lies is the same as committing.
fn evaluate(
    d: &Dynamics<'_>,
    force: &mut Dofs,
    states: &mut [ElementState],
    touch_states: &mut Vec<crate::contact::ContactState>,
) -> Totals {
    let lattice = &d.lattice;
    let n = d.mass_kg.len();
    for c in [&mut force.x, &mut force.y, &mut force.theta] {
        c.resize(n, 0.0);
    }
    let counts = &lattice.element_counts;
    let mut start = 0;
    let element_runs: Vec<&[Element]> = counts
        .iter()
        .map(|&c| {
            start += c;
            &d.block_elements[start - c..start]
        })
        .collect();
    let cross_elements = &d.block_elements[start..];
    let (state_runs, cross_states) = lattice::runs(states, counts);
    let blocks: Vec<Block<'_>> = lattice::split(force, &lattice.blocks)
        .into_iter()
        .zip(&lattice.inner)
        .zip(element_runs.into_iter().zip(state_runs))
        .map(|((slice, springs), (es, ss))| (slice, springs, (es, ss)))
        .collect();
    let per_block = super::map_tasks(blocks, |(mut slice, springs, (es, ss))| {
        for c in [&mut *slice.x, &mut *slice.y, &mut *slice.theta] {
            c.fill(0.0);
        }
        let strain_j = springs.accumulate(&d.u, &mut slice);
        elements(&d.u, es, ss, &mut slice).add(Totals {
            strain_j,
            ..Totals::default()
        })
    });
    let mut all = ForceSlice {
        first: 0,
        x: &mut force.x,
        y: &mut force.y,
        theta: &mut force.theta,
    };
    let cross = Totals {
        strain_j: lattice.cross.accumulate(&d.u, &mut all),
        ..Totals::default()
    };
    let cross = cross.add(elements(&d.u, cross_elements, cross_states, &mut all));
    let touches = touches(d, &mut all, touch_states);
    per_block
        .into_iter()
        .fold(Totals::default(), Totals::add)
        .add(cross)
        .add(touches)
}

/// Elements from their committed states, updated in place, forces added into `out`.
fn elements(
    u: &Dofs,
    elements: &[Element],
    states: &mut [ElementState],
    out: &mut ForceSlice<'_>,
) -> Totals {
    let mut t = Totals::default();
    for (e, s) in elements.iter().zip(states.iter_mut()) {
        let (r, next) = e.evaluate(&u.bond_vector(e.i, e.j), *s);
        *s = next;
        out.add(e.i, e.j, &on_particles(&e.geometry, r.normal_n, r.shear_n));
        t.strain_j += r.stored_j;
        t.dissipated_j += e.dissipated_j(s);
        t.friction_j += Element::friction_j(s);
    }
    t
}

/// The contacts found by the detector, on the current geometry.
fn touches(
    d: &Dynamics<'_>,
    out: &mut ForceSlice<'_>,
    states: &mut Vec<crate::contact::ContactState>,
) -> Totals {
    states.clear();
    let Some(law) = d.settings.contact else {
        return Totals::default();
    };
    let particles = &d.assembly.particles;
    let found: Vec<([f64; 6], f64, crate::contact::ContactState)> = d
        .detector
        .touches
        .par_iter()
        .map(|t| {
            let (pi, pj) = (
                super::contacts::position(d, t.i),
                super::contacts::position(d, t.j),
            );
            let Some(g) =
                BondGeometry::new(pi, pj, particles.radius_m[t.i], particles.radius_m[t.j])
            else {
                return ([0.0; 6], 0.0, t.state);
            };
            // Current geometry: the gap is the centre distance minus the radii.
            let gap = g.length_m - g.radius_i_m - g.radius_j_m;
            let (r, next) = law.response(gap, t.shear_m, t.state);
            (on_particles(&g, r.normal_n, r.shear_n), r.stored_j, next)
        })
        .collect();
    let mut strain_j = 0.0;
    for (t, (f, stored, next)) in d.detector.touches.iter().zip(found) {
        out.add(t.i, t.j, &f);
        strain_j += stored;
        states.push(next);
    }
    Totals {
        strain_j,
        ..Totals::default()
    }
}

//! The explicit reference solver (PFC-style dynamics), one module per stage of a step:
//! [`forces`] (bonds and elements, in parallel, gathered in a fixed order so results are
//! bit-identical for any thread count), [`integrate`] (local non-viscous damping and the
//! central-difference update), [`timestep`] (the critical step from the stiffest spring and the
//! lightest particle) and [`energy`] (kinetic, strain, damage, friction and damping work).
//!
//! [`contacts`] finds new contacts on a cell grid; [`servo`] drives a specimen's load DOFs so
//! that its CMOD follows a ramp, closed loop, and keeps the boundary work.

pub mod contacts;
pub mod energy;
pub mod forces;
pub mod integrate;
pub mod lattice;
pub mod servo;
pub mod timestep;

use crate::element::{Element, ElementState};
use crate::error::{DemError, require_non_negative, require_positive};
use crate::model::Assembly;

pub use energy::Energy;

/// Maps `f` over the tasks on the rayon pool, in order, or on this thread when the pool has
/// one thread: handing each step's work to a lone worker and back costs more than a small
/// step. The results are the same either way.
pub(crate) fn map_tasks<I, T, F>(tasks: Vec<I>, f: F) -> Vec<T>
where
    I: Send,
    T: Send,
    F: Fn(I) -> T + Sync + Send,
{
    if rayon::current_num_threads() == 1 {
        tasks.into_iter().map(f).collect()
    } else {
        use rayon::prelude::*;
        tasks.into_par_iter().map(f).collect()
    }
}

/// Settings of the explicit integration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExplicitSettings {
    /// PFC's local non-viscous damping coefficient α (–), 0 for none.
    pub local_damping: f64,
    /// Viscous damping as a fraction of the critical rate 2√(k/m) of each particle (–).
    pub viscous_ratio: f64,
    /// Fraction of the critical time step used (–).
    pub safety: f64,
    /// Particle density (kg/m³).
    pub density_kg_m3: f64,
    /// Mass scaling for quasi-static runs (–, 1 for none); reported by whoever uses it.
    pub density_scale: f64,
    /// The law of contacts found automatically between unlinked particles (none: no search).
    pub contact: Option<crate::contact::FrictionalContact>,
    /// Largest fraction of the smallest radius a particle may travel in one step (–): the
    /// step shrinks below the critical one for fast particles, so nothing tunnels.
    pub max_travel: f64,
    /// Consecutive particles per block of the parallel force pass, and elements per task (–).
    /// Fixed here and not by the thread count, so every sum runs in the same order on any
    /// number of threads.
    pub block_particles: usize,
}

impl Default for ExplicitSettings {
    fn default() -> Self {
        Self {
            local_damping: 0.7,
            viscous_ratio: 0.0,
            safety: 0.8,
            density_kg_m3: 2400.0,
            density_scale: 1.0,
            contact: None,
            max_travel: 0.1,
            block_particles: 2048,
        }
    }
}

impl ExplicitSettings {
    /// Range checks naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        require_non_negative("local_damping", self.local_damping)?;
        if self.local_damping >= 1.0 {
            return Err(DemError::invalid("local_damping", "must be below 1"));
        }
        require_non_negative("viscous_ratio", self.viscous_ratio)?;
        require_positive("safety", self.safety)?;
        if self.safety > 1.0 {
            return Err(DemError::invalid("safety", "must be at most 1"));
        }
        require_positive("explicit.density_kg_m3", self.density_kg_m3)?;
        require_positive("density_scale", self.density_scale)?;
        require_positive("max_travel", self.max_travel)?;
        if self.block_particles == 0 {
            return Err(DemError::invalid("block_particles", "must be at least 1"));
        }
        if let Some(c) = &self.contact {
            c.validate("contact")?;
        }
        Ok(())
    }
}

/// Generalised DOFs of every particle as a struct of arrays: x, y, θ.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dofs {
    /// x component (m, m/s or N).
    pub x: Vec<f64>,
    /// y component.
    pub y: Vec<f64>,
    /// Rotation component (rad, rad/s or N·m).
    pub theta: Vec<f64>,
}

impl Dofs {
    /// Zeros for `n` particles.
    pub fn zeros(n: usize) -> Self {
        Self {
            x: vec![0.0; n],
            y: vec![0.0; n],
            theta: vec![0.0; n],
        }
    }

    fn bond_vector(&self, i: usize, j: usize) -> [f64; 6] {
        [
            self.x[i],
            self.y[i],
            self.theta[i],
            self.x[j],
            self.y[j],
            self.theta[j],
        ]
    }
}

/// An assembly in motion.
#[derive(Debug, Clone)]
pub struct Dynamics<'a> {
    /// Particles and linear bonds.
    pub assembly: &'a Assembly,
    /// Nonlinear elements (cohesive bonds, contacts).
    pub elements: &'a [Element],
    /// The elements in the lattice's block order.
    pub block_elements: Vec<Element>,
    /// Element history in the lattice's block order, committed every step; see
    /// [`Self::states`] for the elements' own order.
    pub element_states: Vec<ElementState>,
    /// Settings.
    pub settings: ExplicitSettings,
    /// Mass of each particle (kg).
    pub mass_kg: Vec<f64>,
    /// Polar moment of inertia of each particle (kg·m²).
    pub inertia_kg_m2: Vec<f64>,
    /// Displacement from the reference configuration.
    pub u: Dofs,
    /// Velocity at the half step.
    pub v: Dofs,
    /// DOFs held fixed (velocity kept at its value, zero unless set).
    pub fixed: Vec<[bool; 3]>,
    /// Critical damping constant 2√(k·m) of each particle's translation and rotation
    /// (N·s/m, N·m·s), for viscous damping.
    pub critical_damping: Vec<[f64; 2]>,
    /// The critical time step times the safety factor (s).
    pub dt_s: f64,
    /// The step actually taken last (s): smaller than `dt_s` when a particle is fast.
    pub last_dt_s: f64,
    /// Contact detection.
    pub detector: contacts::Detector,
    /// The smallest particle radius (m): sets the search margin and the travel limit.
    pub min_radius_m: f64,
    /// Steps taken.
    pub steps: usize,
    /// Energy account.
    pub energy: Energy,
    /// Resultant of the springs on each particle at the last step's start (N, N·m).
    pub force: Dofs,
    /// The linear bonds laid out for the force pass.
    pub lattice: lattice::Lattice,
}

impl<'a> Dynamics<'a> {
    /// An assembly at rest in its reference configuration, with the critical time step.
    pub fn new(
        assembly: &'a Assembly,
        elements: &'a [Element],
        settings: ExplicitSettings,
    ) -> Result<Self, DemError> {
        settings.validate()?;
        assembly.validate()?;
        let n = assembly.particles.len();
        let rho = settings.density_kg_m3 * settings.density_scale;
        let mass_kg: Vec<f64> = assembly
            .particles
            .radius_m
            .iter()
            .map(|r| rho * std::f64::consts::PI * r * r * assembly.thickness_m)
            .collect();
        let inertia_kg_m2 = mass_kg
            .iter()
            .zip(&assembly.particles.radius_m)
            .map(|(m, r)| 0.5 * m * r * r)
            .collect();
        let mut d = Self {
            assembly,
            elements,
            block_elements: Vec::new(),
            element_states: Vec::new(),
            settings,
            mass_kg,
            inertia_kg_m2,
            u: Dofs::zeros(n),
            v: Dofs::zeros(n),
            fixed: vec![[false; 3]; n],
            critical_damping: Vec::new(),
            dt_s: 0.0,
            last_dt_s: 0.0,
            detector: contacts::Detector::default(),
            min_radius_m: assembly
                .particles
                .radius_m
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
            steps: 0,
            energy: Energy::default(),
            force: Dofs::zeros(n),
            lattice: lattice::Lattice::new(assembly, elements, settings.block_particles),
        };
        d.block_elements = d
            .lattice
            .element_order
            .iter()
            .map(|&k| elements[k])
            .collect();
        d.element_states = d
            .block_elements
            .iter()
            .map(Element::initial_state)
            .collect();
        let stiffness = timestep::particle_stiffness(&d);
        d.critical_damping = stiffness
            .iter()
            .enumerate()
            .map(|(p, k)| {
                [
                    2.0 * (k[0] * d.mass_kg[p]).sqrt(),
                    2.0 * (k[1] * d.inertia_kg_m2[p]).sqrt(),
                ]
            })
            .collect();
        d.dt_s = timestep::critical(&d, &stiffness) * settings.safety;
        d.last_dt_s = d.dt_s;
        d.detector.linked = assembly
            .bonds
            .iter()
            .map(|b| (b.i.min(b.j), b.i.max(b.j)))
            .chain(elements.iter().map(|e| (e.i.min(e.j), e.i.max(e.j))))
            .collect();
        contacts::refresh(&mut d);
        Ok(d)
    }

    /// One step: contacts, forces at the current displacement, damping, update, energy.
    pub fn step(&mut self) {
        contacts::refresh(self);
        self.last_dt_s = timestep::limited(self);
        let totals = forces::update(self);
        let force = std::mem::take(&mut self.force);
        let moved = integrate::advance(self, &force);
        self.force = force;
        contacts::accumulate_shear(self);
        energy::account(self, totals, moved);
        self.steps += 1;
    }

    /// The element states in the elements' own order.
    pub fn states(&self) -> Vec<ElementState> {
        self.lattice.in_element_order(&self.element_states)
    }

    /// Total linear momentum (kg·m/s).
    pub fn momentum(&self) -> [f64; 2] {
        let mut p = [0.0; 2];
        for k in 0..self.mass_kg.len() {
            p[0] += self.mass_kg[k] * self.v.x[k];
            p[1] += self.mass_kg[k] * self.v.y[k];
        }
        p
    }
}

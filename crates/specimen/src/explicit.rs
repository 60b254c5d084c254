//! A scene on the explicit reference level: the same model as the quasi-static levels (one
//! implementation of the bond laws), moved by PFC-style dynamics with the pins or loading nose
//! under servo control of the CMOD.

use fracfit_dem::DemError;
use fracfit_dem::explicit::servo::{self, Rig, ServoRecord, ServoSettings, ServoStop};
use fracfit_dem::explicit::{Dynamics, ExplicitSettings};
use fracfit_dem::quasi_static::{Record, Run, StopReason};
use serde::Serialize;

use crate::model::Model;
use crate::scene::Scene;
use crate::units::mm;

/// What the explicit level reports beyond the common summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ExplicitInfo {
    /// Steps taken.
    pub time_steps: usize,
    /// Time step (s).
    pub dt_s: f64,
    /// Largest kinetic over strain energy over the run; `None` when the run ended before the
    /// indicator counts (ten record intervals of CMOD).
    pub kinetic_to_strain_max: Option<f64>,
    /// Largest kinetic over strain energy before the peak (the quasi-static indicator).
    pub kinetic_to_strain_max_pre_peak: Option<f64>,
    /// Largest |boundary work − (kinetic + strain + damage + friction + damping)| over the
    /// boundary work.
    pub energy_balance_error: f64,
    /// Energy taken out by damping at the end (J).
    pub damping_j: f64,
    /// Kinetic energy at the end (J).
    pub kinetic_j: f64,
    /// Density scaling used (–).
    pub density_scale: f64,
    /// Simulated time (s), with the density scaling.
    pub simulated_time_s: f64,
}

/// Runs `model` of `scene` explicitly.
pub fn run(
    scene: &Scene,
    model: &Model,
    progress: &mut dyn FnMut(&servo::ServoProgress),
) -> Result<(Run, ExplicitInfo), DemError> {
    let x = &scene.explicit;
    // New contacts between particles get the stiffest bond's springs.
    let contact = x.detect_contacts.then(|| {
        let (kn, ks) = model
            .assembly
            .bonds
            .iter()
            .fold((0.0, 0.0), |(a, b), bond| {
                (
                    f64::max(a, bond.springs.kn_n_per_m),
                    f64::max(b, bond.springs.ks_n_per_m),
                )
            });
        fracfit_dem::contact::FrictionalContact {
            kn_n_per_m: kn,
            ks_n_per_m: ks,
            friction: scene.material.friction,
            gap_m: 0.0,
        }
    });
    let settings = ExplicitSettings {
        local_damping: x.local_damping,
        viscous_ratio: 0.0,
        safety: x.safety,
        density_kg_m3: scene.material.density_kg_m3,
        density_scale: x.density_scale,
        contact,
        max_travel: 0.1,
        ..ExplicitSettings::default()
    };
    let mut d = Dynamics::new(&model.assembly, &model.elements, settings)?;
    let rig = Rig {
        constraints: &model.constraints,
        load_group: model.load_group,
        gauge: &model.gauge,
    };
    let servo_settings = ServoSettings {
        cmod_per_step_m: 1e-6 * x.cmod_per_step_um,
        gain: x.servo_gain,
        max_cmod_m: mm(scene.loading.max_cmod_mm),
        stop_force_n: scene.loading.stop_force_n,
        max_steps: x.max_steps,
        record_every_m: mm(x.record_every_mm),
    };
    let out = servo::run(&mut d, &rig, &servo_settings, progress)?;
    let last = out.records.last().copied().unwrap_or_default();
    let info = ExplicitInfo {
        time_steps: out.steps,
        dt_s: out.dt_s,
        kinetic_to_strain_max: out.kinetic_to_strain_max,
        kinetic_to_strain_max_pre_peak: out.kinetic_to_strain_max_pre_peak,
        energy_balance_error: out.energy_balance_error,
        damping_j: last.energy.damping_j,
        kinetic_j: last.energy.kinetic_j,
        density_scale: x.density_scale,
        simulated_time_s: out.steps as f64 * out.dt_s,
    };
    let free = d.fixed.iter().flatten().filter(|f| !**f).count();
    let run = Run {
        records: out.records.iter().map(record).collect(),
        iterations: 0,
        factorisations: 0,
        stop: match out.stop {
            ServoStop::StopForce => StopReason::StopForce,
            ServoStop::MaxCmod => StopReason::MaxCmod,
            ServoStop::MaxSteps => StopReason::MaxSteps,
        },
        states: d.states(),
        displacement: Vec::new(),
        unknowns: free,
        failures: out.failures,
        // The servo holds the CMOD: a snap-back is a dynamic jump here, not a traced path.
        snap_backs: Vec::new(),
        followed_steps: 0,
        residuals_n: Vec::new(),
        switches: Default::default(),
    };
    Ok((run, info))
}

/// A servo record as a quasi-static one (boundary work as the external work).
pub fn record(r: &ServoRecord) -> Record {
    Record {
        cmod_m: r.cmod_m,
        force_n: r.force_n,
        load_point_m: r.load_point_m,
        external_work_j: r.boundary_work_j,
        stored_j: r.energy.strain_j,
        dissipated_j: r.energy.dissipated_j,
        friction_j: r.energy.friction_j,
        viscous_j: 0.0,
        failed_bonds: r.failed_bonds,
        iterations: 0,
    }
}

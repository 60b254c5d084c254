//! Servo-controlled loading, as in the lab: the load group's DOFs (pins, loading nose) move so
//! that the CMOD gauge follows a prescribed ramp, closed loop. Each step the servo asks for the
//! ramp's CMOD increment plus a fraction of the lag behind the ramp — capped at one more ramp
//! increment either way, because the gauge answers the pins only after a wave has crossed the
//! specimen — and moves the load point by that much (the correction absorbs the ratio of CMOD
//! to load-point opening, about 1.34 in the DC(T)). Forces are reported as means over each
//! record interval.
//!
//! The load P is the force the driver applies to hold the load DOFs to their motion, conjugate
//! to the load-point opening Δ; the boundary work is ∫P dΔ over the steps, and the energy
//! balance compares it with kinetic + strain + damage + friction + damping.

use super::{Dynamics, Energy};
use crate::DOFS_PER_PARTICLE;
use crate::constraints::{Constraints, Dof, GroupId};
use crate::element::{Element, ElementState};
use crate::error::{DemError, require_positive};
use crate::quasi_static::{Failure, GaugeTerm};

/// What the servo drives.
#[derive(Debug, Clone, Copy)]
pub struct Rig<'a> {
    /// Supports (prescribed DOFs are held at zero velocity) and ties.
    pub constraints: &'a Constraints,
    /// The tied group the servo moves.
    pub load_group: GroupId,
    /// The CMOD gauge.
    pub gauge: &'a [GaugeTerm],
}

/// Servo and stopping settings (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoSettings {
    /// CMOD increment of the ramp per step (m).
    pub cmod_per_step_m: f64,
    /// Fraction of the lag behind the ramp made up each step (–).
    pub gain: f64,
    /// Stop at this CMOD (m).
    pub max_cmod_m: f64,
    /// Stop once the post-peak force falls below this (N).
    pub stop_force_n: f64,
    /// Safety cap on steps.
    pub max_steps: usize,
    /// Record the curve every this much CMOD (m).
    pub record_every_m: f64,
}

impl ServoSettings {
    /// Range checks naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        require_positive("cmod_per_step", self.cmod_per_step_m)?;
        require_positive("servo_gain", self.gain)?;
        require_positive("max_cmod", self.max_cmod_m)?;
        require_positive("stop_force", self.stop_force_n)?;
        require_positive("record_every", self.record_every_m)?;
        if self.gain > 1.0 {
            return Err(DemError::invalid("servo_gain", "must be at most 1"));
        }
        Ok(())
    }
}

/// One point of the explicit curve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoRecord {
    /// Step.
    pub step: usize,
    /// CMOD (m).
    pub cmod_m: f64,
    /// Load P (N).
    pub force_n: f64,
    /// Load-point opening Δ (m).
    pub load_point_m: f64,
    /// Boundary work ∫P dΔ so far (J).
    pub boundary_work_j: f64,
    /// The energy account.
    pub energy: Energy,
    /// Failed cohesive bonds.
    pub failed_bonds: usize,
}

impl ServoRecord {
    /// |boundary work − everything accounted for| over the boundary work (0 before any).
    pub fn energy_balance_error(&self) -> f64 {
        if self.boundary_work_j <= 0.0 {
            return 0.0;
        }
        (self.boundary_work_j - self.energy.total_j()).abs() / self.boundary_work_j
    }
}

/// Why the run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoStop {
    /// Post-peak force below the stop force.
    StopForce,
    /// Maximum CMOD reached.
    MaxCmod,
    /// Step cap reached.
    MaxSteps,
}

/// A finished servo-controlled run.
#[derive(Debug, Clone)]
pub struct ServoRun {
    /// The curve and energies, every `record_every_m` of CMOD.
    pub records: Vec<ServoRecord>,
    /// Steps taken.
    pub steps: usize,
    /// Time step (s).
    pub dt_s: f64,
    /// Largest kinetic over strain energy before the peak; `None` if the run ended before
    /// the indicator counts (ten record intervals of CMOD, past the start-up transient).
    pub kinetic_to_strain_max_pre_peak: Option<f64>,
    /// Largest kinetic over strain energy over the run (`None` as above).
    pub kinetic_to_strain_max: Option<f64>,
    /// Largest energy balance error over the records.
    pub energy_balance_error: f64,
    /// Why it stopped.
    pub stop: ServoStop,
    /// Bond failures, located at the record where they were seen.
    pub failures: Vec<Failure>,
}

/// Progress of a servo run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoProgress {
    /// Fraction of the way to the maximum CMOD or past the peak to the stop force (0–1).
    pub fraction: f64,
    /// The last record.
    pub record: ServoRecord,
}

fn component(v: &mut super::Dofs, c: usize) -> &mut Vec<f64> {
    match c {
        0 => &mut v.x,
        1 => &mut v.y,
        _ => &mut v.theta,
    }
}

fn value(v: &super::Dofs, p: usize, c: usize) -> f64 {
    match c {
        0 => v.x[p],
        1 => v.y[p],
        _ => v.theta[p],
    }
}

/// Holds the prescribed DOFs (at zero velocity) and returns the load group's as
/// (particle, component, factor).
fn rig_up(d: &mut Dynamics<'_>, rig: &Rig<'_>) -> Result<Vec<(usize, usize, f64)>, DemError> {
    let mut tied = Vec::new();
    for (k, dof) in rig.constraints.dofs().iter().enumerate() {
        let (p, c) = (k / DOFS_PER_PARTICLE, k % DOFS_PER_PARTICLE);
        match *dof {
            Dof::Free => {}
            Dof::Prescribed(v) if v != 0.0 => {
                return Err(DemError::invalid(
                    "constraints",
                    "the explicit solver holds prescribed DOFs at zero only",
                ));
            }
            Dof::Prescribed(_) => d.fixed[p][c] = true,
            Dof::Tied { group, factor } if group == rig.load_group.0 => {
                d.fixed[p][c] = true;
                tied.push((p, c, factor));
            }
            Dof::Tied { .. } => {
                return Err(DemError::invalid(
                    "constraints",
                    "the explicit solver drives one tied group, the load",
                ));
            }
        }
    }
    if tied.is_empty() {
        return Err(DemError::invalid(
            "load_group",
            "no DOF is tied to the load group",
        ));
    }
    Ok(tied)
}

fn failed(elements: &[Element], states: &[ElementState]) -> Vec<bool> {
    elements
        .iter()
        .zip(states)
        .map(|(e, s)| e.is_failed(s))
        .collect()
}

/// Runs the servo-controlled test from rest to a stop.
pub fn run(
    d: &mut Dynamics<'_>,
    rig: &Rig<'_>,
    settings: &ServoSettings,
    progress: &mut dyn FnMut(&ServoProgress),
) -> Result<ServoRun, DemError> {
    settings.validate()?;
    let tied = rig_up(d, rig)?;
    let gauge = |d: &Dynamics<'_>| -> f64 {
        rig.gauge
            .iter()
            .map(|t| t.coefficient * value(&d.u, t.particle, t.component as usize))
            .sum()
    };
    let mut records = vec![ServoRecord::default()];
    let mut was_failed = failed(d.elements, &d.states());
    let mut failures = Vec::new();
    let (mut delta_m, mut work_j, mut peak_n) = (0.0_f64, 0.0, 0.0_f64);
    let (mut ks_pre, mut ks_all) = (None::<f64>, None::<f64>);
    let raise = |slot: &mut Option<f64>, v: f64| *slot = Some(slot.map_or(v, |m| m.max(v)));
    let mut next_record_m = settings.record_every_m;
    let mut target_m = 0.0;
    let mut interval = (0.0_f64, 0usize);
    let mut peak_passed = false;
    let stop = loop {
        if d.steps >= settings.max_steps {
            break ServoStop::MaxSteps;
        }
        if d.u.x.iter().any(|v| !v.is_finite()) {
            return Err(DemError::NonFinite { dof: 0 });
        }
        let cmod_m = gauge(d);
        target_m += settings.cmod_per_step_m;
        let ramp = settings.cmod_per_step_m;
        let lag = (settings.gain * (target_m - cmod_m)).clamp(-ramp, ramp);
        let wanted_m = ramp + lag;
        let dt = d.dt_s;
        let v_load = wanted_m / dt;
        for &(p, c, factor) in &tied {
            component(&mut d.v, c)[p] = factor * v_load;
        }
        d.step();
        let step_dt = d.last_dt_s;
        // P: the force the driver applies to hold the load DOFs (minus the springs' on them).
        let force_n: f64 = tied
            .iter()
            .map(|&(p, c, factor)| -factor * value(&d.force, p, c))
            .sum();
        delta_m += v_load * step_dt;
        work_j += force_n * v_load * step_dt;
        interval.0 += force_n;
        interval.1 += 1;
        let cmod_m = gauge(d);
        let e = d.energy;
        // The gauge can lag the ramp; it must pass the next record point to record.
        if cmod_m < next_record_m && cmod_m < settings.max_cmod_m && d.steps < settings.max_steps {
            // The start-up transient (strain still near zero) is not a quasi-static measure:
            // the indicator counts from ten record intervals of CMOD on.
            let counted = cmod_m >= 10.0 * settings.record_every_m;
            if counted {
                raise(&mut ks_all, e.kinetic_to_strain());
            }
            if counted && !peak_passed {
                raise(&mut ks_pre, e.kinetic_to_strain());
            }
            continue;
        }
        let force_n = interval.0 / interval.1 as f64;
        interval = (0.0, 0);
        peak_n = peak_n.max(force_n);
        let counted = cmod_m >= 10.0 * settings.record_every_m;
        // A dip of the start-up transient is not the peak: it would end the pre-peak count
        // before it began.
        peak_passed |= counted && force_n < 0.99 * peak_n;
        if counted {
            raise(&mut ks_all, e.kinetic_to_strain());
        }
        if counted && !peak_passed {
            raise(&mut ks_pre, e.kinetic_to_strain());
        }
        let past_peak = peak_n > settings.stop_force_n && force_n < peak_n;
        let done_force = past_peak && force_n < settings.stop_force_n;
        let done_cmod = cmod_m >= settings.max_cmod_m;
        {
            next_record_m = cmod_m + settings.record_every_m;
            let states = d.states();
            let now_failed = failed(d.elements, &states);
            for (k, (a, b)) in was_failed.iter().zip(&now_failed).enumerate() {
                if *b && !*a {
                    failures.push(Failure {
                        element: k,
                        step: d.steps,
                        cmod_m,
                        force_n,
                        shear_share: match states[k] {
                            ElementState::Cohesive(s) => s.shear_share_at_failure,
                            ElementState::Contact(_) => 0.0,
                        },
                    });
                }
            }
            let record = ServoRecord {
                step: d.steps,
                cmod_m,
                force_n,
                load_point_m: delta_m,
                boundary_work_j: work_j,
                energy: e,
                failed_bonds: now_failed.iter().filter(|f| **f).count(),
            };
            was_failed = now_failed;
            records.push(record);
            let fraction = if past_peak {
                ((peak_n - force_n) / (peak_n - settings.stop_force_n))
                    .max(cmod_m / settings.max_cmod_m)
            } else {
                cmod_m / settings.max_cmod_m
            };
            progress(&ServoProgress {
                fraction: fraction.clamp(0.0, 1.0),
                record,
            });
        }
        if done_force {
            break ServoStop::StopForce;
        }
        if done_cmod {
            break ServoStop::MaxCmod;
        }
    };
    let energy_balance_error = records
        .iter()
        .filter(|r| r.boundary_work_j > 1e-3 * work_j)
        .map(ServoRecord::energy_balance_error)
        .fold(0.0, f64::max);
    Ok(ServoRun {
        records,
        steps: d.steps,
        dt_s: d.dt_s,
        kinetic_to_strain_max_pre_peak: ks_pre,
        kinetic_to_strain_max: ks_all,
        energy_balance_error,
        stop,
        failures,
    })
}

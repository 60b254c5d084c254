//! What a finished run reports: the JSON summary of `fracfit simulate` and of a simulation job.

use fracfit_dem::reduced;
use serde::Serialize;

use crate::microstructure::PhaseCounts;
use crate::post::crack::CrackSummary;

/// Energy terms at the end of the run (J).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EnergySummary {
    /// External work ∫P dΔ.
    pub external_work_j: f64,
    /// Elastic energy stored.
    pub stored_j: f64,
    /// Dissipated by bond damage.
    pub dissipated_j: f64,
    /// Dissipated by friction.
    pub friction_j: f64,
    /// Dissipated by a viscoelastic bulk's dashpots (absent for an elastic bulk).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub viscous_j: Option<f64>,
}

/// The test conditions of a viscoelastic bulk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ViscoelasticSummary {
    /// Test temperature (°C); absent, the shift's reference temperature.
    pub temperature_c: Option<f64>,
    /// CMOD rate (mm/s).
    pub cmod_rate_mm_per_s: f64,
    /// Shift factor a_T at the test temperature (–): the relaxation times were multiplied
    /// by it.
    pub shift_factor: f64,
    /// Glassy modulus E∞ + ΣEᵢ (GPa).
    pub glassy_modulus_gpa: f64,
    /// Equilibrium modulus E∞ (GPa).
    pub equilibrium_modulus_gpa: f64,
    /// The relaxation modulus at the test's time to the peak, E(t_peak) at the test
    /// temperature (GPa): the modulus an elastic run would need to peak alike, roughly.
    pub modulus_at_peak_time_gpa: f64,
}

/// The JSON summary of `fracfit simulate`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// `"dct"` or `"seb"`.
    pub specimen: String,
    /// Solver level and iteration: `"quasi-static full, secant"` (or `", Newton"`, with where
    /// `"auto"` handed steps to the secant iteration), `"quasi-static reduced"`, `"explicit"`.
    pub solver: String,
    /// One-time setup (condensation) of the reduced level (s); 0 for the full level.
    pub setup_s: f64,
    /// Runs of the reduced level (more than one when the region grew).
    pub growth_rounds: usize,
    /// Largest force over strength of the condensed bonds that could fail (a growing
    /// region, or the lazy level's elements outside its iterated set at the end of each
    /// step); below 1 the reduction is exact for them.
    pub max_utilisation_outside: Option<f64>,
    /// Lazy level: iterated elements, redone steps, column solves and their time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lazy: Option<LazySummary>,
    /// A viscoelastic bulk's temperature, rate and moduli (absent for an elastic scene).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub viscoelastic: Option<ViscoelasticSummary>,
    /// Fracture region.
    pub fracture_region: String,
    /// Packing arrangement.
    pub arrangement: String,
    /// Particle radius the specimen was packed with (mm): the scene's, or for the SE(B) that
    /// radius fitted to the ligament (within 1/(2n + 1) of it, n the levels across it).
    pub radius_mm: f64,
    /// Specimen particles.
    pub particles: usize,
    /// Bonds (elastic and cohesive).
    pub bonds: usize,
    /// Cohesive bonds.
    pub cohesive_bonds: usize,
    /// Bonds per phase (`"homogeneous"`, or `"aggregate"`, `"mastic"`, `"interface"`).
    pub bonds_by_phase: std::collections::BTreeMap<String, usize>,
    /// Particles per phase, voids and aggregates placed (heterogeneous scenes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phases: Option<PhaseCounts>,
    /// Crack statistics: failures per phase and mode, main crack, microcracks, tortuosity.
    pub crack: CrackSummary,
    /// Failed bonds at the end.
    pub failed_bonds: usize,
    /// Unknowns solved for.
    pub unknowns: usize,
    /// Peak force (N).
    pub peak_force_n: f64,
    /// CMOD at the peak (mm).
    pub cmod_at_peak_mm: f64,
    /// Last CMOD (mm).
    pub final_cmod_mm: f64,
    /// Force at the end (N).
    pub final_force_n: f64,
    /// ∫P dCMOD over the ligament area (J/m²), the ASTM D7313 figure.
    pub fracture_energy_astm_j_m2: f64,
    /// ∫P dΔ over the ligament area (J/m²): the external work per crack area.
    pub work_of_fracture_j_m2: f64,
    /// The Gf given (J/m²): the material's, or the mastic's in a heterogeneous scene.
    pub input_fracture_energy_j_m2: f64,
    /// Largest relative energy imbalance over the steps.
    pub energy_balance_error: f64,
    /// Energy at the end.
    pub energy: EnergySummary,
    /// Explicit level: steps taken.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_steps: Option<usize>,
    /// Explicit level: time step (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt_s: Option<f64>,
    /// Explicit level: largest kinetic over strain energy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinetic_to_strain_max: Option<f64>,
    /// Explicit level: the rest of what it reports (pre-peak indicator, damping, time).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub explicit: Option<crate::explicit::ExplicitInfo>,
    /// Ligament length (mm).
    pub ligament_mm: f64,
    /// Converged steps.
    pub steps: usize,
    /// Total iterations.
    pub iterations: usize,
    /// Factorisations of the iteration matrix.
    pub factorisations: usize,
    /// Why the run stopped.
    pub stop_reason: String,
    /// The solver error the run stopped on after its last converged step (everything here is
    /// up to that step); absent when the run finished.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Lab test time at the scene's CMOD rate (s).
    pub test_duration_s: f64,
    /// Wall time (s).
    pub wall_s: f64,
    /// [[cmod_mm, force_n], ...]: what a CMOD-controlled machine records, CMOD never
    /// falling (a snap-back is a drop at one CMOD).
    pub curve: Vec<[f64; 2]>,
    /// [[displacement_mm, force_n], ...]: pin opening (DC(T)) or mid-span deflection (SE(B)),
    /// at the points of `curve`.
    pub curve_load_point: Vec<[f64; 2]>,
    /// Steps taken under path following (where CMOD control could not go on).
    pub followed_steps: usize,
    /// Every snap-back of the traced path: a jump of `curve`.
    pub snap_backs: Vec<SnapBackSummary>,
    /// [[cmod_mm, force_n], ...]: the traced equilibrium path, CMOD falling through each
    /// snap-back; only when there is one (else it is `curve`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub traced_curve: Vec<[f64; 2]>,
}

/// A snap-back (`summary.snap_backs`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SnapBackSummary {
    /// Step of the traced path where the CMOD turned back.
    pub step: usize,
    /// CMOD of the jump (mm).
    pub cmod_mm: f64,
    /// Force before the jump (N).
    pub force_before_n: f64,
    /// Force after it (N).
    pub force_after_n: f64,
    /// Energy the bonds dissipate across it on the traced path (J).
    pub released_j: f64,
}

impl From<fracfit_dem::quasi_static::SnapBack> for SnapBackSummary {
    fn from(s: fracfit_dem::quasi_static::SnapBack) -> Self {
        Self {
            step: s.step,
            cmod_mm: 1e3 * s.cmod_m,
            force_before_n: s.force_before_n,
            force_after_n: s.force_after_n,
            released_j: s.released_j,
        }
    }
}

/// What the lazy level reports (`summary.lazy`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LazySummary {
    /// Elements iterated at the end (contacts included).
    pub iterated_elements: usize,
    /// Steps redone because an element outside the set passed the activation threshold.
    pub redone_steps: usize,
    /// Solves with K0 that made the columns of joining elements.
    pub column_solves: usize,
    /// Wall time of those solves (s).
    pub activation_s: f64,
}

impl From<reduced::LazyReport> for LazySummary {
    fn from(r: reduced::LazyReport) -> Self {
        Self {
            iterated_elements: r.iterated_elements,
            redone_steps: r.redone_steps,
            column_solves: r.column_solves,
            activation_s: r.activation_s,
        }
    }
}

//! A scene's viscoelastic bulk: the material's series, or one per phase of a heterogeneous
//! scene, at the test's temperature and rate, and the limits of where it runs.

use fracfit_dem::viscoelastic::Prony;
use fracfit_dem::viscoelastic::bulk::{BulkGroup, BulkSpec};

use super::{FractureRegion, Scene, SceneError, SolverLevel};
use crate::viscoelastic::{MATERIAL_FIELD, ViscoelasticSpec};

impl Scene {
    /// The viscoelastic bulk the driver runs at the test's temperature and rate, if the
    /// material (or, in a heterogeneous scene, a phase) has one. A heterogeneous bulk's
    /// groups are the phases in the order of [`crate::microstructure::Phases::named`], a
    /// phase without a series elastic; its bonds' groups come with the model
    /// ([`crate::model::Model::bulk_groups`]).
    pub fn bulk(&self) -> Result<Option<BulkSpec>, SceneError> {
        let rate_m_per_s = 1e-3 * self.loading.cmod_rate_mm_per_s;
        let t = self.loading.temperature_c;
        let Some(micro) = &self.microstructure else {
            return self
                .material
                .viscoelastic
                .as_ref()
                .map(|v| {
                    let group = v.group(MATERIAL_FIELD, t, self.reference_modulus_gpa())?;
                    Ok(BulkSpec::uniform(
                        group.prony,
                        group.reference_pa,
                        rate_m_per_s,
                    ))
                })
                .transpose();
        };
        if micro
            .phases
            .named()
            .iter()
            .all(|(_, p)| p.viscoelastic.is_none())
        {
            return Ok(None);
        }
        let groups = micro
            .phases
            .named()
            .iter()
            .map(|(name, p)| {
                let field = format!("microstructure.phases.{name}");
                let Some(v) = &p.viscoelastic else {
                    // Scale 1 and no history: the springs as built.
                    return Ok(BulkGroup {
                        prony: Prony::elastic(1.0),
                        reference_pa: 1.0,
                    });
                };
                let e = p.youngs_modulus_gpa.ok_or_else(|| {
                    SceneError::field(
                        format!("{field}.youngs_modulus_gpa"),
                        "a phase with a viscoelastic series states the modulus its springs are built with",
                    )
                })?;
                v.group(&format!("{field}.viscoelastic"), t, e)
            })
            .collect::<Result<_, SceneError>>()?;
        Ok(Some(BulkSpec {
            groups,
            bond_groups: Vec::new().into(),
            cmod_rate_m_per_s: rate_m_per_s,
        }))
    }

    /// The series of the matrix, where the scene's summary reads the test's moduli: the
    /// material's, or in a heterogeneous scene the mastic's (else the first phase's that has
    /// one), with where the scene holds it.
    pub fn matrix_viscoelastic(&self) -> Option<(&ViscoelasticSpec, String)> {
        let Some(micro) = &self.microstructure else {
            return self
                .material
                .viscoelastic
                .as_ref()
                .map(|v| (v, MATERIAL_FIELD.to_string()));
        };
        let p = &micro.phases;
        [
            ("mastic", &p.mastic),
            ("interface", &p.interface),
            ("aggregate", &p.aggregate),
        ]
        .into_iter()
        .find_map(|(name, p)| {
            let field = format!("microstructure.phases.{name}.viscoelastic");
            p.viscoelastic.as_ref().map(|v| (v, field))
        })
    }

    /// Every series of the scene: the material's, or each phase's.
    pub fn viscoelastic_mut(&mut self) -> Vec<&mut ViscoelasticSpec> {
        match &mut self.microstructure {
            Some(micro) => micro
                .phases
                .named_mut()
                .into_iter()
                .filter_map(|(_, p)| p.viscoelastic.as_mut())
                .collect(),
            None => self.material.viscoelastic.iter_mut().collect(),
        }
    }

    /// A viscoelastic bulk's limits: the material's series in a homogeneous scene, the
    /// phases' in a heterogeneous one, on the ligament, on the full or reduced level (the
    /// ones that step it in time), valid series and shifts.
    pub(super) fn validate_bulk(&self) -> Result<(), SceneError> {
        if let Some(t) = self.loading.temperature_c
            && !(t.is_finite() && t > -273.15)
        {
            return Err(SceneError::field(
                "loading.temperature_c",
                format!("must be a temperature above absolute zero (°C), got {t}"),
            ));
        }
        if self.microstructure.is_some() && self.material.viscoelastic.is_some() {
            return Err(SceneError::field(
                MATERIAL_FIELD,
                "a heterogeneous scene's bulk is per phase: give microstructure.phases.<phase>.viscoelastic",
            ));
        }
        if self.matrix_viscoelastic().is_none() {
            return Ok(());
        }
        let why = if self.fracture_region != FractureRegion::Ligament {
            Some((
                "fracture_region",
                "a viscoelastic bulk needs bonds that stay intact: use \"ligament\"",
            ))
        } else if !matches!(
            self.solver.level,
            SolverLevel::Auto | SolverLevel::Full | SolverLevel::Reduced
        ) {
            Some((
                "solver.level",
                "a viscoelastic bulk runs on the full and reduced levels: use \"auto\", \"full\" or \"reduced\"",
            ))
        } else {
            None
        };
        if let Some((field, reason)) = why {
            return Err(SceneError::field(field, reason));
        }
        self.bulk().map(|_| ())
    }
}

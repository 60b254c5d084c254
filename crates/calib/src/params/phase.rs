//! A phase's own parameters in a heterogeneous scene: `mastic.strength`,
//! `interface.fracture_energy`, … (the global parameters scale every phase instead).

use serde::{Deserialize, Serialize};

use fracfit_specimen::microstructure::{PhaseSpec, Phases};

use super::Param;
use crate::CalibError;

/// A phase of the microfabric.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseName {
    /// Aggregate–aggregate bonds.
    Aggregate,
    /// Mastic–mastic bonds.
    Mastic,
    /// Aggregate–mastic bonds.
    Interface,
}

/// A phase's fitted quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseValue {
    /// Tensile strength (MPa).
    Strength,
    /// Fracture energy (J/m²).
    FractureEnergy,
    /// Young's modulus (GPa); only where the phase states its own.
    YoungsModulus,
}

impl PhaseName {
    /// Every phase, in the scene's order.
    pub const ALL: [Self; 3] = [Self::Aggregate, Self::Mastic, Self::Interface];

    pub(super) fn parse(text: &str) -> Option<Self> {
        match text {
            "aggregate" => Some(Self::Aggregate),
            "mastic" => Some(Self::Mastic),
            "interface" => Some(Self::Interface),
            _ => None,
        }
    }

    pub(super) fn of(self, phases: &Phases) -> &PhaseSpec {
        match self {
            Self::Aggregate => &phases.aggregate,
            Self::Mastic => &phases.mastic,
            Self::Interface => &phases.interface,
        }
    }

    pub(super) fn of_mut(self, phases: &mut Phases) -> &mut PhaseSpec {
        match self {
            Self::Aggregate => &mut phases.aggregate,
            Self::Mastic => &mut phases.mastic,
            Self::Interface => &mut phases.interface,
        }
    }
}

impl PhaseValue {
    /// Every quantity, in key order.
    pub const ALL: [Self; 3] = [Self::Strength, Self::FractureEnergy, Self::YoungsModulus];

    pub(super) fn parse(text: &str) -> Option<Self> {
        match text {
            "strength" | "strength_mpa" => Some(Self::Strength),
            "fracture_energy" | "fracture_energy_j_m2" => Some(Self::FractureEnergy),
            "youngs_modulus" | "youngs_modulus_gpa" => Some(Self::YoungsModulus),
            _ => None,
        }
    }

    /// The global parameter this quantity scales in every phase.
    pub(super) fn global(self) -> Param {
        match self {
            Self::Strength => Param::Strength,
            Self::FractureEnergy => Param::FractureEnergy,
            Self::YoungsModulus => Param::YoungsModulus,
        }
    }
}

/// `phase.quantity` keys, one static string each (results and requests use them).
pub(super) const PHASE_KEYS: [[&str; 3]; 3] = [
    [
        "aggregate.strength_mpa",
        "aggregate.fracture_energy_j_m2",
        "aggregate.youngs_modulus_gpa",
    ],
    [
        "mastic.strength_mpa",
        "mastic.fracture_energy_j_m2",
        "mastic.youngs_modulus_gpa",
    ],
    [
        "interface.strength_mpa",
        "interface.fracture_energy_j_m2",
        "interface.youngs_modulus_gpa",
    ],
];

/// Parses `phase.quantity` (`mastic.strength`, `interface.fracture_energy_j_m2`, …).
pub(super) fn parse_phase(name: &str) -> Result<Option<Param>, CalibError> {
    let Some((phase, value)) = name.split_once('.') else {
        return Ok(None);
    };
    let phase = PhaseName::parse(phase).ok_or_else(|| {
        CalibError::field(
            "fit",
            format!("unknown phase '{phase}' in '{name}' (use aggregate, mastic, interface)"),
        )
    })?;
    let value = PhaseValue::parse(value).ok_or_else(|| {
        CalibError::field(
            "fit",
            format!(
                "unknown phase quantity '{value}' in '{name}' (use strength, \
                 fracture_energy, youngs_modulus)"
            ),
        )
    })?;
    Ok(Some(Param::Phase(phase, value)))
}

#[cfg(test)]
mod tests {
    use super::super::Space;
    use super::*;
    use fracfit_specimen::scene::Scene;

    #[test]
    fn a_phase_value_moves_that_phase_alone() {
        let text = include_str!("../../../../examples/dct_heterogeneous_case2.json");
        let mut scene = Scene::parse(text, &[]).expect("scene");
        let fit = Param::parse_list("mastic.strength,interface.fracture_energy_j_m2")
            .expect("phase names");
        assert_eq!(fit[0].key(), "mastic.strength_mpa");
        assert_eq!(fit[1].key(), "interface.fracture_energy_j_m2");
        fit[0].set(&mut scene, 3.0);
        fit[1].set(&mut scene, 200.0);
        let p = &scene.microstructure.as_ref().expect("phases").phases;
        assert_eq!(
            (p.mastic.strength_mpa, p.interface.strength_mpa),
            (3.0, 2.11)
        );
        assert_eq!(p.interface.fracture_energy_j_m2, 200.0);
        assert_eq!(p.mastic.fracture_energy_j_m2, 300.0);
        assert_eq!(fit[0].get(&scene), 3.0);
        Space::new(&scene, &fit, &Default::default()).expect("a heterogeneous scene takes them");
    }

    #[test]
    fn bad_phase_names_and_scenes_without_the_phase_name_the_field() {
        for (list, needle) in [
            ("binder.strength", "unknown phase 'binder'"),
            ("mastic.toughness", "unknown phase quantity 'toughness'"),
            (
                "strength,mastic.strength",
                "cannot be fitted with mastic.strength_mpa",
            ),
        ] {
            let e = Param::parse_list(list).expect_err(list);
            let text = e.to_string();
            assert!(
                text.starts_with("fit: ") && text.contains(needle),
                "{list}: {text}"
            );
        }
        let homogeneous = Scene::default();
        let fit = Param::parse_list("mastic.strength").expect("parses");
        let e = Space::new(&homogeneous, &fit, &Default::default()).expect_err("homogeneous");
        assert!(e.to_string().contains("needs a heterogeneous scene"), "{e}");
        let text = include_str!("../../../../examples/dct_heterogeneous_case2.json");
        let mut scene = Scene::parse(text, &[]).expect("scene");
        if let Some(m) = scene.microstructure.as_mut() {
            m.phases.interface.youngs_modulus_gpa = None;
        }
        let fit = Param::parse_list("interface.youngs_modulus").expect("parses");
        let e = Space::new(&scene, &fit, &Default::default()).expect_err("no own modulus");
        assert!(e.to_string().contains("not stated in the scene"), "{e}");
    }
}

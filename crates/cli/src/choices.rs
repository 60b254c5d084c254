//! The values of the CLI's choice flags, as `clap::ValueEnum`s so that `--help` lists them and
//! a wrong value is refused naming the flag and the values it takes.

use clap::ValueEnum;
use fracfit_calib::curve::Filter;
use fracfit_calib::{ForceUnit, Method};
use fracfit_specimen::scene::SolverLevel;

/// `calibrate --optimizer`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Optimizer {
    /// Levenberg–Marquardt on a finite-difference Jacobian.
    Lm,
    /// Nelder–Mead simplex (`nelder-mead`, the older spelling, is read too).
    #[value(name = "nelder_mead", alias = "nelder-mead")]
    NelderMead,
}

impl Optimizer {
    /// The library's optimiser.
    pub fn method(self) -> Method {
        match self {
            Self::Lm => Method::Lm,
            Self::NelderMead => Method::NelderMead,
        }
    }
}

/// `simulate --level`: the DEM solver level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Level {
    /// The cheapest exact level for the scene.
    Auto,
    /// Quasi-static on every particle's DOFs.
    Full,
    /// Quasi-static condensed onto the cohesive bonds and contacts.
    Reduced,
    /// Condensed onto the elements that load, as they do.
    Lazy,
    /// The explicit dynamic reference, servo-controlled on CMOD.
    Explicit,
}

impl Level {
    /// The scene's level.
    pub fn scene_level(self) -> SolverLevel {
        match self {
            Self::Auto => SolverLevel::Auto,
            Self::Full => SolverLevel::Full,
            Self::Reduced => SolverLevel::Reduced,
            Self::Lazy => SolverLevel::Lazy,
            Self::Explicit => SolverLevel::Explicit,
        }
    }
}

/// `calibrate --force-unit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ForceUnitArg {
    /// Newton.
    #[value(name = "N")]
    Newton,
    /// Kilonewton.
    #[value(name = "kN")]
    Kilonewton,
}

impl From<ForceUnitArg> for ForceUnit {
    fn from(u: ForceUnitArg) -> Self {
        match u {
            ForceUnitArg::Newton => ForceUnit::Newton,
            ForceUnitArg::Kilonewton => ForceUnit::Kilonewton,
        }
    }
}

/// `calibrate --filter`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FilterArg {
    /// A pre-load hold merged, a dense record's ripple averaged, thinned to 2000 points.
    Auto,
    /// Every row as read.
    None,
}

impl From<FilterArg> for Filter {
    fn from(f: FilterArg) -> Self {
        match f {
            FilterArg::Auto => Filter::Auto,
            FilterArg::None => Filter::None,
        }
    }
}

/// `bench --only`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Group {
    /// The homogeneous DC(T)'s levels.
    Ligament,
    /// Its `"everywhere"` region at R = 1.0 mm.
    Everywhere,
    /// Case 2 at R = 0.7 mm.
    Heterogeneous,
    /// The viscoelastic DC(T) and case 2 against their elastic twins.
    Viscoelastic,
    /// A calibration's forward runs with E fixed and E free, per softening law.
    Fit,
}

impl Group {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ligament => "ligament",
            Self::Everywhere => "everywhere",
            Self::Heterogeneous => "heterogeneous",
            Self::Viscoelastic => "viscoelastic",
            Self::Fit => "fit",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every value `--help` lists is the name the library parses, so the two cannot drift.
    #[test]
    fn the_listed_values_are_the_librarys_names() {
        for o in Optimizer::value_variants() {
            let name = o
                .to_possible_value()
                .expect("listed")
                .get_name()
                .to_string();
            assert_eq!(Method::parse(&name).ok(), Some(o.method()), "{name}");
            assert_eq!(o.method().name(), name);
        }
        for l in Level::value_variants() {
            let name = l
                .to_possible_value()
                .expect("listed")
                .get_name()
                .to_string();
            let parsed: SolverLevel =
                serde_json::from_value(serde_json::json!(name)).expect("a scene level");
            assert_eq!(parsed, l.scene_level(), "{name}");
        }
        for g in Group::value_variants() {
            let name = g
                .to_possible_value()
                .expect("listed")
                .get_name()
                .to_string();
            assert_eq!(name, g.name());
        }
        for u in ForceUnitArg::value_variants() {
            let name = u
                .to_possible_value()
                .expect("listed")
                .get_name()
                .to_string();
            assert_eq!(ForceUnit::parse(&name), Some(ForceUnit::from(*u)), "{name}");
        }
        for f in FilterArg::value_variants() {
            let name = f
                .to_possible_value()
                .expect("listed")
                .get_name()
                .to_string();
            assert_eq!(Filter::parse(&name), Some(Filter::from(*f)), "{name}");
        }
    }
}

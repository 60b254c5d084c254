//! Typed errors. Every input error names the field it came from.

use thiserror::Error;

/// Errors of the particle model and its solvers.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DemError {
    /// An input value is outside its valid range; `field` names the input.
    #[error("invalid `{field}`: {reason}")]
    InvalidParameter {
        /// Name of the offending input, e.g. `material.poisson_ratio`.
        field: String,
        /// Why the value is rejected, including the value itself.
        reason: String,
    },
    /// A bond or constraint refers to a particle that does not exist.
    #[error("`{field}` refers to particle {index}, but the assembly has {count} particles")]
    ParticleIndex {
        /// Which input holds the reference.
        field: String,
        /// The index given.
        index: usize,
        /// Number of particles.
        count: usize,
    },
    /// The constrained stiffness matrix is singular: the assembly can move as a rigid body or
    /// has a mechanism.
    #[error(
        "the stiffness matrix is singular or not positive definite ({detail}); \
         check that the supports prevent rigid-body motion"
    )]
    SingularSystem {
        /// Solver detail.
        detail: String,
    },
    /// A load step did not converge even at the smallest step size.
    #[error(
        "step {step} (CMOD {cmod_mm:.4} mm) did not converge: residual force {residual_n:.3e} N \
         at the smallest step{}{}",
        if *following { " of path following (after CMOD control failed)" } else { "" },
        element.map_or(String::new(), |k| format!("; it diverged, largest at element {k}"))
    )]
    NoConvergence {
        /// Step number.
        step: usize,
        /// Target CMOD (mm), or the last converged one under path following.
        cmod_mm: f64,
        /// Largest residual force at the last iterate (N).
        residual_n: f64,
        /// True when path following (not CMOD control) failed.
        following: bool,
        /// Where the last try diverged: the element with the largest residual.
        element: Option<usize>,
    },
    /// The first step failed twice with residuals in proportion to its size: with nothing
    /// committed and every law positively homogeneous there (linear bonds, contacts at zero
    /// gap), the step is the same problem at every size, so cutting it cannot help.
    #[error(
        "step 1 (CMOD {cmod_mm:.3e} mm) did not converge: its residual force ({residual_n:.3e} N) \
         fell in proportion to the step at each cut, so no smaller first step converges; try \
         another first increment"
    )]
    ScaleFreeFirstStep {
        /// The last target CMOD tried (mm).
        cmod_mm: f64,
        /// Largest residual force at its last iterate (N).
        residual_n: f64,
    },
    /// The lazy reduced level needed more iterated variables than it may hold.
    #[error(
        "the lazy reduced level needs {variables} iterated variables, more than its limit of \
         {limit} (lazy_max_variables): too much of the specimen softens at once"
    )]
    ActiveSetLimit {
        /// Variables it needed (two per element).
        variables: usize,
        /// The limit.
        limit: usize,
    },
    /// The solve produced a non-finite value.
    #[error("the solution is not finite at degree of freedom {dof}")]
    NonFinite {
        /// Global degree-of-freedom index.
        dof: usize,
    },
}

impl DemError {
    /// Shorthand for [`DemError::InvalidParameter`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidParameter {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn require_positive(field: &str, value: f64) -> Result<f64, DemError> {
    if !value.is_finite() {
        return Err(DemError::invalid(
            field,
            format!("must be a finite number, got {value}"),
        ));
    }
    if value <= 0.0 {
        return Err(DemError::invalid(
            field,
            format!("must be > 0, got {value}"),
        ));
    }
    Ok(value)
}

/// Checks that `value` is finite and not negative.
pub fn require_non_negative(field: &str, value: f64) -> Result<f64, DemError> {
    if !value.is_finite() {
        return Err(DemError::invalid(
            field,
            format!("must be a finite number, got {value}"),
        ));
    }
    if value < 0.0 {
        return Err(DemError::invalid(
            field,
            format!("must be ≥ 0, got {value}"),
        ));
    }
    Ok(value)
}

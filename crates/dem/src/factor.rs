//! Sparse Cholesky of a symmetric positive definite stiffness with a fixed pattern.
//!
//! The pattern (lower triangle, in unknown space) is analysed once; every refactorisation with
//! new values reuses the symbolic analysis, which matters when the quasi-static solver
//! refactors at each iteration. Values are Jacobi-scaled to a unit diagonal before factoring,
//! so bonds of very different stiffness (pins, contacts, softened bonds) do not spoil the
//! pivots; a ±1 probe solve then catches rigid-body modes the factorisation let through.

use faer::linalg::solvers::Solve;
use faer::sparse::Argsort;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Mat, Side};

use crate::error::DemError;

/// Largest growth ‖y‖∞/‖b‖∞ of the scaled system (unit diagonal) still taken as regular.
pub const MAX_SCALED_GROWTH: f64 = 1e12;

/// The analysed pattern of a stiffness matrix.
#[derive(Debug, Clone)]
pub struct Pattern {
    n: usize,
    rows: Vec<usize>,
    cols: Vec<usize>,
    symbolic: SymbolicSparseColMat<usize>,
    argsort: Argsort<usize>,
    llt: SymbolicLlt<usize>,
}

/// A numeric factorisation, with the scaling it was made with.
#[derive(Debug, Clone)]
pub struct Factor {
    llt: Llt<usize, f64>,
    scale: Vec<f64>,
}

fn singular(detail: impl std::fmt::Debug) -> DemError {
    DemError::SingularSystem {
        detail: format!("{detail:?}"),
    }
}

/// Entries (row, col) of an n×n matrix followed by its n diagonal slots (so scaling always
/// finds a diagonal, and a zero one is structurally there), analysed: the rows, the columns,
/// the compressed pattern and where each entry's value goes in it.
pub(crate) type Analysed = (
    Vec<usize>,
    Vec<usize>,
    SymbolicSparseColMat<usize>,
    faer::sparse::Argsort<usize>,
);

/// Analyses `entries` of an n×n matrix and its diagonal ([`Analysed`]).
pub(crate) fn with_diagonal(n: usize, entries: &[(usize, usize)]) -> Result<Analysed, DemError> {
    let mut rows: Vec<usize> = entries.iter().map(|e| e.0).collect();
    let mut cols: Vec<usize> = entries.iter().map(|e| e.1).collect();
    rows.extend(0..n);
    cols.extend(0..n);
    let pairs: Vec<Pair<usize, usize>> = rows
        .iter()
        .zip(&cols)
        .map(|(&row, &col)| Pair { row, col })
        .collect();
    let (symbolic, argsort) =
        SymbolicSparseColMat::try_new_from_indices(n, n, &pairs).map_err(singular)?;
    Ok((rows, cols, symbolic, argsort))
}

impl Pattern {
    /// Analyses the lower-triangle entries (row ≥ col) of an n×n matrix; repeats are summed.
    pub fn new(n: usize, entries: &[(usize, usize)]) -> Result<Self, DemError> {
        let (rows, cols, symbolic, argsort) = with_diagonal(n, entries)?;
        let llt = SymbolicLlt::try_new(symbolic.as_ref(), Side::Lower).map_err(singular)?;
        Ok(Self {
            n,
            rows,
            cols,
            symbolic,
            argsort,
            llt,
        })
    }

    /// Number of unknowns.
    pub fn size(&self) -> usize {
        self.n
    }

    /// Number of entries the values must have: those given to [`Pattern::new`], then n
    /// diagonal slots (left at zero or added to).
    pub fn entry_count(&self) -> usize {
        self.rows.len()
    }

    /// Factors the matrix with these values, in the order of [`Pattern::new`]'s entries
    /// followed by the n diagonal slots.
    pub fn factor(&self, values: &[f64]) -> Result<Factor, DemError> {
        let mut diag = vec![0.0; self.n];
        for ((&r, &c), v) in self.rows.iter().zip(&self.cols).zip(values) {
            if r == c {
                diag[r] += v;
            }
        }
        if let Some(r) = diag.iter().position(|d| d.is_nan() || *d <= 0.0) {
            return Err(DemError::SingularSystem {
                detail: format!("unknown {r} has no stiffness"),
            });
        }
        let scale: Vec<f64> = diag.iter().map(|d| 1.0 / d.sqrt()).collect();
        let scaled: Vec<f64> = self
            .rows
            .iter()
            .zip(&self.cols)
            .zip(values)
            .map(|((&r, &c), v)| v * scale[r] * scale[c])
            .collect();
        let mat = SparseColMat::new_from_argsort(self.symbolic.clone(), &self.argsort, &scaled)
            .map_err(singular)?;
        let llt = Llt::try_new_with_symbolic(self.llt.clone(), mat.as_ref(), Side::Lower)
            .map_err(singular)?;
        let factor = Factor { llt, scale };
        factor.check_growth()?;
        Ok(factor)
    }
}

impl Factor {
    fn check_growth(&self) -> Result<(), DemError> {
        let n = self.scale.len();
        let mut probe = Mat::<f64>::from_fn(n, 1, |i, _| probe_entry(i));
        self.llt.solve_in_place(probe.as_mut());
        let growth = (0..n).map(|i| probe[(i, 0)].abs()).fold(0.0, f64::max);
        if growth.is_nan() || growth > MAX_SCALED_GROWTH {
            return Err(DemError::SingularSystem {
                detail: format!(
                    "scaled solution growth {growth:.1e}: a rigid-body mode or mechanism"
                ),
            });
        }
        Ok(())
    }

    /// Solves K x = b for each column of `rhs` (in place).
    pub fn solve(&self, rhs: &mut [Vec<f64>]) {
        let n = self.scale.len();
        let mut m = Mat::<f64>::from_fn(n, rhs.len(), |i, j| rhs[j][i] * self.scale[i]);
        self.llt.solve_in_place(m.as_mut());
        for (j, col) in rhs.iter_mut().enumerate() {
            for (i, v) in col.iter_mut().enumerate() {
                *v = m[(i, j)] * self.scale[i];
            }
        }
    }
}

/// A fixed ±1 pattern for probe solves.
pub(crate) fn probe_entry(i: usize) -> f64 {
    let h = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    if (h >> 63) == 0 { 1.0 } else { -1.0 }
}

//! Sparse LU of a general square matrix on a fixed pattern (faer), for Newton's bordered
//! tangent system: once bonds soften the tangent is indefinite, where a contact slides it is
//! unsymmetric, and the control's row and the load's column border it, so neither Cholesky
//! nor a symmetric factorisation applies. The symbolic analysis (column ordering, elimination
//! structure) is made once per pattern and reused by every numeric factorisation.
//!
//! Rows and columns are equilibrated before factoring (each row, then each column, scaled to
//! unit absolute sum), so bonds of very different stiffness and the border's gauge
//! coefficients do not spoil the pivots; a ±1 probe solve then catches a singular matrix
//! the pivoting let through, as [`crate::factor`] does for Cholesky.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::lu::{LuRef, NumericLu, SymbolicLu, factorize_symbolic_lu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par};

use crate::error::DemError;
use crate::factor::MAX_SCALED_GROWTH;

/// A square matrix's analysed pattern and its latest numeric factorisation. The factor, the
/// values and the workspace live here and are reused: a fresh factorisation a Newton
/// iteration allocated (and the kernel zeroed) cost a quarter of the run.
pub struct LuPattern {
    n: usize,
    rows: Vec<usize>,
    cols: Vec<usize>,
    symbolic: SymbolicSparseColMat<usize>,
    /// Where each entry's value goes among the compressed columns' values.
    slots: Vec<usize>,
    values: Vec<f64>,
    lu: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
    row_scale: Vec<f64>,
    col_scale: Vec<f64>,
    workspace: MemBuffer,
    factored: bool,
}

impl std::fmt::Debug for LuPattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LuPattern")
            .field("n", &self.n)
            .field("entries", &self.rows.len())
            .field("factored", &self.factored)
            .finish_non_exhaustive()
    }
}

fn singular(detail: impl std::fmt::Debug) -> DemError {
    DemError::SingularSystem {
        detail: format!("{detail:?}"),
    }
}

fn parallelism() -> Par {
    faer::get_global_parallelism()
}

impl LuPattern {
    /// Analyses the entries (row, col) of an n×n matrix, both triangles; repeats are summed,
    /// and every diagonal slot is added after them (so a zero diagonal is structurally there).
    pub fn new(n: usize, entries: &[(usize, usize)]) -> Result<Self, DemError> {
        let (rows, cols, symbolic, _) = crate::factor::with_diagonal(n, entries)?;
        let slots = rows
            .iter()
            .zip(&cols)
            .map(|(&r, &c)| slot(&symbolic, r, c))
            .collect::<Result<Vec<_>, _>>()?;
        let lu = factorize_symbolic_lu(symbolic.as_ref(), Default::default()).map_err(singular)?;
        let par = parallelism();
        let req = StackReq::any_of(&[
            lu.factorize_numeric_lu_scratch::<f64>(par, Default::default()),
            lu.solve_in_place_scratch::<f64>(1, par),
        ]);
        let workspace = MemBuffer::try_new(req).map_err(singular)?;
        Ok(Self {
            n,
            values: vec![0.0; symbolic.row_idx().len()],
            rows,
            cols,
            symbolic,
            slots,
            lu,
            numeric: NumericLu::new(),
            row_scale: vec![1.0; n],
            col_scale: vec![1.0; n],
            workspace,
            factored: false,
        })
    }

    /// Number of rows.
    pub fn size(&self) -> usize {
        self.n
    }

    /// Number of values [`LuPattern::factor`] takes: the entries given to [`LuPattern::new`],
    /// then the n diagonal slots.
    pub fn entry_count(&self) -> usize {
        self.rows.len()
    }

    /// Factors the matrix with these values, in the order of [`LuPattern::entry_count`],
    /// replacing the factor held.
    pub fn factor(&mut self, values: &[f64]) -> Result<(), DemError> {
        self.factored = false;
        if values.len() != self.rows.len() {
            return Err(DemError::invalid(
                "values",
                format!("{} values for {} entries", values.len(), self.rows.len()),
            ));
        }
        let mut row_sum = vec![0.0; self.n];
        for (&r, v) in self.rows.iter().zip(values) {
            row_sum[r] += v.abs();
        }
        self.row_scale = inverse_sums(&row_sum, "row")?;
        let mut col_sum = vec![0.0; self.n];
        for ((&r, &c), v) in self.rows.iter().zip(&self.cols).zip(values) {
            col_sum[c] += (v * self.row_scale[r]).abs();
        }
        self.col_scale = inverse_sums(&col_sum, "column")?;
        self.values.fill(0.0);
        for (((&r, &c), &k), v) in self
            .rows
            .iter()
            .zip(&self.cols)
            .zip(&self.slots)
            .zip(values)
        {
            self.values[k] += v * self.row_scale[r] * self.col_scale[c];
        }
        let mat = SparseColMatRef::new(self.symbolic.as_ref(), &self.values);
        self.lu
            .factorize_numeric_lu(
                &mut self.numeric,
                mat,
                parallelism(),
                MemStack::new(&mut self.workspace),
                Default::default(),
            )
            .map_err(singular)?;
        self.factored = true;
        self.check_growth()
    }

    /// Solves A x = b in place with the factor held.
    pub fn solve(&mut self, rhs: &mut [f64]) -> Result<(), DemError> {
        if !self.factored || rhs.len() != self.n {
            return Err(DemError::SingularSystem {
                detail: "no factor of the tangent system to solve with".into(),
            });
        }
        for (v, s) in rhs.iter_mut().zip(&self.row_scale) {
            *v *= s;
        }
        self.solve_scaled(rhs);
        for (v, s) in rhs.iter_mut().zip(&self.col_scale) {
            *v *= s;
        }
        Ok(())
    }

    /// Solves the equilibrated system in place.
    fn solve_scaled(&mut self, rhs: &mut [f64]) {
        let n = self.n;
        // Only called once `numeric` holds a factor made with `lu`, so the variants match.
        let lu = LuRef::new_unchecked(&self.lu, &self.numeric);
        lu.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            parallelism(),
            MemStack::new(&mut self.workspace),
        );
    }

    fn check_growth(&mut self) -> Result<(), DemError> {
        let mut probe: Vec<f64> = (0..self.n).map(crate::factor::probe_entry).collect();
        self.solve_scaled(&mut probe);
        let growth = probe.iter().map(|v| v.abs()).fold(0.0, f64::max);
        if growth.is_nan() || growth > MAX_SCALED_GROWTH {
            self.factored = false;
            return Err(DemError::SingularSystem {
                detail: format!(
                    "scaled solution growth {growth:.1e} of the tangent system: a mechanism \
                     or a limit point"
                ),
            });
        }
        Ok(())
    }
}

/// The index of (row, col) among the compressed columns' values.
fn slot(symbolic: &SymbolicSparseColMat<usize>, row: usize, col: usize) -> Result<usize, DemError> {
    let (start, end) = (symbolic.col_ptr()[col], symbolic.col_ptr()[col + 1]);
    symbolic.row_idx()[start..end]
        .binary_search(&row)
        .map(|k| start + k)
        .map_err(|_| singular(format!("entry ({row}, {col}) missing from its pattern")))
}

/// 1/s for each sum, or the first row (column) with nothing in it named.
fn inverse_sums(sums: &[f64], what: &str) -> Result<Vec<f64>, DemError> {
    if let Some(k) = sums.iter().position(|s| !s.is_finite() || *s <= 0.0) {
        return Err(DemError::SingularSystem {
            detail: format!("{what} {k} of the tangent system is empty or not finite"),
        });
    }
    Ok(sums.iter().map(|s| 1.0 / s).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small unsymmetric, indefinite matrix with a zero diagonal: the solve reproduces b.
    #[test]
    fn solves_an_unsymmetric_indefinite_bordered_matrix() {
        // [ 4 −1  0 −1 ]
        // [−1 −3  2  0 ]
        // [ 0  1  5  0 ]
        // [ 0  0  1  0 ]   (the border row, zero diagonal)
        let a = [
            [4.0, -1.0, 0.0, -1.0],
            [-1.0, -3.0, 2.0, 0.0],
            [0.0, 1.0, 5.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        let mut entries = Vec::new();
        let mut values = Vec::new();
        for (r, row) in a.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                if *v != 0.0 {
                    entries.push((r, c));
                    values.push(*v);
                }
            }
        }
        let mut pattern = LuPattern::new(4, &entries).unwrap();
        values.resize(pattern.entry_count(), 0.0);
        pattern.factor(&values).unwrap();
        let x = [1.0, -2.0, 0.5, 3.0];
        let mut b: Vec<f64> = a
            .iter()
            .map(|row| row.iter().zip(&x).map(|(p, q)| p * q).sum())
            .collect();
        pattern.solve(&mut b).unwrap();
        for (got, want) in b.iter().zip(x) {
            assert!((got - want).abs() < 1e-12, "{b:?}");
        }
    }

    #[test]
    fn a_singular_matrix_is_refused() {
        let entries = [(0, 0), (0, 1), (1, 0), (1, 1)];
        let mut pattern = LuPattern::new(2, &entries).unwrap();
        let values = [1.0, 2.0, 2.0, 4.0, 0.0, 0.0];
        assert!(pattern.factor(&values).is_err());
        assert!(pattern.solve(&mut [1.0, 1.0]).is_err());
    }
}

//! The condensed operator: A = BᵀK0⁻¹B, α = BᵀK0⁻¹e, γ = BᵀK0⁻¹g, c0 = gᵀK0⁻¹e and
//! β0 = eᵀK0⁻¹e over a set of element variables (two per element: normal, shear).

/// A condensed operator over `size` element variables.
#[derive(Debug, Clone, Default)]
pub struct Operator {
    /// Number of element variables, 2 per element.
    pub size: usize,
    /// Row length of `a` (≥ `size`): room to add variables without moving the rows.
    pub stride: usize,
    /// Nominal stiffness of each variable (N/m); 0 where a spring was released.
    pub d0: Vec<f64>,
    /// A = BᵀK0⁻¹B, row-major with row length `stride` (m/N).
    pub a: Vec<f64>,
    /// α = BᵀK0⁻¹e (m/N).
    pub alpha: Vec<f64>,
    /// γ = BᵀK0⁻¹g (m/N).
    pub gamma: Vec<f64>,
    /// c0 = gᵀK0⁻¹e (m/N).
    pub c0: f64,
    /// β0 = eᵀK0⁻¹e (m/N).
    pub beta0: f64,
}

impl Operator {
    /// Column `j` of A, read as its row: A is symmetric and rows are contiguous.
    #[inline]
    pub fn column(&self, j: usize) -> &[f64] {
        &self.a[j * self.stride..j * self.stride + self.size]
    }

    /// Row `i` of A, to update in place.
    #[inline]
    pub(crate) fn row_mut(&mut self, i: usize) -> &mut [f64] {
        let s = self.stride;
        &mut self.a[i * s..i * s + self.size]
    }

    /// Entry (i, j) of A.
    #[inline]
    pub(crate) fn at(&self, i: usize, j: usize) -> f64 {
        self.a[i * self.stride + j]
    }

    /// Makes room for `extra` more variables (zero until set), keeping every entry.
    pub(crate) fn grow(&mut self, extra: usize) {
        let size = self.size + extra;
        if size > self.stride {
            let stride = size.max(2 * self.stride).max(64);
            let mut a = vec![0.0; stride * stride];
            for i in 0..self.size {
                a[i * stride..i * stride + self.size].copy_from_slice(self.column(i));
            }
            self.a = a;
            self.stride = stride;
        }
        self.size = size;
        self.d0.resize(size, 0.0);
        self.alpha.resize(size, 0.0);
        self.gamma.resize(size, 0.0);
    }

    /// Sets entry (i, j) and its mirror (j, i).
    #[inline]
    pub(crate) fn set_symmetric(&mut self, i: usize, j: usize, v: f64) {
        let s = self.stride;
        self.a[i * s + j] = v;
        self.a[j * s + i] = v;
    }

    /// The operator with every stiffness multiplied by `factor`: compliances scale by
    /// 1/factor, nominal stiffnesses by factor.
    pub fn scaled(&self, factor: f64) -> Self {
        let c = 1.0 / factor;
        Self {
            size: self.size,
            stride: self.stride,
            d0: self.d0.iter().map(|v| v * factor).collect(),
            a: self.a.iter().map(|v| v * c).collect(),
            alpha: self.alpha.iter().map(|v| v * c).collect(),
            gamma: self.gamma.iter().map(|v| v * c).collect(),
            c0: self.c0 * c,
            beta0: self.beta0 * c,
        }
    }
}

/// y += a·x.
#[inline]
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn growing_keeps_every_entry_and_zeroes_the_new_ones() {
        let mut op = Operator {
            size: 2,
            stride: 2,
            d0: vec![1.0, 2.0],
            a: vec![1.0, 2.0, 2.0, 3.0],
            alpha: vec![0.5, 0.25],
            gamma: vec![0.1, 0.2],
            c0: 1.0,
            beta0: 1.0,
        };
        op.grow(3);
        assert_eq!(op.size, 5);
        assert_eq!(op.column(0), &[1.0, 2.0, 0.0, 0.0, 0.0]);
        assert_eq!(op.column(1), &[2.0, 3.0, 0.0, 0.0, 0.0]);
        op.set_symmetric(4, 1, 7.0);
        assert_eq!(op.at(1, 4), 7.0);
        assert_eq!(op.at(4, 1), 7.0);
        assert_eq!(op.alpha, vec![0.5, 0.25, 0.0, 0.0, 0.0]);
    }
}

//! Relative displacement at a bond's contact point and the forces it produces, eqs. (3)–(4).
//!
//! With n the unit normal from particle i to j, t = (−n_y, n_x), and the contact point at
//! distance R_i from i along n, the relative displacement of the contact point is
//!
//! ```text
//! U_n = (u_j − u_i)·n
//! U_s = (u_j − u_i)·t − R_i θ_i − R_j θ_j
//! ```
//!
//! The bond energy is ½ Kn U_n² + ½ Ks U_s², so the generalised forces are
//! f = Kn U_n ∂U_n/∂q + Ks U_s ∂U_s/∂q; the shear force gives each disk a moment R·Ks·U_s.
//! A rigid rotation ω (u = ω × x, θ = ω) gives U_s = 0: the shear spring sees only the part of
//! the rotation that is not rigid.
//!
//! For large rotations [`BondGeometry::corotational`] measures the same quantities in the frame
//! that turns with the bond, exactly zero for any rigid motion.

/// Degree-of-freedom order of one bond: [ux_i, uy_i, θ_i, ux_j, uy_j, θ_j].
pub type BondVector = [f64; 6];

/// Reference geometry of one bond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondGeometry {
    /// Unit normal from i to j, x component.
    pub nx: f64,
    /// Unit normal from i to j, y component.
    pub ny: f64,
    /// Reference centre distance (m).
    pub length_m: f64,
    /// Radius of particle i (m).
    pub radius_i_m: f64,
    /// Radius of particle j (m).
    pub radius_j_m: f64,
}

/// Normal and shear relative displacements of the contact point (m); positive U_n opens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeDisplacement {
    /// Normal opening U_n (m).
    pub normal_m: f64,
    /// Shear sliding U_s (m).
    pub shear_m: f64,
}

impl BondGeometry {
    /// Geometry from the two centres and radii. Returns `None` for coincident centres.
    pub fn new(pi: [f64; 2], pj: [f64; 2], radius_i_m: f64, radius_j_m: f64) -> Option<Self> {
        let dx = pj[0] - pi[0];
        let dy = pj[1] - pi[1];
        let length_m = dx.hypot(dy);
        if length_m <= 0.0 || !length_m.is_finite() {
            return None;
        }
        Some(Self {
            nx: dx / length_m,
            ny: dy / length_m,
            length_m,
            radius_i_m,
            radius_j_m,
        })
    }

    /// ∂U_n/∂q in bond DOF order.
    #[inline]
    pub fn normal_gradient(&self) -> BondVector {
        [-self.nx, -self.ny, 0.0, self.nx, self.ny, 0.0]
    }

    /// ∂U_s/∂q in bond DOF order.
    #[inline]
    pub fn shear_gradient(&self) -> BondVector {
        let (tx, ty) = (-self.ny, self.nx);
        [-tx, -ty, -self.radius_i_m, tx, ty, -self.radius_j_m]
    }

    /// Small-displacement relative displacement for bond DOFs `q`.
    #[inline]
    pub fn linear(&self, q: &BondVector) -> RelativeDisplacement {
        RelativeDisplacement {
            normal_m: dot(&self.normal_gradient(), q),
            shear_m: dot(&self.shear_gradient(), q),
        }
    }

    /// Large-rotation relative displacement: U_n from the current centre distance and U_s from
    /// each disk's rotation relative to the bond's own rotation β,
    /// U_s = R_i (β − θ_i) + R_j (β − θ_j). Reduces to [`Self::linear`] for small motions.
    pub fn corotational(&self, q: &BondVector) -> RelativeDisplacement {
        let dx = self.nx * self.length_m + q[3] - q[0];
        let dy = self.ny * self.length_m + q[4] - q[1];
        let current = dx.hypot(dy);
        let cross = self.nx * dy - self.ny * dx;
        let dotp = self.nx * dx + self.ny * dy;
        let beta = cross.atan2(dotp);
        RelativeDisplacement {
            normal_m: current - self.length_m,
            shear_m: self.radius_i_m * (beta - q[2]) + self.radius_j_m * (beta - q[5]),
        }
    }

    /// Generalised internal forces (N, N·m) of normal force `fn_n` (positive in tension) and
    /// shear force `fs_n`: the action of the particles on the bond. The forces the bond puts on
    /// the particles are the negatives.
    #[inline]
    pub fn generalised_force(&self, fn_n: f64, fs_n: f64) -> BondVector {
        let gn = self.normal_gradient();
        let gs = self.shear_gradient();
        std::array::from_fn(|k| fn_n * gn[k] + fs_n * gs[k])
    }

    /// Tangent stiffness of the bond in bond DOF order: Kn·gₙgₙᵀ + Ks·gₛgₛᵀ.
    pub fn stiffness(&self, kn_n_per_m: f64, ks_n_per_m: f64) -> [[f64; 6]; 6] {
        let gn = self.normal_gradient();
        let gs = self.shear_gradient();
        std::array::from_fn(|a| {
            std::array::from_fn(|b| kn_n_per_m * gn[a] * gn[b] + ks_n_per_m * gs[a] * gs[b])
        })
    }

    /// Stiffness in bond DOF order of a local tangent T = ∂(Fn, Fs)/∂(U_n, U_s) (N/m):
    /// Σ_ab T_ab·g_a·g_bᵀ with g₀ = ∂U_n/∂q, g₁ = ∂U_s/∂q (row: the force's DOF).
    pub fn tangent_stiffness(&self, t: &[[f64; 2]; 2]) -> [[f64; 6]; 6] {
        let g = [self.normal_gradient(), self.shear_gradient()];
        std::array::from_fn(|p| {
            std::array::from_fn(|q| {
                let mut v = 0.0;
                for (a, row) in t.iter().enumerate() {
                    for (b, tab) in row.iter().enumerate() {
                        v += g[a][p] * tab * g[b][q];
                    }
                }
                v
            })
        })
    }
}

fn dot(a: &BondVector, b: &BondVector) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair() -> BondGeometry {
        BondGeometry::new([0.0, 0.0], [1.0e-3, 0.0], 0.5e-3, 0.5e-3).unwrap()
    }

    #[test]
    fn rotated_bonded_pair_shows_no_shear_or_normal_force() {
        let g = pair();
        for angle in [1e-6_f64, 0.3, 1.0, 2.5] {
            // Rotate both centres rigidly about the origin (centre of i) by `angle`.
            let (s, c) = angle.sin_cos();
            let xj = 1.0e-3;
            let q = [0.0, 0.0, angle, xj * c - xj, xj * s, angle];
            let r = g.corotational(&q);
            assert!(r.normal_m.abs() < 1e-15, "{angle}: {r:?}");
            assert!(r.shear_m.abs() < 1e-15, "{angle}: {r:?}");
        }
    }

    #[test]
    fn corotational_matches_linear_for_small_motion() {
        let g = pair();
        let q = [1e-9, -2e-9, 3e-7, -1e-9, 4e-9, -2e-7];
        let a = g.linear(&q);
        let b = g.corotational(&q);
        // They differ by second-order terms: Δ_t²/(2L) ≈ 2e-14 m here.
        assert!((a.normal_m - b.normal_m).abs() < 1e-13);
        assert!((a.shear_m - b.shear_m).abs() < 1e-13);
    }

    #[test]
    fn shear_displacement_produces_equal_moments() {
        let g = pair();
        let f = g.generalised_force(0.0, 10.0);
        // Moments on both disks: R·F_s each; forces equal and opposite.
        assert!((f[2] + 0.5e-3 * 10.0).abs() < 1e-15);
        assert!((f[5] + 0.5e-3 * 10.0).abs() < 1e-15);
        assert!((f[0] + f[3]).abs() < 1e-15 && (f[1] + f[4]).abs() < 1e-15);
    }
}

//! Bonds and elements laid out for the hot loop, grouped by blocks of consecutive particles.
//! Linear bonds become struct-of-arrays columns with each bond's reference normal, lever arms
//! and springs precomputed; elements are reordered block by block. A bond or element with both
//! ends in one block adds its forces straight into that block's slice of the force arrays, so
//! blocks run in parallel without a buffer; one that joins two blocks is added afterwards, in
//! order. The blocks are fixed by the settings, not by the thread count, so every particle sums
//! its forces in the same order however the work is split.

use std::ops::Range;

use super::Dofs;
use crate::element::Element;
use crate::model::Assembly;

/// Linear bonds as columns: particles, unit normal from i to j, lever arms, springs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Springs {
    /// First particle.
    pub i: Vec<u32>,
    /// Second particle.
    pub j: Vec<u32>,
    /// Reference unit normal, x.
    pub nx: Vec<f64>,
    /// Reference unit normal, y.
    pub ny: Vec<f64>,
    /// Lever arm of i, its radius (m).
    pub ri_m: Vec<f64>,
    /// Lever arm of j (m).
    pub rj_m: Vec<f64>,
    /// Normal spring (N/m).
    pub kn_n_per_m: Vec<f64>,
    /// Shear spring (N/m).
    pub ks_n_per_m: Vec<f64>,
}

/// Mutable force columns of a run of particles starting at `first`.
#[derive(Debug)]
pub struct ForceSlice<'f> {
    /// Index of the first particle of the slice.
    pub first: usize,
    /// x force (N).
    pub x: &'f mut [f64],
    /// y force (N).
    pub y: &'f mut [f64],
    /// Moment (N·m).
    pub theta: &'f mut [f64],
}

impl ForceSlice<'_> {
    /// Adds a generalised force in bond DOF order on particles `i` and `j`.
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, f: &[f64; 6]) {
        let (a, b) = (i - self.first, j - self.first);
        self.x[a] += f[0];
        self.y[a] += f[1];
        self.theta[a] += f[2];
        self.x[b] += f[3];
        self.y[b] += f[4];
        self.theta[b] += f[5];
    }
}

impl Springs {
    /// Number of bonds.
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    fn push(&mut self, a: &Assembly, b: &crate::model::Bond) {
        let p = &a.particles;
        let (dx, dy) = (p.x_m[b.j] - p.x_m[b.i], p.y_m[b.j] - p.y_m[b.i]);
        let length = dx.hypot(dy);
        // Coincident centres were refused by `Assembly::validate`; a zero normal is inert.
        let (nx, ny) = if length > 0.0 {
            (dx / length, dy / length)
        } else {
            (0.0, 0.0)
        };
        self.i.push(b.i as u32);
        self.j.push(b.j as u32);
        self.nx.push(nx);
        self.ny.push(ny);
        self.ri_m.push(p.radius_m[b.i]);
        self.rj_m.push(p.radius_m[b.j]);
        self.kn_n_per_m.push(b.springs.kn_n_per_m);
        self.ks_n_per_m.push(b.springs.ks_n_per_m);
    }

    /// Adds every bond's forces at displacement `u` into `out`, eqs. (3)–(4): U_n = Δu·n,
    /// U_s = Δu·t − R_i θ_i − R_j θ_j, F_n = Kn U_n, F_s = Ks U_s; particle i gets F_n n + F_s t
    /// and the moment R_i F_s, particle j the opposite force and R_j F_s. Returns the strain
    /// energy ½(F_n U_n + F_s U_s) summed in bond order (J).
    pub fn accumulate(&self, u: &Dofs, out: &mut ForceSlice<'_>) -> f64 {
        let mut strain_j = 0.0;
        let first = out.first;
        let columns = self
            .i
            .iter()
            .zip(&self.j)
            .zip(self.nx.iter().zip(&self.ny))
            .zip(self.ri_m.iter().zip(&self.rj_m))
            .zip(self.kn_n_per_m.iter().zip(&self.ks_n_per_m));
        for ((((&i, &j), (&nx, &ny)), (&ri, &rj)), (&kn, &ks)) in columns {
            let (i, j) = (i as usize, j as usize);
            let dux = u.x[j] - u.x[i];
            let duy = u.y[j] - u.y[i];
            let normal_m = nx * dux + ny * duy;
            let shear_m = nx * duy - ny * dux - ri * u.theta[i] - rj * u.theta[j];
            let fn_n = kn * normal_m;
            let fs_n = ks * shear_m;
            let fx = fn_n * nx - fs_n * ny;
            let fy = fn_n * ny + fs_n * nx;
            let (a, b) = (i - first, j - first);
            out.x[a] += fx;
            out.y[a] += fy;
            out.theta[a] += fs_n * ri;
            out.x[b] -= fx;
            out.y[b] -= fy;
            out.theta[b] += fs_n * rj;
            strain_j += 0.5 * (fn_n * normal_m + fs_n * shear_m);
        }
        strain_j
    }
}

/// The linear bonds and the elements by block.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Lattice {
    /// Particle range of each block.
    pub blocks: Vec<Range<usize>>,
    /// Bonds with both ends in the block, per block.
    pub inner: Vec<Springs>,
    /// Bonds joining two blocks, in the assembly's order.
    pub cross: Springs,
    /// Element indices, block by block in their own order, then those joining two blocks.
    pub element_order: Vec<usize>,
    /// Number of elements in each block (in `element_order`); the rest join two blocks.
    pub element_counts: Vec<usize>,
}

impl Lattice {
    /// Lays out `assembly`'s bonds and the `elements` in blocks of `block_particles`
    /// consecutive particles.
    pub fn new(assembly: &Assembly, elements: &[Element], block_particles: usize) -> Self {
        let n = assembly.particles.len();
        let size = block_particles.max(1);
        let blocks: Vec<Range<usize>> = (0..n.div_ceil(size))
            .map(|b| b * size..((b + 1) * size).min(n))
            .collect();
        let mut inner = vec![Springs::default(); blocks.len()];
        let mut cross = Springs::default();
        for b in &assembly.bonds {
            let (bi, bj) = (b.i / size, b.j / size);
            if bi == bj {
                inner[bi].push(assembly, b);
            } else {
                cross.push(assembly, b);
            }
        }
        let mut by_block = vec![Vec::new(); blocks.len()];
        let mut joining = Vec::new();
        for (k, e) in elements.iter().enumerate() {
            let (bi, bj) = (e.i / size, e.j / size);
            if bi == bj {
                by_block[bi].push(k);
            } else {
                joining.push(k);
            }
        }
        let element_counts = by_block.iter().map(Vec::len).collect();
        let element_order = by_block.into_iter().flatten().chain(joining).collect();
        Self {
            blocks,
            inner,
            cross,
            element_order,
            element_counts,
        }
    }

    /// Values kept in block order (`element_order`), put back in the elements' own order.
    pub fn in_element_order<T: Copy>(&self, by_block: &[T]) -> Vec<T> {
        // `element_order` is a permutation, so every slot of the copy is overwritten.
        let mut out = by_block.to_vec();
        for (slot, &k) in self.element_order.iter().enumerate() {
            out[k] = by_block[slot];
        }
        out
    }

    /// Number of linear bonds.
    pub fn len(&self) -> usize {
        self.cross.len() + self.inner.iter().map(Springs::len).sum::<usize>()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Splits `items` into consecutive runs of the given lengths and the rest.
pub fn runs<'s, T>(mut items: &'s mut [T], lengths: &[usize]) -> (Vec<&'s mut [T]>, &'s mut [T]) {
    let mut out = Vec::with_capacity(lengths.len());
    for &len in lengths {
        let (head, tail) = std::mem::take(&mut items).split_at_mut(len);
        out.push(head);
        items = tail;
    }
    (out, items)
}

/// Splits the three force columns into one [`ForceSlice`] per block.
pub fn split<'f>(force: &'f mut Dofs, blocks: &[Range<usize>]) -> Vec<ForceSlice<'f>> {
    let lengths: Vec<usize> = blocks.iter().map(Range::len).collect();
    let (x, _) = runs(&mut force.x, &lengths);
    let (y, _) = runs(&mut force.y, &lengths);
    let (theta, _) = runs(&mut force.theta, &lengths);
    blocks
        .iter()
        .zip(x.into_iter().zip(y).zip(theta))
        .map(|(r, ((x, y), theta))| ForceSlice {
            first: r.start,
            x,
            y,
            theta,
        })
        .collect()
}

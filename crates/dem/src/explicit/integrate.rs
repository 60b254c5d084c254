//! Damping and the central-difference update: v(t+½) = v(t−½) + (F + F_d)/m·Δt, then
//! u(t+1) = u(t) + v(t+½)·Δt. PFC's local damping F_d = −α·|F|·sign(v) removes a fixed
//! fraction of the force doing work; optional viscous damping adds −ζ·2√(k·m)·v.

use super::{Dofs, Dynamics};

/// What a step's update measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Advanced {
    /// Work the damping forces took out during the step (J, ≥ 0).
    pub damping_j: f64,
    /// Kinetic energy at the step's time t, from the mean of the half-step velocities (J): the
    /// strain energy is at t too, so their sum is conserved to O(Δt²) without damping.
    pub kinetic_j: f64,
}

/// One DOF column of a block of particles.
struct Column<'c> {
    v: &'c mut [f64],
    u: &'c mut [f64],
    force: &'c [f64],
    /// Mass or moment of inertia.
    inertia: &'c [f64],
    /// 0 for x, 1 for y, 2 for θ.
    component: usize,
}

/// What the update of a block shares between its columns.
struct Update<'c> {
    dt_s: f64,
    alpha: f64,
    zeta: f64,
    critical_damping: &'c [[f64; 2]],
    fixed: &'c [[bool; 3]],
}

impl Update<'_> {
    /// Updates DOF `k` of the column; returns its damping work and kinetic energy (J).
    #[inline]
    fn one(&self, c: &mut Column<'_>, k: usize) -> (f64, f64) {
        let dt = self.dt_s;
        let mut v = c.v[k];
        let mut out = (0.0, 0.0);
        if !self.fixed[k][c.component] {
            let (f, m) = (c.force[k], c.inertia[k]);
            let damping_index = usize::from(c.component == 2);
            let viscous = -self.zeta * self.critical_damping[k][damping_index] * v;
            let local = -self.alpha * f.abs() * v.signum() * f64::from(v != 0.0);
            let damping = local + viscous;
            let v_new = v + (f + damping) / m * dt;
            let mean = 0.5 * (v + v_new);
            out = (-damping * mean * dt, 0.5 * m * mean * mean);
            v = v_new;
        }
        c.v[k] = v;
        c.u[k] += v * dt;
        out
    }

    /// The column, four DOFs at a time with a sum per lane, so the sums do not serialise the
    /// loop; the lanes are added in a fixed order at the end.
    fn column(&self, mut c: Column<'_>) -> Advanced {
        const LANES: usize = 4;
        let n = c.v.len();
        let mut lanes = [(0.0, 0.0); LANES];
        let whole = n - n % LANES;
        for start in (0..whole).step_by(LANES) {
            for (lane, sum) in lanes.iter_mut().enumerate() {
                let (d, k) = self.one(&mut c, start + lane);
                sum.0 += d;
                sum.1 += k;
            }
        }
        for k in whole..n {
            let (d, e) = self.one(&mut c, k);
            lanes[0].0 += d;
            lanes[0].1 += e;
        }
        lanes.iter().fold(Advanced::default(), |a, l| Advanced {
            damping_j: a.damping_j + l.0,
            kinetic_j: a.kinetic_j + l.1,
        })
    }
}

/// The mutable velocity and displacement columns of one block.
type Moving<'c> = [(&'c mut [f64], &'c mut [f64]); 3];

/// Advances velocities and displacements by one step under `force`, block by block in
/// parallel; the sums run in block order, so they do not depend on the thread count.
pub fn advance(d: &mut Dynamics<'_>, force: &Dofs) -> Advanced {
    let blocks = &d.lattice.blocks;
    let lengths: Vec<usize> = blocks.iter().map(std::ops::Range::len).collect();
    let (vx, _) = super::lattice::runs(&mut d.v.x, &lengths);
    let (vy, _) = super::lattice::runs(&mut d.v.y, &lengths);
    let (vt, _) = super::lattice::runs(&mut d.v.theta, &lengths);
    let (ux, _) = super::lattice::runs(&mut d.u.x, &lengths);
    let (uy, _) = super::lattice::runs(&mut d.u.y, &lengths);
    let (ut, _) = super::lattice::runs(&mut d.u.theta, &lengths);
    let tasks: Vec<(std::ops::Range<usize>, Moving<'_>)> = blocks
        .iter()
        .cloned()
        .zip(vx.into_iter().zip(ux))
        .zip(vy.into_iter().zip(uy))
        .zip(vt.into_iter().zip(ut))
        .map(|(((r, x), y), t)| (r, [x, y, t]))
        .collect();
    let (dt_s, alpha, zeta) = (
        d.last_dt_s,
        d.settings.local_damping,
        d.settings.viscous_ratio,
    );
    let (mass, inertia) = (&d.mass_kg, &d.inertia_kg_m2);
    let (critical, fixed) = (&d.critical_damping, &d.fixed);
    let per_block = super::map_tasks(tasks, |(r, moving)| {
        let update = Update {
            dt_s,
            alpha,
            zeta,
            critical_damping: &critical[r.clone()],
            fixed: &fixed[r.clone()],
        };
        let forces = [
            &force.x[r.clone()],
            &force.y[r.clone()],
            &force.theta[r.clone()],
        ];
        let masses = [&mass[r.clone()], &mass[r.clone()], &inertia[r.clone()]];
        let mut total = Advanced::default();
        for (component, ((v, u), (f, m))) in moving
            .into_iter()
            .zip(forces.into_iter().zip(masses))
            .enumerate()
        {
            let a = update.column(Column {
                v,
                u,
                force: f,
                inertia: m,
                component,
            });
            total.damping_j += a.damping_j;
            total.kinetic_j += a.kinetic_j;
        }
        total
    });
    per_block
        .into_iter()
        .fold(Advanced::default(), |a, b| Advanced {
            damping_j: a.damping_j + b.damping_j,
            kinetic_j: a.kinetic_j + b.kinetic_j,
        })
}

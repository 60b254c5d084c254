//! Microstructure realisations: a generated microstructure is one random draw, and a fit to
//! one draw fits its accidents. [`Realisations`] runs N draws (seeds `seed`, `seed + 1`, …) for
//! every parameter set, in parallel, and answers their mean curve; at the optimum it gives
//! the spread of the N curves as a band.

use rayon::prelude::*;

use crate::CalibError;
use crate::curve::MeasuredCurve;
pub use crate::forward::Band;
use crate::forward::{Forward, SceneForward};
use crate::params::Space;
use crate::residuals::interpolate;
use fracfit_specimen::Scene;

/// Most realisations per forward evaluation.
pub const MAX_REALISATIONS: usize = 16;

/// Student's t, two-sided 95 %, for 1…15 degrees of freedom (the band's factor).
const T_975: [f64; 15] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131,
];

/// N realisations of one heterogeneous scene as one forward model.
#[derive(Debug)]
pub struct Realisations {
    /// One forward model per seed.
    pub forwards: Vec<SceneForward>,
    /// Their seeds.
    pub seeds: Vec<u64>,
}

impl Realisations {
    /// `n` realisations of `scene` (which must have a generated microstructure), from its
    /// seed on, each run to the last CMOD of `curves`.
    pub fn new(scene: &Scene, n: usize, curves: &[MeasuredCurve]) -> Result<Self, CalibError> {
        let field = |reason: String| CalibError::Field {
            field: "realisations".into(),
            reason,
        };
        if !(1..=MAX_REALISATIONS).contains(&n) {
            return Err(field(format!(
                "must lie in 1..={MAX_REALISATIONS}, got {n}"
            )));
        }
        let base = scene
            .microstructure
            .as_ref()
            .and_then(|m| m.generated.as_ref())
            .map(|g| g.seed)
            .ok_or_else(|| {
                field(
                    "needs a generated microstructure (microstructure.generated): only a \
                     generated one has other draws"
                        .into(),
                )
            })?;
        let seeds: Vec<u64> = (0..n as u64).map(|k| base.wrapping_add(k)).collect();
        let forwards = seeds
            .iter()
            .map(|&seed| {
                let mut s = scene.clone();
                if let Some(g) = s.microstructure.as_mut().and_then(|m| m.generated.as_mut()) {
                    g.seed = seed;
                }
                SceneForward::for_curves(&s, curves)
            })
            .collect();
        Ok(Self { forwards, seeds })
    }

    /// Every realisation's curve at `u`, in seed order (run in parallel).
    pub fn curves(&self, space: &Space, u: &[f64]) -> Result<Vec<Vec<[f64; 2]>>, String> {
        self.forwards
            .par_iter()
            .zip(&self.seeds)
            .map(|(f, seed)| {
                f.curve(space, u)
                    .map_err(|e| format!("realisation with seed {seed}: {e}"))
            })
            .collect()
    }

    /// The band at `u`: mean and a 95 % prediction band for one more realisation,
    /// mean ± t₀.₉₇₅,N−1 · s · √(1 + 1/N) (with one realisation, the curve itself).
    pub fn band_at(&self, space: &Space, u: &[f64]) -> Result<Band, String> {
        let curves = self.curves(space, u)?;
        let n = curves.len();
        let factor = match n {
            1 => 0.0,
            n => T_975[n - 2] * (1.0 + 1.0 / n as f64).sqrt(),
        };
        let curve = grid(&curves)
            .into_iter()
            .map(|cmod| {
                let forces: Vec<f64> = curves.iter().map(|c| interpolate(c, cmod)).collect();
                let (mean, sd) = mean_sd(&forces);
                [cmod, mean, mean - factor * sd, mean + factor * sd]
            })
            .collect();
        Ok(Band {
            realisations: n,
            seeds: self.seeds.clone(),
            meaning: format!(
                "mean of {n} microstructure realisations and a 95 % prediction band for one \
                 more: mean ± t(0.975, N−1)·s·√(1 + 1/N)"
            ),
            curve,
            peak_force_n: curves
                .iter()
                .map(|c| c.iter().map(|p| p[1]).fold(0.0, f64::max))
                .collect(),
        })
    }
}

/// The forward model of a fit: the scene itself, or N realisations of its microstructure.
#[derive(Debug)]
pub enum ForwardModel {
    /// One run per evaluation (`realisations` = 1: today's model, bit for bit).
    One(Box<SceneForward>),
    /// N runs per evaluation, their mean compared.
    Many(Realisations),
}

impl ForwardModel {
    /// The model of `scene` for `curves` with `n` realisations (checked as
    /// [`Realisations::new`] does; 1 needs no generated microstructure).
    pub fn new(scene: &Scene, n: usize, curves: &[MeasuredCurve]) -> Result<Self, CalibError> {
        match n {
            1 => Ok(Self::One(Box::new(SceneForward::for_curves(scene, curves)))),
            n => Realisations::new(scene, n, curves).map(Self::Many),
        }
    }

    /// As a forward model.
    pub fn forward(&self) -> &dyn Forward {
        match self {
            Self::One(f) => f.as_ref(),
            Self::Many(r) => r,
        }
    }

    /// The last run's model and solver (the first realisation's).
    pub fn last_run(&self) -> Option<crate::forward::RunInfo> {
        match self {
            Self::One(f) => f.last_run(),
            Self::Many(r) => r.forwards.first().and_then(SceneForward::last_run),
        }
    }
}

/// Checks a request's `realisations` against its scene without building anything.
pub fn check(scene: &Scene, n: usize) -> Result<(), CalibError> {
    match n {
        1 => Ok(()),
        n => Realisations::new(scene, n, &[]).map(|_| ()),
    }
}

/// The CMODs the realisations are compared at: the first one's, up to where all have run.
fn grid(curves: &[Vec<[f64; 2]>]) -> Vec<f64> {
    let end = curves
        .iter()
        .map(|c| c.last().map_or(0.0, |p| p[0]))
        .fold(f64::INFINITY, f64::min);
    curves
        .first()
        .map(|c| c.iter().map(|p| p[0]).filter(|&x| x <= end).collect())
        .unwrap_or_default()
}

/// Mean and sample standard deviation (0 for one value).
fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (mean, 0.0);
    }
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

impl Forward for Realisations {
    /// The mean curve of the realisations, on the first one's CMODs (the band's middle).
    fn curve(&self, space: &Space, u: &[f64]) -> Result<Vec<[f64; 2]>, String> {
        Ok(self
            .band_at(space, u)?
            .curve
            .iter()
            .map(|p| [p[0], p[1]])
            .collect())
    }

    fn band(&self, space: &Space, u: &[f64]) -> Option<Result<Band, String>> {
        Some(self.band_at(space, u))
    }
}

#[cfg(test)]
mod tests {
    use super::{T_975, grid, mean_sd};

    #[test]
    fn the_band_factor_and_statistics_are_the_textbook_ones() {
        // Sample sd of 1, 2, 3, 4 is √(5/3).
        let (m, s) = mean_sd(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((s - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(mean_sd(&[7.0]), (7.0, 0.0));
        let g = grid(&[
            vec![[0.0, 0.0], [0.1, 1.0], [0.2, 2.0]],
            vec![[0.0, 0.0], [0.15, 1.0]],
        ]);
        assert_eq!(g, [0.0, 0.1], "only where every realisation has run");
    }

    /// Γ(x) for x a positive multiple of ½, by Γ(½) = √π, Γ(1) = 1 and Γ(x + 1) = x·Γ(x).
    fn gamma_half(x: f64) -> f64 {
        if x == 0.5 {
            return std::f64::consts::PI.sqrt();
        }
        if x == 1.0 {
            return 1.0;
        }
        (x - 1.0) * gamma_half(x - 1.0)
    }

    /// P(0 < T < t) for Student's t with `nu` degrees of freedom, by Simpson's rule on its
    /// density.
    fn t_mass(t: f64, nu: f64) -> f64 {
        let c = gamma_half(0.5 * (nu + 1.0))
            / ((nu * std::f64::consts::PI).sqrt() * gamma_half(0.5 * nu));
        let f = |x: f64| c * (1.0 + x * x / nu).powf(-0.5 * (nu + 1.0));
        let n = 20_000;
        let h = t / n as f64;
        let inner: f64 = (1..n)
            .map(|k| f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 })
            .sum();
        h / 3.0 * (f(0.0) + inner + f(t))
    }

    /// The table was checked only against itself (`T_975[2] == 3.182`): each entry is now
    /// the 97.5 % quantile computed from the density, to the table's three decimals.
    #[test]
    fn regression_the_t_table_was_checked_against_itself() {
        for (k, &t) in T_975.iter().enumerate() {
            let nu = (k + 1) as f64;
            // Bisection for P(0 < T < q) = 0.475.
            let (mut lo, mut hi) = (0.0, 20.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if t_mass(mid, nu) < 0.475 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let q = 0.5 * (lo + hi);
            assert!(
                (q - t).abs() <= 5e-4 + 1e-9,
                "ν = {nu}: table {t}, computed {q:.5}"
            );
        }
    }
}

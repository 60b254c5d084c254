//! Profile-likelihood intervals: for each parameter, how far it can move (on its log) before
//! the cost Σr², minimised over the other parameters, has risen by one residual variance σ²
//! (Δχ² = 1, the 68 % interval of one parameter).
//!
//! The information matrix assumes the cost is quadratic about the optimum. A particle model's
//! is not: a heterogeneous scene's mastic and interface strengths lie in a curved valley, where
//! a straight walk along an eigenvector climbs the valley's wall at ±3.6 % while the truth
//! sits 15 % away at Δχ² = 2.3. So each profile point re-optimises the other parameters, by
//! Gauss–Newton steps with the Jacobian of the optimum (no new Jacobian): two forward runs a
//! point, and a few points a side. Past each crossing a far probe (four times as far) looks
//! for a second basin, which no local interval can show.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};

use crate::objective::Objective;
use crate::params::Space;

/// Profile points a side of one parameter.
pub const POINTS_PER_SIDE: usize = 3;

/// Forward runs a profile point takes: the linear prediction, then one Gauss–Newton step.
const RUNS_PER_POINT: usize = 2;

/// A crossing within this share of σ² ends the walk (the half-width is then within about
/// 20 % of the crossing's).
const CLOSE_ENOUGH: f64 = 0.5;

/// Each parameter's profile interval.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Profile {
    /// The Δχ² = 1 interval `[lower, upper]` (key's unit); null where the profile reached
    /// a bound first (not determined within the bounds).
    pub interval: BTreeMap<String, Option<[f64; 2]>>,
    /// Half the interval's width on the log: about a relative standard error.
    pub relative_std_error: BTreeMap<String, Option<f64>>,
    /// A point well past the interval where the profile is back within
    /// [`EQUALLY_GOOD_DCHI2`] of the optimum: `(value, Δχ²)`, a second basin (another crack
    /// path) or a profile far from quadratic. The interval alone then understates what the
    /// data allow.
    pub second_basin: BTreeMap<String, Option<Basin>>,
    /// Forward runs the profiles took.
    pub runs: usize,
}

/// A far profile point back within the noise of the optimum.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Basin {
    /// The profiled parameter's value there (key's unit).
    pub value: f64,
    /// Δχ² over the optimum (negative: better than the optimum the fit reached).
    pub dchi2: f64,
    /// Every parameter's value there (the others re-optimised).
    pub parameters: BTreeMap<String, f64>,
}

/// Largest Δχ² at which a point fits as well as the optimum within the noise (about two
/// standard deviations of one parameter, 3.84 at 95 %; rounded up).
pub const EQUALLY_GOOD_DCHI2: f64 = 4.0;

/// Far probes past each side's crossing, as multiples of its distance (at least 5 % in ln
/// for the first).
const FAR_PROBES: [f64; 1] = [4.0];

/// What the profiles start from: the optimum and the Jacobian there.
#[derive(Debug)]
pub struct Optimum<'a> {
    /// The optimum in u.
    pub u: &'a [f64],
    /// Σr² there.
    pub cost: f64,
    /// Residual variance σ² = Σr²/(n − p).
    pub sigma2: f64,
    /// Jacobian columns in u (`jac[k][i]`).
    pub jac: &'a [Vec<f64>],
}

/// Hears each profile run: the profiled parameter's key and the profiles' runs so far.
pub type ProfileReport<'a> = &'a dyn Fn(&str, usize);

struct Walker<'a, 'o> {
    objective: &'a Objective<'o>,
    space: &'a Space,
    at: &'a Optimum<'a>,
    runs: usize,
    report: ProfileReport<'a>,
}

/// Where a profile walk stopped short.
enum Short {
    /// Past a bound before the cost rose by σ².
    Bound,
    /// A run was stopped (cancel or time budget).
    Stopped,
}

impl Walker<'_, '_> {
    /// The Gauss–Newton step of the parameters other than `k` against `rhs` (the residual
    /// change to undo): δ = −(J_oᵀJ_o)⁻¹ J_oᵀ rhs.
    fn step_others(&self, k: usize, rhs: &[f64]) -> Vec<f64> {
        let others: Vec<usize> = (0..self.space.len()).filter(|&o| o != k).collect();
        if others.is_empty() {
            // One parameter: nothing else to re-optimise (nalgebra's LU of a 0×0 panics).
            return vec![0.0; self.space.len()];
        }
        let n = rhs.len();
        let j = DMatrix::<f64>::from_fn(n, others.len(), |i, c| self.at.jac[others[c]][i]);
        let b = j.transpose() * DVector::from_column_slice(rhs);
        let step = (j.transpose() * &j)
            .lu()
            .solve(&b)
            .unwrap_or_else(|| DVector::zeros(others.len()));
        let mut out = vec![0.0; self.space.len()];
        for (c, &o) in others.iter().enumerate() {
            out[o] = -step[c];
        }
        out
    }

    /// Δχ² of the profile at ln vₖ = ln vₖ* + t, with the point it was reached at (u).
    fn rise(&mut self, k: usize, t: f64) -> Result<(f64, Vec<f64>), Short> {
        let spec = &self.space.specs[k];
        let mut values = self.space.values(self.at.u);
        values[k] *= t.exp();
        if !(values[k] > spec.lower && values[k] < spec.upper) {
            return Err(Short::Bound);
        }
        let mut u = self.at.u.to_vec();
        u[k] = self.space.unbounded(&values)[k];
        // The linear prediction of the others' optimum, from the Jacobian column of k.
        let du = u[k] - self.at.u[k];
        let moved: Vec<f64> = self.at.jac[k].iter().map(|c| c * du).collect();
        for (x, d) in u.iter_mut().zip(self.step_others(k, &moved)) {
            *x += d;
        }
        let mut best = (f64::INFINITY, u.clone());
        for run in 0..RUNS_PER_POINT {
            self.runs += 1;
            let r = self
                .objective
                .residual_vector(&u)
                .map_err(|_| Short::Stopped)?;
            (self.report)(&spec.key(), self.runs);
            let cost: f64 = r.iter().map(|x| x * x).sum();
            if cost < best.0 {
                best = (cost, u.clone());
            }
            if run + 1 < RUNS_PER_POINT && self.space.len() > 1 {
                for (x, d) in u.iter_mut().zip(self.step_others(k, &r)) {
                    *x += d;
                }
            } else {
                break;
            }
        }
        Ok(((best.0 - self.at.cost) / self.at.sigma2, best.1))
    }

    /// A far probe on one side past the crossing `t`: the first point back within
    /// [`EQUALLY_GOOD_DCHI2`], as (t, Δχ²).
    fn far(&mut self, k: usize, sign: f64, t: f64) -> Result<Option<Basin>, Short> {
        for m in FAR_PROBES {
            let at = sign * (m * t).max(m * 0.05 / FAR_PROBES[0]);
            match self.rise(k, at) {
                Ok((d, u)) if d <= EQUALLY_GOOD_DCHI2 => {
                    let parameters = self.space.named(&u);
                    let value = self.space.values(&u)[k];
                    return Ok(Some(Basin {
                        value,
                        dchi2: d,
                        parameters,
                    }));
                }
                Ok(_) | Err(Short::Bound) => {}
                Err(Short::Stopped) => return Err(Short::Stopped),
            }
        }
        Ok(None)
    }

    /// The crossing Δχ² = 1 on one side (`sign` ±1), from the guess `t0` > 0.
    fn side(&mut self, k: usize, sign: f64, t0: f64) -> Result<f64, Short> {
        let mut t = t0;
        for _ in 0..POINTS_PER_SIDE {
            let (d, _) = self.rise(k, sign * t)?;
            if (d - 1.0).abs() <= CLOSE_ENOUGH {
                break;
            }
            // A quadratic rise d ∝ t² crosses 1 at t/√d; a fall or a flat cost walks on.
            let factor = if d > 0.0 { d.sqrt().recip() } else { 4.0 };
            t *= factor.clamp(0.25, 4.0);
        }
        Ok(t)
    }
}

/// Profiles every parameter from `at`, each walk starting from its relative standard error
/// `guess` (the sandwich's, or 5 % without one). `None` when a run was stopped.
pub fn profile(
    objective: &Objective<'_>,
    space: &Space,
    at: &Optimum<'_>,
    guess: &[Option<f64>],
    report: ProfileReport<'_>,
) -> Option<Profile> {
    let values = space.values(at.u);
    let mut walker = Walker {
        objective,
        space,
        at,
        runs: 0,
        report,
    };
    let mut out = Profile::default();
    for (k, spec) in space.specs.iter().enumerate() {
        let t0 = guess[k]
            .filter(|g| g.is_finite() && *g > 0.0)
            .unwrap_or(0.05);
        let sides = [walker.side(k, 1.0, t0), walker.side(k, -1.0, t0)];
        let key = spec.key();
        let mut basin = None;
        for (sign, side) in [(1.0, &sides[0]), (-1.0, &sides[1])] {
            if let (Ok(t), None) = (side, &basin) {
                basin = walker.far(k, sign, *t).ok()?;
            }
        }
        out.second_basin.insert(key.clone(), basin);
        match sides {
            [Ok(up), Ok(down)] => {
                out.interval.insert(
                    key.clone(),
                    Some([values[k] * (-down).exp(), values[k] * up.exp()]),
                );
                out.relative_std_error.insert(key, Some(0.5 * (up + down)));
            }
            [Err(Short::Stopped), _] | [_, Err(Short::Stopped)] => return None,
            _ => {
                out.interval.insert(key.clone(), None);
                out.relative_std_error.insert(key, None);
            }
        }
    }
    out.runs = walker.runs;
    Some(out)
}

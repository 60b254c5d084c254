//! What a fit's warnings say about identifiability: correlations and bounds, parameters
//! their profiles leave undetermined, and other starts that ended elsewhere as well.

use std::collections::BTreeMap;

use crate::params::Space;
use crate::report::{Fitted, StartResult};
use crate::uncertainty::{DETERMINED_RELATIVE_ERROR, Identifiability, Uncertainty, combination};

pub use crate::profile::EQUALLY_GOOD_DCHI2;

/// Warnings on poorly identified parameters: |correlation| > 0.95, a standard error larger
/// than the value, or a value at a bound.
pub fn poorly_identified(
    space: &Space,
    values: &[f64],
    u: Option<&Uncertainty>,
    at: &[f64],
) -> Vec<String> {
    let mut out = Vec::new();
    let keys: Vec<String> = space.specs.iter().map(|s| s.key()).collect();
    if let Some(u) = u {
        for a in 0..keys.len() {
            for b in a + 1..keys.len() {
                let r = u.correlation[a][b];
                if r.abs() > 0.95 {
                    out.push(format!(
                        "poorly identified: correlation of {} and {} is {r:.3}",
                        keys[a], keys[b]
                    ));
                }
            }
            if u.std_error[a] > values[a].abs() {
                out.push(format!(
                    "poorly identified: the standard error of {} ({:.3}) exceeds its value",
                    keys[a], u.std_error[a]
                ));
            }
        }
    }
    for (k, t) in space.fractions(at).into_iter().enumerate() {
        if !(0.01..=0.99).contains(&t) {
            out.push(format!(
                "{} = {:.4} lies at a bound of ({}, {}); widen the bounds",
                keys[k], values[k], space.specs[k].lower, space.specs[k].upper
            ));
        }
    }
    out
}

/// A warning for each direction of the parameters the data leave undetermined, naming the
/// combination they determine instead.
pub fn undetermined(id: &Identifiability, fitted: &BTreeMap<String, Fitted>) -> Vec<String> {
    let strong = id.eigenvectors.first().map(combination).unwrap_or_default();
    let strong_pct = 100.0 * id.relative_std_error.first().copied().unwrap_or(f64::NAN);
    let Some(profile) = &id.profile else {
        return id
            .eigenvectors
            .iter()
            .zip(&id.relative_std_error)
            .filter(|(_, e)| **e > DETERMINED_RELATIVE_ERROR)
            .map(|(v, e)| {
                format!(
                    "not identifiable: the data do not determine {} (±{:.1} % by the \
                     information matrix); they determine {strong} (±{strong_pct:.1} %)",
                    combination(v),
                    100.0 * e
                )
            })
            .collect();
    };
    let mut out = Vec::new();
    for (key, basin) in &profile.second_basin {
        if let Some(crate::profile::Basin { value, dchi2, .. }) = basin {
            let at = fitted.get(key).map_or(f64::NAN, |f| f.value);
            out.push(format!(
                "not identifiable: the profile of {key} is back within the noise at {value:.4} \
                 (Δχ² = {dchi2:.1}; fitted {at:.4}), a second basin: the data determine {strong} \
                 locally but do not separate the parameters"
            ));
        }
    }
    for (key, width) in &profile.relative_std_error {
        let shown = width.map_or("beyond the bounds".into(), |w| {
            format!("±{:.1} %", 100.0 * w)
        });
        if width.is_none_or(|w| w > DETERMINED_RELATIVE_ERROR) {
            out.push(format!(
                "not identifiable: {key} is not determined (profile {shown}, above ±{:.0} %); \
                 the data determine {strong} (±{strong_pct:.1} %)",
                100.0 * DETERMINED_RELATIVE_ERROR
            ));
        }
        let sandwich = fitted
            .get(key)
            .and_then(|f| f.std_error.map(|se| se / f.value));
        if let Some(se) = sandwich
            && width.is_none_or(|w| w > 2.0 * se || w < 0.5 * se)
        {
            out.push(format!(
                "{key}: the profile gives {shown} where the sandwich estimate gives ±{:.1} %, \
                 more than 2× apart (the cost is not quadratic there); trust the profile",
                100.0 * se
            ));
        }
    }
    out
}

/// Starts that ended as well as the best within the noise (Δχ² ≤ [`EQUALLY_GOOD_DCHI2`])
/// but elsewhere: some parameter more than three of its profile half-widths (and 5 %) away.
/// A particle model's cost can have several basins (another crack path); this is how a fit
/// learns that its local interval is not the whole story. Returns the starts and a warning each.
pub fn rival_minima(
    starts: &[StartResult],
    best: &BTreeMap<String, f64>,
    (best_cost, sigma2): (f64, f64),
    id: &Identifiability,
) -> (Vec<usize>, Vec<String>) {
    let width = |key: &str| {
        id.profile
            .as_ref()
            .and_then(|p| p.relative_std_error.get(key).copied().flatten())
            .unwrap_or(0.0)
    };
    let mut rivals = Vec::new();
    let mut warnings = Vec::new();
    for (i, s) in starts.iter().enumerate() {
        let Some(reached) = &s.reached else { continue };
        let dchi2 = (s.best_cost - best_cost) / sigma2;
        if !dchi2.is_finite() || dchi2 > EQUALLY_GOOD_DCHI2 {
            continue;
        }
        let apart = reached.iter().any(|(k, v)| {
            let b = best.get(k).copied().unwrap_or(*v);
            (v / b).ln().abs() > (3.0 * width(k)).max(DETERMINED_RELATIVE_ERROR)
        });
        if !apart {
            continue;
        }
        let at = |m: &BTreeMap<String, f64>| {
            m.iter()
                .map(|(k, v)| format!("{k} {v:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        rivals.push(i);
        warnings.push(format!(
            "not identifiable: start {} ended at {} with Δχ² = {dchi2:.1} over the best ({}), \
             as good within the noise: the data do not separate these parameters",
            i + 1,
            at(reached),
            at(best)
        ));
    }
    (rivals, warnings)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::StartResult;

    fn start(cost: f64, a: f64) -> StartResult {
        StartResult {
            from: BTreeMap::new(),
            best_cost: cost,
            termination: "converged".into(),
            reached: Some(BTreeMap::from([("a".to_string(), a)])),
        }
    }

    #[test]
    fn a_start_as_good_but_elsewhere_is_a_rival_and_a_worse_or_near_one_is_not() {
        let best = BTreeMap::from([("a".to_string(), 2.0)]);
        let id = crate::uncertainty::identifiability(
            &[vec![1.0, 0.5, 0.2]],
            &[0.01, -0.01, 0.005],
            &[1.0],
            &[2.0],
            &["a"],
        )
        .expect("analysis");
        let starts = [
            start(1.0, 2.0),
            start(1.0 + 3.0e-4, 2.4),
            start(1.5, 1.5),
            start(1.0, 2.02),
        ];
        let (rivals, warnings) = rival_minima(&starts, &best, (1.0, 1e-4), &id);
        assert_eq!(rivals, vec![1], "{warnings:?}");
        assert!(
            warnings[0].contains("start 2 ended at a 2.4000 with Δχ² = 3.0"),
            "{warnings:?}"
        );
    }
}

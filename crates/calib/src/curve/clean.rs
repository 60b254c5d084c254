//! Cleaning a read curve: sign, order, duplicates and seating load, then the checks that
//! need the whole curve.

use super::{CurveError, CurveSource, MIN_POINTS, MeasuredCurve, Rows};

/// Sign, order, duplicates, seating load; then the checks that need a whole curve.
pub(super) fn clean(mut rows: Rows, mut source: CurveSource) -> Result<MeasuredCurve, CurveError> {
    source.rows = rows.cmod.len();
    let column = source.force_columns.first().cloned();
    let last_line = rows.lines.last().copied();
    if rows.cmod.len() < MIN_POINTS {
        return Err(CurveError::new(
            last_line,
            None,
            format!(
                "only {} data points; at least {MIN_POINTS} are needed",
                rows.cmod.len()
            ),
        ));
    }
    let (lo, hi) = rows
        .force
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &f| (a.min(f), b.max(f)));
    if lo == 0.0 && hi == 0.0 {
        return Err(CurveError::new(
            None,
            column.as_deref(),
            "every force is zero",
        ));
    }
    if -lo > hi {
        rows.force.iter_mut().for_each(|f| *f = -*f);
        source.sign_flipped = true;
    }
    // Overall direction in file order: the last tenth against the first tenth.
    let n = rows.cmod.len();
    let tenth = (n / 10).max(1);
    let head: f64 = rows.cmod[..tenth].iter().sum::<f64>() / tenth as f64;
    let tail: f64 = rows.cmod[n - tenth..].iter().sum::<f64>() / tenth as f64;
    if tail <= head {
        return Err(CurveError::new(
            last_line,
            Some(&source.cmod_column),
            format!(
                "CMOD does not increase overall (mean {head:.4} mm over the first rows, \
                 {tail:.4} mm over the last)"
            ),
        ));
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| rows.cmod[a].total_cmp(&rows.cmod[b]));
    source.reordered = order.windows(2).any(|w| w[1] < w[0]);
    let (mut cmod, mut force, mut lines) = (Vec::new(), Vec::new(), Vec::new());
    let mut k = 0;
    while k < n {
        let c = rows.cmod[order[k]];
        let mut j = k;
        let mut sum = 0.0;
        while j < n && rows.cmod[order[j]] == c {
            sum += rows.force[order[j]];
            j += 1;
        }
        source.duplicates_merged += j - k - 1;
        cmod.push(c);
        force.push(sum / (j - k) as f64);
        lines.push(rows.lines[order[k]]);
        k = j;
    }
    let peak_at = force
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    let peak = force[peak_at];
    if peak_at + 1 >= force.len() || force[force.len() - 1] > 0.95 * peak {
        return Err(CurveError::new(
            lines.last().copied(),
            column.as_deref(),
            format!(
                "no peak: the force is still at {:.0}% of its largest value at the last point",
                100.0 * force[force.len() - 1] / peak
            ),
        ));
    }
    remove_seating(&mut cmod, &mut force, peak_at, &mut source);
    Ok(MeasuredCurve {
        cmod_mm: cmod,
        force_n: force,
        source,
    })
}

/// Seating load: the specimen carried force before the gauge was zeroed. The initial
/// loading line (10–50% of peak) is extended to zero force, and CMOD shifted so it passes
/// through the origin; the forces stay as measured.
fn remove_seating(cmod: &mut Vec<f64>, force: &mut Vec<f64>, peak_at: usize, s: &mut CurveSource) {
    let peak = force[peak_at];
    let first = force[0];
    if first <= 0.01 * peak {
        return;
    }
    let pick: Vec<usize> = (0..=peak_at)
        .filter(|&i| force[i] >= first.max(0.1 * peak) && force[i] <= 0.5 * peak)
        .collect();
    let shift = if pick.len() >= 2 {
        let (sx, sy) = pick
            .iter()
            .fold((0.0, 0.0), |(a, b), &i| (a + cmod[i], b + force[i]));
        let (mx, my) = (sx / pick.len() as f64, sy / pick.len() as f64);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for &i in &pick {
            sxy += (cmod[i] - mx) * (force[i] - my);
            sxx += (cmod[i] - mx) * (cmod[i] - mx);
        }
        let slope = sxy / sxx;
        if slope.is_finite() && slope > 0.0 {
            // CMOD where the loading line crosses zero force.
            mx - my / slope
        } else {
            cmod[0]
        }
    } else {
        cmod[0]
    };
    let shift = shift.min(cmod[0]);
    s.seating_force_n = first;
    s.cmod_shift_mm = -shift;
    cmod.iter_mut().for_each(|c| *c -= shift);
    if cmod[0] > 0.0 {
        cmod.insert(0, 0.0);
        force.insert(0, 0.0);
    }
}

//! Cleaning a read curve: sign, order, duplicates and seating load, then the checks that
//! need the whole curve.

use super::reduce::{Filter, filter, merge_hold};
use super::{CurveError, CurveSource, MIN_POINTS, MeasuredCurve, Rows, peak_at};

/// A toe is compensated when the loading line meets zero force further out than this
/// fraction of the CMOD at the peak (–); below it, the line's intercept is noise.
pub const TOE_MIN_INTERCEPT: f64 = 0.02;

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
    merge_hold(&mut rows, &mut source);
    if let Some(t) = &rows.temperature {
        source.temperature_c = Some(t.iter().sum::<f64>() / t.len() as f64);
    }
    let n = rows.cmod.len();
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
    if rows.filter == Filter::Auto {
        filter(&mut cmod, &mut force, &mut lines, &mut source);
    } else {
        source.filter_rows = 1;
    }
    let peak_at = peak_at(&force);
    let peak = force[peak_at];
    // A lab record needs its loading branch; a simulated curve (`from_points`: twins, runs)
    // is resolved by its solver's steps, which may be few before a beam's early peak.
    if peak_at < MIN_POINTS && source.format != "points" {
        return Err(CurveError::new(
            lines.get(peak_at).copied(),
            column.as_deref(),
            format!(
                "only {peak_at} points before the peak; at least {MIN_POINTS} are needed to \
                 see the loading branch (a record sampled faster, or a slower ramp)"
            ),
        ));
    }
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
    align_loading_line(&mut cmod, &mut force, peak_at, &mut source);
    Ok(MeasuredCurve {
        cmod_mm: cmod,
        force_n: force,
        source,
    })
}

/// Width of a loading-line window, as a fraction of the peak force (–).
pub const LINE_WINDOW: f64 = 0.1;

/// The loading line: of the least-squares lines through the points before the peak in
/// force windows [a, a + [`LINE_WINDOW`]·peak] (a from `from` to half the peak, in steps of
/// 2 % of it), the steepest: the elastic slope, above a toe and below the pre-peak softening
/// (on the seed's DC(T) the secant stiffness falls from 16 % of the peak on). Its slope
/// (N/mm), the CMOD where it meets zero force, and its first point.
pub fn loading_line(cmod: &[f64], force: &[f64], from: f64) -> Option<(f64, f64, usize)> {
    let peak_at = peak_at(force);
    let peak = force[peak_at];
    let mut best: Option<(f64, f64, usize)> = None;
    let mut a = from;
    while a <= 0.5 * peak {
        let b = a + LINE_WINDOW * peak;
        let pick: Vec<usize> = (0..=peak_at)
            .filter(|&i| force[i] >= a && force[i] <= b)
            .collect();
        if let Some(line) = fit_line(cmod, force, &pick)
            && best.is_none_or(|(slope, _, _)| line.0 > slope)
        {
            best = Some(line);
        }
        a += 0.02 * peak;
    }
    best
}

/// The least-squares line through the points `pick` (at least 3): slope, zero-force CMOD,
/// first point; `None` unless the slope is positive.
fn fit_line(cmod: &[f64], force: &[f64], pick: &[usize]) -> Option<(f64, f64, usize)> {
    if pick.len() < 3 {
        return None;
    }
    let m = pick.len() as f64;
    let (sx, sy) = pick
        .iter()
        .fold((0.0, 0.0), |(a, b), &i| (a + cmod[i], b + force[i]));
    let (mx, my) = (sx / m, sy / m);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for &i in pick {
        sxy += (cmod[i] - mx) * (force[i] - my);
        sxx += (cmod[i] - mx) * (cmod[i] - mx);
    }
    let slope = sxy / sxx;
    (slope.is_finite() && slope > 0.0).then(|| (slope, mx - my / slope, pick[0]))
}

/// The start of the curve, by the loading line ([`loading_line`], from the first force):
/// - **Seating toe**: points before the line's first lie left of its extension to zero
///   force, by more than [`TOE_MIN_INTERCEPT`] of the CMOD at the peak (the curve starts
///   soft and stiffens while the fixtures seat, so the line meets zero force at a positive
///   CMOD). They are dropped,
///   CMOD is shifted so the line passes through the origin, and the curve starts there
///   (the toe compensation of ASTM D638 and E399).
/// - **Seating load** (no toe, the first force above 1 % of the peak: the specimen carried
///   force before the gauge was zeroed): CMOD is shifted so the line passes through the
///   origin; the forces stay as measured.
fn align_loading_line(
    cmod: &mut Vec<f64>,
    force: &mut Vec<f64>,
    peak_at: usize,
    s: &mut CurveSource,
) {
    let peak = force[peak_at];
    let first = force[0];
    let seated = first > 0.01 * peak;
    let Some((slope, zero, from)) = loading_line(cmod, force, first) else {
        return;
    };
    let toe_gap = TOE_MIN_INTERCEPT * (cmod[peak_at] - cmod[0]);
    let toe = (0..from).any(|i| zero + force[i] / slope - cmod[i] > toe_gap);
    let shift = if toe {
        cmod.drain(..from);
        force.drain(..from);
        s.toe_points_removed = from;
        zero
    } else if seated {
        zero.min(cmod[0])
    } else {
        return;
    };
    if seated {
        s.seating_force_n = first;
    }
    s.cmod_shift_mm = -shift;
    cmod.iter_mut().for_each(|c| *c -= shift);
    let behind = cmod.iter().take_while(|&&c| c <= 0.0).count();
    if behind > 0 && toe {
        cmod.drain(..behind);
        force.drain(..behind);
        s.toe_points_removed += behind;
    }
    if cmod[0] > 0.0 {
        cmod.insert(0, 0.0);
        force.insert(0, 0.0);
    }
}

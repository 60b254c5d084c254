//! What a test machine's export needs before it is a curve: a pre-load hold merged into one
//! point, and the ripple of a dense record averaged out while it is thinned.
//!
//! The rules, so a lab can repeat them:
//! - **Hold.** The leading rows whose CMOD stays within [`HOLD_CMOD_BAND`] of the CMOD at
//!   the peak from the first row's, and whose force stays within [`HOLD_FORCE_BAND`] of the
//!   peak from the first row's, are a pre-load hold when there are at least [`HOLD_MIN_ROWS`]
//!   of them; they become one row at their mean.
//! - **Ripple and thinning.** Each kept point is the mean CMOD and force of the rows within
//!   ±[`FILTER_HALF_WIDTH`] of the CMOD at the peak around it, and of at least the rows
//!   between kept points, so no row is lost and no ripple aliases. A record of more than
//!   [`MAX_KEPT_POINTS`] rows keeps every k-th row (and the highest row) to stay under it.
//!   The filter's bias at a smooth peak is of order (half-width)², 10⁻⁵ of the peak; the
//!   ripple is cut by the square root of the rows averaged.

use serde::{Deserialize, Serialize};

use super::{CurveSource, Rows, peak_at};

/// The hold's CMOD band, as a fraction of the CMOD at the peak (–).
pub const HOLD_CMOD_BAND: f64 = 0.002;
/// The hold's force band, as a fraction of the peak force (–).
pub const HOLD_FORCE_BAND: f64 = 0.01;
/// Fewest rows that make a hold.
pub const HOLD_MIN_ROWS: usize = 10;
/// Half-width of the ripple filter, as a fraction of the CMOD at the peak (–).
pub const FILTER_HALF_WIDTH: f64 = 0.0025;
/// Most points a cleaned curve keeps.
pub const MAX_KEPT_POINTS: usize = 2000;

/// Whether a dense record is filtered and thinned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Filter {
    /// The documented filter (the module's rules); it changes nothing on a sparse curve.
    #[default]
    Auto,
    /// Every row as read (duplicates of a CMOD still averaged).
    None,
}

impl Filter {
    /// `auto` or `none` (any case).
    pub fn parse(text: &str) -> Option<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "auto" => Some(Self::Auto),
            "none" => Some(Self::None),
            _ => None,
        }
    }
}

/// Merges a leading pre-load hold (file order, force already positive) into one row.
pub(super) fn merge_hold(rows: &mut Rows, source: &mut CurveSource) {
    let n = rows.cmod.len();
    let peak_at = peak_at(&rows.force);
    let (c0, f0) = (rows.cmod[0], rows.force[0]);
    let cmod_band = HOLD_CMOD_BAND * (rows.cmod[peak_at] - c0).abs();
    let force_band = HOLD_FORCE_BAND * rows.force[peak_at];
    let end = (0..n)
        .find(|&i| (rows.cmod[i] - c0).abs() > cmod_band || (rows.force[i] - f0).abs() > force_band)
        .unwrap_or(n);
    if end < HOLD_MIN_ROWS || end >= peak_at {
        return;
    }
    let mean = |v: &[f64]| v[..end].iter().sum::<f64>() / end as f64;
    let keep = |v: &mut Vec<f64>, m: f64| {
        v.drain(..end - 1);
        v[0] = m;
    };
    let (mc, mf) = (mean(&rows.cmod), mean(&rows.force));
    keep(&mut rows.cmod, mc);
    keep(&mut rows.force, mf);
    rows.lines.drain(..end - 1);
    if let Some(t) = rows.time.as_mut() {
        source.hold_s = Some(t[end - 1] - t[0]);
        let mt = mean(t);
        keep(t, mt);
    }
    if let Some(t) = rows.temperature.as_mut() {
        let mt = mean(t);
        keep(t, mt);
    }
    source.hold_rows = end;
}

/// The ripple filter and thinning over points sorted by CMOD (duplicates merged); `lines`
/// follow the kept points.
pub(super) fn filter(
    cmod: &mut Vec<f64>,
    force: &mut Vec<f64>,
    lines: &mut Vec<usize>,
    source: &mut CurveSource,
) {
    let n = cmod.len();
    let peak_at = peak_at(force);
    let half_width = FILTER_HALF_WIDTH * cmod[peak_at];
    let stride = n.div_ceil(MAX_KEPT_POINTS).max(1);
    let half_rows = stride / 2;
    let mut kept: Vec<usize> = (0..n).step_by(stride).collect();
    if !kept.contains(&peak_at) {
        kept.push(peak_at);
        kept.sort_unstable();
    }
    if kept.last() != Some(&(n - 1)) {
        kept.push(n - 1);
    }
    // Prefix sums: each window's mean in O(1).
    let prefix = |v: &[f64]| {
        let mut s = Vec::with_capacity(v.len() + 1);
        s.push(0.0);
        for x in v {
            s.push(s[s.len() - 1] + x);
        }
        s
    };
    let (pc, pf) = (prefix(cmod), prefix(force));
    let (mut c_out, mut f_out, mut l_out) = (Vec::new(), Vec::new(), Vec::new());
    let mut widest_at_peak = 1;
    for &i in &kept {
        let lo = cmod
            .partition_point(|&c| c < cmod[i] - half_width)
            .min(i.saturating_sub(half_rows));
        let hi = cmod
            .partition_point(|&c| c <= cmod[i] + half_width)
            .max((i + half_rows + 1).min(n));
        let m = (hi - lo) as f64;
        let c = (pc[hi] - pc[lo]) / m;
        if c_out.last().is_some_and(|&last| c <= last) {
            continue;
        }
        if i == peak_at {
            widest_at_peak = hi - lo;
        }
        c_out.push(c);
        f_out.push((pf[hi] - pf[lo]) / m);
        l_out.push(lines[i]);
    }
    *cmod = c_out;
    *force = f_out;
    *lines = l_out;
    source.filter_rows = widest_at_peak;
}

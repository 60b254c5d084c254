//! The CLI's SVG plots, dependency-free, one module for all of them: force (kN) against CMOD
//! or displacement (mm) as lines ([`svg`]), and labelled points on a log x axis
//! ([`scatter_svg`], the bench's speed against error). Ticks follow the 1-2-5 rule.

use std::fmt::Write;

/// One curve: a name for the legend and its points (x in mm, y in N).
#[derive(Debug, Clone)]
pub struct Series<'a> {
    /// Legend entry.
    pub name: &'a str,
    /// Points (mm, N).
    pub points: &'a [[f64; 2]],
    /// Stroke colour.
    pub colour: &'a str,
}

/// "Nice" tick step for a range.
fn tick_step(range: f64) -> f64 {
    let raw = range / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let nice = if norm < 1.5 {
        1.0
    } else if norm < 3.5 {
        2.0
    } else if norm < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Text as XML character data: a scene or file name may hold `&`, `<` or quotes.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

/// Renders the series as an SVG document.
pub fn svg(title: &str, x_label: &str, series: &[Series<'_>]) -> String {
    let (title, x_label) = (escape(title), escape(x_label));
    let (w, h, left, right, top, bottom) = (720.0, 440.0, 70.0, 20.0, 40.0, 55.0);
    let pts = series.iter().flat_map(|s| s.points.iter());
    let x_max = pts.clone().map(|p| p[0]).fold(0.0, f64::max).max(1e-9);
    let y_max = pts.map(|p| p[1] / 1e3).fold(0.0, f64::max).max(1e-9);
    let (xs, ys) = (tick_step(x_max), tick_step(y_max));
    let x_top = (x_max / xs).ceil() * xs;
    let y_top = (y_max / ys).ceil() * ys;
    let px = |x: f64| left + (w - left - right) * x / x_top;
    let py = |y: f64| h - bottom - (h - top - bottom) * y / y_top;
    let mut out = String::new();
    let _ = write!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">
<rect width="100%" height="100%" fill="white"/>
<text x="{}" y="22" text-anchor="middle" font-size="15">{title}</text>
"#,
        w / 2.0
    );
    let mut k = 0.0;
    while k <= x_top + 1e-12 {
        let _ = writeln!(
            out,
            r##"<line x1="{0:.1}" y1="{1:.1}" x2="{0:.1}" y2="{2:.1}" stroke="#ddd"/><text x="{0:.1}" y="{3:.1}" text-anchor="middle">{4}</text>"##,
            px(k),
            py(0.0),
            py(y_top),
            py(0.0) + 16.0,
            trim(k)
        );
        k += xs;
    }
    let mut k = 0.0;
    while k <= y_top + 1e-12 {
        let _ = writeln!(
            out,
            r##"<line x1="{0:.1}" y1="{1:.1}" x2="{2:.1}" y2="{1:.1}" stroke="#ddd"/><text x="{3:.1}" y="{4:.1}" text-anchor="end">{5}</text>"##,
            px(0.0),
            py(k),
            px(x_top),
            px(0.0) - 6.0,
            py(k) + 4.0,
            trim(k)
        );
        k += ys;
    }
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{x_label}</text>
<text transform="translate(18,{:.1}) rotate(-90)" text-anchor="middle">force (kN)</text>"#,
        (left + w - right) / 2.0,
        h - 12.0,
        (top + h - bottom) / 2.0
    );
    for (i, s) in series.iter().enumerate() {
        let path: Vec<String> = s
            .points
            .iter()
            .map(|p| format!("{:.1},{:.1}", px(p[0]), py(p[1] / 1e3)))
            .collect();
        let ly = top + 10.0 + 18.0 * i as f64;
        let _ = writeln!(
            out,
            r#"<polyline fill="none" stroke="{c}" stroke-width="1.8" points="{p}"/>
<line x1="{x0:.1}" y1="{ly:.1}" x2="{x1:.1}" y2="{ly:.1}" stroke="{c}" stroke-width="2"/><text x="{xt:.1}" y="{yt:.1}">{n}</text>"#,
            c = s.colour,
            p = path.join(" "),
            x0 = w - right - 190.0,
            x1 = w - right - 165.0,
            xt = w - right - 160.0,
            yt = ly + 4.0,
            n = escape(s.name)
        );
    }
    out.push_str("</svg>\n");
    out
}

/// One labelled point of a scatter plot.
#[derive(Debug, Clone)]
pub struct Point<'a> {
    /// x (> 0: the axis is logarithmic).
    pub x: f64,
    /// y (≥ 0).
    pub y: f64,
    /// Label beside the point.
    pub label: String,
    /// Fill colour.
    pub colour: &'a str,
}

/// Labelled points as an SVG document: x on a log axis (a tick per decade), y linear from 0.
pub fn scatter_svg(title: &str, (x_label, y_label): (&str, &str), points: &[Point<'_>]) -> String {
    let (w, h, left, right, bottom, top) = (640.0, 400.0, 70.0, 20.0, 50.0, 30.0);
    let x_min = points
        .iter()
        .map(|p| p.x)
        .fold(f64::INFINITY, f64::min)
        .max(1e-4);
    let x_max = points
        .iter()
        .map(|p| p.x)
        .fold(0.0, f64::max)
        .max(x_min * 10.0);
    let y_max = points.iter().map(|p| p.y).fold(0.0, f64::max).max(0.01);
    let (l0, l1) = (x_min.log10().floor(), x_max.log10().ceil());
    let ys = tick_step(y_max);
    let y_top = (y_max / ys).ceil() * ys;
    let px = |x: f64| left + (w - left - right) * (x.max(1e-9).log10() - l0) / (l1 - l0);
    let py = |y: f64| h - bottom - (h - bottom - top) * y / y_top;
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">
<rect width="100%" height="100%" fill="white"/>
<text x="{}" y="20" text-anchor="middle" font-size="14">{}</text>
<line x1="{left}" y1="{}" x2="{}" y2="{}" stroke="black"/>
<line x1="{left}" y1="{top}" x2="{left}" y2="{}" stroke="black"/>
<text x="{}" y="{}" text-anchor="middle">{}</text>
<text transform="translate(16,{}) rotate(-90)" text-anchor="middle">{}</text>
"#,
        w / 2.0,
        escape(title),
        h - bottom,
        w - right,
        h - bottom,
        h - bottom,
        w / 2.0,
        h - 12.0,
        escape(x_label),
        h / 2.0,
        escape(y_label)
    );
    let mut d = l0;
    while d <= l1 {
        let x = 10f64.powf(d);
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            px(x),
            h - bottom + 16.0,
            trim(x)
        );
        d += 1.0;
    }
    let mut k = 0.0;
    while k <= y_top + 1e-12 {
        let _ = writeln!(
            out,
            r##"<line x1="{left}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}" stroke="#ddd"/><text x="{2:.1}" y="{3:.1}" text-anchor="end">{4}</text>"##,
            py(k),
            w - right,
            left - 6.0,
            py(k) + 4.0,
            trim(k)
        );
        k += ys;
    }
    for p in points {
        let _ = writeln!(
            out,
            r#"<circle cx="{:.1}" cy="{:.1}" r="5" fill="{}"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            px(p.x),
            py(p.y),
            p.colour,
            px(p.x) + 8.0,
            py(p.y) - 6.0,
            escape(&p.label)
        );
    }
    out.push_str("</svg>\n");
    out
}

fn trim(v: f64) -> String {
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plot_has_both_series_and_labelled_axes() {
        let a = [[0.0, 0.0], [0.1, 2000.0], [0.5, 500.0]];
        let b = [[0.0, 0.0], [0.12, 1900.0], [0.5, 450.0]];
        let text = svg(
            "t",
            "CMOD (mm)",
            &[
                Series {
                    name: "measured",
                    points: &a,
                    colour: "#000",
                },
                Series {
                    name: "simulated",
                    points: &b,
                    colour: "#c00",
                },
            ],
        );
        assert!(text.starts_with("<svg"));
        assert_eq!(text.matches("<polyline").count(), 2);
        assert!(text.contains(">measured</text>") && text.contains(">simulated</text>"));
        assert!(text.contains("CMOD (mm)") && text.contains("force (kN)"));
    }

    #[test]
    fn regression_titles_and_names_were_written_into_the_svg_unescaped() {
        let a = [[0.0, 0.0], [0.1, 2000.0], [0.5, 500.0]];
        let text = svg(
            "mix <A> & \"B\"",
            "CMOD (mm)",
            &[Series {
                name: "lab's <file>.csv",
                points: &a,
                colour: "#c00",
            }],
        );
        assert!(text.contains("mix &lt;A&gt; &amp; &quot;B&quot;"), "{text}");
        assert!(text.contains("lab&apos;s &lt;file&gt;.csv"), "{text}");
        assert!(!text.contains("<A>") && !text.contains("<file>"));
    }

    #[test]
    fn a_scatter_has_a_point_and_a_label_each_and_escapes_them() {
        let points = [
            Point {
                x: 0.5,
                y: 1.2,
                label: "full R=1 mm".into(),
                colour: "#2471a3",
            },
            Point {
                x: 30.0,
                y: 0.1,
                label: "reduced <fine>".into(),
                colour: "#c0392b",
            },
        ];
        let text = super::scatter_svg("speed & error", ("time (s)", "error (%)"), &points);
        assert_eq!(text.matches("<circle").count(), 2);
        assert!(text.contains("speed &amp; error") && text.contains("reduced &lt;fine&gt;"));
        // Decades 0.1 … 100 on x; y ticks at a 1-2-5 step up to 1.4.
        for tick in [">0.1<", ">1<", ">10<", ">100<", ">0.2<", ">1.2<"] {
            assert!(text.contains(tick), "{tick}");
        }
    }
}

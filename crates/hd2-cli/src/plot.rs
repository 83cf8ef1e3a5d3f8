//! Minimal SVG line plots (linear or log y), enough to reproduce the paper's figures without a
//! plotting dependency: panels side by side, 1-2-5 ticks, a legend, decimated polylines.

use std::fmt::Write as _;

/// One line, or one set of points (`markers`).
pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub color: &'static str,
    pub dashed: bool,
    /// Draw a dot at each point instead of a line (a scatter plot).
    pub markers: bool,
}

/// One set of axes.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_y: bool,
    pub series: Vec<Series>,
}

/// A palette for many series (e.g. twelve joints).
pub const COLORS: [&str; 12] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#393b79", "#637939",
];

fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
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

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn fmt_tick(v: f64, step: f64) -> String {
    if v.abs() < 1e-9 * step {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Renders panels side by side as one SVG document.
pub fn render(title: &str, panels: &[Panel]) -> String {
    let (pw, ph, ml, mr, mt, mb) = (420.0, 320.0, 70.0, 20.0, 50.0, 55.0);
    let width = panels.len() as f64 * pw;
    let longest = panels
        .iter()
        .flat_map(|p| p.series.iter().map(|s| s.name.chars().count()))
        .max()
        .unwrap_or(0);
    let col_w = longest as f64 * 7.0 + 40.0;
    let per_row = ((pw - 20.0) / col_w).floor().max(1.0) as usize;
    let legend_rows = panels
        .iter()
        .map(|p| p.series.len())
        .max()
        .unwrap_or(0)
        .div_ceil(per_row);
    let height = ph + 18.0 * legend_rows as f64 + 10.0;
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="18" text-anchor="middle" font-size="15">{}</text>"#,
        width / 2.0,
        escape(title)
    );
    for (i, p) in panels.iter().enumerate() {
        let x0 = i as f64 * pw + ml;
        let (w, h) = (pw - ml - mr, ph - mt - mb);
        let y0 = mt;
        let fy = |v: f64| if p.log_y { v.max(1e-300).log10() } else { v };
        let pts = p
            .series
            .iter()
            .flat_map(|se| se.x.iter().zip(&se.y))
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!p.log_y || **y > 0.0));
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, y) in pts {
            xmin = xmin.min(*x);
            xmax = xmax.max(*x);
            ymin = ymin.min(fy(*y));
            ymax = ymax.max(fy(*y));
        }
        if !xmin.is_finite() {
            (xmin, xmax, ymin, ymax) = (0.0, 1.0, 0.0, 1.0);
        }
        if xmax <= xmin {
            xmax = xmin + 1.0;
        }
        if p.log_y {
            ymin = ymin.floor();
            ymax = ymax.ceil().max(ymin + 1.0);
        } else {
            if ymax <= ymin {
                let c = ymin;
                ymin = c - 1e-3f64.max(c.abs() * 0.1);
                ymax = c + 1e-3f64.max(c.abs() * 0.1);
            }
            let pad = 0.05 * (ymax - ymin);
            ymin -= pad;
            ymax += pad;
        }
        let sx = |x: f64| x0 + (x - xmin) / (xmax - xmin) * w;
        let sy = |y: f64| y0 + h - (fy(y) - ymin) / (ymax - ymin) * h;
        let _ = writeln!(
            s,
            r##"<rect x="{x0}" y="{y0}" width="{w}" height="{h}" fill="none" stroke="#333"/>"##
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle" font-size="13">{}</text>"#,
            x0 + w / 2.0,
            y0 - 10.0,
            escape(&p.title)
        );
        // x ticks
        let step = nice_step(xmax - xmin, 6);
        let mut t = (xmin / step).ceil() * step;
        while t <= xmax + 1e-12 * step {
            let x = sx(t);
            let _ = writeln!(
                s,
                r##"<line x1="{x}" y1="{}" x2="{x}" y2="{}" stroke="#ccc"/>"##,
                y0,
                y0 + h
            );
            let _ = writeln!(
                s,
                r#"<text x="{x}" y="{}" text-anchor="middle">{}</text>"#,
                y0 + h + 16.0,
                fmt_tick(t, step)
            );
            t += step;
        }
        // y ticks
        if p.log_y {
            let mut e = ymin;
            let inc = ((ymax - ymin) / 8.0).ceil().max(1.0);
            while e <= ymax + 1e-9 {
                let y = y0 + h - (e - ymin) / (ymax - ymin) * h;
                let _ = writeln!(
                    s,
                    r##"<line x1="{x0}" y1="{y}" x2="{}" y2="{y}" stroke="#ccc"/>"##,
                    x0 + w
                );
                let _ = writeln!(
                    s,
                    r#"<text x="{}" y="{}" text-anchor="end">1e{}</text>"#,
                    x0 - 5.0,
                    y + 4.0,
                    e as i64
                );
                e += inc;
            }
        } else {
            let step = nice_step(ymax - ymin, 6);
            let mut t = (ymin / step).ceil() * step;
            while t <= ymax + 1e-12 * step {
                let y = sy(t);
                let _ = writeln!(
                    s,
                    r##"<line x1="{x0}" y1="{y}" x2="{}" y2="{y}" stroke="#ccc"/>"##,
                    x0 + w
                );
                let _ = writeln!(
                    s,
                    r#"<text x="{}" y="{}" text-anchor="end">{}</text>"#,
                    x0 - 5.0,
                    y + 4.0,
                    fmt_tick(t, step)
                );
                t += step;
            }
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            x0 + w / 2.0,
            y0 + h + 36.0,
            escape(&p.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle" transform="rotate(-90 {} {})">{}</text>"#,
            x0 - 52.0,
            y0 + h / 2.0,
            x0 - 52.0,
            y0 + h / 2.0,
            escape(&p.y_label)
        );
        for se in &p.series {
            let n = se.x.len().min(se.y.len());
            let stride = n.div_ceil(2000).max(1);
            let mut d = String::new();
            for k in (0..n)
                .step_by(stride)
                .chain(std::iter::once(n.saturating_sub(1)))
            {
                let (x, y) = (se.x[k], se.y[k]);
                if !(x.is_finite() && y.is_finite()) || (p.log_y && y <= 0.0) {
                    continue;
                }
                let _ = write!(
                    d,
                    "{:.2},{:.2} ",
                    sx(x),
                    sy(y).clamp(y0 - 5.0, y0 + h + 5.0)
                );
            }
            if se.markers {
                for pt in d.split_whitespace() {
                    if let Some((cx, cy)) = pt.split_once(',') {
                        let _ = writeln!(
                            s,
                            r#"<circle cx="{cx}" cy="{cy}" r="3" fill="{}" fill-opacity="0.75"/>"#,
                            se.color
                        );
                    }
                }
                continue;
            }
            let dash = if se.dashed {
                r#" stroke-dasharray="6,4""#
            } else {
                ""
            };
            let _ = writeln!(
                s,
                r#"<polyline fill="none" stroke="{}" stroke-width="1.5"{dash} points="{}"/>"#,
                se.color,
                d.trim_end()
            );
        }
        for (k, se) in p.series.iter().enumerate() {
            let (lx, ly) = (
                i as f64 * pw + 20.0 + (k % per_row) as f64 * col_w,
                ph + 4.0 + 18.0 * (k / per_row) as f64,
            );
            let dash = if se.dashed {
                r#" stroke-dasharray="6,4""#
            } else {
                ""
            };
            if se.markers {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{}" cy="{ly}" r="3" fill="{}"/>"#,
                    lx + 11.0,
                    se.color
                );
            } else {
                let _ = writeln!(
                    s,
                    r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{}" stroke-width="2"{dash}/>"#,
                    lx + 22.0,
                    se.color
                );
            }
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}">{}</text>"#,
                lx + 27.0,
                ly + 4.0,
                escape(&se.name)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// One x-y slice of a scalar field on a regular grid (`values[iy * nx + ix]`, NaN = no data).
pub struct Slice {
    pub title: String,
    pub nx: usize,
    pub ny: usize,
    pub x0: f64,
    pub y0: f64,
    pub step: f64,
    pub values: Vec<f64>,
}

fn ramp(t: f64) -> String {
    // A perceptual-ish blue → green → yellow ramp.
    let stops = [
        (0.0, (68, 1, 84)),
        (0.25, (59, 82, 139)),
        (0.5, (33, 145, 140)),
        (0.75, (94, 201, 98)),
        (1.0, (253, 231, 37)),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = stops.iter().position(|s| s.0 >= t).unwrap_or(4).max(1);
    let (a, b) = (stops[k - 1], stops[k]);
    let u = (t - a.0) / (b.0 - a.0);
    let mix = |x: u8, y: u8| (f64::from(x) + u * (f64::from(y) - f64::from(x))).round() as u8;
    format!(
        "#{:02x}{:02x}{:02x}",
        mix(a.1.0, b.1.0),
        mix(a.1.1, b.1.1),
        mix(a.1.2, b.1.2)
    )
}

/// Heat maps of slices side by side on a shared log colour scale, with a colour bar.
pub fn render_heatmaps(title: &str, label: &str, slices: &[Slice]) -> String {
    let (pw, ph, m) = (300.0, 300.0, 45.0);
    let width = slices.len() as f64 * pw + 90.0;
    let height = ph + 40.0;
    let finite: Vec<f64> = slices
        .iter()
        .flat_map(|s| s.values.iter().copied())
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v.log10()), b.max(v.log10()))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi.max(lo + 1e-9))
    } else {
        (0.0, 1.0)
    };
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="16" text-anchor="middle" font-size="14">{}</text>"#,
        width / 2.0,
        escape(title)
    );
    for (i, sl) in slices.iter().enumerate() {
        let (x0, y0) = (i as f64 * pw + m, 40.0);
        let side = pw - m - 10.0;
        let cw = side / sl.nx.max(1) as f64;
        let chh = side / sl.ny.max(1) as f64;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            x0 + side / 2.0,
            y0 - 6.0,
            escape(&sl.title)
        );
        for iy in 0..sl.ny {
            for ix in 0..sl.nx {
                let v = sl.values[iy * sl.nx + ix];
                let fill = if v.is_finite() && v > 0.0 {
                    ramp((v.log10() - lo) / (hi - lo))
                } else {
                    "#eeeeee".into()
                };
                let _ = writeln!(
                    s,
                    r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{fill}"/>"#,
                    x0 + ix as f64 * cw,
                    y0 + side - (iy + 1) as f64 * chh,
                    cw + 0.05,
                    chh + 0.05
                );
            }
        }
        let _ = writeln!(
            s,
            r##"<rect x="{x0}" y="{y0}" width="{side}" height="{side}" fill="none" stroke="#333"/>"##
        );
        let xs = format!(
            "x {:.3} … {:.3} m",
            sl.x0,
            sl.x0 + (sl.nx - 1) as f64 * sl.step
        );
        let ys = format!(
            "y {:.3} … {:.3} m",
            sl.y0,
            sl.y0 + (sl.ny - 1) as f64 * sl.step
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            x0 + side / 2.0,
            y0 + side + 14.0,
            xs
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle" transform="rotate(-90 {} {})">{}</text>"#,
            x0 - 8.0,
            y0 + side / 2.0,
            x0 - 8.0,
            y0 + side / 2.0,
            ys
        );
    }
    let bx = slices.len() as f64 * pw + 20.0;
    for k in 0..50 {
        let t = k as f64 / 49.0;
        let _ = writeln!(
            s,
            r#"<rect x="{bx}" y="{:.2}" width="16" height="5.3" fill="{}"/>"#,
            40.0 + (1.0 - t) * 250.0,
            ramp(t)
        );
    }
    // Colour-bar ends in the data's units (the scale itself is logarithmic).
    let (top, bottom) = (10f64.powf(hi), 10f64.powf(lo));
    let _ = writeln!(
        s,
        r#"<text x="{}" y="44">{}</text>"#,
        bx + 20.0,
        fmt_tick(top, top)
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="294">{}</text>"#,
        bx + 20.0,
        fmt_tick(bottom, bottom)
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" transform="rotate(-90 {} {})">{}</text>"#,
        bx + 60.0,
        200.0,
        bx + 60.0,
        200.0,
        escape(label)
    );
    s.push_str("</svg>\n");
    s
}

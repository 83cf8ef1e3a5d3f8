//! Minimal plots (linear or log y line and scatter plots, heat maps), enough to reproduce the
//! paper's figures without a plotting stack: panels side by side, 1-2-5 ticks, a legend,
//! decimated polylines. Each plot is built once as a [`Figure`] and written as SVG and PNG.

mod figure;
pub mod raster;

pub use figure::{Anchor, Figure, Rgb};
use std::path::{Path, PathBuf};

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

/// 1-2-5 ticks covering `[lo, hi]`: each one computed from its index (no running sum, so a
/// step below an ulp of the values cannot stall the loop) and at most 64 of them.
fn ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64) {
    let step = nice_step(hi - lo, target);
    if !(step.is_finite() && step > 0.0) {
        return (vec![lo], 1.0);
    }
    let first = (lo / step).ceil();
    let count = ((hi + 1e-12 * step) / step).floor() - first + 1.0;
    if !count.is_finite() || count < 1.0 {
        return (vec![lo], step);
    }
    let n = count.min(64.0) as usize;
    ((0..n).map(|i| (first + i as f64) * step).collect(), step)
}

/// Widens a degenerate span (equal ends, or a few ulps apart) to a visible one around its
/// centre, so the axis has ticks and the data a line.
fn widen(lo: f64, hi: f64) -> (f64, f64) {
    let scale = lo.abs().max(hi.abs());
    if hi - lo > 1e-9 * scale && hi > lo {
        return (lo, hi);
    }
    let c = 0.5 * (lo + hi);
    let half = 1e-3f64.max(c.abs() * 0.1);
    (c - half, c + half)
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

/// Renders panels side by side as one figure.
pub fn render(title: &str, panels: &[Panel]) -> Figure {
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
    let (frame, grid) = (Rgb(0x33, 0x33, 0x33), Rgb(0xcc, 0xcc, 0xcc));
    let mut f = Figure::new(width, height);
    f.text(width / 2.0, 18.0, title, Anchor::Middle, 15.0);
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
        (xmin, xmax) = widen(xmin, xmax);
        if p.log_y {
            ymin = ymin.floor();
            ymax = ymax.ceil().max(ymin + 1.0);
        } else {
            (ymin, ymax) = widen(ymin, ymax);
            let pad = 0.05 * (ymax - ymin);
            ymin -= pad;
            ymax += pad;
        }
        let sx = |x: f64| x0 + (x - xmin) / (xmax - xmin) * w;
        let sy = |y: f64| y0 + h - (fy(y) - ymin) / (ymax - ymin) * h;
        f.text(
            x0 + w / 2.0,
            y0 - 10.0,
            p.title.as_str(),
            Anchor::Middle,
            13.0,
        );
        // x ticks
        let (xt, step) = ticks(xmin, xmax, 6);
        for t in xt {
            let x = sx(t);
            f.line((x, y0), (x, y0 + h), grid, 1.0);
            f.text(x, y0 + h + 16.0, fmt_tick(t, step), Anchor::Middle, 12.0);
        }
        // y ticks: decades on a log axis, 1-2-5 steps on a linear one
        let ticks: Vec<(f64, String)> = if p.log_y {
            let inc = ((ymax - ymin) / 8.0).ceil().max(1.0);
            let mut e = ymin;
            let mut v = Vec::new();
            while e <= ymax + 1e-9 {
                v.push((
                    y0 + h - (e - ymin) / (ymax - ymin) * h,
                    format!("1e{}", e as i64),
                ));
                e += inc;
            }
            v
        } else {
            let (yt, step) = ticks(ymin, ymax, 6);
            yt.into_iter().map(|t| (sy(t), fmt_tick(t, step))).collect()
        };
        for (y, label) in ticks {
            f.line((x0, y), (x0 + w, y), grid, 1.0);
            f.text(x0 - 5.0, y + 4.0, label, Anchor::End, 12.0);
        }
        f.rect(x0, y0, w, h, None, Some(frame));
        f.text(
            x0 + w / 2.0,
            y0 + h + 36.0,
            p.x_label.as_str(),
            Anchor::Middle,
            12.0,
        );
        f.vtext(x0 - 52.0, y0 + h / 2.0, p.y_label.as_str(), 12.0);
        for se in &p.series {
            let n = se.x.len().min(se.y.len());
            let stride = n.div_ceil(2000).max(1);
            let color = Rgb::hex(se.color);
            let points: Vec<(f64, f64)> = (0..n)
                .step_by(stride)
                .chain(std::iter::once(n.saturating_sub(1)))
                .filter(|&k| k < n)
                .map(|k| (se.x[k], se.y[k]))
                .filter(|&(x, y)| x.is_finite() && y.is_finite() && !(p.log_y && y <= 0.0))
                .map(|(x, y)| (sx(x), sy(y).clamp(y0 - 5.0, y0 + h + 5.0)))
                .collect();
            if se.markers {
                for (cx, cy) in points {
                    f.circle(cx, cy, 3.0, color, 0.75);
                }
            } else if !points.is_empty() {
                f.path(points, color, 1.5, se.dashed);
            }
        }
        for (k, se) in p.series.iter().enumerate() {
            let (lx, ly) = (
                i as f64 * pw + 20.0 + (k % per_row) as f64 * col_w,
                ph + 4.0 + 18.0 * (k / per_row) as f64,
            );
            let color = Rgb::hex(se.color);
            if se.markers {
                f.circle(lx + 11.0, ly, 3.0, color, 1.0);
            } else {
                f.path(vec![(lx, ly), (lx + 22.0, ly)], color, 2.0, se.dashed);
            }
            f.text(lx + 27.0, ly + 4.0, se.name.as_str(), Anchor::Start, 12.0);
        }
    }
    f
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

fn ramp(t: f64) -> Rgb {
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
    Rgb(mix(a.1.0, b.1.0), mix(a.1.1, b.1.1), mix(a.1.2, b.1.2))
}

/// Heat maps of slices side by side on a shared log colour scale, with a colour bar.
pub fn render_heatmaps(title: &str, label: &str, slices: &[Slice]) -> Figure {
    let (pw, ph, m) = (300.0, 300.0, 45.0);
    let width = slices.len() as f64 * pw + 90.0;
    let height = ph + 40.0;
    let (lo, hi) = slices
        .iter()
        .flat_map(|s| s.values.iter().copied())
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v.log10()), b.max(v.log10()))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi.max(lo + 1e-9))
    } else {
        (0.0, 1.0)
    };
    let mut f = Figure::new(width, height);
    f.text(width / 2.0, 16.0, title, Anchor::Middle, 14.0);
    for (i, sl) in slices.iter().enumerate() {
        let (x0, y0) = (i as f64 * pw + m, 40.0);
        let side = pw - m - 10.0;
        let cw = side / sl.nx.max(1) as f64;
        let chh = side / sl.ny.max(1) as f64;
        f.text(
            x0 + side / 2.0,
            y0 - 6.0,
            sl.title.as_str(),
            Anchor::Middle,
            11.0,
        );
        for iy in 0..sl.ny {
            for ix in 0..sl.nx {
                let v = sl.values[iy * sl.nx + ix];
                let fill = if v.is_finite() && v > 0.0 {
                    ramp((v.log10() - lo) / (hi - lo))
                } else {
                    Rgb(0xee, 0xee, 0xee)
                };
                f.rect(
                    x0 + ix as f64 * cw,
                    y0 + side - (iy + 1) as f64 * chh,
                    cw + 0.05,
                    chh + 0.05,
                    Some(fill),
                    None,
                );
            }
        }
        f.rect(x0, y0, side, side, None, Some(Rgb(0x33, 0x33, 0x33)));
        let last = |o: f64, n: usize| o + n.saturating_sub(1) as f64 * sl.step;
        let xs = format!("x {:.3} … {:.3} m", sl.x0, last(sl.x0, sl.nx));
        let ys = format!("y {:.3} … {:.3} m", sl.y0, last(sl.y0, sl.ny));
        f.text(x0 + side / 2.0, y0 + side + 14.0, xs, Anchor::Middle, 11.0);
        f.vtext(x0 - 8.0, y0 + side / 2.0, ys, 11.0);
    }
    let bx = slices.len() as f64 * pw + 20.0;
    for k in 0..50 {
        let t = k as f64 / 49.0;
        f.rect(bx, 40.0 + (1.0 - t) * 250.0, 16.0, 5.3, Some(ramp(t)), None);
    }
    // Colour-bar ends in the data's units (the scale itself is logarithmic).
    let (top, bottom) = (10f64.powf(hi), 10f64.powf(lo));
    f.text(bx + 20.0, 44.0, fmt_tick(top, top), Anchor::Start, 11.0);
    f.text(
        bx + 20.0,
        294.0,
        fmt_tick(bottom, bottom),
        Anchor::Start,
        11.0,
    );
    f.vtext(bx + 60.0, 200.0, label, 11.0);
    f
}

/// Writes a figure as `path` with the extension `.svg` and as the same name with `.png` (both
/// atomically); returns the two paths.
pub fn save(path: &Path, fig: &Figure) -> std::io::Result<[PathBuf; 2]> {
    let (svg, png) = (path.with_extension("svg"), path.with_extension("png"));
    crate::write_file(&svg, fig.svg())?;
    crate::write_file(&png, raster::png(fig))?;
    Ok([svg, png])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 14's hang: a data span of one ulp gave a step below half an ulp, and the running
    /// sum `t += step` never passed the end. Ticks now come from their index, at most 64.
    #[test]
    fn ticks_terminate_on_degenerate_and_huge_spans() {
        let x = 0.2_f64;
        let next = f64::from_bits(x.to_bits() + 1);
        let (t, _) = ticks(x, next, 6);
        assert!(!t.is_empty() && t.len() <= 64);
        let (lo, hi) = widen(x, next);
        assert!(hi - lo > 1e-4, "{lo} {hi}");
        let (t, step) = ticks(lo, hi, 6);
        assert!((2..=12).contains(&t.len()), "{t:?}");
        assert!(t.iter().all(|v| (lo..=hi + 1e-12 * step).contains(v)));
        // Ordinary spans keep their 1-2-5 ticks.
        assert_eq!(
            ticks(0.0, 1.0, 6).0,
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        assert!(ticks(-1e300, 1e300, 6).0.len() <= 64);
        assert_eq!(widen(1.0, 1.0), (0.9, 1.1));
    }
}

//! The paper's figures, built once as a [`Figure`] (a display list) and written as SVG; the PNG
//! is that SVG rendered by resvg with the bundled DejaVu Sans, so the two are one figure.
//!
//! Layout rules (checked from the SVG by the tests): every text is at least 7 pt when the
//! figure is printed 3.5 inches wide (font size ≥ width / 36); spatial panels have equal
//! aspect; log axes carry 10ⁿ labels and minor ticks; markers lie inside their frame (the axes
//! are padded); the palette is Okabe–Ito (colour-blind safe, no red against green); heat maps
//! have axis ticks in metres and a colour bar with decade ticks. Each panel is an SVG group
//! `<g class="panel" data-frame="x y w h" data-x="lo hi" data-y="lo hi" …>`.
//!
//! Why resvg and not plotters for both outputs: with resvg the PNG is *the* SVG rendered, so
//! any SVG viewer shows the same picture; plotters draws its SVG and bitmap backends separately,
//! which is how the two outputs came to differ before.

mod figure;

pub use figure::{Anchor, Figure, Rgb};
use std::path::{Path, PathBuf};

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// A polyline of this width, optionally dashed.
    Line {
        /// Stroke width (user units).
        width: f64,
        /// Dashed (passive joints, a reference path).
        dashed: bool,
    },
    /// A dot at each point (a scatter plot).
    Markers,
}

/// One line, or one set of points.
pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub color: &'static str,
    pub style: Style,
}

impl Series {
    /// A solid line of the default width.
    pub fn line(name: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: &'static str) -> Self {
        Self {
            name: name.into(),
            x,
            y,
            color,
            style: Style::Line {
                width: 2.0,
                dashed: false,
            },
        }
    }

    /// The same series drawn with `style`.
    #[must_use]
    pub fn styled(mut self, style: Style) -> Self {
        self.style = style;
        self
    }
}

/// One set of axes.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_y: bool,
    /// One metre (or unit) is as long on x as on y (spatial projections).
    pub equal_aspect: bool,
    pub series: Vec<Series>,
}

/// Okabe–Ito, the colour-blind-safe palette (yellow last: it is faint on white).
pub const COLORS: [&str; 8] = [
    "#0072b2", "#e69f00", "#009e73", "#d55e00", "#cc79a7", "#56b4e9", "#000000", "#f0e442",
];

/// Figure width in user units; text sizes follow from it (≥ width / 36: 7 pt at 3.5 in).
const WIDTH: f64 = 720.0;
/// Tick labels, axis labels and legend.
const FONT: f64 = 21.0;
/// Figure and panel titles.
const TITLE: f64 = 23.0;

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

/// The x ticks of a frame `w` units wide over `[lo, hi]` (about one per 90 units) and which
/// of them carry a label: every `k`-th (by the tick's multiple of the step, so labels land on
/// round values), the fewest that keep neighbouring labels half a character apart
/// (`−0.14−0.12−0.1` ran together on a narrow panel, issue 24). The others are unlabelled ticks.
fn x_ticks(lo: f64, hi: f64, w: f64) -> (Vec<(f64, Option<String>)>, f64) {
    let (t, step) = ticks(lo, hi, (w / 90.0).round().max(2.0) as usize);
    let spacing = w * step / (hi - lo);
    let index = |v: f64| (v / step).round() as i64;
    let width = |v: f64| text_width(&fmt_tick(v, step), FONT);
    // The fewest skipped: neighbouring labels, k ticks apart, half a character clear.
    let fits = |k: i64| {
        let on: Vec<f64> = t
            .iter()
            .copied()
            .filter(|&v| index(v).rem_euclid(k) == 0)
            .collect();
        on.windows(2).all(|p| {
            let room = spacing * (index(p[1]) - index(p[0])) as f64;
            room >= 0.5 * (width(p[0]) + width(p[1])) + 0.5 * FONT
        })
    };
    let k = if spacing > 0.0 && spacing.is_finite() {
        (1..=64).find(|&k| fits(k)).unwrap_or(64)
    } else {
        1
    };
    let labelled = t
        .iter()
        .map(|&v| {
            let label = index(v).rem_euclid(k) == 0;
            (v, label.then(|| fmt_tick(v, step)))
        })
        .collect();
    (labelled, step)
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

/// A linear tick label: shortest decimal, typographic minus.
fn fmt_tick(v: f64, step: f64) -> String {
    if v.abs() < 1e-9 * step {
        return "0".into();
    }
    let s = if v.abs() >= 1e4 || v.abs() < 1e-3 {
        let e = v.abs().log10().floor() as i32;
        let m = v / 10f64.powi(e);
        if (m.abs() - 1.0).abs() < 1e-9 {
            format!("{}{}", if v < 0.0 { "-" } else { "" }, pow10(e))
        } else {
            format!("{}×{}", trim(&format!("{m:.2}")), pow10(e))
        }
    } else {
        let decimals = (-step.log10().floor()).max(0.0) as usize;
        trim(&format!("{v:.decimals$}"))
    };
    s.replace('-', "−")
}

fn trim(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// `10ⁿ` with Unicode superscripts.
fn pow10(e: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if e < 0 {
        s.push('⁻');
    }
    for d in e.unsigned_abs().to_string().bytes() {
        s.push(SUP[usize::from(d - b'0')]);
    }
    s
}

/// Decade ticks of a log axis over `[lo, hi]` (exponents): the majors (every `k`-th decade
/// so at most 7 are labelled) and the minors (2…9 × 10ⁿ, and the skipped decades).
fn log_ticks(lo: f64, hi: f64) -> (Vec<i32>, Vec<f64>) {
    let (a, b) = (lo.floor() as i32, hi.ceil() as i32);
    let k = (b - a).div_euclid(7) + 1;
    let majors: Vec<i32> = (a..=b).filter(|e| (e - a) % k == 0).collect();
    let mut minors = Vec::new();
    for e in a..b {
        if (b - a) <= 12 {
            minors.extend((2..10).map(|d| f64::from(e) + f64::from(d).log10()));
        }
        if (e - a) % k != 0 {
            minors.push(f64::from(e));
        }
    }
    minors.retain(|m| (lo..=hi).contains(m));
    (majors, minors)
}

/// The data span of a panel's series (log₁₀ of y on a log axis).
fn span(p: &Panel) -> (f64, f64, f64, f64) {
    let fy = |v: f64| if p.log_y { v.log10() } else { v };
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in p.series.iter().flat_map(|se| se.x.iter().zip(&se.y)) {
        if x.is_finite() && y.is_finite() && (!p.log_y || *y > 0.0) {
            xmin = xmin.min(*x);
            xmax = xmax.max(*x);
            ymin = ymin.min(fy(*y));
            ymax = ymax.max(fy(*y));
        }
    }
    if !xmin.is_finite() {
        return (0.0, 1.0, 0.0, 1.0);
    }
    (xmin, xmax, ymin, ymax)
}

/// The axes' ranges: padded 5 % where markers or a spatial path must stay inside the frame,
/// log axes to whole decades, equal aspect by widening the narrower range about its centre.
fn ranges(p: &Panel, w: f64, h: f64) -> (f64, f64, f64, f64) {
    let (xmin, xmax, ymin, ymax) = span(p);
    let (mut xmin, mut xmax) = widen(xmin, xmax);
    let pad_x = p.equal_aspect || p.series.iter().any(|s| s.style == Style::Markers);
    if pad_x {
        let pad = 0.05 * (xmax - xmin);
        (xmin, xmax) = (xmin - pad, xmax + pad);
    }
    let (mut ymin, mut ymax) = if p.log_y {
        // Zeros of a line (drawn on the bottom edge) need a decade below the smallest value.
        let zeros = p
            .series
            .iter()
            .any(|se| matches!(se.style, Style::Line { .. }) && se.y.contains(&0.0));
        let lo = ymin.floor()
            - if zeros && ymin.floor() == ymin {
                1.0
            } else {
                0.0
            };
        (lo, ymax.ceil().max(lo + 1.0))
    } else {
        let (lo, hi) = widen(ymin, ymax);
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    };
    if p.equal_aspect && !p.log_y {
        let s = ((xmax - xmin) / w).max((ymax - ymin) / h);
        let (cx, cy) = (0.5 * (xmin + xmax), 0.5 * (ymin + ymax));
        (xmin, xmax) = (cx - 0.5 * s * w, cx + 0.5 * s * w);
        (ymin, ymax) = (cy - 0.5 * s * h, cy + 0.5 * s * h);
    }
    (xmin, xmax, ymin, ymax)
}

fn text_width(s: &str, size: f64) -> f64 {
    0.62 * size * s.chars().count() as f64
}

/// A figure title broken at spaces into lines that fit the figure's width (a long title was
/// clipped on both sides, issue 24); a word longer than a line stays whole on its own line.
fn title_lines(title: &str) -> Vec<String> {
    let room = WIDTH - 24.0;
    let mut lines: Vec<String> = Vec::new();
    for word in title.split(' ') {
        match lines.last_mut() {
            Some(line) if text_width(&format!("{line} {word}"), TITLE) <= room => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// Height the title takes above the panels (40 for one line, 28 more per extra line).
fn title_height(lines: &[String]) -> f64 {
    40.0 + 28.0 * lines.len().saturating_sub(1) as f64
}

/// Draws the title's lines, centred, from the top.
fn draw_title(f: &mut Figure, lines: &[String]) {
    for (k, line) in lines.iter().enumerate() {
        f.text(
            WIDTH / 2.0,
            28.0 + 28.0 * k as f64,
            line.as_str(),
            Anchor::Middle,
            TITLE,
        );
    }
}

/// Renders panels in a grid of at most two columns, with one legend below.
pub fn render(title: &str, panels: &[Panel]) -> Figure {
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    let cell_w = WIDTH / cols as f64;
    let cell_h = if cols == 1 { 470.0 } else { 360.0 };
    let (ml, mr, mt, mb) = (104.0, 18.0, 44.0, 78.0);
    let title = title_lines(title);
    let top = title_height(&title);
    // The legend: one entry per distinct series name, in order.
    let mut entries: Vec<&Series> = Vec::new();
    for se in panels.iter().flat_map(|p| &p.series) {
        if !entries.iter().any(|e| e.name == se.name) {
            entries.push(se);
        }
    }
    let entry_w = entries
        .iter()
        .map(|e| text_width(&e.name, FONT) + 58.0)
        .fold(0.0, f64::max);
    let per_row = ((WIDTH - 20.0) / entry_w).floor().max(1.0) as usize;
    let legend_rows = entries.len().div_ceil(per_row);
    let height = top + rows as f64 * cell_h + 30.0 * legend_rows as f64 + 14.0;
    let (frame, grid) = (Rgb(0x33, 0x33, 0x33), Rgb(0xdd, 0xdd, 0xdd));
    let mut f = Figure::new(WIDTH, height);
    draw_title(&mut f, &title);
    for (i, p) in panels.iter().enumerate() {
        let x0 = (i % cols) as f64 * cell_w + ml;
        let y0 = top + (i / cols) as f64 * cell_h + mt;
        let (w, h) = (cell_w - ml - mr, cell_h - mt - mb);
        let (xmin, xmax, ymin, ymax) = ranges(p, w, h);
        let fy = |v: f64| if p.log_y { v.log10() } else { v };
        let sx = |x: f64| x0 + (x - xmin) / (xmax - xmin) * w;
        let sy = |y: f64| (y0 + h - (fy(y) - ymin) / (ymax - ymin) * h).clamp(y0, y0 + h);
        f.group(
            "panel",
            vec![
                ("frame", format!("{x0} {y0} {w} {h}")),
                ("x", format!("{xmin:e} {xmax:e}")),
                ("y", format!("{ymin:e} {ymax:e}")),
                ("log-y", p.log_y.to_string()),
                ("equal-aspect", p.equal_aspect.to_string()),
                ("y-label", p.y_label.clone()),
            ],
        );
        f.text(
            x0 + w / 2.0,
            y0 - 12.0,
            p.title.as_str(),
            Anchor::Middle,
            FONT,
        );
        // x ticks: 1-2-5, about one per 90 units, fewer where the labels would touch.
        f.group("ticks", vec![("axis", "x".into())]);
        let (xt, _) = x_ticks(xmin, xmax, w);
        for (t, label) in xt {
            let x = sx(t);
            f.line((x, y0), (x, y0 + h), grid, 1.0);
            f.line((x, y0 + h), (x, y0 + h + 7.0), frame, 1.0);
            if let Some(label) = label {
                f.text(x, y0 + h + 28.0, label, Anchor::Middle, FONT);
            }
        }
        f.end();
        f.group("ticks", vec![("axis", "y".into())]);
        if p.log_y {
            let (majors, minors) = log_ticks(ymin, ymax);
            for e in majors {
                let y = y0 + h - (f64::from(e) - ymin) / (ymax - ymin) * h;
                f.line((x0, y), (x0 + w, y), grid, 1.0);
                f.line((x0 - 7.0, y), (x0, y), frame, 1.0);
                f.text(x0 - 10.0, y + 7.0, pow10(e), Anchor::End, FONT);
            }
            f.end();
            f.group("minor-ticks", vec![("axis", "y".into())]);
            for m in minors {
                let y = y0 + h - (m - ymin) / (ymax - ymin) * h;
                f.line((x0 - 4.0, y), (x0, y), frame, 1.0);
            }
        } else {
            let (yt, step) = ticks(ymin, ymax, (h / 60.0).round().max(2.0) as usize);
            for t in yt {
                let y = sy(t);
                f.line((x0, y), (x0 + w, y), grid, 1.0);
                f.line((x0 - 7.0, y), (x0, y), frame, 1.0);
                f.text(x0 - 10.0, y + 7.0, fmt_tick(t, step), Anchor::End, FONT);
            }
        }
        f.end();
        f.text(
            x0 + w / 2.0,
            y0 + h + 60.0,
            p.x_label.as_str(),
            Anchor::Middle,
            FONT,
        );
        f.vtext(x0 - 84.0, y0 + h / 2.0, p.y_label.as_str(), FONT);
        // Lines first (thick before thin, so a thin reference drawn later stays visible on a
        // thick curve it coincides with), markers last.
        let mut order: Vec<&Series> = p.series.iter().collect();
        order.sort_by(|a, b| {
            let key = |s: &Series| match s.style {
                Style::Line { width, .. } => -width,
                Style::Markers => f64::INFINITY,
            };
            key(a).total_cmp(&key(b))
        });
        for se in order {
            let n = se.x.len().min(se.y.len());
            let stride = n.div_ceil(2000).max(1);
            let color = Rgb::hex(se.color);
            let line = matches!(se.style, Style::Line { .. });
            let points: Vec<(f64, f64)> = (0..n)
                .step_by(stride)
                .chain(std::iter::once(n.saturating_sub(1)))
                .filter(|&k| k < n)
                .map(|k| (se.x[k], se.y[k]))
                .filter(|&(x, y)| x.is_finite() && y.is_finite() && !(p.log_y && y <= 0.0 && !line))
                // A zero on a log axis (an empty histogram bin) lies on the frame's bottom
                // edge, a decade below the smallest positive value (see `ranges`).
                .map(|(x, y)| (sx(x), if p.log_y && y <= 0.0 { y0 + h } else { sy(y) }))
                .collect();
            f.group("series", vec![("name", se.name.clone())]);
            match se.style {
                Style::Markers => {
                    for (cx, cy) in points {
                        f.circle(cx, cy, 4.0, color, 0.8);
                    }
                }
                Style::Line { width, dashed } if !points.is_empty() => {
                    f.path(points, color, width, dashed);
                }
                Style::Line { .. } => {}
            }
            f.end();
        }
        f.rect(x0, y0, w, h, None, Some(frame));
        f.end();
    }
    f.group("legend", vec![]);
    let ly0 = top + rows as f64 * cell_h + 12.0;
    for (k, se) in entries.iter().enumerate() {
        let (lx, ly) = (
            14.0 + (k % per_row) as f64 * entry_w,
            ly0 + 30.0 * (k / per_row) as f64,
        );
        let color = Rgb::hex(se.color);
        match se.style {
            Style::Markers => f.circle(lx + 18.0, ly, 5.0, color, 1.0),
            Style::Line { width, dashed } => {
                f.path(
                    vec![(lx, ly), (lx + 36.0, ly)],
                    color,
                    width.max(2.0),
                    dashed,
                );
            }
        }
        f.text(lx + 46.0, ly + 7.0, se.name.as_str(), Anchor::Start, FONT);
    }
    f.end();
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

/// Viridis (perceptually uniform, colour-blind safe), by five stops.
fn ramp(t: f64) -> Rgb {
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

/// Colour-bar ticks over `[lo, hi]` (log₁₀): every decade inside, and 2× and 5× when the range
/// holds fewer than two decades, each with its label.
fn bar_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    // Decades; within two decades also 2× and 5×; and where that leaves fewer than two ticks
    // (data spanning less than a decade, e.g. 2.8–4.7 mm: the bar had no labels, issue 24)
    // every mantissa 1…9, then linear 1-2-5 ticks of the values themselves.
    let few = hi - lo < 2.0;
    let mantissas = |ds: &[u8]| {
        let mut out = Vec::new();
        for e in (lo.floor() as i32)..=(hi.ceil() as i32) {
            for &d in ds {
                if d > 1 && !few {
                    continue;
                }
                let v = f64::from(e) + f64::from(d).log10();
                if (lo - 1e-9..=hi + 1e-9).contains(&v) {
                    let label = if d == 1 {
                        pow10(e)
                    } else {
                        format!("{d}×{}", pow10(e))
                    };
                    out.push((v, label));
                }
            }
        }
        out
    };
    let out = mantissas(&[1, 2, 5]);
    if out.len() >= 2 {
        return out;
    }
    let out = mantissas(&[1, 2, 3, 4, 5, 6, 7, 8, 9]);
    if out.len() >= 2 {
        return out;
    }
    let (a, b) = (10f64.powf(lo), 10f64.powf(hi));
    let (t, step) = ticks(a, b, 3);
    t.into_iter()
        .filter(|&v| v > 0.0)
        .map(|v| (v.log10(), fmt_tick(v, step)))
        .collect()
}

/// Heat maps of slices in a grid of at most two columns on a shared log colour scale, with
/// axis ticks in metres and a colour bar with decade ticks on the right.
pub fn render_heatmaps(title: &str, label: &str, slices: &[Slice]) -> Figure {
    let cols = slices.len().clamp(1, 2);
    let rows = slices.len().div_ceil(cols).max(1);
    let bar_w = 150.0;
    let cell = (WIDTH - bar_w) / cols as f64;
    let (ml, mr, mt, mb) = (96.0, 14.0, 40.0, 70.0);
    let title = title_lines(title);
    let top = title_height(&title);
    let height = top + rows as f64 * (cell - ml - mr + mt + mb) + 10.0;
    let (lo, hi) = slices
        .iter()
        .flat_map(|s| s.values.iter().copied())
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v.log10()), b.max(v.log10()))
        });
    let (lo, hi) = if lo.is_finite() {
        if hi - lo < 1e-9 {
            (lo - 0.5, hi + 0.5)
        } else {
            (lo, hi)
        }
    } else {
        (0.0, 1.0)
    };
    let frame = Rgb(0x33, 0x33, 0x33);
    let mut f = Figure::new(WIDTH, height);
    draw_title(&mut f, &title);
    let side = cell - ml - mr;
    for (i, sl) in slices.iter().enumerate() {
        let x0 = (i % cols) as f64 * cell + ml;
        let y0 = top + (i / cols) as f64 * (side + mt + mb) + mt;
        // Cells are `step` square; the map keeps equal aspect inside the square frame.
        let (nx, ny) = (sl.nx.max(1) as f64, sl.ny.max(1) as f64);
        let px = side / nx.max(ny);
        let (w, h) = (px * nx, px * ny);
        let (xa, ya) = (sl.x0 - 0.5 * sl.step, sl.y0 - 0.5 * sl.step);
        let (xb, yb) = (xa + nx * sl.step, ya + ny * sl.step);
        f.group(
            "panel",
            vec![
                ("frame", format!("{x0} {} {w} {h}", y0 + side - h)),
                ("x", format!("{xa:e} {xb:e}")),
                ("y", format!("{ya:e} {yb:e}")),
                ("equal-aspect", "true".into()),
            ],
        );
        let fy0 = y0 + side - h;
        f.text(
            x0 + side / 2.0,
            y0 - 10.0,
            sl.title.as_str(),
            Anchor::Middle,
            FONT,
        );
        for iy in 0..sl.ny {
            for ix in 0..sl.nx {
                let v = sl.values[iy * sl.nx + ix];
                let fill = if v.is_finite() && v > 0.0 {
                    ramp((v.log10() - lo) / (hi - lo))
                } else {
                    Rgb(0xdd, 0xdd, 0xdd)
                };
                f.rect(
                    x0 + ix as f64 * px,
                    fy0 + h - (iy + 1) as f64 * px,
                    // Overlapping by 0.6 units: anti-aliased neighbours leave no seam.
                    px + 0.6,
                    px + 0.6,
                    Some(fill),
                    None,
                );
            }
        }
        f.rect(x0, fy0, w, h, None, Some(frame));
        let sx = |x: f64| x0 + (x - xa) / (xb - xa) * w;
        let sy = |y: f64| fy0 + h - (y - ya) / (yb - ya) * h;
        f.group("ticks", vec![("axis", "x".into())]);
        let (xt, step) = ticks(xa, xb, 3);
        for t in xt {
            f.line((sx(t), fy0 + h), (sx(t), fy0 + h + 7.0), frame, 1.0);
            f.text(
                sx(t),
                fy0 + h + 28.0,
                fmt_tick(t, step),
                Anchor::Middle,
                FONT,
            );
        }
        f.end();
        f.group("ticks", vec![("axis", "y".into())]);
        let (yt, step) = ticks(ya, yb, 3);
        for t in yt {
            f.line((x0 - 7.0, sy(t)), (x0, sy(t)), frame, 1.0);
            f.text(x0 - 10.0, sy(t) + 7.0, fmt_tick(t, step), Anchor::End, FONT);
        }
        f.end();
        f.text(x0 + w / 2.0, fy0 + h + 58.0, "x (m)", Anchor::Middle, FONT);
        f.vtext(x0 - 76.0, fy0 + h / 2.0, "y (m)", FONT);
        f.end();
    }
    // The colour bar: 64 steps from lo (bottom) to hi (top), decade ticks.
    let (bx, by, bh) = (cols as f64 * cell + 16.0, top + mt, side);
    f.group(
        "colorbar",
        vec![(
            "range",
            format!("{:e} {:e}", 10f64.powf(lo), 10f64.powf(hi)),
        )],
    );
    for k in 0..64 {
        let t = (k as f64 + 0.5) / 64.0;
        f.rect(
            bx,
            by + (1.0 - (k + 1) as f64 / 64.0) * bh,
            22.0,
            bh / 64.0 + 0.6,
            Some(ramp(t)),
            None,
        );
    }
    f.rect(bx, by, 22.0, bh, None, Some(frame));
    f.group("ticks", vec![("axis", "colorbar".into())]);
    for (v, text) in bar_ticks(lo, hi) {
        let y = by + (1.0 - (v - lo) / (hi - lo)) * bh;
        f.line((bx + 22.0, y), (bx + 29.0, y), frame, 1.0);
        f.text(bx + 32.0, y + 7.0, text, Anchor::Start, FONT);
    }
    f.end();
    f.vtext(bx + 128.0, by + bh / 2.0, label, FONT);
    f.end();
    f
}

/// The PNG of a figure: its SVG rendered by resvg at 2 px per unit with the bundled DejaVu
/// Sans, on white.
pub fn png(fig: &Figure) -> std::io::Result<Vec<u8>> {
    let err = |e: String| std::io::Error::other(format!("rendering the PNG: {e}"));
    let mut opt = resvg::usvg::Options {
        font_family: figure::FONT_FAMILY.into(),
        ..Default::default()
    };
    opt.fontdb_mut()
        .load_font_data(dejavu::sans::regular().to_vec());
    let tree = resvg::usvg::Tree::from_str(&fig.svg(), &opt).map_err(|e| err(e.to_string()))?;
    let scale = 2.0f32;
    let (w, h) = (
        (fig.width * f64::from(scale)).round() as u32,
        (fig.height * f64::from(scale)).round() as u32,
    );
    let mut pixmap =
        resvg::tiny_skia::Pixmap::new(w, h).ok_or_else(|| err(format!("{w} × {h} px")))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().map_err(|e| err(e.to_string()))
}

/// Writes a figure as `path` with the extension `.svg` and as the same name with `.png` (both
/// atomically); returns the two paths.
pub fn save(path: &Path, fig: &Figure) -> std::io::Result<[PathBuf; 2]> {
    let (svg, png_path) = (path.with_extension("svg"), path.with_extension("png"));
    crate::write_file(&svg, fig.svg())?;
    crate::write_file(&png_path, png(fig)?)?;
    Ok([svg, png_path])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 14's hang: a data span of one ulp gave a step below half an ulp, and the running
    /// sum `t += step` never passed the end. Ticks now come from their index, at most 64.
    #[test]
    fn long_titles_wrap_inside_the_figure() {
        let long = "Servo latency at 1000 Hz (wait: spin): 10000 cycles, 0 deadline misses, \
                    compute p99 4.1 µs, achieved rate 1000 Hz";
        let lines = title_lines(long);
        assert!(lines.len() >= 2, "{lines:?}");
        assert!(
            lines.iter().all(|l| text_width(l, TITLE) <= WIDTH - 24.0),
            "{lines:?}"
        );
        assert_eq!(lines.join(" "), long);
        assert_eq!(title_lines("Tracking error"), ["Tracking error"]);
        // The panels move down by the extra lines, and every line is drawn.
        let p = || Panel {
            title: "p".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: false,
            equal_aspect: false,
            series: vec![Series::line("s", vec![0.0, 1.0], vec![0.0, 1.0], COLORS[0])],
        };
        let (one, two) = (render("short", &[p()]), render(long, &[p()]));
        assert!((two.height - one.height - 28.0 * (lines.len() - 1) as f64).abs() < 1e-9);
        let svg = two.svg();
        assert!(
            lines.iter().all(|l| svg.contains(&l.replace('&', "&amp;"))),
            "{svg}"
        );
    }

    #[test]
    fn x_tick_labels_never_touch() {
        for (lo, hi, w) in [
            (-0.145, -0.075, 250.0),
            (-0.16, -0.06, 300.0),
            (0.0, std::f64::consts::TAU, 600.0),
            (1e4, 1.3e4, 200.0),
            (-1e-4, 3e-4, 180.0),
        ] {
            let (t, _) = x_ticks(lo, hi, w);
            let px = |v: f64| w * (v - lo) / (hi - lo);
            let labels: Vec<(f64, String)> = t
                .iter()
                .filter_map(|(v, l)| l.clone().map(|l| (px(*v), l)))
                .collect();
            assert!(!labels.is_empty() && t.len() >= 2, "{lo} {hi}: {t:?}");
            for pair in labels.windows(2) {
                let ((xa, a), (xb, b)) = (&pair[0], &pair[1]);
                let need = 0.5 * (text_width(a, FONT) + text_width(b, FONT)) + 0.5 * FONT;
                assert!(xb - xa >= need, "{lo}..{hi} in {w}: {a} and {b} overlap");
            }
        }
        // Where they fit, every tick is labelled: one per 90 units on a wide panel, and short
        // labels beside a long one (the gallery's −0.02, 0, 0.02 on a narrow panel).
        let (t, _) = x_ticks(0.0, 6.0, 720.0);
        assert!(t.len() == 7 && t.iter().all(|(_, l)| l.is_some()));
        let (t, _) = x_ticks(-0.033, 0.033, 238.0);
        let labels: Vec<String> = t.into_iter().filter_map(|(_, l)| l).collect();
        assert_eq!(labels, ["−0.02", "0", "0.02"]);
    }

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

    #[test]
    fn labels_use_superscripts_and_minus_signs() {
        assert_eq!(pow10(-3), "10⁻³");
        assert_eq!(pow10(12), "10¹²");
        assert_eq!(fmt_tick(-0.15, 0.05), "−0.15");
        assert_eq!(fmt_tick(0.0, 0.05), "0");
        assert_eq!(fmt_tick(2e-5, 1e-5), "2×10⁻⁵");
        assert_eq!(fmt_tick(1e5, 1e5), "10⁵");
    }

    #[test]
    fn log_ticks_label_at_most_seven_decades_with_minors_between() {
        let (majors, minors) = log_ticks(-17.0, -1.0);
        assert!(majors.len() <= 7 && majors[0] == -17, "{majors:?}");
        assert!(minors.iter().all(|m| (-17.0..=-1.0).contains(m)));
        let (majors, minors) = log_ticks(-3.0, 0.0);
        assert_eq!(majors, vec![-3, -2, -1, 0]);
        assert_eq!(minors.len(), 3 * 8);
    }

    #[test]
    fn bar_ticks_have_decades_or_one_two_five() {
        let t = bar_ticks(0.3, 0.9); // 2 … 8
        assert_eq!(
            t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(),
            ["2×10⁰", "5×10⁰"]
        );
        let t = bar_ticks(0.0, 3.2);
        assert_eq!(t.len(), 4);
        // Less than a decade (2.82–4.67 mm): every mantissa.
        let t = bar_ticks(2.82e-3f64.log10(), 4.67e-3f64.log10());
        assert_eq!(
            t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(),
            ["3×10⁻³", "4×10⁻³"]
        );
        // Narrower still (2.82–2.95 mm): linear ticks, at least two, inside the span.
        let (lo, hi) = (2.82e-3f64.log10(), 2.95e-3f64.log10());
        let t = bar_ticks(lo, hi);
        assert!(
            t.len() >= 2 && t.iter().all(|x| (lo..=hi).contains(&x.0)),
            "{t:?}"
        );
    }

    #[test]
    fn equal_aspect_scales_both_axes_alike() {
        let p = Panel {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            log_y: false,
            equal_aspect: true,
            series: vec![Series::line("c", vec![0.0, 2.0], vec![0.0, 0.5], COLORS[0])],
        };
        let (xa, xb, ya, yb) = ranges(&p, 300.0, 200.0);
        assert!(((xb - xa) / 300.0 - (yb - ya) / 200.0).abs() < 1e-12);
        assert!(xa < 0.0 && xb > 2.0 && ya < 0.0 && yb > 0.5);
    }
}

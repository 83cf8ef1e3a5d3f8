//! Rasterises a [`Figure`] to PNG: anti-aliased lines and discs by pixel-centre distance, cells
//! snapped to whole pixels (adjacent heat-map cells never leave a seam), text in the public-domain
//! 8 × 8 bitmap font of `font8x8` (Latin-1 and Greek; a few mathematical signs are spelled out).

use super::figure::{Anchor, Figure, Item, Rgb};
use font8x8::legacy::{BASIC_LEGACY, LATIN_LEGACY};
use font8x8::{GREEK_FONTS, UnicodeFonts};

/// Pixels per SVG user unit of the PNG files.
pub const SCALE: f64 = 2.0;

/// An RGB canvas with linear blending, plus a coverage scratch plane so that the joints of one
/// polyline are not painted twice.
struct Canvas {
    w: usize,
    h: usize,
    k: f64,
    rgb: Vec<[f32; 3]>,
    cover: Vec<f32>,
}

fn seg_dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p.0 - a.0 - t * dx).powi(2) + (p.1 - a.1 - t * dy).powi(2)).sqrt()
}

/// Splits a polyline into the "on" pieces of a 6-on, 4-off dash pattern (units of `unit`).
fn dashes(points: &[(f64, f64)], unit: f64) -> Vec<Vec<(f64, f64)>> {
    let (on, period) = (6.0 * unit, 10.0 * unit);
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut s = 0.0; // arc length at the segment start
    let mut drawing = false;
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        if len == 0.0 {
            continue;
        }
        let at = |t: f64| (a.0 + (b.0 - a.0) * t / len, a.1 + (b.1 - a.1) * t / len);
        let mut t = 0.0;
        while t < len {
            let phase = (s + t) % period;
            let (is_on, left) = if phase < on {
                (true, on - phase)
            } else {
                (false, period - phase)
            };
            let t1 = (t + left).min(len);
            if is_on {
                if !drawing {
                    out.push(vec![at(t)]);
                    drawing = true;
                }
                out.last_mut().expect("started").push(at(t1));
            } else {
                drawing = false;
            }
            t = t1;
        }
        s += len;
    }
    out
}

/// The glyphs for one character: itself where the font has it, else a spelled-out stand-in.
fn glyphs(c: char) -> Vec<[u8; 8]> {
    // ASCII and Latin-1 straight from the tables by code point (the crate's Unicode map of
    // Latin-1 labels U+00B3 and U+00B4 as U+00B2, so `³` would be missing).
    let find = |c: char| match c as u32 {
        0x20..=0x7e => Some(BASIC_LEGACY[c as usize]),
        0xa0..=0xff => Some(LATIN_LEGACY[c as usize - 0xa0]),
        _ => GREEK_FONTS.get(c),
    };
    if let Some(g) = find(c) {
        return vec![g];
    }
    let stand_in = match c {
        '…' => "...",
        '−' | '–' | '—' => "-",
        '→' => "->",
        '←' => "<-",
        '≤' => "<=",
        '≥' => ">=",
        '∂' => "d",
        '‖' => "|",
        '≈' => "~",
        '₀'..='₉' => {
            return find(char::from(b'0' + (c as u32 - '₀' as u32) as u8))
                .into_iter()
                .collect();
        }
        _ => "?",
    };
    stand_in.chars().filter_map(find).collect()
}

impl Canvas {
    fn new(width: f64, height: f64, k: f64) -> Canvas {
        let w = (width * k).ceil().max(1.0) as usize;
        let h = (height * k).ceil().max(1.0) as usize;
        Canvas {
            w,
            h,
            k,
            rgb: vec![[1.0; 3]; w * h],
            cover: vec![0.0; w * h],
        }
    }

    fn blend(&mut self, i: usize, c: Rgb, a: f32) {
        let p = &mut self.rgb[i];
        for (ch, v) in p.iter_mut().zip([c.0, c.1, c.2]) {
            *ch += (f32::from(v) / 255.0 - *ch) * a;
        }
    }

    /// Pixel index range covering `[lo, hi)` in units, clipped to `n` pixels.
    fn span(&self, lo: f64, hi: f64, n: usize) -> (usize, usize) {
        let a = (lo * self.k).floor().max(0.0) as usize;
        let b = ((hi * self.k).ceil().max(0.0) as usize).min(n);
        (a.min(n), b)
    }

    fn fill_rect(&mut self, x: f64, y: f64, w: f64, h: f64, c: Rgb) {
        let snap = |v: f64, n: usize| ((v * self.k).round().max(0.0) as usize).min(n);
        let (x0, x1) = (snap(x, self.w), snap(x + w, self.w));
        let (y0, y1) = (snap(y, self.h), snap(y + h, self.h));
        for py in y0..y1 {
            for px in x0..x1 {
                self.blend(py * self.w + px, c, 1.0);
            }
        }
    }

    /// Accumulates the coverage of a stroked polyline in the scratch plane, then paints it.
    fn stroke(&mut self, points: &[(f64, f64)], c: Rgb, width: f64) {
        let hw = (0.5 * width * self.k).max(0.5);
        let (mut bx0, mut bx1, mut by0, mut by1) = (self.w, 0, self.h, 0);
        let single = [points[0], points[0]];
        let segs: Vec<&[(f64, f64)]> = if points.len() == 1 {
            vec![&single[..]]
        } else {
            points.windows(2).collect()
        };
        for s in segs {
            let (a, b) = (
                (s[0].0 * self.k, s[0].1 * self.k),
                (s[1].0 * self.k, s[1].1 * self.k),
            );
            let pad = hw + 1.0;
            let (x0, x1) = self.span(
                (a.0.min(b.0) - pad) / self.k,
                (a.0.max(b.0) + pad) / self.k,
                self.w,
            );
            let (y0, y1) = self.span(
                (a.1.min(b.1) - pad) / self.k,
                (a.1.max(b.1) + pad) / self.k,
                self.h,
            );
            for py in y0..y1 {
                for px in x0..x1 {
                    let d = seg_dist((px as f64 + 0.5, py as f64 + 0.5), a, b);
                    let cov = (hw + 0.5 - d).clamp(0.0, 1.0) as f32;
                    let slot = &mut self.cover[py * self.w + px];
                    *slot = slot.max(cov);
                }
            }
            (bx0, bx1, by0, by1) = (bx0.min(x0), bx1.max(x1), by0.min(y0), by1.max(y1));
        }
        for py in by0..by1 {
            for px in bx0..bx1 {
                let i = py * self.w + px;
                let a = std::mem::take(&mut self.cover[i]);
                if a > 0.0 {
                    self.blend(i, c, a);
                }
            }
        }
    }

    fn disc(&mut self, x: f64, y: f64, r: f64, c: Rgb, opacity: f64) {
        let (cx, cy, rk) = (x * self.k, y * self.k, r * self.k);
        let (x0, x1) = self.span(x - r - 1.0, x + r + 1.0, self.w);
        let (y0, y1) = self.span(y - r - 1.0, y + r + 1.0, self.h);
        for py in y0..y1 {
            for px in x0..x1 {
                let d = ((px as f64 + 0.5 - cx).powi(2) + (py as f64 + 0.5 - cy).powi(2)).sqrt();
                let a = (rk + 0.5 - d).clamp(0.0, 1.0) * opacity.clamp(0.0, 1.0);
                if a > 0.0 {
                    self.blend(py * self.w + px, c, a as f32);
                }
            }
        }
    }

    fn text(&mut self, x: f64, y: f64, text: &str, anchor: Anchor, size: f64, vertical: bool) {
        let g = ((size * self.k * 0.75 / 8.0).round() as i64).max(1);
        let glyphs: Vec<[u8; 8]> = text.chars().flat_map(glyphs).collect();
        let advance = 7 * g;
        let len = advance * glyphs.len() as i64;
        let start = match anchor {
            Anchor::Start => 0,
            Anchor::Middle => -len / 2,
            Anchor::End => -len,
        };
        let (ox, oy) = ((x * self.k).round() as i64, (y * self.k).round() as i64);
        let ink = Rgb(0, 0, 0);
        for (n, glyph) in glyphs.iter().enumerate() {
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 0 {
                        continue;
                    }
                    // Text coordinates (u along the baseline, v down from it), then the page.
                    let u0 = start + n as i64 * advance + col * g;
                    let v0 = (row as i64 - 7) * g;
                    for du in 0..g {
                        for dv in 0..g {
                            let (u, v) = (u0 + du, v0 + dv);
                            let (px, py) = if vertical {
                                (ox + v, oy - u)
                            } else {
                                (ox + u, oy + v)
                            };
                            if px >= 0
                                && py >= 0
                                && (px as usize) < self.w
                                && (py as usize) < self.h
                            {
                                self.blend(py as usize * self.w + px as usize, ink, 1.0);
                            }
                        }
                    }
                }
            }
        }
    }

    fn rgb8(&self) -> Vec<u8> {
        self.rgb
            .iter()
            .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect()
    }
}

/// The figure's pixels: `(width, height, row-major RGB bytes)` at `scale` pixels per unit.
pub fn rasterize(fig: &Figure, scale: f64) -> (usize, usize, Vec<u8>) {
    let mut cv = Canvas::new(fig.width, fig.height, scale);
    for item in &fig.items {
        match item {
            Item::Rect {
                x,
                y,
                w,
                h,
                fill,
                stroke,
            } => {
                if let Some(c) = fill {
                    cv.fill_rect(*x, *y, *w, *h, *c);
                }
                if let Some(c) = stroke {
                    let (x1, y1) = (x + w, y + h);
                    cv.stroke(&[(*x, *y), (x1, *y), (x1, y1), (*x, y1), (*x, *y)], *c, 1.0);
                }
            }
            Item::Path {
                points,
                color,
                width,
                dashed,
            } => {
                if points.is_empty() {
                    continue;
                }
                if *dashed {
                    for piece in dashes(points, 1.0) {
                        cv.stroke(&piece, *color, *width);
                    }
                } else {
                    cv.stroke(points, *color, *width);
                }
            }
            Item::Circle {
                x,
                y,
                r,
                color,
                opacity,
            } => cv.disc(*x, *y, *r, *color, *opacity),
            Item::Text {
                x,
                y,
                text,
                anchor,
                size,
                vertical,
            } => cv.text(*x, *y, text, *anchor, *size, *vertical),
        }
    }
    (cv.w, cv.h, cv.rgb8())
}

/// The figure as a PNG file (8-bit RGB) at [`SCALE`] pixels per unit.
pub fn png(fig: &Figure) -> Vec<u8> {
    let (w, h, px) = rasterize(fig, SCALE);
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // Writing into a Vec cannot fail for an image whose buffer has the header's size.
        let mut wr = enc.write_header().expect("PNG header into memory");
        wr.write_image_data(&px).expect("PNG data into memory");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(px: &[u8], w: usize, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * w + x);
        [px[i], px[i + 1], px[i + 2]]
    }

    #[test]
    fn filled_cells_land_on_their_pixels_without_seams() {
        let mut f = Figure::new(10.0, 10.0);
        // Two cells that meet at x = 2.3 (4.6 px): no white column between them.
        f.rect(1.0, 1.0, 1.3, 2.0, Some(Rgb(255, 0, 0)), None);
        f.rect(2.3, 1.0, 1.3, 2.0, Some(Rgb(0, 0, 255)), None);
        let (w, h, px) = rasterize(&f, 2.0);
        assert_eq!((w, h), (20, 20));
        assert_eq!(at(&px, w, 0, 0), [255, 255, 255]);
        assert_eq!(at(&px, w, 2, 2), [255, 0, 0]);
        assert_eq!(at(&px, w, 4, 5), [255, 0, 0]);
        assert_eq!(at(&px, w, 5, 5), [0, 0, 255]);
        assert_eq!(at(&px, w, 6, 5), [0, 0, 255]);
        assert_eq!(at(&px, w, 7, 5), [255, 255, 255]);
        assert_eq!(at(&px, w, 4, 6), [255, 255, 255]);
        for x in 2..7 {
            assert_ne!(at(&px, w, x, 3), [255, 255, 255], "seam at column {x}");
        }
    }

    #[test]
    fn lines_cover_their_pixels_and_dashes_leave_gaps() {
        let mut f = Figure::new(40.0, 10.0);
        f.path(vec![(0.0, 2.0), (40.0, 2.0)], Rgb(0, 0, 0), 2.0, false);
        f.path(vec![(0.0, 7.0), (40.0, 7.0)], Rgb(0, 0, 0), 2.0, true);
        let (w, _, px) = rasterize(&f, 1.0);
        // Solid: the two pixel rows straddling y = 2 are fully inked along the line.
        assert!((1..39).all(|x| at(&px, w, x, 1) == [0, 0, 0] && at(&px, w, x, 2) == [0, 0, 0]));
        assert_eq!(at(&px, w, 20, 5), [255, 255, 255]);
        // Dashed, 6 on 4 off: ink at 1..5, white at 7..9, ink again at 11..15.
        assert_eq!(at(&px, w, 3, 6), [0, 0, 0]);
        assert_eq!(at(&px, w, 8, 6), [255, 255, 255]);
        assert_eq!(at(&px, w, 13, 6), [0, 0, 0]);
        assert_eq!(at(&px, w, 18, 6), [255, 255, 255]);
        assert_eq!(dashes(&[(0.0, 0.0), (25.0, 0.0)], 1.0).len(), 3);
    }

    #[test]
    fn polyline_joints_are_not_painted_twice() {
        let mut f = Figure::new(20.0, 20.0);
        let half = Rgb(0, 0, 0);
        // A thin (anti-aliased) polyline doubling back on itself: a pixel covered by both
        // segments must get the coverage once, not blended twice.
        f.path(
            vec![(2.0, 10.2), (18.0, 10.2), (2.0, 10.2)],
            half,
            0.5,
            false,
        );
        let mut g = Figure::new(20.0, 20.0);
        g.path(vec![(2.0, 10.2), (18.0, 10.2)], half, 0.5, false);
        assert_eq!(rasterize(&f, 1.0).2, rasterize(&g, 1.0).2);
    }

    #[test]
    fn discs_are_round_and_translucent() {
        let mut f = Figure::new(20.0, 20.0);
        f.circle(10.0, 10.0, 4.0, Rgb(0, 0, 0), 0.5);
        let (w, _, px) = rasterize(&f, 1.0);
        assert_eq!(at(&px, w, 10, 10), [128, 128, 128]);
        assert_eq!(at(&px, w, 10, 7), [128, 128, 128]);
        assert_eq!(at(&px, w, 10, 4), [255, 255, 255]);
        assert_eq!(at(&px, w, 13, 13), [255, 255, 255]);
    }

    #[test]
    fn text_is_inked_where_its_anchor_says_and_vertical_text_turns() {
        let ink = |f: &Figure| {
            let (w, h, px) = rasterize(f, 2.0);
            let mut b = (usize::MAX, usize::MAX, 0, 0);
            for y in 0..h {
                for x in 0..w {
                    if at(&px, w, x, y) == [0, 0, 0] {
                        b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
                    }
                }
            }
            b
        };
        let mut f = Figure::new(100.0, 40.0);
        f.text(50.0, 20.0, "HH", Anchor::Middle, 12.0);
        let (x0, y0, x1, y1) = ink(&f);
        // Two 7-pixel-wide cells at glyph scale 2 centred on x = 100 px; baseline at y = 40 px.
        assert!(x0 >= 86 && x1 <= 114 && x0 < 100 && x1 > 100, "{x0}..{x1}");
        assert!(y1 < 40 && y0 >= 26, "{y0}..{y1}");
        let mut v = Figure::new(100.0, 100.0);
        v.vtext(50.0, 50.0, "HHHH", 12.0);
        let (x0, y0, x1, y1) = ink(&v);
        assert!(
            y1 - y0 > 3 * (x1 - x0),
            "reads upward: {x0}..{x1} × {y0}..{y1}"
        );
        let mut e = Figure::new(100.0, 40.0);
        e.text(50.0, 20.0, "H", Anchor::End, 12.0);
        assert!(ink(&e).2 < 100);
        let mut s = Figure::new(100.0, 40.0);
        s.text(50.0, 20.0, "H", Anchor::Start, 12.0);
        assert!(ink(&s).0 >= 100);
    }

    #[test]
    fn every_character_of_the_cli_has_a_glyph() {
        let unknown = glyphs('?');
        for c in "σ_min κ θ Δ α π ± ² ³ × ° … − – → ∂ ≤ ₂ (m) 1e-3".chars()
        {
            assert!(!glyphs(c).is_empty() && glyphs(c) != unknown, "{c}");
        }
        // Distinct characters get distinct glyphs (no table entry shadows another).
        let set: std::collections::HashSet<_> = "²³´°±".chars().map(glyphs).collect();
        assert_eq!(set.len(), 5);
        assert_ne!(glyphs('σ'), glyphs('κ'));
        assert_eq!(glyphs('…').len(), 3);
        assert_eq!(glyphs('₂'), glyphs('2'));
        assert_eq!(glyphs('∂'), glyphs('d'));
        assert_eq!(glyphs('\u{4e00}'), glyphs('?'));
    }

    #[test]
    fn png_file_decodes_to_the_raster() {
        let mut f = Figure::new(30.0, 20.0);
        f.rect(
            3.0,
            3.0,
            10.0,
            5.0,
            Some(Rgb(10, 200, 30)),
            Some(Rgb(0, 0, 0)),
        );
        f.text(15.0, 15.0, "σ = 1", Anchor::Middle, 11.0);
        let bytes = png(&f);
        let dec = png::Decoder::new(std::io::Cursor::new(&bytes));
        let mut reader = dec.read_info().expect("valid PNG");
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).expect("one frame");
        assert_eq!((info.width, info.height), (60, 40));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(
            &buf[..info.buffer_size()],
            rasterize(&f, SCALE).2.as_slice()
        );
    }
}

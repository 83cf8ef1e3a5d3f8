//! A figure as a display list in SVG user units (y down), serialised to SVG text here; the PNG
//! is that SVG rendered by resvg ([`super::png`]), so the two files are one figure.

use std::fmt::Write as _;

/// An sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// Parses `#rrggbb` (the palette's form); anything else is black.
    pub fn hex(s: &str) -> Rgb {
        let b = s.as_bytes();
        let byte = |i: usize| s.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok());
        match (b.len(), b.first(), byte(1), byte(3), byte(5)) {
            (7, Some(b'#'), Some(r), Some(g), Some(bl)) => Rgb(r, g, bl),
            _ => Rgb(0, 0, 0),
        }
    }

    fn css(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
}

/// Horizontal placement of a text relative to its anchor point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Anchor {
    /// The text starts at the point.
    Start,
    /// The text is centred on the point.
    Middle,
    /// The text ends at the point.
    End,
}

/// One drawing primitive.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// An axis-aligned rectangle, filled and/or outlined (1 unit wide).
    Rect {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
        fill: Option<Rgb>,
        stroke: Option<Rgb>,
    },
    /// An open polyline (two points: a line), optionally dashed 6 on, 4 off.
    Path {
        points: Vec<(f64, f64)>,
        color: Rgb,
        width: f64,
        dashed: bool,
    },
    /// A filled disc.
    Circle {
        x: f64,
        y: f64,
        r: f64,
        color: Rgb,
        opacity: f64,
    },
    /// Starts an SVG group `<g class="…" data-…>` (a panel, its ticks, its series), so tests
    /// and readers can find what the figure shows; ends at the matching [`Item::End`].
    Group {
        /// The group's class (`panel`, `ticks`, `minor-ticks`, `series`, `legend`, `colorbar`).
        class: &'static str,
        /// `data-<name>` attributes.
        data: Vec<(&'static str, String)>,
    },
    /// Ends the innermost group.
    End,
    /// A text whose baseline passes through (x, y); `vertical` reads bottom to top (rotated −90°
    /// about the anchor point).
    Text {
        x: f64,
        y: f64,
        text: String,
        anchor: Anchor,
        size: f64,
        vertical: bool,
    },
}

/// A white page of `width × height` units with items drawn in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Page width (SVG user units; PNG pixels are `scale` times this).
    pub width: f64,
    /// Page height.
    pub height: f64,
    /// Primitives, painted first to last.
    pub items: Vec<Item>,
}

/// The one font of every figure: DejaVu Sans (Bitstream Vera licence), bundled by the `dejavu`
/// crate for the PNG and named in the SVG (installed on most systems).
pub const FONT_FAMILY: &str = "DejaVu Sans";

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

impl Figure {
    /// An empty page.
    pub fn new(width: f64, height: f64) -> Figure {
        Figure {
            width,
            height,
            items: Vec::new(),
        }
    }

    /// Adds a rectangle.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: Option<Rgb>, stroke: Option<Rgb>) {
        self.items.push(Item::Rect {
            x,
            y,
            w,
            h,
            fill,
            stroke,
        });
    }

    /// Adds a line segment.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), color: Rgb, width: f64) {
        self.path(vec![a, b], color, width, false);
    }

    /// Adds a polyline.
    pub fn path(&mut self, points: Vec<(f64, f64)>, color: Rgb, width: f64, dashed: bool) {
        self.items.push(Item::Path {
            points,
            color,
            width,
            dashed,
        });
    }

    /// Adds a disc.
    pub fn circle(&mut self, x: f64, y: f64, r: f64, color: Rgb, opacity: f64) {
        self.items.push(Item::Circle {
            x,
            y,
            r,
            color,
            opacity,
        });
    }

    /// Opens a group (see [`Item::Group`]); close it with [`Figure::end`].
    pub fn group(&mut self, class: &'static str, data: Vec<(&'static str, String)>) {
        self.items.push(Item::Group { class, data });
    }

    /// Closes the innermost group.
    pub fn end(&mut self) {
        self.items.push(Item::End);
    }

    /// Adds a horizontal text.
    pub fn text(&mut self, x: f64, y: f64, text: impl Into<String>, anchor: Anchor, size: f64) {
        self.items.push(Item::Text {
            x,
            y,
            text: text.into(),
            anchor,
            size,
            vertical: false,
        });
    }

    /// Adds a text reading bottom to top, centred on (x, y).
    pub fn vtext(&mut self, x: f64, y: f64, text: impl Into<String>, size: f64) {
        self.items.push(Item::Text {
            x,
            y,
            text: text.into(),
            anchor: Anchor::Middle,
            size,
            vertical: true,
        });
    }

    /// The figure as an SVG document.
    pub fn svg(&self) -> String {
        let (w, h) = (self.width, self.height);
        let mut s = String::new();
        let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="{FONT_FAMILY}, sans-serif">"#
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        for item in &self.items {
            match item {
                Item::Rect {
                    x,
                    y,
                    w,
                    h,
                    fill,
                    stroke,
                } => {
                    let fill = fill.map_or("none".into(), Rgb::css);
                    let stroke =
                        stroke.map_or(String::new(), |c| format!(r#" stroke="{}""#, c.css()));
                    let _ = writeln!(
                        s,
                        r#"<rect x="{x:.2}" y="{y:.2}" width="{w:.2}" height="{h:.2}" fill="{fill}"{stroke}/>"#
                    );
                }
                Item::Path {
                    points,
                    color,
                    width,
                    dashed,
                } => {
                    let dash = if *dashed {
                        r#" stroke-dasharray="6,4""#
                    } else {
                        ""
                    };
                    let c = color.css();
                    if let [(x1, y1), (x2, y2)] = points.as_slice() {
                        let _ = writeln!(
                            s,
                            r#"<line x1="{x1:.2}" y1="{y1:.2}" x2="{x2:.2}" y2="{y2:.2}" stroke="{c}" stroke-width="{width}"{dash}/>"#
                        );
                    } else {
                        let mut d = String::new();
                        for (x, y) in points {
                            let _ = write!(d, "{x:.2},{y:.2} ");
                        }
                        let _ = writeln!(
                            s,
                            r#"<polyline fill="none" stroke="{c}" stroke-width="{width}"{dash} points="{}"/>"#,
                            d.trim_end()
                        );
                    }
                }
                Item::Circle {
                    x,
                    y,
                    r,
                    color,
                    opacity,
                } => {
                    let _ = writeln!(
                        s,
                        r#"<circle cx="{x:.2}" cy="{y:.2}" r="{r}" fill="{}" fill-opacity="{opacity}"/>"#,
                        color.css()
                    );
                }
                Item::Group { class, data } => {
                    let mut attrs = String::new();
                    for (k, v) in data {
                        let _ = write!(attrs, r#" data-{k}="{}""#, escape(v));
                    }
                    let _ = writeln!(s, r#"<g class="{class}"{attrs}>"#);
                }
                Item::End => s.push_str("</g>\n"),
                Item::Text {
                    x,
                    y,
                    text,
                    anchor,
                    size,
                    vertical,
                } => {
                    let a = match anchor {
                        Anchor::Start => "start",
                        Anchor::Middle => "middle",
                        Anchor::End => "end",
                    };
                    let rot = if *vertical {
                        format!(r#" transform="rotate(-90 {x:.2} {y:.2})""#)
                    } else {
                        String::new()
                    };
                    let _ = writeln!(
                        s,
                        r#"<text x="{x:.2}" y="{y:.2}" text-anchor="{a}" font-size="{size}"{rot}>{}</text>"#,
                        escape(text)
                    );
                }
            }
        }
        s.push_str("</svg>\n");
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_colours_parse_and_bad_ones_are_black() {
        assert_eq!(Rgb::hex("#1f77b4"), Rgb(0x1f, 0x77, 0xb4));
        assert_eq!(Rgb::hex("#FFFFFF"), Rgb(255, 255, 255));
        assert_eq!(Rgb::hex("1f77b4"), Rgb(0, 0, 0));
        assert_eq!(Rgb::hex("#1f77b"), Rgb(0, 0, 0));
        assert_eq!(Rgb::hex("#zz77b4"), Rgb(0, 0, 0));
        assert_eq!(Rgb::hex("#é77b4"), Rgb(0, 0, 0));
    }

    #[test]
    fn svg_has_one_element_per_item_and_escapes_text() {
        let mut f = Figure::new(100.0, 50.0);
        f.rect(1.0, 2.0, 3.0, 4.0, Some(Rgb(1, 2, 3)), None);
        f.line((0.0, 0.0), (10.0, 10.0), Rgb(0, 0, 0), 1.0);
        f.path(
            vec![(0.0, 0.0), (1.0, 1.0), (2.0, 0.0)],
            Rgb(0, 0, 0),
            1.5,
            true,
        );
        f.circle(5.0, 5.0, 3.0, Rgb(9, 9, 9), 0.5);
        f.text(5.0, 5.0, "a < b & c", Anchor::End, 12.0);
        f.vtext(5.0, 5.0, "up", 12.0);
        let s = f.svg();
        assert_eq!(s.matches("<rect").count(), 2, "background + one");
        assert!(s.contains(r##"fill="#010203""##));
        assert_eq!(s.matches("<line").count(), 1);
        assert_eq!(s.matches("<polyline").count(), 1);
        assert!(s.contains(r#"stroke-dasharray="6,4""#));
        assert_eq!(s.matches("<circle").count(), 1);
        assert!(s.contains("a &lt; b &amp; c"));
        assert!(s.contains(r#"text-anchor="end""#));
        assert!(s.contains("rotate(-90 5.00 5.00)"));
        assert!(s.trim_end().ends_with("</svg>"));
    }
}

//! Line plots for the evaluation report, described once and drawn twice: as SVG (text, for the
//! report and any browser) and as PNG (pixels, drawn here with an 8×8 bitmap font, so no font
//! or C library is needed on the machine).
//!
//! A [`Figure`] is a grid of [`Panel`]s; a panel has axes with ranges and labels, line
//! [`Series`] with a legend, and vertical or horizontal [`Marker`] lines (a threshold, an onset).

use std::fmt::Write as _;
use std::path::Path;

use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont, point};

/// A line on a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// RGB colour.
    pub color: [u8; 3],
    /// Points in data coordinates (NaN or infinite points break the line).
    pub points: Vec<(f64, f64)>,
    /// Dashed instead of solid.
    pub dashed: bool,
}

/// A vertical or horizontal line with a label.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Where, in data coordinates.
    pub at: f64,
    /// Label drawn beside it.
    pub label: String,
    /// RGB colour.
    pub color: [u8; 3],
}

/// One set of axes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Title above the axes.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// x range.
    pub x: (f64, f64),
    /// y range.
    pub y: (f64, f64),
    /// Lines.
    pub series: Vec<Series>,
    /// Vertical markers.
    pub vlines: Vec<Marker>,
    /// Horizontal markers.
    pub hlines: Vec<Marker>,
}

/// A figure: panels on a grid of `cols` columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title on top.
    pub title: String,
    /// Columns of the grid.
    pub cols: usize,
    /// Panels, row by row.
    pub panels: Vec<Panel>,
    /// Size in pixels.
    pub width: u32,
    /// Size in pixels.
    pub height: u32,
}

/// Colours for up to six series.
pub const PALETTE: [[u8; 3]; 6] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
    [255, 127, 14],
    [23, 190, 207],
];

const MARGIN_LEFT: f64 = 78.0;
const MARGIN_RIGHT: f64 = 16.0;
const MARGIN_TOP: f64 = 44.0;
const MARGIN_BOTTOM: f64 = 46.0;
const TITLE_HEIGHT: f64 = 30.0;

/// Pixel rectangle of a panel's plotting area.
#[derive(Debug, Clone, Copy)]
struct Area {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
}

impl Area {
    fn map(&self, p: &Panel, x: f64, y: f64) -> (f64, f64) {
        let fx = (x - p.x.0) / (p.x.1 - p.x.0);
        let fy = (y - p.y.0) / (p.y.1 - p.y.0);
        (self.x0 + fx * self.w, self.y0 + self.h - fy * self.h)
    }

    /// The top of the legend box: top right of the axes, or bottom right when fewer of the
    /// panel's lines pass there (a ROC curve fills the top right).
    fn legend_top(&self, p: &Panel) -> f64 {
        let (width, height) = legend_size(p);
        let top = self.y0 + 2.0;
        let bottom = self.y0 + self.h - height - 2.0;
        let crossings = |box_top: f64| {
            let inside = |(x, y): (f64, f64)| {
                x >= self.x0 + self.w - width && y >= box_top && y <= box_top + height
            };
            let mut n = 0usize;
            for series in &p.series {
                for pair in series.points.windows(2) {
                    let (a, b) = (pair[0], pair[1]);
                    if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
                        continue;
                    }
                    // Samples along the segment, so long straight runs count too.
                    for k in 0..8 {
                        let f = k as f64 / 8.0;
                        let q = self.map(p, a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1));
                        n += usize::from(inside(q));
                    }
                }
            }
            n
        };
        if crossings(bottom) < crossings(top) {
            bottom
        } else {
            top
        }
    }
}

/// About five round tick values covering `lo..hi`.
pub fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater)
        || !lo.is_finite()
        || !hi.is_finite()
    {
        return vec![lo];
    }
    let raw = (hi - lo) / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + step * 1e-9 {
        out.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        t += step;
    }
    out
}

fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else if a >= 100.0 || v.fract() == 0.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

impl Figure {
    fn areas(&self) -> Vec<Area> {
        let cols = self.cols.max(1);
        let rows = self.panels.len().div_ceil(cols).max(1);
        let cw = self.width as f64 / cols as f64;
        let ch = (self.height as f64 - TITLE_HEIGHT) / rows as f64;
        (0..self.panels.len())
            .map(|i| {
                let (r, c) = (i / cols, i % cols);
                Area {
                    x0: c as f64 * cw + MARGIN_LEFT,
                    y0: TITLE_HEIGHT + r as f64 * ch + MARGIN_TOP,
                    w: cw - MARGIN_LEFT - MARGIN_RIGHT,
                    h: ch - MARGIN_TOP - MARGIN_BOTTOM,
                }
            })
            .collect()
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        let rgb = |c: [u8; 3]| format!("rgb({},{},{})", c[0], c[1], c[2]);
        let esc = |t: &str| {
            t.replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
        };
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Arial, sans-serif">"#,
            w = self.width,
            h = self.height
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            s,
            r#"<text x="{}" y="22" font-size="17" text-anchor="middle" font-weight="bold">{}</text>"#,
            self.width / 2,
            esc(&self.title)
        );
        for (p, a) in self.panels.iter().zip(self.areas()) {
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="black"/>"#,
                a.x0, a.y0, a.w, a.h
            );
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" font-size="14" text-anchor="middle">{}</text>"#,
                a.x0 + a.w / 2.0,
                a.y0 - 24.0,
                esc(&p.title)
            );
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" font-size="12">{}</text>"#,
                a.x0 - MARGIN_LEFT + 6.0,
                a.y0 - 7.0,
                esc(&p.y_label)
            );
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">{}</text>"#,
                a.x0 + a.w / 2.0,
                a.y0 + a.h + 38.0,
                esc(&p.x_label)
            );
            for t in ticks(p.x.0, p.x.1) {
                let (x, y) = a.map(p, t, p.y.0);
                let _ = writeln!(
                    s,
                    r#"<line x1="{x:.1}" y1="{y:.1}" x2="{x:.1}" y2="{:.1}" stroke="black"/><text x="{x:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"#,
                    y + 5.0,
                    y + 18.0,
                    tick_label(t)
                );
            }
            for t in ticks(p.y.0, p.y.1) {
                let (x, y) = a.map(p, p.x.0, t);
                let _ = writeln!(
                    s,
                    r#"<line x1="{:.1}" y1="{y:.1}" x2="{x:.1}" y2="{y:.1}" stroke="black"/><text x="{:.1}" y="{:.1}" font-size="11" text-anchor="end">{}</text>"#,
                    x - 5.0,
                    x - 7.0,
                    y + 4.0,
                    tick_label(t)
                );
            }
            let clip = format!("clip{:.0}{:.0}", a.x0, a.y0);
            let _ = writeln!(
                s,
                r#"<clipPath id="{clip}"><rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}"/></clipPath>"#,
                a.x0, a.y0, a.w, a.h
            );
            for (k, m) in p.vlines.iter().enumerate() {
                let (x, _) = a.map(p, m.at, p.y.0);
                let stagger = 14.0 * k as f64;
                let _ = writeln!(
                    s,
                    r#"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="{}" stroke-dasharray="3,3"/><text x="{:.1}" y="{:.1}" font-size="11" fill="{}">{}</text>"#,
                    a.y0,
                    a.y0 + a.h,
                    rgb(m.color),
                    x + 3.0,
                    a.y0 + a.h - 6.0 - stagger,
                    rgb(m.color),
                    esc(&m.label)
                );
            }
            for m in &p.hlines {
                let (_, y) = a.map(p, p.x.0, m.at);
                let _ = writeln!(
                    s,
                    r#"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{}" stroke-dasharray="3,3"/><text x="{:.1}" y="{:.1}" font-size="11" fill="{}">{}</text>"#,
                    a.x0,
                    a.x0 + a.w,
                    rgb(m.color),
                    a.x0 + 4.0,
                    y - 4.0,
                    rgb(m.color),
                    esc(&m.label)
                );
            }
            let legend_top = a.legend_top(p);
            for series in &p.series {
                let mut d = String::new();
                let mut pen_down = false;
                for &(x, y) in &series.points {
                    if !x.is_finite() || !y.is_finite() {
                        pen_down = false;
                        continue;
                    }
                    let (px, py) = a.map(
                        p,
                        x,
                        y.clamp(p.y.0 - (p.y.1 - p.y.0), p.y.1 + (p.y.1 - p.y.0)),
                    );
                    let _ = write!(d, "{}{px:.1},{py:.1} ", if pen_down { "L" } else { "M" });
                    pen_down = true;
                }
                let _ = writeln!(
                    s,
                    r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.6"{} clip-path="url(#{clip})"/>"#,
                    rgb(series.color),
                    if series.dashed {
                        r#" stroke-dasharray="6,4""#
                    } else {
                        ""
                    }
                );
            }
            let (lw, lh) = legend_size(p);
            let lx = a.x0 + a.w - lw - 4.0;
            let _ = writeln!(
                s,
                r##"<rect x="{lx:.1}" y="{legend_top:.1}" width="{lw:.1}" height="{lh:.1}" fill="#ffffff" stroke="#a0a0a0"/>"##
            );
            for (k, series) in p.series.iter().enumerate() {
                let ly = legend_top + 15.0 + 16.0 * k as f64;
                let _ = writeln!(
                    s,
                    r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="2"/><text x="{:.1}" y="{ly:.1}" font-size="12">{}</text>"#,
                    lx + 6.0,
                    ly - 4.0,
                    lx + 28.0,
                    ly - 4.0,
                    rgb(series.color),
                    lx + 33.0,
                    esc(&series.name)
                );
            }
        }
        s.push_str("</svg>\n");
        s
    }

    /// The figure as PNG bytes.
    pub fn to_png(&self) -> Vec<u8> {
        let mut c = Canvas::new(self.width, self.height);
        let black = [0, 0, 0];
        c.text_centered(self.width as f64 / 2.0, 6.0, &self.title, TITLE_PX, black);
        for (p, a) in self.panels.iter().zip(self.areas()) {
            c.rect(a.x0, a.y0, a.w, a.h, black);
            // The panel's title at its size where it fits the panel, smaller where it does not.
            let title_px = if text_width(&p.title, PANEL_TITLE_PX) <= a.w {
                PANEL_TITLE_PX
            } else {
                LABEL_PX
            };
            c.text_centered(a.x0 + a.w / 2.0, a.y0 - 40.0, &p.title, title_px, black);
            c.text(
                a.x0 - MARGIN_LEFT + 6.0,
                a.y0 - 19.0,
                &p.y_label,
                LABEL_PX,
                black,
            );
            c.text_centered(
                a.x0 + a.w / 2.0,
                a.y0 + a.h + 26.0,
                &p.x_label,
                LABEL_PX,
                black,
            );
            for t in ticks(p.x.0, p.x.1) {
                let (x, y) = a.map(p, t, p.y.0);
                c.line(x, y, x, y + 5.0, black, false);
                c.text_centered(x, y + 7.0, &tick_label(t), TICK_PX, black);
            }
            for t in ticks(p.y.0, p.y.1) {
                let (x, y) = a.map(p, p.x.0, t);
                c.line(x - 5.0, y, x, y, black, false);
                let label = tick_label(t);
                let w = text_width(&label, TICK_PX);
                c.text(x - 9.0 - w, y - 7.0, &label, TICK_PX, black);
            }
            c.clip = Some((a.x0, a.y0, a.x0 + a.w, a.y0 + a.h));
            for (k, m) in p.vlines.iter().enumerate() {
                let (x, _) = a.map(p, m.at, p.y.0);
                c.line(x, a.y0, x, a.y0 + a.h, m.color, true);
                // Labels of close markers would overlap: each one a line higher.
                let stagger = 17.0 * k as f64;
                c.label(
                    x + 4.0,
                    a.y0 + a.h - 18.0 - stagger,
                    &m.label,
                    TICK_PX,
                    m.color,
                );
            }
            for m in &p.hlines {
                let (_, y) = a.map(p, p.x.0, m.at);
                c.line(a.x0, y, a.x0 + a.w, y, m.color, true);
                c.label(a.x0 + 4.0, y - 16.0, &m.label, TICK_PX, m.color);
            }
            let legend_top = a.legend_top(p);
            for series in &p.series {
                let mut last: Option<(f64, f64)> = None;
                for &(x, y) in &series.points {
                    if !x.is_finite() || !y.is_finite() {
                        last = None;
                        continue;
                    }
                    let q = a.map(
                        p,
                        x,
                        y.clamp(p.y.0 - (p.y.1 - p.y.0), p.y.1 + (p.y.1 - p.y.0)),
                    );
                    if let Some(l) = last {
                        c.line(l.0, l.1, q.0, q.1, series.color, series.dashed);
                    }
                    last = Some(q);
                }
            }
            // The legend over the curves, on a white box wide enough for every name.
            let (lw, lh) = legend_size(p);
            let lx = a.x0 + a.w - lw - 4.0;
            c.fill(lx, legend_top, lw, lh, [255, 255, 255]);
            c.rect(lx, legend_top, lw, lh, [160, 160, 160]);
            for (k, series) in p.series.iter().enumerate() {
                let ly = legend_top + 11.0 + 16.0 * k as f64;
                c.line(lx + 6.0, ly, lx + 28.0, ly, series.color, series.dashed);
                c.line(
                    lx + 6.0,
                    ly + 1.0,
                    lx + 28.0,
                    ly + 1.0,
                    series.color,
                    series.dashed,
                );
                c.text(lx + 33.0, ly - 7.0, &series.name, TICK_PX, black);
            }
            c.clip = None;
        }
        c.encode()
    }

    /// Writes `dir/stem.svg` and `dir/stem.png`.
    pub fn save(&self, dir: &Path, stem: &str) -> std::io::Result<()> {
        std::fs::write(dir.join(format!("{stem}.svg")), self.to_svg())?;
        std::fs::write(dir.join(format!("{stem}.png")), self.to_png())
    }
}

/// The figures' typeface: DejaVu Sans, embedded (so a machine without fonts draws the same).
fn font() -> &'static FontRef<'static> {
    static FONT: std::sync::OnceLock<FontRef<'static>> = std::sync::OnceLock::new();
    FONT.get_or_init(|| {
        FontRef::try_from_slice(dejavu::sans::regular()).expect("the embedded DejaVu Sans parses")
    })
}

/// The width of `text` at `px` pixels, in pixels.
fn text_width(text: &str, px: f32) -> f64 {
    let scaled = font().as_scaled(PxScale::from(px));
    let mut width = 0.0;
    let mut previous: Option<GlyphId> = None;
    for ch in text.chars() {
        let id = scaled.glyph_id(ch);
        if let Some(p) = previous {
            width += scaled.kern(p, id);
        }
        width += scaled.h_advance(id);
        previous = Some(id);
    }
    f64::from(width)
}

/// Width and height of a panel's legend box: room for its longest series name.
fn legend_size(p: &Panel) -> (f64, f64) {
    let longest = p
        .series
        .iter()
        .map(|s| text_width(&s.name, TICK_PX))
        .fold(0.0, f64::max);
    (longest + 42.0, 8.0 + 16.0 * p.series.len() as f64)
}

/// Text sizes, pixels.
const TITLE_PX: f32 = 20.0;
const PANEL_TITLE_PX: f32 = 16.0;
const LABEL_PX: f32 = 13.0;
const TICK_PX: f32 = 12.0;

/// An RGB raster with lines and anti-aliased text.
struct Canvas {
    w: u32,
    h: u32,
    rgb: Vec<u8>,
    clip: Option<(f64, f64, f64, f64)>,
}

impl Canvas {
    fn new(w: u32, h: u32) -> Self {
        Self {
            w,
            h,
            rgb: vec![255; (w * h * 3) as usize],
            clip: None,
        }
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 {
            return;
        }
        if let Some((x0, y0, x1, y1)) = self.clip
            && ((x as f64) < x0 || (x as f64) > x1 || (y as f64) < y0 || (y as f64) > y1)
        {
            return;
        }
        let i = ((y as u32 * self.w + x as u32) * 3) as usize;
        self.rgb[i..i + 3].copy_from_slice(&c);
    }

    fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: [u8; 3], dashed: bool) {
        let n = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as usize;
        for k in 0..=n {
            if dashed && (k / 5) % 2 == 1 {
                continue;
            }
            let t = k as f64 / n as f64;
            let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
            self.put(x.round() as i64, y.round() as i64, c);
            self.put(x.round() as i64 + 1, y.round() as i64, c);
        }
    }

    fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, c: [u8; 3]) {
        self.line(x, y, x + w, y, c, false);
        self.line(x, y + h, x + w, y + h, c, false);
        self.line(x, y, x, y + h, c, false);
        self.line(x + w, y, x + w, y + h, c, false);
    }

    /// Mixes `c` into the pixel at (x, y) with coverage `alpha` (0 to 1), inside the clip.
    fn blend(&mut self, x: i64, y: i64, c: [u8; 3], alpha: f32) {
        if x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 || alpha <= 0.0 {
            return;
        }
        if let Some((x0, y0, x1, y1)) = self.clip
            && ((x as f64) < x0 || (x as f64) > x1 || (y as f64) < y0 || (y as f64) > y1)
        {
            return;
        }
        let a = alpha.min(1.0);
        let i = ((y as u32 * self.w + x as u32) * 3) as usize;
        for k in 0..3 {
            let old = f32::from(self.rgb[i + k]);
            self.rgb[i + k] = (old + (f32::from(c[k]) - old) * a).round() as u8;
        }
    }

    /// Fills a rectangle (a label's or the legend's background).
    fn fill(&mut self, x: f64, y: f64, w: f64, h: f64, c: [u8; 3]) {
        for py in y.floor() as i64..(y + h).ceil() as i64 {
            for px in x.floor() as i64..(x + w).ceil() as i64 {
                self.blend(px, py, c, 1.0);
            }
        }
    }

    /// Draws `text` anti-aliased in DejaVu Sans at `px` pixels, its top-left corner at (x, y).
    fn text(&mut self, x: f64, y: f64, text: &str, px: f32, c: [u8; 3]) {
        let font = font();
        let scaled = font.as_scaled(PxScale::from(px));
        let baseline = y as f32 + scaled.ascent();
        let mut caret = x as f32;
        let mut previous: Option<GlyphId> = None;
        for ch in text.chars() {
            let id = scaled.glyph_id(ch);
            if let Some(p) = previous {
                caret += scaled.kern(p, id);
            }
            let glyph = id.with_scale_and_position(PxScale::from(px), point(caret, baseline));
            caret += scaled.h_advance(id);
            previous = Some(id);
            if let Some(outline) = font.outline_glyph(glyph) {
                let b = outline.px_bounds();
                outline.draw(|gx, gy, coverage| {
                    self.blend(
                        b.min.x as i64 + i64::from(gx),
                        b.min.y as i64 + i64::from(gy),
                        c,
                        coverage,
                    );
                });
            }
        }
    }

    fn text_centered(&mut self, x: f64, y: f64, text: &str, px: f32, c: [u8; 3]) {
        self.text(x - text_width(text, px) / 2.0, y, text, px, c);
    }

    /// `text` on a white box, so lines under it do not cross it.
    fn label(&mut self, x: f64, y: f64, text: &str, px: f32, c: [u8; 3]) {
        let w = text_width(text, px);
        self.fill(
            x - 2.0,
            y - 1.0,
            w + 4.0,
            f64::from(px) + 3.0,
            [255, 255, 255],
        );
        self.text(x, y, text, px, c);
    }

    fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut e = png::Encoder::new(&mut out, self.w, self.h);
            e.set_color(png::ColorType::Rgb);
            e.set_depth(png::BitDepth::Eight);
            let mut w = e.write_header().expect("PNG header into memory");
            w.write_image_data(&self.rgb).expect("PNG data into memory");
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figure() -> Figure {
        Figure {
            title: "ROC <test>".into(),
            cols: 2,
            panels: vec![
                Panel {
                    title: "a".into(),
                    x_label: "FPR".into(),
                    y_label: "TPR".into(),
                    x: (0.0, 1.0),
                    y: (0.0, 1.0),
                    series: vec![Series {
                        name: "HS".into(),
                        color: PALETTE[0],
                        points: vec![(0.0, 0.0), (0.2, 0.9), (f64::NAN, 0.5), (1.0, 1.0)],
                        dashed: false,
                    }],
                    vlines: vec![Marker {
                        at: 0.06,
                        label: "FPR 0.06".into(),
                        color: PALETTE[1],
                    }],
                    hlines: vec![],
                },
                Panel::default(),
            ],
            width: 800,
            height: 400,
        }
    }

    #[test]
    fn both_renderings_are_well_formed() {
        let f = figure();
        let svg = f.to_svg();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(
            svg.contains("ROC &lt;test&gt;") && svg.contains(">HS<") && svg.contains("FPR 0.06")
        );
        let png = f.to_png();
        assert_eq!(&png[1..4], b"PNG");
        let decoder = png::Decoder::new(std::io::Cursor::new(png));
        let reader = decoder.read_info().unwrap();
        assert_eq!((reader.info().width, reader.info().height), (800, 400));
    }

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let t = ticks(0.0, 1.0);
        assert_eq!(t.len(), 6);
        for (a, b) in t.iter().zip([0.0, 0.2, 0.4, 0.6, 0.8, 1.0]) {
            assert!((a - b).abs() < 1e-12, "{t:?}");
        }
        let t = ticks(-3.0, 47.0);
        assert_eq!(t.first(), Some(&0.0));
        assert_eq!(t.last(), Some(&40.0));
    }
}

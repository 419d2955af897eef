//! Line plots for the evaluation report, described once and drawn twice: as SVG (text, for the
//! report and any browser; `svg.rs`) and as PNG (pixels, anti-aliased text in an embedded
//! DejaVu Sans, so no font or C library is needed on the machine; `raster.rs` and `canvas.rs`).
//!
//! A [`Figure`] is a grid of [`Panel`]s; a panel has axes with ranges and labels, line
//! [`Series`] with a legend, and vertical or horizontal [`Marker`] lines (a threshold, an onset).

use std::path::Path;

mod canvas;
mod raster;
mod svg;

use canvas::{TICK_PX, text_width};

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
    /// Writes `dir/stem.svg` and `dir/stem.png`.
    pub fn save(&self, dir: &Path, stem: &str) -> std::io::Result<()> {
        std::fs::write(dir.join(format!("{stem}.svg")), self.to_svg())?;
        std::fs::write(dir.join(format!("{stem}.png")), self.to_png())
    }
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

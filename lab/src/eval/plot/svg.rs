//! A [`Figure`] as an SVG document.

use std::fmt::Write as _;

use super::{Figure, MARGIN_LEFT, legend_size, tick_label, ticks};

impl Figure {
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
}

//! A [`Figure`] as PNG pixels, drawn on a [`Canvas`].

use super::canvas::{Canvas, LABEL_PX, PANEL_TITLE_PX, TICK_PX, TITLE_PX, text_width};
use super::{Figure, MARGIN_LEFT, legend_size, tick_label, ticks};

impl Figure {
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
}

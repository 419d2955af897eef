//! An RGB raster with lines, filled boxes and anti-aliased text, encoded as PNG.

use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont, point};

/// The figures' typeface: DejaVu Sans, embedded (so a machine without fonts draws the same).
pub(super) fn font() -> &'static FontRef<'static> {
    static FONT: std::sync::OnceLock<FontRef<'static>> = std::sync::OnceLock::new();
    FONT.get_or_init(|| {
        FontRef::try_from_slice(dejavu::sans::regular()).expect("the embedded DejaVu Sans parses")
    })
}

/// The width of `text` at `px` pixels, in pixels.
pub(super) fn text_width(text: &str, px: f32) -> f64 {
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

/// Text sizes, pixels.
pub(super) const TITLE_PX: f32 = 20.0;
pub(super) const PANEL_TITLE_PX: f32 = 16.0;
pub(super) const LABEL_PX: f32 = 13.0;
pub(super) const TICK_PX: f32 = 12.0;

/// An RGB raster with lines and anti-aliased text.
pub(super) struct Canvas {
    w: u32,
    h: u32,
    rgb: Vec<u8>,
    pub(super) clip: Option<(f64, f64, f64, f64)>,
}

impl Canvas {
    pub(super) fn new(w: u32, h: u32) -> Self {
        Self {
            w,
            h,
            rgb: vec![255; (w * h * 3) as usize],
            clip: None,
        }
    }

    pub(super) fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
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

    pub(super) fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: [u8; 3], dashed: bool) {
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

    pub(super) fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, c: [u8; 3]) {
        self.line(x, y, x + w, y, c, false);
        self.line(x, y + h, x + w, y + h, c, false);
        self.line(x, y, x, y + h, c, false);
        self.line(x + w, y, x + w, y + h, c, false);
    }

    /// Mixes `c` into the pixel at (x, y) with coverage `alpha` (0 to 1), inside the clip.
    pub(super) fn blend(&mut self, x: i64, y: i64, c: [u8; 3], alpha: f32) {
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
    pub(super) fn fill(&mut self, x: f64, y: f64, w: f64, h: f64, c: [u8; 3]) {
        for py in y.floor() as i64..(y + h).ceil() as i64 {
            for px in x.floor() as i64..(x + w).ceil() as i64 {
                self.blend(px, py, c, 1.0);
            }
        }
    }

    /// Draws `text` anti-aliased in DejaVu Sans at `px` pixels, its top-left corner at (x, y).
    pub(super) fn text(&mut self, x: f64, y: f64, text: &str, px: f32, c: [u8; 3]) {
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

    pub(super) fn text_centered(&mut self, x: f64, y: f64, text: &str, px: f32, c: [u8; 3]) {
        self.text(x - text_width(text, px) / 2.0, y, text, px, c);
    }

    /// `text` on a white box, so lines under it do not cross it.
    pub(super) fn label(&mut self, x: f64, y: f64, text: &str, px: f32, c: [u8; 3]) {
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

    pub(super) fn encode(&self) -> Vec<u8> {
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

use std::path::Path;

use anyhow::Context;

/// An RGB raster with a world-to-pixel mapping for top views.
pub struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
    /// World x, y of the lower-left corner, and metres per pixel.
    origin: (f64, f64),
    scale: f64,
}

impl Canvas {
    /// A canvas showing the world rectangle `min..max` (x, y) at most `max_pixels` wide or high.
    pub fn fit(min: (f64, f64), max: (f64, f64), max_pixels: usize, background: [u8; 3]) -> Self {
        let span_x = (max.0 - min.0).max(1e-3);
        let span_y = (max.1 - min.1).max(1e-3);
        let scale = span_x.max(span_y) / max_pixels as f64;
        let width = ((span_x / scale).ceil() as usize).clamp(1, max_pixels);
        let height = ((span_y / scale).ceil() as usize).clamp(1, max_pixels);
        let rgb = background
            .iter()
            .copied()
            .cycle()
            .take(width * height * 3)
            .collect();
        Self {
            width,
            height,
            rgb,
            origin: min,
            scale,
        }
    }

    fn pixel(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let px = ((x - self.origin.0) / self.scale).floor();
        let py = ((y - self.origin.1) / self.scale).floor();
        if px < 0.0 || py < 0.0 || px >= self.width as f64 || py >= self.height as f64 {
            return None;
        }
        Some((px as usize, self.height - 1 - py as usize))
    }

    /// A dot of `radius` pixels at world (x, y).
    pub fn dot(&mut self, x: f64, y: f64, radius: i64, color: [u8; 3]) {
        let Some((cx, cy)) = self.pixel(x, y) else {
            return;
        };
        for dy in -radius..=radius {
            for dx in -radius..=radius {
                if dx * dx + dy * dy > radius * radius {
                    continue;
                }
                let (px, py) = (cx as i64 + dx, cy as i64 + dy);
                if px >= 0 && py >= 0 && (px as usize) < self.width && (py as usize) < self.height {
                    let i = (py as usize * self.width + px as usize) * 3;
                    self.rgb[i..i + 3].copy_from_slice(&color);
                }
            }
        }
    }

    /// Blends `color` into the pixel at world (x, y) with weight `alpha`.
    pub fn splat(&mut self, x: f64, y: f64, color: [u8; 3], alpha: f64) {
        let Some((px, py)) = self.pixel(x, y) else {
            return;
        };
        let i = (py * self.width + px) * 3;
        for c in 0..3 {
            let old = self.rgb[i + c] as f64;
            self.rgb[i + c] = (old + (color[c] as f64 - old) * alpha).round() as u8;
        }
    }

    /// A polyline in world coordinates, drawn as dots every half pixel.
    pub fn polyline(&mut self, points: &[(f64, f64)], radius: i64, color: [u8; 3]) {
        for pair in points.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let length = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
            let steps = (length / (self.scale * 0.5)).ceil().max(1.0) as usize;
            for k in 0..=steps {
                let f = k as f64 / steps as f64;
                self.dot(a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f, radius, color);
            }
        }
    }

    pub fn save_png(&self, path: &Path) -> anyhow::Result<()> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let mut encoder = png::Encoder::new(
            std::io::BufWriter::new(file),
            self.width as u32,
            self.height as u32,
        );
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .with_context(|| format!("cannot write {}", path.display()))?;
        writer
            .write_image_data(&self.rgb)
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(())
    }
}

/// A perceptually ordered colour for t in [0, 1] (dark blue -> green -> yellow).
pub fn colormap(t: f64) -> [u8; 3] {
    let stops: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let mix = |c: usize| (stops[i][c] + (stops[i + 1][c] - stops[i][c]) * f).round() as u8;
    [mix(0), mix(1), mix(2)]
}

//! Pictures people would rather look at than read: the flight's plots, scenes from above,
//! scans coloured by time. Drawn with plotters into an RGB buffer and written as PNG; the
//! text is set in DejaVu Sans, embedded in the binary (assets/fonts/), so that no system
//! font or fontconfig is needed.

mod rotor_panels;
pub mod scene_views;

pub use rotor_panels::rotor_panels;

use std::path::Path;
use std::sync::OnceLock;

use anyhow::Context;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A picture's drawing area.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// The family name the embedded font is registered under.
pub const SANS: &str = "sans-serif";
/// Font sizes in pixels: title, subtitle, axis descriptions, tick labels and legends.
pub const TITLE: u32 = 26;
pub const SUBTITLE: u32 = 18;
pub const AXIS: u32 = 19;
pub const TICKS: u32 = 16;
/// The grid's lines.
pub const GRID: RGBColor = RGBColor(222, 222, 222);
/// Height of the title block drawn by [`titled`].
pub const TITLE_HEIGHT: u32 = 72;

const DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn register_font() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(SANS, FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    anyhow::ensure!(ok, "the embedded font (DejaVu Sans) cannot be read");
    Ok(())
}

/// A `width` x `height` picture drawn by `draw` on a white background, written to `path`.
pub fn draw_png(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    register_font()?;
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        draw(&root)?;
        root.present()?;
    }
    write_png(path, width, height, &rgb)
}

fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder
        .write_header()
        .with_context(|| format!("cannot write {}", path.display()))?;
    writer
        .write_image_data(rgb)
        .with_context(|| format!("cannot write {}", path.display()))?;
    writer
        .finish()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Draws a title and a subtitle line across the top of `area`; the rest of it.
pub fn titled<'a>(area: &Area<'a>, title: &str, subtitle: &str) -> anyhow::Result<Area<'a>> {
    let (top, rest) = area.split_vertically(TITLE_HEIGHT);
    let centre = top.dim_in_pixel().0 as i32 / 2;
    let style = |size: u32| {
        TextStyle::from((SANS, size).into_font()).pos(Pos::new(HPos::Center, VPos::Top))
    };
    top.draw_text(title, &style(TITLE), (centre, 10))?;
    top.draw_text(
        subtitle,
        &style(SUBTITLE).color(&RGBColor(70, 70, 70)),
        (centre, 44),
    )?;
    Ok(rest)
}

/// Tick labels and axis descriptions in the embedded font at the sizes above.
pub fn ticks() -> TextStyle<'static> {
    (SANS, TICKS).into_font().into()
}

pub fn axis() -> TextStyle<'static> {
    (SANS, AXIS).into_font().into()
}

/// A perceptually ordered colour for t in [0, 1] (viridis: dark blue -> green -> yellow).
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let mix = |c: usize| (STOPS[i][c] + (STOPS[i + 1][c] - STOPS[i][c]) * f).round() as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

/// Where a colour bar sits beside a chart: the chart's top margin and the height of its
/// x label area, so that the bar spans the same pixels as the chart's plotting area.
#[derive(Clone, Copy)]
pub struct BarLayout {
    pub top: u32,
    pub bottom: u32,
}

/// A vertical colour bar for values `lo..hi` in `area`, coloured by `colour`, with its
/// axis (`label`, with units) on the right.
pub fn colour_bar(
    area: &Area<'_>,
    (lo, hi): (f64, f64),
    label: &str,
    layout: BarLayout,
    colour: impl Fn(f64) -> RGBColor,
) -> anyhow::Result<()> {
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let decimals = decimals_for(hi - lo);
    let mut chart = ChartBuilder::on(area)
        .margin_top(layout.top)
        .margin_bottom(layout.bottom)
        .margin_left(8)
        .margin_right(6)
        .right_y_label_area_size(96)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(8)
        .y_label_style(ticks())
        .y_desc(label)
        .axis_desc_style(axis())
        .y_label_formatter(&|v| fixed(*v, decimals))
        .draw()?;
    const STEPS: usize = 200;
    chart.draw_series((0..STEPS).map(|i| {
        let a = lo + (hi - lo) * i as f64 / STEPS as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / STEPS as f64;
        Rectangle::new([(0.0, a), (1.0, b)], colour((a + b) / 2.0).filled())
    }))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(0.0, lo), (1.0, hi)],
        BLACK.stroke_width(1),
    )))?;
    Ok(())
}

/// A number with at most three decimals and no trailing zeros (1, 0.25, 12.5).
pub fn short(v: f64) -> String {
    fixed(v, 3)
}

/// `v` with `decimals` decimals, trailing zeros dropped.
pub fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Decimals enough to tell apart the ticks of an axis spanning `span`.
pub fn decimals_for(span: f64) -> usize {
    if !(span > 0.0 && span.is_finite()) {
        return 3;
    }
    ((-(span / 20.0).log10()).ceil().max(0.0) as usize).min(6)
}

/// The smallest rectangle holding `points`, grown by `margin` on every side.
pub fn bounds(
    points: impl IntoIterator<Item = (f64, f64)>,
    margin: f64,
) -> Option<((f64, f64), (f64, f64))> {
    let mut min = (f64::INFINITY, f64::INFINITY);
    let mut max = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for (x, y) in points {
        if x.is_finite() && y.is_finite() {
            min = (min.0.min(x), min.1.min(y));
            max = (max.0.max(x), max.1.max(y));
        }
    }
    min.0.is_finite().then_some((
        (min.0 - margin, min.1 - margin),
        (max.0 + margin, max.1 + margin),
    ))
}

/// A map view with equal scales on x and y: the plotting area's size in pixels for the
/// world rectangle `min..max`, at most `max_px` on its longer side and at least `min_px` on
/// either, and the ranges grown about their centres to fill it.
pub fn equal_aspect(
    (min, max): ((f64, f64), (f64, f64)),
    max_px: u32,
    min_px: (u32, u32),
) -> ((u32, u32), std::ops::Range<f64>, std::ops::Range<f64>) {
    let span = ((max.0 - min.0).max(1e-3), (max.1 - min.1).max(1e-3));
    let scale = max_px as f64 / span.0.max(span.1);
    let width = ((span.0 * scale).round() as u32).max(min_px.0);
    let height = ((span.1 * scale).round() as u32).max(min_px.1);
    let grown = |lo: f64, hi: f64, pixels: u32| {
        let centre = (lo + hi) / 2.0;
        let half = pixels as f64 / scale / 2.0;
        centre - half..centre + half
    };
    (
        (width, height),
        grown(min.0, max.0, width),
        grown(min.1, max.1, height),
    )
}

/// Margin around a chart, and the sizes of its label areas and of a colour bar's column.
pub const MARGIN: u32 = 16;
pub const X_LABEL_AREA: u32 = 58;
pub const Y_LABEL_AREA: u32 = 84;
pub const BAR_AREA: u32 = 170;

/// A chart in metres on both axes.
pub type MapChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A map seen from above, x and y in metres at one scale, with a colour bar on the right.
pub struct MapView {
    /// The whole picture, title and colour bar included.
    pub size: (u32, u32),
    pub x: std::ops::Range<f64>,
    pub y: std::ops::Range<f64>,
}

impl MapView {
    /// The world rectangle `bounds` on a plotting area at most `max_px` on its longer side,
    /// in a picture at least `min_width` wide.
    pub fn new(bounds: ((f64, f64), (f64, f64)), max_px: u32, min_width: u32) -> Self {
        let frame = (
            Y_LABEL_AREA + 2 * MARGIN + BAR_AREA,
            TITLE_HEIGHT + 2 * MARGIN + X_LABEL_AREA,
        );
        let min_plot = (min_width.saturating_sub(frame.0).max(300), 300);
        let ((w, h), x, y) = equal_aspect(bounds, max_px, min_plot);
        Self {
            size: (w + frame.0, h + frame.1),
            x,
            y,
        }
    }

    /// Where the legend of `entries` lines goes: the corner with the fewest of `points`, or,
    /// when every corner holds some, a strip added above them (same scale) for it.
    pub fn legend_corner(
        &mut self,
        points: impl IntoIterator<Item = (f64, f64)>,
        entries: usize,
    ) -> SeriesLabelPosition {
        let (corner, hidden) = quietest(points, &self.x, &self.y);
        if hidden == 0 {
            return corner;
        }
        let plot_h = self.size.1 - (TITLE_HEIGHT + 2 * MARGIN + X_LABEL_AREA);
        let metres_per_px = (self.y.end - self.y.start) / plot_h as f64;
        let strip = 36 + 22 * entries as u32;
        self.y.end += strip as f64 * metres_per_px;
        self.size.1 += strip;
        SeriesLabelPosition::UpperRight
    }

    /// Draws the title; the chart's area and the colour bar's.
    pub fn split<'a>(
        &self,
        root: &Area<'a>,
        title: &str,
        subtitle: &str,
    ) -> anyhow::Result<(Area<'a>, Area<'a>)> {
        let rest = titled(root, title, subtitle)?;
        let width = rest.dim_in_pixel().0;
        Ok(rest.split_horizontally(width.saturating_sub(BAR_AREA)))
    }

    /// The chart with x and y in metres and a light grid.
    pub fn chart<'a, 'b>(&self, area: &'a Area<'b>) -> anyhow::Result<MapChart<'a, 'b>> {
        let mut chart = ChartBuilder::on(area)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(self.x.clone(), self.y.clone())?;
        let decimals = decimals_for((self.x.end - self.x.start).min(self.y.end - self.y.start));
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .bold_line_style(GRID)
            .label_style(ticks())
            .axis_desc_style(axis())
            .x_desc("x [m]")
            .y_desc("y [m]")
            .x_label_formatter(&|v| fixed(*v, decimals))
            .y_label_formatter(&|v| fixed(*v, decimals))
            .draw()?;
        Ok(chart)
    }

    /// Where the colour bar sits to span the chart's plotting area.
    pub fn bar(&self) -> BarLayout {
        BarLayout {
            top: MARGIN,
            bottom: MARGIN + X_LABEL_AREA,
        }
    }
}

/// The corner of the plotting area `x` by `y` with the fewest of `points` under a
/// legend-sized box (two fifths wide, three tenths high), where the legend hides the least.
pub fn quiet_corner(
    points: impl IntoIterator<Item = (f64, f64)>,
    x: &std::ops::Range<f64>,
    y: &std::ops::Range<f64>,
) -> SeriesLabelPosition {
    quietest(points, x, y).0
}

/// [`quiet_corner`] and how many points are under it.
fn quietest(
    points: impl IntoIterator<Item = (f64, f64)>,
    x: &std::ops::Range<f64>,
    y: &std::ops::Range<f64>,
) -> (SeriesLabelPosition, usize) {
    let (w, h) = (x.end - x.start, y.end - y.start);
    let mut counts = [0usize; 4];
    for (px, py) in points {
        let (fx, fy) = ((px - x.start) / w, (py - y.start) / h);
        let (left, right) = (fx < 0.42, fx > 0.58);
        let (low, high) = (fy < 0.3, fy > 0.7);
        for (i, inside) in [high && right, high && left, low && right, low && left]
            .into_iter()
            .enumerate()
        {
            counts[i] += usize::from(inside);
        }
    }
    let corners = [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ];
    let i = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    (corners[i].clone(), counts[i])
}

/// A legend in the embedded font on a white box, at `position`.
pub fn legend<'a, 'b: 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'b>, CT>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(ticks())
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(120, 120, 120))
        .margin(12)
        .draw()?;
    Ok(())
}

/// A linear axis over `range` with its ticks (labels and grid lines) at `ticks`: degrees
/// every 45, angles at multiples of pi/2.
#[derive(Clone)]
pub struct Ticked {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
}

impl Ticked {
    pub fn new(range: std::ops::Range<f64>, ticks: Vec<f64>) -> Self {
        Self {
            inner: range.into(),
            ticks,
        }
    }

    /// `from..to` with a tick every `step`.
    pub fn every(from: f64, to: f64, step: f64) -> Self {
        let count = ((to - from) / step).round().max(0.0) as usize;
        Self::new(
            from..to,
            (0..=count).map(|i| from + i as f64 * step).collect(),
        )
    }
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        // The ticks are the bold points; no light grid between them.
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_numbers_drop_trailing_zeros() {
        assert_eq!(short(1.0), "1");
        assert_eq!(short(0.25), "0.25");
        assert_eq!(short(-0.0001), "0");
        assert_eq!(short(12.5), "12.5");
        assert_eq!(fixed(100.0, 0), "100");
        assert_eq!(fixed(0.0005, decimals_for(0.0025)), "0.0005");
    }

    #[test]
    fn equal_aspect_keeps_metres_per_pixel_equal() {
        let ((w, h), x, y) = equal_aspect(((0.0, 0.0), (100.0, 10.0)), 800, (300, 300));
        assert_eq!((w, h), (800, 300));
        let per_px = ((x.end - x.start) / w as f64, (y.end - y.start) / h as f64);
        assert!((per_px.0 - per_px.1).abs() < 1e-9, "{per_px:?}");
    }

    #[test]
    fn a_picture_is_written_with_text() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("t.png");
        draw_png(&path, (200, 120), |root| {
            titled(root, "title", "subtitle")?;
            Ok(())
        })
        .expect("drawn");
        let bytes = std::fs::read(&path).expect("read");
        assert_eq!(&bytes[1..4], b"PNG");
    }
}

//! Line plots and bar charts, rendered with plotters to PNG (an RGB buffer encoded by `image`) or SVG.
//!
//! A plot is plain data ([`LinePlot`], [`BarChart`]) built from real results; rendering is one call.
//!
//! ```
//! use kestrel::viz::plot::{LinePlot, Plot, Series};
//! let plot = Plot::Line(LinePlot {
//!     title: "Latency vs skip".into(),
//!     x_label: "skip".into(),
//!     y_label: "latency (ms)".into(),
//!     series: vec![Series { name: "look-back".into(), points: vec![(0.0, 20.0), (1.0, 10.5), (2.0, 7.1)] }],
//!     y_range: None,
//! });
//! let png = plot.to_png(400, 300).unwrap();
//! assert_eq!(&png[1..4], b"PNG");
//! let svg = plot.to_svg(400, 300).unwrap();
//! assert!(svg.contains("<svg") && svg.contains("look-back"));
//! ```

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic_bytes;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One line of a line plot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// `(x, y)` points, drawn in the given order; non-finite points are left out.
    pub points: Vec<(f64, f64)>,
}

/// A line plot: one line per series (for sweeps: x = skip, one line per mode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinePlot {
    /// Caption above the plot.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Fixed y range; `None` fits the data (from 0 when all values are positive).
    pub y_range: Option<(f64, f64)>,
}

/// A bar chart with one group of bars per category and one bar per series in each group (for example
/// HOTA per sequence, one bar per tracker).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BarChart {
    /// Caption above the chart.
    pub title: String,
    /// Y axis label.
    pub y_label: String,
    /// Category names along the x axis.
    pub categories: Vec<String>,
    /// `(name, values)` with one value per category.
    pub series: Vec<(String, Vec<f64>)>,
    /// Fixed y range; `None` fits the data from 0.
    pub y_range: Option<(f64, f64)>,
}

/// Any plot kestrel draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Plot {
    /// A line plot.
    Line(LinePlot),
    /// A bar chart.
    Bar(BarChart),
}

/// Okabe and Ito's colour-blind-safe colours (*Color Universal Design*, 2008), in series order: vermillion,
/// blue, bluish green, orange, reddish purple, sky blue, black and a dark yellow (their yellow, darkened to
/// show on white). Series past the eighth repeat a colour; their marker and dash still differ
/// ([`MARKERS`] and the dash cycle of three).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(213, 94, 0),
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(170, 150, 0),
];

/// The marker drawn at each point of a series, in series order, so that lines on top of each other are
/// still told apart (a marker peeks out of another of a different shape).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// A filled circle.
    Circle,
    /// A hollow square.
    Square,
    /// A filled triangle.
    Triangle,
    /// A cross.
    Cross,
    /// A hollow circle.
    Ring,
    /// A filled diamond.
    Diamond,
    /// A plus sign.
    Plus,
}

/// Markers in series order (a seven-mode sweep gets seven different shapes).
pub const MARKERS: [Marker; 7] = [
    Marker::Circle,
    Marker::Square,
    Marker::Triangle,
    Marker::Cross,
    Marker::Ring,
    Marker::Diamond,
    Marker::Plus,
];

/// A line plot of a look-back sweep: x = skip, one line per mode (in the order the modes first appear),
/// y = `value` of each run (runs where it is `None` are left out). `percent` scales fractions to percent.
///
/// ```
/// use kestrel::lookback::RunSummary;
/// use kestrel::viz::plot::{Plot, sweep_plot};
/// let run = |mode: &str, skip, lat| RunSummary { mode: mode.into(), skip, clock: "virtual".into(),
///     latency_ms_mean: lat, latency_ms_p99: lat, latency_ms_max: lat, iou_tp: None, ncd_tp: None,
///     fps: 30.0, hota: None, idf1: None, mota: None, detector_errors: 0, inferences: 0, frames_read: 9,
///     frames_answered: 9, detector_faults: 0, detector_status: "ok".into(), coasting_track_frames: 0,
///     detector: Default::default() };
/// let runs = [run("lookback", 0, 1.0), run("lookback", 1, 0.5), run("every-frame", 0, 30.0)];
/// let Plot::Line(p) = sweep_plot(&runs, "Latency", "ms", false, |r| Some(r.latency_ms_mean)) else { panic!() };
/// assert_eq!(p.series.len(), 2);
/// assert_eq!(p.series[0].points, vec![(0.0, 1.0), (1.0, 0.5)]);
/// ```
pub fn sweep_plot(
    runs: &[crate::lookback::RunSummary],
    title: &str,
    y_label: &str,
    percent: bool,
    value: impl Fn(&crate::lookback::RunSummary) -> Option<f64>,
) -> Plot {
    let mut series: Vec<Series> = Vec::new();
    for r in runs {
        let Some(v) = value(r) else { continue };
        let v = if percent { 100.0 * v } else { v };
        match series.iter_mut().find(|s| s.name == r.mode) {
            Some(s) => s.points.push((r.skip as f64, v)),
            None => series.push(Series {
                name: r.mode.clone(),
                points: vec![(r.skip as f64, v)],
            }),
        }
    }
    for s in &mut series {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Plot::Line(LinePlot {
        title: title.to_string(),
        x_label: "skip".into(),
        y_label: y_label.to_string(),
        series,
        y_range: if percent { Some((0.0, 100.0)) } else { None },
    })
}

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The dash of series `i` (dash length and gap in pixels; `None`: solid), cycling solid, long dashes, short
/// dashes, so that a line drawn over another leaves the one beneath visible in its gaps.
fn dash(i: usize) -> Option<(i32, i32)> {
    match i % 3 {
        0 => None,
        1 => Some((10, 5)),
        _ => Some((4, 4)),
    }
}

/// Where each character of `text` starts, in pixels from the text's left edge, when it is drawn one
/// character at a time by plotters' bitmap text (which puts a glyph's outline, not its origin, at the
/// position), and the text's advance width: the embedded font's advances, kerning and bearings at
/// `size` pixels.
fn glyph_positions(text: &str, size: f32) -> (Vec<i32>, f64) {
    use ab_glyph::{Font, FontRef, ScaleFont};
    let Ok(font) = FontRef::try_from_slice(super::FONT_TTF) else {
        return (vec![0; text.chars().count()], 0.0);
    };
    let font = font.as_scaled(size);
    let mut pen = 0f32;
    let mut prev = None;
    let mut xs = Vec::with_capacity(text.len());
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            pen += font.kern(p, id);
        }
        let bearing = font
            .outline_glyph(font.scaled_glyph(c))
            .map_or(0.0, |g| g.px_bounds().min.x);
        xs.push((pen + bearing).round() as i32);
        pen += font.h_advance(id);
        prev = Some(id);
    }
    (xs, pen as f64)
}

fn draw_err<E: std::error::Error + Send + Sync + 'static>(e: DrawingAreaErrorKind<E>) -> Error {
    Error::caused("drawing a plot", e)
}

/// A range that includes every value, padded; from zero when all values are non-negative and the data
/// does not sit far above zero.
fn fit_range(values: impl Iterator<Item = f64>, from_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if from_zero && lo >= 0.0 {
        lo = 0.0;
    }
    if hi - lo < 1e-12 {
        let pad = if hi.abs() > 0.0 { hi.abs() * 0.1 } else { 1.0 };
        return (lo - pad, hi + pad);
    }
    let pad = (hi - lo) * 0.08;
    (if lo == 0.0 { 0.0 } else { lo - pad }, hi + pad)
}

impl Plot {
    /// Renders the plot as an SVG document of `width` x `height` pixels.
    pub fn to_svg(&self, width: u32, height: u32) -> Result<String> {
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (width, height)).into_drawing_area();
            self.draw(&root, false)?;
            root.present().map_err(draw_err)?;
        }
        Ok(out)
    }

    /// Renders the plot as PNG bytes of `width` x `height` pixels.
    pub fn to_png(&self, width: u32, height: u32) -> Result<Vec<u8>> {
        let img = self.to_image(width, height)?;
        let mut out = Vec::new();
        img.write_with_encoder(image::codecs::png::PngEncoder::new(&mut out))
            .map_err(|e| Error::caused("encoding a plot as PNG", e))?;
        Ok(out)
    }

    /// Renders the plot into an RGB image.
    pub fn to_image(&self, width: u32, height: u32) -> Result<image::RgbImage> {
        if width < 64 || height < 64 || width > 8192 || height > 8192 {
            return Err(Error::config(format!(
                "plot size must be between 64 and 8192 pixels a side, found {width}x{height}"
            )));
        }
        super::register_font();
        let mut buf = vec![255u8; width as usize * height as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
            self.draw(&root, true)?;
            root.present().map_err(draw_err)?;
        }
        image::RgbImage::from_raw(width, height, buf)
            .ok_or_else(|| Error::Other("plot buffer has the wrong size".into()))
    }

    /// Writes the plot as a PNG file (atomically).
    pub fn write_png(&self, path: &Path, width: u32, height: u32) -> Result<()> {
        write_atomic_bytes(path, &self.to_png(width, height)?)
    }

    /// Writes the plot as an SVG file (atomically).
    pub fn write_svg(&self, path: &Path, width: u32, height: u32) -> Result<()> {
        write_atomic_bytes(path, self.to_svg(width, height)?.as_bytes())
    }

    /// Writes SVG when `path` ends in `.svg`, PNG otherwise.
    pub fn write(&self, path: &Path, width: u32, height: u32) -> Result<()> {
        let svg = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
        if svg {
            self.write_svg(path, width, height)
        } else {
            self.write_png(path, width, height)
        }
    }

    /// Draws the plot; `bitmap` says the backend rasterises text with plotters' own glyph layout.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, bitmap: bool) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        super::register_font();
        root.fill(&WHITE).map_err(draw_err)?;
        match self {
            Plot::Line(p) => draw_line_plot(root, p),
            Plot::Bar(b) => draw_bar_chart(root, b, bitmap),
        }
    }
}

/// The legend corner with the fewest data points near it, so the legend hides as little as possible.
fn emptiest_corner(points: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let count = |right: bool, top: bool| {
        points
            .iter()
            .filter(|p| {
                let fx = (p.0 - x.0) / (x.1 - x.0);
                let fy = (p.1 - y.0) / (y.1 - y.0);
                (if right { fx > 0.55 } else { fx < 0.45 })
                    && (if top { fy > 0.55 } else { fy < 0.45 })
            })
            .count()
    };
    let corners = [
        (SeriesLabelPosition::UpperRight, count(true, true)),
        (SeriesLabelPosition::LowerLeft, count(false, false)),
        (SeriesLabelPosition::LowerRight, count(true, false)),
        (SeriesLabelPosition::UpperLeft, count(false, true)),
    ];
    corners
        .into_iter()
        .min_by_key(|c| c.1)
        .map(|c| c.0)
        .unwrap_or(SeriesLabelPosition::UpperRight)
}

fn draw_line_plot<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, p: &LinePlot) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let font = super::FONT_FAMILY;
    let xs = p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0));
    let (x0, x1) = fit_range(xs, false);
    let (y0, y1) = p.y_range.unwrap_or_else(|| {
        fit_range(
            p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)),
            true,
        )
    });
    let all: Vec<(f64, f64)> = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .collect();
    // Whole-number x values (skips) are labelled without decimals.
    let integer_x = !all.is_empty() && all.iter().all(|q| q.0.fract() == 0.0);
    let mut chart = ChartBuilder::on(root)
        .caption(&p.title, (font, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    let x_fmt = |v: &f64| {
        if integer_x {
            if (v - v.round()).abs() < 1e-9 {
                format!("{}", v.round())
            } else {
                String::new()
            }
        } else {
            format!("{v}")
        }
    };
    chart
        .configure_mesh()
        .x_label_formatter(&x_fmt)
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style((font, 12))
        .axis_desc_style((font, 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_err)?;
    for (i, s) in p.series.iter().enumerate() {
        let c = colour(i);
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|q| q.0.is_finite() && q.1.is_finite())
            .collect();
        let style = c.stroke_width(2);
        let anno = match dash(i) {
            None => chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(draw_err)?,
            Some((on, off)) => chart
                .draw_series(DashedLineSeries::new(pts.clone(), on, off, style))
                .map_err(draw_err)?,
        };
        // The legend's sample in the series' dash (a dash longer than the sample is a solid line).
        let (on, off) = dash(i).map_or((100, 1), |(on, off)| (on / 2 + 1, off / 2 + 1));
        anno.label(s.name.clone()).legend(move |(x, y)| {
            DashedPathElement::new(vec![(x, y), (x + 24, y)], on, off, style)
        });
        // The series' marker at each point, in pixels around it.
        let r = 4;
        let line = |a: (i32, i32), b: (i32, i32)| PathElement::new(vec![a, b], c.stroke_width(2));
        let at = |q: &(f64, f64)| EmptyElement::at(*q);
        match MARKERS[i % MARKERS.len()] {
            Marker::Circle => chart.draw_series(
                pts.iter()
                    .map(|q| at(q) + Circle::new((0, 0), r, c.filled())),
            ),
            Marker::Ring => chart.draw_series(
                pts.iter()
                    .map(|q| at(q) + Circle::new((0, 0), r, c.stroke_width(2))),
            ),
            Marker::Square => chart.draw_series(
                pts.iter()
                    .map(|q| at(q) + Rectangle::new([(-r, -r), (r, r)], c.stroke_width(2))),
            ),
            Marker::Triangle => chart.draw_series(pts.iter().map(|q| {
                at(q) + Polygon::new(vec![(0, -r - 1), (-r - 1, r), (r + 1, r)], c.filled())
            })),
            Marker::Diamond => chart.draw_series(pts.iter().map(|q| {
                at(q)
                    + Polygon::new(
                        vec![(0, -r - 1), (r + 1, 0), (0, r + 1), (-r - 1, 0)],
                        c.filled(),
                    )
            })),
            Marker::Cross => chart.draw_series(
                pts.iter()
                    .map(|q| at(q) + line((-r, -r), (r, r)) + line((-r, r), (r, -r))),
            ),
            Marker::Plus => chart
                .draw_series(pts.iter().map(|q| {
                    at(q) + line((-r - 1, 0), (r + 1, 0)) + line((0, -r - 1), (0, r + 1))
                })),
        }
        .map_err(draw_err)?;
    }
    if p.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .label_font((font, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .position(emptiest_corner(&all, (x0, x1), (y0, y1)))
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

fn draw_bar_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    b: &BarChart,
    bitmap: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let font = super::FONT_FAMILY;
    let n = b.categories.len().max(1);
    for (name, values) in &b.series {
        if values.len() != b.categories.len() {
            return Err(Error::config(format!(
                "bar chart `{}`: series `{name}` has {} values for {} categories",
                b.title,
                values.len(),
                b.categories.len()
            )));
        }
    }
    let (y0, y1) = b
        .y_range
        .unwrap_or_else(|| fit_range(b.series.iter().flat_map(|s| s.1.iter().copied()), true));
    let label_area = if b.categories.iter().any(|c| c.len() > 10) {
        60
    } else {
        40
    };
    let mut chart = ChartBuilder::on(root)
        .caption(&b.title, (font, 18))
        .margin(12)
        .x_label_area_size(label_area)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .y_desc(&b.y_label)
        .label_style((font, 12))
        .axis_desc_style((font, 13))
        .light_line_style(RGBColor(235, 235, 235))
        .x_labels(0)
        .draw()
        .map_err(draw_err)?;
    // Category names under the axis, centred on their groups (plotters' own x labels would sit at "nice"
    // numbers, not at the categories).
    let style = TextStyle::from((font, 12).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    let left = TextStyle::from((font, 12).into_font()).pos(Pos::new(HPos::Left, VPos::Top));
    for (i, name) in b.categories.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64, y0));
        if bitmap {
            // plotters' bitmap text drops each glyph's left side bearing, which spaces capitals unevenly
            // ("MO T17-02-FR CNN"); placed one by one at their own bearings the name reads as it should.
            let (xs, width) = glyph_positions(name, 12.0);
            let x0 = px - (width / 2.0).round() as i32;
            for (c, x) in name.chars().zip(xs) {
                let mut buf = [0u8; 4];
                root.draw_text(c.encode_utf8(&mut buf), &left, (x0 + x, py + 6))
                    .map_err(draw_err)?;
            }
        } else {
            root.draw_text(name, &style, (px, py + 6))
                .map_err(draw_err)?;
        }
    }
    let groups = b.series.len().max(1) as f64;
    let width = 0.8 / groups;
    for (s, (name, values)) in b.series.iter().enumerate() {
        let c = colour(s);
        let bars = values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(i, &v)| {
                let left = i as f64 - 0.4 + s as f64 * width;
                Rectangle::new(
                    [(left, y0.max(0.0).min(y1)), (left + width * 0.92, v)],
                    c.filled(),
                )
            });
        chart
            .draw_series(bars)
            .map_err(draw_err)?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
    }
    if b.series.len() > 1 {
        chart
            .configure_series_labels()
            .label_font((font, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legend_goes_where_the_data_is_not() {
        // Lines falling from the top left to the bottom right leave the lower left empty.
        let pts: Vec<(f64, f64)> = (0..10)
            .map(|i| (i as f64, 100.0 - 10.0 * i as f64))
            .collect();
        let mut more = pts.clone();
        more.extend((0..10).map(|i| (i as f64, 95.0)));
        assert!(matches!(
            emptiest_corner(&more, (0.0, 9.0), (0.0, 100.0)),
            SeriesLabelPosition::LowerLeft
        ));
    }

    #[test]
    fn fit_range_pads_and_starts_at_zero() {
        assert_eq!(fit_range([2.0, 10.0].into_iter(), true).0, 0.0);
        let (lo, hi) = fit_range([-1.0, 1.0].into_iter(), true);
        assert!(lo < -1.0 && hi > 1.0);
        assert_eq!(fit_range(std::iter::empty(), true), (0.0, 1.0));
        let (lo, hi) = fit_range([5.0, 5.0].into_iter(), false);
        assert!(lo < 5.0 && hi > 5.0);
    }
}

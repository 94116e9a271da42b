//! SVG figures for the report tool: line charts and particle field panels.
//!
//! Everything is rendered with `plotters`' SVG backend into a string, written to
//! `path.with_extension("svg.tmp")` and then renamed onto `path`, so an interrupted
//! write never leaves a truncated figure behind. No fonts are loaded: text is
//! emitted as SVG `<text>` elements in the viewer's `sans-serif` font.

use std::cell::Cell;
use std::ops::Range;
use std::path::Path;

use anyhow::{anyhow, bail, Context};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One curve or point set on a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text; an empty label leaves the series out of the legend.
    pub label: String,
    /// The `(x, y)` data points, in drawing order. Non-finite points (and
    /// non-positive ones on a log axis) are skipped; a line is broken there.
    pub points: Vec<(f64, f64)>,
    /// How the points are drawn.
    pub style: SeriesStyle,
}

/// How a [`Series`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeriesStyle {
    /// A solid line through the points.
    Line,
    /// A dashed line through the points.
    DashedLine,
    /// A filled circle at each point, no line.
    Points,
    /// A solid line with a filled circle at each point.
    LineAndPoints,
}

/// One axis of a [`line_chart`].
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Axis description, drawn beside the axis (e.g. `"time [s]"`).
    pub label: String,
    /// Logarithmic (base 10) axis when true.
    pub log: bool,
    /// Fixed `(min, max)` of the axis; when `None` the data extents padded by 5 %
    /// are used (on a log axis the padding is in decades, and the range is widened
    /// to include at least one power of ten so that it has tick labels).
    pub range: Option<(f64, f64)>,
}

/// The frame drawn beside a [`line_chart_with_frame`]: the particles around a measured
/// point, the wall through them and the point itself, on equal axes.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameInset {
    /// Caption (e.g. `"at the maximum, t = 1.23 s"`).
    pub title: String,
    /// Particle centres, m.
    pub particles: Vec<(f64, f64)>,
    /// Particle size, m (the markers' diameter).
    pub particle_size: f64,
    /// The wall or slope, a polyline, m.
    pub wall: Vec<(f64, f64)>,
    /// The measured point, m.
    pub point: (f64, f64),
    /// Half the side of the square window around the point, m.
    pub half_width: f64,
}

/// One panel of a particle scatter plot: each particle is a small filled square or
/// circle at (x, y) coloured by `value` on a shared colour map.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldPanel {
    /// Caption above the panel (e.g. `"t = 0.50 s"`).
    pub title: String,
    /// Particle x positions, in metres.
    pub x: Vec<f64>,
    /// Particle y positions, in metres; same length as `x`.
    pub y: Vec<f64>,
    /// The value that colours each particle; same length as `x`.
    pub value: Vec<f64>,
}

// ---------------------------------------------------------------------------
// Shared constants and helpers
// ---------------------------------------------------------------------------

const FONT: &str = "sans-serif";
// Font sizes in SVG pixels as rendered.
const TITLE_PX: f64 = 24.0;
const CAPTION_PX: f64 = 19.0;
const AXIS_DESC_PX: f64 = 19.0;
const TICK_PX: f64 = 16.0;
const LEGEND_PX: f64 = 16.0;
/// plotters' SVG backend writes `font-size` as the requested size / 1.24.
const SVG_FONT_SCALE: f64 = 1.24;

/// Text style whose rendered SVG font size is `px`.
fn font(px: f64) -> TextStyle<'static> {
    (FONT, px * SVG_FONT_SCALE).into()
}

const LINE_CHART_SIZE: (u32, u32) = (900, 600);
/// One panel of a [`line_grid`].
const GRID_PANEL_SIZE: (u32, u32) = (760, 430);

const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);
const GRID_LIGHT: RGBColor = RGBColor(242, 242, 242);

/// Okabe–Ito colour-blind-friendly palette (yellow last: it is faint on white).
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(230, 159, 0),   // orange
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(240, 228, 66),  // yellow
];

fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Turns a plotters error (whose backend error type may not be `Send + Sync`) into anyhow.
fn pe<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e}")
}

/// Writes `contents` to `path` via `path.with_extension("svg.tmp")` and a rename,
/// creating the parent directory first.
fn write_atomic(path: &Path, contents: &str) -> anyhow::Result<()> {
    if let Some(parent) = path.parent() {
        if !parent.as_os_str().is_empty() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating directory {}", parent.display()))?;
        }
    }
    let tmp = path.with_extension("svg.tmp");
    std::fs::write(&tmp, contents).with_context(|| format!("writing {}", tmp.display()))?;
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()));
    }
    Ok(())
}

/// Tick label text: short decimals for moderate magnitudes, scientific otherwise.
/// `step` is the approximate spacing between ticks (None for log axes).
fn tick_label(v: f64, step: Option<f64>) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let a = v.abs();
    if let Some(step) = step {
        // Snap values that are zero up to rounding noise.
        if a < step.abs() * 1e-6 {
            return "0".to_string();
        }
    }
    if a == 0.0 {
        return "0".to_string();
    }
    if (1e-3..1e5).contains(&a) {
        let decimals = match step {
            Some(s) if s > 0.0 && s.is_finite() => {
                (-(s.log10().floor()) + 1.0).clamp(0.0, 12.0) as usize
            }
            _ => 6,
        };
        trim_decimal(format!("{v:.decimals$}"))
    } else {
        let mantissa_digits = match step {
            Some(s) if s > 0.0 && s.is_finite() => {
                (a.log10().floor() - s.log10().floor() + 1.0).clamp(0.0, 6.0) as usize
            }
            _ => 3,
        };
        let s = format!("{v:.mantissa_digits$e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{}", trim_decimal(m.to_string()), e),
            None => s,
        }
    }
}

fn trim_decimal(s: String) -> String {
    if s.contains('.') {
        let t = s.trim_end_matches('0').trim_end_matches('.');
        if t == "-0" {
            "0".to_string()
        } else {
            t.to_string()
        }
    } else {
        s
    }
}

/// Min and max of an iterator of finite values, or None when it is empty.
fn extents(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Widens a (near-)degenerate linear range so that it has a non-zero span.
fn widen_linear(lo: f64, hi: f64) -> (f64, f64) {
    let scale = lo.abs().max(hi.abs());
    if hi - lo > scale * 1e-12 && hi > lo {
        (lo, hi)
    } else {
        let mid = 0.5 * (lo + hi);
        let d = if scale == 0.0 { 1.0 } else { scale * 0.1 };
        (mid - d, mid + d)
    }
}

/// Checks a user-given range: finite, ordered, positive on a log axis; widened when degenerate.
fn checked_range(what: &str, r: (f64, f64), log: bool) -> anyhow::Result<(f64, f64)> {
    let (a, b) = r;
    if !a.is_finite() || !b.is_finite() {
        bail!("{what} range ({a}, {b}) is not finite");
    }
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    if log {
        if lo <= 0.0 {
            bail!("{what} range ({a}, {b}) must be positive on a log axis");
        }
        if hi / lo > 1.0 + 1e-12 {
            Ok((lo, hi))
        } else {
            Ok((lo / 10.0, hi * 10.0))
        }
    } else {
        Ok(widen_linear(lo, hi))
    }
}

/// Automatic range from data extents: 5 % padding (in decades on log axes).
fn auto_range(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if log {
        let (mut l0, mut l1) = (lo.log10(), hi.log10());
        if l1 - l0 < 1e-9 {
            l0 -= 1.0;
            l1 += 1.0;
        }
        let pad = 0.05 * (l1 - l0);
        l0 -= pad;
        l1 += pad;
        // Without a power of ten inside, plotters' log axis has no tick labels.
        if l0.ceil() > l1 {
            l0 = l0.floor();
            l1 = l1.ceil();
        }
        (10f64.powf(l0), 10f64.powf(l1))
    } else {
        let (lo, hi) = widen_linear(lo, hi);
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

// ---------------------------------------------------------------------------
// Line charts
// ---------------------------------------------------------------------------

/// Axis transform: identity or log10, used for clipping and legend placement.
#[derive(Clone, Copy)]
struct AxisMap {
    log: bool,
    lo: f64,
    hi: f64,
}

impl AxisMap {
    fn fwd(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }
    fn inv(&self, t: f64) -> f64 {
        if self.log {
            10f64.powf(t)
        } else {
            t
        }
    }
    fn valid(&self, v: f64) -> bool {
        v.is_finite() && (!self.log || v > 0.0)
    }
    /// Transformed range.
    fn t_range(&self) -> (f64, f64) {
        (self.fwd(self.lo), self.fwd(self.hi))
    }
    /// Position in [0, 1] along the axis.
    fn unit(&self, v: f64) -> f64 {
        let (a, b) = self.t_range();
        (self.fwd(v) - a) / (b - a)
    }
    /// Tick label for this axis. On a log axis spanning less than two decades,
    /// plotters puts ticks at every 1..9 multiple: only 1, 2 and 5 are labelled.
    fn tick(&self, v: f64) -> String {
        if !self.log {
            return tick_label(v, Some((self.hi - self.lo) / 10.0));
        }
        if v <= 0.0 || !v.is_finite() {
            return String::new();
        }
        let (a, b) = self.t_range();
        let allowed: &[f64] = if (b - a).abs() < 2.0 {
            &[1.0, 2.0, 5.0]
        } else {
            &[1.0]
        };
        let e = (v.log10() + 1e-9).floor();
        let m = v / 10f64.powf(e);
        if allowed.iter().any(|&k| (m - k).abs() < 1e-6 * k) {
            tick_label(v, None)
        } else {
            String::new()
        }
    }
    fn inside(&self, v: f64) -> bool {
        let span = (self.hi - self.lo).abs();
        v >= self.lo - 1e-9 * span && v <= self.hi + 1e-9 * span
    }
}

fn dedup_tick(prev: &Cell<f64>, v: f64, label: String) -> String {
    let p = prev.replace(v);
    if (v - p).abs() <= 1e-9 * v.abs().max(p.abs()) {
        String::new()
    } else {
        label
    }
}

/// Splits a series into runs of valid points and clips each run to the plot box
/// (in transformed coordinates), so lines never spill over the axes.
fn clipped_runs(points: &[(f64, f64)], xm: AxisMap, ym: AxisMap) -> Vec<Vec<(f64, f64)>> {
    let (x0, x1) = xm.t_range();
    let (y0, y1) = ym.t_range();
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let mut prev: Option<(f64, f64)> = None; // previous valid point, transformed
    let flush = |current: &mut Vec<(f64, f64)>, runs: &mut Vec<Vec<(f64, f64)>>| {
        if !current.is_empty() {
            runs.push(std::mem::take(current));
        }
    };
    for &(x, y) in points {
        if !(xm.valid(x) && ym.valid(y)) {
            flush(&mut current, &mut runs);
            prev = None;
            continue;
        }
        let p = (xm.fwd(x), ym.fwd(y));
        match prev {
            None => {
                if p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1 {
                    current.push((x, y));
                }
            }
            Some(q) => match clip_segment(q, p, (x0, x1), (y0, y1)) {
                Some((a, b, a_clipped, b_clipped)) => {
                    if a_clipped || current.is_empty() {
                        flush(&mut current, &mut runs);
                        current.push((xm.inv(a.0), ym.inv(a.1)));
                    }
                    current.push((xm.inv(b.0), ym.inv(b.1)));
                    if b_clipped {
                        flush(&mut current, &mut runs);
                    }
                }
                None => flush(&mut current, &mut runs),
            },
        }
        prev = Some(p);
    }
    flush(&mut current, &mut runs);
    runs
}

/// A clipped segment: its end points and whether each end was moved by clipping.
type Clipped = ((f64, f64), (f64, f64), bool, bool);

/// Liang–Barsky clipping of segment a→b to a box.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<Clipped> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
    Some((at(t0), at(t1), t0 > 0.0, t1 < 1.0))
}

/// The legend box of `series` as shares of a plot area of `plot_px` pixels (width,
/// height): a line per labelled series in the figures' legend font, with its margins.
fn legend_extent(series: &[Series], plot_px: (f64, f64)) -> (f64, f64) {
    let labelled = || series.iter().filter(|s| !s.label.is_empty());
    let rows = labelled().count() as f64;
    let longest = labelled()
        .map(|s| s.label.chars().count())
        .max()
        .unwrap_or(0) as f64;
    // The box's margin from the axes (12 px), its sample line (40 px) and padding; text
    // about 0.6 em a character (a little over DejaVu Sans's mean), rows 1.4 em apart.
    let width = 12.0 + 40.0 + 0.6 * LEGEND_PX * longest + 16.0;
    let height = 12.0 + 1.4 * LEGEND_PX * rows + 12.0;
    (
        (width / plot_px.0.max(1.0)).min(1.0),
        (height / plot_px.1.max(1.0)).min(1.0),
    )
}

/// Data points under a legend box of `extent` (shares of the plot's width and height)
/// in each corner: upper-right, upper-left, lower-right, lower-left.
fn legend_corner_counts(
    series: &[Series],
    xm: AxisMap,
    ym: AxisMap,
    (w, h): (f64, f64),
) -> [usize; 4] {
    let mut counts = [0usize; 4];
    for s in series {
        for &(x, y) in &s.points {
            if !(xm.valid(x) && ym.valid(y)) {
                continue;
            }
            let (u, v) = (xm.unit(x), ym.unit(y));
            if !(0.0..=1.0).contains(&u) || !(0.0..=1.0).contains(&v) {
                continue;
            }
            let (right, left) = (u > 1.0 - w, u < w);
            let (upper, lower) = (v > 1.0 - h, v < h);
            counts[0] += usize::from(upper && right);
            counts[1] += usize::from(upper && left);
            counts[2] += usize::from(lower && right);
            counts[3] += usize::from(lower && left);
        }
    }
    counts
}

/// Picks the legend corner that overlaps the fewest data points.
fn legend_corner(
    series: &[Series],
    xm: AxisMap,
    ym: AxisMap,
    extent: (f64, f64),
) -> SeriesLabelPosition {
    let counts = legend_corner_counts(series, xm, ym, extent);
    let order = [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ];
    // The first minimum wins, so ties keep the conventional upper-right corner.
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    order[best].clone()
}

/// A linear y range that the data chose, raised where every corner's legend box would
/// hide data (a time series that fills the width: a wave's crests under the legend), so
/// that the data stay below the box's height.
fn with_legend_room(
    series: &[Series],
    xm: AxisMap,
    yr: (f64, f64),
    extent: (f64, f64),
) -> (f64, f64) {
    let ym = AxisMap {
        log: false,
        lo: yr.0,
        hi: yr.1,
    };
    let counts = legend_corner_counts(series, xm, ym, extent);
    if counts.contains(&0) || extent.1 > 0.6 {
        return yr;
    }
    let top = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|&&(x, y)| xm.valid(x) && xm.inside(x) && y.is_finite())
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    if !top.is_finite() || top <= yr.0 {
        return yr;
    }
    // The data's top at 97% of the height the box leaves free.
    let hi = yr.0 + (top - yr.0) / (0.97 * (1.0 - extent.1));
    (yr.0, yr.1.max(hi))
}

/// A 2D chart with a legend; colours picked from a fixed, colour-blind-friendly
/// palette (Okabe–Ito) by series index; past the palette, markers are hollow.
///
/// The figure is about 900×600 px. Non-finite points, and non-positive values on a
/// log axis, are skipped (a line is broken where a point is skipped); lines are
/// clipped to the axis ranges. Returns an error when `series` is empty, when no
/// series has a plottable point, or when a given axis range is invalid (not finite,
/// or not positive on a log axis).
pub fn line_chart(
    path: &Path,
    title: &str,
    x: &Axis,
    y: &Axis,
    series: &[Series],
) -> anyhow::Result<()> {
    if series.is_empty() {
        bail!("line chart {}: no series to plot", path.display());
    }
    let (xr, yr) = line_ranges(&format!("line chart {}", path.display()), x, y, series)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, LINE_CHART_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let colours: Vec<usize> = (0..series.len()).collect();
        draw_lines(&root, title, x, y, series, (xr, yr), &colours, true)?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, &svg)
}

/// Width of the frame beside a [`line_chart_with_frame`], px.
const FRAME_INSET_WIDTH: u32 = 460;

/// [`line_chart`] with the frame of `frame` beside it, on the right: the particles as
/// circles of their size, the wall as a black line and the measured point as a red cross
/// on a white-filled circle, axes in metres at one scale.
pub fn line_chart_with_frame(
    path: &Path,
    title: &str,
    x: &Axis,
    y: &Axis,
    series: &[Series],
    frame: &FrameInset,
) -> anyhow::Result<()> {
    if series.is_empty() {
        bail!("line chart {}: no series to plot", path.display());
    }
    let finite =
        frame.half_width.is_finite() && frame.point.0.is_finite() && frame.point.1.is_finite();
    if !(finite && frame.half_width > 0.0) {
        bail!(
            "line chart {}: the frame needs a finite point and a positive window, got {:?} and {}",
            path.display(),
            frame.point,
            frame.half_width
        );
    }
    let (xr, yr) = line_ranges(&format!("line chart {}", path.display()), x, y, series)?;
    let mut svg = String::new();
    {
        let size = (LINE_CHART_SIZE.0 + FRAME_INSET_WIDTH, LINE_CHART_SIZE.1);
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (left, right) = root.split_horizontally(LINE_CHART_SIZE.0);
        let colours: Vec<usize> = (0..series.len()).collect();
        draw_lines(&left, title, x, y, series, (xr, yr), &colours, true)?;
        draw_frame(&right, frame)?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, &svg)
}

/// A chart in metres on `area` for a particle panel, its grid drawn: the ticks (`labels`
/// on each axis, labelled to their steps) and the `x [m]` / `y [m]` descriptions.
#[allow(clippy::type_complexity)]
fn metre_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    (xr, yr): (Range<f64>, Range<f64>),
    labels: usize,
    (x_step, y_step): (f64, f64),
) -> anyhow::Result<ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    let mut chart = ChartBuilder::on(area)
        .margin(PANEL_MARGIN)
        .x_label_area_size(PANEL_X_LABEL_AREA)
        .y_label_area_size(PANEL_Y_LABEL_AREA)
        .build_cartesian_2d(xr, yr)
        .map_err(pe)?;
    let xfmt = move |v: &f64| tick_label(*v, Some(x_step));
    let yfmt = move |v: &f64| tick_label(*v, Some(y_step));
    chart
        .configure_mesh()
        .bold_line_style(GRID_BOLD)
        .light_line_style(GRID_LIGHT)
        .axis_style(BLACK)
        .x_labels(labels)
        .y_labels(labels)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .label_style(font(TICK_PX))
        .axis_desc_style(font(AXIS_DESC_PX))
        .x_desc("x [m]")
        .y_desc("y [m]")
        .draw()
        .map_err(pe)?;
    Ok(chart)
}

/// Draws a [`FrameInset`] on `area`, a square plot box under its caption.
fn draw_frame(area: &DrawingArea<SVGBackend<'_>, Shift>, f: &FrameInset) -> anyhow::Result<()> {
    let (aw, ah) = area.dim_in_pixel();
    // A square plot box as wide as the area allows, centred vertically under its caption.
    let side = aw
        .saturating_sub(PANEL_Y_LABEL_AREA + 3 * PANEL_MARGIN)
        .max(50);
    let chart_h = side + PANEL_X_LABEL_AREA + 2 * PANEL_MARGIN;
    let top = ah.saturating_sub(chart_h + PANEL_CAPTION_H) / 2;
    let inner = area.clone().shrink(
        (0, top + PANEL_CAPTION_H),
        (side + PANEL_Y_LABEL_AREA + 2 * PANEL_MARGIN, chart_h),
    );
    let (px0, py0) = f.point;
    let w = f.half_width;
    let (xr, yr) = ((px0 - w)..(px0 + w), (py0 - w)..(py0 + w));
    let step = 2.0 * w / 4.0;
    let mut chart = metre_chart(&inner, (xr, yr), 4, (step, step))?;
    let (pxr, _) = chart.plotting_area().get_pixel_range();
    let scale = (pxr.end - pxr.start) as f64 / (2.0 * w);
    let r = ((0.5 * f.particle_size * scale).round() as i32).max(1);
    let inside = |&(x, y): &(f64, f64)| (x - px0).abs() <= w && (y - py0).abs() <= w;
    chart
        .draw_series(
            f.particles
                .iter()
                .filter(|p| inside(p))
                .map(|&p| Circle::new(p, r, palette(0).mix(0.8).filled())),
        )
        .map_err(pe)?;
    // Each wall segment clipped to the window (plotters would pin a point outside it to
    // the edge, and tilt the line).
    let window = ((px0 - w, px0 + w), (py0 - w, py0 + w));
    chart
        .draw_series(f.wall.windows(2).filter_map(|seg| {
            let (a, b, _, _) = clip_segment(seg[0], seg[1], window.0, window.1)?;
            Some(PathElement::new(vec![a, b], BLACK.stroke_width(2)))
        }))
        .map_err(pe)?;
    let mark = r.max(6);
    chart
        .draw_series(std::iter::once(
            EmptyElement::at(f.point)
                + Circle::new((0, 0), mark, WHITE.filled())
                + Circle::new((0, 0), mark, RED.stroke_width(2))
                + Cross::new((0, 0), mark - 2, RED.stroke_width(2)),
        ))
        .map_err(pe)?;
    if !f.title.is_empty() {
        let style = font(LEGEND_PX).pos(Pos::new(HPos::Center, VPos::Center));
        let (ppx, _) = chart.plotting_area().get_pixel_range();
        let (bx, _) = area.get_base_pixel();
        let cx = (ppx.start + ppx.end) / 2 - bx;
        area.draw_text(&f.title, &style, (cx, (top + PANEL_CAPTION_H / 2) as i32))
            .map_err(pe)?;
    }
    Ok(())
}

/// The ranges of a line chart: the axes' own, or the data's (padded).
fn line_ranges(
    what: &str,
    x: &Axis,
    y: &Axis,
    series: &[Series],
) -> anyhow::Result<((f64, f64), (f64, f64))> {
    let valid = |px: f64, py: f64| {
        px.is_finite() && py.is_finite() && (!x.log || px > 0.0) && (!y.log || py > 0.0)
    };
    let pts = || {
        series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|&(px, py)| valid(px, py))
    };
    if pts().next().is_none() {
        bail!(
            "{what}: none of the {} series has a finite point{}",
            series.len(),
            if x.log || y.log {
                " (positive on log axes)"
            } else {
                ""
            }
        );
    }
    let xr = match x.range {
        Some(r) => checked_range("x axis", r, x.log)?,
        None => {
            let (lo, hi) = extents(pts().map(|p| p.0)).expect("non-empty");
            auto_range(lo, hi, x.log)
        }
    };
    let yr = match y.range {
        Some(r) => checked_range("y axis", r, y.log)?,
        None => {
            let (lo, hi) = extents(pts().map(|p| p.1)).expect("non-empty");
            auto_range(lo, hi, y.log)
        }
    };
    Ok((xr, yr))
}

/// Draws one chart on `area`.
/// Draws one chart: series `i` in colour `colours[i]` (an index into the palette), with
/// its own legend if `legend`.
#[allow(clippy::too_many_arguments)]
fn draw_lines(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    title: &str,
    x: &Axis,
    y: &Axis,
    series: &[Series],
    (xr, yr): ((f64, f64), (f64, f64)),
    colours: &[usize],
    legend: bool,
) -> anyhow::Result<()> {
    let xm = AxisMap {
        log: x.log,
        lo: xr.0,
        hi: xr.1,
    };
    // The plot area inside the chart's margins, label areas and caption (`LineCtx::draw`).
    let (w, h) = area.dim_in_pixel();
    let caption = if title.is_empty() {
        0.0
    } else {
        1.6 * TITLE_PX
    };
    let plot_px = (f64::from(w) - 136.0, f64::from(h) - 92.0 - caption);
    let extent = legend_extent(series, plot_px);
    let yr = if legend && y.range.is_none() && !y.log {
        with_legend_room(series, xm, yr, extent)
    } else {
        yr
    };
    let ym = AxisMap {
        log: y.log,
        lo: yr.0,
        hi: yr.1,
    };
    let ctx = LineCtx {
        root: area,
        title,
        x,
        y,
        series,
        colours,
        legend,
        legend_extent: extent,
        xm,
        ym,
    };
    let xs = xr.0..xr.1;
    let ys = yr.0..yr.1;
    match (x.log, y.log) {
        (false, false) => ctx.draw(xs, ys),
        (true, false) => ctx.draw(xs.log_scale(), ys),
        (false, true) => ctx.draw(xs, ys.log_scale()),
        (true, true) => ctx.draw(xs.log_scale(), ys.log_scale()),
    }
}

/// One panel of a [`line_grid`].
#[derive(Debug, Clone, PartialEq)]
pub struct LinePanel {
    /// Caption.
    pub title: String,
    /// X axis.
    pub x: Axis,
    /// Y axis.
    pub y: Axis,
    /// Curves.
    pub series: Vec<Series>,
}

/// Line charts on a grid, `columns` wide, each panel about 760x430 px, under one title.
/// A panel with nothing to plot is an error naming it, as in [`line_chart`].
///
/// With `shared_legend`, the panels draw no legends of their own: one legend, a line per
/// label in the order first seen, fills the cell after the last panel, and each label
/// keeps one colour in every panel (for grids whose panels show the same variants).
pub fn line_grid(
    path: &Path,
    title: &str,
    columns: usize,
    panels: &[LinePanel],
    shared_legend: bool,
) -> anyhow::Result<()> {
    if panels.is_empty() || columns == 0 {
        bail!("line grid {}: no panels to plot", path.display());
    }
    let mut ranges = Vec::new();
    for p in panels {
        if p.series.is_empty() {
            bail!(
                "line grid {}: panel {:?} has no series",
                path.display(),
                p.title
            );
        }
        ranges.push(line_ranges(
            &format!("line grid {}, panel {:?}", path.display(), p.title),
            &p.x,
            &p.y,
            &p.series,
        )?);
    }
    // Palette entries: by series index, or by label across the panels.
    let mut labelled: Vec<&Series> = Vec::new();
    let mut colours: Vec<Vec<usize>> = Vec::new();
    for p in panels {
        let mut c = Vec::new();
        for (i, s) in p.series.iter().enumerate() {
            if !shared_legend {
                c.push(i);
            } else if let Some(k) = labelled.iter().position(|l| l.label == s.label) {
                c.push(k);
            } else {
                labelled.push(s);
                c.push(labelled.len() - 1);
            }
        }
        colours.push(c);
    }
    let cells = panels.len() + usize::from(shared_legend);
    let rows = cells.div_ceil(columns);
    let title_h = if title.is_empty() { 0 } else { FIGURE_TITLE_H };
    let size = (
        GRID_PANEL_SIZE.0 * columns as u32,
        GRID_PANEL_SIZE.1 * rows as u32 + title_h,
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let body = if title.is_empty() {
            root.clone()
        } else {
            root.titled(title, font(TITLE_PX)).map_err(pe)?
        };
        let areas = body.split_evenly((rows, columns));
        for (((p, area), r), c) in panels.iter().zip(&areas).zip(ranges).zip(&colours) {
            draw_lines(area, &p.title, &p.x, &p.y, &p.series, r, c, !shared_legend)?;
        }
        if shared_legend {
            draw_legend(&areas[panels.len()], &labelled)?;
        }
        root.present().map_err(pe)?;
    }
    write_atomic(path, &svg)
}

struct LineCtx<'a, 'b> {
    root: &'a DrawingArea<SVGBackend<'b>, Shift>,
    title: &'a str,
    x: &'a Axis,
    y: &'a Axis,
    series: &'a [Series],
    colours: &'a [usize],
    legend: bool,
    /// The legend box's shares of the plot's width and height ([`legend_extent`]).
    legend_extent: (f64, f64),
    xm: AxisMap,
    ym: AxisMap,
}

impl LineCtx<'_, '_> {
    fn draw<XR, YR>(&self, xr: XR, yr: YR) -> anyhow::Result<()>
    where
        XR: AsRangedCoord<Value = f64>,
        YR: AsRangedCoord<Value = f64>,
        XR::CoordDescType: ValueFormatter<f64>,
        YR::CoordDescType: ValueFormatter<f64>,
    {
        let mut builder = ChartBuilder::on(self.root);
        builder
            .margin(16)
            .margin_right(30)
            .x_label_area_size(60)
            .y_label_area_size(90);
        if !self.title.is_empty() {
            builder.caption(self.title, font(TITLE_PX));
        }
        let mut chart = builder.build_cartesian_2d(xr, yr).map_err(pe)?;

        let xm = self.xm;
        let ym = self.ym;
        // plotters' log axis can yield a decade twice (once with rounding noise):
        // label only the first of two nearly equal consecutive values.
        let (x_prev, y_prev) = (Cell::new(f64::NAN), Cell::new(f64::NAN));
        let xfmt = move |v: &f64| dedup_tick(&x_prev, *v, xm.tick(*v));
        let yfmt = move |v: &f64| dedup_tick(&y_prev, *v, ym.tick(*v));
        let mut mesh = chart.configure_mesh();
        mesh.bold_line_style(GRID_BOLD)
            .light_line_style(GRID_LIGHT)
            .axis_style(BLACK)
            .x_labels(10)
            .y_labels(10)
            .x_label_formatter(&xfmt)
            .y_label_formatter(&yfmt)
            .label_style(font(TICK_PX))
            .axis_desc_style(font(AXIS_DESC_PX));
        if !self.x.label.is_empty() {
            mesh.x_desc(self.x.label.as_str());
        }
        if !self.y.label.is_empty() {
            mesh.y_desc(self.y.label.as_str());
        }
        mesh.draw().map_err(pe)?;

        let mut any_label = false;
        for (s, &i) in self.series.iter().zip(self.colours) {
            let (line, dot) = series_style(i);
            let draws_line = matches!(
                s.style,
                SeriesStyle::Line | SeriesStyle::DashedLine | SeriesStyle::LineAndPoints
            );
            let draws_points = matches!(s.style, SeriesStyle::Points | SeriesStyle::LineAndPoints);
            if draws_line {
                for run in clipped_runs(&s.points, self.xm, self.ym) {
                    if s.style == SeriesStyle::DashedLine {
                        chart
                            .draw_series(DashedLineSeries::new(run, 10, 6, line))
                            .map_err(pe)?;
                    } else {
                        chart.draw_series(LineSeries::new(run, line)).map_err(pe)?;
                    }
                }
            }
            if draws_points {
                let (xm, ym) = (self.xm, self.ym);
                let pts = s
                    .points
                    .iter()
                    .copied()
                    .filter(move |&(px, py)| {
                        xm.valid(px) && ym.valid(py) && xm.inside(px) && ym.inside(py)
                    })
                    .map(|p| Circle::new(p, 4, dot));
                chart.draw_series(pts).map_err(pe)?;
            }
            if s.label.is_empty() || !self.legend {
                continue;
            }
            any_label = true;
            legend_entry(&mut chart, s, i)?;
        }
        if any_label {
            legend_box(
                &mut chart,
                legend_corner(self.series, self.xm, self.ym, self.legend_extent),
            )?;
        }
        Ok(())
    }
}

/// A legend alone in a grid cell: entry `i` in palette entry `i`.
fn draw_legend(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    entries: &[&Series],
) -> anyhow::Result<()> {
    let mut chart = ChartBuilder::on(area)
        .margin(30)
        .build_cartesian_2d(0.0..1.0f64, 0.0..1.0f64)
        .map_err(pe)?;
    let mut any = false;
    for (i, s) in entries.iter().enumerate() {
        if !s.label.is_empty() {
            legend_entry(&mut chart, s, i)?;
            any = true;
        }
    }
    if any {
        legend_box(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    Ok(())
}

/// Draws a chart's legend entries in the figures' legend box at `position`.
fn legend_box<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .margin(12)
        .legend_area_size(40)
        .label_font(font(LEGEND_PX))
        .background_style(WHITE)
        .border_style(RGBColor(120, 120, 120))
        .draw()
        .map_err(pe)
}

/// The line and marker styles of palette entry `i`: past the palette's length the
/// colours repeat, and hollow markers tell them apart.
fn series_style(i: usize) -> (ShapeStyle, ShapeStyle) {
    let color = palette(i);
    let dot = if i < PALETTE.len() {
        color.filled()
    } else {
        color.stroke_width(2)
    };
    (color.stroke_width(2), dot)
}

/// Adds `s`'s legend entry, in palette entry `i`, to a chart (an empty series carries it).
fn legend_entry<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    s: &Series,
    i: usize,
) -> anyhow::Result<()>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let (line, dot) = series_style(i);
    let anno = chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
        .map_err(pe)?;
    anno.label(s.label.as_str());
    {
        match s.style {
            SeriesStyle::Line => {
                anno.legend(move |(lx, ly)| PathElement::new(vec![(lx, ly), (lx + 28, ly)], line));
            }
            SeriesStyle::DashedLine => {
                anno.legend(move |(lx, ly)| {
                    DashedPathElement::new(vec![(lx, ly), (lx + 28, ly)], 8, 5, line)
                });
            }
            SeriesStyle::Points => {
                anno.legend(move |(lx, ly)| Circle::new((lx + 14, ly), 4, dot));
            }
            SeriesStyle::LineAndPoints => {
                anno.legend(move |(lx, ly)| {
                    EmptyElement::at((lx, ly))
                        + PathElement::new(vec![(0, 0), (28, 0)], line)
                        + Circle::new((14, 0), 4, dot)
                });
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Field panels
// ---------------------------------------------------------------------------

/// Largest plotting box of one panel, in pixels (the common scale is chosen so
/// that every panel fits in it).
const PANEL_MAX_W: f64 = 520.0;
const PANEL_MAX_H: f64 = 460.0;
/// Total plotting width that several panels share before their boxes shrink.
const PANELS_TOTAL_W: f64 = 1800.0;
/// Smallest plotting box side, in pixels (thin data sets get extra empty range).
const PANEL_MIN_SIDE: f64 = 140.0;
/// Extent ratio limit: a panel is never thinner than 1:6.
const PANEL_MAX_ASPECT: f64 = 6.0;

const PANEL_MARGIN: u32 = 12;
const PANEL_X_LABEL_AREA: u32 = 58;
const PANEL_Y_LABEL_AREA: u32 = 82;
/// Estimated height reserved by a panel caption.
const PANEL_CAPTION_H: u32 = 30;
/// Height reserved by the figure title.
const FIGURE_TITLE_H: u32 = 44;
const COLORBAR_W: u32 = 150;
const COLORBAR_BAR_W: u32 = 28;

/// Data box of one panel: centre and extents (metres).
#[derive(Clone, Copy, Debug)]
struct DataBox {
    cx: f64,
    cy: f64,
    w: f64,
    h: f64,
}

fn panel_points(p: &FieldPanel) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
    p.x.iter()
        .zip(&p.y)
        .zip(&p.value)
        .map(|((&x, &y), &v)| (x, y, v))
        .filter(|(x, y, v)| x.is_finite() && y.is_finite() && v.is_finite())
}

fn data_box(pts: impl Iterator<Item = (f64, f64)>, marker: f64) -> Option<DataBox> {
    data_box_within(pts, marker, PANEL_MAX_ASPECT)
}

/// [`data_box`] never thinner than `1 : max_aspect`.
fn data_box_within(
    pts: impl Iterator<Item = (f64, f64)>,
    marker: f64,
    max_aspect: f64,
) -> Option<DataBox> {
    let (x0, x1, y0, y1) = pts.fold(
        None,
        |acc: Option<(f64, f64, f64, f64)>, (x, y)| match acc {
            None => Some((x, x, y, y)),
            Some((a, b, c, d)) => Some((a.min(x), b.max(x), c.min(y), d.max(y))),
        },
    )?;
    let mut w = x1 - x0;
    let mut h = y1 - y0;
    // Degenerate extents: fall back on the other extent, the marker, or 1 m.
    let big = w.max(h);
    let fallback = if big > 0.0 {
        big / max_aspect
    } else if marker > 0.0 {
        marker * 10.0
    } else {
        let s = x0.abs().max(y0.abs());
        if s > 0.0 {
            s * 0.2
        } else {
            1.0
        }
    };
    w = w.max(fallback).max(h / max_aspect);
    h = h.max(fallback).max(w / max_aspect);
    // 5 % padding on each side (of the shorter extent for long thin boxes) plus room
    // for half a marker.
    let pad = 0.05 * w.max(h).min(PANEL_MAX_ASPECT * w.min(h));
    Some(DataBox {
        cx: 0.5 * (x0 + x1),
        cy: 0.5 * (y0 + y1),
        w: w + 2.0 * pad + marker,
        h: h + 2.0 * pad + marker,
    })
}

/// Several particle panels side by side (equal aspect ratio: one metre in x is as
/// long as one metre in y; the panel size follows the data extents), sharing one
/// colour scale given by `range` (or the min/max over all panels when None), with a
/// vertical colour bar labelled `value_label` at the right. `marker_size_m` is the
/// marker size in data units (metres), converted to pixels from the panel scale (at
/// least 1 px).
///
/// All panels use one common metres-to-pixels scale, so the figure width grows with
/// the number of panels and with their x extents. The colour map is viridis; values
/// outside `range` take the end colours. Particles whose x, y or value is not finite
/// are skipped. Returns an error when `panels` is empty, when a panel's `x`, `y` and
/// `value` differ in length, when no panel has a finite particle, when `range` is not
/// finite, or when `marker_size_m` is negative or not finite.
pub fn field_panels(
    path: &Path,
    title: &str,
    value_label: &str,
    range: Option<(f64, f64)>,
    marker_size_m: f64,
    panels: &[FieldPanel],
) -> anyhow::Result<()> {
    field_figure(
        path,
        title,
        value_label,
        range,
        marker_size_m,
        panels,
        false,
    )
}

/// [`field_panels`] one panel per row, every panel on one scale spanning
/// `STACKED_PLOT_W` pixels for the widest (for long thin scenes: a flume).
pub fn field_panels_stacked(
    path: &Path,
    title: &str,
    value_label: &str,
    range: Option<(f64, f64)>,
    marker_size_m: f64,
    panels: &[FieldPanel],
) -> anyhow::Result<()> {
    field_figure(path, title, value_label, range, marker_size_m, panels, true)
}

fn field_figure(
    path: &Path,
    title: &str,
    value_label: &str,
    range: Option<(f64, f64)>,
    marker_size_m: f64,
    panels: &[FieldPanel],
    stacked: bool,
) -> anyhow::Result<()> {
    if panels.is_empty() {
        bail!("field figure {}: no panels to plot", path.display());
    }
    if !marker_size_m.is_finite() || marker_size_m < 0.0 {
        bail!(
            "field figure {}: marker size {marker_size_m} m is not a non-negative number",
            path.display()
        );
    }
    for (i, p) in panels.iter().enumerate() {
        if p.x.len() != p.y.len() || p.x.len() != p.value.len() {
            bail!(
                "field figure {}: panel {i} ({:?}) has {} x, {} y and {} values",
                path.display(),
                p.title,
                p.x.len(),
                p.y.len(),
                p.value.len()
            );
        }
    }
    let all_points = || panels.iter().flat_map(panel_points);
    if all_points().next().is_none() {
        bail!(
            "field figure {}: no panel has a particle with finite x, y and value",
            path.display()
        );
    }
    let (vmin, vmax) = match range {
        Some(r) => checked_range("colour", r, false)?,
        None => {
            let (lo, hi) = extents(all_points().map(|p| p.2)).expect("non-empty");
            widen_linear(lo, hi)
        }
    };
    // A panel without particles shows the extents of all panels together.
    let union = data_box(all_points().map(|p| (p.0, p.1)), marker_size_m).expect("non-empty");
    let boxes: Vec<DataBox> = panels
        .iter()
        .map(|p| data_box(panel_points(p).map(|q| (q.0, q.1)), marker_size_m).unwrap_or(union))
        .collect();

    if stacked {
        // Stacked panels may be long and thin (a flume): up to 1:20.
        let union = data_box_within(all_points().map(|p| (p.0, p.1)), marker_size_m, 20.0)
            .expect("non-empty");
        let boxes: Vec<DataBox> = panels
            .iter()
            .map(|p| {
                data_box_within(panel_points(p).map(|q| (q.0, q.1)), marker_size_m, 20.0)
                    .unwrap_or(union)
            })
            .collect();
        return stacked_layout(
            path,
            title,
            value_label,
            (vmin, vmax),
            marker_size_m,
            panels,
            &boxes,
        );
    }
    // Many panels get smaller boxes, so that the figure stays a sensible width.
    let shrink = (PANELS_TOTAL_W / panels.len() as f64 / PANEL_MAX_W).clamp(0.55, 1.0);
    let (max_w, max_h) = (PANEL_MAX_W * shrink, PANEL_MAX_H * shrink);
    // Common scale (px per metre) so that every panel fits its largest box.
    let scale = boxes
        .iter()
        .map(|b| (max_w / b.w).min(max_h / b.h))
        .fold(f64::INFINITY, f64::min);
    let plot_ws: Vec<u32> = boxes
        .iter()
        .map(|b| (b.w * scale).clamp(PANEL_MIN_SIDE, max_w).round() as u32)
        .collect();
    let plot_h = boxes
        .iter()
        .map(|b| (b.h * scale).clamp(PANEL_MIN_SIDE, max_h))
        .fold(0.0, f64::max)
        .round() as u32;

    // A panel is at least as wide as its caption (a tall, narrow tank would cut it); the
    // wider panel shows more x around the data, at the same scale.
    let panel_ws: Vec<u32> = plot_ws
        .iter()
        .zip(panels)
        .map(|(w, p)| (w + PANEL_Y_LABEL_AREA + 2 * PANEL_MARGIN).max(caption_width(&p.title)))
        .collect();
    let row_h = plot_h + PANEL_X_LABEL_AREA + 2 * PANEL_MARGIN + PANEL_CAPTION_H;
    let title_h = if title.is_empty() { 0 } else { FIGURE_TITLE_H };
    let width = panel_ws.iter().sum::<u32>() + COLORBAR_W + PANEL_MARGIN;
    let height = row_h + title_h;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let row = if title.is_empty() {
            root.clone()
        } else {
            root.titled(title, font(TITLE_PX)).map_err(pe)?
        };
        let mut rest = row.clone();
        let mut plot_y_px: Option<Range<i32>> = None;
        for ((panel, b), pw) in panels.iter().zip(&boxes).zip(&panel_ws) {
            let (area, right) = rest.split_horizontally(*pw);
            rest = right;
            let y_px = draw_panel(&area, panel, *b, marker_size_m, (vmin, vmax))?;
            plot_y_px.get_or_insert(y_px);
        }
        let y_px = plot_y_px.expect("at least one panel");
        draw_colorbar(&rest, value_label, (vmin, vmax), y_px)?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, &svg)
}

/// Width that a panel caption needs, pixels: DejaVu Sans (the PNG's font, and most
/// viewers' sans-serif) averages about 0.55 em a character, plus the panel's margins.
fn caption_width(caption: &str) -> u32 {
    (caption.chars().count() as f64 * 0.55 * CAPTION_PX).ceil() as u32 + 2 * PANEL_MARGIN
}

/// Plot width of the widest stacked panel, pixels.
const STACKED_PLOT_W: f64 = 1500.0;

fn stacked_layout(
    path: &Path,
    title: &str,
    value_label: &str,
    vrange: (f64, f64),
    marker_size_m: f64,
    panels: &[FieldPanel],
    boxes: &[DataBox],
) -> anyhow::Result<()> {
    let scale = boxes
        .iter()
        .map(|b| STACKED_PLOT_W / b.w)
        .fold(f64::INFINITY, f64::min);
    let extra_w = PANEL_Y_LABEL_AREA + 2 * PANEL_MARGIN;
    let extra_h = PANEL_X_LABEL_AREA + 2 * PANEL_MARGIN + PANEL_CAPTION_H;
    let row_hs: Vec<u32> = boxes
        .iter()
        .map(|b| (b.h * scale).max(PANEL_MIN_SIDE).round() as u32 + extra_h)
        .collect();
    let panel_w = STACKED_PLOT_W.round() as u32 + extra_w;
    let title_h = if title.is_empty() { 0 } else { FIGURE_TITLE_H };
    let width = panel_w + COLORBAR_W + PANEL_MARGIN;
    let height = row_hs.iter().sum::<u32>() + title_h;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let body = if title.is_empty() {
            root.clone()
        } else {
            root.titled(title, font(TITLE_PX)).map_err(pe)?
        };
        let (column, bar) = body.split_horizontally(panel_w);
        let mut rest = column;
        let mut y_px: Option<Range<i32>> = None;
        for ((panel, b), h) in panels.iter().zip(boxes).zip(&row_hs) {
            let (area, below) = rest.split_vertically(*h);
            rest = below;
            let py = draw_panel(&area, panel, *b, marker_size_m, vrange)?;
            y_px = Some(match y_px {
                None => py,
                Some(r) => r.start.min(py.start)..r.end.max(py.end),
            });
        }
        draw_colorbar(&bar, value_label, vrange, y_px.expect("at least one panel"))?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, &svg)
}

fn viridis(v: f64, (lo, hi): (f64, f64)) -> RGBColor {
    ViridisRGB::get_color_normalized(v.clamp(lo, hi), lo, hi)
}

/// Draws one particle panel; returns the plot box's vertical pixel range.
fn draw_panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    panel: &FieldPanel,
    b: DataBox,
    marker_m: f64,
    vrange: (f64, f64),
) -> anyhow::Result<Range<i32>> {
    let inner = area.margin(PANEL_CAPTION_H, 0, 0, 0);
    // Fit the data box exactly to the pixel box so that x and y share one scale.
    let (aw, ah) = inner.dim_in_pixel();
    let pw = (aw as f64 - (PANEL_Y_LABEL_AREA + 2 * PANEL_MARGIN) as f64).max(1.0);
    let ph = (ah as f64 - (PANEL_X_LABEL_AREA + 2 * PANEL_MARGIN) as f64).max(1.0);
    let s = (pw / b.w).min(ph / b.h);
    let (w, h) = (pw / s, ph / s);
    let xr = (b.cx - 0.5 * w)..(b.cx + 0.5 * w);
    let yr = (b.cy - 0.5 * h)..(b.cy + 0.5 * h);

    let mut chart = metre_chart(&inner, (xr, yr), 6, (w / 6.0, h / 6.0))?;

    // Rounded up: particles a spacing apart, at whole-pixel places, leave no white seams.
    let m = ((marker_m * s).ceil() as i32).max(1);
    let half = m / 2;
    let (x_lo, x_hi, y_lo, y_hi) = (
        b.cx - 0.5 * w,
        b.cx + 0.5 * w,
        b.cy - 0.5 * h,
        b.cy + 0.5 * h,
    );
    let markers = panel_points(panel)
        .filter(|&(x, y, _)| x >= x_lo && x <= x_hi && y >= y_lo && y <= y_hi)
        .map(|(x, y, v)| {
            EmptyElement::at((x, y))
                + Rectangle::new(
                    [(-half, -half), (m - half, m - half)],
                    viridis(v, vrange).filled(),
                )
        });
    chart.draw_series(markers).map_err(pe)?;
    // Redraw the frame over the markers, and centre the caption over the plot box.
    let (px, py) = chart.plotting_area().get_pixel_range();
    let (bx, by) = area.get_base_pixel();
    area.draw(&Rectangle::new(
        [(px.start - bx, py.start - by), (px.end - bx, py.end - by)],
        BLACK.stroke_width(1),
    ))
    .map_err(pe)?;
    if !panel.title.is_empty() {
        let style = font(CAPTION_PX).pos(Pos::new(HPos::Center, VPos::Center));
        let cx = (px.start + px.end) / 2 - bx;
        area.draw_text(
            &panel.title,
            &style,
            (cx, (PANEL_CAPTION_H / 2 + PANEL_MARGIN / 2) as i32),
        )
        .map_err(pe)?;
    }
    Ok(py)
}

/// Draws the vertical colour bar, its plot box spanning the pixel rows `y_px`.
fn draw_colorbar(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    value_label: &str,
    (lo, hi): (f64, f64),
    y_px: Range<i32>,
) -> anyhow::Result<()> {
    let base_y = area.get_base_pixel().1;
    let (_, ah) = area.dim_in_pixel();
    let top = (y_px.start - base_y).max(0) as u32;
    let bottom = (base_y + ah as i32 - y_px.end).max(0) as u32;
    let label_area = COLORBAR_W.saturating_sub(COLORBAR_BAR_W + 16);
    let mut chart = ChartBuilder::on(area)
        .margin_top(top)
        .margin_bottom(bottom)
        .margin_left(16)
        .margin_right(PANEL_MARGIN)
        .set_label_area_size(LabelAreaPosition::Right, label_area)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(pe)?;
    // Keep the bar COLORBAR_BAR_W wide whatever the area width.
    let step = (hi - lo) / 8.0;
    let fmt = move |v: &f64| tick_label(*v, Some(step));
    let mut mesh = chart.configure_mesh();
    // Naive text metrics underestimate widths: keep right-aligned labels off the bar.
    mesh.set_tick_mark_size(LabelAreaPosition::Right, 8)
        .disable_mesh()
        .disable_x_axis()
        .axis_style(BLACK)
        .y_labels(8)
        .y_label_formatter(&fmt)
        .label_style(font(TICK_PX))
        .axis_desc_style(font(AXIS_DESC_PX));
    if !value_label.is_empty() {
        mesh.y_desc(value_label);
    }
    mesh.draw().map_err(pe)?;
    const STEPS: usize = 256;
    let cells = (0..STEPS).map(|i| {
        let a = lo + (hi - lo) * i as f64 / STEPS as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / STEPS as f64;
        let c = viridis(0.5 * (a + b), (lo, hi));
        Rectangle::new([(0.0, a), (1.0, b)], c.filled())
    });
    chart.draw_series(cells).map_err(pe)?;
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(0.0, lo), (1.0, hi)],
            BLACK.stroke_width(1),
        )))
        .map_err(pe)?;
    Ok(())
}

// ---------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn temp_dir(name: &str) -> PathBuf {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        std::env::temp_dir().join(format!(
            "plot-test-{}-{}-{}-{}",
            std::process::id(),
            nanos,
            n,
            name
        ))
    }

    fn check_svg(path: &Path) {
        let text = std::fs::read_to_string(path).expect("figure written");
        assert!(!text.is_empty(), "{} is empty", path.display());
        assert!(text.contains("<svg"), "{} is not SVG", path.display());
        assert!(
            !path.with_extension("svg.tmp").exists(),
            "temporary file left behind"
        );
    }

    fn axis(label: &str, log: bool) -> Axis {
        Axis {
            label: label.into(),
            log,
            range: None,
        }
    }

    fn sample_series() -> Vec<Series> {
        let xs: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        vec![
            Series {
                label: "sin".into(),
                points: xs.iter().map(|&x| (x, x.sin())).collect(),
                style: SeriesStyle::Line,
            },
            Series {
                label: "cos (dashed)".into(),
                points: xs.iter().map(|&x| (x, x.cos())).collect(),
                style: SeriesStyle::DashedLine,
            },
            Series {
                label: "samples".into(),
                points: xs.iter().step_by(5).map(|&x| (x, 0.5 * x.sin())).collect(),
                style: SeriesStyle::Points,
            },
            Series {
                label: "with NaN".into(),
                points: xs
                    .iter()
                    .map(|&x| {
                        (
                            x,
                            if (2.0..2.5).contains(&x) {
                                f64::NAN
                            } else {
                                -0.5 + 0.1 * x
                            },
                        )
                    })
                    .collect(),
                style: SeriesStyle::LineAndPoints,
            },
        ]
    }

    fn sample_panels(n: usize) -> Vec<FieldPanel> {
        (0..n)
            .map(|k| {
                let (mut x, mut y, mut value) = (vec![], vec![], vec![]);
                let width = 0.5 + 0.25 * k as f64;
                let nx = 25 + 12 * k;
                for i in 0..nx {
                    for j in 0..20 {
                        let px = width * (i as f64 + 0.5) / nx as f64;
                        let py = 0.5 * (j as f64 + 0.5) / 20.0;
                        x.push(px);
                        y.push(py);
                        value.push(1000.0 * 9.81 * (0.5 - py));
                    }
                }
                x.push(f64::NAN);
                y.push(0.1);
                value.push(1.0);
                FieldPanel {
                    title: format!("t = {:.2} s", 0.25 * k as f64),
                    x,
                    y,
                    value,
                }
            })
            .collect()
    }

    #[test]
    fn line_chart_writes_svg() {
        let dir = temp_dir("line");
        let path = dir.join("nested").join("line.svg");
        line_chart(
            &path,
            "Sample chart",
            &axis("time [s]", false),
            &axis("value [-]", false),
            &sample_series(),
        )
        .unwrap();
        check_svg(&path);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("Sample chart")
                && text.contains("time [s]")
                && text.contains("cos (dashed)")
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_frame_beside_a_chart_draws_its_particles_wall_and_point() {
        let dir = temp_dir("frame");
        let path = dir.join("frame.svg");
        let frame = FrameInset {
            title: "at the maximum, t = 1.00 s".into(),
            // Three particles inside the window, one outside it.
            particles: vec![(1.49, 0.15), (1.48, 0.14), (1.495, 0.16), (1.2, 0.1)],
            particle_size: 0.01,
            wall: vec![(1.5, 0.3), (1.5, 0.0)],
            point: (1.5, 0.165),
            half_width: 0.05,
        };
        let x = axis("H/h", false);
        let y = axis("R/h", false);
        line_chart_with_frame(&path, "Run-up", &x, &y, &sample_series(), &frame).unwrap();
        check_svg(&path);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("at the maximum, t = 1.00 s") && text.contains("x [m]"));
        // The particles inside the window are drawn; the one outside is not.
        let circles = text.matches("<circle").count();
        let plain = dir.join("plain.svg");
        line_chart(&plain, "Run-up", &x, &y, &sample_series()).unwrap();
        let without = std::fs::read_to_string(&plain)
            .unwrap()
            .matches("<circle")
            .count();
        // Three particles and the point's two circles.
        assert_eq!(circles - without, 3 + 2);
        let bad = FrameInset {
            half_width: 0.0,
            ..frame
        };
        assert!(line_chart_with_frame(&path, "t", &x, &y, &sample_series(), &bad).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_shared_legend_names_each_label_once_and_keeps_its_colour() {
        let dir = temp_dir("grid");
        let point = |label: &str, x: f64| Series {
            label: label.into(),
            points: vec![(x, x * x)],
            style: SeriesStyle::Points,
        };
        let panel = |title: &str, series: Vec<Series>| LinePanel {
            title: title.into(),
            x: axis("wall time [s]", false),
            y: axis("error [%]", false),
            series,
        };
        // The second panel has a label the first lacks and the others in another order.
        let panels = [
            panel("first", vec![point("base", 1.0), point("minus a", 2.0)]),
            panel(
                "second",
                vec![
                    point("minus b", 3.0),
                    point("minus a", 4.0),
                    point("base", 5.0),
                ],
            ),
        ];
        let count = |text: &str, s: &str| text.matches(s).count();
        // plotters writes each text on a line of its own.
        let texts = |text: &str, s: &str| text.lines().filter(|l| l.trim() == s).count();
        let shared = dir.join("shared.svg");
        line_grid(&shared, "Grid", 2, &panels, true).unwrap();
        check_svg(&shared);
        let text = std::fs::read_to_string(&shared).unwrap();
        for label in ["base", "minus a", "minus b"] {
            assert_eq!(texts(&text, label), 1, "{label}");
        }
        // "base" is the first colour (blue) in both panels and the legend, though it is
        // the second panel's third series.
        assert_eq!(count(&text.to_uppercase(), "#0072B2"), 3);
        let own = dir.join("own.svg");
        line_grid(&own, "Grid", 2, &panels, false).unwrap();
        let text = std::fs::read_to_string(&own).unwrap();
        assert_eq!(texts(&text, "base"), 2);
        // Colours by series index there: blue is "base" in the first panel and "minus b"
        // in the second (a point and a legend entry each).
        assert_eq!(count(&text.to_uppercase(), "#0072B2"), 4);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn log_log_chart_skips_non_positive() {
        let dir = temp_dir("loglog");
        let path = dir.join("convergence.svg");
        let hs = [0.1, 0.05, 0.025, 0.0125, 0.00625];
        let series = vec![
            Series {
                label: "L2 error".into(),
                points: hs
                    .iter()
                    .map(|&h| (h, 3.0 * h * h))
                    .chain([(0.0, 1.0), (0.01, -1.0)])
                    .collect(),
                style: SeriesStyle::LineAndPoints,
            },
            Series {
                label: "O(h^2)".into(),
                points: hs.iter().map(|&h| (h, 2.0 * h * h)).collect(),
                style: SeriesStyle::DashedLine,
            },
        ];
        line_chart(
            &path,
            "Convergence",
            &axis("h [m]", true),
            &axis("error", true),
            &series,
        )
        .unwrap();
        check_svg(&path);
        // Mixed log/linear, with explicit ranges narrower than the data (clipped).
        let path2 = dir.join("semilog.svg");
        let x = Axis {
            label: "step".into(),
            log: false,
            range: Some((0.0, 40.0)),
        };
        let y = Axis {
            label: "residual".into(),
            log: true,
            range: Some((1e-8, 1.0)),
        };
        let series2 = vec![Series {
            label: "residual".into(),
            points: (0..60)
                .map(|i| (i as f64, 10f64.powf(-0.2 * i as f64)))
                .collect(),
            style: SeriesStyle::Line,
        }];
        line_chart(&path2, "Residual", &x, &y, &series2).unwrap();
        check_svg(&path2);
        let path3 = dir.join("logx.svg");
        line_chart(&path3, "", &axis("h", true), &axis("", false), &series).unwrap();
        check_svg(&path3);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn degenerate_ranges_still_plot() {
        let dir = temp_dir("degenerate");
        let single = vec![Series {
            label: "one point".into(),
            points: vec![(1.0, 2.0)],
            style: SeriesStyle::Points,
        }];
        for (i, (lx, ly)) in [(false, false), (true, true)].into_iter().enumerate() {
            let path = dir.join(format!("single{i}.svg"));
            line_chart(&path, "single", &axis("x", lx), &axis("y", ly), &single).unwrap();
            check_svg(&path);
        }
        let flat = vec![Series {
            label: String::new(),
            points: (0..10).map(|i| (i as f64, 0.0)).collect(),
            style: SeriesStyle::Line,
        }];
        let path = dir.join("flat.svg");
        line_chart(&path, "flat", &axis("x", false), &axis("y", false), &flat).unwrap();
        check_svg(&path);
        let path = dir.join("equal-range.svg");
        let y = Axis {
            label: "y".into(),
            log: false,
            range: Some((3.0, 3.0)),
        };
        line_chart(&path, "flat", &axis("x", false), &y, &flat).unwrap();
        check_svg(&path);

        let p = FieldPanel {
            title: "one".into(),
            x: vec![0.0],
            y: vec![0.0],
            value: vec![5.0],
        };
        let path = dir.join("one-particle.svg");
        field_panels(&path, "one particle", "p [Pa]", None, 0.01, &[p]).unwrap();
        check_svg(&path);
        let line = FieldPanel {
            title: "row".into(),
            x: (0..50).map(|i| i as f64 * 0.02).collect(),
            y: vec![0.3; 50],
            value: (0..50).map(|i| i as f64).collect(),
        };
        let path = dir.join("row.svg");
        field_panels(&path, "", "", Some((10.0, 10.0)), 0.0, &[line]).unwrap();
        check_svg(&path);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn field_panels_write_svg() {
        let dir = temp_dir("field");
        let path = dir.join("field.svg");
        field_panels(
            &path,
            "Hydrostatic pressure",
            "pressure [Pa]",
            None,
            0.02,
            &sample_panels(3),
        )
        .unwrap();
        check_svg(&path);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("pressure [Pa]") && text.contains("t = 0.50 s"));
        let path1 = dir.join("field1.svg");
        field_panels(
            &path1,
            "One panel",
            "p [Pa]",
            Some((0.0, 3000.0)),
            0.02,
            &sample_panels(1),
        )
        .unwrap();
        check_svg(&path1);
        // Width grows with the number of panels.
        let w = |p: &Path| {
            let t = std::fs::read_to_string(p).unwrap();
            let i = t.find("width=\"").unwrap() + 7;
            t[i..].split('"').next().unwrap().parse::<u32>().unwrap()
        };
        assert!(w(&path) > w(&path1));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn errors_are_reported() {
        let dir = temp_dir("errors");
        let x = axis("x", false);
        let y = axis("y", false);
        assert!(line_chart(&dir.join("a.svg"), "t", &x, &y, &[]).is_err());
        let bad = vec![Series {
            label: "nan".into(),
            points: vec![(f64::NAN, 1.0), (1.0, f64::INFINITY)],
            style: SeriesStyle::Line,
        }];
        assert!(line_chart(&dir.join("b.svg"), "t", &x, &y, &bad).is_err());
        let negative = vec![Series {
            label: "neg".into(),
            points: vec![(1.0, -1.0), (2.0, 0.0)],
            style: SeriesStyle::Line,
        }];
        assert!(line_chart(&dir.join("c.svg"), "t", &x, &axis("y", true), &negative).is_err());
        let ok = sample_series();
        let bad_log_range = Axis {
            label: "y".into(),
            log: true,
            range: Some((-1.0, 1.0)),
        };
        assert!(line_chart(&dir.join("d.svg"), "t", &x, &bad_log_range, &ok).is_err());
        let nan_range = Axis {
            label: "y".into(),
            log: false,
            range: Some((f64::NAN, 1.0)),
        };
        assert!(line_chart(&dir.join("e.svg"), "t", &x, &nan_range, &ok).is_err());

        assert!(field_panels(&dir.join("f.svg"), "t", "v", None, 0.01, &[]).is_err());
        let empty = FieldPanel {
            title: "e".into(),
            x: vec![],
            y: vec![],
            value: vec![],
        };
        assert!(field_panels(&dir.join("g.svg"), "t", "v", None, 0.01, &[empty]).is_err());
        let mismatched = FieldPanel {
            title: "m".into(),
            x: vec![0.0, 1.0],
            y: vec![0.0],
            value: vec![1.0],
        };
        assert!(field_panels(&dir.join("h.svg"), "t", "v", None, 0.01, &[mismatched]).is_err());
        let panels = sample_panels(1);
        assert!(field_panels(&dir.join("i.svg"), "t", "v", None, f64::NAN, &panels).is_err());
        assert!(field_panels(
            &dir.join("j.svg"),
            "t",
            "v",
            Some((0.0, f64::INFINITY)),
            0.01,
            &panels
        )
        .is_err());
        // Nothing was written for the failed figures.
        assert!(!dir.exists() || std::fs::read_dir(&dir).unwrap().next().is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(0.30000000000000004, Some(0.1)), "0.3");
        assert_eq!(tick_label(1e-6, None), "1e-6");
        assert_eq!(tick_label(100.0, None), "100");
        assert_eq!(tick_label(2.5e6, Some(5e5)), "2.5e6");
        assert_eq!(tick_label(1e-17, Some(0.1)), "0");
        assert_eq!(tick_label(-0.0, Some(0.1)), "0");
    }

    #[test]
    fn clipping_keeps_segments_inside() {
        let xm = AxisMap {
            log: false,
            lo: 0.0,
            hi: 1.0,
        };
        let ym = AxisMap {
            log: false,
            lo: 0.0,
            hi: 1.0,
        };
        let runs = clipped_runs(
            &[
                (-1.0, 0.5),
                (2.0, 0.5),
                (f64::NAN, 0.0),
                (0.5, 0.5),
                (0.6, 0.6),
            ],
            xm,
            ym,
        );
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0], vec![(0.0, 0.5), (1.0, 0.5)]);
        assert_eq!(runs[1], vec![(0.5, 0.5), (0.6, 0.6)]);
    }
}

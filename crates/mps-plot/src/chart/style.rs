//! What every figure shares: fonts, sizes, the palette, tick labels, axis ranges and
//! the atomic write.

use std::path::Path;

use anyhow::{anyhow, bail, Context};
use plotters::prelude::*;

pub(super) const FONT: &str = "sans-serif";
// Font sizes in SVG pixels as rendered.
pub(super) const TITLE_PX: f64 = 24.0;
pub(super) const CAPTION_PX: f64 = 19.0;
pub(super) const AXIS_DESC_PX: f64 = 19.0;
pub(super) const TICK_PX: f64 = 16.0;
pub(super) const LEGEND_PX: f64 = 16.0;
/// plotters' SVG backend writes `font-size` as the requested size / 1.24.
pub(super) const SVG_FONT_SCALE: f64 = 1.24;

/// Text style whose rendered SVG font size is `px`.
pub(super) fn font(px: f64) -> TextStyle<'static> {
    (FONT, px * SVG_FONT_SCALE).into()
}

pub(super) const LINE_CHART_SIZE: (u32, u32) = (900, 600);
/// One panel of a [`line_grid`].
pub(super) const GRID_PANEL_SIZE: (u32, u32) = (760, 430);

pub(super) const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);
pub(super) const GRID_LIGHT: RGBColor = RGBColor(242, 242, 242);

/// Okabe–Ito colour-blind-friendly palette (yellow last: it is faint on white).
pub(super) const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(230, 159, 0),   // orange
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(240, 228, 66),  // yellow
];

pub(super) fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Turns a plotters error (whose backend error type may not be `Send + Sync`) into anyhow.
pub(super) fn pe<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e}")
}

/// Writes `contents` to `path` via `path.with_extension("svg.tmp")` and a rename,
/// creating the parent directory first.
pub(super) fn write_atomic(path: &Path, contents: &str) -> anyhow::Result<()> {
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
pub(super) fn tick_label(v: f64, step: Option<f64>) -> String {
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

pub(super) fn trim_decimal(s: String) -> String {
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
pub(super) fn extents(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Widens a (near-)degenerate linear range so that it has a non-zero span.
pub(super) fn widen_linear(lo: f64, hi: f64) -> (f64, f64) {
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
pub(super) fn checked_range(what: &str, r: (f64, f64), log: bool) -> anyhow::Result<(f64, f64)> {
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
pub(super) fn auto_range(lo: f64, hi: f64, log: bool) -> (f64, f64) {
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

// Panel layout (field panels, and the frame inset of a line chart).

/// Largest plotting box of one panel, in pixels (the common scale is chosen so
/// that every panel fits in it).
pub(super) const PANEL_MAX_W: f64 = 520.0;
pub(super) const PANEL_MAX_H: f64 = 460.0;
/// Total plotting width that several panels share before their boxes shrink.
pub(super) const PANELS_TOTAL_W: f64 = 1800.0;
/// Smallest plotting box side, in pixels (thin data sets get extra empty range).
pub(super) const PANEL_MIN_SIDE: f64 = 140.0;
/// Extent ratio limit: a panel is never thinner than 1:6.
pub(super) const PANEL_MAX_ASPECT: f64 = 6.0;

pub(super) const PANEL_MARGIN: u32 = 12;
pub(super) const PANEL_X_LABEL_AREA: u32 = 58;
pub(super) const PANEL_Y_LABEL_AREA: u32 = 82;
/// Estimated height reserved by a panel caption.
pub(super) const PANEL_CAPTION_H: u32 = 30;
/// Height reserved by the figure title.
pub(super) const FIGURE_TITLE_H: u32 = 44;
pub(super) const COLORBAR_W: u32 = 150;
pub(super) const COLORBAR_BAR_W: u32 = 28;

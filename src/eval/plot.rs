//! `--plot FILE.png`: both trajectories seen from above, the ground truth dashed, the
//! estimate coloured by its error (blue low, red high, grey where there is none).
//!
//! "Above" is the plane with the most spread: x-y for motion-capture frames (z up, as
//! TUM and EuRoC ground truth), x-z for camera frames (y down, as KITTI). Text is drawn
//! with DejaVu Sans from the Debian package `fonts-dejavu-core` (installed by
//! `scripts/setup.sh`), registered with plotters' `ab_glyph` backend so no system font
//! lookup happens.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle, HSLColor};

use super::EvalError;
use crate::trajectory::Trajectory;

/// The font file of Debian's `fonts-dejavu-core`.
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
const FONT_FAMILY: &str = "sans-serif";
const WIDTH: u32 = 1000;
const HEIGHT: u32 = 860;
/// Hue of the lowest error (blue) in plotters' [0, 1] hue scale; the highest is 0 (red).
const HUE_LOW: f64 = 2.0 / 3.0;

/// What to draw.
pub struct PlotSpec<'a> {
    pub reference: &'a Trajectory,
    /// Aligned estimate.
    pub estimate: &'a Trajectory,
    /// One error per estimate pose (NaN: none), in `error_unit`.
    pub errors: &'a [f64],
    pub error_unit: &'a str,
    pub title: &'a str,
}

fn font_loaded() -> Result<(), String> {
    static LOADED: OnceLock<Result<(), String>> = OnceLock::new();
    LOADED
        .get_or_init(|| {
            let bytes = std::fs::read(FONT_PATH).map_err(|e| {
                format!("{FONT_PATH}: {e} (install the Debian package fonts-dejavu-core)")
            })?;
            // plotters keeps fonts for the life of the process: leak the one copy.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            register_font(FONT_FAMILY, FontStyle::Normal, bytes)
                .map_err(|_| format!("{FONT_PATH}: not a usable TrueType font"))
        })
        .clone()
}

/// What to draw in a comparison: several estimates (e.g. the variants of a benchmark)
/// against one reference.
pub struct ComparisonSpec<'a> {
    pub reference: &'a Trajectory,
    /// (legend name, aligned estimate)
    pub estimates: &'a [(&'a str, &'a Trajectory)],
    pub title: &'a str,
}

/// Colours of the compared estimates, in order (a qualitative palette).
const PALETTE: [RGBColor; 6] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draws `spec` into a PNG at `path`.
pub fn plot_trajectories(path: &Path, spec: &PlotSpec) -> Result<(), EvalError> {
    render_png(path, |buf| draw(buf, spec))
}

/// Draws every estimate of `spec` in its own colour over the dashed reference.
pub fn plot_comparison(path: &Path, spec: &ComparisonSpec) -> Result<(), EvalError> {
    render_png(path, |buf| draw_comparison(buf, spec))
}

fn render_png(
    path: &Path,
    draw: impl FnOnce(&mut [u8]) -> Result<(), String>,
) -> Result<(), EvalError> {
    let fail = |message: String| EvalError::Plot {
        path: path.to_path_buf(),
        message,
    };
    font_loaded().map_err(fail)?;
    let mut buf = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    draw(&mut buf).map_err(fail)?;
    image::RgbImage::from_raw(WIDTH, HEIGHT, buf)
        .ok_or_else(|| fail("internal: image buffer size".into()))?
        .save(path)
        .map_err(|e| fail(e.to_string()))
}

fn spread(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let lo = values.clone().fold(f64::INFINITY, f64::min);
    let hi = values.fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The view from above shared by both plots: the plane with the most spread, equal
/// scales, axes, and the dashed reference. Returns the chart and the index (1: y,
/// 2: z) of the second plotted coordinate.
fn frame_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    title: &str,
    reference: &Trajectory,
    all: &[&Trajectory],
) -> Result<(Chart<'a, 'b>, usize), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let both = || all.iter().flat_map(|t| t.poses.iter());
    let (ylo, yhi) = spread(both().map(|p| p.translation.y));
    let (zlo, zhi) = spread(both().map(|p| p.translation.z));
    let second = if zhi - zlo > yhi - ylo { 2 } else { 1 };
    let axis_name = if second == 2 { "z (m)" } else { "y (m)" };
    let (xlo, xhi) = spread(both().map(|p| p.translation.x));
    let (vlo, vhi) = spread(both().map(|p| p.translation.vector[second]));
    // Same scale on both axes, with a margin, so shapes are not distorted.
    let half = 0.55 * (xhi - xlo).max(vhi - vlo).max(1e-6);
    let (cx, cv) = (0.5 * (xlo + xhi), 0.5 * (vlo + vhi));
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT_FAMILY, 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(cx - half..cx + half, cv - half..cv + half)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc(axis_name)
        .label_style((FONT_FAMILY, 15))
        .draw()
        .map_err(|e| err(&e))?;
    let gt_style = ShapeStyle::from(&BLACK).stroke_width(2);
    chart
        .draw_series(DashedLineSeries::new(
            reference
                .poses
                .iter()
                .map(|p| (p.translation.x, p.translation.vector[second])),
            8,
            5,
            gt_style,
        ))
        .map_err(|e| err(&e))?
        .label("ground truth")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], gt_style));
    Ok((chart, second))
}

fn finish_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    chart: &mut Chart<'a, 'b>,
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT_FAMILY, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

fn draw(buf: &mut [u8], spec: &PlotSpec) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let root = BitMapBackend::with_buffer(buf, (WIDTH, HEIGHT)).into_drawing_area();
    let (mut chart, second) = frame_chart(
        &root,
        spec.title,
        spec.reference,
        &[spec.reference, spec.estimate],
    )?;
    let xy = |p: &nalgebra::Isometry3<f64>| (p.translation.x, p.translation.vector[second]);
    let finite = spec.errors.iter().copied().filter(|e| e.is_finite());
    let (elo, ehi) = spread(finite);
    let colour = |e: f64| -> RGBColor {
        if !e.is_finite() {
            return RGBColor(160, 160, 160);
        }
        let f = if ehi > elo {
            (e - elo) / (ehi - elo)
        } else {
            0.0
        };
        let (r, g, b) = HSLColor(HUE_LOW * (1.0 - f), 0.9, 0.45).rgb();
        RGBColor(r, g, b)
    };
    let pts: Vec<(f64, f64)> = spec.estimate.poses.iter().map(xy).collect();
    let segments = pts.windows(2).enumerate().map(|(k, w)| {
        let e = spec.errors.get(k + 1).copied().unwrap_or(f64::NAN);
        PathElement::new(vec![w[0], w[1]], colour(e).stroke_width(2))
    });
    let mid = colour(0.5 * (elo + ehi));
    let label = if elo.is_finite() {
        format!(
            "estimate, error {:.3} (blue) .. {:.3} (red) {}",
            elo, ehi, spec.error_unit
        )
    } else {
        "estimate".to_string()
    };
    chart
        .draw_series(segments)
        .map_err(|e| err(&e))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], mid.stroke_width(2)));
    finish_chart(&root, &mut chart)
}

fn draw_comparison(buf: &mut [u8], spec: &ComparisonSpec) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let root = BitMapBackend::with_buffer(buf, (WIDTH, HEIGHT)).into_drawing_area();
    let mut all: Vec<&Trajectory> = vec![spec.reference];
    all.extend(spec.estimates.iter().map(|(_, t)| *t));
    let (mut chart, second) = frame_chart(&root, spec.title, spec.reference, &all)?;
    for (i, (name, traj)) in spec.estimates.iter().enumerate() {
        let style = PALETTE[i % PALETTE.len()].stroke_width(2);
        chart
            .draw_series(LineSeries::new(
                traj.poses
                    .iter()
                    .map(|p| (p.translation.x, p.translation.vector[second])),
                style,
            ))
            .map_err(|e| err(&e))?
            .label(name.to_string())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    finish_chart(&root, &mut chart)
}

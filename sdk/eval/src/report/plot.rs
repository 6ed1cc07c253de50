//! Learning curves: success rate against gradient steps, one line per encoder (the mean over
//! its views and seeds at each evaluation) in a band of one standard deviation across them,
//! the legend beside the plot, never over the data; drawn with plotters.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

use super::series::{CurvePoint, DemonstratorSuccess};
use crate::EvalError;

/// Where a sans-serif TrueType font is looked for (Debian's `fonts-dejavu-core`, which
/// `scripts/setup.sh` installs, first).
const FONTS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Registers the font plotters draws text with, once; false when none is installed.
fn font() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        for path in FONTS {
            if let Ok(bytes) = std::fs::read(path) {
                // plotters keeps registered fonts for the life of the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// Writes the learning curves of `task` as a PNG at `path`.
pub fn learning_curves(
    curves: &[(String, Vec<CurvePoint>)],
    demonstrator: Option<&DemonstratorSuccess>,
    task: &str,
    path: &Path,
) -> Result<(), EvalError> {
    if !font() {
        return Err(EvalError::Invalid(format!(
            "{}: no font to label the plot with; install Debian's fonts-dejavu-core (scripts/setup.sh does)",
            path.display()
        )));
    }
    let max_step = curves
        .iter()
        .flat_map(|(_, pts)| pts.iter().map(|p| p.step))
        .max()
        .unwrap_or(1)
        .max(1);
    let err = |e: &dyn std::fmt::Display| EvalError::io(path, e);
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    // The legend gets its own column to the right of the plot.
    let (plot, legend) = root.split_horizontally(680);
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            format!("{}: success rate", crate::spec::task_name(task)),
            ("sans-serif", 24),
        )
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0usize..max_step, 0f64..100f64)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("gradient steps")
        .y_desc("success rate (%)")
        .draw()
        .map_err(|e| err(&e))?;
    let pct = |x: f64| (100.0 * x).clamp(0.0, 100.0);
    for (i, (_, pts)) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        if pts.iter().any(|p| p.n > 1) {
            // The band: up along mean + std, back along mean - std.
            let band: Vec<(usize, f64)> = pts
                .iter()
                .map(|p| (p.step, pct(p.mean + p.std)))
                .chain(pts.iter().rev().map(|p| (p.step, pct(p.mean - p.std))))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    color.mix(0.18).filled(),
                )))
                .map_err(|e| err(&e))?;
        }
        let line: Vec<(usize, f64)> = pts.iter().map(|p| (p.step, pct(p.mean))).collect();
        chart
            .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(line.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(|e| err(&e))?;
    }
    // The demonstrator's own success: a dashed line across the plot, where it is known.
    let dash = BLACK.mix(0.7).stroke_width(2);
    if let Some(rate) = demonstrator.and_then(|d| d.success_rate) {
        chart
            .draw_series(DashedLineSeries::new(
                [(0, pct(rate)), (max_step, pct(rate))],
                8,
                6,
                dash,
            ))
            .map_err(|e| err(&e))?;
    }
    let text = ("sans-serif", 16).into_font();
    for (i, (enc, pts)) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let y = 60 + 28 * i as i32;
        legend
            .draw(&PathElement::new(
                vec![(8, y), (36, y)],
                color.stroke_width(3),
            ))
            .map_err(|e| err(&e))?;
        let runs = pts.iter().map(|p| p.n).max().unwrap_or(0);
        legend
            .draw(&Text::new(
                format!("{enc} (n = {runs})"),
                (44, y - 8),
                text.clone(),
            ))
            .map_err(|e| err(&e))?;
    }
    // Its legend entry: the rate and counts beside a dash, or that it is unknown (no line).
    let below = 60 + 28 * curves.len() as i32;
    if let Some(d) = demonstrator {
        let known = d.success_rate.is_some();
        if known {
            legend
                .draw(&plotters::element::DashedPathElement::new(
                    vec![(8, below), (36, below)],
                    8,
                    6,
                    dash,
                ))
                .map_err(|e| err(&e))?;
        }
        // The legend column is narrow: the counts go on a second line.
        let words = d.legend();
        let (first, second) = words.split_once(" (").unwrap_or((&words, ""));
        let x = if known { 44 } else { 8 };
        legend
            .draw(&Text::new(first.to_string(), (x, below - 8), text.clone()))
            .map_err(|e| err(&e))?;
        if !second.is_empty() {
            legend
                .draw(&Text::new(
                    format!("({second}"),
                    (x, below + 10),
                    ("sans-serif", 13).into_font(),
                ))
                .map_err(|e| err(&e))?;
        }
    }
    if curves.iter().any(|(_, pts)| pts.iter().any(|p| p.n > 1)) {
        let y = below + 28 + 8;
        legend
            .draw(&Text::new(
                "band: mean ± 1 std over runs",
                (8, y),
                ("sans-serif", 13).into_font(),
            ))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

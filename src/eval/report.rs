//! Presenting scores: a plain-text table, JSON, and a success-plot PNG comparing result sets
//! (plotters, bitmap backend; text drawn with the embedded DejaVu Sans font via `ab_glyph`).

use super::metrics::{OnePass, SUCCESS_THRESHOLDS, Supervised, threshold};
use plotters::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::sync::Once;

/// Scores of one result set (one tracker or preset) over a dataset.
#[derive(Debug, Clone, Serialize)]
pub struct ResultSet {
    /// Label shown in the table and the plot legend.
    pub name: String,
    /// Sequences scored.
    pub sequences: usize,
    pub one_pass: Option<OnePass>,
    pub supervised: Option<Supervised>,
    /// Frames per second in the tracker only, and including frame decoding (`None` without times).
    pub fps_tracker: Option<f64>,
    pub fps_total: Option<f64>,
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

/// The terminal table: one row per result set. `angle°` is the one-pass mean angle error in
/// degrees and `upright` the upright ceiling (see [`OnePass`]); `-` where there is none.
pub fn table(sets: &[ResultSet]) -> String {
    let header = [
        "name", "seqs", "AUC", "prec@20", "mIoU", "angle°", "upright", "acc", "fail", "EAO", "fps",
        "fps+dec",
    ];
    let rows: Vec<[String; 12]> = sets
        .iter()
        .map(|s| {
            let op = s.one_pass.as_ref();
            let sv = s.supervised.as_ref();
            [
                s.name.clone(),
                s.sequences.to_string(),
                opt(op.map(|o| o.auc), 3),
                opt(op.map(|o| o.precision), 3),
                opt(op.map(|o| o.mean_iou), 3),
                opt(op.and_then(|o| o.angle_error_deg), 1),
                opt(op.map(|o| o.upright_ceiling), 3),
                opt(sv.map(|o| o.accuracy), 3),
                sv.map(|o| o.failures.to_string())
                    .unwrap_or_else(|| "-".into()),
                opt(sv.and_then(|o| o.eao), 3),
                opt(s.fps_tracker, 1),
                opt(s.fps_total, 1),
            ]
        })
        .collect();
    let mut width: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: Vec<&str>| -> String {
        let mut s = String::new();
        for (i, (c, w)) in cells.iter().zip(&width).enumerate() {
            if i == 0 {
                s += &format!("{c:<w$}");
            } else {
                s += &format!("  {c:>w$}");
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = line(header.to_vec());
    out += &line(
        width
            .iter()
            .map(|w| "-".repeat(*w))
            .collect::<Vec<_>>()
            .iter()
            .map(|s| s.as_str())
            .collect(),
    );
    for r in &rows {
        out += &line(r.iter().map(|s| s.as_str()).collect());
    }
    out
}

/// JSON of the result sets (pretty-printed).
pub fn json(sets: &[ResultSet]) -> String {
    serde_json::to_string_pretty(&serde_json::json!({ "results": sets }))
        .unwrap_or_else(|_| "{}".into())
        + "\n"
}

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {reason}")]
pub struct PlotError {
    pub path: String,
    pub reason: String,
}

static FONT: &[u8] = include_bytes!("assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font as plotters' `sans-serif` (once per process).
pub fn register_font() {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Colour of series `i` in plots.
pub fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    C[i % C.len()]
}

/// Draws the one-pass success curves of `sets` (those that have one) into a PNG, legend
/// "name [AUC]".
pub fn success_plot(sets: &[ResultSet], path: &Path) -> Result<(), PlotError> {
    register_font();
    let err = |e: String| PlotError {
        path: path.display().to_string(),
        reason: e,
    };
    let root = BitMapBackend::new(path, (800, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Success plot (one-pass)", ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0, -0.01..1.01)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("Overlap threshold")
        .y_desc("Success rate")
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let mut order: Vec<&ResultSet> = sets.iter().filter(|s| s.one_pass.is_some()).collect();
    order.sort_by(|a, b| {
        let (x, y) = (
            a.one_pass.as_ref().map(|o| o.auc),
            b.one_pass.as_ref().map(|o| o.auc),
        );
        y.partial_cmp(&x).unwrap_or(std::cmp::Ordering::Equal)
    });
    for (i, s) in order.iter().enumerate() {
        let Some(op) = &s.one_pass else { continue };
        let colour = palette(i);
        let pts: Vec<(f64, f64)> = (0..SUCCESS_THRESHOLDS)
            .map(|k| (threshold(k), op.success[k]))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(3)))
            .map_err(|e| err(e.to_string()))?
            .label(format!("{} [{:.3}]", s.name, op.auc))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

//! Figures of a study (`rotorsync sweep`, `rotorsync merge`), under
//! `DIR/plots/`, each as PNG and SVG:
//!
//! * `band_<metric>` (grids of one parameter): the median over each point's
//!   replicates against the parameter, the 25–75 and 5–95 percentile bands
//!   shaded, points where a run diverged marked ✕ on the axis; for a
//!   measured `consensus.<channel>.time` whose prediction
//!   `predicted.<channel>.time` the study also collects, the prediction as
//!   a dashed second line (linear, unsaturated dynamics, said in the legend);
//! * `heatmap_<metric>` (grids of two parameters): one cell per point,
//!   coloured by the median (viridis), cells where a run diverged crossed,
//!   cells without a value grey;
//! * `hist_<metric>` and `ecdf_<metric>` (every design): the histogram
//!   (√n bins, 5 to 60) and the empirical distribution function of the
//!   metric over every run where it is a number.
//!
//! Metric paths become file names with `.` replaced by `_`.

use super::plot::{self, FONT, GRID};
use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use rotorsync::study::{Row, StudyInfo, Summary};
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (1200, 800);
const BAND: RGBColor = plot::PALETTE[0];
const DIVERGED: RGBColor = plot::PALETTE[1];
const PREDICTED: RGBColor = plot::PALETTE[2];

/// The index of the prediction collected beside metric `k`: for
/// `consensus.<channel>.time`, `predicted.<channel>.time`.
pub fn predicted_companion(info: &StudyInfo, k: usize) -> Option<usize> {
    let channel = info.metrics[k]
        .strip_prefix("consensus.")?
        .strip_suffix(".time")?;
    let want = format!("predicted.{channel}.time");
    info.metrics.iter().position(|m| *m == want)
}

trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

fn write_figure(stem: &Path, fig: &impl Figure) -> Result<()> {
    plot::ensure_fonts()?;
    let png_path = plot::with_ext(stem, "png");
    {
        let png = BitMapBackend::new(&png_path, SIZE).into_drawing_area();
        fig.draw(&png)?;
        png.present()
            .map_err(plot::plot_err)
            .with_context(|| format!("cannot write {}", png_path.display()))?;
    }
    let svg_path = plot::with_ext(stem, "svg");
    let svg = SVGBackend::new(&svg_path, SIZE).into_drawing_area();
    fig.draw(&svg)?;
    svg.present()
        .map_err(plot::plot_err)
        .with_context(|| format!("cannot write {}", svg_path.display()))?;
    Ok(())
}

fn file_name(metric: &str) -> String {
    metric
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes every figure; returns each PNG written with its caption.
///
/// # Errors
/// A drawing or file error, naming the file.
pub fn write_all(
    dir: &Path,
    info: &StudyInfo,
    rows: &[Row],
    summary: &Summary,
) -> Result<Vec<(PathBuf, String)>> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut out = Vec::new();
    let grid = info.design == "grid";
    for (k, m) in info.metrics.iter().enumerate() {
        let name = file_name(m);
        if grid && info.parameters.len() == 1 && !summary.points.is_empty() {
            let stem = dir.join(format!("band_{name}"));
            write_figure(&stem, &BandFigure { info, summary, k })?;
            let beside = predicted_companion(info, k).map_or(String::new(), |j| {
                format!(
                    "; dashed: {} (linear, unsaturated prediction at λ_min)",
                    info.metrics[j]
                )
            });
            out.push((
                plot::with_ext(&stem, "png"),
                format!(
                    "{m} against {}: median over the replicates, 25–75 and 5–95 percentile bands; ✕: a run diverged{beside}",
                    info.parameters[0].path
                ),
            ));
        }
        if grid && info.parameters.len() == 2 && !summary.points.is_empty() {
            let stem = dir.join(format!("heatmap_{name}"));
            write_figure(&stem, &Heatmap { info, summary, k })?;
            out.push((
                plot::with_ext(&stem, "png"),
                format!(
                    "median {m} over {} × {}; crossed cells: a run diverged; grey: no value",
                    info.parameters[1].path, info.parameters[0].path
                ),
            ));
        }
        let mut values: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.metrics.get(k).copied().flatten())
            .filter(|v| v.is_finite())
            .collect();
        values.sort_by(f64::total_cmp);
        let missing = rows.len() - values.len();
        let stem = dir.join(format!("hist_{name}"));
        write_figure(
            &stem,
            &Distribution {
                metric: m,
                values: &values,
                missing,
                title: &info.name,
                ecdf: false,
            },
        )?;
        out.push((
            plot::with_ext(&stem, "png"),
            format!(
                "histogram of {m} over the runs ({} values, {missing} null)",
                values.len()
            ),
        ));
        let stem = dir.join(format!("ecdf_{name}"));
        write_figure(
            &stem,
            &Distribution {
                metric: m,
                values: &values,
                missing,
                title: &info.name,
                ecdf: true,
            },
        )?;
        out.push((
            plot::with_ext(&stem, "png"),
            format!("empirical distribution function of {m}"),
        ));
    }
    Ok(out)
}

fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>> {
    plot::fill_white(root)?;
    root.margin(8, 0, 0, 0)
        .titled(title, (FONT, 24))
        .map_err(plot::plot_err)
}

fn finite_range(v: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    plot::padded_range(v, 0.05, false)
}

struct BandFigure<'a> {
    info: &'a StudyInfo,
    summary: &'a Summary,
    k: usize,
}

impl Figure for BandFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let m = &self.info.metrics[self.k];
        let x_name = &self.info.parameters[0].path;
        let body = titled(root, &format!("{}: {m} against {x_name}", self.info.name))?;
        let pts: Vec<(f64, &rotorsync::study::MetricStats, bool)> = self
            .summary
            .points
            .iter()
            .map(|p| (p.values[0], &p.metrics[self.k].stats, p.diverged > 0))
            .collect();
        // The prediction beside a measured consensus time (its median over
        // the replicates: the same for every replicate of a point).
        let predicted: Vec<(f64, f64)> = predicted_companion(self.info, self.k)
            .map(|j| {
                self.summary
                    .points
                    .iter()
                    .filter_map(|p| Some((p.values[0], p.metrics[j].stats.p50?)))
                    .collect()
            })
            .unwrap_or_default();
        let xr = finite_range(pts.iter().map(|p| p.0));
        let mut yr = finite_range(
            pts.iter()
                .flat_map(|p| [p.1.p5, p.1.p95, p.1.p50])
                .flatten()
                .chain(predicted.iter().map(|p| p.1)),
        );
        if !predicted.is_empty() && yr.start > 0.0 {
            // Times from 0, so that the gap between measured and predicted
            // reads as a ratio.
            yr.start = 0.0;
        }
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .margin_right(28)
            .x_label_area_size(62)
            .y_label_area_size(100)
            .build_cartesian_2d::<RangedCoordf64, RangedCoordf64>(
                xr.clone().into(),
                yr.clone().into(),
            )
            .map_err(plot::plot_err)?;
        let fx = plot::tick_formatter(&xr, false);
        let fy = plot::tick_formatter(&yr, false);
        chart
            .configure_mesh()
            .x_desc(x_name.as_str())
            .y_desc(m.as_str())
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, 17))
            .axis_desc_style((FONT, 20))
            .bold_line_style(GRID)
            .light_line_style(TRANSPARENT)
            .draw()
            .map_err(plot::plot_err)?;
        // Bands over the runs of points that have the percentiles.
        type Pick = fn(&rotorsync::study::MetricStats) -> Option<f64>;
        let bands: [(Pick, Pick, f64, &str); 2] = [
            (|s| s.p5, |s| s.p95, 0.18, "5–95 %"),
            (|s| s.p25, |s| s.p75, 0.35, "25–75 %"),
        ];
        for (lo, hi, alpha, label) in bands {
            let poly: Vec<(f64, f64)> = pts
                .iter()
                .filter_map(|p| Some((p.0, lo(p.1)?)))
                .chain(pts.iter().rev().filter_map(|p| Some((p.0, hi(p.1)?))))
                .collect();
            if poly.len() >= 3 {
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        poly,
                        BAND.mix(alpha).filled(),
                    )))
                    .map_err(plot::plot_err)?
                    .label(label)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 20, y + 6)], BAND.mix(alpha).filled())
                    });
            }
        }
        let median: Vec<(f64, f64)> = pts.iter().filter_map(|p| Some((p.0, p.1.p50?))).collect();
        chart
            .draw_series(LineSeries::new(median.clone(), BAND.stroke_width(2)))
            .map_err(plot::plot_err)?
            .label("median")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BAND.stroke_width(2)));
        chart
            .draw_series(median.iter().map(|&p| Circle::new(p, 4, BAND.filled())))
            .map_err(plot::plot_err)?;
        if !predicted.is_empty() {
            let style = PREDICTED.stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new(
                    predicted.iter().copied(),
                    10,
                    6,
                    style,
                ))
                .map_err(plot::plot_err)?
                .label("predicted 4/σ at λ_min (linear, unsaturated)")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
            chart
                .draw_series(
                    predicted
                        .iter()
                        .map(|&p| TriangleMarker::new(p, 6, PREDICTED.filled())),
                )
                .map_err(plot::plot_err)?;
        }
        let y0 = yr.start + 0.02 * (yr.end - yr.start);
        let div: Vec<f64> = pts.iter().filter(|p| p.2).map(|p| p.0).collect();
        if !div.is_empty() {
            chart
                .draw_series(
                    div.iter()
                        .map(|&x| Cross::new((x, y0), 7, DIVERGED.stroke_width(3))),
                )
                .map_err(plot::plot_err)?
                .label("a run diverged")
                .legend(|(x, y)| Cross::new((x + 10, y), 6, DIVERGED.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 17))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .position(if predicted.is_empty() {
                SeriesLabelPosition::UpperRight
            } else {
                // From 0, the measured and predicted lines sit apart, in
                // either order: the middle of the right edge is clear of both.
                SeriesLabelPosition::MiddleRight
            })
            .draw()
            .map_err(plot::plot_err)?;
        Ok(())
    }
}

/// Viridis, by linear interpolation between eight of its colours.
fn viridis(t: f64) -> RGBColor {
    const C: [(u8, u8, u8); 8] = [
        (68, 1, 84),
        (70, 50, 126),
        (54, 92, 141),
        (39, 127, 142),
        (31, 161, 135),
        (74, 193, 109),
        (160, 218, 57),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (C.len() - 1) as f64;
    let i = (x.floor() as usize).min(C.len() - 2);
    let f = x - i as f64;
    let lerp = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    RGBColor(
        lerp(C[i].0, C[i + 1].0),
        lerp(C[i].1, C[i + 1].1),
        lerp(C[i].2, C[i + 1].2),
    )
}

struct Heatmap<'a> {
    info: &'a StudyInfo,
    summary: &'a Summary,
    k: usize,
}

impl Figure for Heatmap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let m = &self.info.metrics[self.k];
        let ax = |i: usize| self.info.parameters[i].axis.clone().unwrap_or_default();
        let (rows_ax, cols_ax) = (ax(0), ax(1));
        let body = titled(root, &format!("{}: median {m}", self.info.name))?;
        let (body, legend) = body.split_horizontally(SIZE.0 - 190);
        let cells: Vec<(usize, usize, Option<f64>, bool)> = self
            .summary
            .points
            .iter()
            .map(|p| {
                let (i, j) = (
                    p.point / cols_ax.len().max(1),
                    p.point % cols_ax.len().max(1),
                );
                (i, j, p.metrics[self.k].stats.p50, p.diverged > 0)
            })
            .collect();
        let lo = cells
            .iter()
            .filter_map(|c| c.2)
            .fold(f64::INFINITY, f64::min);
        let hi = cells
            .iter()
            .filter_map(|c| c.2)
            .fold(f64::NEG_INFINITY, f64::max);
        let norm = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
        let nx = cols_ax.len() as f64;
        let ny = rows_ax.len() as f64;
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .x_label_area_size(62)
            .y_label_area_size(100)
            .build_cartesian_2d::<RangedCoordf64, RangedCoordf64>(
                (-0.5..nx - 0.5).into(),
                (-0.5..ny - 0.5).into(),
            )
            .map_err(plot::plot_err)?;
        let label = |axis: &[f64]| {
            let axis = axis.to_vec();
            move |v: &f64| {
                let i = v.round();
                if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < axis.len() {
                    format!("{}", axis[i as usize])
                } else {
                    String::new()
                }
            }
        };
        let (fx, fy) = (label(&cols_ax), label(&rows_ax));
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.info.parameters[1].path.as_str())
            .y_desc(self.info.parameters[0].path.as_str())
            .x_labels(cols_ax.len().min(12) + 1)
            .y_labels(rows_ax.len().min(12) + 1)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 20))
            .draw()
            .map_err(plot::plot_err)?;
        chart
            .draw_series(cells.iter().map(|&(i, j, v, _)| {
                let (x, y) = (j as f64, i as f64);
                let colour = match v {
                    Some(v) => viridis(norm(v)).filled(),
                    None => RGBColor(200, 200, 200).filled(),
                };
                Rectangle::new([(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)], colour)
            }))
            .map_err(plot::plot_err)?;
        chart
            .draw_series(cells.iter().filter(|c| c.3).flat_map(|&(i, j, _, _)| {
                let (x, y) = (j as f64, i as f64);
                [
                    PathElement::new(
                        vec![(x - 0.45, y - 0.45), (x + 0.45, y + 0.45)],
                        DIVERGED.stroke_width(3),
                    ),
                    PathElement::new(
                        vec![(x - 0.45, y + 0.45), (x + 0.45, y - 0.45)],
                        DIVERGED.stroke_width(3),
                    ),
                ]
            }))
            .map_err(plot::plot_err)?;
        // Colour bar.
        let (_, h) = legend.dim_in_pixel();
        let top = 60i32;
        let bottom = h as i32 - 90;
        let steps = 100;
        for s in 0..steps {
            let t = s as f64 / (steps - 1) as f64;
            let y1 = bottom - ((bottom - top) as f64 * t) as i32;
            let y0 = bottom - ((bottom - top) as f64 * (t + 1.0 / steps as f64)) as i32;
            legend
                .draw(&Rectangle::new([(20, y0), (50, y1)], viridis(t).filled()))
                .map_err(plot::plot_err)?;
        }
        let fmt = plot::tick_formatter(&(lo..hi), false);
        if lo.is_finite() {
            for (t, v) in [(0.0, lo), (0.5, 0.5 * (lo + hi)), (1.0, hi)] {
                let y = bottom - ((bottom - top) as f64 * t) as i32;
                legend
                    .draw(&Text::new(fmt(&v), (58, y - 8), (FONT, 16)))
                    .map_err(plot::plot_err)?;
            }
        }
        legend
            .draw(&Text::new(
                "✕ diverged",
                (10, bottom + 30),
                (FONT, 16).into_font().color(&DIVERGED),
            ))
            .map_err(plot::plot_err)?;
        Ok(())
    }
}

struct Distribution<'a> {
    metric: &'a str,
    values: &'a [f64],
    missing: usize,
    title: &'a str,
    ecdf: bool,
}

impl Figure for Distribution<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let what = if self.ecdf {
            "distribution function"
        } else {
            "histogram"
        };
        let body = titled(
            root,
            &format!(
                "{}: {what} of {} ({} runs, {} null)",
                self.title,
                self.metric,
                self.values.len(),
                self.missing
            ),
        )?;
        let v = self.values;
        let xr = finite_range(v.iter().copied());
        let n = v.len();
        let bins = ((n as f64).sqrt().ceil() as usize).clamp(5, 60);
        let width = (xr.end - xr.start) / bins as f64;
        let mut counts = vec![0usize; bins];
        for x in v {
            counts[(((x - xr.start) / width) as usize).min(bins - 1)] += 1;
        }
        let most = counts.iter().copied().max().unwrap_or(0).max(1) as f64;
        let yr = if self.ecdf {
            0.0..1.02
        } else {
            0.0..most * 1.08
        };
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .margin_right(28)
            .x_label_area_size(62)
            .y_label_area_size(92)
            .build_cartesian_2d::<RangedCoordf64, RangedCoordf64>(
                xr.clone().into(),
                yr.clone().into(),
            )
            .map_err(plot::plot_err)?;
        let fx = plot::tick_formatter(&xr, false);
        let fy = plot::tick_formatter(&yr, false);
        chart
            .configure_mesh()
            .x_desc(self.metric)
            .y_desc(if self.ecdf {
                "fraction of runs ≤ x"
            } else {
                "runs"
            })
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, 17))
            .axis_desc_style((FONT, 20))
            .bold_line_style(GRID)
            .light_line_style(TRANSPARENT)
            .draw()
            .map_err(plot::plot_err)?;
        if self.ecdf {
            let mut pts = Vec::with_capacity(2 * n + 1);
            pts.push((xr.start, 0.0));
            for (i, &x) in v.iter().enumerate() {
                pts.push((x, i as f64 / n as f64));
                pts.push((x, (i + 1) as f64 / n as f64));
            }
            pts.push((xr.end, if n > 0 { 1.0 } else { 0.0 }));
            chart
                .draw_series(LineSeries::new(pts, BAND.stroke_width(2)))
                .map_err(plot::plot_err)?;
        } else {
            chart
                .draw_series(
                    counts
                        .iter()
                        .enumerate()
                        .filter(|c| *c.1 > 0)
                        .map(|(k, &c)| {
                            let x0 = xr.start + k as f64 * width;
                            Rectangle::new(
                                [(x0, 0.0), (x0 + width, c as f64)],
                                BAND.mix(0.75).filled(),
                            )
                        }),
                )
                .map_err(plot::plot_err)?;
        }
        Ok(())
    }
}

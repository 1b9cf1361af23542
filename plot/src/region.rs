//! The (period, delay) plane of a scenario: where each set is verified for
//! every admissible plant, the theorem's `tau*` (zero delay), the
//! `period + delay = tau*` line (not a safe criterion, drawn to show it),
//! and the points a user asks about.

use std::path::Path;

use plotters::prelude::*;
use plotters_backend::DrawingErrorKind;

use super::partial;

/// Why the region was not drawn.
#[derive(Debug, thiserror::Error)]
pub enum RegionError {
    /// Its file could not be written (a full disk): nothing is left behind.
    #[error("writing {}: {source}", .path.display())]
    Write {
        /// The plot's file.
        path: std::path::PathBuf,
        /// The file system's error.
        source: std::io::Error,
    },
    /// plotters could not draw it.
    #[error("{} not drawn: {message}", .path.display())]
    Draw {
        /// The plot's file.
        path: std::path::PathBuf,
        /// plotters' error.
        message: String,
    },
}

type Result<T> = std::result::Result<T, RegionError>;

/// plotters' error, the SVG backend's i/o error kept as such.
fn err(path: &Path) -> impl Fn(DrawingAreaErrorKind<std::io::Error>) -> RegionError + '_ {
    move |e| match e {
        DrawingAreaErrorKind::BackendError(DrawingErrorKind::DrawingError(source)) => {
            RegionError::Write {
                path: path.to_path_buf(),
                source,
            }
        }
        other => RegionError::Draw {
            path: path.to_path_buf(),
            message: format!("{other:?}"),
        },
    }
}

/// Sync the drawn region and rename it into place; on failure nothing is
/// left behind.
fn into_place(path: &Path) -> Result<()> {
    let tmp = partial(path);
    std::fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|source| {
            let _ = std::fs::remove_file(&tmp);
            RegionError::Write {
                path: path.to_path_buf(),
                source,
            }
        })
}

/// One set's boundary `D_max(T)`: `(T, lower, upper)` seconds.
pub struct Boundary<'a> {
    /// The set's name.
    pub name: &'a str,
    /// `(period, verified delay, left delay)` per period.
    pub points: Vec<(f64, f64, f64)>,
    /// Its color.
    pub color: RGBColor,
}

/// A timing asked about: a point, or a contract box (seconds).
pub struct Mark<'a> {
    /// Its legend.
    pub label: &'a str,
    /// `[T_min, T_max]`.
    pub period: [f64; 2],
    /// `[D_min, D_max]`.
    pub delay: [f64; 2],
}

/// Draw the verified region to `path` (SVG): each set's boundary where the
/// analysis found one, the `D = T` edge (the largest delay it supports:
/// commands would queue beyond it, so reaching it is no boundary of the
/// sets), the theorem, and each mark (a point as a cross, a box as a box).
/// On failure nothing is left behind (no `region.svg.tmp`).
pub fn region(
    path: &Path,
    title: &str,
    tau_star: f64,
    boundaries: &[Boundary<'_>],
    marks: &[Mark<'_>],
) -> Result<()> {
    let tmp = partial(path);
    match draw(&tmp, path, title, tau_star, boundaries, marks) {
        Ok(()) => into_place(path),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// [`region`] into `tmp`, its errors naming `path`.
fn draw(
    tmp: &Path,
    path: &Path,
    title: &str,
    tau_star: f64,
    boundaries: &[Boundary<'_>],
    marks: &[Mark<'_>],
) -> Result<()> {
    let err = err(path);
    let us = 1e6;
    let t_max = boundaries
        .iter()
        .flat_map(|b| b.points.iter().map(|p| p.0))
        .chain(marks.iter().map(|m| m.period[1]))
        .fold(tau_star, f64::max)
        * us
        * 1.05;
    let d_max = boundaries
        .iter()
        .flat_map(|b| b.points.iter().map(|p| p.1.min(p.0)))
        .chain(marks.iter().map(|m| m.delay[1]))
        .fold(tau_star, f64::max)
        * us
        * 1.05;
    let root = SVGBackend::new(tmp, (1120, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let (plot_area, legend_area) = root.split_horizontally(760);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..t_max, 0f64..d_max)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("period T (us)")
        .y_desc("input delay D (us)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()
        .map_err(&err)?;
    let mut legend: Vec<(String, RGBColor, bool)> = Vec::new();
    for b in boundaries {
        let verified: Vec<(f64, f64)> = b
            .points
            .iter()
            .map(|&(t, lo, _)| (t * us, lo.min(t) * us))
            .collect();
        let mut area = vec![(verified.first().map_or(0.0, |p| p.0), 0.0)];
        area.extend(verified.iter().copied());
        area.push((verified.last().map_or(0.0, |p| p.0), 0.0));
        chart
            .draw_series(std::iter::once(Polygon::new(area, b.color.mix(0.15))))
            .map_err(&err)?;
        // The boundary only where it lies below D = T: on that edge the
        // set was verified up to the largest delay the analysis supports.
        let mut run: Vec<(f64, f64)> = Vec::new();
        for (&(t, lo, _), &pt) in b.points.iter().zip(&verified) {
            if lo < t {
                run.push(pt);
            } else if !run.is_empty() {
                chart
                    .draw_series(LineSeries::new(
                        std::mem::take(&mut run),
                        b.color.stroke_width(2),
                    ))
                    .map_err(&err)?;
            }
        }
        if !run.is_empty() {
            chart
                .draw_series(LineSeries::new(run, b.color.stroke_width(2)))
                .map_err(&err)?;
        }
        legend.push((format!("{}: verified below", b.name), b.color, false));
    }
    let edge = t_max.min(d_max);
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, 0.0), (edge, edge)],
            2,
            3,
            RGBColor(90, 90, 90).stroke_width(2),
        ))
        .map_err(&err)?;
    legend.push((
        "D = T: the largest delay analysed (not a boundary)".into(),
        RGBColor(90, 90, 90),
        false,
    ));
    // The theorem: zero delay, T < tau*.
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(0.0, 0.0), (tau_star * us, 0.0)],
            BLACK.stroke_width(5),
        )))
        .map_err(&err)?;
    legend.push((
        format!("theorem: D = 0, T < tau* = {:.1} us", tau_star * us),
        BLACK,
        false,
    ));
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, tau_star * us), (tau_star * us, 0.0)],
            6,
            4,
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(&err)?;
    legend.push((
        "T + D = tau* (not a criterion)".into(),
        RGBColor(120, 120, 120),
        false,
    ));
    for m in marks {
        let ([t0, t1], [d0, d1]) = (m.period, m.delay);
        if t0 == t1 && d0 == d1 {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (t1 * us, d1 * us),
                    7,
                    RED.stroke_width(2),
                )))
                .map_err(&err)?;
        } else {
            // A box (or a segment, when one side is a single value).
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![
                        (t0 * us, d0 * us),
                        (t1 * us, d0 * us),
                        (t1 * us, d1 * us),
                        (t0 * us, d1 * us),
                        (t0 * us, d0 * us),
                    ],
                    RED.stroke_width(2),
                )))
                .map_err(&err)?;
        }
        legend.push((m.label.to_string(), RED, true));
    }
    for (i, (text, color, cross)) in legend.iter().enumerate() {
        let y = 40 + 24 * i as i32;
        if *cross {
            legend_area
                .draw(&Cross::new((14, y), 6, color.stroke_width(2)))
                .map_err(&err)?;
        } else {
            legend_area
                .draw(&PathElement::new(
                    vec![(4, y), (24, y)],
                    color.stroke_width(3),
                ))
                .map_err(&err)?;
        }
        legend_area
            .draw(&Text::new(text.clone(), (30, y - 7), ("sans-serif", 13)))
            .map_err(&err)?;
    }
    root.present().map_err(&err)
}

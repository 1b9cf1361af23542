//! SVG plots of a run: x(t) over the division bands with the barrier, u(t)
//! with the actuator limits +-c1, the hold and period histograms with tau
//! and tau*, and latency percentile curves.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::CoordTranslate;
use plotters::prelude::*;
use tauguard::rows::{SampleRecord, TrajectoryPoint};
use tauguard::Scenario;

pub mod region;

pub use plotters::style::{RGBColor, RED};

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plot: {e:?}")
}

/// Where a plot is drawn before [`into_place`] renames it to `path`, so a
/// crash never leaves half a plot under the final name.
fn partial(path: &Path) -> std::path::PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Sync the drawn plot and rename it into place.
fn into_place(path: &Path) -> Result<()> {
    let tmp = partial(path);
    std::fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| anyhow!("writing {}: {e}", path.display()))
}

/// The linear time-by-value chart of the run plots.
type RunChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Dashed red lines at `+-level` over `[0, t_end]`, with one legend entry.
fn limits(chart: &mut RunChart<'_, '_>, level: f64, t_end: f64, label: &str) -> Result<()> {
    for y in [level, -level] {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, y), (t_end, y)],
                8,
                5,
                RED.stroke_width(2),
            ))
            .map_err(err)?;
    }
    chart
        .draw_series(std::iter::once(PathElement::new(vec![], RED)))
        .map_err(err)?
        .label(label)
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(2)));
    Ok(())
}

/// The legend box every plot draws.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    at: SeriesLabelPosition,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(at)
        .draw()
        .map_err(err)
}

/// `x.svg`: the trajectory envelope with Div 4, Div 3, Div 2 shaded and the
/// barrier `+-eps` dashed; `zoom` frames the barrier whatever the state did.
pub fn state(path: &Path, scn: &Scenario, traj: &[TrajectoryPoint], zoom: bool) -> Result<()> {
    let tmp = partial(path);
    let root = SVGBackend::new(&tmp, (1000, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let t_end = traj.last().map_or(scn.duration, |p| p.t).max(1e-12);
    let frame = 1.15 * scn.eps;
    let lo = traj
        .iter()
        .map(|p| p.x_min)
        .filter(|v| v.is_finite())
        .fold(-frame, f64::min);
    let hi = traj
        .iter()
        .map(|p| p.x_max)
        .filter(|v| v.is_finite())
        .fold(frame, f64::max);
    let (ylo, yhi) = if zoom {
        (-frame, frame)
    } else {
        (lo * 1.02, hi * 1.02)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: x(t), every plant step (envelope){}",
                scn.name,
                if zoom { ", near the barrier" } else { "" }
            ),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t_end, ylo..yhi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("x")
        .y_label_formatter(&|v| format!("{v:.3e}"))
        .draw()
        .map_err(err)?;
    if let Some(d) = scn.divisions() {
        let bands = [
            (
                d.div34_bound,
                scn.eps,
                RGBColor(250, 200, 120),
                "Div 2 (saturation)",
            ),
            (
                d.final_set_bound,
                d.div34_bound,
                RGBColor(250, 240, 150),
                "Div 3",
            ),
            (
                0.0,
                d.final_set_bound,
                RGBColor(170, 230, 170),
                "Div 4 (final set)",
            ),
        ];
        for (a, b, color, label) in bands {
            let style = color.mix(0.5).filled();
            chart
                .draw_series([
                    Rectangle::new([(0.0, a), (t_end, b)], style),
                    Rectangle::new([(0.0, -b), (t_end, -a)], style),
                ])
                .map_err(err)?
                .label(label)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 18, y + 5)], color.mix(0.6).filled())
                });
        }
    }
    limits(&mut chart, scn.eps, t_end, "barrier +-eps")?;
    let clip = |v: f64| v.clamp(ylo, yhi);
    chart
        .draw_series(LineSeries::new(
            traj.iter().map(|p| (p.t, clip(p.x_max))),
            BLUE.mix(0.5),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            traj.iter().map(|p| (p.t, clip(p.x_min))),
            BLUE.mix(0.5),
        ))
        .map_err(err)?
        .label("x(t) min/max")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE));
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(err)?;
    into_place(path)
}

/// `u.svg`: the held command with `+-c1`.
pub fn command(path: &Path, scn: &Scenario, samples: &[SampleRecord]) -> Result<()> {
    let tmp = partial(path);
    let root = SVGBackend::new(&tmp, (1000, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let t_end = samples
        .last()
        .map_or(scn.duration, |s| s.t + s.steps as f64 * scn.plant.h)
        .max(1e-12);
    let umax = samples.iter().map(|s| s.u.abs()).fold(0.0, f64::max);
    let c1 = scn.c1.unwrap_or(umax);
    let lim = (1.15 * c1)
        .max(1e-9)
        .max(umax.min(10.0 * c1.max(1e-9)) * 1.05);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{}: u(t), zero-order hold", scn.name),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, -lim..lim)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("u")
        .draw()
        .map_err(err)?;
    if let Some(c1) = scn.c1 {
        limits(&mut chart, c1, t_end, "+-c1")?;
    }
    // Staircase of the held signal, thinned to ~4000 stairs so the SVG stays small.
    let stride = (samples.len() / 4000).max(1);
    let mut pts = Vec::with_capacity(2 * samples.len() / stride + 2);
    for s in samples.iter().step_by(stride) {
        let u = s.u.clamp(-lim, lim);
        pts.push((s.t, u));
        pts.push((s.t + (stride as f64) * s.steps as f64 * scn.plant.h, u));
    }
    chart
        .draw_series(LineSeries::new(pts, BLUE.stroke_width(1)))
        .map_err(err)?
        .label("u_k held")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE));
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(err)?;
    into_place(path)
}

/// Draw both run plots into `dir`.
pub fn run_plots(
    dir: &Path,
    scn: &Scenario,
    samples: &[SampleRecord],
    traj: &[TrajectoryPoint],
) -> Result<()> {
    state(&dir.join("x.svg"), scn, traj, false)?;
    let far = traj
        .iter()
        .any(|p| p.x_min.abs().max(p.x_max.abs()) > 20.0 * scn.eps);
    if far {
        state(&dir.join("x-zoom.svg"), scn, traj, true)?;
    }
    command(&dir.join("u.svg"), scn, samples)
}

/// A vertical marker on a histogram.
pub struct Marker {
    /// Legend text.
    pub label: String,
    /// Position, ns.
    pub ns: f64,
    /// Color.
    pub color: RGBColor,
}

/// A latency histogram with a logarithmic count axis (the cyclictest/OSADL
/// view), in microseconds, with vertical markers (tau, tau*).
pub fn histogram(
    path: &Path,
    title: &str,
    h: &tauguard::histo::NsHistogram,
    markers: &[Marker],
) -> Result<()> {
    let tmp = partial(path);
    let root = SVGBackend::new(&tmp, (1000, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let p = h.percentiles();
    // Frame the body (up to p99.9, or 2.5x the markers): the tail beyond
    // is counted in the legend ("above the axis").
    let mut lo = p.min as f64;
    let mut hi = (p.p999 as f64).max(p.p50 as f64 * 1.2);
    for m in markers {
        lo = lo.min(m.ns);
        hi = hi.max(2.5 * m.ns);
    }
    let span = (hi - lo).max(1000.0);
    let lo = (lo - 0.05 * span).max(0.0);
    let hi = hi + 0.05 * span;
    let width = (span / 200.0).max(1.0) as u64;
    let (bins, over) = h.bins(lo as u64, hi as u64, width);
    let ymax = bins.iter().map(|b| b.2).max().unwrap_or(1).max(over).max(1) as f64 * 2.0;
    let us = |ns: f64| ns / 1e3;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .margin_right(30)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(us(lo)..us(hi), (0.5f64..ymax).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("us")
        .y_desc("count (log)")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(bins.iter().filter(|b| b.2 > 0).map(|&(a, b, c)| {
            Rectangle::new(
                [(us(a as f64), 0.5), (us(b as f64), c as f64)],
                BLUE.mix(0.6).filled(),
            )
        }))
        .map_err(err)?
        .label(format!("{} values; {} above the axis", p.count, over))
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], BLUE.mix(0.6).filled()));
    for m in markers {
        let c = m.color;
        chart
            .draw_series(LineSeries::new(
                vec![(us(m.ns), 0.5), (us(m.ns), ymax)],
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(m.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(err)?;
    into_place(path)
}

/// A percentile plot with log axes (HdrHistogram's usual view): x is
/// `1/(1-p)` labelled as percentiles, y the value in microseconds. One
/// line per named histogram.
pub fn percentiles(
    path: &Path,
    title: &str,
    series: &[(&str, &tauguard::histo::NsHistogram)],
) -> Result<()> {
    let tmp = partial(path);
    let root = SVGBackend::new(&tmp, (1000, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let curves: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(name, h)| {
            let pts = h
                .percentile_curve()
                .into_iter()
                .filter(|(q, _)| *q < 0.999_999)
                .map(|(q, v)| (1.0 / (1.0 - q), (v as f64 / 1e3).max(1e-3)))
                .collect();
            (*name, pts)
        })
        .collect();
    let ymax = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|v| v.1))
        .fold(1.0, f64::max)
        * 2.0;
    let ymin = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|v| v.1))
        .fold(ymax, f64::min)
        .max(1e-3)
        / 2.0;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .margin_right(40)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((1f64..1e6f64).log_scale(), (ymin..ymax).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("us (log)")
        .x_label_formatter(&|v| match v.log10().round() as usize {
            0 => "p0".into(),
            1 => "p90".into(),
            n => format!("p99{}{}", if n > 2 { "." } else { "" }, "9".repeat(n - 2)),
        })
        .draw()
        .map_err(err)?;
    let colors = [
        BLUE,
        RED,
        GREEN,
        MAGENTA,
        CYAN,
        BLACK,
        RGBColor(200, 120, 0),
    ];
    for (i, (name, pts)) in curves.into_iter().enumerate() {
        let c = colors[i % colors.len()];
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(err)?
            .label(name.to_string())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present().map_err(err)?;
    into_place(path)
}

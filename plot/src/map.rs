//! The design-space map as a picture: one rectangle per cell, colored by
//! the innermost set it kept at every plant step, with the theorem's
//! `tau*` and the `tau + delay = tau*` line where the axes allow them.

use std::path::Path;

use plotters::prelude::*;
use tauguard::map::{Axis, Cell, Knob};

use super::{drawn, err, Skipped};

const KEPT_DIV4: RGBColor = RGBColor(46, 160, 67);
const KEPT_DIV34: RGBColor = RGBColor(230, 200, 40);
const KEPT_BARRIER: RGBColor = RGBColor(240, 130, 30);
const LEFT_BARRIER: RGBColor = RGBColor(200, 40, 40);

/// Draw `cells` of `x` by `y` to `path` (SVG). `tau_star` is the base
/// scenario's (drawn when the x axis is tau and y is not c1, eps or dbar,
/// which move it). On failure (a full disk) nothing is left behind.
pub fn map(
    path: &Path,
    title: &str,
    x: &Axis,
    y: &Axis,
    cells: &[Cell],
    tau_star: Option<f64>,
) -> Result<(), Skipped> {
    drawn(path, |tmp| draw(tmp, path, title, x, y, cells, tau_star))
}

/// [`map`] into `tmp`, its errors naming `path`.
fn draw(
    tmp: &Path,
    path: &Path,
    title: &str,
    x: &Axis,
    y: &Axis,
    cells: &[Cell],
    tau_star: Option<f64>,
) -> Result<(), Skipped> {
    let half = |a: &Axis| {
        if a.n > 1 {
            0.5 * (a.hi - a.lo) / (a.n - 1) as f64
        } else {
            0.5 * a.lo.abs().max(1e-12)
        }
    };
    let (hx, hy) = (half(x), half(y));
    let root = SVGBackend::new(tmp, (1120, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(err(path))?;
    let (plot_area, legend_area) = root.split_horizontally(800);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((x.lo - hx)..(x.hi + hx), (y.lo - hy)..(y.hi + hy))
        .map_err(err(path))?;
    let unit = |k: Knob| match k {
        Knob::Tau => "tau (s)",
        Knob::Stretch => "stretch (fraction of tau*)",
        Knob::Delay => "delay (fraction of tau*)",
        Knob::C1 => "c1",
        Knob::Eps => "eps",
        Knob::Dbar => "dbar",
        Knob::X0 => "x0",
    };
    chart
        .configure_mesh()
        .x_labels(8)
        .y_labels(8)
        .x_desc(unit(x.knob))
        .y_desc(unit(y.knob))
        .x_label_formatter(&|v| format!("{v:.3e}"))
        .y_label_formatter(&|v| format!("{v:.3}"))
        .draw()
        .map_err(err(path))?;
    chart
        .draw_series(cells.iter().map(|c| {
            let color = if c.div4 {
                KEPT_DIV4
            } else if c.div34 {
                KEPT_DIV34
            } else if c.barrier {
                KEPT_BARRIER
            } else {
                LEFT_BARRIER
            };
            Rectangle::new(
                [(c.x - hx, c.y - hy), (c.x + hx, c.y + hy)],
                color.mix(0.85).filled(),
            )
        }))
        .map_err(err(path))?;
    let mut legend: Vec<(String, RGBColor)> = vec![
        ("Div 4 kept at every step".into(), KEPT_DIV4),
        ("Div 3 u Div 4 kept, Div 4 left".into(), KEPT_DIV34),
        ("barrier kept, Div 3 u Div 4 left".into(), KEPT_BARRIER),
        ("barrier left".into(), LEFT_BARRIER),
    ];
    let moves_tau_star = matches!(y.knob, Knob::C1 | Knob::Eps | Knob::Dbar);
    if let (Some(ts), Knob::Tau, false) = (tau_star, x.knob, moves_tau_star) {
        let (y0, y1) = (y.lo - hy, y.hi + hy);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(ts, y0), (ts, y1)],
                BLACK.stroke_width(3),
            )))
            .map_err(err(path))?;
        legend.push((
            format!("tau* = {ts:.4e} s (the theorem, zero delay)"),
            BLACK,
        ));
        if y.knob == Knob::Delay {
            // tau + delay tau* = tau*: delay = 1 - tau/tau*.
            let pts: Vec<(f64, f64)> = (0..=50)
                .map(|i| x.lo - hx + (x.hi - x.lo + 2.0 * hx) * f64::from(i) / 50.0)
                .map(|t| (t, 1.0 - t / ts))
                .filter(|&(_, d)| d >= y0 && d <= y1)
                .collect();
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, BLACK.stroke_width(1)))
                .map_err(err(path))?;
            legend.push(("tau + delay = tau* (not a criterion)".into(), BLACK));
        }
    }
    for (i, (text, color)) in legend.iter().enumerate() {
        let yy = 40 + 24 * i as i32;
        legend_area
            .draw(&Rectangle::new([(4, yy - 6), (24, yy + 6)], color.filled()))
            .map_err(err(path))?;
        legend_area
            .draw(&Text::new(text.clone(), (30, yy - 7), ("sans-serif", 13)))
            .map_err(err(path))?;
    }
    root.present().map_err(err(path))
}

//! SVG plots of a run: x(t) over the division bands with the barrier (each
//! set's first exit marked, the holds above tau* shaded), u(t) with the
//! actuator limits +-c1 (the watchdog's safe intervals shaded), the hold,
//! age and period histograms with tau and tau* (and a zoom of one bin per
//! plant step), and latency percentile curves with tau*.
//!
//! A plot never hangs and never fails a command: every axis range is
//! checked (finite, drawable) before plotters sees it, tick counts are
//! fixed, and a plot that cannot be drawn is skipped with a warning naming
//! its file. The legend sits in a column right of the data.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use tauguard::report::RunReport;
use tauguard::rows::{SampleRecord, TrajectoryPoint};
use tauguard::Scenario;

pub mod map;
pub mod region;

pub use plotters::style::{RGBColor, RED};

/// Why a plot was skipped: one line naming its file.
pub type Skipped = String;

fn err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> Skipped + '_ {
    move |e| format!("{} not drawn: {e:?}", path.display())
}

/// Where a plot is drawn before [`into_place`] renames it to `path`, so a
/// crash never leaves half a plot under the final name; `path` is noted in
/// its run folder's manifest first (what `--force` may remove).
fn partial(path: &Path) -> std::path::PathBuf {
    tauguard::files::note(path);
    tauguard::files::partial(path)
}

/// Sync the drawn plot and rename it into place.
fn into_place(path: &Path) -> Result<(), Skipped> {
    let tmp = tauguard::files::partial(path);
    std::fs::File::open(&tmp)
        .and_then(|f| {
            // plotters created it under the umask: the records' mode instead.
            f.set_permissions(tauguard::files::Sharing::current().permissions())?;
            f.sync_all()
        })
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            format!("writing {}: {e}", path.display())
        })
}

/// Draw with `f` into `path`'s temporary file and rename it into place; on
/// failure nothing is left behind.
fn drawn(path: &Path, f: impl FnOnce(&Path) -> Result<(), Skipped>) -> Result<(), Skipped> {
    // Never over a file tauguard did not write (tauguard::run_folder).
    if !tauguard::run_folder::may_overwrite(path) {
        return Err(format!(
            "{} not drawn: a file tauguard did not write is there (not overwritten)",
            path.display()
        ));
    }
    let tmp = partial(path);
    match f(&tmp) {
        Ok(()) => into_place(path),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// The largest magnitude an axis may reach: beyond it plotters' tick
/// arithmetic overflows (and used to loop).
const AXIS_LIMIT: f64 = 1e150;

/// A drawable axis range: finite, within [`AXIS_LIMIT`], and not empty (an
/// empty one is widened around its value).
pub fn axis(what: &str, lo: f64, hi: f64) -> Result<(f64, f64), String> {
    if !(lo.is_finite() && hi.is_finite()) || lo.abs() > AXIS_LIMIT || hi.abs() > AXIS_LIMIT {
        return Err(format!(
            "the {what} axis would span {lo:e}..{hi:e}, which cannot be drawn (at most +-{AXIS_LIMIT:e})"
        ));
    }
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let mid = 0.5 * (lo + hi);
    let least = (mid.abs() * 1e-9).max(1e-300);
    if hi - lo < least {
        return Ok((mid - least, mid + least));
    }
    Ok((lo, hi))
}

/// A tick label for a value on an axis spanning `span`: zero as `0`, a
/// precision that tells neighbouring ticks apart, no `-5.551e-17`.
pub fn tick(v: f64, span: f64) -> String {
    let step = (span / 8.0).abs().max(f64::MIN_POSITIVE);
    if v.abs() < step * 1e-6 {
        return "0".into();
    }
    let mag = v.abs().max(step);
    if !(1e-3..1e5).contains(&mag) {
        let digits = ((mag / step).log10().ceil().max(0.0) as usize).min(6);
        format!("{v:.digits$e}")
    } else {
        let decimals = (-(step.log10().floor()) as i32).clamp(0, 9) as usize;
        format!("{v:.decimals$}")
    }
}

/// A tick label on a log axis: `0.001`, `0.1`, `10`, `1e5`.
pub fn log_tick(v: f64) -> String {
    if !(1e-3..1e5).contains(&v.abs()) {
        return format!("{v:.0e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// What the plots say beyond the samples: the run's name for titles, each
/// set's first exit, the holds above tau*, the watchdog's safe intervals.
#[derive(Debug, Clone, Default)]
pub struct Context {
    /// Scenario name.
    pub scenario: String,
    /// Mode name.
    pub mode: String,
    /// Run id, when launched.
    pub run_id: Option<String>,
    /// `(set, t)` of each set's first exit.
    pub first_exits: Vec<(String, f64)>,
    /// Time intervals during which a hold was above tau* (merged).
    pub over_tau_star: Vec<(f64, f64)>,
    /// Time intervals under the watchdog's safe command.
    pub safe: Vec<(f64, f64)>,
}

/// Rows of a small CSV of a run folder, by column name (empty when absent).
fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let Ok(text) = std::fs::read_to_string(path) else {
        return (Vec::new(), Vec::new());
    };
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// Merge intervals closer than `gap` (sorted by start).
fn merged(mut v: Vec<(f64, f64)>, gap: f64) -> Vec<(f64, f64)> {
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (a, b) in v {
        match out.last_mut() {
            Some(last) if a <= last.1 + gap => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

impl Context {
    /// The context of the run folder `dir` of `scn` and its report.
    pub fn of_run(dir: &Path, scn: &Scenario, report: &RunReport) -> Context {
        let h = scn.plant.h;
        let t_end = report.summary.plant_steps as f64 * h;
        let gap = t_end.max(scn.duration) / 2000.0;
        let mut first_exits: Vec<(String, f64)> = Vec::new();
        let (hd, rows) = csv_rows(&dir.join("excursions.csv"));
        let col = |n: &str| hd.iter().position(|c| c == n);
        if let (Some(lc), Some(tc)) = (col("level"), col("t")) {
            for r in &rows {
                let (Some(level), Some(t)) = (r.get(lc), r.get(tc).and_then(|t| t.parse().ok()))
                else {
                    continue;
                };
                let name = match level.as_str() {
                    "barrier" => "barrier",
                    "div34" => "Div 3 u Div 4",
                    _ => "Div 4",
                };
                if !first_exits.iter().any(|(n, _)| n == name) {
                    first_exits.push((name.to_string(), t));
                }
            }
        }
        let mut over = Vec::new();
        if let Some(ts) = scn.tau_star() {
            let (hd, rows) = csv_rows(&dir.join("violations.csv"));
            let col = |n: &str| hd.iter().position(|c| c == n);
            if let (Some(tc), Some(hc)) = (col("t"), col("hold_steps")) {
                for r in &rows {
                    let t: Option<f64> = r.get(tc).and_then(|v| v.parse().ok());
                    let hold: Option<f64> = r.get(hc).and_then(|v| v.parse().ok());
                    if let (Some(t), Some(hold)) = (t, hold) {
                        over.push(((t - hold * h + ts).min(t), t));
                    }
                }
            }
        }
        let mut safe = Vec::new();
        if report.watchdog.engaged > 0 {
            if let Ok(timing) = tauguard::rows::read_timing(&dir.join("timing.csv")) {
                use tauguard::rows::Status;
                let mut effects: Vec<u64> = timing
                    .iter()
                    .filter(|r| matches!(r.status, Status::Applied | Status::Final))
                    .map(|r| r.effect_step)
                    .collect();
                effects.sort_unstable();
                for w in timing.iter().filter(|r| r.status == Status::Watchdog) {
                    let i = effects.partition_point(|&e| e < w.effect_step);
                    let back = effects
                        .get(i)
                        .copied()
                        .unwrap_or(report.summary.plant_steps);
                    safe.push((w.effect_step as f64 * h, back as f64 * h));
                }
            }
        }
        Context {
            scenario: scn.name.clone(),
            mode: report.summary.mode.to_string(),
            run_id: report.run_id.clone(),
            first_exits,
            over_tau_star: merged(over, gap),
            safe: merged(safe, gap),
        }
    }

    /// A plot's title: `what`, with the scenario, mode and run id.
    pub fn title(&self, what: &str) -> String {
        match &self.run_id {
            Some(id) => format!("{} ({}, run {id}): {what}", self.scenario, self.mode),
            None => format!("{} ({}): {what}", self.scenario, self.mode),
        }
    }
}

/// A legend entry: a label and how its mark looks.
struct Entry {
    label: String,
    color: RGBColor,
    filled: bool,
}

/// The legend column right of the data.
fn legend(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    entries: &[Entry],
) -> Result<(), String> {
    let style = ("sans-serif", 14).into_font().color(&BLACK);
    for (i, e) in entries.iter().enumerate() {
        let y = 60 + i as i32 * 22;
        let mark: Box<dyn Fn() -> Result<(), String>> = if e.filled {
            Box::new(|| {
                area.draw(&Rectangle::new(
                    [(8, y - 6), (28, y + 6)],
                    e.color.mix(0.6).filled(),
                ))
                .map_err(|x| format!("{x:?}"))
            })
        } else {
            Box::new(|| {
                area.draw(&PathElement::new(
                    vec![(8, y), (28, y)],
                    e.color.stroke_width(2),
                ))
                .map_err(|x| format!("{x:?}"))
            })
        };
        mark()?;
        area.draw(&Text::new(e.label.clone(), (34, y - 7), style.clone()))
            .map_err(|x| format!("{x:?}"))?;
    }
    Ok(())
}

/// The linear time-by-value chart of the run plots.
type RunChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn hline(chart: &mut RunChart<'_, '_>, y: f64, t_end: f64, color: RGBColor) -> Result<(), String> {
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, y), (t_end, y)],
            8,
            5,
            color.stroke_width(2),
        ))
        .map(|_| ())
        .map_err(|e| format!("{e:?}"))
}

/// Marks at the frame's edge where values were clipped: up to 200.
fn off_scale(chart: &mut RunChart<'_, '_>, clipped: &[(f64, f64)]) -> Result<(), String> {
    let stride = (clipped.len() / 200).max(1);
    chart
        .draw_series(
            clipped
                .iter()
                .step_by(stride)
                .map(|&(t, y)| TriangleMarker::new((t, y), 5, MAGENTA.filled())),
        )
        .map(|_| ())
        .map_err(|e| format!("{e:?}"))
}

const W: u32 = 1200;
const LEGEND: u32 = 260;

/// `x.svg`: the trajectory envelope with Div 4, Div 3, Div 2 shaded and the
/// barrier `+-eps` dashed; `zoom` frames the barrier whatever the state did.
pub fn state(
    path: &Path,
    scn: &Scenario,
    traj: &[TrajectoryPoint],
    zoom: bool,
    ctx: &Context,
) -> Result<(), Skipped> {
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
    let named = |e: String| format!("{} not drawn: {e}", path.display());
    let (ylo, yhi) = axis("x", ylo, yhi).map_err(named)?;
    let (_, t_end) = axis("t", 0.0, t_end).map_err(named)?;
    drawn(path, |tmp| {
        let e = |x: String| format!("{} not drawn: {x}", path.display());
        let root = SVGBackend::new(tmp, (W, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(err(path))?;
        let (left, right) = root.split_horizontally(W - LEGEND);
        let title = ctx.title(&format!(
            "x(t), every plant step (envelope){}",
            if zoom { ", near the barrier" } else { "" }
        ));
        let mut chart = ChartBuilder::on(&left)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..t_end, ylo..yhi)
            .map_err(err(path))?;
        let (xs, ys) = (t_end, yhi - ylo);
        chart
            .configure_mesh()
            .x_labels(8)
            .y_labels(8)
            .x_desc("t [s]")
            .y_desc("x [plant state]")
            .x_label_formatter(&|v| tick(*v, xs))
            .y_label_formatter(&|v| tick(*v, ys))
            .draw()
            .map_err(err(path))?;
        let mut entries = Vec::new();
        for &(a, b) in &ctx.over_tau_star {
            chart
                .draw_series([Rectangle::new(
                    [(a, ylo), (b.max(a + t_end * 1e-4), yhi)],
                    RGBColor(255, 120, 120).mix(0.35).filled(),
                )])
                .map_err(err(path))?;
        }
        if !ctx.over_tau_star.is_empty() {
            entries.push(Entry {
                label: "hold above tau* (open)".into(),
                color: RGBColor(255, 120, 120),
                filled: true,
            });
        }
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
                let (a, b) = (a.clamp(ylo, yhi), b.clamp(ylo, yhi));
                let style = color.mix(0.5).filled();
                chart
                    .draw_series([
                        Rectangle::new([(0.0, a), (t_end, b)], style),
                        Rectangle::new(
                            [(0.0, (-b).clamp(ylo, yhi)), (t_end, (-a).clamp(ylo, yhi))],
                            style,
                        ),
                    ])
                    .map_err(err(path))?;
                entries.push(Entry {
                    label: label.into(),
                    color,
                    filled: true,
                });
            }
        }
        for y in [scn.eps, -scn.eps] {
            if (ylo..=yhi).contains(&y) {
                hline(&mut chart, y, t_end, RED).map_err(e)?;
            }
        }
        entries.push(Entry {
            label: "barrier +-eps".into(),
            color: RED,
            filled: false,
        });
        let mut clipped = Vec::new();
        let mut clip = |t: f64, v: f64| {
            let c = v.clamp(ylo, yhi);
            if c != v || !v.is_finite() {
                clipped.push((t, if v > 0.0 || v.is_nan() { yhi } else { ylo }));
            }
            if v.is_finite() {
                c
            } else {
                yhi
            }
        };
        let upper: Vec<(f64, f64)> = traj.iter().map(|p| (p.t, clip(p.t, p.x_max))).collect();
        let lower: Vec<(f64, f64)> = traj.iter().map(|p| (p.t, clip(p.t, p.x_min))).collect();
        chart
            .draw_series(LineSeries::new(upper, BLUE.mix(0.5)))
            .map_err(err(path))?;
        chart
            .draw_series(LineSeries::new(lower, BLUE.mix(0.5)))
            .map_err(err(path))?;
        entries.push(Entry {
            label: "x(t) min/max".into(),
            color: BLUE,
            filled: false,
        });
        if !clipped.is_empty() {
            off_scale(&mut chart, &clipped).map_err(e)?;
            entries.push(Entry {
                label: "off scale (clipped)".into(),
                color: MAGENTA,
                filled: true,
            });
        }
        let colors = [
            RGBColor(180, 0, 0),
            RGBColor(200, 100, 0),
            RGBColor(120, 0, 160),
        ];
        for (i, (set, t)) in ctx.first_exits.iter().enumerate() {
            let c = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    vec![(*t, ylo), (*t, yhi)],
                    c.stroke_width(2),
                ))
                .map_err(err(path))?;
            entries.push(Entry {
                label: format!("first exit: {set}, t = {t:.6} s"),
                color: c,
                filled: false,
            });
        }
        legend(&right, &entries).map_err(e)?;
        root.present().map_err(err(path))
    })
}

/// The input the plant applied, as `(from, to, u)` seconds: each sample's
/// `u_k` over its hold, split where the watchdog's safe command was in
/// force (`safe`, sorted intervals).
pub fn applied_input(
    samples: &[SampleRecord],
    safe: &[(f64, f64)],
    safe_u: f64,
    h: f64,
) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::with_capacity(samples.len() + 2 * safe.len());
    let mut w = 0;
    for s in samples {
        let (mut a, b) = (s.t, s.t + s.steps as f64 * h);
        while a < b {
            // The safe intervals that end after a.
            while w < safe.len() && safe[w].1 <= a {
                w += 1;
            }
            match safe.get(w) {
                Some(&(sa, sb)) if sa < b => {
                    if sa > a {
                        out.push((a, sa, s.u));
                    }
                    let e = sb.min(b);
                    out.push((sa.max(a), e, safe_u));
                    a = e;
                }
                _ => {
                    out.push((a, b, s.u));
                    a = b;
                }
            }
        }
    }
    out
}

/// `u.svg`: the input the plant applied, with `+-c1`.
pub fn command(
    path: &Path,
    scn: &Scenario,
    samples: &[SampleRecord],
    ctx: &Context,
) -> Result<(), Skipped> {
    let t_end = samples
        .last()
        .map_or(scn.duration, |s| s.t + s.steps as f64 * scn.plant.h)
        .max(1e-12);
    let umax = samples
        .iter()
        .map(|s| s.u.abs())
        .filter(|u| u.is_finite())
        .fold(0.0, f64::max);
    let c1 = scn.c1.unwrap_or(umax);
    let lim = (1.15 * c1)
        .max(1e-9)
        .max(umax.min(10.0 * c1.max(1e-9)) * 1.05);
    let named = |e: String| format!("{} not drawn: {e}", path.display());
    let (ylo, yhi) = axis("u", -lim, lim).map_err(named)?;
    let (_, t_end) = axis("t", 0.0, t_end).map_err(named)?;
    drawn(path, |tmp| {
        let e = |x: String| format!("{} not drawn: {x}", path.display());
        let root = SVGBackend::new(tmp, (W, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(err(path))?;
        let (left, right) = root.split_horizontally(W - LEGEND);
        let mut chart = ChartBuilder::on(&left)
            .caption(ctx.title("u(t), zero-order hold"), ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..t_end, ylo..yhi)
            .map_err(err(path))?;
        let (xs, ys) = (t_end, yhi - ylo);
        chart
            .configure_mesh()
            .x_labels(8)
            .y_labels(8)
            .x_desc("t [s]")
            .y_desc("u [command]")
            .x_label_formatter(&|v| tick(*v, xs))
            .y_label_formatter(&|v| tick(*v, ys))
            .draw()
            .map_err(err(path))?;
        let mut entries = Vec::new();
        for &(a, b) in &ctx.safe {
            chart
                .draw_series([Rectangle::new(
                    [(a, ylo), (b.max(a + t_end * 1e-4), yhi)],
                    RGBColor(120, 120, 255).mix(0.3).filled(),
                )])
                .map_err(err(path))?;
        }
        if !ctx.safe.is_empty() {
            entries.push(Entry {
                label: format!("watchdog: safe u = {}", scn.safe_command),
                color: RGBColor(120, 120, 255),
                filled: true,
            });
        }
        if let Some(c1) = scn.c1 {
            for y in [c1, -c1] {
                hline(&mut chart, y, t_end, RED).map_err(e)?;
            }
            entries.push(Entry {
                label: "+-c1".into(),
                color: RED,
                filled: false,
            });
        }
        // The input the plant applied: u_k over its hold, the watchdog's
        // safe command where it was in force; thinned to ~4000 stairs so
        // the SVG stays small.
        let applied = applied_input(samples, &ctx.safe, scn.safe_command, scn.plant.h);
        let stride = (applied.len() / 4000).max(1);
        let mut pts = Vec::with_capacity(2 * applied.len() / stride + 2);
        let mut clipped = Vec::new();
        for (i, &(t0, _, uv)) in applied.iter().enumerate().step_by(stride) {
            let t1 = applied[(i + stride - 1).min(applied.len() - 1)].1;
            let u = if uv.is_finite() {
                uv.clamp(-lim, lim)
            } else {
                lim
            };
            if u != uv {
                clipped.push((t0, if uv > 0.0 || uv.is_nan() { yhi } else { ylo }));
            }
            pts.push((t0, u));
            pts.push((t1, u));
        }
        chart
            .draw_series(LineSeries::new(pts, BLUE.stroke_width(1)))
            .map_err(err(path))?;
        entries.push(Entry {
            label: "u applied (u_k held; safe u under the watchdog)".into(),
            color: BLUE,
            filled: false,
        });
        if !clipped.is_empty() {
            off_scale(&mut chart, &clipped).map_err(e)?;
            entries.push(Entry {
                label: "off scale (clipped)".into(),
                color: MAGENTA,
                filled: true,
            });
        }
        legend(&right, &entries).map_err(e)?;
        root.present().map_err(err(path))
    })
}

/// Draw both run plots into `dir`; returns a warning for each plot that
/// could not be drawn (none fails the command).
pub fn run_plots(
    dir: &Path,
    scn: &Scenario,
    samples: &[SampleRecord],
    traj: &[TrajectoryPoint],
    ctx: &Context,
) -> Vec<Skipped> {
    let mut skipped = Vec::new();
    skipped.extend(state(&dir.join("x.svg"), scn, traj, false, ctx).err());
    let far = traj
        .iter()
        .any(|p| p.x_min.abs().max(p.x_max.abs()) > 20.0 * scn.eps);
    if far {
        skipped.extend(state(&dir.join("x-zoom.svg"), scn, traj, true, ctx).err());
    }
    skipped.extend(command(&dir.join("u.svg"), scn, samples, ctx).err());
    skipped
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
/// view), in microseconds, with vertical markers (tau, tau*). With
/// `step_ns`, a zoom around the markers with one bin per plant step (each
/// bin centred on a whole number of steps), so tau and tau* one step apart
/// are two bins.
pub fn histogram(
    path: &Path,
    title: &str,
    h: &tauguard::histo::NsHistogram,
    markers: &[Marker],
    step_ns: Option<f64>,
) -> Result<(), Skipped> {
    let p = h.percentiles();
    let (lo, hi, width) = match step_ns {
        Some(step) if step >= 1.0 => {
            let mlo = markers.iter().map(|m| m.ns).fold(f64::INFINITY, f64::min);
            let mhi = markers
                .iter()
                .map(|m| m.ns)
                .fold(f64::NEG_INFINITY, f64::max);
            let (mlo, mhi) = if mlo.is_finite() {
                (mlo, mhi)
            } else {
                (p.p50 as f64, p.p50 as f64)
            };
            let lo = ((mlo / step).round() - 6.0).max(0.0) * step - step / 2.0;
            let hi = ((mhi / step).round() + 6.0) * step + step / 2.0;
            (lo.max(0.0), hi, step)
        }
        _ => {
            // Frame the body (up to p99.9) and the markers: the tail beyond
            // is counted in the legend ("above the axis"). Markers closer
            // than 2% of the frame (tau = 0.997 tau*) would draw as one
            // line: the frame then narrows around them, as the zoom.
            let mut lo = p.min as f64;
            let mut hi = (p.p999 as f64).max(p.p50 as f64 * 1.2);
            for m in markers {
                lo = lo.min(m.ns);
                hi = hi.max(1.1 * m.ns);
            }
            let ns: Vec<f64> = markers.iter().map(|m| m.ns).collect();
            let closest = ns
                .iter()
                .enumerate()
                .flat_map(|(i, a)| ns[i + 1..].iter().map(move |b| (a - b).abs()))
                .fold(f64::INFINITY, f64::min);
            if closest.is_finite() && closest > 0.0 && closest < 0.02 * (hi - lo) {
                let mid = ns.iter().sum::<f64>() / ns.len() as f64;
                let half = (ns.iter().map(|v| (v - mid).abs()).fold(0.0, f64::max) * 4.0)
                    .max(closest * 10.0);
                lo = (mid - half).max(0.0);
                hi = mid + half;
            }
            let span = (hi - lo).max(1000.0);
            (
                (lo - 0.05 * span).max(0.0),
                hi + 0.05 * span,
                (span / 200.0).max(1.0),
            )
        }
    };
    let named = |e: String| format!("{} not drawn: {e}", path.display());
    let (lo, hi) = axis("value", lo, hi).map_err(named)?;
    if (hi - lo) / width > 100_000.0 {
        return Err(named(format!("{} bins", (hi - lo) / width)));
    }
    let (bins, over) = h.bins(lo as u64, hi as u64, width as u64);
    let below: u64 = h
        .inner()
        .iter_recorded()
        .filter(|v| (v.value_iterated_to() as f64) < lo)
        .map(|v| v.count_at_value())
        .sum();
    let ymax = bins.iter().map(|b| b.2).max().unwrap_or(1).max(over).max(1) as f64 * 2.0;
    let us = |ns: f64| ns / 1e3;
    drawn(path, |tmp| {
        let e = |x: String| format!("{} not drawn: {x}", path.display());
        let root = SVGBackend::new(tmp, (W, 540)).into_drawing_area();
        root.fill(&WHITE).map_err(err(path))?;
        let (left, right) = root.split_horizontally(W - LEGEND);
        let mut chart = ChartBuilder::on(&left)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .margin_right(20)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(us(lo)..us(hi), (0.5f64..ymax).log_scale())
            .map_err(err(path))?;
        let xs = us(hi - lo);
        chart
            .configure_mesh()
            .x_labels(10)
            .y_labels(6)
            .x_desc("value [us]")
            .y_desc("count (log)")
            .x_label_formatter(&|v| tick(*v, xs))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(err(path))?;
        // In the zoom, the first bin holds only its own step (what lies
        // below the frame is counted apart).
        let first_extra = if step_ns.is_some() { below } else { 0 };
        chart
            .draw_series(bins.iter().enumerate().filter_map(|(i, &(a, b, c))| {
                let c = if i == 0 {
                    c.saturating_sub(first_extra)
                } else {
                    c
                };
                (c > 0).then(|| {
                    Rectangle::new(
                        [(us(a as f64), 0.5), (us(b as f64), c as f64)],
                        BLUE.mix(0.6).filled(),
                    )
                })
            }))
            .map_err(err(path))?;
        let mut entries = vec![Entry {
            label: format!("{} values", p.count),
            color: BLUE,
            filled: true,
        }];
        if over > 0 {
            chart
                .draw_series([TriangleMarker::new(
                    (us(hi), over as f64),
                    7,
                    MAGENTA.filled(),
                )])
                .map_err(err(path))?;
            entries.push(Entry {
                label: format!("{over} above the axis (off scale)"),
                color: MAGENTA,
                filled: true,
            });
        }
        if step_ns.is_some() && below > 0 {
            entries.push(Entry {
                label: format!("{below} below the axis"),
                color: MAGENTA,
                filled: true,
            });
        }
        for m in markers {
            let c = m.color;
            chart
                .draw_series(LineSeries::new(
                    vec![(us(m.ns), 0.5), (us(m.ns), ymax)],
                    c.stroke_width(2),
                ))
                .map_err(err(path))?;
            entries.push(Entry {
                label: m.label.clone(),
                color: c,
                filled: false,
            });
        }
        legend(&right, &entries).map_err(e)?;
        root.present().map_err(err(path))
    })
}

/// [`percentiles_with`] without a tau* line, failing as an error (the
/// benchmarks' plots).
pub fn percentiles(
    path: &Path,
    title: &str,
    series: &[(&str, &tauguard::histo::NsHistogram)],
) -> anyhow::Result<()> {
    percentiles_with(path, title, series, None).map_err(anyhow::Error::msg)
}

/// A percentile plot with log axes (HdrHistogram's usual view): x is
/// `1/(1-p)` labelled as percentiles, y the value in microseconds. One
/// line per named histogram, and `tau*` (ns) as a horizontal line.
pub fn percentiles_with(
    path: &Path,
    title: &str,
    series: &[(&str, &tauguard::histo::NsHistogram)],
    tau_star_ns: Option<f64>,
) -> Result<(), Skipped> {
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
    let ts_us = tau_star_ns
        .map(|t| t / 1e3)
        .filter(|t| t.is_finite() && *t > 0.0);
    let ymax = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|v| v.1))
        .chain(ts_us)
        .fold(1.0, f64::max)
        * 2.0;
    let ymin = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|v| v.1))
        .chain(ts_us)
        .fold(ymax, f64::min)
        .max(1e-3)
        / 2.0;
    let named = |e: String| format!("{} not drawn: {e}", path.display());
    let (ymin, ymax) = axis("latency", ymin, ymax).map_err(named)?;
    drawn(path, |tmp| {
        let e = |x: String| format!("{} not drawn: {x}", path.display());
        let root = SVGBackend::new(tmp, (W, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(err(path))?;
        let (left, right) = root.split_horizontally(W - LEGEND);
        let mut chart = ChartBuilder::on(&left)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .margin_right(30)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d((1f64..1e6f64).log_scale(), (ymin..ymax).log_scale())
            .map_err(err(path))?;
        chart
            .configure_mesh()
            .x_labels(7)
            .y_labels(8)
            .x_desc("percentile")
            .y_desc("latency [us] (log)")
            .x_label_formatter(&|v| match v.log10().round() as usize {
                0 => "p0".into(),
                1 => "p90".into(),
                n => format!("p99{}{}", if n > 2 { "." } else { "" }, "9".repeat(n - 2)),
            })
            .y_label_formatter(&|v| log_tick(*v))
            .draw()
            .map_err(err(path))?;
        let colors = [
            BLUE,
            RGBColor(0, 150, 0),
            RGBColor(200, 120, 0),
            MAGENTA,
            CYAN,
            BLACK,
        ];
        let mut entries = Vec::new();
        for (i, (name, pts)) in curves.into_iter().enumerate() {
            let c = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(err(path))?;
            entries.push(Entry {
                label: name.to_string(),
                color: c,
                filled: false,
            });
        }
        if let Some(t) = ts_us {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(1.0, t), (1e6, t)],
                    8,
                    5,
                    RED.stroke_width(2),
                ))
                .map_err(err(path))?;
            entries.push(Entry {
                label: format!("tau* = {t:.2} us"),
                color: RED,
                filled: false,
            });
        }
        legend(&right, &entries).map_err(e)?;
        root.present().map_err(err(path))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_as_numbers() {
        assert_eq!(tick(-5.551e-17, 0.02), "0");
        assert_eq!(tick(0.005, 0.02), "0.005");
        assert_eq!(tick(1.5, 5.0), "1.5");
        assert_eq!(tick(2.0, 5.0), "2.0");
        assert!(tick(3e-6, 1e-5).contains('e'), "{}", tick(3e-6, 1e-5));
        assert_eq!(log_tick(0.001), "0.001");
        assert_eq!(log_tick(100.0), "100");
        assert_eq!(log_tick(1e5), "1e5");
        assert!(axis("x", 0.0, f64::INFINITY).is_err());
        assert!(axis("x", -1e308, 1e308).is_err());
        let (a, b) = axis("x", 1.0, 1.0).unwrap();
        assert!(a < 1.0 && b > 1.0);
    }

    fn sample(k: u64, t: f64, u: f64, steps: u64) -> SampleRecord {
        SampleRecord {
            k,
            t,
            x: 0.0,
            u,
            steps,
        }
    }

    #[test]
    fn the_applied_input_is_the_safe_command_where_the_watchdog_held_it() {
        // Three holds of 10 steps of 1 s; the watchdog held u = 0 from
        // 15 s to 22 s.
        let s = [
            sample(0, 0.0, 1.0, 10),
            sample(1, 10.0, 2.0, 10),
            sample(2, 20.0, 3.0, 10),
        ];
        let a = applied_input(&s, &[(15.0, 22.0)], 0.0, 1.0);
        assert_eq!(
            a,
            vec![
                (0.0, 10.0, 1.0),
                (10.0, 15.0, 2.0),
                (15.0, 20.0, 0.0),
                (20.0, 22.0, 0.0),
                (22.0, 30.0, 3.0)
            ]
        );
        assert_eq!(applied_input(&s, &[], 0.0, 1.0).len(), 3);
    }

    /// The x positions of the vertical polylines of `color` in an SVG.
    fn vertical_lines(svg: &str, color: &str) -> Vec<f64> {
        svg.lines()
            .filter(|l| l.contains("<polyline") && l.contains(color))
            .filter_map(|l| {
                let pts = l.split("points=\"").nth(1)?.split('"').next()?;
                let xy: Vec<(f64, f64)> = pts
                    .split_whitespace()
                    .filter_map(|p| {
                        let (x, y) = p.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect();
                (xy.len() == 2 && xy[0].0 == xy[1].0).then(|| xy[0].0)
            })
            .collect()
    }

    #[test]
    fn tau_and_tau_star_a_third_of_a_percent_apart_are_drawn_apart() {
        // samg1: every hold 138 us, tau = 138.0 us, tau* = 138.41 us.
        let mut h = tauguard::histo::NsHistogram::new();
        for _ in 0..1000 {
            h.record(138_000);
        }
        let dir = std::env::temp_dir().join(format!("tg-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("hold.svg");
        let markers = [
            Marker {
                label: "tau".into(),
                ns: 138_000.0,
                color: RGBColor(0, 150, 0),
            },
            Marker {
                label: "tau*".into(),
                ns: 138_410.0,
                color: RGBColor(200, 0, 0),
            },
        ];
        histogram(&path, "hold", &h, &markers, None).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        let a = vertical_lines(&svg, "#009600");
        let b = vertical_lines(&svg, "#C80000");
        assert_eq!((a.len(), b.len()), (1, 1), "{svg}");
        assert!(
            (a[0] - b[0]).abs() >= 20.0,
            "tau at x = {}, tau* at x = {}",
            a[0],
            b[0]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

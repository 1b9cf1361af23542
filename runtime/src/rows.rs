//! The rows of a run folder's CSV files, one type per file, each with its
//! header, its writer and (where another command reads it back) its parser.
//! Floats are written in Rust's shortest round-trip form, so a file holds
//! every bit. Columns added in a later records schema are appended, never
//! inserted ([`RECORDS_SCHEMA`]).

use std::fmt::Write as _;
use std::fs;
use std::io;
use std::path::Path;

pub use tauguard_core::monitor::{Component, Interval};
pub use tauguard_core::observe::TrajectoryPoint;

use crate::decimal::Line;
use crate::invariance::Level;

/// Version of the records' layout (CSV columns and `summary.json`). 1: the
/// first release; 2: period, delay and age columns in `timing.csv` and
/// `violations.csv`, timing in every mode, the typed `summary.json`; 3:
/// `provenance` in `summary.json`, `.hlog` files of one interval per second.
pub const RECORDS_SCHEMA: u32 = 3;

/// A record that is one CSV row.
pub trait CsvRow: Send + 'static {
    /// The file's header line (no newline).
    const HEADER: &'static str;
    /// Append the row, with its newline, to `out`.
    fn write_row(&self, out: &mut String);
}

/// One sample of the loop, as recorded in `samples.csv`: a command that was
/// applied, with the state it was computed from.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SampleRecord {
    /// Sample index.
    pub k: u64,
    /// Sample time `t_k`, seconds (the step of the sampled state times h).
    pub t: f64,
    /// Sampled state `x_k`.
    pub x: f64,
    /// Command `u_k`.
    pub u: f64,
    /// Plant steps the command was held for.
    pub steps: u64,
}

/// A `samples.csv` row with its division.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleRow(pub SampleRecord, pub Option<u8>);

impl CsvRow for SampleRow {
    const HEADER: &'static str = "k,t_k,x_k,u_k,division,steps";
    fn write_row(&self, out: &mut String) {
        let r = &self.0;
        let mut l = Line::new(out);
        l.u(r.k).f(r.t).f(r.x).f(r.u);
        match self.1 {
            Some(d) => l.u(u64::from(d)),
            None => l.s(""),
        };
        l.u(r.steps).end();
    }
}

/// A `trajectory.csv` row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow(pub TrajectoryPoint);

impl CsvRow for TrajectoryRow {
    const HEADER: &'static str = "t,x,x_min,x_max,u";
    fn write_row(&self, out: &mut String) {
        let p = &self.0;
        Line::new(out)
            .f(p.t)
            .f(p.x)
            .f(p.x_min)
            .f(p.x_max)
            .f(p.u)
            .end();
    }
}

/// What became of a command, as `timing.csv` says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// It took effect and was replaced by the next command.
    Applied,
    /// It arrived together with a newer one and never drove a step.
    Superseded,
    /// It was in force when the run ended.
    Final,
    /// The watchdog put the safe command in force (not a command row).
    Watchdog,
}

impl Status {
    /// Its name in `timing.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Status::Applied => "applied",
            Status::Superseded => "superseded",
            Status::Final => "final",
            Status::Watchdog => "watchdog",
        }
    }

    /// The status a `timing.csv` field names.
    pub fn parse(s: &str) -> Option<Status> {
        [
            Status::Applied,
            Status::Superseded,
            Status::Final,
            Status::Watchdog,
        ]
        .into_iter()
        .find(|st| st.name() == s)
    }
}

/// One `timing.csv` row: the plant's view of one command, in plant steps
/// (exact) and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingRow {
    /// Sample index.
    pub k: u64,
    /// What became of it.
    pub status: Status,
    /// Step of the sampled state (watchdog: the step it engaged).
    pub state_step: u64,
    /// First step the command drove (superseded: the step it was seen at).
    pub effect_step: u64,
    /// Hold, steps.
    pub hold_steps: u64,
    /// Hold, simulated ns.
    pub hold_ns: u64,
    /// Hold, wall ns (realtime; 0 in lockstep).
    pub hold_wall_ns: u64,
    /// Sample to actuation (the input delay), steps.
    pub actuation_steps: u64,
    /// Transport: controller publish to plant pick-up, ns (realtime).
    pub transport_ns: u64,
    /// Period to the next applied command's sample, steps (schema 2).
    pub period_steps: u64,
    /// Age of the sample when the command was replaced, steps (schema 2).
    pub age_steps: u64,
}

impl TimingRow {
    /// The delay, steps (the same as `actuation_steps`).
    pub fn delay_steps(&self) -> u64 {
        self.actuation_steps
    }
}

/// `steps` plant steps of `h` seconds in whole ns: `(steps h 1e9).round()`
/// to the bit, without libm's `round` (a call on the baseline x86-64
/// target, made several times per command on the plant's path).
#[inline]
pub fn steps_ns(steps: u64, h: f64) -> u64 {
    let x = steps as f64 * h * 1e9;
    // The cast truncates and saturates (NaN to 0); below 2^53 the fraction
    // `x - t` is exact, above it there is none.
    let t = x as u64;
    if x - t as f64 >= 0.5 {
        t.saturating_add(1)
    } else {
        t
    }
}

impl CsvRow for TimingRow {
    const HEADER: &'static str = "k,status,state_step,effect_step,hold_steps,hold_ns,hold_wall_ns,actuation_steps,transport_ns,period_steps,delay_steps,age_steps";
    fn write_row(&self, out: &mut String) {
        Line::new(out)
            .u(self.k)
            .s(self.status.name())
            .u(self.state_step)
            .u(self.effect_step)
            .u(self.hold_steps)
            .u(self.hold_ns)
            .u(self.hold_wall_ns)
            .u(self.actuation_steps)
            .u(self.transport_ns)
            .u(self.period_steps)
            .u(self.actuation_steps)
            .u(self.age_steps)
            .end();
    }
}

impl TimingRow {
    /// The row of a closed (or cut) command interval.
    pub fn of(i: &Interval, h: f64, hold_wall_ns: u64, transport_ns: u64) -> TimingRow {
        TimingRow {
            k: i.cmd.k.unwrap_or(0),
            status: if i.cut() {
                Status::Final
            } else {
                Status::Applied
            },
            state_step: i.cmd.sample_step,
            effect_step: i.cmd.effect_step,
            hold_steps: i.hold(),
            hold_ns: steps_ns(i.hold(), h),
            hold_wall_ns,
            actuation_steps: i.delay(),
            transport_ns,
            period_steps: i.period(),
            age_steps: i.age(),
        }
    }
}

/// One `violations.csv` row: a hold above `tau*`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViolationRow {
    /// Sample index of the command held too long; `None` for the safe
    /// command held from the start until the first command.
    pub k: Option<u64>,
    /// Simulated time at the end of the hold (or when the run ended), s.
    pub t: f64,
    /// The hold, steps.
    pub hold_steps: u64,
    /// The hold, simulated ns.
    pub hold_ns: u64,
    /// The state at the end of the hold.
    pub x: f64,
    /// Also above `1.1 tau`.
    pub over_1_1_tau: bool,
    /// Also above `2 tau`.
    pub over_2_tau: bool,
    /// The command's input delay, steps (schema 2).
    pub delay_steps: u64,
    /// Its period, steps (schema 2).
    pub period_steps: u64,
    /// Its age when replaced, steps (schema 2).
    pub age_steps: u64,
    /// The run ended while it was in force (schema 2).
    pub cut: bool,
}

impl ViolationRow {
    /// The row of an interval whose hold exceeded `tau*`.
    pub fn of(c: &tauguard_core::monitor::Closed, h: f64, x: f64) -> ViolationRow {
        let i = &c.interval;
        ViolationRow {
            k: i.cmd.k,
            t: i.end_step as f64 * h,
            hold_steps: i.hold(),
            hold_ns: steps_ns(i.hold(), h),
            x,
            over_1_1_tau: c.over_1_1_tau,
            over_2_tau: c.over_2_tau,
            delay_steps: i.delay(),
            period_steps: i.period(),
            age_steps: i.age(),
            cut: i.cut(),
        }
    }
}

impl CsvRow for ViolationRow {
    const HEADER: &'static str =
        "k,t,hold_steps,hold_ns,x,over_1_1_tau,over_2_tau,delay_steps,period_steps,age_steps,cut";
    fn write_row(&self, out: &mut String) {
        let k = self.k.map_or(String::new(), |k| k.to_string());
        let _ = writeln!(
            out,
            "{k},{},{},{},{},{},{},{},{},{},{}",
            self.t,
            self.hold_steps,
            self.hold_ns,
            self.x,
            self.over_1_1_tau,
            self.over_2_tau,
            self.delay_steps,
            self.period_steps,
            self.age_steps,
            self.cut
        );
    }
}

/// How an excursion is classified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Classification {
    /// The timing had left the theorem's premise (and the verified region)
    /// before it: the premise of the guarantee did not hold.
    AssumptionBroken,
    /// The timing was inside the theorem or the verified region (or the
    /// law has no known guarantee) and the state still left, on a plant
    /// side whose bounds tauguard cannot see: the plant does not obey the
    /// bounds the scenario declares, or (no guarantee) the cause is
    /// undecided.
    ModelError,
    /// The same on tauguard's own simulated plant, which keeps its bounds
    /// by construction: the controller's law did not keep the set.
    Controller,
}

impl Classification {
    /// The name used in CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Classification::AssumptionBroken => "assumption_broken",
            Classification::ModelError => "model_error",
            Classification::Controller => "controller",
        }
    }
}

/// The name of a level in the records.
pub fn level_name(l: Level) -> &'static str {
    match l {
        Level::Barrier => "barrier",
        Level::Div34 => "div34",
        Level::FinalSet => "final_set",
    }
}

/// One `excursions.csv` row: a plant step at which the state left a set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExcursionRow {
    /// Plant step at which the state left.
    pub step: u64,
    /// Its simulated time, s.
    pub t: f64,
    /// Which set it left.
    pub level: Level,
    /// The state.
    pub x: f64,
    /// The verdict on its cause.
    pub classification: Classification,
    /// Steps the command in effect had been held when it happened.
    pub open_hold_steps: u64,
    /// Age of that command's sample, steps (schema 2).
    pub open_age_steps: u64,
    /// The first sample that broke the theorem's premise before it, if any
    /// (schema 2; empty: none, `-` the initial safe hold).
    pub theorem_break: Option<(Option<u64>, Component)>,
    /// The longest period and delay measured before it, steps (schema 2).
    pub period_max_steps: u64,
    /// See `period_max_steps`.
    pub delay_max_steps: u64,
}

impl CsvRow for ExcursionRow {
    const HEADER: &'static str = "step,t,level,x,classification,open_hold_steps,open_age_steps,break_k,break_component,period_max_steps,delay_max_steps";
    fn write_row(&self, out: &mut String) {
        let (bk, bc) = match self.theorem_break {
            None => (String::new(), ""),
            Some((k, c)) => (
                k.map_or("-".to_string(), |k| k.to_string()),
                match c {
                    Component::Period => "period",
                    Component::Delay => "delay",
                },
            ),
        };
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.step,
            self.t,
            level_name(self.level),
            self.x,
            self.classification.name(),
            self.open_hold_steps,
            self.open_age_steps,
            bk,
            bc,
            self.period_max_steps,
            self.delay_max_steps
        );
    }
}

/// One `faults.csv` row: a fault injected at sample k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultRow {
    /// Sample index.
    pub k: u64,
    /// Plant step of the sample.
    pub step: u64,
    /// The faults.
    pub faults: crate::faults::SampleFaults,
}

impl CsvRow for FaultRow {
    const HEADER: &'static str = "k,step,stretch_steps,delay_steps,drop,duplicate,reorder";
    fn write_row(&self, out: &mut String) {
        let f = &self.faults;
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{}",
            self.k, self.step, f.stretch_steps, f.delay_steps, f.drop, f.duplicate, f.reorder
        );
    }
}

/// One `controller.csv` row of a realtime run: one sample index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRow {
    /// Sample index.
    pub k: u64,
    /// `sent`, or `missed` (skipped after an overrun).
    pub status: &'static str,
    /// Absolute deadline `t0 + k tau`, CLOCK_MONOTONIC ns.
    pub deadline_ns: u64,
    /// Actual wake-up, ns (0 when missed).
    pub wake_ns: u64,
    /// Wake-up to previous wake-up, ns (0 for the first).
    pub period_ns: u64,
    /// Wake-up minus deadline, ns.
    pub wake_latency_ns: u64,
    /// Age of the sampled state at wake-up, ns.
    pub staleness_ns: u64,
    /// Wake-up to publication of `u_k`, ns.
    pub compute_ns: u64,
    /// Plant step of the sampled state.
    pub state_step: u64,
    /// Sampled state.
    pub x: f64,
    /// Command.
    pub u: f64,
}

impl CsvRow for TickRow {
    const HEADER: &'static str =
        "k,status,deadline_ns,wake_ns,period_ns,wake_latency_ns,staleness_ns,compute_ns,state_step,x_k,u_k";
    fn write_row(&self, out: &mut String) {
        Line::new(out)
            .u(self.k)
            .s(self.status)
            .u(self.deadline_ns)
            .u(self.wake_ns)
            .u(self.period_ns)
            .u(self.wake_latency_ns)
            .u(self.staleness_ns)
            .u(self.compute_ns)
            .u(self.state_step)
            .f(self.x)
            .f(self.u)
            .end();
    }
}

/// A whole CSV file of `rows`.
pub fn csv<T: CsvRow>(rows: impl IntoIterator<Item = T>) -> String {
    let mut s = String::new();
    s.push_str(T::HEADER);
    s.push('\n');
    for r in rows {
        r.write_row(&mut s);
    }
    s
}

fn invalid(path: &Path, line: usize, what: &str) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidData,
        format!("{}:{line}: {what}", path.display()),
    )
}

/// The data lines of a CSV file with the expected header, each split into
/// exactly as many fields as the header has. A last line without its
/// newline (a row cut by a crash) is refused like any malformed row.
fn csv_lines(path: &Path, header: &str) -> io::Result<Vec<(usize, Vec<String>)>> {
    let text = fs::read_to_string(path)?;
    let mut lines = text.split_inclusive('\n');
    let first = lines.next().unwrap_or("");
    if first.trim_end_matches('\n') != header {
        return Err(invalid(path, 1, &format!("expected the header {header:?}")));
    }
    let width = header.split(',').count();
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let no = i + 2;
        let Some(line) = line.strip_suffix('\n') else {
            return Err(invalid(path, no, "the last row is cut (no newline)"));
        };
        let f: Vec<String> = line.split(',').map(str::to_string).collect();
        if f.len() != width {
            return Err(invalid(
                path,
                no,
                &format!("expected {width} fields, found {}", f.len()),
            ));
        }
        out.push((no, f));
    }
    Ok(out)
}

/// Parse `samples.csv` back (for comparisons, reports and replay).
pub fn read_samples(path: &Path) -> io::Result<Vec<SampleRecord>> {
    let mut out = Vec::new();
    for (no, f) in csv_lines(path, SampleRow::HEADER)? {
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| invalid(path, no, "bad number"))
        };
        out.push(SampleRecord {
            k: f[0].parse().map_err(|_| invalid(path, no, "bad k"))?,
            t: num(&f[1])?,
            x: num(&f[2])?,
            u: num(&f[3])?,
            steps: f[5].parse().map_err(|_| invalid(path, no, "bad steps"))?,
        });
    }
    Ok(out)
}

/// Parse `trajectory.csv` back (for plots and reports).
pub fn read_trajectory(path: &Path) -> io::Result<Vec<TrajectoryPoint>> {
    let mut out = Vec::new();
    for (no, f) in csv_lines(path, TrajectoryRow::HEADER)? {
        let v: Vec<f64> = f
            .iter()
            .map(|s| s.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| invalid(path, no, "bad number"))?;
        out.push(TrajectoryPoint {
            t: v[0],
            x: v[1],
            x_min: v[2],
            x_max: v[3],
            u: v[4],
        });
    }
    Ok(out)
}

/// Parse `timing.csv` back (replay, `check --from`). Reads schema-1 files
/// (without the period, delay and age columns) too.
pub fn read_timing(path: &Path) -> io::Result<Vec<TimingRow>> {
    let text = fs::read_to_string(path)?;
    let header = text.lines().next().unwrap_or("");
    let v1 = "k,status,state_step,effect_step,hold_steps,hold_ns,hold_wall_ns,actuation_steps,transport_ns";
    let schema1 = header == v1;
    let lines = csv_lines(path, if schema1 { v1 } else { TimingRow::HEADER })?;
    let mut out = Vec::with_capacity(lines.len());
    for (no, f) in lines {
        let num = |c: usize| {
            f[c].parse::<u64>()
                .map_err(|_| invalid(path, no, &format!("bad number {:?}", f[c])))
        };
        let status = Status::parse(&f[1])
            .ok_or_else(|| invalid(path, no, &format!("unknown status {:?}", f[1])))?;
        // The delay is written twice (actuation_steps, delay_steps): one
        // edited without the other is caught here, both by the reader's
        // `effect_step - state_step`.
        if !schema1 && num(7)? != num(10)? {
            return Err(invalid(
                path,
                no,
                &format!("actuation_steps {} but delay_steps {}", f[7], f[10]),
            ));
        }
        out.push(TimingRow {
            k: num(0)?,
            status,
            state_step: num(2)?,
            effect_step: num(3)?,
            hold_steps: num(4)?,
            hold_ns: num(5)?,
            hold_wall_ns: num(6)?,
            actuation_steps: num(7)?,
            transport_ns: num(8)?,
            period_steps: if schema1 { 0 } else { num(9)? },
            age_steps: if schema1 { 0 } else { num(11)? },
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_ns_rounds_as_round_does() {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        for i in 0..1_000_000u64 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let steps = if i % 2 == 0 { s >> (s % 64) } else { i };
            let h = [
                1e-6,
                1e-7,
                2.5e-7,
                1.3e-6,
                1e-3,
                0.1,
                f64::from_bits(s >> 2),
            ][(i % 7) as usize];
            let want = (steps as f64 * h * 1e9).round() as u64;
            assert_eq!(steps_ns(steps, h), want, "steps {steps}, h {h:e}");
        }
        for h in [f64::NAN, f64::INFINITY, 0.0, -1e-6] {
            assert_eq!(steps_ns(138, h), (138.0 * h * 1e9).round() as u64, "{h}");
        }
    }

    #[test]
    fn a_cut_last_row_and_an_extra_field_are_refused() {
        let dir = std::env::temp_dir().join(format!("tauguard-rows-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join("samples.csv");
        let row = SampleRow(
            SampleRecord {
                k: 3,
                t: 0.5,
                x: 1e-3,
                u: -0.25,
                steps: 138,
            },
            Some(4),
        );
        let good = csv([row]);
        fs::write(&p, &good).unwrap();
        assert_eq!(read_samples(&p).unwrap(), vec![row.0]);
        // a row cut mid-field by a crash: "3,0.5,0.001,-0.2"
        fs::write(&p, &good[..good.len() - 8]).unwrap();
        let e = read_samples(&p).unwrap_err().to_string();
        assert!(e.contains("samples.csv:2") && e.contains("cut"), "{e}");
        fs::write(&p, good.replace(",138\n", ",138,9\n")).unwrap();
        let e = read_samples(&p).unwrap_err().to_string();
        assert!(e.contains("expected 6 fields, found 7"), "{e}");
        let t = dir.join("timing.csv");
        fs::write(
            &t,
            format!("{}\n1,lost,0,0,0,0,0,0,0,0,0,0\n", TimingRow::HEADER),
        )
        .unwrap();
        let e = read_timing(&t).unwrap_err().to_string();
        assert!(e.contains("unknown status \"lost\""), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }
}

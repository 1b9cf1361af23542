//! The design-space map: a grid over two of a scenario's knobs (tau, a
//! stretch or delay of every command as a fraction of tau*, c1, eps, dbar,
//! x0), each cell one deterministic in-process run, the cells shared out
//! over threads. What each cell keeps is measured at every plant step.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use crate::engine::{run_with, Summary};
use crate::faults::{FaultRule, FaultsSection};
use crate::premise::Premise;
use crate::stop::StopFlag;
use crate::Scenario;
use serde::{Deserialize, Serialize};

/// A knob of the scenario a map varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Knob {
    /// The sampling period, seconds.
    Tau,
    /// Every period stretched by this fraction of tau*.
    Stretch,
    /// Every command delayed by this fraction of tau* after its sample.
    Delay,
    /// The actuator capacity.
    C1,
    /// The barrier half-width.
    Eps,
    /// The disturbance bound: declared, and the amplitude of a `paper`
    /// disturbance.
    Dbar,
    /// The initial state.
    X0,
}

impl Knob {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Knob::Tau => "tau",
            Knob::Stretch => "stretch",
            Knob::Delay => "delay",
            Knob::C1 => "c1",
            Knob::Eps => "eps",
            Knob::Dbar => "dbar",
            Knob::X0 => "x0",
        }
    }
}

/// One axis of a map: `n` values from `lo` to `hi`, ends included.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The knob.
    pub knob: Knob,
    /// First value.
    pub lo: f64,
    /// Last value.
    pub hi: f64,
    /// Number of values (1 or more).
    pub n: usize,
}

/// The most cells a map runs.
pub const MAX_CELLS: usize = 100_000;

impl std::str::FromStr for Axis {
    type Err = String;
    /// `KNOB=LO..HI:N`, e.g. `tau=50e-6..1e-3:40`.
    fn from_str(s: &str) -> Result<Axis, String> {
        let form = "expected KNOB=LO..HI:N (e.g. tau=50e-6..1e-3:40)";
        let (k, rest) = s.split_once('=').ok_or(format!("{s:?}: {form}"))?;
        let knob = [
            Knob::Tau,
            Knob::Stretch,
            Knob::Delay,
            Knob::C1,
            Knob::Eps,
            Knob::Dbar,
            Knob::X0,
        ]
        .into_iter()
        .find(|x| x.name() == k)
        .ok_or(format!(
            "{k:?}: the knob must be one of tau, stretch, delay, c1, eps, dbar, x0"
        ))?;
        let (range, n) = rest.split_once(':').ok_or(format!("{s:?}: {form}"))?;
        let (lo, hi) = range.split_once("..").ok_or(format!("{s:?}: {form}"))?;
        let num = |v: &str| -> Result<f64, String> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or(format!("{k} = {v:?}: must be a finite number"))
        };
        let (lo, hi) = (num(lo)?, num(hi)?);
        let n: usize = n
            .parse()
            .ok()
            .filter(|&n| (1..=1000).contains(&n))
            .ok_or(format!("{k} count {n:?}: must be an integer in 1..=1000"))?;
        if lo > hi {
            return Err(format!("{k}: {lo} > {hi}: the range must go up"));
        }
        Ok(Axis { knob, lo, hi, n })
    }
}

impl Axis {
    /// Its `i`-th value.
    pub fn value(&self, i: usize) -> f64 {
        if self.n == 1 {
            self.lo
        } else {
            self.lo + (self.hi - self.lo) * i as f64 / (self.n - 1) as f64
        }
    }
}

/// What one cell kept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The x knob's value.
    pub x: f64,
    /// The y knob's value.
    pub y: f64,
    /// The barrier `|x| < eps` was never left.
    pub barrier: bool,
    /// Div 3 u Div 4 was entered and never left (nor the barrier).
    pub div34: bool,
    /// The final set Div 4 was entered and never left (nor the others).
    pub div4: bool,
    /// Max |sigma| over every plant step, over eps.
    pub max_abs_over_eps: f64,
    /// The cell's tau*, when it has one.
    pub tau_star: Option<f64>,
    /// The cell's tau.
    pub tau: f64,
}

/// Which of (Div 4, Div 3 u Div 4, the barrier) a run kept at every plant
/// step, each once entered.
pub fn kept(s: &Summary) -> [bool; 3] {
    let barrier = s.left_barrier.is_none();
    let div34 = s.first_entry_div34.is_some() && !s.left_div34_after_entry && barrier;
    let div4 = s.first_entry_final_set.is_some() && !s.left_final_set_after_entry && div34;
    [div4, div34, barrier]
}

/// `base` with each knob set; `Err` names the knob and why.
pub fn with_knobs(base: &Scenario, knobs: &[(Knob, f64)]) -> Result<Scenario, String> {
    let mut f = base.file.clone();
    let rule = |by: f64| {
        Some(FaultRule {
            every: Some(1),
            by: Some(by),
            ..Default::default()
        })
    };
    for &(k, v) in knobs {
        match k {
            Knob::Tau => f.controller.tau = v,
            Knob::Eps => f.controller.eps = v,
            Knob::C1 => f.controller.c1 = Some(v),
            Knob::X0 => f.plant.x0 = v,
            Knob::Dbar => {
                f.bounds.dbar = Some(v);
                if let tauguard_core::plant::DisturbanceModel::Paper { dbar } =
                    &mut f.plant.disturbance
                {
                    *dbar = v;
                }
            }
            Knob::Stretch => {
                f.faults = FaultsSection {
                    seed: Some(1),
                    stretch: rule(v),
                    ..f.faults
                }
            }
            Knob::Delay => {
                f.faults = FaultsSection {
                    seed: Some(1),
                    delay: rule(v),
                    ..f.faults
                }
            }
        }
    }
    let knobs: Vec<String> = knobs
        .iter()
        .map(|(k, v)| format!("{} = {v}", k.name()))
        .collect();
    f.validate().map_err(|e| {
        let why: Vec<String> = e.iter().map(ToString::to_string).collect();
        format!("the cell {}: {}", knobs.join(", "), why.join("; "))
    })
}

/// Run one cell.
pub fn run_cell(base: &Scenario, x: (Knob, f64), y: (Knob, f64)) -> Result<Cell, String> {
    let scn = with_knobs(base, &[x, y])?;
    // What a cell keeps needs no verdict: no region is verified per cell.
    let r = run_with(&scn, &StopFlag::never(), &Premise::theorem_only(), |_| {});
    let s = r.summary();
    let [div4, div34, barrier] = kept(s);
    Ok(Cell {
        x: x.1,
        y: y.1,
        barrier,
        div34,
        div4,
        max_abs_over_eps: s.max_abs_x / scn.eps,
        tau_star: scn.tau_star(),
        tau: scn.tau,
    })
}

/// Run every cell of `x` by `y` on `threads` threads, row by row of `y`;
/// `progress(done, total)` after each cell. The first invalid cell stops
/// the map with its error.
pub fn run_map(
    base: &Scenario,
    x: &Axis,
    y: &Axis,
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Cell>, String> {
    let total = x.n * y.n;
    if total > MAX_CELLS {
        return Err(format!("{total} cells: a map runs at most {MAX_CELLS}"));
    }
    // Every cell is checked before any runs: a bad corner fails at once.
    for (i, j) in [(0, 0), (x.n - 1, y.n - 1), (0, y.n - 1), (x.n - 1, 0)] {
        with_knobs(base, &[(x.knob, x.value(i)), (y.knob, y.value(j))])?;
    }
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let cells: Mutex<Vec<Option<Result<Cell, String>>>> = Mutex::new(vec![None; total]);
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let c = next.fetch_add(1, Ordering::Relaxed);
                if c >= total {
                    break;
                }
                let (i, j) = (c % x.n, c / x.n);
                let r = run_cell(base, (x.knob, x.value(i)), (y.knob, y.value(j)));
                cells.lock().unwrap_or_else(|e| e.into_inner())[c] = Some(r);
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            });
        }
    });
    cells
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|c| c.unwrap_or_else(|| Err("a cell was not run".into())))
        .collect()
}

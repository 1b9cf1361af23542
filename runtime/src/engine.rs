//! The lockstep loop: the plant side that publishes `x_k` at `t_k = k tau`
//! and integrates `tau/h` steps with `u_k` held, watching every step, and the
//! in-process engine that closes that loop with a control law directly.
//! The multi-process lockstep plant runs the same [`LockstepPlant`], so both
//! produce the same bits.

use serde::{Deserialize, Serialize};

use crate::control::{ControlLaw, Law};
use crate::faults::{FaultPlan, FaultRow};
use crate::invariance::{InvarianceWatch, Level};
use crate::monitor::{Effect, HoldCounts, HoldMonitor, HoldTables, ViolationRow};
use crate::plant::SimPlant;
use crate::scenario::Scenario;
use crate::theory::Division;

/// One sample of the loop, as recorded in `samples.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SampleRecord {
    /// Sample index.
    pub k: u64,
    /// Sample time `t_k`, seconds (`k tau`).
    pub t: f64,
    /// Sampled state `x_k`.
    pub x: f64,
    /// Command `u_k` held on `[t_k, t_{k+1})`.
    pub u: f64,
    /// Plant steps the command was held for.
    pub steps: u64,
}

/// One point of the decimated trajectory: the state at the end of a stride
/// of plant steps, with the stride's extremes so no peak is lost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrajectoryPoint {
    /// Time at the end of the stride.
    pub t: f64,
    /// State at the end of the stride.
    pub x: f64,
    /// Smallest state in the stride.
    pub x_min: f64,
    /// Largest state in the stride.
    pub x_max: f64,
    /// Command held at the end of the stride.
    pub u: f64,
}

/// Min/max envelope decimation of the per-step trajectory: one point per
/// stride of plant steps, carrying the stride's extremes.
#[derive(Debug, Clone)]
pub struct Decimator {
    stride: u64,
    count: u64,
    lo: f64,
    hi: f64,
}

impl Decimator {
    /// A decimator giving about `points` points over `total_steps` steps.
    pub fn new(total_steps: u64, points: u64) -> Self {
        Decimator {
            stride: total_steps.div_ceil(points.max(1)).max(1),
            count: 0,
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    /// Add one step's state; returns a point at the end of each stride.
    #[inline(always)]
    pub fn push(&mut self, t_of: impl FnOnce() -> f64, x: f64, u: f64) -> Option<TrajectoryPoint> {
        self.lo = self.lo.min(x);
        self.hi = self.hi.max(x);
        self.count += 1;
        if self.count == self.stride {
            Some(self.emit(t_of(), x, u))
        } else {
            None
        }
    }

    /// The point of a partial stride, if steps are pending.
    pub fn flush(&mut self, t: f64, x: f64, u: f64) -> Option<TrajectoryPoint> {
        (self.count > 0).then(|| self.emit(t, x, u))
    }

    fn emit(&mut self, t: f64, x: f64, u: f64) -> TrajectoryPoint {
        let p = TrajectoryPoint {
            t,
            x,
            x_min: self.lo,
            x_max: self.hi,
            u,
        };
        self.count = 0;
        self.lo = f64::INFINITY;
        self.hi = f64::NEG_INFINITY;
        p
    }
}

/// The first trajectory point: the initial state.
pub fn initial_point(x0: f64) -> TrajectoryPoint {
    TrajectoryPoint {
        t: 0.0,
        x: x0,
        x_min: x0,
        x_max: x0,
        u: 0.0,
    }
}

/// A sample the plant side publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSample {
    /// Sample index `k`.
    pub k: u64,
    /// Plant step at which it was taken (`k tau/h`).
    pub step: u64,
    /// `t_k`, seconds.
    pub t: f64,
    /// `x_k`.
    pub x: f64,
}

/// The plant side of a lockstep run: time master, watcher of every step.
#[derive(Debug, Clone)]
pub struct LockstepPlant {
    plant: SimPlant,
    watch: InvarianceWatch,
    traj: Decimator,
    points: Vec<TrajectoryPoint>,
    steps_per_sample: u64,
    total_steps: u64,
    h: f64,
    next_k: u64,
    pending: Option<PlantSample>,
    grid: Vec<(f64, f64)>,
    prepared: bool,
    plan: FaultPlan,
    mon: HoldMonitor,
    prev_u: f64,
    faults: Vec<FaultRow>,
    violations: Vec<ViolationRow>,
}

impl LockstepPlant {
    /// A plant side at `k = 0` for `scn`.
    pub fn new(scn: &Scenario) -> Self {
        let mut points = Vec::with_capacity(scn.trajectory_points.min(1 << 20) as usize + 2);
        points.push(initial_point(scn.plant.x0));
        LockstepPlant {
            plant: SimPlant::new(scn.plant),
            watch: InvarianceWatch::new(scn.eps, scn.divisions()),
            traj: Decimator::new(scn.total_steps, scn.trajectory_points),
            points,
            steps_per_sample: scn.steps_per_sample,
            total_steps: scn.total_steps,
            h: scn.plant.h,
            next_k: 0,
            pending: None,
            grid: Vec::with_capacity(2 * scn.steps_per_sample as usize + 1),
            prepared: false,
            plan: scn.fault_plan(),
            mon: HoldMonitor::new(scn.plant.h, scn.tau, scn.tau_star()),
            prev_u: scn.safe_command,
            faults: Vec::new(),
            violations: Vec::new(),
        }
    }

    /// Plant steps sample `s` holds for: `tau/h`, plus an injected stretch,
    /// fewer at the end of the run.
    fn hold_len(&self, s: &PlantSample) -> u64 {
        (self.steps_per_sample + self.plan.at(s.k).stretch_steps).min(self.total_steps - s.step)
    }

    /// Integrate grid steps `from..to` of the current hold with `u`,
    /// watching every step.
    #[inline(always)]
    fn run(&mut self, from: u64, to: u64, u: f64) {
        let h = self.h;
        for j in from as usize..to as usize {
            let x = self.plant.step_on(u, &self.grid, j);
            let n = self.plant.steps();
            self.watch.observe(n, x);
            if let Some(p) = self.traj.push(|| n as f64 * h, x, u) {
                self.points.push(p);
            }
        }
    }

    /// Take sample `x_k` at `t_k`, or `None` when the run is over.
    pub fn sample(&mut self) -> Option<PlantSample> {
        if self.plant.steps() >= self.total_steps {
            return None;
        }
        let k = self.next_k;
        let s = PlantSample {
            k,
            step: self.plant.steps(),
            t: self.plant.time(),
            x: self.plant.x(),
        };
        self.watch.on_sample(k, s.t, s.x);
        self.pending = Some(s);
        Some(s)
    }

    /// Evaluate the current interval's forcing now (it does not depend on
    /// `u_k`); a plant process calls this while it waits for the command.
    /// [`LockstepPlant::apply`] does it itself when it was not done.
    pub fn prepare(&mut self) {
        if let (Some(s), false) = (self.pending, self.prepared) {
            let steps = self.hold_len(&s);
            let grid = &mut self.grid;
            grid.clear();
            self.plant.prepare_hold(s.x, steps, |p| grid.push(p));
            self.prepared = true;
        }
    }

    /// Hold `u` for the current sample's interval (`tau/h` steps, fewer at
    /// the end of the run), checking every step, with the scenario's
    /// injected faults: a stretch lengthens the interval, a delay keeps the
    /// previous command for its first steps, a drop keeps it all interval.
    /// Returns the record of the sample (its `u` the command held).
    ///
    /// # Panics
    /// If called without a preceding [`LockstepPlant::sample`].
    pub fn apply(&mut self, u: f64) -> SampleRecord {
        self.prepare();
        let s = self.pending.take().expect("apply() without sample()");
        self.prepared = false;
        let steps = self.hold_len(&s);
        let f = self.plan.at(s.k);
        let delay = if f.drop {
            steps
        } else {
            f.delay_steps.min(steps)
        };
        if !f.is_none() {
            self.faults.push(FaultRow {
                k: s.k,
                step: s.step,
                faults: f,
            });
        }
        self.run(0, delay, self.prev_u);
        if !f.drop {
            let e = Effect {
                k: s.k,
                u,
                x_sampled: s.x,
                state_step: s.step,
                effect_step: s.step + delay,
                effect_ns: 0,
                publish_ns: 0,
            };
            if let Some(v) = self
                .mon
                .on_effect(e, self.plant.x())
                .and_then(|e| e.violation)
            {
                self.violations.push(v);
            }
            if let Some(v) = self.mon.initial_violation.take() {
                self.violations.push(v);
            }
            self.prev_u = u;
        }
        let held = self.prev_u;
        self.run(delay, steps, held);
        self.next_k += 1;
        SampleRecord {
            k: s.k,
            t: s.t,
            x: s.x,
            u: held,
            steps,
        }
    }

    /// The hold-interval counts and distribution so far.
    pub fn holds(&self) -> HoldTables {
        self.mon.tables()
    }

    /// The faults injected so far.
    pub fn faults(&self) -> &[FaultRow] {
        &self.faults
    }

    /// The holds above `tau*` so far.
    pub fn violations(&self) -> &[ViolationRow] {
        &self.violations
    }

    /// The final state after the last step.
    pub fn final_state(&self) -> f64 {
        self.plant.x()
    }

    /// Plant steps taken.
    pub fn steps(&self) -> u64 {
        self.plant.steps()
    }

    /// Finish: the per-step watch and the decimated trajectory.
    pub fn finish(mut self) -> (InvarianceWatch, Vec<TrajectoryPoint>) {
        let u = self.points.last().map_or(0.0, |p| p.u);
        if let Some(p) = self.traj.flush(self.plant.time(), self.plant.x(), u) {
            self.points.push(p);
        }
        (self.watch, self.points)
    }
}

/// `{k, t}` of an event at a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampleEvent {
    /// Sample index.
    pub k: u64,
    /// Time, seconds.
    pub t: f64,
}

/// `{t}` of an event at a plant step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepEvent {
    /// Plant step.
    pub step: u64,
    /// Time, seconds.
    pub t: f64,
}

/// Everything a run's `summary.json` holds about the control loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// How the loop was run: `in-process`, `lockstep`, `realtime`.
    pub mode: String,
    /// Control law.
    pub law: String,
    /// Barrier half-width.
    pub eps: f64,
    /// Sampling period.
    pub tau: f64,
    /// `tau*`, when `c1` is known.
    pub tau_star: Option<f64>,
    /// `tau / tau*`.
    pub tau_over_tau_star: Option<f64>,
    /// `c1/(c1+1) eps`.
    pub div34_bound: Option<f64>,
    /// `dbar/(1+dbar) eps`.
    pub final_set_bound: Option<f64>,
    /// Largest `|x|` over every plant step.
    pub max_abs_x: f64,
    /// Largest `|u_k|`.
    pub max_abs_u: f64,
    /// Time average of `|u(t)|` (the held signal).
    pub mean_abs_u: f64,
    /// Root mean square of `u(t)` (the held signal).
    pub rms_u: f64,
    /// Largest law gain `k(x_k)` (BFA: `1/(eps - |x_k|)`) over samples.
    pub max_gain: Option<f64>,
    /// First sample inside Div 3 u Div 4.
    pub first_entry_div34: Option<SampleEvent>,
    /// A plant step after that entry left Div 3 u Div 4.
    pub left_div34_after_entry: bool,
    /// First sample inside Div 4.
    pub first_entry_final_set: Option<SampleEvent>,
    /// A plant step after that entry left Div 4.
    pub left_final_set_after_entry: bool,
    /// First plant step with `|x| >= eps` after the state was inside.
    pub left_barrier: Option<StepEvent>,
    /// Excursions (entries into the outside) per level after entry.
    pub excursions: Excursions,
    /// Hold intervals against tau*, 1.1 tau and 2 tau (set by the loop
    /// that measured them).
    #[serde(default)]
    pub holds: Option<HoldCounts>,
    /// Samples per division (Div 1..4), when the divisions are known.
    pub samples_per_division: Option<[u64; 4]>,
    /// Plant steps with a NaN or infinite state.
    pub non_finite_steps: u64,
    /// Final state.
    pub final_x: f64,
    /// Samples taken.
    pub samples: u64,
    /// Plant steps integrated.
    pub plant_steps: u64,
    /// Wall-clock time of the loop, seconds.
    pub wall_seconds: f64,
    /// Plant steps per wall second.
    pub steps_per_second: f64,
    /// Simulated time covered, seconds.
    pub simulated_seconds: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// The scenario's warnings.
    pub warnings: Vec<String>,
}

impl Summary {
    /// One line a user can act on: where the state went against the
    /// guarantee's sets.
    pub fn verdict(&self) -> String {
        let timing = match self.tau_over_tau_star {
            Some(r) if r < 1.0 => format!("tau = {:.4e} < tau* ({:.3} tau*)", self.tau, r),
            Some(r) => format!(
                "tau = {:.4e} >= tau* ({:.3} tau*): guarantee void",
                self.tau, r
            ),
            None => "no c1, no tau*".to_string(),
        };
        let timing = match self.holds {
            Some(h) if h.over_tau_star > 0 && self.tau_over_tau_star.is_some_and(|r| r < 1.0) => {
                format!(
                    "{timing}, but {} of {} holds exceeded tau* (injected faults)",
                    h.over_tau_star, h.holds
                )
            }
            _ => timing,
        };
        let state = if let Some(b) = self.left_barrier {
            format!(
                "LEFT THE BARRIER |x| < eps at t = {:.6} s (step {})",
                b.t, b.step
            )
        } else if self.left_div34_after_entry {
            "left Div 3 u Div 4 after entering it".to_string()
        } else if let (Some(e), false) =
            (self.first_entry_final_set, self.left_final_set_after_entry)
        {
            if e.k == 0 {
                "stayed in the final set (Div 4) at every plant step".to_string()
            } else {
                format!(
                    "entered Div 4 at t = {:.6} s and stayed at every plant step",
                    e.t
                )
            }
        } else if let Some(e) = self.first_entry_div34 {
            format!(
                "entered Div 3 u Div 4 at t = {:.6} s and stayed at every plant step",
                e.t
            )
        } else if self.div34_bound.is_some() {
            "never reached Div 3 u Div 4".to_string()
        } else {
            "stayed inside the barrier at every plant step".to_string()
        };
        format!("{state}; {timing}")
    }

    /// Whether the run kept the guarantee's promise: never left a set it had
    /// entered.
    pub fn held(&self) -> bool {
        self.left_barrier.is_none() && !self.left_div34_after_entry
    }
}

/// Excursion counts per level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Excursions {
    /// Out of the barrier.
    pub barrier: u64,
    /// Out of Div 3 u Div 4.
    pub div34: Option<u64>,
    /// Out of Div 4.
    pub final_set: Option<u64>,
}

/// Sample statistics, fed in sample order.
#[derive(Debug, Clone)]
pub struct SampleStats {
    law: Law,
    divisions: Option<crate::theory::Divisions>,
    tau: f64,
    max_abs_u: f64,
    sum_abs_u: f64,
    sum_u2: f64,
    steps: u64,
    max_gain: Option<f64>,
    per_div: [u64; 4],
    samples: u64,
}

impl SampleStats {
    /// Statistics for `scn`.
    pub fn new(scn: &Scenario) -> Self {
        SampleStats {
            law: Law(scn.law),
            divisions: scn.divisions(),
            tau: scn.tau,
            max_abs_u: 0.0,
            sum_abs_u: 0.0,
            sum_u2: 0.0,
            steps: 0,
            max_gain: None,
            per_div: [0; 4],
            samples: 0,
        }
    }

    /// Add one sample.
    pub fn add(&mut self, r: &SampleRecord) {
        let w = r.steps as f64;
        self.max_abs_u = self.max_abs_u.max(r.u.abs());
        self.sum_abs_u += r.u.abs() * w;
        self.sum_u2 += r.u * r.u * w;
        self.steps += r.steps;
        if let Some(g) = self.law.gain(r.x) {
            self.max_gain = Some(self.max_gain.map_or(g, |m: f64| m.max(g)));
        }
        if let Some(d) = self.divisions {
            self.per_div[d.classify(r.x).number() as usize - 1] += 1;
        }
        self.samples += 1;
    }

    /// Build the summary from these statistics and the per-step watch.
    pub fn summarize(
        &self,
        scn: &Scenario,
        mode: &str,
        watch: &InvarianceWatch,
        final_x: f64,
        plant_steps: u64,
        wall_seconds: f64,
    ) -> Summary {
        let steps = self.steps.max(1) as f64;
        let at = |l: &crate::invariance::LevelWatch| {
            l.entered_at_sample.map(|k| SampleEvent {
                k,
                t: l.entered_at_time.unwrap_or(k as f64 * self.tau),
            })
        };
        let level = |l| watch.level(l);
        let tau_star = scn.tau_star();
        Summary {
            scenario: scn.name.clone(),
            mode: mode.to_string(),
            law: law_name(&self.law),
            eps: scn.eps,
            tau: scn.tau,
            tau_star,
            tau_over_tau_star: tau_star.map(|ts| scn.tau / ts),
            div34_bound: self.divisions.map(|d| d.div34_bound),
            final_set_bound: self.divisions.map(|d| d.final_set_bound),
            max_abs_x: watch.max_abs_x,
            max_abs_u: self.max_abs_u,
            mean_abs_u: self.sum_abs_u / steps,
            rms_u: (self.sum_u2 / steps).sqrt(),
            max_gain: self.max_gain,
            first_entry_div34: level(Level::Div34).and_then(at),
            left_div34_after_entry: level(Level::Div34).is_some_and(|l| l.excursions > 0),
            first_entry_final_set: level(Level::FinalSet).and_then(at),
            left_final_set_after_entry: level(Level::FinalSet).is_some_and(|l| l.excursions > 0),
            left_barrier: level(Level::Barrier)
                .and_then(|l| l.first_exit_step)
                .map(|n| StepEvent {
                    step: n,
                    t: n as f64 * scn.plant.h,
                }),
            excursions: Excursions {
                barrier: level(Level::Barrier).map_or(0, |l| l.excursions),
                div34: level(Level::Div34).map(|l| l.excursions),
                final_set: level(Level::FinalSet).map(|l| l.excursions),
            },
            samples_per_division: self.divisions.map(|_| self.per_div),
            holds: None,
            non_finite_steps: watch.non_finite_steps,
            final_x,
            samples: self.samples,
            plant_steps,
            wall_seconds,
            steps_per_second: plant_steps as f64 / wall_seconds.max(1e-9),
            simulated_seconds: plant_steps as f64 * scn.plant.h,
            realtime_factor: plant_steps as f64 * scn.plant.h / wall_seconds.max(1e-9),
            warnings: scn.warnings.clone(),
        }
    }
}

/// The law's name as scenarios write it.
pub fn law_name(law: &Law) -> String {
    match law.0 {
        crate::control::LawConfig::Bfa { .. } => "bfa",
        crate::control::LawConfig::Bfsat { .. } => "bfsat",
        crate::control::LawConfig::Linear { .. } => "linear",
    }
    .to_string()
}

/// A finished run: summary, samples and decimated trajectory.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The summary.
    pub summary: Summary,
    /// Every sample.
    pub samples: Vec<SampleRecord>,
    /// The decimated trajectory.
    pub trajectory: Vec<TrajectoryPoint>,
    /// The faults injected.
    pub faults: Vec<FaultRow>,
    /// The holds above tau*.
    pub violations: Vec<ViolationRow>,
}

/// Classify a sample for `samples.csv`.
pub fn division_of(scn: &Scenario, x: f64) -> Option<Division> {
    scn.divisions().map(|d| d.classify(x))
}

/// Run `scn` in-process in lockstep. `progress(fraction)` is called about
/// a hundred times.
pub fn run_in_process(scn: &Scenario, mut progress: impl FnMut(f64)) -> RunResult {
    let start = std::time::Instant::now();
    let mut plant = LockstepPlant::new(scn);
    let mut law = Law(scn.law);
    let mut stats = SampleStats::new(scn);
    let mut samples = Vec::with_capacity(scn.samples as usize);
    let every = (scn.samples / 100).max(1);
    while let Some(s) = plant.sample() {
        let u = law.step(s.x);
        let r = plant.apply(u);
        stats.add(&r);
        samples.push(r);
        if s.k % every == 0 {
            progress(s.k as f64 / scn.samples as f64);
        }
    }
    progress(1.0);
    let wall = start.elapsed().as_secs_f64();
    let final_x = plant.final_state();
    let steps = plant.steps();
    let holds = plant.holds();
    let faults = plant.faults().to_vec();
    let violations = plant.violations().to_vec();
    let (watch, trajectory) = plant.finish();
    let mut summary = stats.summarize(scn, "in-process", &watch, final_x, steps, wall);
    summary.holds = Some(holds.counts);
    RunResult {
        summary,
        samples,
        trajectory,
        faults,
        violations,
    }
}

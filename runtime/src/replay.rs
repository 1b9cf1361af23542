//! Replay of a realtime run's timing: re-run the scenario deterministically
//! with exactly the hold intervals the rig measured (every command applied
//! at the plant step it took effect, computed from the state at the step
//! the controller sampled, the watchdog's safe command where it engaged).
//! The simulated plant then reproduces the run's samples bit for bit, on
//! any machine.

use std::fs;
use std::io;
use std::path::Path;

use crate::control::{ControlLaw, Law};
use crate::engine::{
    initial_point, Decimator, RunResult, SampleRecord, SampleStats, TrajectoryPoint,
};
use crate::invariance::InvarianceWatch;
use crate::plant::io::infallible;
use crate::plant::{Actuator, Sensor, SimDevice, SimPlant};
use crate::Scenario;

/// One event of `timing.csv` that changes what the plant applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimingEvent {
    /// Command `k`, computed from the state at `state_step`, in effect from `effect_step`.
    Command {
        /// Sample index.
        k: u64,
        /// Step of the sampled state.
        state_step: u64,
        /// First step it was applied to.
        effect_step: u64,
    },
    /// The watchdog's safe command in effect from `step`.
    Safe {
        /// Step.
        step: u64,
    },
}

impl TimingEvent {
    fn step(&self) -> u64 {
        match *self {
            TimingEvent::Command { effect_step, .. } => effect_step,
            TimingEvent::Safe { step } => step,
        }
    }
}

/// Read the applied, final and watchdog events of a `timing.csv`, in the
/// order the plant met them.
pub fn read_timing(path: &Path) -> io::Result<Vec<TimingEvent>> {
    let text = fs::read_to_string(path)?;
    let bad = |i: usize, what: &str| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}:{}: {what}", path.display(), i + 1),
        )
    };
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> = lines
        .next()
        .map(|(_, h)| h.split(',').collect())
        .unwrap_or_default();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| bad(0, &format!("no column {name}")))
    };
    let (ck, cs, css, ces) = (
        col("k")?,
        col("status")?,
        col("state_step")?,
        col("effect_step")?,
    );
    let mut out = Vec::new();
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != header.len() {
            // A row cut by a crash: the rest of the file is not trustworthy.
            break;
        }
        let num = |c: usize| f[c].parse::<u64>().map_err(|_| bad(i, "bad number"));
        match f[cs] {
            "applied" | "final" => out.push(TimingEvent::Command {
                k: num(ck)?,
                state_step: num(css)?,
                effect_step: num(ces)?,
            }),
            "watchdog" => out.push(TimingEvent::Safe { step: num(ces)? }),
            _ => {}
        }
    }
    // Rows are written when a hold ends, not when it starts.
    out.sort_by_key(TimingEvent::step);
    Ok(out)
}

/// Re-run `scn` with the recorded timing `events` over `total_steps` plant
/// steps. The samples come out as the realtime plant recorded them: one per
/// applied command, its `steps` the hold until the next command.
pub fn replay(scn: &Scenario, events: &[TimingEvent], total_steps: u64) -> RunResult {
    let start = std::time::Instant::now();
    let mut dev = SimDevice::new(SimPlant::new(scn.plant), scn.safe_command);
    let x0 = infallible(dev.read(0)).x;
    infallible(dev.hold_safe(scn.safe_command, 0));
    let mut law = Law(scn.law);
    let mut watch = InvarianceWatch::new(scn.eps, scn.divisions());
    watch.on_sample(0, 0.0, x0);
    let mut stats = SampleStats::new(scn);
    let mut dec = Decimator::new(total_steps, scn.trajectory_points);
    let mut trajectory: Vec<TrajectoryPoint> = vec![initial_point(x0)];
    // Sampled states the events ask for, by step.
    let wanted: std::collections::BTreeSet<u64> = events
        .iter()
        .filter_map(|e| match e {
            TimingEvent::Command { state_step, .. } => Some(*state_step),
            _ => None,
        })
        .collect();
    let mut sampled: std::collections::HashMap<u64, f64> = std::collections::HashMap::new();
    if wanted.contains(&0) {
        sampled.insert(0, x0);
    }
    // (k, state step, effect step, x_k, u_k) of every applied command.
    let mut applied: Vec<(u64, u64, u64, f64, f64)> = Vec::new();
    let mut u = scn.safe_command;
    let mut x = x0;
    let mut ei = 0;
    let mut n = 0u64;
    loop {
        while ei < events.len() && events[ei].step() == n {
            match events[ei] {
                TimingEvent::Command {
                    k,
                    state_step,
                    effect_step,
                } => {
                    let xs = sampled.get(&state_step).copied().unwrap_or(f64::NAN);
                    let uc = if xs.is_finite() {
                        law.step(xs)
                    } else {
                        scn.safe_command
                    };
                    let uc = if uc.is_finite() { uc } else { scn.safe_command };
                    infallible(dev.write(uc, xs, n));
                    watch.on_sample(k, state_step as f64 * scn.plant.h, xs);
                    applied.push((k, state_step, effect_step, xs, uc));
                    u = uc;
                }
                TimingEvent::Safe { .. } => {
                    u = scn.safe_command;
                    infallible(dev.hold_safe(u, n));
                }
            }
            ei += 1;
        }
        if n >= total_steps {
            break;
        }
        x = infallible(dev.read(n + 1)).x;
        n += 1;
        if wanted.contains(&n) {
            sampled.insert(n, x);
        }
        watch.observe(n, x);
        if let Some(p) = dec.push(|| n as f64 * scn.plant.h, x, u) {
            trajectory.push(p);
        }
    }
    let h = scn.plant.h;
    let samples: Vec<SampleRecord> = applied
        .iter()
        .enumerate()
        .map(|(i, &(k, state_step, effect, xs, uc))| {
            let end = applied.get(i + 1).map_or(n, |a| a.2);
            SampleRecord {
                k,
                t: state_step as f64 * h,
                x: xs,
                u: uc,
                steps: end - effect,
            }
        })
        .collect();
    for r in &samples {
        stats.add(r);
    }
    if let Some(p) = dec.flush(n as f64 * h, x, u) {
        trajectory.push(p);
    }
    let summary = stats.summarize(scn, "replay", &watch, x, n, start.elapsed().as_secs_f64());
    RunResult {
        summary,
        samples,
        trajectory,
        faults: Vec::new(),
        violations: Vec::new(),
    }
}

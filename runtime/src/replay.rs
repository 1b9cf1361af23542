//! Replay of a realtime run's timing: re-run the scenario in process with
//! exactly the sample and effect steps the rig measured (every command
//! computed from the state at the step the controller sampled, applied at
//! the step it took effect; the watchdog's safe command where it engaged).
//! It is the same plant loop and device as the realtime plant, so it
//! reproduces the run's samples bit for bit, on any machine.

use crate::control::Law;
use crate::engine::{sim_device, RunResult};
use crate::plant_loop::sampled::{run_recorded, InProcess};
use crate::plant_loop::PlantLoop;
use crate::records::MemoryRecords;
use crate::report::RunMode;
use crate::rows::{SampleRecord, TimingRow};
use crate::Scenario;

/// The plant steps to replay: what the summary says the run took
/// (`summary_steps`), held between what the records show it reached (the
/// end of the last recorded sample's hold) and the scenario's length. A
/// summary edited to 1e15 steps of a 0.5 s scenario replays 0.5 s, never
/// 1e15 steps.
pub fn length(scn: &Scenario, summary_steps: u64, samples: &[SampleRecord]) -> u64 {
    let least = recorded_end(scn, samples).min(scn.total_steps);
    summary_steps.clamp(least, scn.total_steps)
}

/// The plant step the recorded samples reach: the last one's sample step
/// (`t_k / h`) plus the steps it was held, saturating (the records may be
/// edited: any value is read without overflow).
pub fn recorded_end(scn: &Scenario, samples: &[SampleRecord]) -> u64 {
    samples
        .iter()
        .map(|r| {
            let step = r.t / scn.plant.h;
            // Bounded before the conversion: a step past the scenario's end
            // (or not a number) counts as its end.
            let step = if step.is_finite() && (0.0..=scn.total_steps as f64).contains(&step) {
                step.round() as u64
            } else {
                scn.total_steps
            };
            step.saturating_add(r.steps)
        })
        .max()
        .unwrap_or(0)
}

/// Re-run `scn` with the recorded `timing` over `total_steps` plant steps.
pub fn replay(scn: &Scenario, timing: &[TimingRow], total_steps: u64) -> RunResult {
    // Never past the scenario's end, whoever asks.
    let total_steps = total_steps.min(scn.total_steps);
    let start = std::time::Instant::now();
    let mut law = InProcess::new(Law(scn.law), scn.plant.h, scn.safe_command);
    let mut lp = match PlantLoop::new(scn, sim_device(scn), MemoryRecords::default()) {
        Ok(lp) => lp,
        Err(e) => unreachable!("the simulated plant failed: {e}"),
    };
    let end = run_recorded(&mut lp, &mut law, timing, total_steps);
    let premise = crate::premise::Premise::of(scn);
    let result = lp.finish(RunMode::Replay, start.elapsed().as_secs_f64(), &premise);
    RunResult { result, end }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: u64, t: f64, steps: u64) -> SampleRecord {
        SampleRecord {
            k,
            t,
            x: 0.0,
            u: 0.0,
            steps,
        }
    }

    /// Issue 24 item 8: a summary.json edited to plant_steps = 1e15
    /// replayed 1e15 steps of a 0.5 s scenario.
    #[test]
    fn the_replayed_length_is_held_to_the_scenario_and_the_records() {
        let scn = Scenario::builtin("samg1-rt").unwrap();
        let n = scn.total_steps;
        let m = scn.steps_per_sample;
        let h = scn.plant.h;
        let all: Vec<SampleRecord> = (0..scn.samples)
            .map(|k| sample(k, (k * m) as f64 * h, scn.steps_in_sample(k)))
            .collect();
        assert_eq!(recorded_end(&scn, &all), n);
        assert_eq!(length(&scn, n, &all), n);
        assert_eq!(length(&scn, 1_000_000_000_000_000, &all), n);
        assert_eq!(length(&scn, 0, &all), n, "the records reach the end");
        // An interrupted run: its summary's count stands when the records
        // agree, and the records' end is the least it can be.
        let cut = &all[..10];
        assert_eq!(length(&scn, 10 * m, cut), 10 * m);
        assert_eq!(length(&scn, 3, cut), 10 * m);
        // Edited rows read without overflow.
        let wild = [sample(0, 1e300, u64::MAX), sample(1, f64::NAN, 5)];
        assert_eq!(length(&scn, u64::MAX, &wild), n);
    }
}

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
use crate::rows::TimingRow;
use crate::Scenario;

/// Re-run `scn` with the recorded `timing` over `total_steps` plant steps.
pub fn replay(scn: &Scenario, timing: &[TimingRow], total_steps: u64) -> RunResult {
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

//! The in-process engine: the one plant loop over the simulated plant, with
//! the control law called directly (no processes, no transport), as
//! `tauguard sim`, `sweep` and the tests run it. Two-process lockstep runs
//! the same loop and the same device, so both produce the same bits.

use crate::control::Law;
use crate::outcome::End;
use crate::plant::{SimDevice, SimPlant};
use crate::plant_loop::sampled::{run_periodic, InProcess};
use crate::plant_loop::{LoopResult, PlantLoop};
use crate::premise::Premise;
use crate::records::MemoryRecords;
use crate::report::RunMode;
use crate::rows::SampleRecord;
use crate::stop::StopFlag;
use crate::Scenario;

pub use crate::report::{SampleStats, Summary};

/// A finished in-process run.
pub struct RunResult {
    /// The loop's result (summary, verdict, timing, excursions).
    pub result: LoopResult<MemoryRecords>,
    /// How the loop ended (interrupted by a signal, or completed).
    pub end: End,
}

impl RunResult {
    /// The summary.
    pub fn summary(&self) -> &Summary {
        &self.result.summary
    }

    /// Every sample, in order.
    pub fn samples(&self) -> Vec<SampleRecord> {
        self.result.rec.samples.iter().map(|r| r.0).collect()
    }

    /// The records.
    pub fn records(&self) -> &MemoryRecords {
        &self.result.rec
    }
}

/// The simulated plant of `scn` as a device, the safe command in force.
pub fn sim_device(scn: &Scenario) -> SimDevice {
    SimDevice::new(SimPlant::new(scn.plant), scn.safe_command)
}

/// Run `scn` in process, to its end or until `stop` is requested.
/// `progress(fraction)` is called about a hundred times.
pub fn run_with(
    scn: &Scenario,
    stop: &StopFlag,
    premise: &Premise,
    progress: impl FnMut(f64),
) -> RunResult {
    let start = std::time::Instant::now();
    let mut src = InProcess::new(Law(scn.law), scn.plant.h, scn.safe_command);
    // The simulated device cannot fail, so neither can the loop's start.
    let rec = MemoryRecords::for_samples(scn.samples);
    let mut lp = match PlantLoop::new(scn, sim_device(scn), rec) {
        Ok(lp) => lp,
        Err(e) => unreachable!("the simulated plant failed: {e}"),
    };
    let end = run_periodic(&mut lp, &mut src, stop, progress);
    let result = lp.finish(RunMode::Sim, start.elapsed().as_secs_f64(), premise);
    RunResult { result, end }
}

/// Run a user's controller `ctrl` against a user's device `dev` (a
/// [`crate::plant::ModelDevice`] of their [`crate::plant::PlantModel`], or
/// [`sim_device`] for the paper's plant) in process, at engine speed, with
/// `scn`'s timing and faults. The sets watched and the bound held against
/// are the controller's declaration's ([`Scenario::declared_by`]); no
/// region is verified for a law tauguard does not know, so the verdict
/// rests on the declared bound alone.
pub fn run_custom<C: tauguard_core::control::Controller, D: crate::plant::Device>(
    scn: &Scenario,
    ctrl: C,
    dev: D,
    stop: &StopFlag,
) -> Result<RunResult, crate::exit::Failure> {
    let scn = scn.declared_by(ctrl.declaration());
    let start = std::time::Instant::now();
    let mut src = InProcess::new(ctrl, scn.plant.h, scn.safe_command);
    let mut lp = PlantLoop::new(&scn, dev, MemoryRecords::default())?;
    let end = run_periodic(&mut lp, &mut src, stop, |_| {});
    let result = lp.finish(
        RunMode::Sim,
        start.elapsed().as_secs_f64(),
        &Premise::theorem_only(),
    );
    Ok(RunResult { result, end })
}

/// Run `scn` in process to its end, judged against its premises (the
/// theorem and, where one is verified, the region).
pub fn run_in_process(scn: &Scenario, progress: impl FnMut(f64)) -> RunResult {
    run_with(scn, &StopFlag::never(), &Premise::of(scn), progress)
}

/// Write the run folder of an in-process run (scenario copy, the CSV
/// records, `summary.json`) and return its report.
pub fn write_run(
    dir: &std::path::Path,
    scn: &Scenario,
    r: &RunResult,
) -> std::io::Result<crate::report::RunReport> {
    std::fs::create_dir_all(dir)?;
    crate::records::write_atomic(&dir.join("scenario.toml"), scn.to_toml().as_bytes())?;
    r.result.rec.write(dir, &r.result.excursions)?;
    let report = r.result.report(&r.end, None);
    crate::records::write_json(&dir.join("summary.json"), &report)?;
    Ok(report)
}

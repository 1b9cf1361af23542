//! `tauguard check SCENARIO`: validate only.

use std::process::ExitCode;

use anyhow::Result;

use crate::cli::CheckArgs;
use crate::print;

/// Validate the scenario and print its theory.
pub fn run(a: CheckArgs) -> Result<ExitCode> {
    let scn = crate::command::load_scenario(&a.scenario)?;
    print::warnings(&scn);
    print::theory_of(&scn);
    println!("ok: {} is a valid scenario", a.scenario.display());
    Ok(ExitCode::SUCCESS)
}

//! One module per subcommand.

pub mod bench;
pub mod check;
pub mod replay;
pub mod report;
pub mod run;
pub mod sim;
pub mod soak;
pub mod sweep;
pub mod tune;

use std::path::Path;

use anyhow::Result;
use tauguard::Scenario;

/// A scenario argument: a file, or the name of a built-in scenario
/// (`samg1`, `pert`, `lvb-bfa`, `lvb-linear`, `ic-0.201`, `ic-201`).
pub fn load_scenario(arg: &Path) -> Result<Scenario> {
    if !arg.exists() {
        if let Some(s) = arg.to_str().and_then(Scenario::builtin) {
            return Ok(s);
        }
        if arg.extension().is_none() {
            let names: Vec<&str> = tauguard::scenario::BUILTIN
                .iter()
                .map(|(n, _)| *n)
                .collect();
            anyhow::bail!(
                "{}: no such file and no built-in scenario of that name (built in: {})",
                arg.display(),
                names.join(", ")
            );
        }
    }
    Ok(Scenario::load(arg)?)
}

//! One module per subcommand.

pub mod check;
pub mod replay;
pub mod report;
pub mod run;
pub mod sim;
pub mod soak;
pub mod sweep;
pub mod tune;
pub mod verify;

use std::path::Path;

use anyhow::Result;
use tauguard::Scenario;

/// A scenario argument: a file, or the name of a built-in scenario.
pub fn load_scenario(arg: &Path) -> Result<Scenario> {
    Ok(Scenario::from_arg(arg)?)
}

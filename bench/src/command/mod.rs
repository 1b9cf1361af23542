//! One module per subcommand.

pub mod bench;
pub mod check;
pub mod report;
pub mod run;
pub mod sim;
pub mod tune;

//! One module per subcommand.

pub mod check;
pub mod sim;
pub mod tune;

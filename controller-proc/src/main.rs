//! `tauguard-controller`: the controller process, standalone (the same code
//! `tauguard controller` runs).

use clap::Parser;

fn main() -> std::process::ExitCode {
    controller_proc::main_with(controller_proc::Args::parse())
}

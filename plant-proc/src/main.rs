//! `tauguard-plant`: the plant process, standalone (the same code
//! `tauguard plant` runs).

use clap::Parser;

fn main() -> std::process::ExitCode {
    plant_proc::main_with(plant_proc::Args::parse())
}

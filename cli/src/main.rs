//! `tauguard`, the user's CLI: parses arguments and dispatches to one file
//! per subcommand in `command/`. The exit code is decided at this edge
//! ([`code_of`], from `tauguard::exit`'s table, README's "Exit codes"): 0 ok, 1 the run's
//! verdict failed `--check` (or a comparison / a tuning check said no), 2
//! bad input, and the run's own codes (3..9, 130) for `run`.

mod cli;
mod command;
mod guard;
mod live;
mod print;

use std::process::ExitCode;

use clap::Parser;
use tauguard::exit;

fn main() -> ExitCode {
    // Who may read the records it writes: refused first when unreadable.
    if let Err(e) = tauguard::files::Sharing::from_env() {
        eprintln!("tauguard: error: {e}");
        return exit::exit_code(exit::BAD_INPUT);
    }
    let cli = cli::Cli::parse();
    let (version, commit) = command::tool();
    tauguard::report::Provenance::set_tool(version, commit);
    let result = match cli.command {
        cli::Command::Sim(a) => command::sim::run(a),
        cli::Command::Check(a) => command::check::run(a),
        cli::Command::Tune(a) => command::tune::run(a),
        cli::Command::Run(a) => command::run::run(a),
        cli::Command::Report(a) => command::report::run(a),
        cli::Command::Soak(a) => command::soak::run(a),
        cli::Command::Replay(a) => command::replay::run(a),
        cli::Command::Sweep(a) => command::sweep::run(a),
        cli::Command::Diff(a) => command::diff::run(a),
        cli::Command::Verify(a) => command::verify::run(a),
        cli::Command::Map(a) => command::map::run(a),
        cli::Command::Qualify(a) => command::qualify::run(a),
        cli::Command::Plan(a) => command::qualify::run(cli::QualifyArgs { plan: true, ..a }),
        cli::Command::Bench(b) => tauguard_bench::run(b),
        cli::Command::Plant(a) => return plant_proc::main_with(a),
        cli::Command::Controller(a) => return controller_proc::main_with(a),
    };
    exit::exit_code(code_of(result))
}

/// The one place the command's exit code is decided: its own (a constant
/// of `tauguard::exit`'s table, README's "Exit codes"), or for an error the
/// code it carries ([`command::Coded`]), else bad input.
fn code_of(result: anyhow::Result<u8>) -> u8 {
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("tauguard: error: {e:#}");
            e.chain()
                .find_map(|c| c.downcast_ref::<command::Coded>())
                .map_or(exit::BAD_INPUT, |c| c.code)
        }
    }
}

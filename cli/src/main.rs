//! `tauguard`, the user's CLI: parses arguments and dispatches to one file
//! per subcommand in `command/`. The exit code is decided at this edge
//! ([`code_of`], from `tauguard::exit`'s table, README's "Exit codes"): 0 ok, 1 the run's
//! verdict failed `--check` (or a comparison / a tuning check said no), 2
//! bad input, and the run's own codes (3..9, 130) for `run`. Under
//! `--json` every outcome, a refused command line too, is one JSON
//! document on stdout ([`json`]).

mod cli;
mod command;
mod guard;
mod json;
mod live;
mod print;

use std::ffi::OsString;
use std::process::ExitCode;

use clap::Parser;
use tauguard::exit;

fn main() -> ExitCode {
    // Who may read the records it writes: refused first when unreadable.
    if let Err(e) = tauguard::files::Sharing::from_env() {
        eprintln!("tauguard: error: {e}");
        return exit::exit_code(exit::BAD_INPUT);
    }
    let args: Vec<OsString> = std::env::args_os().collect();
    let cli = match cli::Cli::try_parse_from(&args) {
        Ok(cli) => cli,
        Err(e) => return refused(&args, &e),
    };
    let (name, json) = (cli.command.name(), cli.command.json());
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
    exit::exit_code(code_of(name, json, result))
}

/// A command line clap refused: its help or version (exit 0), or its
/// error on stderr and, when it asked for `--json`, as the error document
/// on stdout; bad input (exit 2).
fn refused(args: &[OsString], e: &clap::Error) -> ExitCode {
    let _ = e.print();
    if e.exit_code() == 0 {
        return exit::exit_code(exit::OK);
    }
    if json::asked_in(args) {
        let command = args
            .get(1)
            .and_then(|a| a.to_str())
            .filter(|a| !a.starts_with('-'));
        json::print_parse_error(command, e);
    }
    exit::exit_code(exit::BAD_INPUT)
}

/// The one place the command's exit code is decided: its own (a constant
/// of `tauguard::exit`'s table, README's "Exit codes"), or for an error the
/// code it carries ([`command::Coded`]), else bad input. Under `--json` the
/// error is also the command's document.
fn code_of(command: &str, json: bool, result: anyhow::Result<u8>) -> u8 {
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("tauguard: error: {e:#}");
            let code = e
                .chain()
                .find_map(|c| c.downcast_ref::<command::Coded>())
                .map_or(exit::BAD_INPUT, |c| c.code);
            if json {
                json::print_error(Some(command), &e, code);
            }
            code
        }
    }
}

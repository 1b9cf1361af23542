//! `tauguard-bridge`: parses arguments and runs the bridge, the probe or
//! the bench. Exit codes: see `tauguard_bridge::exit` and docs/CROSS_HOST.md.

use std::process::ExitCode;

use clap::Parser;
use tauguard_bridge::cli::{Cli, Command};
use tauguard_bridge::exit;

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Zenoh's own diagnostics, when RUST_LOG asks for them.
    zenoh::try_init_log_from_env();
    match cli.command {
        Command::Run(a) => {
            let opts = match a.options() {
                Ok(o) => o,
                Err(e) => {
                    eprintln!("tauguard-bridge: error: {e}");
                    return ExitCode::from(exit::BAD_INPUT);
                }
            };
            if opts.link.tls.is_none() {
                eprintln!(
                    "tauguard-bridge: WARNING: --insecure: the link is plain TCP, neither authenticated nor encrypted; anyone who reaches {} can read the states and inject commands that move the plant",
                    opts.link.listen.iter().chain(&opts.link.connect).cloned().collect::<Vec<_>>().join(", ")
                );
            }
            let stop = match tauguard::stop::StopFlag::install() {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("tauguard-bridge: error: cannot install the signal handlers: {e}");
                    return ExitCode::from(exit::TRANSPORT);
                }
            };
            ExitCode::from(tauguard_bridge::bridge::run(&opts, &stop).code)
        }
        Command::Probe(a) => match tauguard_bridge::probe::run(&a) {
            Ok(rep) => {
                let text = serde_json::to_string_pretty(&rep).unwrap_or_default();
                match &a.report {
                    Some(p) => {
                        if let Err(e) = std::fs::write(p, text) {
                            eprintln!("tauguard-bridge: error: {}: {e}", p.display());
                            return ExitCode::from(exit::BAD_INPUT);
                        }
                    }
                    None => println!("{text}"),
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("tauguard-bridge: error: {e:#}");
                ExitCode::from(exit::BAD_INPUT)
            }
        },
        Command::Bench(a) => match tauguard_bridge::bench::run(&a) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("tauguard-bridge: bench: error: {e:#}");
                ExitCode::from(exit::TRANSPORT)
            }
        },
        Command::BenchPeer(a) => tauguard_bridge::bench::peer(&a),
    }
}

//! The one contract of `--json`: a command asked for JSON prints exactly
//! one document on stdout, its result or, when it fails, an error document
//! (the exit code, the message, every rejected field with its value and
//! rule); clap's own parse errors included.
//!
//! The error document:
//!
//! ```json
//! { "error": { "command": "sim", "exit_code": 2, "exit": "bad input",
//!              "message": "scenario ... has 1 invalid value(s): ...",
//!              "invalid": [ { "field": "controller.tau", "value": "-1",
//!                             "rule": "must be > 0", "assumption": null } ] } }
//! ```
//!
//! `invalid` is empty when the failure names no field (a missing run
//! folder). A command whose result is a report and that still fails (a run
//! whose process died, exit 3..9; an interruption, 130) prints the report
//! with the same `error` member beside it ([`failure`]).

use std::ffi::OsString;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;
use tauguard::scenario::{FieldError, ScenarioError};

/// Whether the command's document was printed (there is only one).
static PRINTED: AtomicBool = AtomicBool::new(false);

/// Print the command's one JSON document on stdout.
pub fn print(value: &impl Serialize) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    println!("{text}");
    PRINTED.store(true, Ordering::Relaxed);
    Ok(())
}

/// Whether a command line that clap refused asked for JSON: a `--json`
/// before any `--` (clap did not get far enough to say which command).
pub fn asked_in(args: &[OsString]) -> bool {
    args.iter()
        .skip(1)
        .take_while(|a| *a != "--")
        .any(|a| a == "--json")
}

/// A flag's value a command refused after clap parsed it (exit 2): the
/// flag, the value and the rule, which the error document carries as it
/// carries a scenario's rejected fields.
#[derive(Debug)]
pub struct Rejected(pub FieldError);

/// A [`Rejected`] flag value, as an error.
pub fn rejected(
    field: impl Into<String>,
    value: impl ToString,
    rule: impl Into<String>,
) -> anyhow::Error {
    anyhow::Error::new(Rejected(FieldError {
        field: field.into(),
        value: value.to_string(),
        rule: rule.into(),
        assumption: None,
    }))
}

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for Rejected {}

/// The `error` member: what every failure under `--json` says.
#[derive(Debug, Serialize)]
struct ErrorMember {
    /// The command (`sim`), when the command line named one.
    command: Option<String>,
    /// The exit code (README's "Exit codes").
    exit_code: u8,
    /// Its short name (`tauguard::exit::TABLE`).
    exit: &'static str,
    /// The error with its causes, as stderr has it.
    message: String,
    /// Every rejected scenario field or flag (may be empty).
    invalid: Vec<FieldError>,
}

/// An error document: the `error` member alone.
#[derive(Debug, Serialize)]
struct ErrorDocument {
    error: ErrorMember,
}

fn member(
    command: Option<&str>,
    code: u8,
    message: String,
    invalid: Vec<FieldError>,
) -> ErrorMember {
    ErrorMember {
        command: command.map(str::to_string),
        exit_code: code,
        exit: tauguard::exit::describe(i32::from(code)),
        message,
        invalid,
    }
}

/// The `error` member of a command's document that ends in a failure the
/// command itself reports (a run whose process failed, an interrupted
/// simulation): beside the report, as in an error document.
pub fn failure(command: &str, code: u8, message: String) -> serde_json::Value {
    serde_json::to_value(member(Some(command), code, message, Vec::new())).unwrap_or_default()
}

/// Print an error document as the command's one document.
fn print_error_document(error: ErrorMember) {
    if print(&ErrorDocument { error }).is_err() {
        eprintln!("tauguard: error: the error document could not be printed");
    }
}

/// The values an error rejects, from anywhere in its chain: a scenario's
/// broken rules, or a flag a command refused.
fn invalid_of(e: &anyhow::Error) -> Vec<FieldError> {
    for cause in e.chain() {
        if let Some(ScenarioError::Invalid { errors, .. }) = cause.downcast_ref::<ScenarioError>() {
            return errors.clone();
        }
        if let Some(Rejected(i)) = cause.downcast_ref::<Rejected>() {
            return vec![i.clone()];
        }
    }
    Vec::new()
}

/// Print the error document of a command that failed with `e` and exits
/// `code`, unless its one document is already out (then stderr has it).
pub fn print_error(command: Option<&str>, e: &anyhow::Error, code: u8) {
    if PRINTED.load(Ordering::Relaxed) {
        return;
    }
    print_error_document(member(command, code, format!("{e:#}"), invalid_of(e)));
}

/// The error document of a command line clap refused (exit 2): the
/// argument, the value and the rule when clap names them.
pub fn print_parse_error(command: Option<&str>, e: &clap::Error) {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    // `--duration <DURATION>`: the flag alone.
    let flag = |arg: &str| arg.split_whitespace().next().unwrap_or(arg).to_string();
    let rendered = e.render().to_string();
    // What clap said, without its `error: ` and the usage and tips after.
    let message = rendered
        .lines()
        .take_while(|l| !l.is_empty() && !l.starts_with("Usage:"))
        .collect::<Vec<_>>()
        .join("\n")
        .trim_start_matches("error: ")
        .to_string();
    let invalid = match (
        e.get(ContextKind::InvalidArg),
        e.get(ContextKind::InvalidValue),
    ) {
        (Some(ContextValue::String(arg)), Some(ContextValue::String(value))) => vec![FieldError {
            field: flag(arg),
            value: value.clone(),
            rule: std::error::Error::source(e).map_or_else(|| message.clone(), ToString::to_string),
            assumption: None,
        }],
        (Some(ContextValue::Strings(args)), _)
            if e.kind() == ErrorKind::MissingRequiredArgument =>
        {
            args.iter()
                .map(|a| FieldError {
                    field: flag(a),
                    value: String::new(),
                    rule: "required".to_string(),
                    assumption: None,
                })
                .collect()
        }
        _ => Vec::new(),
    };
    print_error_document(member(command, tauguard::exit::BAD_INPUT, message, invalid));
}

//! The exit codes of tauguard's binaries, in one table ([`TABLE`], which
//! README.md's "Exit codes" lists: a test holds the two to each other), and
//! the one place each binary turns its result into one ([`exit_code`],
//! [`process_exit`], [`exit_now`]).

use std::process::ExitCode;

/// The run completed (or the command succeeded).
pub const OK: u8 = 0;
/// A check said no: the run's verdict failed `--check` (the launcher), a
/// design is infeasible (`tune`), a replay differs, a diff regresses, a
/// soak lost samples. Never a process's of a run.
pub const VERDICT_FAILED: u8 = 1;
/// Bad input: scenario, arguments, run id, a core this machine lacks.
pub const BAD_INPUT: u8 = 2;
/// The peer process died or disconnected mid-run.
pub const PEER_LOST: u8 = 3;
/// The peer stayed silent past the timeout (hung), or never connected.
pub const PEER_TIMEOUT: u8 = 4;
/// The transport failed (iceoryx2 error, incompatible layout).
pub const TRANSPORT: u8 = 5;
/// The peer broke the protocol (sequence gap, wrong sample index).
pub const PROTOCOL: u8 = 6;
/// Writing the run's records failed.
pub const IO: u8 = 7;
/// A real-time knob the scenario required (`rt.require = true`) was refused.
pub const RT_REFUSED: u8 = 8;
/// The plant device (a hardware driver) reported an error.
pub const DEVICE: u8 = 9;
/// Interrupted by SIGINT or SIGTERM; records flushed.
pub const INTERRUPTED: u8 = 130;

/// Every exit code and its short name: the table README.md's "Exit codes"
/// lists, row for row (its second column is this name).
pub const TABLE: [(u8, &str); 11] = [
    (OK, "ok"),
    (VERDICT_FAILED, "verdict failed"),
    (BAD_INPUT, "bad input"),
    (PEER_LOST, "peer lost (died or disconnected)"),
    (PEER_TIMEOUT, "peer timeout (silent, or never connected)"),
    (TRANSPORT, "transport error"),
    (PROTOCOL, "protocol error"),
    (IO, "i/o error"),
    (RT_REFUSED, "required real-time setup refused"),
    (DEVICE, "plant device error"),
    (INTERRUPTED, "interrupted"),
];

/// A short name for an exit code.
pub fn describe(code: i32) -> &'static str {
    TABLE.iter().find(|(c, _)| i32::from(*c) == code).map_or(
        "not a tauguard exit code: counted as the process died",
        |(_, name)| name,
    )
}

/// Whether `code` is one of tauguard's own exit codes for a process of a
/// run (the table's but 0 and 1). `1` is not: only the launcher's `--check`
/// gives it, so a process (a hardware driver) exiting 1, or a panic's 101,
/// died.
pub fn is_process_code(code: i32) -> bool {
    code != i32::from(OK) && code != i32::from(VERDICT_FAILED) && in_table(code)
}

fn in_table(code: i32) -> bool {
    TABLE.iter().any(|(c, _)| i32::from(*c) == code)
}

/// The launcher's exit code for a process that failed with `code`: its own
/// when it is one of tauguard's, else [`PEER_LOST`] (the process died, as
/// a signal would have killed it).
pub fn launcher_code(code: i32) -> u8 {
    if is_process_code(code) {
        code as u8
    } else {
        PEER_LOST
    }
}

/// A binary's exit code, at its edge: one of [`TABLE`]'s (a code outside
/// it is a bug, and exits as the process died, [`PEER_LOST`]).
pub fn exit_code(code: u8) -> ExitCode {
    debug_assert!(
        in_table(i32::from(code)),
        "exit code {code} is not in the table"
    );
    if in_table(i32::from(code)) {
        ExitCode::from(code)
    } else {
        ExitCode::from(PEER_LOST)
    }
}

/// A process of a run (plant, controller, a driver) at its edge: its
/// failure printed as `program: error: ...` and its code returned.
pub fn process_exit(program: &str, result: Result<(), Failure>) -> ExitCode {
    match result {
        Ok(()) => exit_code(OK),
        Err(f) => {
            eprintln!("{program}: error: {f}");
            exit_code(f.code)
        }
    }
}

/// End the process now with `code`, from a thread that is not the one
/// returning from `main` (a stop guard, a watchdog on a helper process):
/// the one `std::process::exit` of tauguard's binaries.
pub fn exit_now(code: u8) -> ! {
    debug_assert!(
        in_table(i32::from(code)),
        "exit code {code} is not in the table"
    );
    std::process::exit(i32::from(code))
}

/// The longest duration a flag may give, seconds (a day: beyond that a
/// timeout is a typo, and every bound derived from it stays representable).
pub const MAX_FLAG_SECONDS: f64 = 86_400.0;

/// Parse a duration flag in seconds: a finite number in
/// `(0, MAX_FLAG_SECONDS]` (clap names the flag in its error).
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number of seconds"))?;
    if !(v.is_finite() && v > 0.0 && v <= MAX_FLAG_SECONDS) {
        return Err(format!(
            "{s} s: must be a finite number of seconds > 0 and <= {MAX_FLAG_SECONDS}"
        ));
    }
    Ok(v)
}

/// A process failure with the exit code it maps to.
#[derive(Debug)]
pub struct Failure {
    /// Exit code (one of this module's constants).
    pub code: u8,
    /// What happened, with its causes.
    pub message: String,
}

impl Failure {
    /// A failure with `code` and the error's whole chain of causes.
    pub fn new(code: u8, error: impl std::fmt::Display) -> Self {
        Failure {
            code,
            message: error.to_string(),
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} (exit {}: {})",
            self.message,
            self.code,
            describe(self.code as i32)
        )
    }
}

impl From<crate::transport::ChannelError> for Failure {
    fn from(e: crate::transport::ChannelError) -> Self {
        use crate::transport::ChannelError as C;
        let code = match e {
            C::BadRunId => BAD_INPUT,
            C::LayoutVersion { .. } | C::IncompatibleLayout(_) | C::StateLinkMismatch { .. } => {
                PROTOCOL
            }
            _ => TRANSPORT,
        };
        Failure::new(code, e)
    }
}

impl From<crate::transport::WaitError> for Failure {
    fn from(e: crate::transport::WaitError) -> Self {
        use crate::transport::WaitError as W;
        let code = match e {
            W::PeerDead | W::PeerGone => PEER_LOST,
            W::Timeout(_) => PEER_TIMEOUT,
            W::Stopped => INTERRUPTED,
            W::Channel(c) => return c.into(),
        };
        Failure::new(code, e)
    }
}

/// Seconds from a command-line float, clamped to a sane range.
pub fn secs(s: f64) -> std::time::Duration {
    std::time::Duration::from_secs_f64(if s.is_finite() {
        s.clamp(0.001, 1e6)
    } else {
        1.0
    })
}

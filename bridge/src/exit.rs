//! The exit codes of `tauguard-bridge` (documented in docs/CROSS_HOST.md),
//! numbered as the runtime's where they mean the same.

/// The run ended cleanly: its end passed through this bridge and the local
/// process left.
pub const OK: u8 = 0;
/// Bad input: arguments, configuration file, certificates, run id.
pub const BAD_INPUT: u8 = 2;
/// The local process (plant or controller on this host) died or left
/// before the run's end passed through.
pub const LOCAL_LOST: u8 = 3;
/// Transport error: iceoryx2 or Zenoh could not be opened or failed.
pub const TRANSPORT: u8 = 5;
/// Protocol error: the other bridge or the local process speaks another
/// layout version or message size.
pub const PROTOCOL: u8 = 6;
/// The link was lost: nothing from the other bridge for `--link-timeout`
/// (or it never came within `--connect-timeout`).
pub const LINK_LOST: u8 = 10;
/// The other host's side ended mid-run (its process was lost, its bridge
/// was interrupted or gave up): this bridge let its own process go.
pub const REMOTE_LOST: u8 = 11;
/// Interrupted by SIGINT or SIGTERM.
pub const INTERRUPTED: u8 = 130;

/// A short name for an exit code.
pub fn describe(code: u8) -> &'static str {
    match code {
        OK => "ok",
        BAD_INPUT => "bad input",
        LOCAL_LOST => "local process lost",
        TRANSPORT => "transport error",
        PROTOCOL => "protocol error",
        LINK_LOST => "link lost",
        REMOTE_LOST => "remote side lost",
        INTERRUPTED => "interrupted",
        _ => "unexpected exit code",
    }
}

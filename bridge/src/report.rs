//! What a bridge counted, written as JSON (`--report FILE`) and summed up
//! on stderr when it ends: every message forwarded, delivered, dropped as
//! stale or refused, sequence gaps of the commands, link silences, the
//! clock offset, and how it ended.

use serde::Serialize;

use crate::clock::Probe;
use crate::envelope::Ending;
use crate::Side;

/// One channel's counts.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ChannelCounts {
    /// Received from the local process.
    pub from_local: u64,
    /// Put on the network (states: the newest only, at most every
    /// `--state-period-us`).
    pub sent: u64,
    /// Local states not sent because a newer one replaced them first.
    pub replaced_before_sending: u64,
    /// Accepted from the network.
    pub received: u64,
    /// Delivered to the local process.
    pub delivered: u64,
    /// States dropped as stale (older than one delivered, or replaced by a
    /// newer one due at the same time).
    pub stale_dropped: u64,
    /// Commands: sequence numbers skipped (a gap of n counts n).
    pub missing: u64,
    /// Commands: gaps (runs of missing sequence numbers).
    pub gaps: u64,
    /// Commands: repeats of the last sequence number (dropped).
    pub duplicates: u64,
    /// Commands: older than the last one (dropped).
    pub out_of_order: u64,
}

/// Messages refused, by reason.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Refusals {
    /// Malformed envelopes.
    pub malformed: u64,
    /// Envelopes of another run id.
    pub run_id: u64,
    /// From another bridge session than the paired one.
    pub session: u64,
    /// From a bridge claiming this bridge's own side.
    pub side: u64,
    /// Of another layout version.
    pub layout_version: u64,
    /// Of another payload size.
    pub size: u64,
    /// Of a kind this side does not accept (a command sent to the
    /// controller's host, a state to the plant's).
    pub kind: u64,
    /// Local messages from another publisher than the run's own process.
    pub foreign_publisher: u64,
}

/// The link's health.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct LinkCounts {
    /// Silences of the other bridge longer than three heartbeats.
    pub silences: u64,
    /// The longest, ms.
    pub longest_silence_ms: f64,
    /// Statuses received.
    pub statuses: u64,
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// This bridge's side.
    pub side: Side,
    /// The run id.
    pub run_id: String,
    /// Exit code.
    pub exit_code: u8,
    /// How it ended.
    pub ending: Ending,
    /// Why, in words.
    pub message: String,
    /// The other bridge's session (hex), once paired.
    pub remote_session: Option<String>,
    /// The other bridge's ending, as it said.
    pub remote_ending: Option<Ending>,
    /// `--delay-us`.
    pub delay_us: u64,
    /// Whether the link was plain TCP (`--insecure`).
    pub insecure: bool,
    /// States (what the plant publishes).
    pub states: ChannelCounts,
    /// Commands (what the controller publishes).
    pub commands: ChannelCounts,
    /// Refusals.
    pub refused: Refusals,
    /// The link.
    pub link: LinkCounts,
    /// The clock offset to the other host (remote - local) and its probe's
    /// round trip, the best of the last ones.
    pub clock: Option<Probe>,
    /// The largest error bound of the offset when a message was rebased
    /// (half the probe's round trip, plus the drift since), ns: what the
    /// rebased clock fields (`t0_ns`, `publish_ns`, and so `transport_ns`)
    /// may be off by.
    pub clock_error_max_ns: u64,
    /// Clock probes taken.
    pub clock_probes: u64,
    /// Seconds from start to the end.
    pub wall_seconds: f64,
}

impl Report {
    /// The one-paragraph summary for stderr.
    pub fn summary(&self) -> String {
        let c = &self.commands;
        let s = &self.states;
        let r = &self.refused;
        let refused = r.malformed
            + r.run_id
            + r.session
            + r.side
            + r.layout_version
            + r.size
            + r.kind
            + r.foreign_publisher;
        format!(
            "tauguard-bridge ({} side, run {}): {} (exit {}: {}); commands sent {} received {} delivered {} (missing {} in {} gaps, {} duplicates, {} out of order); states sent {} received {} delivered {} (stale dropped {}); refused {refused}; link silences {} (longest {:.1} ms){}",
            self.side.name(),
            self.run_id,
            self.message,
            self.exit_code,
            crate::exit::describe(self.exit_code),
            c.sent,
            c.received,
            c.delivered,
            c.missing,
            c.gaps,
            c.duplicates,
            c.out_of_order,
            s.sent,
            s.received,
            s.delivered,
            s.stale_dropped,
            self.link.silences,
            self.link.longest_silence_ms,
            self.clock.map_or(String::new(), |p| format!(
                "; clock offset {:+.1} us (+-{:.1} us)",
                p.offset_ns as f64 / 1e3,
                p.rtt_ns as f64 / 2e3
            )),
        )
    }
}

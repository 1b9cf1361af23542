//! The bridge's loop: pair with the other host's bridge, wait until both
//! local processes are there, then stand in for the remote process on this
//! host's shared memory, forwarding the local process's messages to the
//! network and the network's to it, until the run ends, a side is lost or
//! the link is.
//!
//! One thread owns the iceoryx2 ports; Zenoh's callbacks hand it what
//! arrives through a channel, so it wakes at once for the network and polls
//! the local subscriber every `--poll-us`.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Duration;

use tauguard::stop::StopFlag;
use tauguard::timing::mono_ns;
use tauguard::transport::msg::{CMD_FINAL, STATE_FINAL};
use tauguard::transport::{
    ChannelError, ControlCommand, PlantState, RunId, Versioned, Wire, LAYOUT_VERSION,
};

use crate::clock::ClockOffset;
use crate::config::LinkConfig;
use crate::envelope::{self, Ending, Header, Kind, Refused, Status};
use crate::exit;
use crate::local::{Local, Received};
use crate::net::{Incoming, Net};
use crate::report::{ChannelCounts, LinkCounts, Refusals, Report};
use crate::trace::{self, Hop, Trace};
use crate::Side;

/// How often a bridge sends its status (heartbeat and clock probe) and
/// looks at its local process.
pub const HEARTBEAT_NS: u64 = 10_000_000;
/// A gap in what the other bridge sends longer than this is a silence.
const SILENCE_NS: u64 = 3 * HEARTBEAT_NS;
/// A delay-queue release closer than this is waited for spinning (a
/// sleep's wake-up is not that precise).
const SPIN_BELOW_NS: u64 = 30_000;
/// After the other side said the run ended there, how long the local
/// process may stay before the bridge lets it go.
const END_GRACE_NS: u64 = 2_000_000_000;
/// Clock probes before the ports open (the best of them bounds the error
/// of the plant's step 0 rebased for the controller).
const MIN_PROBES: u64 = 8;
/// While the local process is not there, reopen the services every this
/// many heartbeats (see [`Local::reopen`]).
const REOPEN_BEATS: u64 = 50;
/// Messages waiting in the delay queue at most (a longer queue drops its
/// oldest state; commands are never dropped but the bridge fails first).
const QUEUE_MAX: usize = 1 << 16;

/// How a bridge runs.
#[derive(Debug, Clone)]
pub struct Options {
    /// Which host it serves.
    pub side: Side,
    /// The run.
    pub run_id: RunId,
    /// The link.
    pub link: LinkConfig,
    /// Extra latency added to every state or command this bridge receives
    /// from the network, ns (`--delay-us`).
    pub delay_ns: u64,
    /// Nothing from the other bridge for this long: the link is lost.
    pub link_timeout_ns: u64,
    /// The other bridge and the local process must be there within this.
    pub connect_timeout_ns: u64,
    /// Poll the local process every this many ns (0: spin).
    pub poll_ns: u64,
    /// Forward the plant's newest state at most every this many ns.
    pub state_period_ns: u64,
    /// After delivering a message to the local process, poll it without
    /// sleeping for this many ns (its answer, in lockstep, comes within
    /// microseconds; a sleep's wake-up takes tens).
    pub spin_ns: u64,
    /// Where to write the report.
    pub report: Option<PathBuf>,
    /// The core to pin the bridge to (before Zenoh starts its threads, so
    /// they inherit it).
    pub core: Option<usize>,
    /// Write the hop timestamps of every message here (the bench's `--hops`).
    pub trace: Option<PathBuf>,
}

/// A message the bridge carries: its kind, how its channel behaves, which
/// of its fields name a clock.
pub trait Carried: Versioned + Wire {
    /// Its envelope kind.
    const KIND: Kind;
    /// Latest-value (states) or every one in order (commands).
    const LATEST: bool;
    /// Whether it ends the run.
    fn is_final(&self) -> bool;
    /// Rebase its clock fields from the remote's CLOCK_MONOTONIC to this
    /// host's (at this host's `now`).
    fn rebase(&mut self, clock: &ClockOffset, now: u64);
    /// The number that names it in a hop trace (the bench's round trip).
    fn trace_id(&self) -> u64;
}

impl Carried for PlantState {
    const KIND: Kind = Kind::State;
    const LATEST: bool = true;
    fn is_final(&self) -> bool {
        self.flags & STATE_FINAL != 0
    }
    fn rebase(&mut self, clock: &ClockOffset, now: u64) {
        // Step 0 at the latest it can be here: the controller's first
        // wake-up is never before the plant has started.
        self.t0_ns = clock.to_local_latest(self.t0_ns, now);
        self.mono_ns = clock.to_local(self.mono_ns);
    }
    fn trace_id(&self) -> u64 {
        self.seq
    }
}

impl Carried for ControlCommand {
    const KIND: Kind = Kind::Command;
    const LATEST: bool = false;
    fn is_final(&self) -> bool {
        self.flags & CMD_FINAL != 0
    }
    fn rebase(&mut self, clock: &ClockOffset, _now: u64) {
        self.wake_ns = clock.to_local(self.wake_ns);
        self.publish_ns = clock.to_local(self.publish_ns);
    }
    fn trace_id(&self) -> u64 {
        self.k
    }
}

/// How a bridge ended.
#[derive(Debug)]
pub struct Outcome {
    /// Its exit code.
    pub code: u8,
    /// Its report.
    pub report: Report,
}

/// Run a bridge to its end; writes its report when asked to.
pub fn run(opts: &Options, stop: &StopFlag) -> Outcome {
    tauguard::transport::quiet_logs();
    // Sleeps of tens of us must not be stretched by the default 50 us slack.
    let _ = nix::sys::prctl::set_timerslack(1);
    if let Some(core) = opts.core {
        let pin = tauguard::timing::pin_to_core(core);
        if !pin.took_effect {
            eprintln!(
                "tauguard-bridge: warning: --core {core} not applied: {}",
                pin.reason.unwrap_or_default()
            );
        }
    }
    let start = mono_ns();
    let outcome = match opts.side {
        Side::Plant => Bridge::<PlantState, ControlCommand>::start(opts, "state", "command")
            .map(|b| b.run(stop)),
        Side::Controller => Bridge::<ControlCommand, PlantState>::start(opts, "command", "state")
            .map(|b| b.run(stop)),
    };
    let mut outcome = outcome.unwrap_or_else(|(code, message)| Outcome {
        code,
        report: empty_report(opts, code, message),
    });
    outcome.report.wall_seconds = mono_ns().saturating_sub(start) as f64 / 1e9;
    if let Some(p) = &opts.report {
        if let Err(e) = tauguard::records::write_json(p, &outcome.report) {
            eprintln!(
                "tauguard-bridge: cannot write the report {}: {e}",
                p.display()
            );
        }
    }
    eprintln!("{}", outcome.report.summary());
    outcome
}

fn empty_report(opts: &Options, code: u8, message: String) -> Report {
    Report {
        side: opts.side,
        run_id: opts.run_id.as_str().to_string(),
        exit_code: code,
        ending: Ending::Failed,
        message,
        remote_session: None,
        remote_ending: None,
        delay_us: opts.delay_ns / 1000,
        insecure: opts.link.tls.is_none(),
        states: ChannelCounts::default(),
        commands: ChannelCounts::default(),
        refused: Refusals::default(),
        link: LinkCounts::default(),
        clock: None,
        clock_error_max_ns: 0,
        clock_probes: 0,
        wall_seconds: 0.0,
    }
}

fn channel_failure(e: ChannelError) -> (u8, String) {
    let code = match e {
        ChannelError::BadRunId => exit::BAD_INPUT,
        ChannelError::LayoutVersion { .. } | ChannelError::IncompatibleLayout(_) => exit::PROTOCOL,
        _ => exit::TRANSPORT,
    };
    (code, format!("local iceoryx2: {e}"))
}

/// What the other bridge has said of itself.
#[derive(Debug, Clone, Copy)]
struct Remote {
    session: [u8; 16],
    status: Status,
    /// When it was last heard from (any envelope), this host's clock.
    heard_ns: u64,
    /// `sent_ns` and arrival of its last status: the echo of the probe.
    probe_echo: (u64, u64),
    /// When it said the run ended there.
    ended_at: Option<u64>,
}

struct Queued<T> {
    release_ns: u64,
    msg: T,
}

struct Bridge<Up: Carried, Down: Carried> {
    opts: Options,
    run_id: String,
    local: Local<Up, Down>,
    net: Net,
    clock: ClockOffset,
    remote: Option<Remote>,
    queue: VecDeque<Queued<Down>>,
    buf: Vec<u8>,
    start_ns: u64,
    /// Envelope sequence numbers of this side's data and statuses.
    data_seq: u64,
    status_seq: u64,
    /// The newest local message not yet forwarded (latest-value channel).
    pending: Option<Up>,
    last_forward_ns: u64,
    /// The last data sequence number accepted from the network.
    last_in_seq: Option<u64>,
    /// The run's end (a final state or command) passed through here.
    end_passed: bool,
    /// The local process was seen with its ports.
    local_seen: bool,
    up: ChannelCounts,
    down: ChannelCounts,
    refused: Refusals,
    link: LinkCounts,
    session_refusal_said: bool,
    /// The largest error bound of the clock offset when a message was
    /// rebased.
    clock_error_max_ns: u64,
    /// Poll the local process without sleeping until then.
    spin_until: u64,
    trace: Option<Trace>,
    /// This side's hops: local receive, put, arrival, taken, local send.
    hops: [Hop; 5],
}

impl<Up: Carried, Down: Carried> Bridge<Up, Down> {
    fn start(
        opts: &Options,
        up_name: &'static str,
        down_name: &'static str,
    ) -> Result<Self, (u8, String)> {
        let role = format!("bridge-{}", opts.side.name());
        let local = Local::<Up, Down>::open(&opts.run_id, &role, up_name, down_name)
            .map_err(channel_failure)?;
        let net = Net::open(&opts.link, opts.run_id.as_str(), opts.side)
            .map_err(|e| (exit::TRANSPORT, e.to_string()))?;
        Ok(Bridge {
            opts: opts.clone(),
            run_id: opts.run_id.as_str().to_string(),
            local,
            net,
            clock: ClockOffset::default(),
            remote: None,
            queue: VecDeque::new(),
            buf: Vec::with_capacity(256),
            start_ns: mono_ns(),
            data_seq: 0,
            status_seq: 0,
            pending: None,
            last_forward_ns: 0,
            last_in_seq: None,
            end_passed: false,
            local_seen: false,
            up: ChannelCounts::default(),
            down: ChannelCounts::default(),
            refused: Refusals::default(),
            link: LinkCounts::default(),
            session_refusal_said: false,
            clock_error_max_ns: 0,
            spin_until: 0,
            trace: Trace::new(opts.trace.as_deref()),
            hops: match opts.side {
                Side::Plant => [
                    Hop::PlantBridgeLocalRecv,
                    Hop::PlantBridgePut,
                    Hop::PlantBridgeArrival,
                    Hop::PlantBridgeTaken,
                    Hop::PlantBridgeLocalSend,
                ],
                Side::Controller => [
                    Hop::CtrlBridgeLocalRecv,
                    Hop::CtrlBridgePut,
                    Hop::CtrlBridgeArrival,
                    Hop::CtrlBridgeTaken,
                    Hop::CtrlBridgeLocalSend,
                ],
            },
        })
    }

    fn run(mut self, stop: &StopFlag) -> Outcome {
        let mut next_beat = self.start_ns;
        let mut beats = 0u64;
        let (ending, code, message) = loop {
            let now = mono_ns();
            if stop.requested() {
                break (
                    Ending::Interrupted,
                    exit::INTERRUPTED,
                    format!("interrupted by signal {}", stop.signal().unwrap_or(0)),
                );
            }
            let mut r = Ok(());
            while let (Ok(()), Ok(inc)) = (&r, self.net.rx.try_recv()) {
                r = self.on_net(inc);
            }
            if let Err(e) = r
                .and_then(|()| self.deliver_due(now))
                .and_then(|()| self.pump_local(now))
            {
                break e;
            }
            if now >= next_beat {
                next_beat = now + HEARTBEAT_NS;
                beats += 1;
                if let Some(end) = self.housekeeping(now, beats) {
                    break end;
                }
            }
            if let Some(inc) = self.wait(now, next_beat) {
                if let Err(e) = self.on_net(inc) {
                    break e;
                }
            }
        };
        self.finish(ending, code, message)
    }

    /// End: tell the other bridge, let the local process go, report.
    fn finish(mut self, ending: Ending, code: u8, message: String) -> Outcome {
        let now = mono_ns();
        self.note_silence(now);
        // The local process first: it sees its peer leave at once, whatever
        // the link does with the last status.
        self.local.close_ports();
        let _ = self.send_status(now, ending);
        let report = Report {
            side: self.opts.side,
            run_id: self.run_id.clone(),
            exit_code: code,
            ending,
            message,
            remote_session: self.remote.map(|r| hex(&r.session)),
            remote_ending: self.remote.map(|r| r.status.ending),
            delay_us: self.opts.delay_ns / 1000,
            insecure: self.opts.link.tls.is_none(),
            states: if Up::KIND == Kind::State {
                self.up
            } else {
                self.down
            },
            commands: if Up::KIND == Kind::Command {
                self.up
            } else {
                self.down
            },
            refused: self.refused,
            link: self.link,
            clock: self.clock.best(),
            clock_error_max_ns: self.clock_error_max_ns,
            clock_probes: self.clock.probes,
            wall_seconds: 0.0,
        };
        self.net.close(Duration::from_millis(50));
        Outcome { code, report }
    }

    fn header(&self, kind: Kind, seq: u64, now: u64) -> Header {
        Header {
            kind,
            side: self.opts.side,
            layout_version: LAYOUT_VERSION,
            session: self.net.session_id,
            seq,
            sent_ns: now,
        }
    }

    fn send_status(&mut self, now: u64, ending: Ending) -> Result<(), (Ending, u8, String)> {
        let (origin_ns, receive_ns) = self.remote.map_or((0, 0), |r| r.probe_echo);
        let st = Status {
            local_present: self.local.present(),
            ports_open: self.local.ports_open(),
            ending,
            state_size: PlantState::SIZE as u32,
            command_size: ControlCommand::SIZE as u32,
            origin_ns,
            receive_ns,
            commands_sent: if Up::KIND == Kind::Command {
                self.up.sent
            } else {
                0
            },
            states_sent: if Up::KIND == Kind::State {
                self.up.sent
            } else {
                0
            },
        };
        let h = self.header(Kind::Status, self.status_seq, now);
        self.status_seq += 1;
        envelope::encode(
            &mut self.buf,
            &h,
            &self.run_id,
            |p| st.write(p),
            Status::SIZE,
        );
        self.net
            .put_status(&self.buf)
            .map_err(|e| (Ending::Failed, exit::TRANSPORT, e.to_string()))
    }

    fn send_data(&mut self, m: &Up, now: u64) -> Result<(), (Ending, u8, String)> {
        let h = self.header(Up::KIND, self.data_seq, now);
        self.data_seq += 1;
        envelope::encode(
            &mut self.buf,
            &h,
            &self.run_id,
            |p| m.write_bytes(p),
            Up::SIZE,
        );
        let r = if m.is_final() {
            self.net.put_final(&self.buf)
        } else {
            self.net.put_data(&self.buf)
        };
        r.map_err(|e| (Ending::Failed, exit::TRANSPORT, e.to_string()))?;
        trace::note(&mut self.trace, self.hops[1], m.trace_id());
        self.up.sent += 1;
        self.last_forward_ns = now;
        Ok(())
    }

    /// One envelope from the network.
    fn on_net(&mut self, inc: Incoming) -> Result<(), (Ending, u8, String)> {
        let (h, payload) = match envelope::decode(&inc.bytes, &self.run_id) {
            Ok(x) => x,
            Err(Refused::RunId) => {
                self.refused.run_id += 1;
                return Ok(());
            }
            Err(Refused::Malformed) => {
                self.refused.malformed += 1;
                return Ok(());
            }
        };
        if h.side == self.opts.side {
            self.refused.side += 1;
            return Ok(());
        }
        match self.remote {
            Some(r) if r.session != h.session => {
                self.refused.session += 1;
                if !self.session_refusal_said {
                    self.session_refusal_said = true;
                    eprintln!(
                        "tauguard-bridge: refusing messages of bridge session {} for run {}: this bridge is paired with session {}",
                        hex(&h.session),
                        self.run_id,
                        hex(&r.session)
                    );
                }
                return Ok(());
            }
            None if h.kind != Kind::Status => {
                // Data before the pairing status: not from a paired bridge.
                self.refused.session += 1;
                return Ok(());
            }
            _ => {}
        }
        if h.kind == Kind::Status {
            return self.on_status(&h, payload, inc.arrival_ns);
        }
        if let Some(prev) = self.remote.map(|r| r.heard_ns) {
            self.note_gap(prev, inc.arrival_ns);
        }
        if let Some(r) = &mut self.remote {
            r.heard_ns = inc.arrival_ns;
        }
        if h.kind != Down::KIND {
            self.refused.kind += 1;
            return Ok(());
        }
        if h.layout_version != LAYOUT_VERSION {
            self.refused.layout_version += 1;
            return Ok(());
        }
        let Some(msg) = Down::read_bytes(payload) else {
            self.refused.size += 1;
            return Ok(());
        };
        if msg.layout_version() != LAYOUT_VERSION {
            self.refused.layout_version += 1;
            return Ok(());
        }
        if let Some(t) = &mut self.trace {
            t.at(self.hops[2], msg.trace_id(), inc.arrival_ns);
            t.at(self.hops[3], msg.trace_id(), mono_ns());
        }
        if let Some(last) = self.last_in_seq {
            if h.seq <= last {
                if Down::LATEST {
                    self.down.stale_dropped += 1;
                } else if h.seq == last {
                    self.down.duplicates += 1;
                } else {
                    self.down.out_of_order += 1;
                }
                return Ok(());
            }
            if !Down::LATEST && h.seq > last + 1 {
                self.down.gaps += 1;
                self.down.missing += h.seq - last - 1;
            }
        } else if !Down::LATEST && h.seq > 0 {
            self.down.gaps += 1;
            self.down.missing += h.seq;
        }
        self.last_in_seq = Some(h.seq);
        self.down.received += 1;
        if self.queue.len() >= QUEUE_MAX {
            if Down::LATEST {
                self.queue.pop_front();
                self.down.stale_dropped += 1;
            } else {
                return Err((
                    Ending::Failed,
                    exit::TRANSPORT,
                    format!("{QUEUE_MAX} commands waiting for delivery: the local process does not keep up"),
                ));
            }
        }
        self.queue.push_back(Queued {
            release_ns: inc.arrival_ns + self.opts.delay_ns,
            msg,
        });
        Ok(())
    }

    fn on_status(
        &mut self,
        h: &Header,
        payload: &[u8],
        arrival: u64,
    ) -> Result<(), (Ending, u8, String)> {
        let Some(st) = Status::read(payload) else {
            self.refused.size += 1;
            return Ok(());
        };
        if h.layout_version != LAYOUT_VERSION
            || st.state_size != PlantState::SIZE as u32
            || st.command_size != ControlCommand::SIZE as u32
        {
            return Err((
                Ending::Failed,
                exit::PROTOCOL,
                format!(
                    "the other bridge speaks layout version {} (state {} B, command {} B), this one {} ({} B, {} B): refusing",
                    h.layout_version,
                    st.state_size,
                    st.command_size,
                    LAYOUT_VERSION,
                    PlantState::SIZE,
                    ControlCommand::SIZE
                ),
            ));
        }
        self.link.statuses += 1;
        self.clock
            .add(st.origin_ns, st.receive_ns, h.sent_ns, arrival);
        match &mut self.remote {
            None => {
                eprintln!(
                    "tauguard-bridge: paired with the {} side's bridge (session {}) for run {}",
                    h.side.name(),
                    hex(&h.session),
                    self.run_id
                );
                self.remote = Some(Remote {
                    session: h.session,
                    status: st,
                    heard_ns: arrival,
                    probe_echo: (h.sent_ns, arrival),
                    ended_at: None,
                });
            }
            Some(r) => {
                let prev = r.heard_ns;
                r.status = st;
                r.heard_ns = arrival;
                r.probe_echo = (h.sent_ns, arrival);
                self.note_gap(prev, arrival);
            }
        }
        if let Some(r) = &mut self.remote {
            if st.ending != Ending::Running && r.ended_at.is_none() {
                r.ended_at = Some(arrival);
            }
        }
        Ok(())
    }

    fn note_gap(&mut self, from: u64, to: u64) {
        let gap = to.saturating_sub(from);
        if gap > SILENCE_NS {
            self.link.silences += 1;
            self.link.longest_silence_ms = self.link.longest_silence_ms.max(gap as f64 / 1e6);
        }
    }

    fn note_silence(&mut self, now: u64) {
        if let Some(r) = self.remote {
            let gap = now.saturating_sub(r.heard_ns);
            if gap > SILENCE_NS {
                self.link.silences += 1;
                self.link.longest_silence_ms = self.link.longest_silence_ms.max(gap as f64 / 1e6);
            }
        }
    }

    /// Deliver what the delay queue has due (latest-value: only the newest
    /// of what is due).
    fn deliver_due(&mut self, now: u64) -> Result<(), (Ending, u8, String)> {
        if !self.local.ports_open() {
            return Ok(());
        }
        while self.queue.front().is_some_and(|q| q.release_ns <= now) {
            let Some(Queued { msg: mut m, .. }) = self.queue.pop_front() else {
                break;
            };
            if Down::LATEST
                && !m.is_final()
                && self.queue.front().is_some_and(|n| n.release_ns <= now)
            {
                self.down.stale_dropped += 1;
                continue;
            }
            m.rebase(&self.clock, now);
            if let Some(e) = self.clock.error_ns(now) {
                self.clock_error_max_ns = self.clock_error_max_ns.max(e);
            }
            self.local.send(m).map_err(|e| {
                let (c, s) = channel_failure(e);
                (Ending::Failed, c, s)
            })?;
            trace::note(&mut self.trace, self.hops[4], m.trace_id());
            self.down.delivered += 1;
            self.spin_until = now + self.opts.spin_ns;
            if m.is_final() {
                self.end_passed = true;
            }
        }
        Ok(())
    }

    /// Take what the local process published and forward it.
    fn pump_local(&mut self, now: u64) -> Result<(), (Ending, u8, String)> {
        loop {
            let m = match self.local.try_recv() {
                Ok(Some(Received::Message(m))) => m,
                Ok(Some(Received::ForeignPublisher)) => {
                    self.refused.foreign_publisher += 1;
                    continue;
                }
                Ok(None) => break,
                Err(e) => {
                    let (c, s) = channel_failure(e);
                    return Err((Ending::Failed, c, s));
                }
            };
            trace::note(&mut self.trace, self.hops[0], m.trace_id());
            self.up.from_local += 1;
            if m.is_final() {
                self.end_passed = true;
            }
            if Up::LATEST && !m.is_final() {
                if self.pending.replace(m).is_some() {
                    self.up.replaced_before_sending += 1;
                }
            } else {
                // A final state goes after the newest pending one.
                if let Some(p) = self.pending.take() {
                    self.send_data(&p, now)?;
                }
                self.send_data(&m, now)?;
            }
        }
        if let Some(p) = self.pending {
            if now.saturating_sub(self.last_forward_ns) >= self.opts.state_period_ns {
                self.pending = None;
                self.send_data(&p, now)?;
            }
        }
        Ok(())
    }

    /// The heartbeat: status, the local process, the pairing, the link.
    fn housekeeping(&mut self, now: u64, beats: u64) -> Option<(Ending, u8, String)> {
        let present = self.local.present();
        if present {
            self.local_seen = true;
        }
        if let Err(e) = self.send_status(now, Ending::Running) {
            return Some(e);
        }
        let timeout = self.opts.connect_timeout_ns;
        let Some(remote) = self.remote else {
            if now - self.start_ns > timeout {
                return Some((
                    Ending::LinkLost,
                    exit::LINK_LOST,
                    format!(
                        "no bridge of the {} side for run {} within {:.1} s (is it started, and are the endpoints and certificates right?)",
                        self.opts.side.other().name(),
                        self.run_id,
                        timeout as f64 / 1e9
                    ),
                ));
            }
            return None;
        };
        let silent = now.saturating_sub(remote.heard_ns);
        if silent > self.opts.link_timeout_ns {
            return Some((
                Ending::LinkLost,
                exit::LINK_LOST,
                format!(
                    "link lost: nothing from the {} side's bridge for {:.0} ms (--link-timeout {:.0} ms)",
                    self.opts.side.other().name(),
                    silent as f64 / 1e6,
                    self.opts.link_timeout_ns as f64 / 1e6
                ),
            ));
        }
        if let Some(at) = remote.ended_at {
            let e = remote.status.ending;
            if e != Ending::Done {
                return Some((
                    Ending::Failed,
                    exit::REMOTE_LOST,
                    format!(
                        "the {} side ended mid-run ({}): letting the local process go",
                        self.opts.side.other().name(),
                        ending_text(e)
                    ),
                ));
            }
            if now.saturating_sub(at) > END_GRACE_NS {
                return Some(if self.end_passed {
                    (Ending::Done, exit::OK, "the run ended".to_string())
                } else {
                    (
                        Ending::Failed,
                        exit::REMOTE_LOST,
                        format!(
                            "the {} side ended without the run's end passing here",
                            self.opts.side.other().name()
                        ),
                    )
                });
            }
        }
        if self.local.ports_open() {
            // Listing nodes costs ~150 us: every other heartbeat.
            let dead = beats.is_multiple_of(2) && self.local.peer_dead();
            if dead || !present {
                // Deliver what is due before judging.
                let _ = self.deliver_due(now);
                // Once the run's end has passed here, a local process that
                // is gone ended with it, even if its node still looks dead
                // to the listing: a process exiting right after its final
                // message is caught mid-cleanup now and then (seen in CI:
                // controller exit 0, its bridge said "died").
                return Some(if self.end_passed {
                    (Ending::Done, exit::OK, "the run ended".to_string())
                } else {
                    (
                        Ending::LocalLost,
                        exit::LOCAL_LOST,
                        format!(
                            "the local {} process {} before the run's end",
                            self.opts.side.name(),
                            if dead { "died" } else { "left" }
                        ),
                    )
                });
            }
        } else if present
            && remote.status.local_present
            && remote.ended_at.is_none()
            && self.clock.probes >= MIN_PROBES
        {
            if let Err(e) = self.local.open_ports() {
                let (c, s) = channel_failure(e);
                return Some((Ending::Failed, c, s));
            }
            eprintln!(
                "tauguard-bridge: both processes of run {} are up: bridging (delay knob {} us)",
                self.run_id,
                self.opts.delay_ns / 1000
            );
        } else if !present && beats.is_multiple_of(REOPEN_BEATS) {
            if let Err(e) = self.local.reopen() {
                let (c, s) = channel_failure(e);
                return Some((Ending::Failed, c, s));
            }
        }
        if !self.local_seen && now - self.start_ns > timeout {
            return Some((
                Ending::LocalLost,
                exit::LOCAL_LOST,
                format!(
                    "no local {} process on run {} within {:.1} s",
                    self.opts.side.name(),
                    self.run_id,
                    timeout as f64 / 1e9
                ),
            ));
        }
        None
    }

    /// Wait for the network, the next delay-queue release, the next poll
    /// of the local process or the next heartbeat, whichever is first.
    fn wait(&mut self, now: u64, next_beat: u64) -> Option<Incoming> {
        let open = self.local.ports_open();
        let mut until = next_beat;
        let mut release = u64::MAX;
        if open {
            until = until.min(now + self.opts.poll_ns);
            if self.pending.is_some() {
                until = until.min(self.last_forward_ns + self.opts.state_period_ns);
            }
            if let Some(q) = self.queue.front() {
                release = q.release_ns;
                until = until.min(release);
            }
        }
        if until <= now {
            return None;
        }
        if open && (self.opts.poll_ns == 0 || now < self.spin_until) {
            // Spinning, but letting whatever shares the core run.
            std::thread::yield_now();
            return self.net.rx.try_recv().ok();
        }
        if release == until && until - now < SPIN_BELOW_NS {
            // A delayed message is due in a moment: a sleep would overshoot.
            while mono_ns() < until {
                if let Ok(inc) = self.net.rx.try_recv() {
                    return Some(inc);
                }
                std::hint::spin_loop();
            }
            return None;
        }
        self.net
            .rx
            .recv_timeout(Duration::from_nanos(until - now))
            .ok()
    }
}

fn ending_text(e: Ending) -> &'static str {
    match e {
        Ending::Running => "running",
        Ending::Done => "the run ended",
        Ending::LocalLost => "its local process was lost",
        Ending::Interrupted => "its bridge was interrupted",
        Ending::LinkLost => "its bridge lost the link",
        Ending::Failed => "its bridge failed",
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

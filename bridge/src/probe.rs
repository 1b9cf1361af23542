//! `tauguard-bridge probe`: a Zenoh peer that tries what an intruder
//! would on a run's link (or what a user checks before a run): connect to
//! a bridge's endpoint, read the run's states and statuses, and publish
//! commands and a pairing status of its own. It reports what it managed.
//!
//! With the run's own certificates it connects and reads (TLS admits any
//! holder of a certificate of the run's CA; `tls.peer_name` narrows that),
//! but the plant's bridge refuses its commands: they do not come from the
//! bridge it paired with.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;
use tauguard::transport::{ControlCommand, RunId, Wire, LAYOUT_VERSION};
use zenoh::Wait;

use crate::config::{self, Overrides};
use crate::envelope::{self, Ending, Header, Kind, Status};
use crate::net::{key, status_key};
use crate::Side;

/// `tauguard-bridge probe`.
#[derive(Debug, Clone, clap::Args)]
pub struct ProbeArgs {
    /// The run whose keys to try.
    #[arg(long)]
    pub run_id: String,
    /// Configuration file with the probe's certificates (as the bridge's).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Endpoint to connect to (repeatable; replaces the file's).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Plain TCP.
    #[arg(long)]
    pub insecure: bool,
    /// How long to try, seconds (finite, > 0, at most a day).
    #[arg(long, default_value_t = 2.0, value_parser = tauguard::exit::parse_seconds)]
    pub seconds: f64,
    /// Publish a forged command every this many ms (0: publish none).
    #[arg(long, default_value_t = 5)]
    pub command_every_ms: u64,
    /// Where to write what it managed (JSON); stdout otherwise.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// What the probe managed.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ProbeReport {
    /// Zenoh peers it had a session with, at most at once.
    pub peers_max: usize,
    /// State envelopes of the run it received.
    pub states_received: u64,
    /// Status envelopes of the plant's bridge it received.
    pub statuses_received: u64,
    /// Command envelopes it published.
    pub commands_published: u64,
    /// The value its forged commands carry (to look for in a plant's records).
    pub forged_u: f64,
    /// Why it could not open a session at all, if so.
    pub open_error: Option<String>,
}

/// The `u` of every forged command: not a value any law here computes.
pub const FORGED_U: f64 = 1234.5;

/// Run the probe.
pub fn run(a: &ProbeArgs) -> anyhow::Result<ProbeReport> {
    let run = RunId::new(&a.run_id).map_err(|e| anyhow::anyhow!("--run-id {:?}: {e}", a.run_id))?;
    let link = config::load(
        &Overrides {
            file: a.config.clone(),
            listen: Vec::new(),
            connect: a.connect.clone(),
            insecure: a.insecure,
        },
        10_000,
    )?;
    let mut rep = ProbeReport {
        forged_u: FORGED_U,
        ..ProbeReport::default()
    };
    let json = config::zenoh_json(&link, run.as_str());
    let zc = zenoh::Config::from_json5(&json.to_string()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let session = match zenoh::open(zc).wait() {
        Ok(s) => s,
        Err(e) => {
            rep.open_error = Some(e.to_string());
            return Ok(rep);
        }
    };
    let states = Arc::new(AtomicU64::new(0));
    let statuses = Arc::new(AtomicU64::new(0));
    let id = run.as_str().to_string();
    let mut subs = Vec::new();
    for (k, counter) in [
        (key(&id, "state"), states.clone()),
        (key(&id, "status/**"), statuses.clone()),
    ] {
        let id = id.clone();
        let s = session
            .declare_subscriber(k)
            .callback(move |sample| {
                // Its own statuses come back to it: count the plant's only.
                let b = sample.payload().to_bytes();
                if envelope::decode(&b, &id).is_ok_and(|(h, _)| h.side == Side::Plant) {
                    counter.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        subs.push(s);
    }
    let session_id = session.zid().to_le_bytes();
    let start = Instant::now();
    let mut seq = 0u64;
    let mut buf = Vec::new();
    // --seconds is finite, > 0 and at most a day (its parser): no clamp,
    // and no panic on NaN.
    let seconds = tauguard::exit::secs(a.seconds);
    while start.elapsed() < seconds {
        let peers = session.info().peers_zid().wait().count();
        rep.peers_max = rep.peers_max.max(peers);
        let now = tauguard::timing::mono_ns();
        if a.command_every_ms > 0 {
            // A pairing status, then a command: what a bridge would send.
            let st = Status {
                local_present: true,
                ports_open: true,
                ending: Ending::Running,
                state_size: tauguard::transport::PlantState::SIZE as u32,
                command_size: ControlCommand::SIZE as u32,
                origin_ns: 0,
                receive_ns: 0,
                commands_sent: seq,
                states_sent: 0,
            };
            let mut h = Header {
                kind: Kind::Status,
                side: Side::Controller,
                layout_version: LAYOUT_VERSION,
                session: session_id,
                seq,
                sent_ns: now,
            };
            envelope::encode(&mut buf, &h, &id, |p| st.write(p), Status::SIZE);
            let _ = session
                .put(status_key(&id, Side::Controller), buf.clone())
                .wait();
            let c = ControlCommand {
                k: 1_000_000 + seq,
                u: FORGED_U,
                ..ControlCommand::new()
            };
            h.kind = Kind::Command;
            envelope::encode(
                &mut buf,
                &h,
                &id,
                |p| c.write_bytes(p),
                ControlCommand::SIZE,
            );
            if session.put(key(&id, "command"), buf.clone()).wait().is_ok() {
                rep.commands_published += 1;
            }
            seq += 1;
            std::thread::sleep(Duration::from_millis(a.command_every_ms));
        } else {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    rep.states_received = states.load(Ordering::Relaxed);
    rep.statuses_received = statuses.load(Ordering::Relaxed);
    drop(subs);
    let _ = session.close().wait();
    Ok(rep)
}

//! The bridge's Zenoh session: the keys of a run, one publisher per
//! channel this side sends, and the subscriptions of what the other side
//! sends, handed to the bridge's loop through a channel with their arrival
//! time on this host's clock.
//!
//! QoS: both channels are reliable; commands block on congestion (never
//! dropped) and have the highest priority; states and heartbeats may be
//! dropped when the link cannot take them (a newer one follows); all are
//! `express` (sent at once, never held for batching). The last state of a
//! run is sent blocking.

use std::time::Duration;

use crossbeam_channel::{Receiver, Sender};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

use crate::config::{zenoh_json, LinkConfig};
use crate::Side;

/// The Zenoh key of a run's channel: `tauguard/<run id>/<channel>`.
pub fn key(run_id: &str, channel: &str) -> String {
    format!("tauguard/{run_id}/{channel}")
}

/// The status key of one side.
pub fn status_key(run_id: &str, side: Side) -> String {
    key(run_id, &format!("status/{}", side.name()))
}

/// A message from the network, with its arrival time here.
#[derive(Debug, Clone)]
pub struct Incoming {
    /// The envelope.
    pub bytes: Vec<u8>,
    /// CLOCK_MONOTONIC when the subscriber's callback ran, ns.
    pub arrival_ns: u64,
}

/// Zenoh failures, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("zenoh: {what}: {cause}")]
pub struct NetError {
    /// What failed.
    pub what: String,
    /// Zenoh's error.
    pub cause: String,
}

fn net_err(what: &str, e: impl std::fmt::Display) -> NetError {
    NetError {
        what: what.to_string(),
        cause: e.to_string(),
    }
}

/// The session and its ports.
pub struct Net {
    data: Publisher<'static>,
    status: Publisher<'static>,
    data_final_key: String,
    _subs: Vec<Subscriber<()>>,
    /// Messages from the remote bridge.
    pub rx: Receiver<Incoming>,
    /// This session's id: the bridge's session in every envelope.
    pub session_id: [u8; 16],
    session: zenoh::Session,
}

impl Net {
    /// Open the session of `side` for `run_id` and declare its ports.
    pub fn open(link: &LinkConfig, run_id: &str, side: Side) -> Result<Net, NetError> {
        let json = zenoh_json(link, run_id);
        let config = zenoh::Config::from_json5(&json.to_string())
            .map_err(|e| net_err("building the configuration", e))?;
        let session = zenoh::open(config).wait().map_err(|e| {
            net_err(
                "opening the session (listen endpoint in use or unusable?)",
                e,
            )
        })?;
        let (data_key, in_key) = match side {
            Side::Plant => (key(run_id, "state"), key(run_id, "command")),
            Side::Controller => (key(run_id, "command"), key(run_id, "state")),
        };
        // States may be dropped when the link cannot take them (latest
        // value: a newer one follows; during an outage the queue would
        // otherwise fill and block the bridge's loop); commands never are.
        let (prio, cc) = match side {
            Side::Plant => (Priority::InteractiveHigh, CongestionControl::Drop),
            Side::Controller => (Priority::RealTime, CongestionControl::Block),
        };
        let data = session
            .declare_publisher(data_key.clone())
            .congestion_control(cc)
            .priority(prio)
            .express(true)
            .wait()
            .map_err(|e| net_err("declaring the data publisher", e))?;
        // Heartbeats are droppable: a blocked heartbeat would stall the
        // loop exactly when the link is down.
        let status = session
            .declare_publisher(status_key(run_id, side))
            .congestion_control(CongestionControl::Drop)
            .priority(prio)
            .express(true)
            .wait()
            .map_err(|e| net_err("declaring the status publisher", e))?;
        let (tx, rx) = crossbeam_channel::unbounded::<Incoming>();
        let mut subs = Vec::new();
        for k in [in_key, status_key(run_id, side.other())] {
            let tx: Sender<Incoming> = tx.clone();
            let s = session
                .declare_subscriber(k)
                .callback(move |sample| {
                    let arrival_ns = tauguard::timing::mono_ns();
                    let bytes = sample.payload().to_bytes().into_owned();
                    let _ = tx.send(Incoming { bytes, arrival_ns });
                })
                .wait()
                .map_err(|e| net_err("declaring a subscriber", e))?;
            subs.push(s);
        }
        let session_id = session.zid().to_le_bytes();
        Ok(Net {
            data,
            status,
            data_final_key: data_key,
            _subs: subs,
            rx,
            session_id,
            session,
        })
    }

    /// Put an envelope on this side's data channel.
    #[inline]
    pub fn put_data(&self, bytes: &[u8]) -> Result<(), NetError> {
        self.data
            .put(bytes.to_vec())
            .wait()
            .map_err(|e| net_err("sending", e))
    }

    /// Put the last envelope of a run on the data channel: never dropped
    /// on congestion, whatever the channel's QoS.
    pub fn put_final(&self, bytes: &[u8]) -> Result<(), NetError> {
        self.session
            .put(self.data_final_key.clone(), bytes.to_vec())
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(|e| net_err("sending", e))
    }

    /// Put a status envelope.
    pub fn put_status(&self, bytes: &[u8]) -> Result<(), NetError> {
        self.status
            .put(bytes.to_vec())
            .wait()
            .map_err(|e| net_err("sending the status", e))
    }

    /// Close the session, giving what is queued `grace` to leave.
    pub fn close(self, grace: Duration) {
        std::thread::sleep(grace);
        let _ = self.session.close().wait();
    }
}

//! Raw iceoryx2 ping-pong of [`PlantState`]-sized payloads: the floor `tauguard bench transport`
//! holds [`super::Link`] against, kept here so that only `transport` names iceoryx2.

use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{
    ipc, NodeName, PortFactory as _, ServiceName, SignalHandlingMode, ZeroCopySend,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use tauguard::transport::{ChannelError, PlantState, RunId, WaitError};

/// Bytes of the raw payload: exactly those of a [`PlantState`].
pub const RAW_BYTES: usize = std::mem::size_of::<PlantState>();

/// The raw payload: a sequence number and opaque bytes, as large as a
/// [`PlantState`] so both links copy the same amount.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("tauguard::RawPayload")]
pub struct RawPayload {
    /// Round-trip number; [`RAW_FINAL`] ends the pong side.
    pub seq: u64,
    /// Filler up to [`RAW_BYTES`].
    pub fill: [u8; RAW_BYTES - 8],
}

const _: () = assert!(std::mem::size_of::<RawPayload>() == RAW_BYTES);

/// `RawPayload::seq` that tells the pong side to exit.
pub const RAW_FINAL: u64 = u64::MAX;

impl RawPayload {
    /// A payload carrying `seq`.
    pub fn new(seq: u64) -> Self {
        RawPayload {
            seq,
            fill: [0; RAW_BYTES - 8],
        }
    }
}

/// Which end of the ping-pong a [`RawLink`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawRole {
    /// Publishes on `ping`, receives on `pong`: the side that times.
    Ping,
    /// Publishes on `pong`, receives on `ping`: the side that echoes.
    Pong,
}

/// One end of the raw ping-pong: a publisher and a subscriber on the two
/// services `tauguard-raw/<run id>/{ping,pong}`.
///
/// The services are as lean as iceoryx2 allows for two parties (one
/// publisher, one subscriber, two nodes, buffer 1, history 1, safe
/// overflow), and the link does nothing but move bytes: no layout-version
/// check, no liveness polling. Nothing here waits without a timeout.
pub struct RawLink {
    out_svc: PortFactory<ipc::Service, RawPayload, ()>,
    in_svc: PortFactory<ipc::Service, RawPayload, ()>,
    publisher: Publisher<ipc::Service, RawPayload, ()>,
    subscriber: Subscriber<ipc::Service, RawPayload, ()>,
    // Dropped last: ports must go before their node.
    _node: Node<ipc::Service>,
}

fn service(
    node: &Node<ipc::Service>,
    run: &RunId,
    channel: &'static str,
) -> Result<PortFactory<ipc::Service, RawPayload, ()>, ChannelError> {
    let name = ServiceName::new(&format!("tauguard-raw/{}/{channel}", run.as_str()))
        .map_err(|_| ChannelError::BadRunId)?;
    node.service_builder(&name)
        .publish_subscribe::<RawPayload>()
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .max_publishers(1)
        .max_subscribers(1)
        .max_nodes(2)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|_| ChannelError::Open(channel))
}

impl RawLink {
    /// Open `role`'s end of run `run`'s raw ping-pong.
    pub fn open(run: &RunId, role: RawRole) -> Result<RawLink, ChannelError> {
        let (me, out_name, in_name) = match role {
            RawRole::Ping => ("ping", "ping", "pong"),
            RawRole::Pong => ("pong", "pong", "ping"),
        };
        let node_name =
            NodeName::new(&format!("tauguard-raw-{me}")).map_err(|_| ChannelError::Node)?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&Config::default())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|_| ChannelError::Node)?;
        let out_svc = service(&node, run, out_name)?;
        let in_svc = service(&node, run, in_name)?;
        let publisher = out_svc
            .publisher_builder()
            .create()
            .map_err(|_| ChannelError::Port(out_name))?;
        let subscriber = in_svc
            .subscriber_builder()
            .create()
            .map_err(|_| ChannelError::Port(in_name))?;
        Ok(RawLink {
            out_svc,
            in_svc,
            publisher,
            subscriber,
            _node: node,
        })
    }

    /// Wait (sleeping 1 ms at a time) until the other end's ports are
    /// connected to both services, up to `timeout`.
    pub fn wait_for_peer(&self, timeout: Duration) -> Result<(), WaitError> {
        let start = Instant::now();
        loop {
            let _ = self.publisher.update_connections();
            if self.out_svc.dynamic_config().number_of_subscribers() >= 1
                && self.in_svc.dynamic_config().number_of_publishers() >= 1
            {
                return Ok(());
            }
            if start.elapsed() > timeout {
                return Err(WaitError::Timeout(timeout));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Publish one payload (zero-copy loan, write, send).
    #[inline]
    pub fn send(&self, m: RawPayload) -> Result<(), ChannelError> {
        let s = self
            .publisher
            .loan_uninit()
            .map_err(|_| ChannelError::Send("raw"))?;
        s.write_payload(m)
            .send()
            .map_err(|_| ChannelError::Send("raw"))?;
        Ok(())
    }

    /// The next unread payload, if any.
    #[inline]
    pub fn try_recv(&self) -> Result<Option<RawPayload>, ChannelError> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s)),
            Ok(None) => Ok(None),
            Err(_) => Err(ChannelError::Receive("raw")),
        }
    }

    /// Busy-poll for the next payload, up to `timeout` (the clock is read
    /// every 1024 polls, so an answer is seen within one poll).
    #[inline]
    pub fn recv_timeout(&self, timeout: Duration) -> Result<RawPayload, WaitError> {
        let start = Instant::now();
        let mut polls = 0u32;
        loop {
            if let Some(m) = self.try_recv()? {
                return Ok(m);
            }
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(1024) && start.elapsed() > timeout {
                return Err(WaitError::Timeout(timeout));
            }
            std::hint::spin_loop();
        }
    }

    /// The pong side's loop: echo every payload until [`RAW_FINAL`]
    /// arrives, or nothing arrives for `idle`. Returns the echoes sent.
    pub fn echo_until_final(&self, idle: Duration) -> Result<u64, WaitError> {
        let mut n = 0;
        loop {
            let m = self.recv_timeout(idle)?;
            if m.seq == RAW_FINAL {
                return Ok(n);
            }
            self.send(m)?;
            n += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ping_is_echoed_in_process() {
        let run = RunId::fresh("raw-test");
        let ping = RawLink::open(&run, RawRole::Ping).unwrap();
        let pong = RawLink::open(&run, RawRole::Pong).unwrap();
        ping.wait_for_peer(Duration::from_secs(5)).unwrap();
        pong.wait_for_peer(Duration::from_secs(5)).unwrap();
        for seq in 0..3 {
            ping.send(RawPayload::new(seq)).unwrap();
            let m = pong.recv_timeout(Duration::from_secs(5)).unwrap();
            assert_eq!(m.seq, seq);
            pong.send(m).unwrap();
            assert_eq!(ping.recv_timeout(Duration::from_secs(5)).unwrap().seq, seq);
        }
        assert!(matches!(
            ping.recv_timeout(Duration::from_millis(10)),
            Err(WaitError::Timeout(_))
        ));
    }
}

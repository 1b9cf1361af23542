//! Raw iceoryx2 blackboard and request-response ping-pongs: the patterns
//! `tauguard bench transport` measures beside publish-subscribe and the floor.
//!
//! Blackboard: each side writes one entry of its own blackboard service and
//! reads the other side's, polling the entry's generation counter with a
//! plain load and copying the value out (`get`) only when it changed. The
//! payload's layout decides how many cache lines an update moves, so it is
//! measured in several: the plant state (192 bytes, layout v2) where iceoryx2 puts it, the
//! same moved to the start of a cache line, the same with its counter alone
//! at the end of a line, and a 16-byte value whose whole cell (generation
//! counter and both copies, 48 bytes) fits in one line. (A blackboard value
//! cannot be aligned to a cache line: iceoryx2 0.10's shared-memory bump
//! allocator refuses alignments above 8.) A 40-byte value (a two-line cell)
//! sits between. One more layout is the plant state with each side taking
//! the lines of its next write cell while it waits (written without
//! publishing), so that a send does not have to fetch them from the reader.

use std::fmt::Debug;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::port::reader::{BlackboardValue, EntryHandle, Reader};
use iceoryx2::port::writer::{EntryHandleMut, Writer};
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::prelude::{ipc, NodeName, PortFactory as _, ServiceName, SignalHandlingMode};
use iceoryx2::service::port_factory::blackboard::PortFactory as BoardFactory;

use crate::baseline::{RawPayload, RawRole};
use tauguard::transport::{ChannelError, RunId, WaitError};

/// A payload a raw blackboard ping-pong carries.
pub trait BoardPayload: Copy + Debug + ZeroCopySend + 'static {
    /// A payload carrying `seq`.
    fn with_seq(seq: u64) -> Self;
    /// Its `seq`.
    fn seq(&self) -> u64;
}

impl BoardPayload for RawPayload {
    fn with_seq(seq: u64) -> Self {
        RawPayload::new(seq)
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

/// A 16-byte payload: counter (16 bytes with its flag) and both copies
/// take 48 bytes, one cache line.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("tauguard::RawPayload16")]
pub struct RawPayload16 {
    /// Round-trip number.
    pub seq: u64,
    /// Filler.
    pub x: u64,
}

impl BoardPayload for RawPayload16 {
    fn with_seq(seq: u64) -> Self {
        RawPayload16 { seq, x: 0 }
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

/// A payload of `1 + W` words: `RawWords<4>` (40 bytes) has a cell of 96
/// bytes, two cache lines where iceoryx2 places it.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
pub struct RawWords<const W: usize> {
    /// Round-trip number.
    pub seq: u64,
    /// Filler.
    pub fill: [u64; W],
}

impl<const W: usize> BoardPayload for RawWords<W> {
    fn with_seq(seq: u64) -> Self {
        RawWords { seq, fill: [0; W] }
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

/// The key of the one entry.
const KEY: u64 = 0;
/// Empty polls after a send before the next write cell is warmed (about
/// 0.4 us here: the peer has read the last write by then).
pub const WARM_AFTER_POLLS: u32 = 128;
/// The key of the padding entry.
const PAD_KEY: u64 = 1;
/// `seq` of the entry's initial value (never a ping, nor the final one).
const INITIAL: u64 = u64::MAX - 1;

/// One end of a raw blackboard ping-pong.
pub struct RawBoard<V: BoardPayload> {
    // Declared (so dropped) before the ports and the services they use.
    out_entry: Option<EntryHandleMut<ipc::Service, u64, V>>,
    in_entry: Option<EntryHandle<ipc::Service, u64, V>>,
    _writer: Writer<ipc::Service, u64>,
    reader: Option<Reader<ipc::Service, u64>>,
    out_svc: BoardFactory<ipc::Service, u64>,
    in_svc: Option<BoardFactory<ipc::Service, u64>>,
    in_name: ServiceName,
    last: Option<BlackboardValue<V>>,
    last_seq: Option<u64>,
    /// Whether to warm the next write cell while waiting (see [`RawBoard::warm`]).
    pub warm: bool,
    warmed: bool,
    idle_polls: u32,
    /// Where this side's entry starts in its cache line, bytes.
    pub line_offset: usize,
    // Dropped last: ports must go before their node.
    node: Node<ipc::Service>,
}

fn name(run: &RunId, channel: &str) -> Result<ServiceName, ChannelError> {
    ServiceName::new(&format!("tauguard-board/{}/{channel}", run.as_str()))
        .map_err(|_| ChannelError::BadRunId)
}

impl<V: BoardPayload> RawBoard<V> {
    /// Create `role`'s own board of run `run` (the other's is opened by
    /// [`RawBoard::wait_for_peer`]).
    ///
    /// `pad` bytes (0, 32 or 48) of another entry are placed before the one
    /// measured, which moves it within its cache line (a blackboard places
    /// entries one after another, 8-byte aligned).
    pub fn open(run: &RunId, role: RawRole, pad: usize) -> Result<RawBoard<V>, ChannelError> {
        let (me, out_name, in_name) = match role {
            RawRole::Ping => ("ping", "ping", "pong"),
            RawRole::Pong => ("pong", "pong", "ping"),
        };
        let node_name =
            NodeName::new(&format!("tauguard-board-{me}")).map_err(|_| ChannelError::Node)?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&Config::default())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|_| ChannelError::Node)?;
        let b = node
            .service_builder(&name(run, out_name)?)
            .blackboard_creator::<u64>()
            .max_readers(1)
            .max_nodes(2);
        // A cell of a T takes 16 + 2 size_of::<T>() bytes.
        let b = match pad {
            0 => b,
            32 => b.add::<u64>(PAD_KEY, 0),
            48 => b.add::<[u64; 2]>(PAD_KEY, [0; 2]),
            _ => return Err(ChannelError::Open("raw board: pad must be 0, 32 or 48")),
        };
        let out_svc = b
            .add::<V>(KEY, V::with_seq(INITIAL))
            .create()
            .map_err(|_| ChannelError::Open("raw board"))?;
        let writer = out_svc
            .writer_builder()
            .create()
            .map_err(|_| ChannelError::Port("raw board"))?;
        let out_entry = writer
            .entry::<V>(&KEY)
            .map_err(|_| ChannelError::Port("raw board"))?;
        // Where the entry landed: the write cell's address less the other
        // copy and the 16-byte counter (iceoryx2 0.10's layout of a cell).
        let mut loan = out_entry.loan_uninit();
        let cell1 = loan.value_mut().as_ptr() as usize;
        let out_entry = loan.discard();
        let line_offset = (cell1 - std::mem::size_of::<V>() - 16) % 64;
        Ok(RawBoard {
            out_entry: Some(out_entry),
            warm: false,
            warmed: true,
            idle_polls: 0,
            in_entry: None,
            _writer: writer,
            reader: None,
            out_svc,
            in_svc: None,
            in_name: name(run, in_name)?,
            last: None,
            last_seq: None,
            line_offset,
            node,
        })
    }

    fn try_open_in(&mut self) -> Result<bool, ChannelError> {
        if self.in_entry.is_some() {
            return Ok(true);
        }
        let Ok(svc) = self
            .node
            .service_builder(&self.in_name)
            .blackboard_opener::<u64>()
            .open()
        else {
            return Ok(false);
        };
        let reader = svc
            .reader_builder()
            .create()
            .map_err(|_| ChannelError::Port("raw board"))?;
        let entry = reader
            .entry::<V>(&KEY)
            .map_err(|_| ChannelError::Port("raw board"))?;
        // The initial value is no message.
        let v = entry.get();
        self.last_seq = Some(v.seq());
        self.last = Some(v);
        self.in_entry = Some(entry);
        self.reader = Some(reader);
        self.in_svc = Some(svc);
        Ok(true)
    }

    /// Wait (sleeping 1 ms at a time) until the other end's board exists
    /// and it reads this one, up to `timeout`.
    pub fn wait_for_peer(&mut self, timeout: Duration) -> Result<(), WaitError> {
        let start = Instant::now();
        loop {
            if self.try_open_in()? && self.out_svc.dynamic_config().number_of_readers() >= 1 {
                return Ok(());
            }
            if start.elapsed() > timeout {
                return Err(WaitError::Timeout(timeout));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Write one payload.
    #[inline]
    pub fn send(&mut self, m: V) {
        if let Some(e) = &self.out_entry {
            e.update_with_copy(m);
        }
        self.warmed = !self.warm;
        self.idle_polls = 0;
    }

    /// Take the cache lines of the next write cell (write into it without
    /// publishing): the next `send` then finds them owned instead of
    /// fetching them from the reader's cache.
    fn warm_cell(&mut self) {
        if let Some(e) = self.out_entry.take() {
            let mut loan = e.loan_uninit();
            loan.value_mut().write(V::with_seq(INITIAL));
            self.out_entry = Some(loan.discard());
        }
        self.warmed = true;
    }

    /// The other side's payload when it changed since the last one taken.
    #[inline]
    pub fn try_recv(&mut self) -> Option<V> {
        let e = self.in_entry.as_ref()?;
        if self.last.as_ref().is_some_and(|l| e.is_up_to_date(l)) {
            if !self.warmed {
                // The peer has had time to read the last write by now.
                self.idle_polls += 1;
                if self.idle_polls >= WARM_AFTER_POLLS {
                    self.warm_cell();
                }
            }
            return None;
        }
        let v = e.get();
        let s = v.seq();
        self.last = Some(v);
        if Some(s) == self.last_seq {
            return None;
        }
        self.last_seq = Some(s);
        Some(**self.last.as_ref().expect("just set"))
    }

    /// Busy-poll for the next payload, up to `timeout`.
    pub fn recv_timeout(&mut self, timeout: Duration) -> Result<V, WaitError> {
        let start = Instant::now();
        let mut polls = 0u32;
        loop {
            if let Some(m) = self.try_recv() {
                return Ok(m);
            }
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(1024) && start.elapsed() > timeout {
                return Err(WaitError::Timeout(timeout));
            }
            std::hint::spin_loop();
        }
    }

    /// The pong side's loop: echo every payload until `seq == final_seq`,
    /// or nothing arrives for `idle`. Returns the echoes sent.
    pub fn echo_until_final(&mut self, idle: Duration, final_seq: u64) -> Result<u64, WaitError> {
        let mut n = 0;
        loop {
            let m = self.recv_timeout(idle)?;
            if m.seq() == final_seq {
                return Ok(n);
            }
            self.send(m);
            n += 1;
        }
    }
}

/// Raw iceoryx2 request-response: the plant state as the request, echoed
/// as the response (the pattern a handshake maps onto).
pub mod reqres {
    use super::*;
    use iceoryx2::pending_response::PendingResponse;
    use iceoryx2::port::client::Client;
    use iceoryx2::port::server::Server;
    use iceoryx2::service::port_factory::request_response::PortFactory as RrFactory;

    type Factory = RrFactory<ipc::Service, RawPayload, (), RawPayload, ()>;

    fn service(node: &Node<ipc::Service>, run: &RunId) -> Result<Factory, ChannelError> {
        let name = ServiceName::new(&format!("tauguard-rr/{}/echo", run.as_str()))
            .map_err(|_| ChannelError::BadRunId)?;
        node.service_builder(&name)
            .request_response::<RawPayload, RawPayload>()
            .max_clients(1)
            .max_servers(1)
            .max_nodes(2)
            .max_active_requests_per_client(2)
            .max_response_buffer_size(1)
            .open_or_create()
            .map_err(|_| ChannelError::Open("raw request-response"))
    }

    fn node(me: &str) -> Result<Node<ipc::Service>, ChannelError> {
        let node_name =
            NodeName::new(&format!("tauguard-rr-{me}")).map_err(|_| ChannelError::Node)?;
        NodeBuilder::new()
            .name(&node_name)
            .config(&Config::default())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|_| ChannelError::Node)
    }

    /// The timing side: a client.
    pub struct RrClient {
        client: Client<ipc::Service, RawPayload, (), RawPayload, ()>,
        svc: Factory,
        _node: Node<ipc::Service>,
    }

    impl RrClient {
        /// Open the client of run `run`.
        pub fn open(run: &RunId) -> Result<RrClient, ChannelError> {
            let node = node("client")?;
            let svc = service(&node, run)?;
            let client = svc
                .client_builder()
                .create()
                .map_err(|_| ChannelError::Port("raw request-response"))?;
            Ok(RrClient {
                client,
                svc,
                _node: node,
            })
        }

        /// Whether the server is there.
        pub fn connected(&self) -> bool {
            self.svc.dynamic_config().number_of_servers() >= 1
        }

        /// Send one request.
        #[inline]
        pub fn request(
            &self,
            m: RawPayload,
        ) -> Result<PendingResponse<ipc::Service, RawPayload, (), RawPayload, ()>, ChannelError>
        {
            self.client
                .send_copy(m)
                .map_err(|_| ChannelError::Send("raw request-response"))
        }
    }

    /// The echoing side: a server.
    pub struct RrServer {
        server: Server<ipc::Service, RawPayload, (), RawPayload, ()>,
        _svc: Factory,
        _node: Node<ipc::Service>,
    }

    impl RrServer {
        /// Open the server of run `run`.
        pub fn open(run: &RunId) -> Result<RrServer, ChannelError> {
            let node = node("server")?;
            let svc = service(&node, run)?;
            let server = svc
                .server_builder()
                .create()
                .map_err(|_| ChannelError::Port("raw request-response"))?;
            Ok(RrServer {
                server,
                _svc: svc,
                _node: node,
            })
        }

        /// Echo every request until one with `seq == final_seq`, or none
        /// for `idle`. Returns the echoes sent.
        pub fn echo_until_final(&self, idle: Duration, final_seq: u64) -> Result<u64, WaitError> {
            let mut n = 0;
            let mut since = Instant::now();
            let mut polls = 0u32;
            loop {
                match self.server.receive() {
                    Ok(Some(req)) => {
                        let m = *req;
                        if m.seq == final_seq {
                            return Ok(n);
                        }
                        req.send_copy(m)
                            .map_err(|_| ChannelError::Send("raw request-response"))?;
                        n += 1;
                        since = Instant::now();
                        continue;
                    }
                    Ok(None) => {}
                    Err(_) => return Err(ChannelError::Receive("raw request-response").into()),
                }
                polls = polls.wrapping_add(1);
                if polls.is_multiple_of(1024) && since.elapsed() > idle {
                    return Err(WaitError::Timeout(idle));
                }
                std::hint::spin_loop();
            }
        }
    }
}

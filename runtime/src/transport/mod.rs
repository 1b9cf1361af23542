//! The only module that names iceoryx2: the two services of a run (plant
//! state, control command), built by one function so both sides always open
//! them with identical settings, their ports, and peer liveness.
//!
//! Service names carry the run id (`tauguard/<run id>/state`), so parallel
//! runs and tests never collide. Stale resources of dead processes are
//! removed when a side starts. Nothing here waits without a timeout.

pub mod board;
pub mod counter;
pub mod feed;
pub mod msg;

use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{
    ipc, set_log_level, CallbackProgression, LogLevel, NodeName, PortFactory as _, ServiceName,
    SignalHandlingMode, ZeroCopySend,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

pub use msg::{ControlCommand, PlantState, Wire, LAYOUT_VERSION};

/// Samples a command subscriber can hold unread: lockstep has one in
/// flight; the realtime plant drains and records every one, and a VM stall
/// of the plant must not overflow it (safe overflow would drop the oldest
/// silently): 4096 commands is 0.56 s of samg1's 138 us period.
const COMMAND_BUFFER: usize = 4096;
/// The state channel has latest-value semantics: a buffer of one with safe
/// overflow keeps only the newest state, so the controller reads one sample
/// per tick however many the plant published since.
const STATE_BUFFER: usize = 1;

/// A run id: 1..=64 of `[A-Za-z0-9._-]`, part of every service name.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    /// Validate a run id.
    pub fn new(id: &str) -> Result<RunId, ChannelError> {
        let ok = !id.is_empty()
            && id.len() <= 64
            && id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c));
        if ok {
            Ok(RunId(id.to_string()))
        } else {
            Err(ChannelError::BadRunId)
        }
    }

    /// A fresh id from the pid, the time and a counter: unique per run on
    /// this machine.
    pub fn fresh(prefix: &str) -> RunId {
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(0);
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let mut p: String = prefix
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || "._-".contains(*c))
            .take(24)
            .collect();
        if p.is_empty() {
            p.push_str("run");
        }
        RunId(format!(
            "{p}-{}-{:x}-{n}",
            std::process::id(),
            t & 0xffff_ffff_ffff
        ))
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The service name of `channel` (`state` or `command`) for this run.
    pub fn service_name(&self, channel: &str) -> String {
        format!("tauguard/{}/{channel}", self.0)
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Errors of the transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ChannelError {
    /// The run id has characters a service name must not carry.
    #[error("run id must be 1..=64 characters of [A-Za-z0-9._-]")]
    BadRunId,
    /// iceoryx2 could not create the node.
    #[error("cannot create the iceoryx2 node (shared memory or /tmp/iceoryx2 not usable)")]
    Node,
    /// The service exists with another payload type or size: the peer was
    /// built with a different message layout.
    #[error("the {0} service exists with a different message type or size: the peer uses another message layout than v{LAYOUT_VERSION}")]
    IncompatibleLayout(&'static str),
    /// The service exists with incompatible settings.
    #[error("the {0} service exists with incompatible settings (another tauguard version, or a peer that built it by hand)")]
    IncompatibleSettings(&'static str),
    /// Any other service open failure.
    #[error("cannot open the {0} service")]
    Open(&'static str),
    /// Publisher or subscriber creation failed.
    #[error("cannot create a port on the {0} service (is another process of this run id already running?)")]
    Port(&'static str),
    /// Sending failed.
    #[error("sending on the {0} service failed")]
    Send(&'static str),
    /// Receiving failed.
    #[error("receiving on the {0} service failed")]
    Receive(&'static str),
    /// The peer moves the state another way than this side (`[link]
    /// state`): the two never meet.
    #[error("the peer takes the state by {peer}, this side by {this}: give both sides the same [link] state (a driver, a controller of your own, tauguard-bridge and the Python wire speak publish-subscribe)")]
    StateLinkMismatch {
        /// This side's.
        this: &'static str,
        /// The peer's.
        peer: &'static str,
    },
    /// The domain's iceoryx2 node counter cannot be kept private
    /// ([`counter`]): another user's, or not a plain file.
    #[error("the iceoryx2 node counter /dev/shm/{file} {fault}; give this run a domain of its own ({PREFIX_ENV}, docs/RELIABILITY.md), or have the file's owner or root remove it")]
    NodeCounter {
        /// The counter's file name in `/dev/shm`.
        file: &'static str,
        /// What is wrong with it.
        fault: counter::CounterFault,
    },
    /// A message carried another layout version.
    #[error("peer sent layout version {got}, this side speaks {expected}: refusing")]
    LayoutVersion {
        /// The version received.
        got: u32,
        /// [`LAYOUT_VERSION`].
        expected: u32,
    },
}

/// Why a wait for the peer ended without a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WaitError {
    /// Nothing arrived within the timeout while the peer's process was alive.
    #[error("no message from the peer within {0:?} (peer alive but silent: hung?)")]
    Timeout(Duration),
    /// The peer's process died without cleaning up (killed, crashed).
    #[error("the peer process died (its iceoryx2 node is dead: killed or crashed)")]
    PeerDead,
    /// The peer closed its ports (exited).
    #[error("the peer disconnected (exited)")]
    PeerGone,
    /// A stop was requested (SIGINT/SIGTERM) while waiting.
    #[error("stop requested while waiting")]
    Stopped,
    /// The transport failed.
    #[error(transparent)]
    Channel(#[from] ChannelError),
}

/// Messages that carry a layout version.
pub trait Versioned: Copy + std::fmt::Debug + ZeroCopySend + 'static {
    /// The message's layout version field.
    fn layout_version(&self) -> u32;
}

impl Versioned for PlantState {
    fn layout_version(&self) -> u32 {
        self.layout_version
    }
}

impl Versioned for msg::IntervalReport {
    fn layout_version(&self) -> u32 {
        self.layout_version
    }
}

impl Versioned for ControlCommand {
    fn layout_version(&self) -> u32 {
        self.layout_version
    }
}

/// Environment variable: the iceoryx2 prefix of this process's shared
/// memory and files (default `iox2_`). Processes see each other only with
/// the same prefix and root: two "hosts" on one machine (the cross-host
/// tests, `tauguard-bridge`) use two prefixes so shared memory cannot be a
/// shortcut between them.
pub const PREFIX_ENV: &str = "TAUGUARD_IOX2_PREFIX";
/// Environment variable: the iceoryx2 root folder (default `/tmp/iceoryx2/`).
pub const ROOT_ENV: &str = "TAUGUARD_IOX2_ROOT";

/// The iceoryx2 configuration every tauguard process uses: the defaults,
/// explicitly (the global config would read `./config/iceoryx2.toml` from
/// whatever the current directory is), with the prefix and root of
/// [`PREFIX_ENV`] and [`ROOT_ENV`] when set. A value iceoryx2 cannot take
/// (a prefix with `/`, a relative root) is reported on stderr and the
/// default is kept, so the process still meets the peers of the default
/// domain rather than failing half-configured.
pub fn config() -> Config {
    use iceoryx2::prelude::{FileName, Path, SemanticString as _};
    let mut c = Config::default();
    if let Ok(p) = std::env::var(PREFIX_ENV) {
        match FileName::new(p.as_bytes()) {
            Ok(f) => c.global.prefix = f,
            Err(_) => eprintln!(
                "tauguard: {PREFIX_ENV}={p:?} is not a valid file name prefix: using the default"
            ),
        }
    }
    if let Ok(r) = std::env::var(ROOT_ENV) {
        let r = if r.ends_with('/') { r } else { format!("{r}/") };
        match Path::new(r.as_bytes()) {
            Ok(path) if r.starts_with('/') => c.global.set_root_path(&path),
            _ => eprintln!(
                "tauguard: {ROOT_ENV}={r:?} is not an absolute folder path: using the default"
            ),
        }
    }
    c
}

/// Quiet iceoryx2's own logging to errors only (it writes to stderr).
pub fn quiet_logs() {
    set_log_level(LogLevel::Error);
}

/// Remove the resources of every dead iceoryx2 node on this machine (a
/// killed run leaves them). Returns how many were removed.
pub fn cleanup_dead_nodes() -> usize {
    let mut removed = 0;
    let _ = Node::<ipc::Service>::list(&config(), |st| {
        if let NodeState::Dead(view) = st {
            if view.try_remove_stale_resources().is_ok() {
                removed += 1;
            }
        }
        CallbackProgression::Continue
    });
    removed
}

/// Open (or create) one of the run's services with the settings both sides
/// share. The only place those settings are written; public so that a
/// process standing in for a peer (`tauguard-bridge`) opens them exactly so.
pub fn service<T: Versioned>(
    node: &Node<ipc::Service>,
    run: &RunId,
    channel: &'static str,
) -> Result<PortFactory<ipc::Service, T, ()>, ChannelError> {
    use iceoryx2::service::builder::publish_subscribe::{
        PublishSubscribeOpenError as O, PublishSubscribeOpenOrCreateError as E,
    };
    let name = ServiceName::new(&run.service_name(channel)).map_err(|_| ChannelError::BadRunId)?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .history_size(1)
        .subscriber_max_buffer_size(if channel == "state" {
            STATE_BUFFER
        } else {
            COMMAND_BUFFER
        })
        .subscriber_max_borrowed_samples(2)
        .max_publishers(1)
        .max_subscribers(4)
        .max_nodes(8)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| match e {
            E::PublishSubscribeOpenError(O::IncompatibleTypes) => {
                ChannelError::IncompatibleLayout(channel)
            }
            E::PublishSubscribeOpenError(
                O::IncompatibleOverflowBehavior
                | O::DoesNotSupportRequestedMinHistorySize
                | O::DoesNotSupportRequestedMinBufferSize
                | O::DoesNotSupportRequestedMinSubscriberBorrowedSamples
                | O::DoesNotSupportRequestedAmountOfPublishers
                | O::DoesNotSupportRequestedAmountOfSubscribers
                | O::DoesNotSupportRequestedAmountOfNodes,
            ) => ChannelError::IncompatibleSettings(channel),
            _ => ChannelError::Open(channel),
        })
}

/// How the state travels (`[link] state`): publish-subscribe (the
/// default, what foreign processes, the Python wire and `tauguard-bridge`
/// speak) or one blackboard entry (tauguard's own processes on one machine).
/// Commands always go by publish-subscribe: every one delivered, in order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StateLink {
    /// A publish-subscribe service with a one-deep subscriber buffer.
    #[default]
    PublishSubscribe,
    /// One entry of a blackboard, its cell counting the publications.
    Blackboard,
}

impl StateLink {
    /// Its name as scenarios write it.
    pub fn name(self) -> &'static str {
        match self {
            StateLink::PublishSubscribe => "publish-subscribe",
            StateLink::Blackboard => "blackboard",
        }
    }
}

/// A link's sending end.
// One per link, made once: boxing the large variant would put a pointer
// chase on every send for no memory worth saving.
#[allow(clippy::large_enum_variant)]
enum Outlet<T: Versioned> {
    Pub {
        port: Publisher<ipc::Service, T, ()>,
        svc: PortFactory<ipc::Service, T, ()>,
    },
    Board(board::Tx<T>),
}

/// A link's receiving end.
// As for `Outlet`: one per link, no pointer chase on every receive.
#[allow(clippy::large_enum_variant)]
enum Inlet<T: Versioned> {
    Sub {
        port: Subscriber<ipc::Service, T, ()>,
        svc: PortFactory<ipc::Service, T, ()>,
    },
    Board(board::Rx<T>),
}

/// One side's ends of the two services: it publishes `Out` and receives `In`.
pub struct Link<Out: Versioned, In: Versioned> {
    out: Outlet<Out>,
    inlet: Inlet<In>,
    /// On a board: whether a peer came to the publish-subscribe state
    /// service instead (it would wait for this side forever).
    other_way: Option<Box<dyn Fn() -> bool>>,
    out_name: &'static str,
    in_name: &'static str,
    was_connected: bool,
    stop: crate::stop::StopFlag,
    // Dropped last: ports must go before their node.
    node: Node<ipc::Service>,
}

/// The plant side: publishes [`PlantState`], receives [`ControlCommand`].
pub type PlantLink = Link<PlantState, ControlCommand>;
/// The controller side: publishes [`ControlCommand`], receives [`PlantState`].
pub type ControllerLink = Link<ControlCommand, PlantState>;

/// A node named `tauguard-<role>` in this process's iceoryx2 domain
/// ([`config`]), with iceoryx2's signal handling off (tauguard handles
/// SIGINT/SIGTERM itself), once the domain's node counter is private to
/// this user ([`counter::secure`]).
pub fn node(role: &str) -> Result<Node<ipc::Service>, ChannelError> {
    let node_name = NodeName::new(&format!("tauguard-{role}")).map_err(|_| ChannelError::Node)?;
    let config = config();
    counter::secure(&config)?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|_| ChannelError::Node)
}

fn outlet<T: Versioned>(
    node: &Node<ipc::Service>,
    run: &RunId,
    name: &'static str,
    board: Option<T>,
) -> Result<Outlet<T>, ChannelError> {
    if let Some(m0) = board {
        return Ok(Outlet::Board(board::Tx::create(node, run, name, m0)?));
    }
    let svc = service::<T>(node, run, name)?;
    let port = svc
        .publisher_builder()
        .create()
        .map_err(|_| ChannelError::Port(name))?;
    Ok(Outlet::Pub { port, svc })
}

fn inlet<T: Versioned>(
    node: &Node<ipc::Service>,
    run: &RunId,
    name: &'static str,
    board: bool,
) -> Result<Inlet<T>, ChannelError> {
    if board {
        return Ok(Inlet::Board(board::Rx::new(run, name)?));
    }
    let svc = service::<T>(node, run, name)?;
    let port = svc
        .subscriber_builder()
        .create()
        .map_err(|_| ChannelError::Port(name))?;
    Ok(Inlet::Sub { port, svc })
}

impl PlantLink {
    /// Open the plant side of run `run`, the state by publish-subscribe.
    pub fn open_plant(run: &RunId) -> Result<PlantLink, ChannelError> {
        Self::open_plant_with(run, StateLink::PublishSubscribe)
    }

    /// Open the plant side of run `run`, the state on `state`.
    pub fn open_plant_with(run: &RunId, state: StateLink) -> Result<PlantLink, ChannelError> {
        let node = node("plant")?;
        let board = (state == StateLink::Blackboard).then(PlantState::default);
        let mut link = Link::new(
            outlet(&node, run, "state", board)?,
            inlet(&node, run, "command", false)?,
            ("state", "command"),
            node,
        );
        if board.is_some() {
            let pubsub = service::<PlantState>(&link.node, run, "state")?;
            link.other_way = Some(Box::new(move || {
                pubsub.dynamic_config().number_of_subscribers() >= 1
            }));
        }
        Ok(link)
    }
}

impl ControllerLink {
    /// Open the controller side of run `run`, the state by publish-subscribe.
    pub fn open_controller(run: &RunId) -> Result<ControllerLink, ChannelError> {
        Self::open_controller_with(run, StateLink::PublishSubscribe)
    }

    /// Open the controller side of run `run`, the state on `state`.
    pub fn open_controller_with(
        run: &RunId,
        state: StateLink,
    ) -> Result<ControllerLink, ChannelError> {
        let node = node("controller")?;
        let board = state == StateLink::Blackboard;
        let mut link = Link::new(
            outlet(&node, run, "command", None)?,
            inlet(&node, run, "state", board)?,
            ("command", "state"),
            node,
        );
        if board {
            let pubsub = service::<PlantState>(&link.node, run, "state")?;
            link.other_way = Some(Box::new(move || {
                pubsub.dynamic_config().number_of_publishers() >= 1
            }));
        }
        Ok(link)
    }
}

/// How often a waiting side looks at its peer's liveness. Reading the node
/// list costs ~150 us, so it is polled, not checked per message.
pub const PEER_POLL: Duration = Duration::from_millis(20);

impl<Out: Versioned, In: Versioned> Link<Out, In> {
    fn new(
        out: Outlet<Out>,
        inlet: Inlet<In>,
        (out_name, in_name): (&'static str, &'static str),
        node: Node<ipc::Service>,
    ) -> Self {
        Link {
            out,
            inlet,
            other_way: None,
            out_name,
            in_name,
            was_connected: false,
            stop: crate::stop::StopFlag::never(),
            node,
        }
    }

    /// Make the waits of this link end with [`WaitError::Stopped`] when
    /// `stop` is requested.
    pub fn set_stop(&mut self, stop: crate::stop::StopFlag) {
        self.stop = stop;
    }

    /// Publish one message (zero-copy loan, write, send).
    #[inline]
    pub fn send(&self, m: Out) -> Result<(), ChannelError> {
        match &self.out {
            Outlet::Pub { port, .. } => {
                let s = port
                    .loan_uninit()
                    .map_err(|_| ChannelError::Send(self.out_name))?;
                s.write_payload(m)
                    .send()
                    .map_err(|_| ChannelError::Send(self.out_name))?;
            }
            Outlet::Board(tx) => tx.send(m),
        }
        Ok(())
    }

    /// The next unread message, if any (checked for the layout version).
    #[inline]
    pub fn try_recv(&self) -> Result<Option<In>, ChannelError> {
        Ok(self.try_recv_counted()?.map(|(m, _)| m))
    }

    /// The next unread message, if any, with the count of older ones a
    /// latest-value channel passed over (always 0 on a queue).
    #[inline]
    fn try_recv_counted(&self) -> Result<Option<(In, u64)>, ChannelError> {
        let got = match &self.inlet {
            Inlet::Sub { port, .. } => match port.receive() {
                Ok(Some(s)) => Some((*s, 0)),
                Ok(None) => None,
                Err(_) => return Err(ChannelError::Receive(self.in_name)),
            },
            Inlet::Board(rx) => rx.try_recv(),
        };
        match got {
            Some((m, _)) if m.layout_version() != LAYOUT_VERSION => {
                Err(ChannelError::LayoutVersion {
                    got: m.layout_version(),
                    expected: LAYOUT_VERSION,
                })
            }
            got => Ok(got),
        }
    }

    /// Drain to the newest message; also returns how many older unread
    /// messages were passed over.
    #[inline]
    pub fn recv_latest(&self) -> Result<Option<(In, u64)>, ChannelError> {
        let mut last = None;
        let mut n = 0u64;
        while let Some((m, passed)) = self.try_recv_counted()? {
            last = Some(m);
            n += 1 + passed;
        }
        Ok(last.map(|m| (m, n - 1)))
    }

    /// Whether the peer's ports are connected to both services.
    pub fn peer_connected(&self) -> bool {
        let out = match &self.out {
            Outlet::Pub { svc, .. } => svc.dynamic_config().number_of_subscribers() >= 1,
            Outlet::Board(tx) => tx.service().dynamic_config().number_of_readers() >= 1,
        };
        let inn = match &self.inlet {
            Inlet::Sub { svc, .. } => svc.dynamic_config().number_of_publishers() >= 1,
            Inlet::Board(rx) => rx
                .with_service(|b| b.dynamic_config().number_of_writers() >= 1)
                .unwrap_or(false),
        };
        out && inn
    }

    /// Whether a node attached to the run's services is dead (its process
    /// was killed); cleans its resources up when so. Costs ~150 us.
    pub fn peer_dead(&self) -> bool {
        let mut dead = false;
        let mut look = |st: NodeState<ipc::Service>| {
            if matches!(st, NodeState::Dead(_)) {
                dead = true;
            }
            CallbackProgression::Continue
        };
        // The peer's node is on the service it writes (on a board not yet
        // open, on the one this side writes).
        match &self.inlet {
            Inlet::Sub { svc, .. } => {
                let _ = svc.nodes(&mut look);
            }
            Inlet::Board(rx) => {
                if rx.with_service(|b| b.nodes(&mut look)).is_none() {
                    let _ = self.out_nodes(&mut look);
                }
            }
        }
        if dead {
            match &self.inlet {
                Inlet::Sub { svc, .. } => {
                    svc.try_cleanup_dead_nodes();
                }
                Inlet::Board(rx) => {
                    rx.with_service(|b| b.try_cleanup_dead_nodes());
                }
            }
            match &self.out {
                Outlet::Pub { svc, .. } => svc.try_cleanup_dead_nodes(),
                Outlet::Board(tx) => tx.service().try_cleanup_dead_nodes(),
            };
        }
        dead
    }

    fn out_nodes(
        &self,
        look: &mut impl FnMut(NodeState<ipc::Service>) -> CallbackProgression,
    ) -> Result<(), ()> {
        match &self.out {
            Outlet::Pub { svc, .. } => svc.nodes(look).map_err(|_| ()),
            Outlet::Board(tx) => tx.service().nodes(look).map_err(|_| ()),
        }
    }

    /// Check the peer: `Err` when it died or disconnected after having
    /// been connected.
    pub fn check_peer(&mut self) -> Result<(), WaitError> {
        if self.peer_connected() {
            self.was_connected = true;
        } else if self.was_connected {
            return Err(WaitError::PeerGone);
        }
        if self.peer_dead() {
            return Err(WaitError::PeerDead);
        }
        Ok(())
    }

    /// Wait (sleeping 1 ms at a time) until the peer is connected to both
    /// services, up to `timeout`.
    pub fn wait_for_peer(&mut self, timeout: Duration) -> Result<(), WaitError> {
        let start = Instant::now();
        loop {
            match &self.out {
                Outlet::Pub { port, .. } => {
                    let _ = port.update_connections();
                }
                Outlet::Board(_) => {}
            }
            if let Inlet::Board(rx) = &self.inlet {
                rx.try_open(&self.node)?;
            }
            if self.peer_connected() {
                self.was_connected = true;
                return Ok(());
            }
            if self.other_way.as_ref().is_some_and(|f| f()) {
                return Err(ChannelError::StateLinkMismatch {
                    this: StateLink::Blackboard.name(),
                    peer: StateLink::PublishSubscribe.name(),
                }
                .into());
            }
            if start.elapsed() > timeout {
                return Err(WaitError::Timeout(timeout));
            }
            if self.stop.requested() {
                return Err(WaitError::Stopped);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Busy-poll, until CLOCK_MONOTONIC reaches `deadline_ns`, for the next
    /// message for which `accept` is true (the others are passed to it and
    /// dropped). For waits shorter than a peer poll, inside a period: it
    /// looks at neither the peer nor the stop flag.
    #[inline]
    pub fn poll_until(
        &self,
        deadline_ns: u64,
        mut accept: impl FnMut(&In) -> bool,
    ) -> Result<Option<In>, ChannelError> {
        loop {
            while let Some(m) = self.try_recv()? {
                if accept(&m) {
                    return Ok(Some(m));
                }
            }
            if crate::timing::mono_ns() >= deadline_ns {
                return Ok(None);
            }
            std::hint::spin_loop();
        }
    }

    /// Busy-poll for the next message for which `accept` is true, up to
    /// `timeout`, looking at the peer's liveness every [`PEER_POLL`].
    /// Messages `accept` rejects are passed to it and dropped.
    #[inline]
    pub fn recv_until(
        &mut self,
        timeout: Duration,
        mut accept: impl FnMut(&In) -> bool,
    ) -> Result<In, WaitError> {
        // Fast path: the answer is usually there within a microsecond or two.
        for _ in 0..4096 {
            if let Some(m) = self.try_recv()? {
                if accept(&m) {
                    return Ok(m);
                }
            }
            std::hint::spin_loop();
        }
        let start = Instant::now();
        let mut next_check = start + PEER_POLL;
        loop {
            for _ in 0..256 {
                if let Some(m) = self.try_recv()? {
                    if accept(&m) {
                        return Ok(m);
                    }
                }
                std::hint::spin_loop();
            }
            if self.stop.requested() {
                return Err(WaitError::Stopped);
            }
            let now = Instant::now();
            if now >= next_check {
                self.check_peer()?;
                if now - start > timeout {
                    return Err(WaitError::Timeout(timeout));
                }
                next_check = now + PEER_POLL;
            }
        }
    }
}

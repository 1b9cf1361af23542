//! The bridge's end of the run's two iceoryx2 services on its own host,
//! opened with the runtime's own service builder (so with exactly the
//! settings the plant and controller use): it sees whether the local
//! process is there before it shows itself as that process's peer, then
//! stands in for the remote process.
//!
//! On the plant's host it subscribes to the states and publishes the
//! commands (it is the plant's controller); on the controller's host the
//! other way round.

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::node::{Node, NodeState};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::{ipc, CallbackProgression, PortFactory as _};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use tauguard::transport::{self, ChannelError, RunId, Versioned, Wire, LAYOUT_VERSION};

/// What a message received from the local process was.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Received<T> {
    /// From the publisher first seen on the service.
    Message(T),
    /// From another publisher than the first one: refused.
    ForeignPublisher,
}

/// The bridge's two ports: its subscriber to what the local process
/// publishes, its publisher to the local process.
type Ports<Up, Down> = (
    Subscriber<ipc::Service, Up, ()>,
    Publisher<ipc::Service, Down, ()>,
);

/// The local services and, once opened, the bridge's ports on them.
pub struct Local<Up: Versioned + Wire, Down: Versioned + Wire> {
    ports: Option<Ports<Up, Down>>,
    up: PortFactory<ipc::Service, Up, ()>,
    down: PortFactory<ipc::Service, Down, ()>,
    up_name: &'static str,
    down_name: &'static str,
    /// The one publisher the bridge forwards from: the first it saw.
    publisher: Option<UniquePublisherId>,
    run: RunId,
    role: String,
    // Dropped last: ports and services must go before their node.
    _node: Node<ipc::Service>,
}

impl<Up: Versioned + Wire, Down: Versioned + Wire> Local<Up, Down> {
    /// Open the run's services (no ports yet): `up` is the channel the
    /// local process publishes, `down` the one the bridge will publish.
    pub fn open(
        run: &RunId,
        role: &str,
        up_name: &'static str,
        down_name: &'static str,
    ) -> Result<Self, ChannelError> {
        let node = transport::node(role)?;
        let up = transport::service::<Up>(&node, run, up_name)?;
        let down = transport::service::<Down>(&node, run, down_name)?;
        Ok(Local {
            ports: None,
            up,
            down,
            up_name,
            down_name,
            publisher: None,
            run: run.clone(),
            role: role.to_string(),
            _node: node,
        })
    }

    /// Open the services again, before the ports are open: a process that
    /// starts at the same moment as the bridge may take the bridge's
    /// half-created node for a dead one and remove its resources (every
    /// tauguard process cleans up dead nodes when it starts), leaving the
    /// bridge on services nobody else sees. Reopening finds the live ones.
    pub fn reopen(&mut self) -> Result<(), ChannelError> {
        if self.ports.is_some() {
            return Ok(());
        }
        *self = Local::open(&self.run, &self.role, self.up_name, self.down_name)?;
        Ok(())
    }

    /// Whether the local process holds both of its ports (its publisher on
    /// `up`, its subscriber on `down`). The bridge's own ports are on the
    /// other ends, so they never count.
    pub fn present(&self) -> bool {
        self.up.dynamic_config().number_of_publishers() >= 1
            && self.down.dynamic_config().number_of_subscribers() >= 1
    }

    /// Whether a node attached to the services is dead (a killed local
    /// process); cleans it up when so.
    pub fn peer_dead(&self) -> bool {
        let mut dead = false;
        let _ = self.up.nodes(|st| {
            if matches!(st, NodeState::Dead(_)) {
                dead = true;
            }
            CallbackProgression::Continue
        });
        if dead {
            self.up.try_cleanup_dead_nodes();
            self.down.try_cleanup_dead_nodes();
        }
        dead
    }

    /// Create the bridge's ports: from now on the local process sees its
    /// peer.
    pub fn open_ports(&mut self) -> Result<(), ChannelError> {
        if self.ports.is_some() {
            return Ok(());
        }
        let sub = self
            .up
            .subscriber_builder()
            .create()
            .map_err(|_| ChannelError::Port(self.up_name))?;
        let publ = self
            .down
            .publisher_builder()
            .create()
            .map_err(|_| ChannelError::Port(self.down_name))?;
        let _ = publ.update_connections();
        self.ports = Some((sub, publ));
        Ok(())
    }

    /// Drop the bridge's ports: the local process sees its peer leave.
    pub fn close_ports(&mut self) {
        self.ports = None;
    }

    /// Whether the ports are open.
    pub fn ports_open(&self) -> bool {
        self.ports.is_some()
    }

    /// The next message of the local process, if any (checked for the
    /// layout version and the publisher).
    #[inline]
    pub fn try_recv(&mut self) -> Result<Option<Received<Up>>, ChannelError> {
        let Some((sub, _)) = &self.ports else {
            return Ok(None);
        };
        match sub.receive() {
            Ok(Some(s)) => {
                let m = *s;
                let from = s.header().publisher_id();
                drop(s);
                if m.layout_version() != LAYOUT_VERSION {
                    return Err(ChannelError::LayoutVersion {
                        got: m.layout_version(),
                        expected: LAYOUT_VERSION,
                    });
                }
                match self.publisher {
                    None => self.publisher = Some(from),
                    Some(p) if p != from => return Ok(Some(Received::ForeignPublisher)),
                    Some(_) => {}
                }
                Ok(Some(Received::Message(m)))
            }
            Ok(None) => Ok(None),
            Err(_) => Err(ChannelError::Receive(self.up_name)),
        }
    }

    /// Publish a message to the local process.
    #[inline]
    pub fn send(&self, m: Down) -> Result<(), ChannelError> {
        let Some((_, publ)) = &self.ports else {
            return Ok(());
        };
        let s = publ
            .loan_uninit()
            .map_err(|_| ChannelError::Send(self.down_name))?;
        s.write_payload(m)
            .send()
            .map_err(|_| ChannelError::Send(self.down_name))?;
        Ok(())
    }
}

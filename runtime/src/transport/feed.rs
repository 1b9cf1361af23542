//! The monitor's feed: a third service of the run (`tauguard/<ID>/feed`) on
//! which the plant side publishes one [`IntervalReport`] per command when its
//! interval closes, every one delivered in order (4096 deep), and the ports
//! of tauguard's observer, which judges the run from the feed and the
//! commands whoever wrote the plant side.
//!
//! The feed is publish-subscribe (a queue per subscriber, filled by the
//! publisher); the commands the observer reads from the controller's
//! command ring ([`super::board`]) as a second reader, with its own place
//! in the ring, so that it never takes a command from the plant.

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ipc, ServiceName};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use super::board::{self, CommandCell};
use super::msg::IntervalReport;
use super::{node, ChannelError, ControlCommand, RunId, Versioned, LAYOUT_VERSION};

/// Reports the feed holds for a subscriber that has not taken them yet.
const FEED_BUFFER: usize = 4096;

/// Open (or create) the feed of `run` with the settings both sides share.
/// The only place those settings are written.
fn service(
    node: &Node<ipc::Service>,
    run: &RunId,
) -> Result<PortFactory<ipc::Service, IntervalReport, ()>, ChannelError> {
    use iceoryx2::service::builder::publish_subscribe::{
        PublishSubscribeOpenError as O, PublishSubscribeOpenOrCreateError as E,
    };
    let name = ServiceName::new(&run.service_name("feed")).map_err(|_| ChannelError::BadRunId)?;
    node.service_builder(&name)
        .publish_subscribe::<IntervalReport>()
        .history_size(1)
        .subscriber_max_buffer_size(FEED_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .max_publishers(1)
        .max_subscribers(4)
        .max_nodes(8)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| match e {
            E::PublishSubscribeOpenError(O::IncompatibleTypes) => {
                ChannelError::IncompatibleLayout("feed")
            }
            E::PublishSubscribeOpenError(
                O::IncompatibleOverflowBehavior
                | O::DoesNotSupportRequestedMinHistorySize
                | O::DoesNotSupportRequestedMinBufferSize
                | O::DoesNotSupportRequestedMinSubscriberBorrowedSamples
                | O::DoesNotSupportRequestedAmountOfPublishers
                | O::DoesNotSupportRequestedAmountOfSubscribers
                | O::DoesNotSupportRequestedAmountOfNodes,
            ) => ChannelError::IncompatibleSettings("feed"),
            _ => ChannelError::Open("feed"),
        })
}

/// The plant side's end of the feed.
pub struct FeedPublisher {
    publisher: Publisher<ipc::Service, IntervalReport, ()>,
    _node: Node<ipc::Service>,
}

impl FeedPublisher {
    /// Open the feed of `run` for publishing.
    pub fn open(run: &RunId) -> Result<FeedPublisher, ChannelError> {
        let node = node("feed")?;
        let svc = service(&node, run)?;
        let publisher = svc
            .publisher_builder()
            .create()
            .map_err(|_| ChannelError::Port("feed"))?;
        Ok(FeedPublisher {
            publisher,
            _node: node,
        })
    }

    /// Publish one report.
    pub fn send(&self, r: IntervalReport) -> Result<(), ChannelError> {
        let s = self
            .publisher
            .loan_uninit()
            .map_err(|_| ChannelError::Send("feed"))?;
        s.write_payload(r)
            .send()
            .map_err(|_| ChannelError::Send("feed"))?;
        Ok(())
    }
}

/// The observer's ends: the feed and the commands, both read, never written.
pub struct ObserverPorts {
    // Declared (so dropped) before the services and the node.
    feed: Subscriber<ipc::Service, IntervalReport, ()>,
    commands: Option<board::Rx<CommandCell>>,
    command_svc: Option<board::Board>,
    command_name: ServiceName,
    /// Commands the controller wrote that the observer never saw (the
    /// controller lapped the observer's place in the ring).
    skipped: u64,
    node: Node<ipc::Service>,
}

impl ObserverPorts {
    /// Open the observer's ports on `run` (before the processes start, so
    /// that nothing published on the feed is missed; the command ring, which
    /// the controller creates, is opened at the first poll that finds it,
    /// and holds its first 4096 commands until then).
    pub fn open(run: &RunId) -> Result<ObserverPorts, ChannelError> {
        let node = node("observer")?;
        let feed = service(&node, run)?
            .subscriber_builder()
            .create()
            .map_err(|_| ChannelError::Port("feed"))?;
        let command_name =
            ServiceName::new(&run.service_name("command")).map_err(|_| ChannelError::BadRunId)?;
        let mut ports = ObserverPorts {
            feed,
            commands: None,
            command_svc: None,
            command_name,
            skipped: 0,
            node,
        };
        ports.try_open_commands()?;
        Ok(ports)
    }

    fn try_open_commands(&mut self) -> Result<bool, ChannelError> {
        if self.commands.is_some() {
            return Ok(true);
        }
        let Some(svc) = board::open(&self.node, &self.command_name, "command")? else {
            return Ok(false);
        };
        self.commands = Some(board::Rx::new(
            &svc,
            <ControlCommand as Versioned>::SLOTS,
            "command",
        )?);
        self.command_svc = Some(svc);
        Ok(true)
    }

    /// The next report, if one is waiting.
    pub fn try_report(&self) -> Result<Option<IntervalReport>, ChannelError> {
        match self.feed.receive() {
            Ok(Some(s)) => {
                let r = *s;
                if r.layout_version != LAYOUT_VERSION {
                    return Err(ChannelError::LayoutVersion {
                        got: r.layout_version,
                        expected: LAYOUT_VERSION,
                    });
                }
                Ok(Some(r))
            }
            Ok(None) => Ok(None),
            Err(_) => Err(ChannelError::Receive("feed")),
        }
    }

    /// The next command, if one is waiting (the plant's reader keeps its
    /// own place in the ring: nothing read here is taken from it).
    pub fn try_command(&mut self) -> Result<Option<ControlCommand>, ChannelError> {
        if !self.try_open_commands()? {
            return Ok(None);
        }
        let Some(rx) = self.commands.as_mut() else {
            return Ok(None);
        };
        match rx.try_recv_skipping()? {
            Some((c, skipped)) => {
                self.skipped += skipped;
                Ok(Some(c))
            }
            None => Ok(None),
        }
    }

    /// Commands written that this observer never saw (it was lapped).
    pub fn skipped_commands(&self) -> u64 {
        self.skipped
    }
}

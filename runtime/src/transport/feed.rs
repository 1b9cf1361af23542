//! The monitor's feed: a third service of the run (`tauguard/<ID>/feed`) on
//! which the plant side publishes one [`IntervalReport`] per command when its
//! interval closes, every one delivered in order (4096 deep), and the ports
//! of tauguard's observer, which judges the run from the feed and the
//! commands whoever wrote the plant side.

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;

use super::msg::IntervalReport;
use super::{node, service, ChannelError, ControlCommand, RunId, LAYOUT_VERSION};

/// The plant side's end of the feed.
pub struct FeedPublisher {
    publisher: Publisher<ipc::Service, IntervalReport, ()>,
    _node: Node<ipc::Service>,
}

impl FeedPublisher {
    /// Open the feed of `run` for publishing.
    pub fn open(run: &RunId) -> Result<FeedPublisher, ChannelError> {
        let node = node("feed")?;
        let svc = service::<IntervalReport>(&node, run, "feed")?;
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
    feed: Subscriber<ipc::Service, IntervalReport, ()>,
    commands: Subscriber<ipc::Service, ControlCommand, ()>,
    _node: Node<ipc::Service>,
}

impl ObserverPorts {
    /// Open the observer's ports on `run` (before the processes start, so
    /// that nothing published is missed).
    pub fn open(run: &RunId) -> Result<ObserverPorts, ChannelError> {
        let node = node("observer")?;
        let feed = service::<IntervalReport>(&node, run, "feed")?
            .subscriber_builder()
            .create()
            .map_err(|_| ChannelError::Port("feed"))?;
        let commands = service::<ControlCommand>(&node, run, "command")?
            .subscriber_builder()
            .create()
            .map_err(|_| ChannelError::Port("command"))?;
        Ok(ObserverPorts {
            feed,
            commands,
            _node: node,
        })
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

    /// The next command, if one is waiting.
    pub fn try_command(&self) -> Result<Option<ControlCommand>, ChannelError> {
        match self.commands.receive() {
            Ok(Some(s)) => Ok(Some(*s)),
            Ok(None) => Ok(None),
            Err(_) => Err(ChannelError::Receive("command")),
        }
    }
}

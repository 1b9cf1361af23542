//! The state channel on an iceoryx2 blackboard (`[link] state =
//! "blackboard"`): one entry, written by the plant, read by the controller.
//!
//! A blackboard entry is a single-writer cell with two copies and a
//! generation counter: a write fills the copy not being read and bumps the
//! counter; a read copies the newest copy and retries when the counter moved
//! meanwhile, so a state is never torn. The cell carries the writer's
//! publication count `n` (from 1; 0 is the initial, empty cell), so a reader
//! learns how many states it passed over, as a one-deep subscriber does.
//!
//! The reader polls the entry's generation counter with a plain load and
//! copies the cell out only when it changed: a blackboard read ends with a
//! compare-exchange on the counter's line, and spinning on that would take
//! the line from the writer at every poll.

use std::cell::{Cell as Counter, RefCell};

use iceoryx2::node::Node;
use iceoryx2::port::reader::{BlackboardValue, EntryHandle, Reader};
use iceoryx2::port::writer::{EntryHandleMut, Writer};
use iceoryx2::prelude::{ipc, ServiceName, ZeroCopySend};
use iceoryx2::service::port_factory::blackboard::PortFactory;

use super::{ChannelError, RunId, Versioned};

/// A board's service.
pub type Board = PortFactory<ipc::Service, u64>;

/// The one entry's key.
const KEY: u64 = 0;
/// Readers a board admits (the peer, plus tools that watch a run).
const MAX_READERS: usize = 4;
/// Nodes a board admits.
const MAX_NODES: usize = 8;

/// The entry: publication `n` of a message.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
pub struct Cell<T: Versioned> {
    /// The writer's publication count, from 1 (0: nothing written yet).
    pub n: u64,
    /// The message.
    pub m: T,
}

/// The board's service name: the channel's, with `-board` (a peer that
/// opens the publish-subscribe channel of the same run never meets it).
fn name(run: &RunId, channel: &'static str) -> Result<ServiceName, ChannelError> {
    ServiceName::new(&run.service_name(&format!("{channel}-board")))
        .map_err(|_| ChannelError::BadRunId)
}

/// The writing end: it creates the board (the writer's side starts it, the
/// reader opens it when it exists).
pub struct Tx<T: Versioned> {
    // Declared (so dropped) before the port and the service they belong to.
    entry: EntryHandleMut<ipc::Service, u64, Cell<T>>,
    n: Counter<u64>,
    _writer: Writer<ipc::Service, u64>,
    svc: Board,
}

impl<T: Versioned> Tx<T> {
    /// Create `channel`'s board of `run` with the empty cell `m0` (n = 0).
    pub fn create(
        node: &Node<ipc::Service>,
        run: &RunId,
        channel: &'static str,
        m0: T,
    ) -> Result<Self, ChannelError> {
        use iceoryx2::service::builder::blackboard::BlackboardCreateError as E;
        let svc = node
            .service_builder(&name(run, channel)?)
            .blackboard_creator::<u64>()
            .max_readers(MAX_READERS)
            .max_nodes(MAX_NODES)
            .add::<Cell<T>>(KEY, Cell { n: 0, m: m0 })
            .create()
            .map_err(|e| match e {
                E::AlreadyExists | E::IsBeingCreatedByAnotherInstance => {
                    ChannelError::Port(channel)
                }
                _ => ChannelError::Open(channel),
            })?;
        let writer = svc
            .writer_builder()
            .create()
            .map_err(|_| ChannelError::Port(channel))?;
        let entry = writer
            .entry::<Cell<T>>(&KEY)
            .map_err(|_| ChannelError::IncompatibleLayout(channel))?;
        Ok(Tx {
            entry,
            n: Counter::new(0),
            _writer: writer,
            svc,
        })
    }

    /// Write the next message.
    #[inline]
    pub fn send(&self, m: T) {
        let n = self.n.get() + 1;
        self.n.set(n);
        self.entry.update_with_copy(Cell { n, m });
    }

    /// The board's service.
    pub fn service(&self) -> &Board {
        &self.svc
    }
}

/// An opened board's reading end.
struct Opened<T: Versioned> {
    // Declared (so dropped) before the port and the service they belong to.
    entry: EntryHandle<ipc::Service, u64, Cell<T>>,
    /// The last value copied out: its generation tells whether the entry
    /// changed since.
    last: Option<BlackboardValue<Cell<T>>>,
    /// Count of the next message wanted.
    next: u64,
    _reader: Reader<ipc::Service, u64>,
    svc: Board,
}

/// The reading end: opens the board once the writer created it.
pub struct Rx<T: Versioned> {
    // RefCell: a receive takes `&self` on every link; only this thread
    // touches it (iceoryx2's ports stay on the thread that opened them).
    opened: RefCell<Option<Opened<T>>>,
    name: ServiceName,
    channel: &'static str,
}

impl<T: Versioned> Rx<T> {
    /// A reader of `channel`'s board of `run`, not yet open.
    pub fn new(run: &RunId, channel: &'static str) -> Result<Self, ChannelError> {
        Ok(Rx {
            opened: RefCell::new(None),
            name: name(run, channel)?,
            channel,
        })
    }

    /// Open the board if the writer created it; whether it is open.
    pub fn try_open(&self, node: &Node<ipc::Service>) -> Result<bool, ChannelError> {
        use iceoryx2::service::builder::blackboard::BlackboardOpenError as E;
        if self.opened.borrow().is_some() {
            return Ok(true);
        }
        let svc = match node
            .service_builder(&self.name)
            .blackboard_opener::<u64>()
            .max_readers(MAX_READERS)
            .max_nodes(MAX_NODES)
            .open()
        {
            Ok(b) => b,
            // The writer has not created it yet, or is still creating it.
            Err(E::DoesNotExist | E::ServiceInCorruptedState | E::HangsInCreation) => {
                return Ok(false)
            }
            Err(E::IncompatibleKeys) => return Err(ChannelError::IncompatibleLayout(self.channel)),
            Err(
                E::IncompatibleMessagingPattern
                | E::DoesNotSupportRequestedAmountOfReaders
                | E::DoesNotSupportRequestedAmountOfNodes
                | E::IncompatibleAttributes
                | E::VersionMismatch,
            ) => return Err(ChannelError::IncompatibleSettings(self.channel)),
            Err(_) => return Err(ChannelError::Open(self.channel)),
        };
        let reader = svc
            .reader_builder()
            .create()
            .map_err(|_| ChannelError::Port(self.channel))?;
        let entry = reader
            .entry::<Cell<T>>(&KEY)
            .map_err(|_| ChannelError::IncompatibleLayout(self.channel))?;
        *self.opened.borrow_mut() = Some(Opened {
            entry,
            last: None,
            next: 1,
            _reader: reader,
            svc,
        });
        Ok(true)
    }

    /// The newest message if one came since the last taken, with the count
    /// of those passed over; nothing while the board is not open.
    #[inline]
    pub fn try_recv(&self) -> Option<(T, u64)> {
        let mut o = self.opened.borrow_mut();
        let o = o.as_mut()?;
        if o.last.as_ref().is_some_and(|l| o.entry.is_up_to_date(l)) {
            return None;
        }
        let v = o.entry.get();
        let Cell { n, m } = *v;
        o.last = Some(v);
        if n < o.next {
            // The initial cell, or the one already taken.
            return None;
        }
        let passed = n - o.next;
        o.next = n + 1;
        Some((m, passed))
    }

    /// Calls `f` with the board's service once it is open.
    pub fn with_service<R>(&self, f: impl FnOnce(&Board) -> R) -> Option<R> {
        self.opened.borrow().as_ref().map(|o| f(&o.svc))
    }
}

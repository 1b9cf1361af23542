//! How a message travels: a ring of cells on an iceoryx2 blackboard, one
//! writer, readers that poll each cell's generation counter.
//!
//! A blackboard entry is a single-writer cell with two copies and a
//! generation counter: a write fills the copy not being read and bumps the
//! counter; a read copies the newest copy and retries when the counter moved
//! meanwhile, so a value is never torn. A channel is a ring of `slots` such
//! entries; message `n` (counted from 1 by the writer, carried in the cell)
//! goes to slot `(n - 1) % slots`:
//!
//! - one slot: latest-value semantics (the plant state): a reader takes the
//!   newest message and learns from `n` how many it passed over;
//! - many slots: a queue (the commands): a reader takes message `next` from
//!   its slot, so every message arrives, in order; a writer that laps a
//!   reader is seen (the slot holds a newer `n`) and reported, never
//!   silently dropped.
//!
//! Readers poll the expected slot's generation counter with a plain load
//! and copy a cell out only when it changed: a blackboard read ends with a
//! compare-exchange on the counter's cache line, and spinning on that would
//! take the line from the writer on every poll.

use std::fmt::Debug;

use iceoryx2::node::Node;
use iceoryx2::port::reader::{BlackboardValue, EntryHandle, Reader};
use iceoryx2::port::writer::{EntryHandleMut, Writer};
use iceoryx2::prelude::{ipc, ServiceName, ZeroCopySend};
use iceoryx2::service::port_factory::blackboard::PortFactory;

use super::msg::{ControlCommand, PlantState};
use super::ChannelError;

/// A channel's service.
pub type Board = PortFactory<ipc::Service, u64>;

/// Readers a board admits (the peer, plus tools that watch a run).
const MAX_READERS: usize = 4;
/// Nodes a board admits.
const MAX_NODES: usize = 8;

/// What one slot of a ring holds: the writer's message count and the message.
pub trait Cell: Copy + Debug + ZeroCopySend + 'static {
    /// The message carried.
    type Msg: Copy;
    /// Message `n` (from 1; 0 is the empty slot).
    fn wrap(n: u64, m: Self::Msg) -> Self;
    /// The message count.
    fn n(&self) -> u64;
    /// The message.
    fn msg(&self) -> Self::Msg;
}

/// One slot of the state channel: publication `n` of a [`PlantState`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("tauguard::StateCell")]
pub struct StateCell {
    /// The writer's message count, from 1 (0: nothing written yet).
    pub n: u64,
    /// The state.
    pub m: PlantState,
}

/// One slot of the command channel: command `n` of the run.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("tauguard::CommandCell")]
pub struct CommandCell {
    /// The writer's message count, from 1 (0: nothing written yet).
    pub n: u64,
    /// The command.
    pub m: ControlCommand,
}

impl Cell for StateCell {
    type Msg = PlantState;
    #[inline]
    fn wrap(n: u64, m: PlantState) -> Self {
        StateCell { n, m }
    }
    #[inline]
    fn n(&self) -> u64 {
        self.n
    }
    #[inline]
    fn msg(&self) -> PlantState {
        self.m
    }
}

impl Cell for CommandCell {
    type Msg = ControlCommand;
    #[inline]
    fn wrap(n: u64, m: ControlCommand) -> Self {
        CommandCell { n, m }
    }
    #[inline]
    fn n(&self) -> u64 {
        self.n
    }
    #[inline]
    fn msg(&self) -> ControlCommand {
        self.m
    }
}

/// Create the board `name` with `slots` empty cells (keys `0..slots`).
pub fn create<C: Cell + Default>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    slots: usize,
    channel: &'static str,
) -> Result<Board, ChannelError> {
    use iceoryx2::service::builder::blackboard::BlackboardCreateError as E;
    let mut b = node
        .service_builder(name)
        .blackboard_creator::<u64>()
        .max_readers(MAX_READERS)
        .max_nodes(MAX_NODES);
    for key in 0..slots as u64 {
        b = b.add::<C>(key, C::default());
    }
    b.create().map_err(|e| match e {
        E::AlreadyExists => ChannelError::Port(channel),
        _ => ChannelError::Open(channel),
    })
}

/// Open the board `name` the peer created; `Ok(None)` while it does not
/// exist yet or is still being created (a board that stays half-made, e.g.
/// of a creator that died, makes the caller's wait for its peer time out).
pub fn open(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    channel: &'static str,
) -> Result<Option<Board>, ChannelError> {
    use iceoryx2::service::builder::blackboard::BlackboardOpenError as E;
    match node
        .service_builder(name)
        .blackboard_opener::<u64>()
        .max_readers(MAX_READERS)
        .max_nodes(MAX_NODES)
        .open()
    {
        Ok(b) => Ok(Some(b)),
        // The peer is still creating it (its segments appear one by one).
        Err(E::DoesNotExist | E::ServiceInCorruptedState | E::HangsInCreation) => Ok(None),
        Err(E::IncompatibleKeys) => Err(ChannelError::IncompatibleLayout(channel)),
        Err(
            E::IncompatibleMessagingPattern
            | E::DoesNotSupportRequestedAmountOfReaders
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::IncompatibleAttributes
            | E::VersionMismatch,
        ) => Err(ChannelError::IncompatibleSettings(channel)),
        Err(_) => Err(ChannelError::Open(channel)),
    }
}

/// The writing end of a ring.
pub struct Tx<C: Cell> {
    // Declared (so dropped) before the port they belong to.
    slots: Vec<EntryHandleMut<ipc::Service, u64, C>>,
    n: u64,
    _writer: Writer<ipc::Service, u64>,
}

impl<C: Cell> Tx<C> {
    /// The writer of `board` with its `slots` cells.
    pub fn new(board: &Board, slots: usize, channel: &'static str) -> Result<Self, ChannelError> {
        let writer = board
            .writer_builder()
            .create()
            .map_err(|_| ChannelError::Port(channel))?;
        let slots = (0..slots as u64)
            .map(|k| writer.entry::<C>(&k))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| ChannelError::IncompatibleLayout(channel))?;
        Ok(Tx {
            slots,
            n: 0,
            _writer: writer,
        })
    }

    /// Write the next message.
    #[inline]
    pub fn send(&mut self, m: C::Msg) {
        self.n += 1;
        let i = ((self.n - 1) % self.slots.len() as u64) as usize;
        self.slots[i].update_with_copy(C::wrap(self.n, m));
    }

    /// Messages written.
    pub fn sent(&self) -> u64 {
        self.n
    }
}

/// The reading end of a ring.
pub struct Rx<C: Cell> {
    slots: Vec<EntryHandle<ipc::Service, u64, C>>,
    /// The last value read from each slot (its generation tells whether the
    /// slot changed since); none before the slot is first looked at.
    last: Vec<Option<BlackboardValue<C>>>,
    /// Count of the next message wanted.
    next: u64,
    channel: &'static str,
    _reader: Reader<ipc::Service, u64>,
}

impl<C: Cell> Rx<C> {
    /// A reader of `board`, expecting `slots` cells.
    pub fn new(board: &Board, slots: usize, channel: &'static str) -> Result<Self, ChannelError> {
        let reader = board
            .reader_builder()
            .create()
            .map_err(|_| ChannelError::Port(channel))?;
        let slots = (0..slots as u64)
            .map(|k| reader.entry::<C>(&k))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| ChannelError::IncompatibleLayout(channel))?;
        // Nothing is assumed of a slot before it is first read: the writer
        // may have written it while this reader was being set up (its port
        // counts as connected from `create` on).
        let last = slots.iter().map(|_| None).collect();
        Ok(Rx {
            slots,
            last,
            next: 1,
            channel,
            _reader: reader,
        })
    }

    /// The next message, if there is one; with one slot the newest, with
    /// the count of older ones passed over.
    #[inline]
    pub fn try_recv(&mut self) -> Result<Option<(C::Msg, u64)>, ChannelError> {
        let len = self.slots.len() as u64;
        let i = ((self.next - 1) % len) as usize;
        let e = &self.slots[i];
        if self.last[i].as_ref().is_some_and(|l| e.is_up_to_date(l)) {
            return Ok(None);
        }
        let v = e.get();
        let n = v.n();
        let m = v.msg();
        self.last[i] = Some(v);
        if len == 1 {
            // Latest value: any newer message will do.
            if n < self.next {
                return Ok(None);
            }
            let passed = n - self.next;
            self.next = n + 1;
            return Ok(Some((m, passed)));
        }
        if n == self.next {
            self.next += 1;
            Ok(Some((m, 0)))
        } else if n > self.next {
            Err(ChannelError::Overrun {
                channel: self.channel,
                lost_from: self.next,
                slots: len,
            })
        } else {
            // The slot still holds the previous lap's message.
            Ok(None)
        }
    }

    /// For a watcher that must not stop a run (the observer): the next
    /// message as [`Rx::try_recv`], and, when the writer lapped this reader,
    /// the message now in the expected slot instead, with the count of the
    /// messages skipped to reach it (lost to this reader, never to others:
    /// every reader keeps its own place).
    pub fn try_recv_skipping(&mut self) -> Result<Option<(C::Msg, u64)>, ChannelError> {
        match self.try_recv() {
            Err(ChannelError::Overrun { .. }) => {
                let i = ((self.next - 1) % self.slots.len() as u64) as usize;
                let v = self.slots[i].get();
                let (n, m) = (v.n(), v.msg());
                let skipped = n.saturating_sub(self.next);
                self.next = n + 1;
                self.last[i] = Some(v);
                Ok(Some((m, skipped)))
            }
            r => r,
        }
    }
}

//! The bridge's own envelope around every message it puts on the network:
//! the run id, the sending bridge's session, a per-channel sequence number
//! and the send time, then the message as its fixed-size bytes.
//!
//! The payload is the runtime's message exactly as `tauguard::transport::Wire`
//! writes it (the documented `#[repr(C)]` layout, little endian); the
//! envelope names its layout version and length, so a receiver refuses a
//! payload of another layout without knowing anything else of it.
//!
//! Layout (little endian):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `TGB1` |
//! | 4 | 1 | kind: 1 state, 2 command, 3 status |
//! | 5 | 1 | side of the sender: 1 plant, 2 controller |
//! | 6 | 2 | 0 |
//! | 8 | 4 | layout version of the payload |
//! | 12 | 4 | payload length |
//! | 16 | 16 | session: the sending bridge's Zenoh id |
//! | 32 | 8 | seq: per kind, from 0 |
//! | 40 | 8 | sent_ns: the sender's CLOCK_MONOTONIC at sending |
//! | 48 | 1 | run id length |
//! | 49 | 64 | run id, zero padded |
//! | 113 | n | payload |

use crate::Side;

/// The first four bytes of every envelope.
pub const MAGIC: [u8; 4] = *b"TGB1";
/// Bytes before the payload.
pub const HEADER: usize = 113;
/// The longest run id (as `tauguard::transport::RunId` allows).
pub const RUN_ID_MAX: usize = 64;

/// What an envelope carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// A `PlantState`.
    State,
    /// A `ControlCommand`.
    Command,
    /// A [`Status`] of the sending bridge (heartbeat, clock probe, ending).
    Status,
}

impl Kind {
    fn code(self) -> u8 {
        match self {
            Kind::State => 1,
            Kind::Command => 2,
            Kind::Status => 3,
        }
    }

    fn from_code(c: u8) -> Option<Kind> {
        match c {
            1 => Some(Kind::State),
            2 => Some(Kind::Command),
            3 => Some(Kind::Status),
            _ => None,
        }
    }
}

fn side_code(s: Side) -> u8 {
    match s {
        Side::Plant => 1,
        Side::Controller => 2,
    }
}

/// An envelope's header, as read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// What it carries.
    pub kind: Kind,
    /// Which side sent it.
    pub side: Side,
    /// Layout version of the payload.
    pub layout_version: u32,
    /// The sending bridge's session.
    pub session: [u8; 16],
    /// Sequence number within its kind.
    pub seq: u64,
    /// Sender's CLOCK_MONOTONIC at sending, ns.
    pub sent_ns: u64,
}

/// Why an envelope was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// Too short, wrong magic, unknown kind or side, or a payload length
    /// that does not match the bytes.
    #[error("malformed envelope")]
    Malformed,
    /// It carries another run id.
    #[error("envelope of another run id")]
    RunId,
}

/// Write an envelope of `kind` with `payload` into `out` (cleared first).
pub fn encode(
    out: &mut Vec<u8>,
    h: &Header,
    run_id: &str,
    payload: impl FnOnce(&mut [u8]),
    payload_len: usize,
) {
    out.clear();
    out.resize(HEADER + payload_len, 0);
    out[0..4].copy_from_slice(&MAGIC);
    out[4] = h.kind.code();
    out[5] = side_code(h.side);
    out[8..12].copy_from_slice(&h.layout_version.to_le_bytes());
    out[12..16].copy_from_slice(&(payload_len as u32).to_le_bytes());
    out[16..32].copy_from_slice(&h.session);
    out[32..40].copy_from_slice(&h.seq.to_le_bytes());
    out[40..48].copy_from_slice(&h.sent_ns.to_le_bytes());
    let id = run_id.as_bytes();
    let n = id.len().min(RUN_ID_MAX);
    out[48] = n as u8;
    out[49..49 + n].copy_from_slice(&id[..n]);
    payload(&mut out[HEADER..]);
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

fn u64_at(b: &[u8], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    u64::from_le_bytes(a)
}

/// Read an envelope: its header and payload, refused when malformed or of
/// another run than `run_id`.
pub fn decode<'a>(b: &'a [u8], run_id: &str) -> Result<(Header, &'a [u8]), Refused> {
    if b.len() < HEADER || b[0..4] != MAGIC {
        return Err(Refused::Malformed);
    }
    let kind = Kind::from_code(b[4]).ok_or(Refused::Malformed)?;
    let side = match b[5] {
        1 => Side::Plant,
        2 => Side::Controller,
        _ => return Err(Refused::Malformed),
    };
    let len = u32_at(b, 12) as usize;
    if b.len() != HEADER + len {
        return Err(Refused::Malformed);
    }
    let n = b[48] as usize;
    if n > RUN_ID_MAX || &b[49..49 + n] != run_id.as_bytes() {
        return Err(Refused::RunId);
    }
    let mut session = [0u8; 16];
    session.copy_from_slice(&b[16..32]);
    Ok((
        Header {
            kind,
            side,
            layout_version: u32_at(b, 8),
            session,
            seq: u64_at(b, 32),
            sent_ns: u64_at(b, 40),
        },
        &b[HEADER..],
    ))
}

/// How a bridge's run is going, as it tells its remote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// Still running.
    Running,
    /// The run ended cleanly here (its end passed through, the local
    /// process left).
    Done,
    /// The local process died or left mid-run.
    LocalLost,
    /// This bridge was interrupted (SIGINT/SIGTERM).
    Interrupted,
    /// This bridge gave up on the link.
    LinkLost,
    /// Anything else (protocol, transport): this bridge stopped.
    Failed,
}

impl Ending {
    fn code(self) -> u8 {
        match self {
            Ending::Running => 0,
            Ending::Done => 1,
            Ending::LocalLost => 2,
            Ending::Interrupted => 3,
            Ending::LinkLost => 4,
            Ending::Failed => 5,
        }
    }

    fn from_code(c: u8) -> Ending {
        match c {
            0 => Ending::Running,
            1 => Ending::Done,
            2 => Ending::LocalLost,
            3 => Ending::Interrupted,
            4 => Ending::LinkLost,
            _ => Ending::Failed,
        }
    }
}

/// A bridge's status, sent every heartbeat: what its local side is doing,
/// the message sizes it speaks, and the clock probe (the symmetric NTP
/// exchange: the last status it received, and when).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status {
    /// Its local process has both ports on the run's services.
    pub local_present: bool,
    /// It has opened its own ports to its local process.
    pub ports_open: bool,
    /// How its run is going.
    pub ending: Ending,
    /// `PlantState` size it speaks.
    pub state_size: u32,
    /// `ControlCommand` size it speaks.
    pub command_size: u32,
    /// `sent_ns` of the last status it received from its remote (0: none).
    pub origin_ns: u64,
    /// Its clock when that status arrived.
    pub receive_ns: u64,
    /// Commands it has put on the network.
    pub commands_sent: u64,
    /// States it has put on the network.
    pub states_sent: u64,
}

impl Status {
    /// Bytes of a status payload.
    pub const SIZE: usize = 64;

    /// Write into `out` (exactly [`Status::SIZE`] bytes).
    pub fn write(&self, out: &mut [u8]) {
        out[..Self::SIZE].fill(0);
        out[0] = self.local_present as u8;
        out[1] = self.ports_open as u8;
        out[2] = self.ending.code();
        out[4..8].copy_from_slice(&self.state_size.to_le_bytes());
        out[8..12].copy_from_slice(&self.command_size.to_le_bytes());
        out[16..24].copy_from_slice(&self.origin_ns.to_le_bytes());
        out[24..32].copy_from_slice(&self.receive_ns.to_le_bytes());
        out[32..40].copy_from_slice(&self.commands_sent.to_le_bytes());
        out[40..48].copy_from_slice(&self.states_sent.to_le_bytes());
    }

    /// Read from `b`; `None` for another length.
    pub fn read(b: &[u8]) -> Option<Status> {
        if b.len() != Self::SIZE {
            return None;
        }
        Some(Status {
            local_present: b[0] != 0,
            ports_open: b[1] != 0,
            ending: Ending::from_code(b[2]),
            state_size: u32_at(b, 4),
            command_size: u32_at(b, 8),
            origin_ns: u64_at(b, 16),
            receive_ns: u64_at(b, 24),
            commands_sent: u64_at(b, 32),
            states_sent: u64_at(b, 40),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(kind: Kind) -> Header {
        Header {
            kind,
            side: Side::Controller,
            layout_version: 1,
            session: [7; 16],
            seq: 0x0102_0304_0506_0708,
            sent_ns: 42,
        }
    }

    #[test]
    fn an_envelope_reads_back_and_names_its_run() {
        let mut b = Vec::new();
        let h = header(Kind::Command);
        encode(&mut b, &h, "rig-1", |p| p.copy_from_slice(&[9; 64]), 64);
        assert_eq!(b.len(), HEADER + 64);
        let (back, payload) = decode(&b, "rig-1").unwrap();
        assert_eq!(back, h);
        assert_eq!(payload, &[9; 64]);
        // Another run's reader refuses it, and so does one whose id is a
        // prefix of it.
        assert_eq!(decode(&b, "rig-2"), Err(Refused::RunId));
        assert_eq!(decode(&b, "rig-"), Err(Refused::RunId));
    }

    #[test]
    fn malformed_envelopes_are_refused() {
        let mut b = Vec::new();
        encode(&mut b, &header(Kind::State), "r", |_| {}, 72);
        assert!(decode(&b, "r").is_ok());
        assert_eq!(decode(&b[..b.len() - 1], "r"), Err(Refused::Malformed));
        let mut bad = b.clone();
        bad[0] = b'X';
        assert_eq!(decode(&bad, "r"), Err(Refused::Malformed));
        let mut bad = b.clone();
        bad[4] = 9;
        assert_eq!(decode(&bad, "r"), Err(Refused::Malformed));
        let mut bad = b;
        bad[5] = 0;
        assert_eq!(decode(&bad, "r"), Err(Refused::Malformed));
        assert_eq!(decode(&[0; 10], "r"), Err(Refused::Malformed));
    }

    #[test]
    fn a_status_reads_back() {
        let s = Status {
            local_present: true,
            ports_open: false,
            ending: Ending::LocalLost,
            state_size: 72,
            command_size: 64,
            origin_ns: 1,
            receive_ns: 2,
            commands_sent: 3,
            states_sent: 4,
        };
        let mut b = [0u8; Status::SIZE];
        s.write(&mut b);
        assert_eq!(Status::read(&b), Some(s));
        assert_eq!(Status::read(&b[1..]), None);
    }
}

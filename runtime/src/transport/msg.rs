//! The wire: every payload the plant and controller sides exchange, as
//! fixed-size `#[repr(C)]` plain data that iceoryx2 can hand over zero-copy.
//! A hardware driver written outside this repository must match these
//! layouts exactly (docs/HARDWARE.md).

use iceoryx2::prelude::ZeroCopySend;

/// Version of the message layouts below. Bump it on any change to them; a
/// peer with another version is refused (see [`super::ChannelError::LayoutVersion`]).
pub const LAYOUT_VERSION: u32 = 1;

/// `PlantState::flags`: the run is over; no further states follow.
pub const STATE_FINAL: u32 = 1;
/// `PlantState::flags`: the plant applies its safe command (watchdog).
pub const STATE_SAFE: u32 = 2;
/// `PlantState::flags` with [`STATE_FINAL`]: the run was interrupted.
pub const STATE_STOP: u32 = 4;

/// `ControlCommand::flags`: the controller stops; no further commands follow.
pub const CMD_FINAL: u32 = 1;
/// `ControlCommand::flags` with [`CMD_FINAL`]: the controller was
/// interrupted: the plant stops the run too.
pub const CMD_STOP: u32 = 2;

/// "No command yet" in [`PlantState::u_k`].
pub const NO_COMMAND: u64 = u64::MAX;

/// The plant's state, published by the plant side.
///
/// In lockstep mode the plant publishes one per sample (`seq = k`); in
/// realtime mode it publishes its latest state continuously (`seq` counts
/// publications) and the controller samples the newest.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tauguard::PlantState")]
pub struct PlantState {
    /// Must equal [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// [`STATE_FINAL`], [`STATE_SAFE`].
    pub flags: u32,
    /// Publication sequence number (lockstep: the sample index k).
    pub seq: u64,
    /// Plant step at which `x` was taken.
    pub step: u64,
    /// Plant time of `x`, seconds.
    pub t: f64,
    /// The state.
    pub x: f64,
    /// The command in effect when `x` was taken.
    pub u_applied: f64,
    /// Sample index of that command, or [`NO_COMMAND`].
    pub u_k: u64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub mono_ns: u64,
    /// Realtime: CLOCK_MONOTONIC of plant step 0, ns (simulated time
    /// `t` corresponds to `t0_ns + t * 1e9`); 0 in lockstep.
    pub t0_ns: u64,
}

/// A control command `u_k`, published by the controller side.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tauguard::ControlCommand")]
pub struct ControlCommand {
    /// Must equal [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// [`CMD_FINAL`].
    pub flags: u32,
    /// Sample index.
    pub k: u64,
    /// The command, to be held until `u_{k+1}` replaces it.
    pub u: f64,
    /// `seq` of the [`PlantState`] it was computed from.
    pub state_seq: u64,
    /// `step` of that state.
    pub state_step: u64,
    /// `x` of that state (the sample `x_k`).
    pub x_sampled: f64,
    /// CLOCK_MONOTONIC of the controller's wake-up for sample k, ns.
    pub wake_ns: u64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub publish_ns: u64,
}

impl PlantState {
    /// A state message of the current layout.
    pub fn new() -> Self {
        PlantState {
            layout_version: LAYOUT_VERSION,
            u_k: NO_COMMAND,
            ..Default::default()
        }
    }
}

impl ControlCommand {
    /// A command message of the current layout.
    pub fn new() -> Self {
        ControlCommand {
            layout_version: LAYOUT_VERSION,
            ..Default::default()
        }
    }

    /// Command `u` for sample `k`, computed from state `st` after a wake-up
    /// at `wake_ns`, published at `publish_ns`.
    pub fn answering(k: u64, u: f64, st: &PlantState, wake_ns: u64, publish_ns: u64) -> Self {
        ControlCommand {
            k,
            u,
            state_seq: st.seq,
            state_step: st.step,
            x_sampled: st.x,
            wake_ns,
            publish_ns,
            ..ControlCommand::new()
        }
    }
}

/// A message as the fixed-size little-endian bytes of its documented
/// layout (docs/HARDWARE.md): what a transport that is not shared memory
/// (`tauguard-bridge` over the network) carries. Written here, next to the
/// layout, so a layout change changes these with it and nothing else.
pub trait Wire: Sized + Copy {
    /// The size in bytes (`size_of::<Self>()`).
    const SIZE: usize;
    /// Write the message into `out` (exactly [`Wire::SIZE`] bytes).
    fn write_bytes(&self, out: &mut [u8]);
    /// Read a message from `b` (exactly [`Wire::SIZE`] bytes); `None` for
    /// another length. The layout version is read, not checked.
    fn read_bytes(b: &[u8]) -> Option<Self>;
}

/// The words of a message after its two `u32` header fields.
fn write_words(out: &mut [u8], head: [u32; 2], words: &[u64]) {
    out[0..4].copy_from_slice(&head[0].to_le_bytes());
    out[4..8].copy_from_slice(&head[1].to_le_bytes());
    for (c, w) in out[8..].chunks_exact_mut(8).zip(words) {
        c.copy_from_slice(&w.to_le_bytes());
    }
}

fn read_words<const N: usize>(b: &[u8]) -> ([u32; 2], [u64; N]) {
    let u32_at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    let mut words = [0u64; N];
    for (w, c) in words.iter_mut().zip(b[8..].chunks_exact(8)) {
        let mut a = [0u8; 8];
        a.copy_from_slice(c);
        *w = u64::from_le_bytes(a);
    }
    ([u32_at(0), u32_at(4)], words)
}

impl Wire for PlantState {
    const SIZE: usize = core::mem::size_of::<PlantState>();
    fn write_bytes(&self, out: &mut [u8]) {
        let words = [
            self.seq,
            self.step,
            self.t.to_bits(),
            self.x.to_bits(),
            self.u_applied.to_bits(),
            self.u_k,
            self.mono_ns,
            self.t0_ns,
        ];
        write_words(
            &mut out[..Self::SIZE],
            [self.layout_version, self.flags],
            &words,
        );
    }
    fn read_bytes(b: &[u8]) -> Option<Self> {
        if b.len() != Self::SIZE {
            return None;
        }
        let ([layout_version, flags], w) = read_words::<8>(b);
        Some(PlantState {
            layout_version,
            flags,
            seq: w[0],
            step: w[1],
            t: f64::from_bits(w[2]),
            x: f64::from_bits(w[3]),
            u_applied: f64::from_bits(w[4]),
            u_k: w[5],
            mono_ns: w[6],
            t0_ns: w[7],
        })
    }
}

impl Wire for ControlCommand {
    const SIZE: usize = core::mem::size_of::<ControlCommand>();
    fn write_bytes(&self, out: &mut [u8]) {
        let words = [
            self.k,
            self.u.to_bits(),
            self.state_seq,
            self.state_step,
            self.x_sampled.to_bits(),
            self.wake_ns,
            self.publish_ns,
        ];
        write_words(
            &mut out[..Self::SIZE],
            [self.layout_version, self.flags],
            &words,
        );
    }
    fn read_bytes(b: &[u8]) -> Option<Self> {
        if b.len() != Self::SIZE {
            return None;
        }
        let ([layout_version, flags], w) = read_words::<7>(b);
        Some(ControlCommand {
            layout_version,
            flags,
            k: w[0],
            u: f64::from_bits(w[1]),
            state_seq: w[2],
            state_step: w[3],
            x_sampled: f64::from_bits(w[4]),
            wake_ns: w[5],
            publish_ns: w[6],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{offset_of, size_of};

    /// docs/HARDWARE.md documents these offsets for drivers written outside
    /// this repository: a change here must change the layout version.
    #[test]
    fn the_wire_layout_is_the_documented_one() {
        assert_eq!(LAYOUT_VERSION, 1);
        assert_eq!(size_of::<PlantState>(), 72);
        assert_eq!(
            [
                offset_of!(PlantState, flags),
                offset_of!(PlantState, seq),
                offset_of!(PlantState, step),
                offset_of!(PlantState, t),
                offset_of!(PlantState, x),
                offset_of!(PlantState, u_applied),
                offset_of!(PlantState, u_k),
                offset_of!(PlantState, mono_ns),
                offset_of!(PlantState, t0_ns),
            ],
            [4, 8, 16, 24, 32, 40, 48, 56, 64]
        );
        assert_eq!(size_of::<ControlCommand>(), 64);
        assert_eq!(
            [
                offset_of!(ControlCommand, flags),
                offset_of!(ControlCommand, k),
                offset_of!(ControlCommand, u),
                offset_of!(ControlCommand, state_seq),
                offset_of!(ControlCommand, state_step),
                offset_of!(ControlCommand, x_sampled),
                offset_of!(ControlCommand, wake_ns),
                offset_of!(ControlCommand, publish_ns),
            ],
            [4, 8, 16, 24, 32, 40, 48, 56]
        );
    }

    /// The byte form puts every field at its documented offset, little
    /// endian, and reads back to the same bits (NaN payloads too).
    #[test]
    fn the_byte_form_is_the_documented_layout() {
        let s = PlantState {
            flags: STATE_SAFE,
            seq: 0x0102_0304_0506_0708,
            step: 9,
            t: -0.0,
            x: f64::from_bits(0x7ff8_0000_dead_beef),
            u_applied: 1.5,
            u_k: NO_COMMAND,
            mono_ns: 11,
            t0_ns: 12,
            ..PlantState::new()
        };
        let mut b = [0u8; PlantState::SIZE];
        s.write_bytes(&mut b);
        assert_eq!(b[..4], LAYOUT_VERSION.to_le_bytes());
        assert_eq!(b[offset_of!(PlantState, seq)], 0x08);
        assert_eq!(b[offset_of!(PlantState, step)], 9);
        assert_eq!(b[offset_of!(PlantState, t0_ns)], 12);
        let back = PlantState::read_bytes(&b).unwrap();
        assert_eq!(back.x.to_bits(), s.x.to_bits());
        assert_eq!(back.t.to_bits(), s.t.to_bits());
        assert_eq!((back.seq, back.u_k, back.t0_ns), (s.seq, s.u_k, s.t0_ns));
        assert!(PlantState::read_bytes(&b[1..]).is_none());

        let c = ControlCommand {
            k: 7,
            u: -2.25,
            state_step: 99,
            publish_ns: 5,
            ..ControlCommand::new()
        };
        let mut b = [0u8; ControlCommand::SIZE];
        c.write_bytes(&mut b);
        assert_eq!(b[offset_of!(ControlCommand, k)], 7);
        assert_eq!(b[offset_of!(ControlCommand, state_step)], 99);
        assert_eq!(b[offset_of!(ControlCommand, publish_ns)], 5);
        assert_eq!(ControlCommand::read_bytes(&b), Some(c));
    }
}

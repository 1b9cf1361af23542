//! The wire: every payload the plant and controller sides exchange, as
//! fixed-size `#[repr(C)]` plain data that iceoryx2 can hand over zero-copy.
//! A hardware driver written outside this repository must match these
//! layouts exactly (docs/HARDWARE.md).

use iceoryx2::prelude::ZeroCopySend;

/// Version of the message layouts below. Bump it on any change to them; a
/// peer with another version is refused (see [`super::ChannelError::LayoutVersion`]).
/// 1: scalar state; 2: the state vector, the sliding variable, the effect
/// step of the command in force, the extremes and set exits since the
/// previous publication, the run tag on commands.
pub const LAYOUT_VERSION: u32 = 2;

pub use tauguard_core::state::MAX_DIM;

/// `PlantState::flags`: the run is over; no further states follow.
pub const STATE_FINAL: u32 = 1;
/// `PlantState::flags`: the plant applies its safe command (watchdog).
pub const STATE_SAFE: u32 = 2;
/// `PlantState::flags` with [`STATE_FINAL`]: the run was interrupted.
pub const STATE_STOP: u32 = 4;
/// `PlantState::flags`: a latched sample of deadline actuation (`seq` is
/// the sample index `k`, `step` is `k tau/h`).
pub const STATE_SAMPLE: u32 = 8;
/// `PlantState::flags`: a rehearsal, published by the realtime plant in
/// the last milliseconds before step 0 (the t0 message again) to keep its
/// publish path warm; a controller takes nothing from it.
pub const STATE_WARMUP: u32 = 16;

/// `ControlCommand::flags`: the controller stops; no further commands follow.
pub const CMD_FINAL: u32 = 1;
/// `ControlCommand::flags` with [`CMD_FINAL`]: the controller was
/// interrupted: the plant stops the run too.
pub const CMD_STOP: u32 = 2;
/// `ControlCommand::flags`: a warm-up, sent by the realtime controller
/// before step 0 with no sample, no value (`u` NaN) and run tag 0: once
/// after connecting, then every 100 us in the last 2 ms before step 0.
/// iceoryx2 maps a publisher's data segment into a subscriber at the first
/// sample it receives from it, which took ~0.5 ms here and stalled the
/// plant right after step 0; the first warm-up makes that happen before
/// the clock starts, the later ones keep the publish path warm. A plant
/// takes nothing from it (one that does not know the flag drops it as
/// foreign: the tag is not the run's).
pub const CMD_WARMUP: u32 = 4;
/// `ControlCommand::flags` with [`CMD_WARMUP`]: a heartbeat, sent by the
/// realtime controller every 100 ms after its last tick while it waits
/// for the plant's end of run (a plant behind real time, starved, takes
/// longer than the run's wall time): the controller is alive, and waiting,
/// not silent. No sample, `u` NaN, run tag 0, like a warm-up: a plant that
/// does not know the flag takes it for one.
pub const CMD_ALIVE: u32 = 8;

/// "No command yet" in [`PlantState::u_k`] and [`PlantState::u_effect_step`];
/// "no exit" in [`PlantState::first_exit`].
pub const NO_COMMAND: u64 = u64::MAX;

/// The plant's state, published by the plant side.
///
/// In lockstep mode the plant publishes one per sample (`seq = k`); in
/// realtime mode it publishes its latest state continuously (`seq` counts
/// publications) and the controller samples the newest.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tauguard::PlantState")]
pub struct PlantState {
    /// Must equal [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// [`STATE_FINAL`], [`STATE_SAFE`], [`STATE_STOP`], [`STATE_SAMPLE`].
    pub flags: u32,
    /// Publication sequence number (lockstep: the sample index k).
    pub seq: u64,
    /// Plant step at which `x` was taken.
    pub step: u64,
    /// Plant time of `x`, seconds.
    pub t: f64,
    /// The sliding variable `sigma = s(x)` (the state of a scalar plant).
    pub sigma: f64,
    /// The command in effect when `x` was taken.
    pub u_applied: f64,
    /// Sample index of that command, or [`NO_COMMAND`].
    pub u_k: u64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub mono_ns: u64,
    /// Realtime: CLOCK_MONOTONIC of plant step 0, ns (simulated time
    /// `t` corresponds to `t0_ns + t * 1e9`); 0 in lockstep.
    pub t0_ns: u64,
    /// The step the command in force took effect, or [`NO_COMMAND`].
    pub u_effect_step: u64,
    /// The smallest `sigma` over the steps since the previous publication.
    pub sigma_min: f64,
    /// The largest `sigma` over the steps since the previous publication.
    pub sigma_max: f64,
    /// The first step since the previous publication at which each set was
    /// left (barrier, Div 3 u Div 4, Div 4), or [`NO_COMMAND`].
    pub first_exit: [u64; 3],
    /// Dimension of `x`, `1..=MAX_DIM`.
    pub dim: u32,
    /// Padding (0).
    pub reserved: u32,
    /// The full state, its first `dim` components.
    pub x: [f64; MAX_DIM],
}

impl Default for PlantState {
    fn default() -> Self {
        PlantState {
            layout_version: 0,
            flags: 0,
            seq: 0,
            step: 0,
            t: 0.0,
            sigma: 0.0,
            u_applied: 0.0,
            u_k: 0,
            mono_ns: 0,
            t0_ns: 0,
            u_effect_step: 0,
            sigma_min: 0.0,
            sigma_max: 0.0,
            first_exit: [0; 3],
            dim: 0,
            reserved: 0,
            x: [0.0; MAX_DIM],
        }
    }
}

/// A control command `u_k`, published by the controller side.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tauguard::ControlCommand")]
pub struct ControlCommand {
    /// Must equal [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// [`CMD_FINAL`], [`CMD_STOP`].
    pub flags: u32,
    /// Sample index.
    pub k: u64,
    /// The command, to be held until `u_{k+1}` replaces it.
    pub u: f64,
    /// `seq` of the [`PlantState`] it was computed from.
    pub state_seq: u64,
    /// `step` of that state: the echo that lets the plant measure the
    /// command's delay and age on its own clock.
    pub state_step: u64,
    /// `sigma` of that state (the sampled sliding variable).
    pub sigma_sampled: f64,
    /// CLOCK_MONOTONIC of the controller's wake-up for sample k, ns.
    pub wake_ns: u64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub publish_ns: u64,
    /// The run's tag ([`run_tag`] of the run id): a command of another run
    /// is refused.
    pub run_tag: u64,
}

/// `IntervalReport::flags`: the run ended while the command was in force
/// (`end_step` is the end of the run).
pub const FEED_CUT: u32 = 1;
/// `IntervalReport::flags`: the watchdog's safe command took over during the
/// interval.
pub const FEED_SAFE: u32 = 2;

/// What the monitor needs of one command's interval, published by the plant
/// side on the run's feed service (`tauguard/<ID>/feed`) when the next
/// command takes effect (or the run ends): the plant's own account of when
/// the command acted and what the sliding variable did meanwhile, so that
/// tauguard's observer judges any plant, whoever wrote it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tauguard::IntervalReport")]
pub struct IntervalReport {
    /// Must equal [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// [`FEED_CUT`], [`FEED_SAFE`].
    pub flags: u32,
    /// The command's sample index; [`NO_COMMAND`] for the safe command in
    /// force from tick 0 until the first command.
    pub k: u64,
    /// The tick of the state it was computed from (its `state_step` echo).
    pub sample_step: u64,
    /// The tick it took effect.
    pub effect_step: u64,
    /// The tick the next command took effect (or the run ended).
    pub end_step: u64,
    /// The sampled sliding variable it was computed from.
    pub sigma_sampled: f64,
    /// The smallest sliding variable over the ticks `(effect, end]`.
    pub sigma_min: f64,
    /// The largest.
    pub sigma_max: f64,
    /// The first tick in `(effect, end]` at which the barrier, Div 3 u Div 4
    /// and Div 4 were left, [`NO_COMMAND`] none.
    pub first_exit: [u64; 3],
    /// The sliding variable at each of those first exits (0 none).
    pub exit_sigma: [f64; 3],
    /// How many excursions of each of those sets started in `(effect, end]`
    /// (a step outside after a step inside, once the set was entered by a
    /// sample, as docs/HARDWARE.md defines it).
    pub exits: [u32; 3],
    /// Ticks in `(effect, end]` whose sliding variable was NaN or infinite.
    pub non_finite: u32,
    /// The command.
    pub u: f64,
    /// The run's tag ([`run_tag`]).
    pub run_tag: u64,
    /// The sliding variable at `end_step`.
    pub sigma_end: f64,
}

/// The tag of a run id carried by every command (FNV-1a, 64 bit).
pub fn run_tag(run_id: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in run_id.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

impl PlantState {
    /// A state message of the current layout (a scalar state of 0, no
    /// command, no exit).
    pub fn new() -> Self {
        PlantState {
            layout_version: LAYOUT_VERSION,
            u_k: NO_COMMAND,
            u_effect_step: NO_COMMAND,
            first_exit: [NO_COMMAND; 3],
            dim: 1,
            ..Default::default()
        }
    }

    /// Set the state: its vector and its sliding variable; the extremes
    /// cover just this state until [`PlantState::since`] widens them.
    pub fn set_state(&mut self, sigma: f64, x: &tauguard_core::state::StateVec) {
        self.sigma = sigma;
        self.sigma_min = sigma;
        self.sigma_max = sigma;
        self.dim = x.dim() as u32;
        self.x = x.raw();
    }

    /// The state vector (`None` for a `dim` out of range).
    pub fn state(&self) -> Option<tauguard_core::state::StateVec> {
        tauguard_core::state::StateVec::from_raw(self.dim as usize, self.x)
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
    /// at `wake_ns`, published at `publish_ns`, for the run of `run_tag`.
    pub fn answering(
        k: u64,
        u: f64,
        st: &PlantState,
        wake_ns: u64,
        publish_ns: u64,
        run_tag: u64,
    ) -> Self {
        ControlCommand {
            k,
            u,
            state_seq: st.seq,
            state_step: st.step,
            sigma_sampled: st.sigma,
            wake_ns,
            publish_ns,
            run_tag,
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

/// Writes fields one after the other, little endian: the layouts have no
/// padding (the tests check the offsets), so field order is byte order.
struct Put<'a>(&'a mut [u8], usize);

impl Put<'_> {
    fn u32(&mut self, v: u32) {
        self.0[self.1..self.1 + 4].copy_from_slice(&v.to_le_bytes());
        self.1 += 4;
    }
    fn u64(&mut self, v: u64) {
        self.0[self.1..self.1 + 8].copy_from_slice(&v.to_le_bytes());
        self.1 += 8;
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
}

/// Reads fields in the order [`Put`] wrote them.
struct Get<'a>(&'a [u8], usize);

impl Get<'_> {
    fn u32(&mut self) -> u32 {
        let mut a = [0u8; 4];
        a.copy_from_slice(&self.0[self.1..self.1 + 4]);
        self.1 += 4;
        u32::from_le_bytes(a)
    }
    fn u64(&mut self) -> u64 {
        let mut a = [0u8; 8];
        a.copy_from_slice(&self.0[self.1..self.1 + 8]);
        self.1 += 8;
        u64::from_le_bytes(a)
    }
    fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
}

impl Wire for PlantState {
    const SIZE: usize = core::mem::size_of::<PlantState>();
    fn write_bytes(&self, out: &mut [u8]) {
        let mut p = Put(&mut out[..Self::SIZE], 0);
        p.u32(self.layout_version);
        p.u32(self.flags);
        p.u64(self.seq);
        p.u64(self.step);
        p.f64(self.t);
        p.f64(self.sigma);
        p.f64(self.u_applied);
        p.u64(self.u_k);
        p.u64(self.mono_ns);
        p.u64(self.t0_ns);
        p.u64(self.u_effect_step);
        p.f64(self.sigma_min);
        p.f64(self.sigma_max);
        for e in self.first_exit {
            p.u64(e);
        }
        p.u32(self.dim);
        p.u32(self.reserved);
        for v in self.x {
            p.f64(v);
        }
        debug_assert_eq!(p.1, Self::SIZE);
    }
    fn read_bytes(b: &[u8]) -> Option<Self> {
        if b.len() != Self::SIZE {
            return None;
        }
        let mut g = Get(b, 0);
        Some(PlantState {
            layout_version: g.u32(),
            flags: g.u32(),
            seq: g.u64(),
            step: g.u64(),
            t: g.f64(),
            sigma: g.f64(),
            u_applied: g.f64(),
            u_k: g.u64(),
            mono_ns: g.u64(),
            t0_ns: g.u64(),
            u_effect_step: g.u64(),
            sigma_min: g.f64(),
            sigma_max: g.f64(),
            first_exit: [g.u64(), g.u64(), g.u64()],
            dim: g.u32(),
            reserved: g.u32(),
            x: core::array::from_fn(|_| g.f64()),
        })
    }
}

impl Wire for ControlCommand {
    const SIZE: usize = core::mem::size_of::<ControlCommand>();
    fn write_bytes(&self, out: &mut [u8]) {
        let mut p = Put(&mut out[..Self::SIZE], 0);
        p.u32(self.layout_version);
        p.u32(self.flags);
        p.u64(self.k);
        p.f64(self.u);
        p.u64(self.state_seq);
        p.u64(self.state_step);
        p.f64(self.sigma_sampled);
        p.u64(self.wake_ns);
        p.u64(self.publish_ns);
        p.u64(self.run_tag);
        debug_assert_eq!(p.1, Self::SIZE);
    }
    fn read_bytes(b: &[u8]) -> Option<Self> {
        if b.len() != Self::SIZE {
            return None;
        }
        let mut g = Get(b, 0);
        Some(ControlCommand {
            layout_version: g.u32(),
            flags: g.u32(),
            k: g.u64(),
            u: g.f64(),
            state_seq: g.u64(),
            state_step: g.u64(),
            sigma_sampled: g.f64(),
            wake_ns: g.u64(),
            publish_ns: g.u64(),
            run_tag: g.u64(),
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
        assert_eq!(LAYOUT_VERSION, 2);
        assert_eq!(size_of::<PlantState>(), 192);
        assert_eq!(
            [
                offset_of!(PlantState, flags),
                offset_of!(PlantState, seq),
                offset_of!(PlantState, step),
                offset_of!(PlantState, t),
                offset_of!(PlantState, sigma),
                offset_of!(PlantState, u_applied),
                offset_of!(PlantState, u_k),
                offset_of!(PlantState, mono_ns),
                offset_of!(PlantState, t0_ns),
                offset_of!(PlantState, u_effect_step),
                offset_of!(PlantState, sigma_min),
                offset_of!(PlantState, sigma_max),
                offset_of!(PlantState, first_exit),
                offset_of!(PlantState, dim),
                offset_of!(PlantState, reserved),
                offset_of!(PlantState, x),
            ],
            [4, 8, 16, 24, 32, 40, 48, 56, 64, 72, 80, 88, 96, 120, 124, 128]
        );
        assert_eq!(size_of::<ControlCommand>(), 72);
        assert_eq!(
            [
                offset_of!(ControlCommand, flags),
                offset_of!(ControlCommand, k),
                offset_of!(ControlCommand, u),
                offset_of!(ControlCommand, state_seq),
                offset_of!(ControlCommand, state_step),
                offset_of!(ControlCommand, sigma_sampled),
                offset_of!(ControlCommand, wake_ns),
                offset_of!(ControlCommand, publish_ns),
                offset_of!(ControlCommand, run_tag),
            ],
            [4, 8, 16, 24, 32, 40, 48, 56, 64]
        );
        assert_eq!(size_of::<IntervalReport>(), 152);
        assert_eq!(
            [
                offset_of!(IntervalReport, flags),
                offset_of!(IntervalReport, k),
                offset_of!(IntervalReport, sample_step),
                offset_of!(IntervalReport, effect_step),
                offset_of!(IntervalReport, end_step),
                offset_of!(IntervalReport, sigma_sampled),
                offset_of!(IntervalReport, sigma_min),
                offset_of!(IntervalReport, sigma_max),
                offset_of!(IntervalReport, first_exit),
                offset_of!(IntervalReport, exit_sigma),
                offset_of!(IntervalReport, exits),
                offset_of!(IntervalReport, non_finite),
                offset_of!(IntervalReport, u),
                offset_of!(IntervalReport, run_tag),
                offset_of!(IntervalReport, sigma_end),
            ],
            [4, 8, 16, 24, 32, 40, 48, 56, 64, 88, 112, 124, 128, 136, 144]
        );
        assert_ne!(run_tag("a"), run_tag("b"));
        assert_eq!(run_tag("tauguard"), run_tag("tauguard"));
    }

    /// The byte form puts every field at its documented offset, little
    /// endian, and reads back to the same bits (NaN payloads too).
    #[test]
    fn the_byte_form_is_the_documented_layout() {
        let mut s = PlantState {
            flags: STATE_SAFE,
            seq: 0x0102_0304_0506_0708,
            step: 9,
            t: -0.0,
            sigma: f64::from_bits(0x7ff8_0000_dead_beef),
            u_applied: 1.5,
            u_k: NO_COMMAND,
            mono_ns: 11,
            t0_ns: 12,
            u_effect_step: 13,
            sigma_min: -4.0,
            sigma_max: 4.0,
            first_exit: [14, NO_COMMAND, 15],
            dim: 3,
            reserved: 0,
            ..PlantState::new()
        };
        s.x[..3].copy_from_slice(&[1.0, -2.0, 3.0]);
        s.x[7] = 8.0;
        let mut b = [0u8; PlantState::SIZE];
        s.write_bytes(&mut b);
        let at = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        assert_eq!(b[..4], LAYOUT_VERSION.to_le_bytes());
        assert_eq!(at(offset_of!(PlantState, seq)), s.seq);
        assert_eq!(at(offset_of!(PlantState, step)), 9);
        assert_eq!(at(offset_of!(PlantState, sigma)), s.sigma.to_bits());
        assert_eq!(at(offset_of!(PlantState, t0_ns)), 12);
        assert_eq!(at(offset_of!(PlantState, u_effect_step)), 13);
        assert_eq!(at(offset_of!(PlantState, first_exit) + 16), 15);
        assert_eq!(b[offset_of!(PlantState, dim)], 3);
        assert_eq!(at(offset_of!(PlantState, x) + 8), (-2.0f64).to_bits());
        assert_eq!(at(offset_of!(PlantState, x) + 56), 8.0f64.to_bits());
        let back = PlantState::read_bytes(&b).unwrap();
        assert_eq!(back.sigma.to_bits(), s.sigma.to_bits());
        assert_eq!(back.t.to_bits(), s.t.to_bits());
        assert_eq!(
            (
                back.seq,
                back.u_k,
                back.t0_ns,
                back.first_exit,
                back.dim,
                back.x
            ),
            (s.seq, s.u_k, s.t0_ns, s.first_exit, s.dim, s.x)
        );
        assert!(PlantState::read_bytes(&b[1..]).is_none());

        let c = ControlCommand {
            k: 7,
            u: -2.25,
            state_step: 99,
            sigma_sampled: 0.5,
            publish_ns: 5,
            run_tag: run_tag("r"),
            ..ControlCommand::new()
        };
        let mut b = [0u8; ControlCommand::SIZE];
        c.write_bytes(&mut b);
        let at = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        assert_eq!(at(offset_of!(ControlCommand, k)), 7);
        assert_eq!(at(offset_of!(ControlCommand, state_step)), 99);
        assert_eq!(
            at(offset_of!(ControlCommand, sigma_sampled)),
            0.5f64.to_bits()
        );
        assert_eq!(at(offset_of!(ControlCommand, publish_ns)), 5);
        assert_eq!(at(offset_of!(ControlCommand, run_tag)), run_tag("r"));
        assert_eq!(ControlCommand::read_bytes(&b), Some(c));
    }
}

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
}

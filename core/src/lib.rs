//! tauguard's core: the mathematics of the sampled-data loop, with no
//! operating system under it (`#![no_std]`, no allocation, no clock, no I/O).
//!
//! It holds what a user deploys on a microcontroller, so the law tested in
//! the loop is the law that ships: the paper's theory ([`theory`]), the
//! control laws ([`control`]), plant models and their integrators and the
//! plant-side traits ([`plant`]), the per-step invariance watch
//! ([`invariance`]) and the seeded fault plans ([`faults`]). The std runtime
//! (`tauguard`) builds processes, transport and records on top of it.

#![cfg_attr(not(test), no_std)]

pub mod control;
pub mod faults;
pub mod invariance;
pub mod math;
pub mod monitor;
pub mod observe;
pub mod plant;
pub mod state;
pub mod theory;

/// Plant time: steps of `h` since the run's step 0 (the plant's own clock,
/// which every module that counts steps shares).
pub type Tick = u64;

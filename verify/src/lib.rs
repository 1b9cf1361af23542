//! tauguard-verify: for the sampled BFASMC loop `xdot = g (delta + u)`, the
//! timing for which each set (Div 4, Div 3 u Div 4, the barrier) is kept by
//! **every** plant Assumption 3 admits (`g in [g1, g2]`, `|delta| <= dbar`,
//! measurable in time and state), with and without input delay.
//!
//! - Zero delay, every `x_0` in Div 3 u Div 4: [`period_limit`] gives the
//!   exact largest period in closed form ([`zero_delay`]).
//! - With delay `D <= T`: [`verify_box`] decides a contract box of periods
//!   and delays (verified, not verified with a [`Witness`], or undecided
//!   within the gap), [`delay_limit`] brackets the largest delay for a
//!   period, [`region`] gives the boundary `D_max(T)` on a grid of periods.
//!   They use interval arithmetic over a partition of the reachable pairs
//!   `(x_{k-1}, x_k)` and, at the Div 4 corner, a cone argument ([`pairs`]).
//! - [`tau_star_check`]: is the paper's `tau*` sufficient for Div 4.
//! - [`mod@adversary`]: the admissible `(g, delta)` that realise the extremes,
//!   and the policies choosing them, for a falsifying plant model;
//!   [`device::AdversarialPlant`] is that model as a plant device, for the
//!   real plant loop.
//!
//! Everything is rigorous in the sense of outward-rounded interval
//! arithmetic ([`interval`]); each limit carries its bracket.

#![forbid(unsafe_code)]

pub mod adversary;
pub mod delay;
pub mod device;
mod exact;
pub mod interval;
pub mod limit;
pub mod pairs;
pub mod problem;
pub mod witness;
pub mod zero_delay;

pub use adversary::{adversary, decide, realise, Policy, Push, Realisation};
pub use delay::{
    delay_limit, delay_limits, region, verify_box, BoxReport, Region, RegionPoint, Verdict,
};
pub use device::{AdversarialPlant, LoopTiming, Seen};
pub use limit::{AtLimit, Limit, Method};
pub use pairs::Resolution;
pub use problem::{Initial, Problem, ProblemError, Set, TimingBox, TimingError, VerifyError};
pub use tauguard_core::control::LawConfig as Law;
pub use witness::{Trajectory, Witness};
pub use zero_delay::{
    period_limit, period_limit_at, period_limits, tau_star_check, Sufficiency, TauStarCheck,
};

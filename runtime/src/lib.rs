//! tauguard: a hardware-in-the-loop runtime for sampled-data controllers,
//! built around the sampling bound `tau < tau* = eps/(g2 c1 + 1)^2` of
//! barrier-function adaptive sliding-mode control under zero-order hold.
//!
//! Layers, depending downward only: [`theory`] and [`control`] are pure
//! maths; [`plant`] models and integrates the plant; [`scenario`] reads and
//! validates scenario files; [`invariance`] and [`engine`] run and watch the
//! loop; [`record`] writes a run folder.

pub mod control;
pub mod engine;
pub mod invariance;
pub mod plant;
pub mod record;
pub mod scenario;
pub mod theory;

pub use scenario::Scenario;

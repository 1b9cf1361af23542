//! The plant side: models of `xdot = g(t)(delta(t) + u)` and the simulated
//! plant that integrates them.

pub mod model;
pub mod sim;

pub use model::{DisturbanceModel, Forcing, GainModel};
pub use sim::{Integrator, PlantModel, SimPlant};

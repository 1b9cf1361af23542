//! The plant side: models of `xdot = g(t)(delta(t) + u)`, the simulated
//! plant that integrates them, and the traits a plant (simulated or real
//! hardware) offers to tauguard's loops.

pub mod io;
pub mod model;
pub mod sim;

pub use io::{Actuator, Measurement, PlantError, PlantErrorKind, Sensor, SimDevice, Tick};
pub use model::{DisturbanceModel, Forcing, GainModel};
pub use sim::{Integrator, PlantModel, SimPlant};

//! The plant side: models of `xdot = g(t)(delta(t) + u)`, the simulated
//! plant that integrates them, and the traits a plant (simulated or real
//! hardware) offers to tauguard's loops.

pub mod device;
pub mod dynamics;
pub mod io;
pub mod kernel;
pub mod model;
pub mod sim;

pub use crate::state::StateVec;
pub use device::SimDevice;
pub use dynamics::{ModelDevice, PlantModel};
pub use io::{Actuator, Device, Measurement, PlantError, PlantErrorKind, Sensor, Tick};
pub use model::{DisturbanceModel, Forcing, ForcingTables, GainModel};
pub use sim::{Integrator, PaperModel, SimPlant};

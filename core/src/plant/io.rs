//! The plant side as a contract: small capability traits a plant must offer
//! to be driven by tauguard's loops, whether it is the simulated plant or a
//! driver for real hardware (the embedded-hal pattern: one trait per
//! capability, the simulator as one implementation).
//!
//! # For driver authors
//! Implement [`Sensor`] and [`Actuator`] for your device and hand it to
//! [`crate::hil::realtime_plant::run`] (or the lockstep loop
//! [`crate::hil::lockstep_device::run`]); they publish the state, apply the
//! commands, run the watchdog and record everything the monitor needs. Time
//! is counted in [`Tick`]s: plant steps of the scenario's `h` since the
//! run's step 0. A driver outside this repository that speaks only the wire
//! protocol is described in docs/HARDWARE.md.
//!
//! # For model authors
//! A new simulated model goes into [`super::model`]; [`SimDevice`] makes any
//! [`SimPlant`] a device.

use super::SimPlant;

/// Plant time: steps of `h` since step 0.
pub type Tick = u64;

/// A state reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The tick the value belongs to (a sensor may lag the loop's tick).
    pub tick: Tick,
    /// The output `x` (relative degree one).
    pub x: f64,
}

/// What kind of failure a device reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PlantErrorKind {
    /// The device did not answer in time.
    Timeout,
    /// A value the device cannot take or give (saturated, out of range).
    OutOfRange,
    /// The device is gone.
    Disconnected,
    /// Anything else.
    Other,
}

/// The error type of a device.
pub trait PlantError: core::error::Error {
    /// The kind of failure.
    fn kind(&self) -> PlantErrorKind;
}

/// Reads the plant's state.
pub trait Sensor {
    /// The device's error.
    type Error: PlantError;
    /// The state at loop tick `now`. A simulation integrates up to `now`; a
    /// hardware driver returns its newest sensor value with the tick it
    /// belongs to.
    fn read(&mut self, now: Tick) -> Result<Measurement, Self::Error>;
}

/// Applies commands to the plant.
pub trait Actuator {
    /// The device's error.
    type Error: PlantError;
    /// Apply `u` (computed from the sample `x_sampled`) from loop tick `now`
    /// on; returns the tick from which it is in effect (later than `now` for
    /// an actuator with its own latency).
    fn write(&mut self, u: f64, x_sampled: f64, now: Tick) -> Result<Tick, Self::Error>;
    /// Hold the safe command from `now` on (watchdog, non-finite command).
    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, Self::Error>;
}

impl<T: Sensor + ?Sized> Sensor for &mut T {
    type Error = T::Error;
    fn read(&mut self, now: Tick) -> Result<Measurement, Self::Error> {
        (**self).read(now)
    }
}

impl<T: Actuator + ?Sized> Actuator for &mut T {
    type Error = T::Error;
    fn write(&mut self, u: f64, x_sampled: f64, now: Tick) -> Result<Tick, Self::Error> {
        (**self).write(u, x_sampled, now)
    }
    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, Self::Error> {
        (**self).hold_safe(u_safe, now)
    }
}

/// A simulation never fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Never {}

impl core::fmt::Display for Never {
    fn fmt(&self, _: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {}
    }
}
impl core::error::Error for Never {}
impl PlantError for Never {
    fn kind(&self) -> PlantErrorKind {
        match *self {}
    }
}

/// The value of a result that cannot fail.
pub fn infallible<T>(r: Result<T, Never>) -> T {
    match r {
        Ok(t) => t,
        Err(e) => match e {},
    }
}

/// Re-anchor the forcing every this many steps (six libm calls, kept off
/// the command steps, which are the busiest).
pub const REANCHOR_EVERY: u64 = 1 << 12;

/// The simulated plant as a device: reads integrate one step per tick with
/// the held command; the forcing is re-anchored every [`REANCHOR_EVERY`]
/// steps (not at commands, so a command step stays cheap).
#[derive(Debug, Clone)]
pub struct SimDevice {
    plant: SimPlant,
    u: f64,
    last_anchor: Tick,
}

impl SimDevice {
    /// A device at the model's `x0`, holding `u0` (the safe command).
    pub fn new(plant: SimPlant, u0: f64) -> Self {
        let mut plant = plant;
        let x0 = plant.x();
        plant.begin_hold(x0);
        SimDevice {
            plant,
            u: u0,
            last_anchor: 0,
        }
    }

    /// The plant inside.
    pub fn plant(&self) -> &SimPlant {
        &self.plant
    }
}

impl Sensor for SimDevice {
    type Error = Never;
    #[inline]
    fn read(&mut self, now: Tick) -> Result<Measurement, Never> {
        while self.plant.steps() < now {
            if self.plant.steps() - self.last_anchor >= REANCHOR_EVERY {
                self.plant.reanchor();
                self.last_anchor = self.plant.steps();
            }
            self.plant.step(self.u);
        }
        Ok(Measurement {
            tick: self.plant.steps(),
            x: self.plant.x(),
        })
    }
}

impl Actuator for SimDevice {
    type Error = Never;
    #[inline]
    fn write(&mut self, u: f64, x_sampled: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.u = u;
        self.plant.hold_sample(x_sampled);
        Ok(now)
    }
    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.u = u_safe;
        Ok(now)
    }
}

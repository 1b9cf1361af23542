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

use crate::observe::StepObserver;
use crate::state::StateVec;

pub use crate::Tick;

/// A state reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The tick the value belongs to (a sensor may lag the loop's tick).
    pub tick: Tick,
    /// The sliding variable `sigma = s(x)` the invariance watch holds
    /// against the sets (relative degree one; the state itself for the
    /// paper's scalar plant).
    pub x: f64,
    /// The full state (dimension 1 for a scalar plant).
    pub state: StateVec,
}

impl Measurement {
    /// A scalar plant's reading: the state is the sliding variable.
    #[inline]
    pub fn scalar(tick: Tick, x: f64) -> Self {
        Measurement {
            tick,
            x,
            state: StateVec::scalar(x),
        }
    }

    /// A vector plant's reading: its sliding variable and its state.
    #[inline]
    pub fn vector(tick: Tick, sigma: f64, state: StateVec) -> Self {
        Measurement {
            tick,
            x: sigma,
            state,
        }
    }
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

/// A plant the loops can advance a block of steps at a time: the swap point
/// between the simulated plant and a hardware driver, for the loop's side.
///
/// A driver implements [`Sensor`] and [`Actuator`] and opts in with an empty
/// `impl Device for MyDriver {}`: the defaults read the device once per tick.
/// The simulated plant overrides both methods with its fast path.
pub trait Device: Sensor + Actuator {
    /// A hold interval of `steps` ticks starts at tick `from`, with the
    /// sample `x_k` taken there. A simulation may evaluate the interval's
    /// forcing now, which does not depend on the command (the lockstep plant
    /// calls this while it waits for `u_k`). Default: nothing.
    fn prepare(&mut self, from: Tick, steps: u64, x_k: f64) {
        let _ = (from, steps, x_k);
    }

    /// Advance from tick `from` towards `to`, handing the state at every
    /// tick in `(from, to]` to `obs`, and stop right after a tick at which
    /// `obs.observe` returned true. Returns the tick reached and the
    /// measurement read there (whose own tick may lag it: a sensor returns
    /// when its value was taken). Default: [`Sensor::read`] once per tick.
    fn advance(
        &mut self,
        from: Tick,
        to: Tick,
        obs: &mut StepObserver,
    ) -> Result<(Tick, Measurement), <Self as Sensor>::Error> {
        let mut reached = (from, Measurement::scalar(from, 0.0));
        for n in from..to {
            let m = self.read(n + 1)?;
            reached = (n + 1, m);
            if obs.observe(n + 1, m.x) {
                break;
            }
        }
        Ok(reached)
    }

    /// Whether this device's `g` and `delta` stay inside the scenario's
    /// declared bounds by construction, as tauguard's own simulated plant's
    /// do: the verdict then blames a set left where a guarantee covered the
    /// timing on the controller, not on the plant. Default: false (a
    /// driver's, a user model's or hardware's bounds are not tauguard's to
    /// see; such a set left is a model error).
    fn keeps_declared_bounds(&self) -> bool {
        false
    }
}

impl<T: Device + ?Sized> Device for &mut T {
    fn prepare(&mut self, from: Tick, steps: u64, x_k: f64) {
        (**self).prepare(from, steps, x_k)
    }
    fn keeps_declared_bounds(&self) -> bool {
        (**self).keeps_declared_bounds()
    }
    fn advance(
        &mut self,
        from: Tick,
        to: Tick,
        obs: &mut StepObserver,
    ) -> Result<(Tick, Measurement), <Self as Sensor>::Error> {
        (**self).advance(from, to, obs)
    }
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

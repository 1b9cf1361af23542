//! One conformance suite for the plant-side contract, run for every device
//! in this repository that the library can name (the simulated plant, and a
//! test double with an actuator latency and a lagging sensor, the traits'
//! two shapes).

use tauguard::plant::io::Never;
use tauguard::plant::SimDevice;
use tauguard::plant::{Actuator, Measurement, Sensor, SimPlant, Tick};
use tauguard::Scenario;

fn samg1() -> Scenario {
    Scenario::builtin("samg1").unwrap()
}

/// A device that integrates `x' = u`, applies commands `latency` ticks
/// late and reports a measurement every `period` ticks.
struct Double {
    x: f64,
    u: f64,
    tick: Tick,
    pending: Option<(Tick, f64)>,
    latency: Tick,
    period: Tick,
    last: Measurement,
}

impl Double {
    fn new(latency: Tick, period: Tick) -> Self {
        Double {
            x: 0.0,
            u: 0.0,
            tick: 0,
            pending: None,
            latency,
            period,
            last: Measurement { tick: 0, x: 0.0 },
        }
    }
}

impl Sensor for Double {
    type Error = Never;
    fn read(&mut self, now: Tick) -> Result<Measurement, Never> {
        while self.tick < now {
            if let Some((at, u)) = self.pending {
                if self.tick >= at {
                    self.u = u;
                    self.pending = None;
                }
            }
            self.x += 1e-6 * self.u;
            self.tick += 1;
            if self.tick.is_multiple_of(self.period) {
                self.last = Measurement {
                    tick: self.tick,
                    x: self.x,
                };
            }
        }
        Ok(self.last)
    }
}

impl Actuator for Double {
    type Error = Never;
    fn write(&mut self, u: f64, _x: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.pending = Some((now + self.latency, u));
        Ok(now + self.latency)
    }
    fn hold_safe(&mut self, u: f64, now: Tick) -> Result<Tick, Never> {
        self.write(u, 0.0, now)
    }
}

/// Readings never come from the future and never go back in time.
fn readings_are_causal_and_monotone<D: Sensor>(mut d: D) {
    let mut last = 0;
    for now in (0..5000).step_by(7) {
        let m = d.read(now).ok().unwrap();
        assert!(
            m.tick <= now,
            "a reading from the future: {} > {now}",
            m.tick
        );
        assert!(m.tick >= last, "time went back");
        assert!(m.x.is_finite());
        last = m.tick;
    }
}

/// A command is in effect from the tick `write` returns, not before `now`.
fn commands_take_effect_when_they_say<D: Sensor + Actuator>(mut d: D) {
    d.read(100).ok().unwrap();
    let at = d.write(1000.0, 0.0, 100).ok().unwrap();
    assert!(at >= 100);
    let before = d.read(at + 1000).ok().unwrap();
    let after = d.read(at + 3000).ok().unwrap();
    assert!(after.x > before.x, "the command pushes x up");
}

/// After `hold_safe`, the device holds the safe command (here 0: x still).
fn holds_safe<D: Sensor + Actuator>(mut d: D, drift_allowed: f64) {
    d.write(1000.0, 0.0, 0).ok().unwrap();
    d.read(2000).ok().unwrap();
    let at = d.hold_safe(0.0, 2000).ok().unwrap();
    let a = d.read(at + 500).ok().unwrap();
    let b = d.read(at + 1500).ok().unwrap();
    assert!(
        (b.x - a.x).abs() <= drift_allowed,
        "safe state moved x by {}",
        b.x - a.x
    );
}

fn sim() -> SimDevice {
    let s = samg1();
    SimDevice::new(SimPlant::new(s.plant), 0.0)
}

#[test]
fn the_simulated_plant_conforms() {
    readings_are_causal_and_monotone(sim());
    commands_take_effect_when_they_say(sim());
    // samg1's disturbance keeps moving x under u = 0: at most dbar g2 per s
    holds_safe(sim(), 4.4 * 1.5 * 1e-3 * 1.01);
}

#[test]
fn a_lagging_sensor_and_a_late_actuator_conform() {
    readings_are_causal_and_monotone(Double::new(20, 50));
    commands_take_effect_when_they_say(Double::new(20, 50));
    holds_safe(Double::new(20, 50), 0.0);
    // and the `&mut D` blanket impls let a loop borrow a device
    let mut d = Double::new(3, 1);
    readings_are_causal_and_monotone(&mut d);
    assert_eq!(d.write(1.0, 0.0, 10_000).ok(), Some(10_003));
}

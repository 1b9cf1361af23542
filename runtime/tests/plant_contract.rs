//! One conformance suite for the plant-side contract, run for every device
//! in this repository: the simulated plant, and the example hardware
//! driver's emulated DC motor (examples/dc-motor-driver), whose encoder lags
//! and whose PWM stage applies a command late: the traits' two shapes.

use std::path::PathBuf;

use tauguard::plant::SimDevice;
use tauguard::plant::{Actuator, Sensor, SimPlant};
use tauguard::Scenario;

#[path = "../../examples/dc-motor-driver/motor.rs"]
#[allow(dead_code)]
mod motor;

fn samg1() -> Scenario {
    Scenario::builtin("samg1").unwrap()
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

/// A command is in effect from the tick `write` returns and not before:
/// up to that tick the device reads as its twin that never got it, after
/// it the command shows.
fn commands_take_effect_when_they_say<D: Sensor + Actuator>(make: impl Fn() -> D) {
    let (mut d, mut twin) = (make(), make());
    d.read(100).ok().unwrap();
    twin.read(100).ok().unwrap();
    let at = d.write(1000.0, 0.0, 100).ok().unwrap();
    assert!(at >= 100);
    for n in [at.saturating_sub(1), at] {
        assert_eq!(
            d.read(n).ok().unwrap(),
            twin.read(n).ok().unwrap(),
            "the command showed at tick {n}, before its effect tick {at}"
        );
    }
    let (a, b) = (
        d.read(at + 3000).ok().unwrap(),
        twin.read(at + 3000).ok().unwrap(),
    );
    assert!(a.x > b.x, "the command pushes x up: {} vs {}", a.x, b.x);
}

/// `hold_safe(u)` holds `u` from the tick it returns: the device goes on as
/// its twin that was written `u` there, not as the one that kept its command.
fn holds_safe<D: Sensor + Actuator>(make: impl Fn() -> D) {
    let (mut d, mut same, mut kept) = (make(), make(), make());
    for x in [&mut d, &mut same, &mut kept] {
        x.write(1000.0, 0.0, 0).ok().unwrap();
        x.read(2000).ok().unwrap();
    }
    let at = d.hold_safe(-0.5, 2000).ok().unwrap();
    assert_eq!(same.write(-0.5, 0.0, 2000).ok(), Some(at));
    for n in [at + 500, at + 1500, at + 4000] {
        let m = d.read(n).ok().unwrap();
        assert_eq!(m, same.read(n).ok().unwrap(), "tick {n}");
        assert!(m.x < kept.read(n).ok().unwrap().x, "tick {n}");
    }
}

fn sim() -> SimDevice {
    let s = samg1();
    SimDevice::new(SimPlant::new(s.plant), 0.0)
}

/// The example driver's motor with the shipped scenario's parameters.
fn dc_motor() -> motor::DcMotor {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/dc-motor.toml");
    let s = Scenario::load(&p).unwrap();
    let params: motor::MotorParams = toml::Value::Table(s.file.driver.clone().unwrap())
        .try_into()
        .unwrap();
    motor::DcMotor::new(params, s.plant.h, s.plant.x0)
}

#[test]
fn the_simulated_plant_conforms() {
    readings_are_causal_and_monotone(sim());
    commands_take_effect_when_they_say(sim);
    holds_safe(sim);
}

#[test]
fn the_example_drivers_lagging_encoder_and_late_pwm_conform() {
    readings_are_causal_and_monotone(dc_motor());
    commands_take_effect_when_they_say(dc_motor);
    holds_safe(dc_motor);
    // Its two shapes: a command takes effect 20 ticks (the PWM latency)
    // late, a reading belongs to the encoder's last sample (every 50 ticks).
    let mut d = dc_motor();
    assert_eq!(d.write(1.0, 0.0, 10_000).ok(), Some(10_020));
    assert_eq!(d.read(10_049).ok().unwrap().tick, 10_000);
    assert_eq!(d.read(10_050).ok().unwrap().tick, 10_050);
    // and the `&mut D` blanket impls let a loop borrow a device
    let mut e = dc_motor();
    readings_are_causal_and_monotone(&mut e);
    assert!(
        e.read(6000).ok().unwrap().tick > 5000,
        "the borrowed device advanced"
    );
}

//! The emulated DC motor of the example driver (its dynamics, encoder and
//! PWM stage) as a device behind tauguard's `Sensor` and `Actuator` traits;
//! also run by the plant-side conformance suite (runtime/tests/plant_contract.rs).

use tauguard::plant::{Actuator, Device, Measurement, PlantError, PlantErrorKind, Sensor, Tick};

/// The motor's parameters, from the scenario's `[driver]` table.
#[derive(Debug, Clone, Copy, serde::Deserialize)]
pub struct MotorParams {
    /// Inertia, kg m^2.
    j: f64,
    /// Torque constant, N m / A.
    kt: f64,
    /// Back-EMF constant, V s / rad.
    ke: f64,
    /// Winding resistance, ohm.
    r: f64,
    /// Viscous friction, N m s / rad.
    b: f64,
    /// Speed set point, rad/s.
    w_ref: f64,
    /// Load torque: amplitude of its sine, N m.
    load_amplitude: f64,
    /// Load torque: frequency of its sine, Hz.
    load_hz: f64,
    /// Load torque: a step added at `load_step_at` s, N m.
    load_step: f64,
    /// Time of the load step, s.
    load_step_at: f64,
    /// Supply limit, V (the command saturates there).
    v_max: f64,
    /// Encoder sampling period, us.
    encoder_period_us: u64,
    /// Encoder speed resolution, rad/s.
    encoder_resolution: f64,
    /// PWM latency from command to applied voltage, us.
    pwm_latency_us: u64,
}

/// What goes wrong with the motor: its speed diverged.
#[derive(Debug)]
pub struct MotorError(String);

impl std::fmt::Display for MotorError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for MotorError {}
impl PlantError for MotorError {
    fn kind(&self) -> PlantErrorKind {
        PlantErrorKind::OutOfRange
    }
}

/// The emulated motor with its encoder and PWM stage.
pub struct DcMotor {
    p: MotorParams,
    h: f64,
    /// Speed, rad/s.
    w: f64,
    /// Ticks integrated so far.
    tick: Tick,
    /// Voltage applied now.
    v: f64,
    /// Voltage waiting in the PWM stage: (from tick, volts).
    pending: Option<(Tick, f64)>,
    /// The encoder's last measurement: (tick, rad/s).
    encoder: (Tick, f64),
    enc_period: Tick,
    latency: Tick,
    v_nom: f64,
}

impl DcMotor {
    /// A motor at speed `w_ref + x0`, integrated at step `h`.
    pub fn new(p: MotorParams, h: f64, x0: f64) -> Self {
        let ticks = |us: u64| ((us as f64 * 1e-6) / h).round().max(1.0) as Tick;
        let w = p.w_ref + x0;
        let v_nom = (p.b * p.r / p.kt + p.ke) * p.w_ref;
        DcMotor {
            p,
            h,
            w,
            tick: 0,
            v: v_nom,
            pending: None,
            encoder: (0, w),
            enc_period: ticks(p.encoder_period_us),
            latency: ((p.pwm_latency_us as f64 * 1e-6) / h).round() as Tick,
            v_nom,
        }
    }

    fn load(&self, t: f64) -> f64 {
        let step = if t >= self.p.load_step_at {
            self.p.load_step
        } else {
            0.0
        };
        self.p.load_amplitude * (2.0 * std::f64::consts::PI * self.p.load_hz * t).sin() + step
    }

    /// Integrate one tick (explicit Euler at the driver's h).
    fn step(&mut self) {
        if let Some((at, v)) = self.pending {
            if self.tick >= at {
                self.v = v;
                self.pending = None;
            }
        }
        let t = self.tick as f64 * self.h;
        let i = (self.v - self.p.ke * self.w) / self.p.r;
        let dw = (self.p.kt * i - self.p.b * self.w - self.load(t)) / self.p.j;
        self.w += self.h * dw;
        self.tick += 1;
        if self.tick.is_multiple_of(self.enc_period) {
            let q = self.p.encoder_resolution;
            self.encoder = (self.tick, (self.w / q).round() * q);
        }
    }

    fn command(&mut self, u: f64, now: Tick) -> Result<Tick, MotorError> {
        self.read(now)?;
        let v = (self.v_nom + u).clamp(-self.p.v_max, self.p.v_max);
        let at = now + self.latency;
        self.pending = Some((at, v));
        Ok(at)
    }
}

impl Sensor for DcMotor {
    type Error = MotorError;
    fn read(&mut self, now: Tick) -> Result<Measurement, MotorError> {
        while self.tick < now {
            self.step();
        }
        if !self.w.is_finite() {
            return Err(MotorError(format!("speed diverged at tick {}", self.tick)));
        }
        // The controller sees what the encoder measured, when it measured it.
        Ok(Measurement::scalar(
            self.encoder.0,
            self.encoder.1 - self.p.w_ref,
        ))
    }
}

/// Read once per tick: the loop's default.
impl Device for DcMotor {}

impl Actuator for DcMotor {
    type Error = MotorError;
    fn write(&mut self, u: f64, _x_sampled: f64, now: Tick) -> Result<Tick, MotorError> {
        self.command(u, now)
    }
    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, MotorError> {
        self.command(u_safe, now)
    }
}

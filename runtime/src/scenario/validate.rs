//! [`ScenarioFile::validate`]: the rules of each section ([`super::sections`]),
//! then the rules that join sections (the time grid, Assumption 3 as a
//! whole, the initial state against the law, ...). Every broken rule is
//! reported at once, section by section in the file's order, the joint
//! rules after them. Nothing here reads the machine.

use super::sections::{self, Checker, Controller, Plant, TopLevel, ASSUMPTION3, ASSUMPTION4};
use super::{Bounds, ControllerSection, FieldError, LawKind, Scenario, ScenarioFile, MAX_STEPS};
use crate::control::LawConfig;
use crate::plant::PaperModel;
use crate::theory;
use crate::transport::StateLink;

impl ScenarioFile {
    /// Check every rule; return the validated scenario or every broken rule.
    /// The result does not depend on the machine that checks it (whether a
    /// core the scenario pins to exists is [`super::machine`]'s, at start).
    pub fn validate(&self) -> Result<Scenario, Vec<FieldError>> {
        let ctl = &self.controller;
        let pl = &self.plant;
        let mut errors = Vec::new();
        let (top, e) = sections::top_level(self);
        errors.extend(e);
        let (c, e) = sections::controller(ctl);
        errors.extend(e);
        let (p, e) = sections::plant(pl);
        errors.extend(e);
        let (bounds, bounds_errors) = sections::bounds(&self.bounds, &p);
        let bounds_ok = bounds_errors.is_empty();
        errors.extend(bounds_errors);
        let (trajectory_points, e) = sections::output(&self.output);
        errors.extend(e);
        errors.extend(sections::faults(&self.faults, ctl.c1));
        let (driver_command, e) = sections::driver(self.driver.as_ref());
        errors.extend(e);

        let mut j = Checker::default();
        let (steps_per_sample, total_steps) = grid(self, &top, &c, &p, &mut j);
        if c.c1_ok && c.eps_ok && p.model_ok && bounds_ok {
            assumption3(ctl, &bounds, &mut j);
        }
        let mut warnings = Vec::new();
        warnings.extend(initial_state(ctl, pl.x0, &c, &mut j));
        safe_command_within_c1(ctl, &p, &mut j);
        publish_every(pl.publish_every, steps_per_sample, &mut j);
        tau_star_in_steps(ctl, &c, &p, bounds.g2, &mut j);
        watchdog_in_steps(ctl, &p, steps_per_sample, &mut j);
        offset_within_run(pl, &p, total_steps, &mut j);
        if c.c1_ok && c.eps_ok && p.h_ok && bounds_ok {
            fault_sizes_in_steps(self, &p, bounds.g2, &mut j);
        }
        let state_link = state_link(self, driver_command.is_some(), &mut j);
        errors.extend(j.errors);
        if !errors.is_empty() {
            return Err(errors);
        }

        let law = law(ctl);
        warnings.extend(guarantee_warnings(ctl, law, &bounds));
        if driver_command.is_some() {
            warnings.push("the plant side is an external driver ([driver]): `tauguard run` starts it; `tauguard sim` integrates the [plant] model instead, which stands for the device only in its bounds".to_string());
        }
        Ok(Scenario {
            name: self.name.clone(),
            description: self.description.clone(),
            duration: self.duration,
            law,
            eps: ctl.eps,
            c1: ctl.c1,
            tau: ctl.tau,
            plant: PaperModel {
                gain: pl.gain,
                disturbance: pl.disturbance,
                integrator: pl.integrator,
                h: p.h,
                x0: pl.x0,
            },
            bounds,
            steps_per_sample,
            total_steps,
            samples: total_steps.div_ceil(steps_per_sample),
            trajectory_points,
            controller_core: ctl.core,
            plant_core: pl.core,
            controller_rt: ctl.rt,
            plant_rt: pl.rt,
            wait: ctl.wait,
            hybrid_margin_ns: ctl.hybrid_margin_us.map(|m| (m * 1e3).round() as u64),
            overrun: ctl.overrun,
            publish_every: pl.publish_every.unwrap_or(1),
            safe_command: p.safe_command,
            watchdog_periods: p.watchdog_periods,
            actuation: p.actuation,
            faults: self.faults,
            driver_command,
            state_link,
            controller_command: ctl.command.as_ref().map(|c| {
                std::iter::once(c.clone())
                    .chain(ctl.args.iter().cloned())
                    .collect()
            }),
            warnings,
            declared_tau_star: None,
            file: self.clone(),
        })
    }
}

/// `[link] state`: a blackboard only between tauguard's own processes
/// (a driver, a controller of the user's, the Python wire and the bridge
/// speak publish-subscribe, and would never meet the board).
fn state_link(f: &ScenarioFile, driver: bool, j: &mut Checker) -> StateLink {
    let state = f.link.state.unwrap_or_default();
    if state == StateLink::Blackboard {
        let foreign = if driver {
            Some("[driver]")
        } else if f.controller.command.is_some() {
            Some("controller.command")
        } else {
            None
        };
        if let Some(who) = foreign {
            j.fail(
                "link.state",
                "\"blackboard\"",
                &format!("needs tauguard's own plant and controller processes: {who} starts a process that speaks publish-subscribe (the default)"),
                None,
            );
        }
    }
    state
}

/// `tau` and `duration` on the plant's grid `h`: `(tau/h, duration/h)`, 0
/// where a rule broke.
fn grid(
    f: &ScenarioFile,
    top: &TopLevel,
    c: &Controller,
    p: &Plant,
    j: &mut Checker,
) -> (u64, u64) {
    let (tau, h) = (f.controller.tau, p.h);
    let mut steps_per_sample = 0;
    let mut total_steps = 0;
    if c.tau_ok && p.h_ok && j.span("controller.tau", tau, tau, h) {
        let ratio = tau / h;
        let n = ratio.round();
        if n < 1.0 {
            j.fail(
                "controller.tau",
                tau,
                &format!("must be at least one plant step h = {h}"),
                None,
            );
        } else if (ratio - n).abs() > 1e-9 * n {
            j.fail(
                "controller.tau",
                tau,
                &format!(
                    "must be a whole number of plant steps h = {h} (tau/h = {ratio}; nearest: tau = {})",
                    n * h
                ),
                None,
            );
        } else {
            steps_per_sample = n as u64;
        }
    }
    if top.duration_ok && p.h_ok {
        let n = (f.duration / h).round();
        if n < 1.0 {
            j.fail(
                "duration",
                f.duration,
                &format!("must be at least one plant step h = {h}"),
                None,
            );
        } else if j.span("duration", f.duration, f.duration, h) {
            total_steps = n as u64;
        }
    }
    (steps_per_sample, total_steps)
}

/// Assumption 3 as a whole (`eps`, `c1` and the bounds together), checked
/// once each of those values passed its own rule.
fn assumption3(ctl: &ControllerSection, b: &Bounds, j: &mut Checker) {
    let Some(c1) = ctl.c1 else {
        return;
    };
    if let Err(e) = theory::check_assumption3(ctl.eps, c1, b.g1, b.g2, b.dbar) {
        let (field, value) = match e {
            theory::AssumptionError::DbarNotBelowC1 { dbar, .. } => {
                ("bounds.dbar (or the disturbance's supremum)", dbar)
            }
            theory::AssumptionError::G1AboveG2 { g1, .. } => ("bounds.g1", g1),
            theory::AssumptionError::G1NotPositive(v) => ("bounds.g1", v),
            theory::AssumptionError::DbarNegative(v) => ("bounds.dbar", v),
            theory::AssumptionError::C1NotPositive(v) => ("controller.c1", v),
            theory::AssumptionError::EpsNotPositive(v) => ("controller.eps", v),
        };
        j.fail(field, value, &e.to_string(), Some(ASSUMPTION3));
    }
}

/// The initial state against the law: outside the barrier is refused for
/// BFA, inside but in Div 2 is a warning (Assumption 4 does not hold).
fn initial_state(
    ctl: &ControllerSection,
    x0: f64,
    c: &Controller,
    j: &mut Checker,
) -> Option<String> {
    if !(c.eps_ok && x0.is_finite()) {
        return None;
    }
    let a = x0.abs();
    if ctl.law == LawKind::Bfa && a >= ctl.eps {
        j.fail(
            "plant.x0",
            x0,
            &format!("must satisfy |x0| < eps = {} for law = \"bfa\" (outside the barrier BFA pushes outward); use law = \"bfsat\" to start outside", ctl.eps),
            Some(ASSUMPTION4),
        );
        return None;
    }
    let (Some(c1), true) = (ctl.c1, c.c1_ok) else {
        return None;
    };
    let edge = c1 / (c1 + 1.0) * ctl.eps;
    (ctl.law == LawKind::Bfa && a >= edge).then(|| {
        format!(
            "plant.x0 = {x0} is in Div 2 (|x0| >= c1/(c1+1) eps = {edge}): BFA starts saturated and Assumption 4 of the paper does not hold"
        )
    })
}

/// The safe command is a command the actuator can give.
fn safe_command_within_c1(ctl: &ControllerSection, p: &Plant, j: &mut Checker) {
    if let (Some(c1), true) = (ctl.c1, p.safe_command_ok) {
        if p.safe_command.abs() > c1 {
            j.fail(
                "plant.safe_command",
                p.safe_command,
                &format!("must satisfy |safe_command| <= c1 = {c1} (the actuator's capacity)"),
                Some(ASSUMPTION3),
            );
        }
    }
}

/// `plant.publish_every` within one sampling period.
fn publish_every(given: Option<u64>, steps_per_sample: u64, j: &mut Checker) {
    let publish_every = given.unwrap_or(1);
    if publish_every == 0 || (steps_per_sample > 0 && publish_every > steps_per_sample) {
        j.fail(
            "plant.publish_every",
            publish_every,
            "must be in 1..=tau/h",
            None,
        );
    }
}

/// `tau*` counts plant steps in the monitor: it must be a number of steps
/// the records can hold, like the duration.
fn tau_star_in_steps(ctl: &ControllerSection, c: &Controller, p: &Plant, g2: f64, j: &mut Checker) {
    if let (Some(c1), true, true, true) = (ctl.c1, c.c1_ok, c.eps_ok, p.h_ok) {
        let ts = theory::tau_star(ctl.eps, c1, g2);
        if !(ts.is_finite() && ts / p.h <= MAX_STEPS) {
            j.fail(
                "controller.eps",
                ctl.eps,
                &format!(
                    "gives tau* = eps/(g2 c1 + 1)^2 = {ts:e} s = {:e} plant steps; must be at most {MAX_STEPS:e} steps",
                    ts / p.h
                ),
                None,
            );
        }
    }
}

/// The watchdog's wait, `watchdog_periods` periods, is a time the plant
/// counts in steps (and the launcher in nanoseconds): within their bounds.
fn watchdog_in_steps(ctl: &ControllerSection, p: &Plant, steps_per_sample: u64, j: &mut Checker) {
    if steps_per_sample > 0 && p.watchdog_periods > 0 {
        let wait = p.watchdog_periods as f64 * ctl.tau;
        j.span("plant.watchdog_periods", p.watchdog_periods, wait, p.h);
    }
}

/// A deadline offset is shorter than the run: at or past its end no command
/// would ever take effect (every one would be late, none applied).
fn offset_within_run(pl: &super::PlantSection, p: &Plant, total_steps: u64, j: &mut Checker) {
    let offset = p.actuation.offset_steps();
    if total_steps > 0 && offset >= total_steps {
        let given = match pl.actuation {
            Some(super::ActuationSpec::Deadline { offset }) => offset,
            _ => offset as f64 * p.h,
        };
        j.fail(
            "plant.actuation.offset",
            given,
            &format!(
                "must be shorter than the run (duration = {} plant steps h = {}): no command would take effect within it",
                total_steps, p.h
            ),
            None,
        );
    }
}

/// A stretch or delay of `by` (and `by_max`) times `tau*` is a time the
/// plant counts in steps: within their bounds (`by = 2e17` wrapped every
/// hold to a few steps and ended HELD).
fn fault_sizes_in_steps(f: &ScenarioFile, p: &Plant, g2: f64, j: &mut Checker) {
    let Some(c1) = f.controller.c1 else {
        return;
    };
    let ts = theory::tau_star(f.controller.eps, c1, g2);
    if !ts.is_finite() {
        return;
    }
    for (name, rule) in [("stretch", f.faults.stretch), ("delay", f.faults.delay)] {
        let Some(r) = rule else { continue };
        for (key, v) in [("by", r.by), ("by_max", r.by_max)] {
            if let Some(v) = v.filter(|v| v.is_finite() && *v >= 0.0) {
                j.span(&format!("faults.{name}.{key}"), v, v * ts, p.h);
            }
        }
    }
}

/// The law and its parameters (the default linear gain is the paper's
/// `(c1 + 1)/eps`).
fn law(ctl: &ControllerSection) -> LawConfig {
    match (ctl.law, ctl.c1) {
        (LawKind::Bfa, _) => LawConfig::Bfa { eps: ctl.eps },
        (LawKind::Bfsat, Some(c1)) => LawConfig::Bfsat { eps: ctl.eps, c1 },
        (LawKind::Linear, Some(c1)) => LawConfig::Linear {
            k: ctl.k.unwrap_or((c1 + 1.0) / ctl.eps),
            c1,
        },
        _ => LawConfig::Bfa { eps: ctl.eps },
    }
}

/// What the theory can promise of a valid scenario: a void guarantee
/// (`tau >= tau*`, a premise that does not hold, no `c1`) is a warning.
fn guarantee_warnings(ctl: &ControllerSection, law: LawConfig, b: &Bounds) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some(c1) = ctl.c1 {
        let ts = theory::tau_star(ctl.eps, c1, b.g2);
        if ctl.tau >= ts {
            warnings.push(format!(
                "controller.tau = {} >= tau* = eps/(g2 c1 + 1)^2 = {ts:.6e} ({:.2}x): THE INVARIANCE GUARANTEE IS VOID for this run",
                ctl.tau,
                ctl.tau / ts
            ));
        }
        if let Some(w) = tau_star_warning(law, ctl.eps, c1, b.g1, b.g2, b.dbar) {
            warnings.push(w);
        }
    } else {
        warnings.push(
            "controller.c1 is not given: no actuator bound, so no tau*, no divisions and no guarantee (the paper's PPP setting)".to_string(),
        );
    }
    warnings
}

/// The warning `check`, `tune` and every run print when `tau*` does not
/// keep Div 4 for these bounds.
pub fn tau_star_warning(
    law: crate::control::LawConfig,
    eps: f64,
    c1: f64,
    g1: f64,
    g2: f64,
    dbar: f64,
) -> Option<String> {
    let p = tauguard_verify::Problem::new(law, eps, c1, g1, g2, dbar, 0.0).ok()?;
    tauguard_verify::tau_star_check(&p)
        .ok()?
        .warning
        .map(|w| format!("{w}: every tau < tau* is NOT a guarantee for these bounds"))
}

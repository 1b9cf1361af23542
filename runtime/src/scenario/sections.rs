//! The rules of each TOML section of a scenario, one function per section:
//! each checks only what its section holds and returns its broken rules
//! with the values the rules across sections ([`super::validate`]) build on.

use std::fmt;

use super::{
    BoundsSection, ControllerSection, FieldError, LawKind, OutputSection, PlantSection,
    ScenarioFile, DEFAULT_H, DEFAULT_TRAJECTORY_POINTS, MAX_NAME_LEN, MAX_SECONDS, MAX_STEPS,
};
use crate::plant::{DisturbanceModel, GainModel};
use crate::timing::rt::RtKnobs;

/// Collects broken rules.
#[derive(Default)]
pub(super) struct Checker {
    pub(super) errors: Vec<FieldError>,
}

impl Checker {
    pub(super) fn fail(
        &mut self,
        field: &str,
        value: impl fmt::Display,
        rule: &str,
        assumption: Option<&str>,
    ) {
        self.errors.push(FieldError {
            field: field.to_string(),
            value: value.to_string(),
            rule: rule.to_string(),
            assumption: assumption.map(str::to_string),
        });
    }

    fn positive(&mut self, field: &str, v: f64, assumption: Option<&str>) -> bool {
        if v.is_finite() && v > 0.0 {
            true
        } else {
            self.fail(field, v, "must be a finite number > 0", assumption);
            false
        }
    }

    /// A time of the scenario, `seconds` long (given as `value`), within
    /// what the run counts in 64 bits: at most [`MAX_SECONDS`] and
    /// [`MAX_STEPS`] plant steps `h`. Past them a conversion to steps or
    /// nanoseconds would saturate or wrap (a release build wraps silently).
    pub(super) fn span(
        &mut self,
        field: &str,
        value: impl fmt::Display,
        seconds: f64,
        h: f64,
    ) -> bool {
        let steps = seconds / h;
        if seconds.is_finite() && seconds <= MAX_SECONDS && steps <= MAX_STEPS {
            return true;
        }
        self.fail(
            field,
            value,
            &format!(
                "gives {seconds:e} s = {steps:e} plant steps h = {h}; must be at most {MAX_SECONDS:e} s and {MAX_STEPS:e} plant steps (the run counts steps and nanoseconds in 64 bits)"
            ),
            None,
        );
        false
    }

    fn finite(&mut self, field: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.fail(field, v, "must be a finite number", None);
            false
        }
    }
}

pub(super) const ASSUMPTION3: &str = "the paper's Assumption 3";
pub(super) const ASSUMPTION4: &str = "the paper's Assumption 4 (x0 in Div 3 u Div 4)";

/// The top-level keys: whether `duration` passed its own rule.
pub(super) struct TopLevel {
    pub(super) duration_ok: bool,
}

/// `name`, `duration`.
pub(super) fn top_level(f: &ScenarioFile) -> (TopLevel, Vec<FieldError>) {
    let mut c = Checker::default();
    name(&f.name, &mut c);
    let duration_ok = c.positive("duration", f.duration, None);
    (TopLevel { duration_ok }, c.errors)
}

fn name(name: &str, c: &mut Checker) {
    let bad: Vec<String> = name
        .chars()
        .filter(|ch| !(ch.is_ascii_alphanumeric() || "-_.".contains(*ch)))
        .map(|ch| {
            if ch.is_control() || ch.is_whitespace() {
                format!("U+{:04X}", ch as u32)
            } else {
                format!("'{ch}' (U+{:04X})", ch as u32)
            }
        })
        .collect();
    let shown = |name: &str| {
        let n = name.chars().count();
        if n > 40 {
            format!(
                "\"{}...\" ({n} characters)",
                name.chars().take(32).collect::<String>()
            )
        } else {
            format!("\"{name}\"")
        }
    };
    if name.trim().is_empty() {
        c.fail("name", "\"\"", "must not be empty", None);
    } else if !bad.is_empty() {
        let mut uniq = bad.clone();
        uniq.dedup();
        c.fail(
            "name",
            shown(&name.replace(|ch: char| ch.is_control(), "?")),
            &format!(
                "may hold only ASCII letters, digits, '-', '_' and '.' (it names folders and services); found {}",
                uniq.join(", ")
            ),
            None,
        );
    } else if name.len() > MAX_NAME_LEN {
        c.fail(
            "name",
            shown(name),
            &format!("must be at most {MAX_NAME_LEN} characters (it names the run folder and the run's shared-memory services)"),
            None,
        );
    }
}

/// `[controller]`: which of its values passed their own rules.
pub(super) struct Controller {
    pub(super) eps_ok: bool,
    pub(super) tau_ok: bool,
    pub(super) c1_ok: bool,
}

/// `[controller]`.
pub(super) fn controller(ctl: &ControllerSection) -> (Controller, Vec<FieldError>) {
    let mut c = Checker::default();
    let eps_ok = c.positive("controller.eps", ctl.eps, Some(ASSUMPTION3));
    if !(ctl.eps.abs() <= 1e100) && eps_ok {
        c.fail("controller.eps", ctl.eps, "must be at most 1e100", None);
    }
    let tau_ok = c.positive("controller.tau", ctl.tau, None);
    let c1_ok = match ctl.c1 {
        Some(c1) => c.positive("controller.c1", c1, Some(ASSUMPTION3)),
        None => {
            if ctl.law != LawKind::Bfa {
                c.fail(
                    "controller.c1",
                    "(missing)",
                    "is required by the bfsat and linear laws",
                    None,
                );
            }
            false
        }
    };
    if let Some(k) = ctl.k {
        if ctl.law != LawKind::Linear {
            c.fail("controller.k", k, "is used only by law = \"linear\"", None);
        } else {
            c.positive("controller.k", k, None);
        }
    }
    rt_knobs("controller.rt", &ctl.rt, &mut c);
    if let Some(m) = ctl.hybrid_margin_us {
        if !(m.is_finite() && m >= 0.0 && m * 1e-6 < ctl.tau.max(0.0)) {
            c.fail(
                "controller.hybrid_margin_us",
                m,
                "must be >= 0 and shorter than tau",
                None,
            );
        }
    }
    if ctl.command.as_ref().is_some_and(|c| c.trim().is_empty()) {
        c.fail(
            "controller.command",
            "\"\"",
            "must be a non-empty string (the controller's program)",
            None,
        );
    }
    if ctl.command.is_none() && !ctl.args.is_empty() {
        c.fail(
            "controller.args",
            format!("{:?}", ctl.args),
            "needs controller.command (the program they are for)",
            None,
        );
    }
    let found = Controller {
        eps_ok,
        tau_ok,
        c1_ok,
    };
    (found, c.errors)
}

/// `[controller.rt]` and `[plant.rt]` (the core they pin to is the
/// machine's to have: checked when a process starts, see
/// [`super::machine`]).
fn rt_knobs(field: &str, knobs: &RtKnobs, c: &mut Checker) {
    if let Some(p) = knobs.fifo_priority {
        if !(1..=99).contains(&p) {
            c.fail(
                &format!("{field}.fifo_priority"),
                p,
                "must be a SCHED_FIFO priority in 1..=99",
                None,
            );
        }
    }
    if let Some(ns) = knobs.timer_slack_ns {
        if ns == 0 || ns > 1_000_000_000 {
            c.fail(
                &format!("{field}.timer_slack_ns"),
                ns,
                "must be in 1..=1e9 ns (0 would restore the default slack)",
                None,
            );
        }
    }
}

/// `[plant]`: its values with their defaults, and which passed their rules.
pub(super) struct Plant {
    /// The plant step.
    pub(super) h: f64,
    pub(super) h_ok: bool,
    /// The gain model's minimum and maximum, the disturbance's supremum.
    pub(super) model_g1: f64,
    pub(super) model_g2: f64,
    pub(super) model_dbar: f64,
    /// The gain and disturbance models passed their rules.
    pub(super) model_ok: bool,
    pub(super) safe_command: f64,
    pub(super) safe_command_ok: bool,
    pub(super) watchdog_periods: u64,
    pub(super) actuation: super::Actuation,
}

/// `[plant]`.
pub(super) fn plant(pl: &PlantSection) -> (Plant, Vec<FieldError>) {
    let mut c = Checker::default();
    let h = pl.h.unwrap_or(DEFAULT_H);
    let h_ok = c.positive("plant.h", h, None);
    c.finite("plant.x0", pl.x0);
    let before_model = c.errors.len();
    let (model_g1, model_g2) = gain(&pl.gain, &mut c);
    disturbance(&pl.disturbance, &mut c);
    let model_ok = c.errors.len() == before_model;
    rt_knobs("plant.rt", &pl.rt, &mut c);
    let safe_command = pl.safe_command.unwrap_or(0.0);
    let safe_command_ok = safe_command.is_finite();
    if !safe_command_ok {
        c.fail(
            "plant.safe_command",
            safe_command,
            "must be a finite number",
            None,
        );
    }
    let watchdog_periods = pl.watchdog_periods.unwrap_or(10);
    if watchdog_periods == 0 {
        c.fail("plant.watchdog_periods", 0, "must be >= 1", None);
    }
    let actuation = actuation(pl.actuation, h, &mut c);
    let found = Plant {
        h,
        h_ok,
        model_g1,
        model_g2,
        model_dbar: pl.disturbance.sup(),
        model_ok,
        safe_command,
        safe_command_ok,
        watchdog_periods,
        actuation,
    };
    (found, c.errors)
}

/// `plant.gain`: its minimum and maximum.
fn gain(g: &GainModel, c: &mut Checker) -> (f64, f64) {
    match *g {
        GainModel::Constant { g } => {
            c.positive("plant.gain.g", g, Some(ASSUMPTION3));
            (g, g)
        }
        GainModel::Switching { g1, g2 } => {
            let a = c.positive("plant.gain.g1", g1, Some(ASSUMPTION3));
            let b = c.positive("plant.gain.g2", g2, Some(ASSUMPTION3));
            if a && b && g1 > g2 {
                c.fail(
                    "plant.gain.g1",
                    g1,
                    &format!("must be <= plant.gain.g2 = {g2}"),
                    Some(ASSUMPTION3),
                );
            }
            (g1, g2)
        }
    }
}

/// `plant.disturbance`.
fn disturbance(d: &DisturbanceModel, c: &mut Checker) {
    match *d {
        DisturbanceModel::Zero => {}
        DisturbanceModel::Constant { value } => {
            c.finite("plant.disturbance.value", value);
        }
        DisturbanceModel::Sine {
            amplitude,
            omega,
            phase,
        } => {
            c.finite("plant.disturbance.amplitude", amplitude);
            c.finite("plant.disturbance.omega", omega);
            c.finite("plant.disturbance.phase", phase);
        }
        DisturbanceModel::Paper { dbar } => {
            if !(dbar.is_finite() && dbar >= 0.0) {
                c.fail(
                    "plant.disturbance.dbar",
                    dbar,
                    "must be a finite number >= 0",
                    Some(ASSUMPTION3),
                );
            }
        }
        DisturbanceModel::Worst { varpi } => {
            if !(varpi.is_finite() && varpi >= 0.0) {
                c.fail(
                    "plant.disturbance.varpi",
                    varpi,
                    "must be a finite number >= 0",
                    None,
                );
            }
        }
    }
}

/// `plant.actuation`: a deadline offset is a whole number of plant steps `h`.
fn actuation(spec: Option<super::ActuationSpec>, h: f64, c: &mut Checker) -> super::Actuation {
    use super::{Actuation, ActuationSpec};
    match spec {
        None | Some(ActuationSpec::Arrival { offset: None }) => Actuation::Arrival,
        Some(ActuationSpec::Arrival {
            offset: Some(offset),
        }) => {
            c.fail(
                "plant.actuation.offset",
                offset,
                "is used only by at = \"deadline\" (at = \"arrival\": a command takes effect when it arrives, so the offset would do nothing)",
                None,
            );
            Actuation::Arrival
        }
        Some(ActuationSpec::Deadline { offset }) => {
            let steps = offset / h;
            let n = steps.round();
            if !(offset.is_finite() && n >= 1.0) {
                c.fail(
                    "plant.actuation.offset",
                    offset,
                    &format!("must be at least one plant step h = {h} (a command cannot act at the step it was sampled at)"),
                    None,
                );
                Actuation::Arrival
            } else if !c.span("plant.actuation.offset", offset, offset, h) {
                Actuation::Arrival
            } else if (steps - n).abs() > 1e-9 * n {
                c.fail(
                    "plant.actuation.offset",
                    offset,
                    &format!(
                        "must be a whole number of plant steps h = {h} (offset/h = {steps}; nearest: {})",
                        n * h
                    ),
                    None,
                );
                Actuation::Arrival
            } else {
                Actuation::Deadline {
                    offset_steps: n as u64,
                }
            }
        }
    }
}

/// `[bounds]`: the declared bounds must contain the plant model's; absent
/// ones are the model's own.
pub(super) fn bounds(b: &BoundsSection, model: &Plant) -> (super::Bounds, Vec<FieldError>) {
    let mut c = Checker::default();
    let (mg1, mg2, msup) = (model.model_g1, model.model_g2, model.model_dbar);
    if let Some(v) = b.g1 {
        if !(v <= mg1) {
            c.fail(
                "bounds.g1",
                v,
                &format!("must be <= the plant gain's minimum {mg1}"),
                Some(ASSUMPTION3),
            );
        }
    }
    if let Some(v) = b.g2 {
        if !(v >= mg2) {
            c.fail(
                "bounds.g2",
                v,
                &format!("must be >= the plant gain's maximum {mg2}"),
                Some(ASSUMPTION3),
            );
        }
    }
    if let Some(v) = b.dbar {
        if !(v >= msup) {
            c.fail(
                "bounds.dbar",
                v,
                &format!("must be >= the disturbance's supremum {msup}"),
                Some(ASSUMPTION3),
            );
        }
    }
    let found = super::Bounds {
        g1: b.g1.unwrap_or(mg1),
        g2: b.g2.unwrap_or(mg2),
        dbar: b.dbar.unwrap_or(msup),
    };
    (found, c.errors)
}

/// `[output]`: the points kept in `trajectory.csv`.
pub(super) fn output(o: &OutputSection) -> (u64, Vec<FieldError>) {
    let mut c = Checker::default();
    let trajectory_points = o.trajectory_points.unwrap_or(DEFAULT_TRAJECTORY_POINTS);
    if trajectory_points == 0 {
        c.fail("output.trajectory_points", 0, "must be >= 1", None);
    }
    (trajectory_points, c.errors)
}

/// `[faults]`; their sizes are fractions of `tau*`, which needs `c1`.
pub(super) fn faults(f: &crate::faults::FaultsSection, c1: Option<f64>) -> Vec<FieldError> {
    let mut c = Checker::default();
    for (field, value, rule) in crate::faults::check(f) {
        c.fail(&field, value, &rule, None);
    }
    if f.any() && c1.is_none() {
        c.fail(
            "faults",
            "(set)",
            "sizes are fractions of tau*, which needs controller.c1",
            None,
        );
    }
    c.errors
}

/// `[driver]`: the external plant-side program's command line.
pub(super) fn driver(d: Option<&toml::Table>) -> (Option<Vec<String>>, Vec<FieldError>) {
    let mut c = Checker::default();
    let Some(d) = d else {
        return (None, c.errors);
    };
    let mut command = None;
    match d.get("command") {
        Some(toml::Value::String(cmd)) if !cmd.trim().is_empty() => {
            let mut v = vec![cmd.clone()];
            match d.get("args") {
                None => {}
                Some(toml::Value::Array(a)) if a.iter().all(|x| x.is_str()) => {
                    v.extend(a.iter().filter_map(|x| x.as_str().map(str::to_string)));
                }
                Some(other) => c.fail("driver.args", other, "must be an array of strings", None),
            }
            command = Some(v);
        }
        Some(other) => c.fail(
            "driver.command",
            other,
            "must be a non-empty string (the driver's program)",
            None,
        ),
        None => c.fail(
            "driver.command",
            "(missing)",
            "is required in [driver]: the program that replaces the plant process",
            None,
        ),
    }
    (command, c.errors)
}

//! Scenarios: the file as written ([`file`]), where it comes from
//! ([`load`]), its rules checked section by section ([`validate`]) into a
//! [`Scenario`] whose every value obeys its rule, and what a machine makes of
//! it ([`machine`]: checked when a process starts, never by `validate`, so a
//! file is valid or not whatever machine reads it).

mod error;
mod file;
mod load;
pub mod machine;
mod sections;
mod validate;

pub use error::{FieldError, ScenarioError};
pub use file::{
    ActuationSpec, BoundsSection, ControllerSection, LawKind, LinkSection, OutputSection,
    OverrunPolicy, PlantSection, ScenarioFile,
};
pub use validate::tau_star_warning;

use serde::Serialize;

use crate::control::LawConfig;
use crate::plant::PaperModel;
use crate::theory::{self, Divisions};
use crate::timing::rt::RtKnobs;
use crate::timing::wait::WaitKind;

/// The shipped scenarios (`scenarios/*.toml`), built in.
pub const BUILTIN: [(&str, &str); 9] = [
    ("samg1", include_str!("../../../scenarios/samg1.toml")),
    ("samg1-rt", include_str!("../../../scenarios/samg1-rt.toml")),
    ("lvb-rt", include_str!("../../../scenarios/lvb-rt.toml")),
    (
        "tau-star-insufficient",
        include_str!("../../../scenarios/tau-star-insufficient.toml"),
    ),
    ("pert", include_str!("../../../scenarios/pert.toml")),
    ("lvb-bfa", include_str!("../../../scenarios/lvb-bfa.toml")),
    (
        "lvb-linear",
        include_str!("../../../scenarios/lvb-linear.toml"),
    ),
    ("ic-0.201", include_str!("../../../scenarios/ic-0.201.toml")),
    ("ic-201", include_str!("../../../scenarios/ic-201.toml")),
];

/// The longest scenario name: run folders are `<name>-<time>-<pid>` and
/// run ids keep 24 characters of it; 64 keeps every file name far below
/// the file system's 255.
pub const MAX_NAME_LEN: usize = 64;

/// The most plant steps any time of a scenario may span (its duration,
/// `tau`, `tau*`, the deadline offset, the watchdog's wait, a fault's
/// size): sums of a few such counts stay far below `u64::MAX` (1.8e19).
pub const MAX_STEPS: f64 = 1e13;

/// The longest any time of a scenario may be, seconds (about 31 years):
/// in nanoseconds it is at most 1e18, so a monotonic clock's reading plus a
/// few such times stays below `u64::MAX` (1.8e19) and every conversion of
/// it to nanoseconds fits.
pub const MAX_SECONDS: f64 = 1e9;

/// A time of the scenario in whole nanoseconds: `None` unless `seconds` is
/// finite, `>= 0` and at most [`MAX_SECONDS`] (which validation holds every
/// time of a valid scenario to), so the conversion never saturates or wraps.
pub fn ns_of(seconds: f64) -> Option<u64> {
    if !(seconds.is_finite() && (0.0..=MAX_SECONDS).contains(&seconds)) {
        return None;
    }
    // Bounded above: at most 1e18 < u64::MAX, exact in the conversion.
    Some((seconds * 1e9).round() as u64)
}

/// Default plant step: the paper's 1 us.
pub const DEFAULT_H: f64 = 1e-6;
/// Default number of points kept in `trajectory.csv`.
pub const DEFAULT_TRAJECTORY_POINTS: u64 = 20_000;

/// When a command takes effect, validated.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(tag = "at", rename_all = "lowercase")]
pub enum Actuation {
    /// On arrival (lockstep: at its sample, plus any injected delay).
    #[default]
    Arrival,
    /// At `offset_steps` plant steps after its sample.
    Deadline {
        /// The offset `D`, plant steps.
        offset_steps: u64,
    },
}

impl Actuation {
    /// The fixed delay it adds to every command, plant steps.
    pub fn offset_steps(&self) -> u64 {
        match *self {
            Actuation::Arrival => 0,
            Actuation::Deadline { offset_steps } => offset_steps,
        }
    }
}

/// The theory's constants of a scenario (declared or derived from the model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bounds {
    /// Lower input-gain bound.
    pub g1: f64,
    /// Upper input-gain bound.
    pub g2: f64,
    /// Disturbance bound.
    pub dbar: f64,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Simulated duration, seconds.
    pub duration: f64,
    /// Law and its parameters.
    pub law: LawConfig,
    /// Barrier half-width.
    pub eps: f64,
    /// Actuator capacity, if given.
    pub c1: Option<f64>,
    /// Sampling period, seconds.
    pub tau: f64,
    /// The plant model.
    pub plant: PaperModel,
    /// The theory's bounds.
    pub bounds: Bounds,
    /// `tau / h`, exact.
    pub steps_per_sample: u64,
    /// `round(duration / h)`.
    pub total_steps: u64,
    /// Number of samples: `ceil(total_steps / steps_per_sample)`.
    pub samples: u64,
    /// Points kept in `trajectory.csv`.
    pub trajectory_points: u64,
    /// Core for the controller process.
    pub controller_core: Option<usize>,
    /// Core for the plant process.
    pub plant_core: Option<usize>,
    /// Realtime knobs of the controller.
    pub controller_rt: RtKnobs,
    /// Realtime knobs of the plant.
    pub plant_rt: RtKnobs,
    /// Realtime wait strategy of the controller.
    pub wait: WaitKind,
    /// Hybrid spin margin, ns (None: calibrate).
    pub hybrid_margin_ns: Option<u64>,
    /// Realtime overrun policy.
    pub overrun: OverrunPolicy,
    /// Realtime: plant publishes every this many steps.
    pub publish_every: u64,
    /// The safe command.
    pub safe_command: f64,
    /// Realtime watchdog: periods without a command before the safe command.
    pub watchdog_periods: u64,
    /// When commands take effect.
    pub actuation: Actuation,
    /// Injected timing faults.
    pub faults: crate::faults::FaultsSection,
    /// The external driver's command line, when the scenario names one.
    pub driver_command: Option<Vec<String>>,
    /// How the state travels between the processes (`[link] state`).
    pub state_link: crate::transport::StateLink,
    /// The external controller's command line, when the scenario names one.
    pub controller_command: Option<Vec<String>>,
    /// Warnings: the run is allowed but a guarantee is void.
    pub warnings: Vec<String>,
    /// A user's controller's own sampling bound ([`Scenario::declared_by`]),
    /// in place of the paper's `tau*`.
    pub declared_tau_star: Option<f64>,
    /// The file as given, for the run folder's copy.
    #[serde(skip)]
    pub file: ScenarioFile,
}

impl Scenario {
    /// The realtime concerns of this scenario's file: what a realtime run
    /// of it will lose or share on any machine (printed by `run --mode
    /// realtime`, `soak` and `check`; none of them make the run invalid).
    /// This machine's own are [`machine::check`]'s.
    pub fn realtime_warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if let (Some(p), Some(c)) = (self.plant_core, self.controller_core) {
            if p == c {
                w.push(format!(
                    "plant.core = controller.core = {p}: both processes on one core; the plant spins, so the controller runs only when the scheduler preempts it and most periods will be missed"
                ));
            }
        }
        let rate = 1.0 / self.tau;
        if rate > REALTIME_ROWS_PER_SECOND {
            w.push(format!(
                "controller.tau = {} s is {:.0} samples/s, each a row of samples.csv and timing.csv written by a thread on the controller's core; above about {REALTIME_ROWS_PER_SECOND:.0} rows/s (tau < {:.0} us) the writers fall behind and realtime drops most rows (counted in recorders), and the controller's wake-ups alone take much of each period",
                self.tau,
                rate,
                1e6 / REALTIME_ROWS_PER_SECOND
            ));
        }
        w
    }

    /// The divisions, when `c1` is known.
    pub fn divisions(&self) -> Option<Divisions> {
        self.c1
            .map(|c1| Divisions::new(self.eps, c1, self.bounds.dbar))
    }

    /// `tau* = eps/(g2 c1 + 1)^2`, when `c1` is known; a user's
    /// controller's declared bound instead, when it declared one.
    pub fn tau_star(&self) -> Option<f64> {
        self.declared_tau_star.or_else(|| {
            self.c1
                .map(|c1| theory::tau_star(self.eps, c1, self.bounds.g2))
        })
    }

    /// This scenario as a user's controller declares it: its sets (the
    /// barrier's `eps`, and the paper's divisions for its `c1`) are the
    /// ones watched, its sampling bound the `tau*` the timing is held
    /// against (none declared: the scenario's own, if any).
    pub fn declared_by(&self, d: tauguard_core::control::Declaration) -> Scenario {
        use tauguard_core::control::Claim;
        let mut s = self.clone();
        match d.claim {
            Claim::None => {}
            Claim::Barrier { eps } => {
                s.eps = eps;
                s.c1 = None;
            }
            Claim::Divisions { eps, c1 } => {
                s.eps = eps;
                s.c1 = Some(c1);
            }
        }
        s.declared_tau_star = d.tau_star.or(s.declared_tau_star);
        s
    }

    /// The scenario as TOML, for the run folder.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.file).unwrap_or_default()
    }

    /// The same scenario with the state on `state`, revalidated (a
    /// blackboard is refused where a foreign process takes part).
    pub fn with_state_link(
        &self,
        state: crate::transport::StateLink,
    ) -> Result<Scenario, Vec<FieldError>> {
        let mut f = self.file.clone();
        f.link.state = Some(state);
        let mut s = f.validate()?;
        s.declared_tau_star = self.declared_tau_star;
        Ok(s)
    }

    /// The seeded fault plan (sizes relative to `tau*`).
    pub fn fault_plan(&self) -> crate::faults::FaultPlan {
        match self.tau_star() {
            Some(ts) if self.faults.any() => {
                crate::faults::FaultPlan::new(self.faults, ts / self.plant.h)
            }
            _ => crate::faults::FaultPlan::none(),
        }
    }

    /// The core for housekeeping threads (recorders) of both processes:
    /// the controller's core (the controller sleeps most of each period),
    /// else any core but the plant's.
    pub fn housekeeping_core(&self) -> Option<usize> {
        self.controller_core.or_else(|| {
            let plant = self.plant_core?;
            crate::timing::available_cores()
                .into_iter()
                .find(|&c| c != plant)
        })
    }

    /// `tau` in whole nanoseconds. Validation holds every time of a
    /// scenario to [`MAX_SECONDS`], so this is exact; a scenario built by
    /// hand past it saturates instead of wrapping.
    pub fn tau_ns(&self) -> u64 {
        ns_of(self.tau).unwrap_or(u64::MAX)
    }

    /// The plant step `h` in whole nanoseconds (as [`Scenario::tau_ns`]).
    pub fn h_ns(&self) -> u64 {
        ns_of(self.plant.h).unwrap_or(u64::MAX)
    }

    /// The duration in whole nanoseconds (as [`Scenario::tau_ns`]).
    pub fn duration_ns(&self) -> u64 {
        ns_of(self.duration).unwrap_or(u64::MAX)
    }

    /// The watchdog's wait, plant steps: `watchdog_periods` periods
    /// (validation holds it to [`MAX_STEPS`]; saturating past it).
    pub fn watchdog_steps(&self) -> u64 {
        self.watchdog_periods.saturating_mul(self.steps_per_sample)
    }

    /// Plant steps held by sample `k` (the last one may be short).
    pub fn steps_in_sample(&self, k: u64) -> u64 {
        let start = k.saturating_mul(self.steps_per_sample);
        self.steps_per_sample
            .min(self.total_steps.saturating_sub(start))
    }
}

/// The sample rate above which a realtime run's writers fall behind on a
/// small machine (a 2-core VM; `tau = h` drops most rows there).
pub const REALTIME_ROWS_PER_SECOND: f64 = 50_000.0;

#[cfg(test)]
mod tests {
    use super::*;

    const SAMG1: &str = r#"
name = "samg1"
duration = 5.0
[controller]
law = "bfa"
eps = 0.01
c1 = 5.0
tau = 1.38e-4
[plant]
x0 = 0.005
gain = { kind = "switching", g1 = 1.0, g2 = 1.5 }
disturbance = { kind = "paper", dbar = 4.4 }
"#;

    fn invalid(text: &str) -> Vec<FieldError> {
        match Scenario::parse(text, "t") {
            Err(ScenarioError::Invalid { errors, .. }) => errors,
            other => panic!("expected Invalid, got {other:?}"),
        }
    }

    #[test]
    fn samg1_parses() {
        let s = Scenario::parse(SAMG1, "t").unwrap();
        assert_eq!(s.steps_per_sample, 138);
        assert_eq!(s.total_steps, 5_000_000);
        assert_eq!(s.samples, 5_000_000u64.div_ceil(138));
        assert_eq!(
            s.bounds,
            Bounds {
                g1: 1.0,
                g2: 1.5,
                dbar: 4.4
            }
        );
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        assert!((s.tau_star().unwrap() - 1.3841e-4).abs() < 1e-8);
        assert_eq!(s.steps_in_sample(s.samples - 1), 5_000_000 % 138);
    }

    #[test]
    fn every_builtin_scenario_is_valid() {
        for (name, _) in BUILTIN {
            let s = Scenario::builtin(name).unwrap_or_else(|| panic!("{name}"));
            assert_eq!(s.name, name);
        }
        assert!(Scenario::builtin("nope").is_none());
    }

    #[test]
    fn tau_not_multiple_of_h() {
        let e = invalid(&SAMG1.replace("1.38e-4", "1.385e-4"));
        assert_eq!(e[0].field, "controller.tau");
        assert!(
            e[0].rule.contains("whole number of plant steps"),
            "{}",
            e[0].rule
        );
    }

    #[test]
    fn dbar_above_c1_names_assumption() {
        let e = invalid(&SAMG1.replace("dbar = 4.4", "dbar = 5.5"));
        assert!(e[0].to_string().contains("Assumption 3"), "{}", e[0]);
        assert!(e[0].to_string().contains("5.5"));
    }

    #[test]
    fn the_state_link_is_publish_subscribe_unless_asked_and_round_trips() {
        let s = Scenario::parse(SAMG1, "t").unwrap();
        assert_eq!(s.state_link, crate::transport::StateLink::PublishSubscribe);
        assert!(!s.to_toml().contains("[link]"), "{}", s.to_toml());
        let board = format!("{SAMG1}[link]\nstate = \"blackboard\"\n");
        let s = Scenario::parse(&board, "t").unwrap();
        assert_eq!(s.state_link, crate::transport::StateLink::Blackboard);
        let again = Scenario::parse(&s.to_toml(), "t").unwrap();
        assert_eq!(again.state_link, crate::transport::StateLink::Blackboard);
        let r = Scenario::parse(&format!("{SAMG1}[link]\nstate = \"mailbox\"\n"), "t");
        assert!(matches!(r, Err(ScenarioError::Parse { .. })), "{r:?}");
    }

    #[test]
    fn a_blackboard_state_link_is_refused_with_a_foreign_process() {
        let board = "[link]\nstate = \"blackboard\"\n";
        let driver = format!("{SAMG1}{board}[driver]\ncommand = \"my-driver\"\n");
        let e = invalid(&driver);
        assert_eq!(e[0].field, "link.state", "{e:?}");
        assert!(e[0].rule.contains("[driver]"), "{}", e[0]);
        let ctl = SAMG1.replace("law = \"bfa\"", "law = \"bfa\"\ncommand = \"python3\"");
        let e = invalid(&format!("{ctl}{board}"));
        assert_eq!(e[0].field, "link.state", "{e:?}");
        assert!(e[0].rule.contains("controller.command"), "{}", e[0]);
    }

    #[test]
    fn tau_above_tau_star_is_a_loud_warning() {
        let s = Scenario::parse(&SAMG1.replace("1.38e-4", "1e-3"), "t").unwrap();
        assert!(s.warnings.iter().any(|w| w.contains("GUARANTEE IS VOID")));
    }

    /// Issue 24 item 9: a value whose steps or nanoseconds would pass
    /// `u64::MAX` wrapped silently in a release build (a stretch of 2e17
    /// tau* wrapped every hold to 137 steps and ended HELD; a watchdog of
    /// 2^57 periods wrapped to 0 and engaged 1838 times in 0.5 s; an
    /// offset of 1e20 s passed `check`). Each is refused, naming the field.
    #[test]
    fn a_time_past_the_run_s_64_bit_counters_is_refused_naming_field_value_and_rule() {
        let faults = format!("{SAMG1}[faults]\nstretch = {{ every = 1, by = 2e17 }}\n");
        let e = invalid(&faults);
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(e[0].field, "faults.stretch.by");
        assert_eq!(e[0].value, "200000000000000000");
        assert!(e[0].rule.contains("1e13 plant steps"), "{}", e[0]);
        let e = invalid(&format!(
            "{SAMG1}[faults]\ndelay = {{ every = 1, by = 0.1, by_max = 1e300 }}\n"
        ));
        assert_eq!(e[0].field, "faults.delay.by_max", "{e:?}");
        // The largest stretch that fits is accepted.
        let ok = format!("{SAMG1}[faults]\nstretch = {{ every = 1, by = 1e3 }}\n");
        Scenario::parse(&ok, "t").unwrap();

        let wd = SAMG1.replace(
            "x0 = 0.005",
            "x0 = 0.005\nwatchdog_periods = 144115188075855872",
        );
        let e = invalid(&wd.replace("1.38e-4", "1.28e-4"));
        assert_eq!(e[0].field, "plant.watchdog_periods", "{e:?}");
        assert_eq!(e[0].value, "144115188075855872");

        let off = SAMG1.replace(
            "x0 = 0.005",
            "x0 = 0.005\nactuation = { at = \"deadline\", offset = 1e20 }",
        );
        let e = invalid(&off);
        assert_eq!(e[0].field, "plant.actuation.offset", "{e:?}");
        assert!(e[0].rule.contains("64 bits"), "{}", e[0]);
        // An offset that fits but outlasts the run does nothing either.
        let e = invalid(&off.replace("1e20", "6.0"));
        assert_eq!(e[0].field, "plant.actuation.offset", "{e:?}");
        assert!(e[0].rule.contains("shorter than the run"), "{}", e[0]);

        for (field, text) in [
            (
                "controller.tau",
                SAMG1.replace("tau = 1.38e-4", "tau = 1e12"),
            ),
            (
                "duration",
                SAMG1
                    .replace("duration = 5.0", "duration = 1e10\n")
                    .replace("x0 = 0.005", "x0 = 0.005\nh = 1.0"),
            ),
        ] {
            let e = invalid(&text);
            assert!(e.iter().any(|e| e.field == field), "{field}: {e:?}");
        }
    }

    /// Issue 24 item 20: `actuation = { at = "arrival", offset = 2e-5 }`
    /// ignored the offset; a field that does nothing is refused.
    #[test]
    fn an_offset_with_arrival_actuation_is_refused() {
        let text = SAMG1.replace(
            "x0 = 0.005",
            "x0 = 0.005\nactuation = { at = \"arrival\", offset = 2e-5 }",
        );
        let e = invalid(&text);
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(e[0].field, "plant.actuation.offset");
        assert!(e[0].rule.contains("deadline"), "{}", e[0]);
        let plain = SAMG1.replace("x0 = 0.005", "x0 = 0.005\nactuation = { at = \"arrival\" }");
        let s = Scenario::parse(&plain, "t").unwrap();
        assert_eq!(s.actuation, Actuation::Arrival);
        assert!(s.to_toml().contains("at = \"arrival\""), "{}", s.to_toml());
        assert!(!s.to_toml().contains("offset"), "{}", s.to_toml());
        let r = Scenario::parse(
            &SAMG1.replace(
                "x0 = 0.005",
                "x0 = 0.005\nactuation = { at = \"arrival\", of = 1 }",
            ),
            "t",
        );
        assert!(matches!(r, Err(ScenarioError::Parse { .. })), "{r:?}");
    }

    #[test]
    fn ns_of_converts_only_what_fits() {
        assert_eq!(ns_of(1.38e-4), Some(138_000));
        assert_eq!(ns_of(MAX_SECONDS), Some(1_000_000_000_000_000_000));
        for bad in [f64::NAN, f64::INFINITY, -1.0, 2e9, 1e300] {
            assert_eq!(ns_of(bad), None, "{bad}");
        }
    }

    #[test]
    fn unknown_field_is_a_parse_error() {
        let r = Scenario::parse(&SAMG1.replace("x0 = 0.005", "x0 = 0.005\nxo = 1"), "t");
        match r {
            Err(ScenarioError::Parse { message, .. }) => {
                assert!(message.contains("xo"), "{message}")
            }
            other => panic!("{other:?}"),
        }
    }
}

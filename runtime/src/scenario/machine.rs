//! What a scenario asks of the machine it runs on (the cores it pins to),
//! checked when a process starts and by the launcher before it starts one,
//! never by `validate`: a file is valid or not whatever machine reads it.
//! (The real-time knobs a scenario requires are tried at start too:
//! [`crate::shell::realtime_setup`], exit 8.)

use super::{FieldError, Scenario};

/// What this machine makes of a scenario.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MachineCheck {
    /// The cores this machine has online (empty: unknown).
    pub cores: Vec<usize>,
    /// What a process of the scenario refuses at its start here.
    pub refused: Vec<FieldError>,
    /// What a realtime run here will share or lose (the run is allowed).
    pub warnings: Vec<String>,
}

impl MachineCheck {
    /// Nothing is refused.
    pub fn ok(&self) -> bool {
        self.refused.is_empty()
    }
}

/// `scn` on this machine.
pub fn check(scn: &Scenario) -> MachineCheck {
    check_on(scn, &crate::timing::available_cores())
}

/// `scn` on a machine with `cores` online (empty: unknown, nothing refused).
pub fn check_on(scn: &Scenario, cores: &[usize]) -> MachineCheck {
    let refused = [
        ("controller.core", scn.controller_core),
        ("plant.core", scn.plant_core),
    ]
    .into_iter()
    .filter_map(|(field, core)| core_on(field, core, cores).err())
    .collect();
    let mut warnings = Vec::new();
    if !cores.is_empty() && cores.len() < 2 {
        warnings.push(format!(
            "this machine gives the run {} core: the spinning plant and the controller share it",
            cores.len()
        ));
    }
    MachineCheck {
        cores: cores.to_vec(),
        refused,
        warnings,
    }
}

/// The core a scenario's `field` asks for is one of `cores` (none asked,
/// or the machine's cores unknown: nothing to refuse).
pub fn core_on(field: &str, core: Option<usize>, cores: &[usize]) -> Result<(), FieldError> {
    match core {
        Some(core) if !cores.is_empty() && !cores.contains(&core) => Err(FieldError {
            field: field.to_string(),
            value: core.to_string(),
            rule: format!("must be a core this machine has (available: {cores:?})"),
            assumption: None,
        }),
        _ => Ok(()),
    }
}

/// At a process's start: the core its own `field` asks for is one this
/// machine has.
pub fn require_core(field: &str, core: Option<usize>) -> Result<(), FieldError> {
    core_on(field, core, &crate::timing::available_cores())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_core_the_machine_lacks_is_refused_naming_field_value_and_rule() {
        let text = super::super::BUILTIN[0]
            .1
            .replacen("core = 1\n", "core = 64\n", 1);
        assert!(text.contains("core = 64"), "samg1 pins the controller");
        // The file is valid whatever machine reads it...
        let scn = Scenario::parse(&text, "t").expect("valid on every machine");
        assert_eq!(scn.controller_core, Some(64));
        // ...and a two-core machine refuses it, naming the field.
        let m = check_on(&scn, &[0, 1]);
        assert!(!m.ok());
        assert_eq!(m.refused.len(), 1, "{:?}", m.refused);
        assert_eq!(
            m.refused[0].to_string(),
            "controller.core = 64: must be a core this machine has (available: [0, 1])"
        );
        // A machine with that core, or one whose cores are unknown, takes it.
        let big: Vec<usize> = (0..=64).collect();
        assert!(check_on(&scn, &big).ok());
        assert!(check_on(&scn, &[]).ok());
    }

    #[test]
    fn one_core_is_a_warning_not_a_refusal() {
        let scn = Scenario::builtin("samg1").unwrap();
        let m = check_on(
            &Scenario {
                controller_core: None,
                plant_core: None,
                ..scn
            },
            &[0],
        );
        assert!(m.ok());
        assert!(
            m.warnings[0].contains("gives the run 1 core"),
            "{:?}",
            m.warnings
        );
    }
}

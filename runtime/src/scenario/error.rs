//! What a rejected scenario says: one [`FieldError`] per broken rule (the
//! field, the value, the rule, the paper's assumption), and [`ScenarioError`].

use std::fmt;

/// One rejected value (as `--json`'s error documents list it too).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct FieldError {
    /// Dotted path of the field, e.g. `controller.tau`.
    pub field: String,
    /// The value as given.
    pub value: String,
    /// The rule it breaks.
    pub rule: String,
    /// The paper's assumption behind the rule, if any.
    pub assumption: Option<String>,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.field, self.value, self.rule)?;
        if let Some(a) = &self.assumption {
            write!(f, " (breaks {a})")?;
        }
        Ok(())
    }
}

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {cause}")]
    Read {
        /// The path.
        path: String,
        /// The I/O error (in the message; not chained, so it prints once).
        cause: std::io::Error,
    },
    /// The TOML is malformed, a field is missing, unknown or has the wrong type.
    #[error("scenario {path} is not valid TOML for a scenario: {message}")]
    Parse {
        /// The path (or `<string>`).
        path: String,
        /// toml's message, which names the field and line.
        message: String,
    },
    /// Values break their rules.
    #[error("scenario {path} has {} invalid value(s):\n{}", .errors.len(), list(.errors))]
    Invalid {
        /// The path (or `<string>`).
        path: String,
        /// Every broken rule.
        errors: Vec<FieldError>,
    },
}

fn list(errors: &[FieldError]) -> String {
    errors
        .iter()
        .map(|e| format!("  - {e}"))
        .collect::<Vec<_>>()
        .join("\n")
}

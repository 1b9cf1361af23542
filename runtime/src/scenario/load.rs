//! Where a scenario comes from: a file, a shipped scenario's name, or either
//! with `--set` overrides applied to its TOML before validation.

use std::path::Path;

use super::{Scenario, ScenarioError, ScenarioFile, BUILTIN};

impl Scenario {
    /// Read and validate a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ScenarioError::Read {
            path: path.display().to_string(),
            cause,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate scenario TOML; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        file.validate().map_err(|errors| ScenarioError::Invalid {
            path: origin.to_string(),
            errors,
        })
    }

    /// A scenario argument: a file, or the name of a shipped scenario
    /// (`samg1`, `pert`, ...).
    pub fn from_arg(arg: &Path) -> Result<Scenario, ScenarioError> {
        if !arg.exists() {
            if let Some(name) = arg.to_str() {
                if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name) {
                    return Scenario::parse(text, &format!("built-in {name}"));
                }
            }
            if arg.extension().is_none() {
                let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
                return Err(ScenarioError::Read {
                    path: arg.display().to_string(),
                    cause: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        format!(
                            "no such file and no built-in scenario of that name (built in: {})",
                            names.join(", ")
                        ),
                    ),
                });
            }
        }
        Scenario::load(arg)
    }

    /// A scenario argument (as [`Scenario::from_arg`]) with `overrides`
    /// applied to its TOML before validation: each `(dotted.path, value)`
    /// sets one field (tables on the path are created), the value read as
    /// TOML (`1e-4`, `true`, `"bfa"`, `{ kind = "zero" }`) or, when it is
    /// not TOML, as a string. The result is validated like a file; errors
    /// name the overrides.
    pub fn from_arg_with(
        arg: &Path,
        overrides: &[(String, String)],
    ) -> Result<Scenario, ScenarioError> {
        if overrides.is_empty() {
            return Self::from_arg(arg);
        }
        let (text, origin) = Self::text_of(arg)?;
        let shown: Vec<String> = overrides
            .iter()
            .map(|(k, v)| format!("--set {k}={v}"))
            .collect();
        let origin = format!("{origin} with {}", shown.join(" "));
        let parse_err = |message: String| ScenarioError::Parse {
            path: origin.clone(),
            message,
        };
        let mut table: toml::Table = toml::from_str(&text).map_err(|e| parse_err(e.to_string()))?;
        for (path, value) in overrides {
            set_dotted(&mut table, path, value).map_err(parse_err)?;
        }
        let file: ScenarioFile = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| parse_err(e.to_string()))?;
        file.validate().map_err(|errors| ScenarioError::Invalid {
            path: origin.clone(),
            errors,
        })
    }

    /// The TOML of a scenario argument and how to name it.
    fn text_of(arg: &Path) -> Result<(String, String), ScenarioError> {
        if !arg.exists() {
            if let Some((n, text)) = arg
                .to_str()
                .and_then(|name| BUILTIN.iter().find(|(n, _)| *n == name))
            {
                return Ok((text.to_string(), format!("built-in {n}")));
            }
        }
        // A file, or the error from_arg gives for neither.
        match std::fs::read_to_string(arg) {
            Ok(t) => Ok((t, arg.display().to_string())),
            Err(_) => Self::from_arg(arg).map(|s| (s.to_toml(), arg.display().to_string())),
        }
    }

    /// A scenario shipped in `scenarios/`, built into the binary.
    pub fn builtin(name: &str) -> Option<Scenario> {
        let text = BUILTIN.iter().find(|(n, _)| *n == name)?.1;
        Scenario::parse(text, &format!("built-in {name}")).ok()
    }
}

/// Set `path` (dotted) in `table` to `value` read as TOML, or as a string
/// when it is not TOML.
fn set_dotted(table: &mut toml::Table, path: &str, value: &str) -> Result<(), String> {
    let keys: Vec<&str> = path.split('.').collect();
    if path.is_empty() || keys.iter().any(|k| k.trim().is_empty()) {
        return Err(format!(
            "--set {path}={value}: the path must be dotted field names, e.g. controller.tau"
        ));
    }
    let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let mut t = table;
    for (i, k) in keys[..keys.len() - 1].iter().enumerate() {
        let entry = t
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            other => {
                return Err(format!(
                    "--set {path}={value}: {} is {other}, not a table",
                    keys[..=i].join(".")
                ))
            }
        };
    }
    t.insert(keys[keys.len() - 1].to_string(), parsed);
    Ok(())
}

//! What every input file's error says: the file, the line or key (and its
//! value) where that has a place, and what is wrong, on one line:
//!
//! ```text
//! vehicles/x.toml:12: key `body.mass_kg`: -1250 is out of range: allowed 100 to 10000
//! networks/n.toml: key `initial_soc_frac` = 1.5: must be between 0 and 1
//! cycle.csv:3: not a finite number: `NaN`
//! out/record.mf4: byte 4096: expected a ##CG block, found "\0\0\0\0"
//! ```
//!
//! Vehicle files, cycle CSVs, network files, run files and records all
//! report their errors as an [`InputError`].

pub mod calibration;

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// A 1-based line of a text file.
    Line(usize),
    /// A byte offset of a binary file.
    Byte(u64),
}

/// An input file that cannot be used. Displays as one line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError {
    pub file: PathBuf,
    /// Where in the file, if the error has a place there.
    pub place: Option<Place>,
    /// Dotted key (`battery.soc_min_frac`), where the error is about one value.
    pub key: Option<String>,
    /// The value given for `key`, where the message does not show it.
    pub value: Option<String>,
    pub message: String,
}

impl std::error::Error for InputError {}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        match self.place {
            Some(Place::Line(l)) => write!(f, ":{l}")?,
            Some(Place::Byte(b)) => write!(f, ": byte {b}")?,
            None => {}
        }
        if let Some(key) = &self.key {
            write!(f, ": key `{key}`")?;
        }
        if let Some(v) = &self.value {
            write!(f, " = {v}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl InputError {
    /// An error about the file as a whole.
    pub fn new(file: &Path, message: impl Into<String>) -> InputError {
        InputError { file: file.to_path_buf(), place: None, key: None, value: None, message: message.into() }
    }

    pub fn at_line(self, line: usize) -> InputError {
        InputError { place: Some(Place::Line(line)), ..self }
    }

    pub fn at_byte(self, byte: u64) -> InputError {
        InputError { place: Some(Place::Byte(byte)), ..self }
    }

    pub fn key(self, key: impl Into<String>) -> InputError {
        InputError { key: Some(key.into()), ..self }
    }

    /// The line, if the error is at one.
    pub fn line(&self) -> Option<usize> {
        match self.place {
            Some(Place::Line(l)) => Some(l),
            _ => None,
        }
    }

    /// The value of the key, shown as `key `k` = value`.
    pub fn value(self, value: impl fmt::Display) -> InputError {
        InputError { value: Some(value.to_string()), ..self }
    }

    /// A file that cannot be read: "no such file" or why not.
    pub fn io(file: &Path, e: &std::io::Error) -> InputError {
        let what = match e.kind() {
            std::io::ErrorKind::NotFound => "no such file".to_string(),
            _ => format!("cannot read it: {e}"),
        };
        InputError::new(file, what)
    }

    /// A TOML text that does not parse into its schema, at the line of the error.
    pub fn toml(file: &Path, text: &str, e: &toml::de::Error) -> InputError {
        let err = InputError::new(file, one_line(e.message()));
        match e.span() {
            Some(s) => err.at_line(text[..s.start.min(text.len())].matches('\n').count() + 1),
            None => err,
        }
    }

    /// The same error with its message prefixed: `what: message`.
    pub fn context(self, what: impl fmt::Display) -> InputError {
        InputError { message: format!("{what}: {}", self.message), ..self }
    }
}

/// A message on one line (TOML's messages can span several).
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Reads a TOML file into its schema (unknown keys are the schema's to
/// refuse): an empty file, a missing one and a parse error each say so.
pub fn load_toml<T: serde::de::DeserializeOwned>(path: &Path, empty_hint: &str) -> Result<T, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::io(path, &e))?;
    parse_toml(&text, path, empty_hint)
}

/// Parses TOML text into its schema; `path` is used in messages.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, path: &Path, empty_hint: &str) -> Result<T, InputError> {
    if text.trim().is_empty() {
        return Err(InputError::new(path, format!("the file is empty; {empty_hint}")));
    }
    toml::from_str(text).map_err(|e| {
        let err = InputError::toml(path, text, &e);
        match other_format(text, path) {
            Some(what) => {
                let message = format!(
                    "{}; this file looks like {what}, and these files are TOML (`key = value` lines under `[table]` \
                     headers: see vehicles/ and networks/ for examples)",
                    err.message
                );
                InputError { message, ..err }
            }
            None => err,
        }
    })
}

/// What a file that is not TOML looks like, by its name or its first
/// character: JSON or YAML.
fn other_format(text: &str, path: &Path) -> Option<&'static str> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    let first = text.trim_start().chars().next();
    match (ext.as_deref(), first) {
        (Some("json"), _) | (_, Some('{')) => Some("JSON"),
        (Some("yaml" | "yml"), _) => Some("YAML"),
        _ if text.trim_start().starts_with("---") => Some("YAML"),
        _ => None,
    }
}

/// A unit's parameters (`[units.UNIT.params]`) that cannot be used. Each
/// displays as the one line a user sees, naming the table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The table does not parse: an unknown key, a value of the wrong type.
    #[error("[units.{unit}.params]: {message}")]
    Table { unit: String, message: String },
    /// A value outside what the parameter allows.
    #[error("[units.{unit}.params] {key} = {value}: allowed {allowed}")]
    Range { unit: String, key: String, value: f64, allowed: String },
}

impl ParamError {
    /// `unit`'s `key` = `value`, which allows only `allowed` ("0 to 1").
    pub fn range(unit: &str, key: &str, value: f64, allowed: impl Into<String>) -> ParamError {
        ParamError::Range { unit: unit.into(), key: key.into(), value, allowed: allowed.into() }
    }
}

/// Parses a unit's parameter table (`[units.UNIT.params]` of a network
/// file) into its typed parameters; unknown keys are errors, as everywhere.
/// The error names the table.
pub fn params<T: serde::de::DeserializeOwned>(unit: &str, table: &toml::Table) -> Result<T, ParamError> {
    T::deserialize(toml::Value::Table(table.clone()))
        .map_err(|e| ParamError::Table { unit: unit.into(), message: one_line(e.message()) })
}

/// Checks one parameter of `[units.UNIT.params]`: finite and within `lo`
/// (excluded when `above_lo`) to `hi`; the error names it, its value and the range.
pub fn param_in(unit: &str, key: &str, v: f64, (lo, hi): (f64, f64), above_lo: bool) -> Result<(), ParamError> {
    let low_ok = if above_lo { v > lo } else { v >= lo };
    if v.is_finite() && low_ok && v <= hi {
        return Ok(());
    }
    let above = if above_lo { "above " } else { "" };
    Err(ParamError::range(unit, key, v, format!("{above}{lo} to {hi}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_json_or_yaml_file_is_told_these_files_are_toml() {
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)]
        struct V {
            body: toml::Table,
        }
        let json = "{\n  \"body\": { \"mass_kg\": 1500 }\n}\n";
        for (text, name, what) in [
            (json, "prius.json", "JSON"),
            (json, "prius.toml", "JSON"),
            ("body:\n  mass_kg: 1500\n", "prius.yaml", "YAML"),
        ] {
            let e = parse_toml::<V>(text, Path::new(name), "hint").unwrap_err().to_string();
            assert!(e.contains(&format!("looks like {what}, and these files are TOML")), "{e}");
        }
        // a TOML file with a mistake gets no such word
        let e = parse_toml::<V>("[body\nmass_kg = 1\n", Path::new("v.toml"), "hint").unwrap_err().to_string();
        assert!(!e.contains("looks like"), "{e}");
    }

    #[test]
    fn one_line_with_every_place() {
        let p = Path::new("n.toml");
        assert_eq!(InputError::new(p, "the file is empty").to_string(), "n.toml: the file is empty");
        let e = InputError::new(p, "must be between 0 and 1").key("initial_soc_frac").value(1.5);
        assert_eq!(e.to_string(), "n.toml: key `initial_soc_frac` = 1.5: must be between 0 and 1");
        assert_eq!(InputError::new(p, "x").at_line(3).key("a.b").to_string(), "n.toml:3: key `a.b`: x");
        assert_eq!(InputError::new(p, "short").at_byte(64).to_string(), "n.toml: byte 64: short");
    }

    #[test]
    fn toml_errors_name_their_line_and_missing_files_say_so() {
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct S {
            a: f64,
        }
        let p = Path::new("s.toml");
        let e = parse_toml::<S>("a = 1.0\nb = 2\n", p, "").unwrap_err();
        assert_eq!(e.line(), Some(2), "{e}");
        assert!(e.to_string().contains("unknown field `b`"), "{e}");
        assert!(!e.message.contains('\n'));
        let e = parse_toml::<S>("  \n", p, "it needs `a`").unwrap_err();
        assert_eq!(e.to_string(), "s.toml: the file is empty; it needs `a`");
        let e = load_toml::<S>(Path::new("/no/such/s.toml"), "").unwrap_err();
        assert_eq!(e.to_string(), "/no/such/s.toml: no such file");
        let bad: Result<S, ParamError> = params("hvc_ecu", &toml::from_str("z = 1").unwrap());
        assert!(bad.unwrap_err().to_string().starts_with("[units.hvc_ecu.params]: unknown field `z`"));
        assert!(param_in("u", "k", 0.5, (0.0, 1.0), true).is_ok());
        assert_eq!(
            param_in("u", "k", 0.0, (0.0, 1.0), true).unwrap_err().to_string(),
            "[units.u.params] k = 0: allowed above 0 to 1"
        );
        assert!(param_in("u", "k", 0.0, (0.0, 1.0), false).is_ok());
        assert!(param_in("u", "k", f64::NAN, (0.0, 1.0), false).is_err());
    }
}

//! Network files: which vehicle, cycle and run settings a network uses.
//!
//! ```toml
//! vehicle = "../vehicles/seed-2013.toml"   # relative to this file
//! cycle = "udds"                           # built in, or a CSV path relative to this file
//! initial_soc_frac = 0.65
//! duration_s = 1369.0                      # optional: default the cycle's length
//! raster_ms = 10                           # optional: record every 10th tick
//! ```
//!
//! Unknown keys are errors.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NetworkFile {
    /// Vehicle file, relative to the network file.
    pub vehicle: String,
    /// `udds`, or a cycle CSV relative to the network file.
    pub cycle: String,
    pub initial_soc_frac: f64,
    pub duration_s: Option<f64>,
    pub raster_ms: Option<u64>,
    pub description: Option<String>,
}

/// A network file that cannot be used. Displays as one line.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub message: String,
}

impl std::error::Error for NetworkError {}

impl fmt::Display for NetworkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}: {}", self.file.display(), self.message),
            None => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}

/// A loaded network: the file's values, with paths resolved.
#[derive(Debug, Clone)]
pub struct Network {
    pub path: PathBuf,
    pub file: NetworkFile,
    pub vehicle_path: PathBuf,
    /// `udds` or a resolved path.
    pub cycle: String,
}

impl Network {
    pub fn load(path: &Path) -> Result<Network, NetworkError> {
        let fail = |line, message: String| NetworkError { file: path.to_path_buf(), line, message };
        let text = std::fs::read_to_string(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => fail(None, "no such file".into()),
            _ => fail(None, format!("cannot read it: {e}")),
        })?;
        if text.trim().is_empty() {
            return Err(fail(
                None,
                "the file is empty; a network needs `vehicle`, `cycle` and `initial_soc_frac`".into(),
            ));
        }
        let file: NetworkFile = toml::from_str(&text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            fail(line, e.message().split_whitespace().collect::<Vec<_>>().join(" "))
        })?;
        if !(file.initial_soc_frac.is_finite() && (0.0..=1.0).contains(&file.initial_soc_frac)) {
            return Err(fail(
                None,
                format!("key `initial_soc_frac` = {}: must be between 0 and 1", file.initial_soc_frac),
            ));
        }
        if let Some(d) = file.duration_s
            && !(d.is_finite() && d > 0.0)
        {
            return Err(fail(None, format!("key `duration_s` = {d}: must be a positive number of seconds")));
        }
        if let Some(r) = file.raster_ms
            && r == 0
        {
            return Err(fail(None, "key `raster_ms` = 0: must be at least 1 (1 records every tick)".into()));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let vehicle_path = base.join(&file.vehicle);
        let cycle = if file.cycle.eq_ignore_ascii_case("udds") {
            "udds".to_string()
        } else {
            base.join(&file.cycle).to_string_lossy().into_owned()
        };
        Ok(Network { path: path.to_path_buf(), file, vehicle_path, cycle })
    }
}

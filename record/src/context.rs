//! What a record says about the run that made it, so that a unit can be
//! replayed from the record alone: the interface, the raster, the vehicle
//! file's text, the cycle, the initial SOC and every unit's parameters.
//! Stored as TOML in the MDF header comment's `<common_properties>`
//! (property [`RunContext::PROPERTY`]), where MDF tools show it.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

/// The run a record came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunContext {
    /// `bus::INTERFACE_HASH` of the build that wrote the record, hex.
    pub interface_hash: String,
    /// Every this many ticks (1 ms each) is a row.
    pub raster_ms: u64,
    /// Ticks the run was to last.
    pub ticks: u64,
    pub initial_soc_frac: f64,
    /// The vehicle file's path when the record was made (for display).
    pub vehicle_file: String,
    /// The vehicle file's text.
    pub vehicle_toml: String,
    /// `udds`, or the cycle CSV's file name.
    pub cycle: String,
    /// The cycle CSV's text (none for the built-in `udds`).
    pub cycle_csv: Option<String>,
    /// Every unit's `[units.UNIT.params]`, by unit name.
    pub params: BTreeMap<String, toml::Table>,
}

impl RunContext {
    /// The name of the header property that holds it.
    pub const PROPERTY: &'static str = "run_context";

    /// `None` if a build of this interface wrote the record, else what
    /// to say: `written by a build of interface X, this one is Y`.
    pub fn other_interface(&self) -> Option<String> {
        let here = format!("{:016x}", bus::INTERFACE_HASH);
        (self.interface_hash != here)
            .then(|| format!("written by a build of interface {}, this one is {here}", self.interface_hash))
    }

    /// Reads the vehicle file and (unless built in) the cycle CSV.
    pub fn gather(
        vehicle: &Path,
        cycle: &str,
        initial_soc_frac: f64,
        raster_ms: u64,
        ticks: u64,
        params: BTreeMap<String, toml::Table>,
    ) -> Result<RunContext> {
        let vehicle_toml = std::fs::read_to_string(vehicle)
            .with_context(|| format!("reading {} for the record", vehicle.display()))?;
        let (cycle, cycle_csv) = if let Some(name) = driver::cycle::built_in_name(cycle) {
            (name.to_string(), None)
        } else {
            let p = Path::new(cycle);
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {} for the record", p.display()))?;
            let name = p.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "cycle.csv".into());
            (name, Some(text))
        };
        Ok(RunContext {
            interface_hash: format!("{:016x}", bus::INTERFACE_HASH),
            raster_ms,
            ticks,
            initial_soc_frac,
            vehicle_file: vehicle.display().to_string(),
            vehicle_toml,
            cycle,
            cycle_csv,
            params,
        })
    }

    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).context("serialising the run context")
    }

    pub fn from_toml(text: &str) -> Result<RunContext, BadContext> {
        toml::from_str(text).map_err(|e| BadContext(input::one_line(e.message())))
    }

    /// The header property of a record.
    pub fn property(&self) -> Result<(String, String)> {
        Ok((RunContext::PROPERTY.to_string(), self.to_toml()?))
    }
}

/// A record's run context that does not parse: what is wrong, on one line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadContext(pub String);

impl std::fmt::Display for BadContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadContext {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_toml() {
        let mut params = BTreeMap::new();
        let mut t = toml::Table::new();
        t.insert("equivalence_factor".into(), toml::Value::Float(2.5));
        params.insert("hvc_ecu".to_string(), t);
        let c = RunContext {
            interface_hash: "0123456789abcdef".into(),
            raster_ms: 1,
            ticks: 5000,
            initial_soc_frac: 0.65,
            vehicle_file: "vehicles/x.toml".into(),
            vehicle_toml: "name = \"x\"\n# a <comment> & more\n".into(),
            cycle: "short.csv".into(),
            cycle_csv: Some("time_s,speed_mph\n0,0\n1,2\n".into()),
            params,
        };
        assert_eq!(RunContext::from_toml(&c.to_toml().unwrap()).unwrap(), c);
        assert!(RunContext::from_toml("raster_ms = 1").unwrap_err().0.contains("missing field"));
    }
}

//! A run as the figures need it: the record's signals, its summary, and the
//! vehicle and cycle it ran (from the record's run context).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use record::context::RunContext;
use record::mdf::MdfReader;
use vehicle::Vehicle;

/// The signals the figures plot.
pub const SIGNALS: &[&str] = &[
    "sensors.vehicle_speed_mps",
    "driver.ref_speed_mps",
    "hvc.engine_torque_req_nm",
    "sensors.engine_torque_nm",
    "sensors.engine_speed_radps",
    "sensors.engine_fuel_rate_gps",
    "sensors.battery_soc_frac",
    "sensors.mg1_speed_radps",
    "sensors.mg1_torque_nm",
    "sensors.mg2_speed_radps",
    "sensors.mg2_torque_nm",
    "hvc.engine_mode_enum",
    "hvc.vehicle_mode_enum",
];

/// One run.
#[derive(Debug, Clone)]
pub struct RunData {
    /// What names the run in titles and legends: vehicle, cycle, HVC build.
    pub label: String,
    pub vehicle: Vehicle,
    pub cycle: driver::Cycle,
    /// `summary.json`, as written.
    pub summary: serde_json::Value,
    pub time_s: Vec<f64>,
    /// Every signal of [`SIGNALS`], one value per record row.
    pub signals: BTreeMap<String, Vec<f64>>,
}

impl RunData {
    /// Reads `dir/record.mf4` and `dir/summary.json`.
    pub fn load(dir: &Path) -> Result<RunData> {
        let rec = dir.join("record.mf4");
        let f = MdfReader::read(&rec).map_err(|e| anyhow!("{e}"))?;
        if f.records() == 0 {
            bail!("{}: the record holds no rows: nothing to plot", rec.display());
        }
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {} (a run directory has record.mf4 and summary.json)", path.display()))?;
        let summary: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let ctx_text = f.property(RunContext::PROPERTY).ok_or_else(|| {
            anyhow!("{}: the record does not say which vehicle it ran (no run context); record it again", rec.display())
        })?;
        let ctx = RunContext::from_toml(&ctx_text).map_err(|e| anyhow!("{}: its run context: {e}", rec.display()))?;
        let vehicle = Vehicle::from_toml_str(&ctx.vehicle_toml, Path::new(&ctx.vehicle_file))
            .map_err(|e| anyhow!("{}: its vehicle: {e}", rec.display()))?;
        let cycle = match &ctx.cycle_csv {
            None => driver::Cycle::udds(),
            Some(text) => {
                let name = Path::new(&ctx.cycle).file_stem().map(|s| s.to_string_lossy().into_owned());
                driver::Cycle::parse(text, Path::new(&ctx.cycle), &name.unwrap_or_else(|| "cycle".into()))
            }
        }
        .map_err(|e| anyhow!("{}: its cycle: {e}", rec.display()))?;
        let column = |name: &str| -> Result<Vec<f64>> {
            let c = f.channel(name).ok_or_else(|| anyhow!("{}: no channel `{name}`", rec.display()))?;
            Ok((0..f.records()).map(|i| f.value(c, i)).collect())
        };
        let time_s = column("time_s")?;
        let mut signals = BTreeMap::new();
        for s in SIGNALS {
            signals.insert(s.to_string(), column(s)?);
        }
        let label = label_of(&summary, &vehicle, &cycle);
        Ok(RunData { label, vehicle, cycle, summary, time_s, signals })
    }

    /// A signal (every [`SIGNALS`] entry is there).
    pub fn get(&self, name: &str) -> &[f64] {
        self.signals.get(name).map(Vec::as_slice).unwrap_or(&[])
    }
}

/// "seed-2013, udds, hvc_ecu_ecms 0.1.0".
pub fn label_of(summary: &serde_json::Value, vehicle: &Vehicle, cycle: &driver::Cycle) -> String {
    let hvc = summary["processes"]
        .as_array()
        .and_then(|ps| ps.iter().find(|p| p["unit"] == "hvc_ecu"))
        .and_then(|p| p["build"].as_str())
        .unwrap_or("hvc_ecu");
    format!("{}, {}, {hvc}", vehicle.name(), cycle.name)
}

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

/// Signals plotted when the record has them (records of earlier builds do not).
pub const OPTIONAL_SIGNALS: &[&str] = &[
    "sensors.net_held_units_bits",
    "sensors.net_lost_units_bits",
    "sensors.vehicle_accel_mps2",
    "hvc.clutch_engage_flag",
    "sensors.clutch_engaged_flag",
];

/// One run.
#[derive(Debug, Clone)]
pub struct RunData {
    /// What names the run in titles and legends: vehicle, cycle, HVC build.
    pub label: String,
    pub vehicle: Vehicle,
    pub cycle: driver::Cycle,
    /// `summary.json`.
    pub summary: record::Summary,
    /// Whether the record was closed: an unfinished one (its run stopped
    /// or killed) holds the rows written up to then, and says so.
    pub finished: bool,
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
        let ctx_text = f.property(RunContext::PROPERTY).ok_or_else(|| {
            anyhow!("{}: the record does not say which vehicle it ran (no run context); record it again", rec.display())
        })?;
        let ctx = RunContext::from_toml(&ctx_text).map_err(|e| anyhow!("{}: its run context: {e}", rec.display()))?;
        if let Some(other) = ctx.other_interface() {
            bail!(
                "{}: {other}: its channels may mean other things here; report it with the build that wrote it",
                rec.display()
            );
        }
        let vehicle = Vehicle::from_toml_str(&ctx.vehicle_toml, Path::new(&ctx.vehicle_file))
            .map_err(|e| anyhow!("{}: its vehicle: {e}", rec.display()))?;
        let cycle = match &ctx.cycle_csv {
            None => driver::Cycle::by_name_or_path(&ctx.cycle),
            Some(text) => {
                let name = Path::new(&ctx.cycle).file_stem().map(|s| s.to_string_lossy().into_owned());
                driver::Cycle::parse(text, Path::new(&ctx.cycle), &name.unwrap_or_else(|| "cycle".into()))
            }
        }
        .map_err(|e| anyhow!("{}: its cycle: {e}", rec.display()))?;
        let summary = if dir.join("summary.json").exists() {
            record::summary::read_json(dir).context("a run directory has record.mf4 and summary.json")?
        } else {
            // a run cut short writes no summary: the record's rows give one
            let rows = (0..f.records()).filter_map(|i| record::row_from_bytes(f.record(i)));
            let run = (ctx.raster_ms, ctx.ticks, f.finished);
            record::summary::recompute(rows, run, cycle.clone(), &vehicle, &network_of(dir)).ok_or_else(|| {
                anyhow!("{}: no summary.json, and no row of the record to recompute it from", rec.display())
            })?
        };
        let column = |name: &str| -> Result<Vec<f64>> {
            let c = f.channel(name).ok_or_else(|| anyhow!("{}: no channel `{name}`", rec.display()))?;
            Ok((0..f.records()).map(|i| f.value(c, i)).collect())
        };
        let time_s = column("time_s")?;
        let mut signals = BTreeMap::new();
        for s in SIGNALS {
            signals.insert(s.to_string(), column(s)?);
        }
        for s in OPTIONAL_SIGNALS {
            let v = if f.channel(s).is_some() { column(s)? } else { vec![0.0; time_s.len()] };
            signals.insert(s.to_string(), v);
        }
        let label = label_of(&summary, &vehicle, &cycle);
        Ok(RunData { label, vehicle, cycle, summary, finished: f.finished, time_s, signals })
    }

    /// A signal (every [`SIGNALS`] and [`OPTIONAL_SIGNALS`] entry is there).
    pub fn get(&self, name: &str) -> &[f64] {
        self.signals.get(name).map(Vec::as_slice).unwrap_or(&[])
    }
}

/// The network file a run directory's `run.toml` names ("" without one).
fn network_of(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("run.toml")).unwrap_or_default();
    let table: toml::Table = toml::from_str(&text).unwrap_or_default();
    table.get("network").and_then(|v| v.as_str()).unwrap_or_default().to_string()
}

/// "seed-2013, udds, hvc_ecu_ecms 0.1.0": the vehicle, the cycle and the
/// HVC's build, then every other build that ran: every build of a unit
/// that had more than one (a hot swap's hand-over: "hvc_ecu 0.1.0 then
/// hvc_ecu_ecms 0.1.0"), and any unit's build other than the workspace's.
pub fn label_of(summary: &record::Summary, vehicle: &Vehicle, cycle: &driver::Cycle) -> String {
    let builds = |unit: &str| {
        let mut b: Vec<&str> = Vec::new();
        for p in summary.processes.iter().filter(|p| p.unit == unit) {
            if b.last() != Some(&p.build.as_str()) {
                b.push(&p.build);
            }
        }
        b
    };
    let hvc = builds("hvc_ecu");
    let mut parts = vec![vehicle.name().to_string(), cycle.name.clone()];
    parts.push(if hvc.is_empty() { "hvc_ecu".to_string() } else { hvc.join(" then ") });
    for u in bus::UnitId::ALL.iter().map(|u| u.name()).filter(|u| *u != "hvc_ecu") {
        let b = builds(u);
        // the workspace's build says its unit's name and version, nothing more
        let stock = |build: &str| {
            let rest = build.strip_prefix(u).and_then(|r| r.strip_prefix(' '));
            rest.is_some_and(|version| !version.trim_end_matches(" (in launch)").contains(' '))
        };
        if b.len() > 1 || b.iter().any(|x| !stock(x)) {
            parts.push(b.join(" then "));
        }
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use record::RowWriter;
    use record::Summary;
    use record::summary::{NetEventInfo, ProcessInfo, RealtimeSummary, write_json};

    /// A record written by the project's own writer with known values, and
    /// its summary: what is plotted spans exactly what was recorded.
    #[test]
    fn a_synthetic_record_is_plotted_over_its_own_extents() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let dir = std::env::temp_dir().join(format!("report-synthetic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let vehicle_path = root.join("vehicles/prius-2010.toml");
        let ctx = RunContext::gather(&vehicle_path, "udds", 0.65, 10, 30_000, Default::default()).unwrap();
        let info = record::mdf::FileInfo { properties: vec![ctx.property().unwrap()], ..Default::default() };
        let mut w: Box<dyn RowWriter> = Box::new(record::MdfRows::create(&dir.join("record.mf4"), &info).unwrap());
        // 30 s at 10 ms: speed 0 -> 12 m/s, SOC 0.61 -> 0.69, MG1 +-3000 rpm
        for i in 0..3000u64 {
            let x = i as f64 / 2999.0;
            let mut f = bus::BusFrames::default();
            f.sensors.tick = 10 * i;
            f.sensors.vehicle_speed_mps = 12.0 * x;
            f.sensors.battery_soc_frac = 0.61 + 0.08 * x;
            f.sensors.mg1_speed_radps = 3000.0 * (2.0 * x - 1.0) * vehicle::RPM_TO_RADPS;
            f.hvc.tick = f.sensors.tick;
            f.hvc.engine_torque_req_nm = 40.0 * x;
            w.write(&f).unwrap();
        }
        assert_eq!(w.finish(None).unwrap(), 3000);
        let hvc = ProcessInfo { unit: "hvc_ecu".into(), build: "hvc_ecu_test 1.0".into(), ..Default::default() };
        write_json(&dir, &Summary { processes: vec![hvc], ..Default::default() }).unwrap();

        let r = RunData::load(&dir).unwrap();
        assert_eq!(r.label, "prius-2010, udds, hvc_ecu_test 1.0");
        assert_eq!(r.time_s.len(), 3000);
        assert!((r.time_s.last().unwrap() - 29.99).abs() < 1e-9);
        let figs = crate::figures::all(&[&r]);
        let by = |name: &str| figs.iter().find(|f| f.file == name).unwrap();
        let within = |range: (f64, f64), lo: f64, hi: f64| {
            let pad = 0.1 * (hi - lo);
            range.0 <= lo && range.1 >= hi && range.0 >= lo - pad && range.1 <= hi + pad
        };
        assert!(within(by("03_soc").x_range, 0.0, 29.99), "{:?}", by("03_soc").x_range);
        // the data (61..69 %) and the Prius file's limits
        let c = &r.vehicle.spec.control;
        let (lo, hi) = ((100.0 * c.soc_low_frac).min(61.0), (100.0 * c.soc_high_frac).max(69.0));
        assert!(within(by("03_soc").y_range, lo, hi), "{:?}", by("03_soc").y_range);
        assert!(within(by("05_mg1_speed").y_range, -3000.0, 3000.0), "{:?}", by("05_mg1_speed").y_range);
        assert!(within(by("02_engine_torque").y_range, 0.0, 40.0), "{:?}", by("02_engine_torque").y_range);
        let mph = 12.0 / vehicle::MPH_TO_MPS;
        let v = by("01_speed").series.iter().find(|s| s.label == "vehicle speed").unwrap();
        let top = v.points.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        assert!((top - mph).abs() < 1e-9, "{top} vs {mph}");
        // not a real-time run: no network figure
        assert!(figs.iter().all(|f| f.file != "12_network"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A real-time record: the network figure puts each held and lost tick
    /// on its unit's lane, at the tick it tells of.
    #[test]
    fn a_real_time_record_shows_held_frames_lost_units_and_events() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let dir = std::env::temp_dir().join(format!("report-realtime-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ctx = RunContext::gather(&root.join("vehicles/seed-2013.toml"), "udds", 0.65, 1, 1000, Default::default())
            .unwrap();
        let info = record::mdf::FileInfo { properties: vec![ctx.property().unwrap()], ..Default::default() };
        let mut w: Box<dyn RowWriter> = Box::new(record::MdfRows::create(&dir.join("record.mf4"), &info).unwrap());
        for k in 0..1000u64 {
            let mut f = bus::BusFrames::default();
            f.sensors.tick = k;
            // mg1_ecu (bit 3) held on ticks 99 and 199 (told in rows 100, 200); mg2_ecu (bit 4) lost 500..520
            if k == 100 || k == 200 {
                f.sensors.net_held_units_bits = 1 << 3;
            }
            if (501..=520).contains(&k) {
                f.sensors.net_held_units_bits = 1 << 4;
                f.sensors.net_lost_units_bits = 1 << 4;
            }
            w.write(&f).unwrap();
        }
        w.finish(None).unwrap();
        let lost =
            NetEventInfo { tick: 500, time_s: 0.5, unit: "mg2_ecu".into(), event: "lost".into(), ..Default::default() };
        let realtime = RealtimeSummary { events: vec![lost], ..Default::default() };
        write_json(&dir, &Summary { mode: "realtime".into(), realtime: Some(realtime), ..Default::default() }).unwrap();
        let r = RunData::load(&dir).unwrap();
        let f = crate::figures::network(&[&r]).unwrap();
        let series = |label: &str| &f.series.iter().find(|s| s.label.starts_with(label)).unwrap().points;
        let held = series("frame held");
        assert_eq!(held.len(), 2);
        assert!((held[0].0 - 0.099).abs() < 1e-9 && held[0].1 == 4.0, "{held:?}");
        let lost = series("unit lost");
        assert_eq!(lost.len(), 20);
        assert!((lost[0].0 - 0.5).abs() < 1e-9 && (lost[0].1 - 5.12).abs() < 1e-9, "{lost:?}");
        assert_eq!(series("event").len(), 1);
        // and it is drawn
        crate::render_figure(&f, &dir.join("12_network.png"), crate::Format::Png).unwrap();
        assert!(std::fs::metadata(dir.join("12_network.png")).unwrap().len() > 1000);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

//! `launch validate`: the reference cycles, model against the dynamometer.
//!
//! Runs (in this process, bit-identical to the network) the FTP's three
//! bags and the HWFET, SOC-corrects each, weights the FTP per 40 CFR 600
//! (cold UDDS 0.43, hot UDDS 0.57, the hot UDDS being the hot 505 s plus the
//! cold run's stabilised bag 2), and prints one table with its references.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;

use super::shared::{create_dir, show_progress};
use record::Summary;
use rig::Failure;
use rig::spec::{Output, Overrides, RunSpec};

use super::run::FTP_BAG_S;

/// One line of the table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub metric: String,
    pub model: f64,
    pub unit: String,
    /// The reference range (lo, hi), if there is one.
    pub reference: Option<(f64, f64)>,
    pub source: String,
    pub within: Option<bool>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Validation {
    pub vehicle: String,
    pub rows: Vec<Row>,
}

fn run(network: &Path, o: &Overrides, dir: &Path, quiet: bool) -> Result<Summary, Failure> {
    let spec = RunSpec::resolve(network, o)?;
    create_dir(dir)?;
    let out = Output { dir: dir.to_path_buf(), progress: show_progress(quiet) };
    rig::in_process::run_in_process(&spec, &out)
}

pub fn validate(
    network: PathBuf,
    vehicle: Option<PathBuf>,
    out: Option<PathBuf>,
    force: bool,
    quiet: bool,
) -> Result<ExitCode, Failure> {
    let base = Overrides { vehicle: vehicle.clone(), ..Overrides::default() };
    let v = RunSpec::resolve(&network, &base)?.vehicle;
    let (name, rho) = (v.name().to_string(), v.spec.engine.fuel_density_kg_per_l);
    let given = out.is_some();
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(format!("validate-{name}")));
    super::shared::fresh_dir(&dir, given, force)?;
    let udds = |cold, duration| Overrides {
        cycle: Some("udds".into()),
        cold_start: cold,
        duration_s: duration,
        ..base.clone()
    };
    let bag1 = run(&network, &udds(true, Some(FTP_BAG_S)), &dir.join("ftp-bag1-cold"), quiet)?;
    let cold = run(&network, &udds(true, None), &dir.join("ftp-cold-udds"), quiet)?;
    let bag3 = run(&network, &udds(false, Some(FTP_BAG_S)), &dir.join("ftp-bag3-hot"), quiet)?;
    let hwfet = run(&network, &Overrides { cycle: Some("hwfet".into()), ..base.clone() }, &dir.join("hwfet"), quiet)?;

    let f = record::summary::Ftp::from_runs(&bag1, &cold, &bag3, rho);
    let (cold_mpg, hot_mpg, ftp) = (f.cold_udds_mpg, f.hot_udds_mpg, f.ftp_mpg);
    let raw = |s: &Summary| (s.fuel_g, s.distance_mi);
    let ftp_raw = record::summary::Ftp::from_fuel([raw(&bag1), raw(&cold), raw(&bag3)], rho).ftp_mpg;
    // SAE J1711: a net battery energy within 1 % of the fuel energy needs no correction
    let net_battery = [&bag1, &cold, &bag3, &hwfet]
        .iter()
        .map(|s| 100.0 * s.energy_audit.battery_chemical_j.abs() / s.energy_audit.fuel_chemical_j.max(1.0))
        .fold(0.0, f64::max);
    let hwfet_mpg = record::summary::us_mpg(hwfet.soc_corrected_fuel_g, hwfet.distance_mi, rho);

    let within5 = |x: f64, r: f64| (x, Some((0.95 * r, 1.05 * r)));
    let share = |s: &Summary| 100.0 * (s.time_share.engine_idle_frac + s.time_share.engine_power_frac);
    let closure =
        100.0 * [&bag1, &cold, &bag3, &hwfet].iter().map(|s| s.energy_audit.closure_error_frac).fold(0.0, f64::max);
    let violations = [&cold, &bag3, &hwfet].iter().map(|s| s.trace_violation_s).sum::<f64>();
    let a = &cold.energy_audit;
    let engine_eff = 100.0 * a.engine_fuelled_work_j / (a.fuel_chemical_j - a.losses.engine_start_fuel_j).max(1.0);
    let mg_eff = |abs_j: f64, loss_j: f64| 100.0 * abs_j / (abs_j + loss_j).max(1.0);
    let epa = "EPA label 51/48 mpg by the 2008 label formulas (40 CFR 600.210-08); Argonne's models: within 5 %";
    let mut rows = Vec::new();
    let mut push = |metric: &str, (model, reference): (f64, Option<(f64, f64)>), unit: &str, source: &str| {
        let within = reference.map(|(lo, hi)| (lo..=hi).contains(&model));
        rows.push(Row { metric: metric.into(), model, unit: unit.into(), reference, source: source.into(), within });
    };
    push("FTP (cold start, weighted), SOC-corrected", within5(ftp, 72.2), "mpg", epa);
    push("HWFET, SOC-corrected", within5(hwfet_mpg, 69.2), "mpg", epa);
    push("  FTP, not SOC-corrected", (ftp_raw, None), "mpg", "this model");
    push("  HWFET, not SOC-corrected", (hwfet.mpg.unwrap_or(0.0), None), "mpg", "this model");
    push(
        "  net battery energy, worst run",
        (net_battery, None),
        "% of fuel",
        "SAE J1711: within 1 % needs no correction",
    );
    push("  cold UDDS (bags 1+2)", (cold_mpg, None), "mpg", "this model");
    push("  hot UDDS (bags 3+2)", (hot_mpg, None), "mpg", "this model");
    push(
        "engine fuelled, cold UDDS",
        (share(&cold), Some((35.0, 60.0))),
        "% of time",
        "the stock car's on/off (issue 12's range)",
    );
    push("engine starts, cold UDDS", (cold.engine_start_count as f64, None), "", "this model");
    push(
        "engine efficiency when fuelled, cold UDDS",
        (engine_eff, Some((30.0, 38.5))),
        "%",
        "2ZR-FXE peak 38 % (Toyota); mean below it",
    );
    let (m1a, m1l) = (a.mg1_shaft_abs_j, a.losses.mg1_j);
    let (m2a, m2l) = (a.mg2_shaft_abs_j, a.losses.mg2_j);
    push(
        "MG1 + inverter efficiency, cold UDDS",
        (mg_eff(m1a, m1l), Some((80.0, 92.0))),
        "%",
        "ORNL/TM-2010/253 maps over UDDS points",
    );
    push(
        "MG2 + inverter efficiency, cold UDDS",
        (mg_eff(m2a, m2l), Some((85.0, 92.0))),
        "%",
        "ORNL/TM-2010/253; report Fig. 5.11 (close to 85 %)",
    );
    push("energy audit closure, worst run", (closure, Some((0.0, 0.1))), "% of fuel", "every source and sink booked");
    push("trace violations", (violations, Some((0.0, 0.0))), "s", "40 CFR 86.115: +-2 mph, +-1 s");
    let v = Validation { vehicle: name, rows };
    print!("{}", table(&v));
    let json = serde_json::to_string_pretty(&v).map_err(|e| Failure::runtime(e.to_string()))?;
    std::fs::write(dir.join("validate.json"), json)
        .map_err(|e| Failure::runtime(format!("{}: {e}", dir.join("validate.json").display())))?;
    println!("  written      {}", dir.join("validate.json").display());
    Ok(ExitCode::SUCCESS)
}

pub fn table(v: &Validation) -> String {
    let mut s = format!("  vehicle      {}\n", v.vehicle);
    s += &format!("  {:<44} {:>9}  {:<15} {:<4} {}\n", "", "model", "reference", "", "source");
    for r in &v.rows {
        let reference = match r.reference {
            Some((lo, hi)) if lo == hi => format!("{lo:.1}"),
            Some((lo, hi)) => format!("{lo:.1}-{hi:.1}"),
            None => String::new(),
        };
        let ok = match r.within {
            Some(true) => "ok",
            Some(false) => "OFF",
            None => "",
        };
        s += &format!("  {:<44} {:>9.2}  {:<15} {:<4} {} {}\n", r.metric, r.model, reference, ok, r.unit, r.source);
    }
    s
}

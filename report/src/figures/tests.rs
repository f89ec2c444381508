//! Figures built from synthetic runs with known values: extents, titles, bands, maps, bars.

#![allow(clippy::unwrap_used)]

use super::*;
use std::collections::BTreeMap;

/// A 10 s run with known values: speed ramps 0 -> 20 m/s, SOC 0.62 ->
/// 0.66, MG2 -3000..+1000 rpm, the engine at 2000 rpm and 100 N*m when
/// fuelled.
fn synthetic() -> RunData {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let vehicle = vehicle::Vehicle::load(&root.join("vehicles/seed-2013.toml")).unwrap();
    let n = 1001;
    let time_s: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
    let frac = |i: usize| i as f64 / (n - 1) as f64;
    let mut signals = BTreeMap::new();
    let mut put = |name: &str, f: &dyn Fn(usize) -> f64| {
        signals.insert(name.to_string(), (0..n).map(f).collect::<Vec<f64>>());
    };
    put("sensors.vehicle_speed_mps", &|i| 20.0 * frac(i));
    put("driver.ref_speed_mps", &|i| 20.0 * frac(i));
    put("hvc.engine_torque_req_nm", &|i| if i > 500 { 110.0 } else { 0.0 });
    put("sensors.engine_torque_nm", &|i| if i > 500 { 100.0 } else { 0.0 });
    put("sensors.engine_speed_radps", &|i| if i > 500 { 2000.0 * RPM_TO_RADPS } else { 0.0 });
    put("sensors.engine_fuel_rate_gps", &|i| if i > 500 { 1.0 } else { 0.0 });
    put("sensors.battery_soc_frac", &|i| 0.62 + 0.04 * frac(i));
    put("sensors.mg1_speed_radps", &|i| (500.0 - 1000.0 * frac(i)) * RPM_TO_RADPS);
    put("sensors.mg1_torque_nm", &|_| -20.0);
    put("sensors.mg2_speed_radps", &|i| (1000.0 - 4000.0 * frac(i)) * RPM_TO_RADPS);
    put("sensors.mg2_torque_nm", &|i| 50.0 - 100.0 * frac(i));
    put("hvc.engine_mode_enum", &|i| if i > 500 { 2.0 } else { 0.0 });
    put("hvc.vehicle_mode_enum", &|i| if i > 500 { 1.0 } else { 0.0 });
    let losses = record::summary::Losses { engine_j: 1.4e6, mg2_j: 5.0e4, ..Default::default() };
    let energy_audit = record::summary::EnergyAuditSummary {
        fuel_chemical_j: 2.5e6,
        battery_chemical_j: -1.0e5,
        wheel_work_positive_j: 1.0e6,
        losses,
        ..Default::default()
    };
    let hvc =
        record::summary::ProcessInfo { unit: "hvc_ecu".into(), build: "hvc_ecu 9.9".into(), ..Default::default() };
    let summary = record::Summary { processes: vec![hvc], energy_audit, ..Default::default() };
    let cycle = driver::Cycle::udds().unwrap();
    let label = crate::data::label_of(&summary, &vehicle, &cycle);
    RunData { label, vehicle, cycle, summary, finished: true, time_s, signals }
}

/// `range` holds `[lo, hi]` with at most 10 % of the span to spare on each side.
fn fits(range: (f64, f64), lo: f64, hi: f64, what: &str) {
    let span = hi - lo;
    assert!(range.0 <= lo && range.1 >= hi, "{what}: {range:?} does not hold {lo}..{hi}");
    assert!(
        range.0 >= lo - 0.1 * span && range.1 <= hi + 0.1 * span,
        "{what}: {range:?} is much wider than {lo}..{hi}"
    );
}

#[test]
fn every_figure_spans_its_data_and_names_the_run() {
    let r = synthetic();
    let figs = all(&[&r]);
    assert_eq!(figs.len(), 11);
    for f in &figs {
        assert!(f.title.contains("seed-2013, udds, hvc_ecu 9.9"), "{}", f.title);
        // an x-y figure names its x axis; the bar chart names its bars
        assert!(!f.x_label.is_empty() || f.bars.iter().all(|b| !b.label.is_empty()), "{}", f.file);
        // a y axis says its unit, or names its lanes
        assert!(f.y_label.contains('(') || !f.y_lanes.is_empty(), "{}: y label with a unit: {}", f.file, f.y_label);
        assert!(f.caption.len() > 100, "{}: a caption saying what to look for", f.file);
    }
    let by = |name: &str| figs.iter().find(|f| f.file == name).unwrap();
    let mph = 20.0 * MPS_TO_MPH;
    fits(by("01_speed").x_range, 0.0, 10.0, "speed x");
    // UDDS stands still for its first 20 s: its EPA band is -2..2 mph,
    // and the synthetic speed leaves it (every such sample is marked)
    fits(by("01_speed").y_range, -2.0, mph, "speed y");
    let out = by("01_speed").series.iter().find(|s| s.label.starts_with("outside the band")).unwrap();
    let expected = r.get("sensors.vehicle_speed_mps").iter().filter(|v| **v * MPS_TO_MPH > 2.0 + 1e-9).count();
    assert_eq!(out.points.len(), expected);
    fits(by("02_engine_torque").y_range, 0.0, 110.0, "engine torque y");
    // SOC: the data 62..66 % and the 60 / 70 % limits
    fits(by("03_soc").y_range, 60.0, 70.0, "soc y");
    fits(by("04_mg2_speed").y_range, -3000.0, 1000.0, "mg2 y");
    fits(by("05_mg1_speed").y_range, -500.0, 500.0, "mg1 y");
    fits(by("07_engine_mg1_speed").y_range, -500.0, 2000.0, "engine/mg1 y");
    // the maps span their axes, the operating points lie inside
    let e = &r.vehicle.spec.engine;
    let b = by("08_engine_bsfc");
    fits(b.x_range, 0.0_f64.min(e.bsfc_speed_rpm[0]), *e.bsfc_speed_rpm.last().unwrap(), "bsfc x");
    let pts = &b.series.iter().find(|s| s.kind == Kind::Points).unwrap().points;
    assert!(!pts.is_empty() && pts.iter().all(|p| (p.0 - 2000.0).abs() < 1e-6 && p.1 == 100.0));
    let m = by("09_mg2_efficiency");
    let mg2 = &r.vehicle.spec.mg2;
    fits(m.x_range, -mg2.max_speed_rpm, mg2.max_speed_rpm, "mg2 map x");
    fits(m.y_range, -mg2.max_torque_nm, mg2.max_torque_nm, "mg2 map y");
    let h = m.heat.as_ref().unwrap();
    let eff: Vec<f64> = h.values.iter().flatten().cloned().filter(|v| v.is_finite()).collect();
    assert!(eff.iter().all(|v| *v > 0.0 && *v <= 100.0) && eff.iter().any(|v| *v > 85.0));
    // the energy bars are the summary's, in MJ, each in its named lane
    let en = by("11_energy");
    let bar = |l: &str| en.bars.iter().find(|b| b.label == l).unwrap().segments[0].1;
    assert_eq!(bar("source: fuel"), 2.5);
    assert_eq!(bar("source: battery discharged"), 0.0);
    assert_eq!(bar("stored: battery charged"), 0.1);
    assert_eq!(bar("loss: engine (heat, friction)"), 1.4);
    // what is not a loss is the rest: the sinks add up to the sources
    let sinks: f64 = en.bars.iter().filter(|b| !b.label.starts_with("source")).map(|b| b.segments[0].1).sum();
    assert!((sinks - 2.5).abs() < 1e-12, "{sinks}");
    fits(en.x_range, 0.0, 2.5 * 1.25, "energy x");
    assert_eq!(en.x_label, "energy (MJ)");
}

#[test]
fn a_second_run_is_overlaid_in_its_own_colour() {
    let a = synthetic();
    let mut b = synthetic();
    b.label = "other run".into();
    let f = speed(&[&a, &b]);
    assert!(f.title.contains(" vs other run"));
    let speeds: Vec<&Series> = f.series.iter().filter(|s| s.label.starts_with("vehicle speed")).collect();
    assert_eq!(speeds.len(), 2);
    assert_ne!(speeds[0].color, speeds[1].color);
    assert!(speeds[1].label.contains("other run"));
}

#[test]
fn thinning_keeps_every_extreme() {
    let pts: Vec<(f64, f64)> =
        (0..100_000).map(|i| (i as f64, if i == 77_777 { 9.0 } else { (i % 7) as f64 })).collect();
    let t = thin(pts);
    assert!(t.len() <= MAX_POINTS + 2);
    assert!(t.iter().any(|p| p.1 == 9.0) && t.iter().any(|p| p.1 == 0.0));
    assert!(t.windows(2).all(|w| w[0].0 < w[1].0));
}

#[test]
fn the_speed_legend_gives_the_summarys_time_outside_the_band() {
    let mut r = synthetic();
    r.summary.trace_violation_ticks = 2373;
    r.summary.trace_violation_s = 2.373;
    let f = speed(&[&r]);
    let out = f.series.iter().find(|s| s.label.starts_with("outside the band")).unwrap();
    // the summary's count of 1 ms ticks, and the rows of the record shown
    assert!(out.label.contains("2.373 s (2373 ticks;"), "{}", out.label);
    assert!(out.label.contains(&format!("{} recorded rows shown", out.points.len())), "{}", out.label);
}

#[test]
fn the_bsfc_map_ends_at_full_load_and_has_a_colour_bar() {
    let r = synthetic();
    let f = bsfc(&[&r]);
    let e = &r.vehicle.spec.engine;
    let h = f.heat.as_ref().unwrap();
    let full = |rpm: f64| maps::interp(&e.full_load_speed_rpm, &e.full_load_torque_nm, rpm);
    let dy = h.ys[1] - h.ys[0];
    // fine: not the file's blocks
    assert!(h.xs.len() > 100 && h.ys.len() > 100);
    let mut top_row = 0;
    for (j, row) in h.values.iter().enumerate() {
        for (i, v) in row.iter().enumerate() {
            let cell_top = h.ys[j] + 0.5 * dy;
            if cell_top > full(h.xs[i]) + 1e-9 {
                assert!(v.is_nan(), "a cell above full load at {} rpm, {} N*m", h.xs[i], h.ys[j]);
            } else {
                assert!(v.is_finite() && *v > 0.0);
                top_row = top_row.max(j);
            }
        }
    }
    // and reaches it: within a row of the curve's peak
    let peak = e.full_load_torque_nm.iter().cloned().fold(0.0, f64::max);
    assert!(h.ys[top_row] + 1.5 * dy >= peak, "{} vs {peak}", h.ys[top_row]);
    // a colour bar with round ticks inside its range; the legend beside the plot
    assert!(h.ticks.len() >= 3 && h.ticks.iter().all(|t| *t >= h.range.0 && *t <= h.range.1), "{:?}", h.ticks);
    assert!(h.label.contains("g/kWh"));
    assert!(f.legend_outside);
    let m = machine_map(&[&r], true);
    assert!(m.legend_outside && m.heat.as_ref().unwrap().ticks.contains(&100.0));
}

#[test]
fn modes_and_units_are_named_lanes_at_whole_numbers() {
    let r = synthetic();
    let f = modes(&[&r]);
    let names: Vec<&str> = f.y_lanes.iter().map(|l| l.1.as_str()).collect();
    assert_eq!(names, ["vehicle: hybrid", "vehicle: EV", "engine: power", "engine: idle", "engine: off"]);
    assert!(f.y_lanes.iter().all(|l| l.0.fract() == 0.0 && l.0 > f.y_range.0 && l.0 < f.y_range.1));
    // the synthetic engine is off for the first 501 rows, then in power
    let lane = |name: &str| f.series.iter().find(|s| s.label == name).unwrap();
    assert_eq!(lane("engine: off").points, [(0.0, 1.0), (5.01, 1.0)]);
    let power = &lane("engine: power").points;
    assert_eq!(power.len(), 2);
    assert!((power[0].0 - 5.01).abs() < 1e-9 && (power[1].0 - 10.0).abs() < 1e-9 && power[0].1 == 3.0);
    assert!(lane("engine: idle").points.is_empty());
    assert!(f.series.iter().all(|s| s.kind == Kind::Spans));
    // the real-time network figure: a lane per unit, named, at 1..5
    let mut rt = synthetic();
    rt.summary.mode = "realtime".into();
    let n = network(&[&rt]).unwrap();
    let units: Vec<(f64, &str)> = n.y_lanes.iter().map(|l| (l.0, l.1.as_str())).collect();
    assert_eq!(units, [(1.0, "driver"), (2.0, "hvc_ecu"), (3.0, "engine_ecu"), (4.0, "mg1_ecu"), (5.0, "mg2_ecu")]);
}

#[test]
fn a_title_names_every_build_that_ran() {
    let r = synthetic();
    let p = |unit: &str, build: &str| record::summary::ProcessInfo {
        unit: unit.into(),
        build: build.into(),
        ..Default::default()
    };
    // a hot swap of the HVC, a swapped driver, stock units beside them
    let processes = vec![
        p("plant", "plant 0.1.0"),
        p("driver", "driver 0.1.0 (alt-gain)"),
        p("hvc_ecu", "hvc_ecu 0.1.0"),
        p("mg1_ecu", "mg1_ecu 0.1.0"),
        p("hvc_ecu", "hvc_ecu_ecms 0.1.0"),
    ];
    let s = record::Summary { processes, ..Default::default() };
    let label = crate::data::label_of(&s, &r.vehicle, &r.cycle);
    assert_eq!(label, "seed-2013, udds, hvc_ecu 0.1.0 then hvc_ecu_ecms 0.1.0, driver 0.1.0 (alt-gain)");
    // in one process: the stock builds say so, and are not listed
    let s = record::Summary {
        processes: vec![p("hvc_ecu", "hvc_ecu 0.1.0 (in launch)"), p("mg2_ecu", "mg2_ecu 0.1.0 (in launch)")],
        ..Default::default()
    };
    assert_eq!(crate::data::label_of(&s, &r.vehicle, &r.cycle), "seed-2013, udds, hvc_ecu 0.1.0 (in launch)");
}

#[test]
fn a_run_without_an_audit_is_left_out_of_the_energy_figure_which_says_so() {
    let a = synthetic();
    let mut b = synthetic();
    b.label = "cut short".into();
    b.summary.recomputed = Some(record::summary::Recomputed { raster_ms: 10, ..Default::default() });
    let f = energy(&[&a, &b]);
    assert!(f.bars.iter().all(|bar| bar.segments.len() == 1));
    assert!(f.caption.contains("Not shown: cut short"), "{}", f.caption);
}

#[test]
fn the_clutch_jerk_figure_centres_on_the_summarys_event_and_marks_the_clutch() {
    let mut r = synthetic();
    assert!(clutch_jerk(&[&r]).is_none(), "no jerk in the summary, no figure");
    // the acceleration steps by 0.3 m/s² at 5.00 s (a 30 m/s³ jerk at the 10 ms rows), the clutch told at 4.9 s
    let n = r.time_s.len();
    r.signals.insert("sensors.vehicle_accel_mps2".into(), (0..n).map(|i| if i >= 500 { 0.8 } else { 0.5 }).collect());
    r.signals.insert("hvc.clutch_engage_flag".into(), (0..n).map(|i| f64::from(u8::from(i >= 490))).collect());
    r.summary.jerk =
        Some(record::summary::JerkSummary { clutch_max_mps3: 30.0, clutch_max_time_s: 5.0, ..Default::default() });
    let f = clutch_jerk(&[&r]).unwrap();
    assert_eq!(f.x_range, (4.4, 5.6));
    let jerk = f.series.iter().find(|s| s.label == "jerk").unwrap();
    let peak = jerk.points.iter().cloned().fold((0.0, 0.0), |m: (f64, f64), p| if p.1 > m.1 { p } else { m });
    assert!((peak.0 - 5.0).abs() < 1e-9 && (peak.1 - 30.0).abs() < 1e-6, "{peak:?}");
    let told = f.series.iter().find(|s| s.label == "clutch told").unwrap();
    assert!((told.points[0].0 - 4.9).abs() < 1e-9, "{:?}", told.points);
    assert!(f.series.iter().any(|s| s.label.starts_with("bound")));
    assert!(f.y_range.0 < -50.0 && f.y_range.1 > 50.0, "the bound in view: {:?}", f.y_range);
}

//! The `launch` binary: bad input gets exit status 2 and one line naming the
//! file, the line or key, and what is wrong; good input records and
//! summarises.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn launch(args: &[&str]) -> Output {
    common::launch_cmd()
        .args(args)
        .current_dir(root())
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("runs the launch binary")
}

fn scratch(name: &str) -> common::Scratch {
    common::scratch("cli", name)
}

fn network() -> String {
    root().join("networks/udds.toml").to_string_lossy().into_owned()
}

/// Exit 2, one line on stderr naming `file` and containing every `want`.
fn assert_rejected(out: &Output, file: &str, want: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "exit status for {file}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err:?}");
    assert!(!err.contains("panicked") && !err.contains("backtrace"), "no panic: {err}");
    assert!(err.contains(file), "names {file}: {err}");
    for w in want {
        assert!(err.contains(w), "says {w:?}: {err}");
    }
}

#[test]
fn bad_cycle_files() {
    let _g = common::shared();
    let d = scratch("cycles");
    let cases: &[(&str, &str, &[&str])] = &[
        ("empty.csv", "", &["empty"]),
        ("nan.csv", "time_s,speed_mph\n0,0\n1,NaN\n", &[":3:", "not a finite number"]),
        ("negative.csv", "time_s,speed_mph\n-1,0\n1,2\n", &[":2:", "negative"]),
        ("backwards.csv", "time_s,speed_mph\n0,0\n2,1\n1,1\n", &[":4:", "does not increase"]),
        ("unknown.csv", "time_s,speed_mph,slope_pct\n0,0,0\n1,1,0\n", &[":1:", "unknown column `slope_pct`"]),
        ("nospeed.csv", "time_s\n0\n1\n", &[":1:", "speed column"]),
    ];
    for (name, text, want) in cases {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let out = launch(&[
            "run",
            &network(),
            "--in-process",
            "--cycle",
            p.to_str().unwrap(),
            "--out",
            d.join("o").to_str().unwrap(),
        ]);
        assert_rejected(&out, name, want);
    }
    let out = launch(&["run", &network(), "--in-process", "--cycle", "no/such/cycle.csv"]);
    assert_rejected(&out, "no/such/cycle.csv", &["no such file"]);
}

#[test]
fn bad_vehicle_files() {
    let _g = common::shared();
    let d = scratch("vehicles");
    let seed = std::fs::read_to_string(root().join("vehicles/seed-2013.toml")).unwrap();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("empty.toml", String::new(), vec!["empty"]),
        ("nan.toml", seed.replacen("mass_kg = 1250.0", "mass_kg = nan", 1), vec!["body.mass_kg", "NaN"]),
        ("negative.toml", seed.replacen("mass_kg = 1250.0", "mass_kg = -1250.0", 1), vec!["body.mass_kg", "-1250"]),
        (
            "unknown.toml",
            seed.replacen("mass_kg = 1250.0", "mass_kg = 1250.0\ncolour = \"red\"", 1),
            vec!["unknown field `colour`", ":"],
        ),
        (
            "mesh.toml",
            seed.replacen("ps_ring_teeth = 78", "ps_ring_teeth = 58", 1),
            vec!["gears.ps_ring_teeth", "cannot mesh"],
        ),
        (
            "soc.toml",
            seed.replacen("soc_high_frac = 0.70", "soc_high_frac = 0.55", 1),
            vec!["control.soc_low_frac", "must be below"],
        ),
    ];
    for (name, text, want) in &cases {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let out = launch(&[
            "run",
            &network(),
            "--in-process",
            "--vehicle",
            p.to_str().unwrap(),
            "--out",
            d.join("o").to_str().unwrap(),
        ]);
        assert_rejected(&out, name, want);
    }
    let out = launch(&["run", &network(), "--in-process", "--vehicle", "no/such/vehicle.toml"]);
    assert_rejected(&out, "no/such/vehicle.toml", &["no such file"]);
}

#[test]
fn bad_network_files_and_values() {
    let _g = common::shared();
    let d = scratch("networks");
    let p = d.join("extra.toml");
    std::fs::write(&p, "vehicle = \"v.toml\"\ncycle = \"udds\"\ninitial_soc_frac = 0.6\nspeed = 3\n").unwrap();
    assert_rejected(
        &launch(&["run", p.to_str().unwrap(), "--in-process"]),
        "extra.toml",
        &[":4:", "unknown field `speed`"],
    );
    let p = d.join("soc.toml");
    std::fs::write(&p, "vehicle = \"v.toml\"\ncycle = \"udds\"\ninitial_soc_frac = 1.5\n").unwrap();
    assert_rejected(&launch(&["run", p.to_str().unwrap(), "--in-process"]), "soc.toml", &["initial_soc_frac"]);
    assert_rejected(
        &launch(&["run", "no/such/network.toml", "--in-process"]),
        "no/such/network.toml",
        &["no such file"],
    );
    // command-line values
    for (args, want) in [
        (vec!["--duration", "-5"], "--duration"),
        (vec!["--duration", "abc"], "--duration"),
        (vec!["--raster-ms", "0"], "--raster-ms"),
        (vec!["--initial-soc", "0.95"], "initial SOC"),
    ] {
        let mut a = vec!["run", "networks/udds.toml", "--in-process"];
        a.extend(args.iter().copied());
        let out = launch(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want) && !err.contains("panicked"), "{args:?}: {err}");
    }
}

fn read_summary(dir: &Path) -> record::Summary {
    record::summary::read_json(dir).unwrap()
}

/// Every number in summary.json is named with its unit (or counts something).
fn numbers_carry_units(v: &serde_json::Value, key: &str, bad: &mut Vec<String>) {
    const UNITS: [&str; 17] = [
        "_s", "_us", "_j", "_g", "_l", "_km", "_mi", "_mph", "_nm", "_frac", "_ratio", "_count", "_ticks", "_mpg",
        "_100km", "_pct", "_mps3",
    ];
    const NAMES: [&str; 5] = ["ticks", "tick", "mpg", "pid", "interface_hash"];
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                // a map by name (fault bits, units): its entries are named by their parent
                let name = if key.ends_with("_ticks") { key.to_string() } else { k.clone() };
                numbers_carry_units(x, &name, bad);
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| numbers_carry_units(x, key, bad)),
        serde_json::Value::Number(_) if !(UNITS.iter().any(|u| key.ends_with(u)) || NAMES.contains(&key)) => {
            bad.push(key.to_string())
        }
        _ => {}
    }
}

#[test]
fn records_on_the_raster_and_summarises_every_tick() {
    let _g = common::shared();
    let d = scratch("raster");
    let (a, b) = (d.join("r1"), d.join("r10"));
    for (dir, raster) in [(&a, "1"), (&b, "10")] {
        let out = launch(&[
            "run",
            "networks/udds.toml",
            "--in-process",
            "--csv",
            "--duration",
            "30",
            "--raster-ms",
            raster,
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let table = String::from_utf8_lossy(&out.stdout);
        assert!(table.contains("violations") && table.contains("mpg"), "{table}");
    }
    let rows = |dir: &Path| std::fs::read_to_string(dir.join("signals.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows(&a), 30_000);
    assert_eq!(rows(&b), 3_000);
    // the summary does not depend on the raster
    let (mut sa, mut sb) = (read_summary(&a), read_summary(&b));
    for s in [&mut sa, &mut sb] {
        (s.wall_time_s, s.realtime_ratio, s.processes) = (0.0, 0.0, Vec::new());
    }
    assert_eq!(sa, sb);
    assert_eq!(sa.ticks, 30_000);
    let t = &sa.time_share;
    let shares = t.ev_frac + t.hybrid_frac;
    assert!(
        (shares - 1.0).abs() < 1e-12
            && (t.engine_off_frac + t.engine_idle_frac + t.engine_power_frac - 1.0).abs() < 1e-12
    );
    // every number of the file names its unit
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    let mut bad = Vec::new();
    numbers_carry_units(&json, "", &mut bad);
    assert!(bad.is_empty(), "summary.json keys without a unit: {bad:?}");
    // and a summary of the earlier schema still reads
    let old = std::fs::read_to_string(b.join("summary.json")).unwrap().replace("\"soc_start_frac\"", "\"soc_start\"");
    let old: record::Summary = serde_json::from_str(&old).unwrap();
    assert_eq!(old.soc_start_frac, sb.soc_start_frac);
    // every column's header carries the unit its name ends in
    let text = std::fs::read_to_string(b.join("signals.csv")).unwrap();
    let header = text.lines().next().unwrap();
    for col in header.split(',') {
        let (name, unit) = col.split_once(" [").unwrap();
        let field = name.rsplit('.').next().unwrap();
        assert_eq!(Some(unit.trim_end_matches(']')), bus::unit_of(field), "{col}");
    }
    let n_cols = header.split(',').count();
    assert!(text.lines().skip(1).all(|l| l.split(',').count() == n_cols));
}

#[test]
fn two_runs_give_identical_records() {
    let _g = common::shared();
    let d = scratch("replay");
    let (a, b) = (d.join("a"), d.join("b"));
    for dir in [&a, &b] {
        let out = launch(&[
            "run",
            "networks/udds.toml",
            "--in-process",
            "--csv",
            "--duration",
            "60",
            "--raster-ms",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(out.status.success());
    }
    let ra = std::fs::read(a.join("signals.csv")).unwrap();
    let rb = std::fs::read(b.join("signals.csv")).unwrap();
    assert!(ra.len() > 1_000_000);
    assert!(ra == rb, "the in-process run is deterministic to the bit");
}

#[test]
fn validate_puts_the_prius_within_its_dynamometer_figures() {
    let _g = common::shared();
    let d = scratch("validate");
    let out = launch(&["validate", "--vehicle", "vehicles/prius-2010.toml", "--out", d.to_str().unwrap(), "-q"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("FTP (cold start, weighted)"), "{text}");
    let v = common::json(&d.join("validate.json"));
    let rows = v["rows"].as_array().unwrap();
    let row = |m: &str| rows.iter().find(|r| r["metric"].as_str().unwrap().starts_with(m)).unwrap();
    // done when: FTP within 5 % of 72.2 mpg and HWFET of 69.2, SOC-corrected
    let ftp = row("FTP")["model"].as_f64().unwrap();
    let hwfet = row("HWFET")["model"].as_f64().unwrap();
    assert!((ftp / 72.2 - 1.0).abs() <= 0.05, "FTP {ftp} mpg");
    assert!((hwfet / 69.2 - 1.0).abs() <= 0.05, "HWFET {hwfet} mpg");
    // the cold start costs fuel: the cold UDDS below the hot one
    assert!(row("  cold UDDS")["model"].as_f64().unwrap() < row("  hot UDDS")["model"].as_f64().unwrap());
    // every row with a reference is within it
    for r in rows.iter().filter(|r| !r["within"].is_null()) {
        assert_eq!(r["within"], true, "{r}");
    }
    // each run is there, with its record
    for run in ["ftp-bag1-cold", "ftp-cold-udds", "ftp-bag3-hot", "hwfet"] {
        assert!(d.join(run).join("record.mf4").is_file(), "{run}");
    }
    // `launch run --ftp` gives the same figure in its summary
    let r = d.join("run-ftp");
    let args = ["run", &network(), "--vehicle", "vehicles/prius-2010.toml", "--in-process", "--ftp", "-q", "--out"];
    let out = launch(&[&args[..], &[r.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("FTP "));
    let s = common::summary(&r);
    let f = s.ftp.expect("the summary has the FTP");
    assert_eq!(f.ftp_mpg, ftp, "one computation");
    assert!(f.cold_udds_mpg < f.hot_udds_mpg);
    // the FTP is the whole UDDS: anything else is refused
    let out =
        launch(&["run", &network(), "--in-process", "--ftp", "--duration", "100", "-q", "--out", r.to_str().unwrap()]);
    assert_rejected(&out, "--ftp", &["whole UDDS"]);
    // the optimum weighed as the FTP: a bound for the rule-based build's
    // (warm throughout, its bag 3 is its bag 1, so its FTP is its UDDS)
    let opt = d.join("optimum");
    let o = launch(&[
        "optimize",
        "--vehicle",
        "vehicles/prius-2010.toml",
        "--ftp",
        "--no-check",
        "-q",
        "--out",
        opt.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = common::json(&opt.join("optimum.json"));
    let (best, udds) = (j["ftp"]["ftp_mpg"].as_f64().unwrap(), j["soc_corrected_mpg"].as_f64().unwrap());
    assert!(best > ftp, "the optimum's FTP {best} mpg is not above the rule-based build's {ftp}");
    assert!((best - udds).abs() < 1e-9 * udds, "{best} vs {udds}");
    let (b1, b2) = (j["ftp"]["bag1_fuel_g"].as_f64().unwrap(), j["ftp"]["bag2_fuel_g"].as_f64().unwrap());
    assert!(b1 > 0.0 && b2 > 0.0 && (j["ftp"]["bag1_mi"].as_f64().unwrap() - 3.59).abs() < 0.01, "{}", j["ftp"]);
    let hw = ["optimize", "--cycle", "hwfet", "--ftp", "-q", "--out", opt.to_str().unwrap(), "--force"];
    assert_rejected(&launch(&hw), "--ftp", &["whole UDDS"]);
}

//! Our car in other tools: the plant and the whole car exported by `launch
//! fmu export` as FMI 2.0 and 3.0 co-simulation FMUs, checked with fmpy (a
//! tool no one here wrote): its validator, its simulator driving the plant
//! with a record's commands (the record's sensors, bit for bit), the whole
//! car over the UDDS (the run's fuel, to the last digit), and every bad
//! call through fmpy's own FMI classes. The Python is in
//! `launch/tests/fmu/`.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common;
use common::{launch, scratch, text};

fn script(name: &str) -> PathBuf {
    common::root().join("launch/tests/fmu").join(name)
}

/// `launch fmu export ARGS --out DIR/NAME`.
fn export(dir: &Path, name: &str, args: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut a = vec!["fmu", "export", "--out", out.to_str().unwrap()];
    a.extend_from_slice(args);
    let o = launch(&a);
    assert!(o.status.success(), "launch {a:?}: {}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("wrote"), "{}", text(&o));
    out
}

/// Runs a script of `launch/tests/fmu/` with the venv's Python (fmpy, asammdf); its one JSON line.
fn py(name: &str, args: &[&str]) -> serde_json::Value {
    let o = Command::new(crate::foreign::venv_bin("python")).arg(script(name)).args(args).output().unwrap();
    assert!(o.status.success(), "{name} {args:?}: {}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(out.lines().last().unwrap_or("")).unwrap_or_else(|e| panic!("{name}: {e}: {}", text(&o)))
}

const PRIUS: &str = "vehicles/prius-2010.toml";

fn prius() -> String {
    common::root().join(PRIUS).display().to_string()
}

/// `launch run networks/udds.toml --in-process --vehicle prius-2010 EXTRA --out OUT`; OUT.
fn in_process_run(out: PathBuf, extra: &[&str]) -> PathBuf {
    let network = common::root().join("networks/udds.toml");
    let vehicle = prius();
    let mut a = vec!["run", network.to_str().unwrap(), "--in-process", "--vehicle", &vehicle, "-q"];
    a.extend_from_slice(extra);
    a.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = launch(&a);
    assert!(o.status.success(), "launch {a:?}: {}", text(&o));
    out
}

#[test]
fn every_exported_fmu_passes_fmpys_validation() {
    let _g = common::shared();
    let d = scratch("fmu", "validate");
    let mut fmus = Vec::new();
    for (name, args) in [
        ("plant2.fmu", &["--fmi", "2"][..]),
        ("plant3.fmu", &["--fmi", "3"]),
        ("car2.fmu", &["--whole-car"]),
        ("car3.fmu", &["--whole-car", "--fmi", "3"]),
    ] {
        let mut a = vec!["--vehicle", PRIUS];
        a.extend_from_slice(args);
        fmus.push(export(&d, name, &a).display().to_string());
    }
    let check = "import json, sys\nfrom fmpy.validation import validate_fmu\n\
                 print(json.dumps({f: validate_fmu(f) for f in sys.argv[1:]}))";
    let o = Command::new(crate::foreign::venv_bin("python")).args(["-c", check]).args(&fmus).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let problems: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for f in &fmus {
        assert_eq!(problems[f], serde_json::json!([]), "{f}: fmpy's validation: {}", problems[f]);
    }
    // the description names every Sensors field as the record does, with units
    let md = zip_entry(Path::new(&fmus[0]), "modelDescription.xml");
    for f in <bus::Sensors as bus::Frame>::FIELDS {
        assert!(md.contains(&format!("name=\"sensors.{}\"", f.name)), "sensors.{}", f.name);
    }
    assert!(md.contains("name=\"engine.throttle_frac\"") && md.contains("unit=\"rad/s\" displayUnit=\"rpm\""));
    // the GUID changes with the vehicle
    let seed = export(&d, "seed.fmu", &["--vehicle", "seed-2013"]);
    let guid = |p: &Path| {
        let md = zip_entry(p, "modelDescription.xml");
        md.split("guid=\"").nth(1).unwrap().split('"').next().unwrap().to_string()
    };
    assert_ne!(guid(Path::new(&fmus[0])), guid(&seed));
}

/// A file of a zip archive, as text (Python's zipfile: no zip reader in the tests' crates).
fn zip_entry(fmu: &Path, name: &str) -> String {
    let read = "import sys, zipfile\nsys.stdout.write(zipfile.ZipFile(sys.argv[1]).read(sys.argv[2]).decode())";
    let o = Command::new(crate::foreign::venv_bin("python")).args(["-c", read]).arg(fmu).arg(name).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn the_plant_fmu_driven_by_a_records_commands_gives_the_records_sensors_bit_for_bit() {
    let _g = common::shared();
    let d = scratch("fmu", "replay");
    // past the first engine start (about 20 s in), so the engine's and MG1's commands move too
    let run = in_process_run(d.join("run"), &["--duration", "40", "--raster-ms", "1"]);
    let record = run.join("record.mf4");
    for fmi in ["2", "3"] {
        let fmu = export(&d, &format!("plant{fmi}.fmu"), &["--vehicle", PRIUS, "--fmi", fmi]);
        let r = py("replay_plant.py", &[fmu.to_str().unwrap(), record.to_str().unwrap(), "1"]);
        assert_eq!(r["rows"], 40_000, "FMI {fmi}: {r}");
        assert_eq!(r["outputs"], 38, "FMI {fmi}: {r}");
        assert_eq!(r["inputs"], 8, "FMI {fmi}: {r}");
        assert_eq!(r["differ"], serde_json::json!({}), "FMI {fmi} at 1 ms: outputs differ from the record: {r}");
    }
    // at 10 ms the commands are held for 10 ticks where the controllers answered every tick: the open loop drifts
    let fmu = d.join("plant2.fmu");
    let r = py("replay_plant.py", &[fmu.to_str().unwrap(), record.to_str().unwrap(), "10"]);
    let differ = r["differ"].as_object().unwrap();
    assert!(!differ.is_empty(), "at 10 ms the held commands must show: {r}");
    eprintln!(
        "FMI 2.0 at a 10 ms step, over 40 s: first difference at tick {}; largest: speed {:.3} m/s, engine {:.1} rad/s, \
         MG1 {:.1} rad/s, SOC {:.4}, battery current {:.1} A",
        r["first_tick"],
        differ["sensors.vehicle_speed_mps"].as_f64().unwrap_or(0.0),
        differ["sensors.engine_speed_radps"].as_f64().unwrap_or(0.0),
        differ["sensors.mg1_speed_radps"].as_f64().unwrap_or(0.0),
        differ.get("sensors.battery_soc_frac").and_then(|v| v.as_f64()).unwrap_or(0.0),
        differ["sensors.battery_current_a"].as_f64().unwrap_or(0.0),
    );
}

#[test]
fn the_whole_car_fmu_burns_the_fuel_of_an_in_process_run_to_the_last_digit() {
    let _g = common::shared();
    let d = scratch("fmu", "car");
    let run = in_process_run(d.join("run"), &[]);
    let s = common::json(&run.join("summary.json"));
    let ticks = s["ticks"].as_u64().unwrap();
    let stop = format!("{:?}", ticks as f64 * 1e-3);
    for fmi in ["2", "3"] {
        let fmu = export(&d, &format!("car{fmi}.fmu"), &["--vehicle", PRIUS, "--whole-car", "--fmi", fmi]);
        let r = py("whole_car.py", &[fmu.to_str().unwrap(), &stop, "1.0"]);
        assert_eq!(r["tick"], ticks, "FMI {fmi}: {r}");
        let fuel: f64 = r["fuel_g"].as_str().unwrap().parse().unwrap();
        assert_eq!(fuel.to_bits(), s["fuel_g"].as_f64().unwrap().to_bits(), "FMI {fmi}: {r} against {}", s["fuel_g"]);
        let soc: f64 = r["soc"].as_str().unwrap().parse().unwrap();
        assert_eq!(soc.to_bits(), s["soc_end_frac"].as_f64().unwrap().to_bits(), "FMI {fmi}: {r}");
    }
    let fmu = d.join("car2.fmu");
    // a cold start, set as a parameter: the run's `--cold-start`, to the last digit
    let cold = in_process_run(d.join("cold"), &["--cold-start"]);
    let c = common::json(&cold.join("summary.json"));
    let r = py("whole_car.py", &[fmu.to_str().unwrap(), &stop, "10.0", r#"{"plant.cold_start_flag": true}"#]);
    let fuel: f64 = r["fuel_g"].as_str().unwrap().parse().unwrap();
    assert_eq!(fuel.to_bits(), c["fuel_g"].as_f64().unwrap().to_bits(), "cold: {r} against {}", c["fuel_g"]);
    // cold: more fuel, from the ambient temperature
    assert!(fuel > s["fuel_g"].as_f64().unwrap(), "cold {r} against warm {}", s["fuel_g"]);
    assert!(r["coolant_start_degc"].as_f64().unwrap() < 40.0, "{r}");
    // following a target speed given as an input (a traffic simulation's): 0 to 10 m/s in 10 s, then held
    let r = py("whole_car.py", &[fmu.to_str().unwrap(), "30.0", "0.01", r#"{"driver.cycle": "input"}"#]);
    let v = r["speed_mps"].as_f64().unwrap();
    assert!((v - 10.0).abs() < 0.1, "following the input: {v} m/s at 30 s, not 10: {r}");
}

#[test]
fn bad_calls_into_the_fmu_are_errors_with_a_message_and_it_goes_on() {
    let _g = common::shared();
    let d = scratch("fmu", "bad");
    let bad = d.join("bad-gears.toml");
    let good = std::fs::read_to_string(common::root().join(PRIUS)).unwrap();
    assert!(good.contains("\nps_sun_teeth = 30\n"));
    std::fs::write(&bad, good.replace("\nps_sun_teeth = 30\n", "\nps_sun_teeth = 31\n")).unwrap();
    for fmi in ["2", "3"] {
        let fmu = export(&d, &format!("plant{fmi}.fmu"), &["--vehicle", PRIUS, "--fmi", fmi]);
        let r = py("bad_calls.py", &[fmu.to_str().unwrap(), bad.to_str().unwrap()]);
        let check = |case: &str, status: i64, message: &str| {
            let c = &r[case];
            assert_eq!(c["status"], status, "FMI {fmi}, {case}: {c}");
            assert!(c["message"].as_str().unwrap().contains(message), "FMI {fmi}, {case}: {c}");
        };
        const ERROR: i64 = 3;
        check("doStep before initialization", ERROR, "is not allowed now: the instance is instantiated");
        check("an output before initialization", ERROR, "is known from EnterInitializationMode on");
        check("initialization", 0, "");
        check("set an output", ERROR, "sensors.vehicle_speed_mps is an output");
        check("an unknown value reference", ERROR, "no variable has value reference 99999");
        check("the wrong type", ERROR, "is a Real, not an Integer");
        check("a fixed parameter after initialization", ERROR, "plant.initial_soc_frac is a fixed parameter");
        check("a step of 1.5 ms", ERROR, "0.0015 s is not a whole number of milliseconds");
        check("a step from another time", ERROR, "the FMU is at 0 s");
        check("a NaN input", ERROR, "engine.throttle_frac = NaN is not a finite number");
        check("the step after the NaN", 0, "");
        // flagged as the plant flags a bad frame on the network
        assert_eq!(r["fault bits after the NaN"]["value"], u64::from(bus::fault::BAD_COMMAND), "FMI {fmi}: {r}");
        check("an infinite input", ERROR, "engine.throttle_frac = inf is not a finite number");
        if fmi == "2" {
            check("a negative flag", ERROR, "hvc.clutch_engage_flag = -1");
        }
        check("the step after", 0, "");
        assert_eq!(r["fault bits after"]["value"], 0, "FMI {fmi}: {r}");
        check("still stepping", 0, "");
        check("doStep after terminate", ERROR, "the instance is terminated");
        check("reset", 0, "");
        check("a vehicle file that fails its checks", ERROR, "planets do not fit");
        check("a state of charge of 1.5", ERROR, "plant.initial_soc_frac = 1.5: outside the battery's window");
        check("a good one after them", 0, "");
        check("terminate at the end", 0, "");
        check("a changed vehicle resource", -1, "the FMU was changed after export");
        check("an embedded vehicle that fails its checks", -1, "the vehicle this FMU carries fails its checks");
    }
}

#[test]
fn export_refuses_bad_input_with_status_2() {
    let _g = common::shared();
    let d = scratch("fmu", "refuse");
    let out = d.join("x.fmu");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[body]\nmass_kg = 1\n").unwrap();
    for (args, message) in [
        (vec!["--out", d.join("x.zip").to_str().unwrap()], "ends in .fmu"),
        (vec!["--out", out.to_str().unwrap(), "--vehicle", "no-such-car"], "--vehicle no-such-car: no such file"),
        (vec!["--out", out.to_str().unwrap(), "--vehicle", bad.to_str().unwrap()], "bad.toml"),
        (vec!["--out", out.to_str().unwrap(), "--fmi", "4"], "--fmi"),
        (vec!["--out", out.to_str().unwrap(), "--binary", "/no/such.so"], "--binary /no/such.so: no such file"),
    ] {
        let mut a = vec!["fmu", "export"];
        a.extend_from_slice(&args);
        let o = launch(&a);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {}", text(&o));
        assert!(text(&o).contains(message), "{a:?}: {}", text(&o));
        assert!(!out.exists(), "{a:?} left {}", out.display());
    }
    // nothing half-written beside it either
    assert_eq!(std::fs::read_dir(&*d).unwrap().count(), 1, "only bad.toml");
}

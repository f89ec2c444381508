//! Calibration as events with a tick: a calibration file's events reach
//! their units at their ticks, in the network of processes and in one
//! process alike (bit for bit); the run records them (record.mf4's
//! `calibration` group, summary.json, calibration.toml), a rerun with the
//! recorded events repeats the run bit for bit, a replay honours them, and
//! bad calibration files are refused.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use record::mdf::{MdfFile, MdfReader};

use crate::common;

use common::{launch, scratch, text};

fn mdf(dir: &Path) -> MdfFile {
    MdfReader::read(&dir.join("record.mf4")).unwrap()
}

/// The first tick whose record rows differ.
fn first_difference(a: &MdfFile, b: &MdfFile) -> Option<usize> {
    (0..a.records().min(b.records())).find(|&i| a.record(i) != b.record(i))
}

/// The signals that differ on record row `i`.
fn differing(a: &MdfFile, b: &MdfFile, i: usize) -> Vec<String> {
    a.channels.iter().filter(|c| a.value(c, i).to_bits() != b.value(c, i).to_bits()).map(|c| c.name.clone()).collect()
}

const EVENTS: &str = r#"
[[event]]
tick = 30000
unit = "driver"
param = "speed_kp_per_s"
value = 1.0

[[event]]
tick = 10000
unit = "mg1_ecu"
param = "speed_bandwidth_radps"
value = 120.0
"#;

fn run(dir: &Path, extra: &[&str]) -> std::process::Output {
    let d = dir.to_str().unwrap();
    let mut args = vec![
        "run",
        "networks/udds.toml",
        "--vehicle",
        "vehicles/prius-2010.toml",
        "--duration",
        "40",
        "--raster-ms",
        "1",
    ];
    args.extend_from_slice(&["-q", "--out", d]);
    args.extend_from_slice(extra);
    let o = launch(&args);
    assert!(o.status.success(), "{}", text(&o));
    o
}

#[test]
fn calibration_events_apply_at_their_ticks_everywhere_and_rerun_bit_for_bit() {
    let _g = common::shared();
    let s = scratch("cal", "events");
    let file = s.join("events.toml");
    std::fs::write(&file, EVENTS).unwrap();
    let f = file.to_str().unwrap();
    let (net, one, base, again) = (s.join("net"), s.join("one"), s.join("base"), s.join("again"));
    run(&net, &["--calibration", f]);
    run(&one, &["--calibration", f, "--in-process"]);
    run(&base, &["--in-process"]);
    // the network of processes and one process: the same record, bit for bit
    let (n, o, b) = (mdf(&net), mdf(&one), mdf(&base));
    assert_eq!(first_difference(&n, &o), None);
    assert_eq!(n.records(), 40_000);
    // against the run without: the same up to the first event, then MG1's
    // speed loop differs once it holds the engine speed (hybrid from 22 s),
    // before the driver's change
    let first = first_difference(&n, &b).expect("the calibration changed nothing");
    assert!((10_000..30_000).contains(&first), "first difference at tick {first}");
    let which = differing(&n, &b, first);
    assert!(which.iter().any(|c| c.starts_with("mg1.")), "{which:?}");
    // recorded: the record's group, the summary, calibration.toml
    let events = record::calibration_events(&n);
    assert_eq!(
        events,
        vec![
            (10_000, "mg1_ecu.speed_bandwidth_radps".to_string(), 120.0),
            (30_000, "driver.speed_kp_per_s".into(), 1.0)
        ]
    );
    assert_eq!(record::calibration_events(&o), events);
    let summary = common::summary(&net);
    assert_eq!(summary.calibration.len(), 2);
    assert_eq!((summary.calibration[0].tick, summary.calibration[0].value), (10_000, 120.0));
    let written = net.join("calibration.toml");
    assert_eq!(input::calibration::load(&written).unwrap(), input::calibration::load(&file).unwrap());
    // the recorded events rerun the run bit for bit
    run(&again, &["--calibration", written.to_str().unwrap()]);
    assert_eq!(first_difference(&n, &mdf(&again)), None);
    // a replay feeds the unit its events at their ticks
    for unit in ["mg1_ecu", "driver"] {
        let r = launch(&["replay", net.join("record.mf4").to_str().unwrap(), "--unit", unit, "-q"]);
        assert!(r.status.success(), "{unit}: {}", text(&r));
        assert!(text(&r).contains("identical"), "{}", text(&r));
    }
}

#[test]
fn bad_calibration_files_are_refused_with_what_is_wrong() {
    let _g = common::shared();
    let s = scratch("cal", "bad");
    let cases = [
        (
            "[[event]]\ntick = 5\nunit = \"mg1_ecu\"\nparam = \"speed_gain\"\nvalue = 1.0\n",
            "mg1_ecu.speed_bandwidth_radps",
        ),
        (
            "[[event]]\ntick = 5\nunit = \"mg1_ecu\"\nparam = \"speed_bandwidth_radps\"\nvalue = 0.0\n",
            "allowed above 0 to 300",
        ),
        (
            "[[event]]\ntick = 999999\nunit = \"driver\"\nparam = \"preview_s\"\nvalue = 0.1\n",
            "after the run's last tick",
        ),
        ("[[event]]\ntick = 5\nunit = \"driver\"\n", "param"),
        ("[[events]]\ntick = 5\n", "events"),
        ("", "the file is empty"),
    ];
    for (i, (body, want)) in cases.iter().enumerate() {
        let p = s.join(format!("bad{i}.toml"));
        std::fs::write(&p, body).unwrap();
        let o = launch(
            &["run", "networks/udds.toml", "--duration", "5", "--in-process", "-q", "--calibration"]
                .into_iter()
                .chain([p.to_str().unwrap(), "--out", s.join("out").to_str().unwrap()])
                .collect::<Vec<_>>(),
        );
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{body}: {t}");
        assert!(t.contains(want) && t.contains(&format!("bad{i}.toml")) && !t.contains("panicked"), "{body}: {t}");
    }
}

//! Swapping a unit for another build, with real binaries: the ECMS HVC over
//! the whole UDDS through `launch compare`; every kind of bad binary gets its
//! own clear error before tick 0 and none hangs; `launch replay` of a 1 ms
//! record gives "identical" with each unit's own build and the first
//! divergent tick with a build of another gain.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::common;
use common::{alt_build, json, launch, leftovers, scratch, text, unit_binary};

const TAG: &str = "swap";

/// Processes whose command line contains `needle`.
fn processes_with(needle: &str) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().filter_map(|e| e.ok()) {
        if e.file_name().to_string_lossy().parse::<u32>().is_err() {
            continue;
        }
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else { continue };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(needle) {
            out.push(cmd);
        }
    }
    out
}

fn script(dir: &Path, name: &str, body: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// `launch compare` with the ECMS build swapped in: both runs as six
/// processes, each its own record and summary, the builds named, the
/// differences those of the two summaries. (What ECMS achieves over the
/// whole UDDS is the in-process tests' to prove, `udds.rs`; that one
/// process steps it exactly as its own process does, `sweep.rs`'s.)
#[test]
#[ignore = "long tier, scripts/test runs it: two networks over 200 s of UDDS"]
fn the_ecms_hvc_swapped_in_is_compared_with_the_rules_run_for_run() {
    let _g = common::shared();
    let ecms = unit_binary("hvc_ecu_ecms");
    let d = scratch(TAG, "compare");
    let swap = format!("hvc_ecu={}", ecms.display());
    let o = launch(&[
        "compare",
        "networks/udds.toml",
        "--swap",
        &swap,
        "--duration",
        "200",
        "--out",
        d.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for want in
        ["baseline", "swapped", "SOC-corrected mpg", "trace violations", "engine starts", "wall time s", "hvc_ecu_ecms"]
    {
        assert!(out.contains(want), "{want:?} not in:\n{out}");
    }
    let text = std::fs::read_to_string(d.join("compare.json")).unwrap();
    let c: rig::compare::Comparison = serde_json::from_str(&text).unwrap();
    let (b, s) = (&c.baseline, &c.swapped);
    let build = |s: &record::Summary| s.processes.iter().find(|p| p.unit == "hvc_ecu").unwrap().build.clone();
    assert_eq!(build(b), "hvc_ecu 0.1.0");
    assert_eq!(build(s), "hvc_ecu_ecms 0.1.0");
    // both as six processes, over the same ticks, and they differ (ECMS starts the engine otherwise)
    for r in [b, s] {
        assert_eq!((r.ticks, r.mode.as_str(), r.processes.len()), (200_000, "lockstep", 6));
    }
    assert_ne!((b.fuel_g, b.soc_end_frac), (s.fuel_g, s.soc_end_frac), "the two builds drove alike");
    // the differences are the summaries'
    for (key, get) in [
        ("soc_end_pct", (|s: &record::Summary| 100.0 * s.soc_end_frac) as fn(&record::Summary) -> f64),
        ("fuel_g", |s| s.fuel_g),
    ] {
        let d = &c.delta[key];
        assert!((d.baseline - get(b)).abs() < 1e-9 && (d.swapped - get(s)).abs() < 1e-9, "{key}: {d:?}");
        assert!((d.diff - (d.swapped - d.baseline)).abs() < 1e-12, "{key}");
    }
    // each run kept its own record and summary
    for run in ["baseline", "swapped"] {
        assert!(d.join(run).join("record.mf4").exists() && d.join(run).join("summary.json").exists());
        let prefix = transport::run::RunFile::load(&d.join(run).join("run.toml")).unwrap().iceoryx_prefix;
        let left = leftovers(&prefix);
        assert!(left.is_empty(), "{run}: left behind: {left:?}");
    }
}

#[test]
#[ignore = "long tier, scripts/test runs it: a test-only build"]
fn every_bad_swap_gets_its_own_clear_error_before_tick_0_and_none_hangs() {
    let _g = common::shared();
    let alt = alt_build("mg2_ecu_other_interface");
    let d = scratch(TAG, "bad");
    let not_exec = script(&d, "not_executable", "exit 0");
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&not_exec, std::fs::Permissions::from_mode(0o644)).unwrap();
    }
    // a marker no other process has: the script's child must be stopped too
    let marker = format!("{}.25", 9000 + std::process::id() % 1000);
    let cases: Vec<(&str, String, Vec<String>)> = vec![
        ("hvc_ecu", d.join("no_such_binary").display().to_string(), vec!["no_such_binary not found".into()]),
        ("hvc_ecu", not_exec.display().to_string(), vec!["is not executable".into()]),
        (
            "hvc_ecu",
            script(&d, "exits_at_once", "echo 'bye' >&2; exit 0").display().to_string(),
            vec!["exited with status 0 before it announced itself".into(), "bye".into()],
        ),
        (
            "hvc_ecu",
            script(&d, "never_announces", &format!("sleep {marker}")).display().to_string(),
            vec!["did not announce itself within 5.0 s".into(), "never_announces".into()],
        ),
        (
            "engine_ecu",
            script(&d, "crashes", "kill -SEGV $$").display().to_string(),
            vec!["engine_ecu".into(), "killed by signal 11 (SIGSEGV) before it announced itself".into()],
        ),
        (
            "hvc_ecu",
            unit_binary("mg2_ecu").display().to_string(),
            vec!["announced itself as mg2_ecu".into(), "must be a build of hvc_ecu".into()],
        ),
        (
            "mg2_ecu",
            alt.display().to_string(),
            vec![
                "refusing mg2_ecu".into(),
                alt.display().to_string(),
                format!("this network's is {:016x}", bus::INTERFACE_HASH),
                "frames that differ: mg2".into(),
                "before tick 0".into(),
            ],
        ),
    ];
    for (i, (unit, bin, wants)) in cases.iter().enumerate() {
        let out = d.join(format!("run{i}"));
        let swap = format!("{unit}={bin}");
        let t0 = Instant::now();
        let o = launch(&[
            "run",
            "networks/udds.toml",
            "--duration",
            "5",
            "--swap",
            &swap,
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]);
        let took = t0.elapsed();
        let err = text(&o);
        assert_eq!(o.status.code(), Some(2), "{swap}: {err}");
        assert!(took < Duration::from_secs(10), "{swap}: took {took:?}");
        for w in wants {
            assert!(err.contains(w.as_str()), "{swap}: {w:?} not in: {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
        // refused before tick 0: no summary; nothing left running or in shared memory
        assert!(!out.join("summary.json").exists(), "{swap}");
        if let Ok(run) = transport::run::RunFile::load(&out.join("run.toml")) {
            let left = leftovers(&run.iceoryx_prefix);
            assert!(left.is_empty(), "{swap}: left behind: {left:?}");
            let left = processes_with(&out.join("run.toml").display().to_string());
            assert!(left.is_empty(), "{swap}: still running: {left:?}");
        }
    }
    assert!(
        processes_with(&format!("sleep {marker}")).is_empty(),
        "the never-announcing script's child is still running"
    );
}

/// A 30 s network run recorded at every tick.
fn record_30s(d: &Path) -> PathBuf {
    let rec = d.join("rec");
    let o = launch(&[
        "run",
        "networks/udds.toml",
        "--duration",
        "30",
        "--raster-ms",
        "1",
        "--out",
        rec.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    rec.join("record.mf4")
}

#[test]
fn replaying_each_unit_with_its_own_build_is_identical() {
    let _g = common::shared();
    let d = scratch(TAG, "replay-own");
    let rec = record_30s(&d);
    for unit in ["driver", "hvc_ecu", "engine_ecu", "mg1_ecu", "mg2_ecu"] {
        let out = d.join(format!("replay-{unit}"));
        let o = launch(&["replay", rec.to_str().unwrap(), "--unit", unit, "--out", out.to_str().unwrap(), "-q"]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(0), "{unit}: {t}");
        assert!(t.contains(&format!("identical: every signal of {unit} on every tick, bit for bit")), "{t}");
        let r = json(&out.join("replay.json"));
        assert_eq!(r["ticks"], 30_000, "{unit}");
        assert_eq!(r["differing_ticks"], 0, "{unit}");
        assert_eq!(r["build"], format!("{unit} 0.1.0"));
        let run = transport::run::RunFile::load(&out.join("run.toml")).unwrap();
        let left = leftovers(&run.iceoryx_prefix);
        assert!(left.is_empty(), "{unit}: left behind: {left:?}");
    }
    // a record made in one process replays the same
    let one = d.join("one");
    let o = launch(&[
        "run",
        "networks/udds.toml",
        "--in-process",
        "--duration",
        "30",
        "--raster-ms",
        "1",
        "--out",
        one.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = launch(&["replay", one.join("record.mf4").to_str().unwrap(), "--unit", "hvc_ecu", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

#[test]
#[ignore = "long tier, scripts/test runs it: a test-only build"]
fn replaying_with_a_build_of_another_gain_reports_the_first_divergent_tick() {
    let _g = common::shared();
    let alt = alt_build("driver_other_gain");
    let d = scratch(TAG, "replay-gain");
    let rec = record_30s(&d);
    let out = d.join("replay");
    let o = launch(&[
        "replay",
        rec.to_str().unwrap(),
        "--unit",
        "driver",
        "--bin",
        alt.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    let r = json(&out.join("replay.json"));
    assert_eq!(r["build"], "driver 0.1.0 (alt-gain)");
    let first = r["first_divergent_tick"].as_u64().unwrap();
    // the gain acts on the speed error, which is zero while the trace is at
    // standstill: UDDS first moves at 20 s, and the driver parts from the
    // record on that tick or just after
    let cycle = driver::Cycle::udds().unwrap();
    let moves = (0..30_000u64).find(|k| cycle.speed_mps(*k as f64 * 0.001) > 0.0).unwrap();
    assert!(first >= moves && first < moves + 100, "first divergent tick {first}, the trace moves at {moves}");
    assert!(t.contains(&format!("differs: first at tick {first}")), "{t}");
    let signals = r["signals"].as_array().unwrap();
    let pedal = signals.iter().find(|s| s["signal"] == "driver.accel_pedal_frac").unwrap();
    assert_eq!(pedal["first_tick"].as_u64().unwrap(), first);
    let n = pedal["ticks"].as_u64().unwrap();
    assert!(n > 1000 && n <= 30_000 - first, "{n}");
    assert!(t.contains("driver.accel_pedal_frac") && t.contains(&format!("{n} ticks")), "{t}");
    assert_eq!(
        r["differing_ticks"].as_u64().unwrap(),
        signals.iter().map(|s| s["ticks"].as_u64().unwrap()).max().unwrap()
    );
    // a 5 % gain change moves the pedal by well under 1 %: within a 1 % tolerance it is the same
    let o = launch(&[
        "replay",
        rec.to_str().unwrap(),
        "--unit",
        "driver",
        "--bin",
        alt.to_str().unwrap(),
        "--tolerance",
        "0.01",
        "-q",
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("identical within tolerance 1e-2"), "{t}");
}

#[test]
fn replay_refuses_what_it_cannot_replay() {
    let _g = common::shared();
    let d = scratch(TAG, "replay-bad");
    // a record of every 10th tick
    let coarse = d.join("coarse");
    let o = launch(&[
        "run",
        "networks/udds.toml",
        "--duration",
        "2",
        "--raster-ms",
        "10",
        "--out",
        coarse.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let rec = coarse.join("record.mf4");
    let r = rec.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["replay", r, "--unit", "driver"], "needs a record at a 1 ms raster: run again with `--raster-ms 1`"),
        (&["replay", r, "--unit", "plant"], "the plant is not replayed"),
        (&["replay", r, "--unit", "nobody"], "`nobody` is not a unit"),
        (&["replay", "/no/such/record.mf4", "--unit", "driver"], "/no/such/record.mf4"),
        (&["replay", "Cargo.toml", "--unit", "driver"], "not an MDF 4 file"),
        (&["replay", r, "--unit", "driver", "--tolerance", "-1"], "--tolerance"),
    ];
    for (args, want) in cases {
        let o = launch(args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(t.contains(want), "{args:?}: {want:?} not in {t}");
        assert!(!t.contains("panicked"), "{t}");
    }
}

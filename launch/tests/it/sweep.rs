//! `launch sweep`: a sweep file's runs, here N at a time and one per call
//! (a job array's task), resumed after a kill, collected into one table;
//! bad sweep files refused before any run; the Dask driver on a
//! LocalCluster giving the table `--jobs 2` gives.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{root, scratch, text};

fn launch() -> Command {
    let mut c = common::launch_cmd();
    c.current_dir(root()).env_remove("SLURM_ARRAY_TASK_ID").env_remove("JOB_COMPLETION_INDEX");
    c
}

fn sweep(args: &[&str]) -> Output {
    launch().arg("sweep").args(args).output().unwrap()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", text(o));
    text(o)
}

/// Writes `dir/name`, a sweep of networks/udds.toml (by absolute path)
/// with `body` after the network line; returns its path.
fn sweep_file(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    let net = root().canonicalize().unwrap().join("networks/udds.toml");
    std::fs::write(&path, format!("network = \"{}\"\n{body}", net.display())).unwrap();
    path
}

/// A sweep of 12 short runs: both vehicles x UDDS and HWFET x (the
/// rule-based HVC, the ECMS HVC at two equivalence factors).
fn small_sweep(dir: &Path) -> PathBuf {
    let r = root().canonicalize().unwrap();
    let body = format!(
        r#"duration_s = 40.0
[axes]
vehicle = ["{r}/vehicles/seed-2013.toml", "{r}/vehicles/prius-2010.toml"]
cycle = ["udds", "hwfet"]
"build.hvc_ecu" = ["hvc_ecu", "hvc_ecu_ecms"]
"hvc_ecu.equivalence_factor" = {{ values = [2.0, 3.5], when = {{ "build.hvc_ecu" = "hvc_ecu_ecms" }} }}
"#,
        r = r.display()
    );
    sweep_file(dir, "small.toml", &body)
}

fn complete(out: &Path) -> usize {
    std::fs::read_dir(out.join("runs"))
        .map(|d| d.filter_map(|e| e.ok()).filter(|e| e.path().join("row.json").is_file()).count())
        .unwrap_or(0)
}

/// `ran N` and `skipped M` from the closing table.
fn counts(t: &str) -> (usize, usize) {
    let n = |key: &str| -> usize {
        let line = t.lines().find(|l| l.trim_start().starts_with(key)).unwrap_or_else(|| panic!("no `{key}` in {t}"));
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    };
    (n("ran "), n("skipped "))
}

fn csv(out: &Path) -> String {
    std::fs::read_to_string(out.join("sweep.csv")).unwrap()
}

/// Processes whose command line names `needle`.
fn pids_with(needle: &str) -> Vec<u32> {
    let me = std::process::id();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| *pid != me)
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .map(|c| String::from_utf8_lossy(&c).contains(needle))
                .unwrap_or(false)
        })
        .collect()
}

#[test]
fn a_sweep_runs_every_row_resumes_after_a_kill_and_collects_the_same_table() {
    let _g = common::shared();
    let d = scratch("sweep", "resume");
    let file = small_sweep(&d);
    let f = file.to_str().unwrap();
    let (a, b) = (d.join("a"), d.join("b"));

    // uninterrupted
    let t = ok(&sweep(&[f, "--jobs", "2", "--out", a.to_str().unwrap()]));
    assert_eq!(counts(&t), (12, 0), "{t}");
    ok(&sweep(&["collect", a.to_str().unwrap()]));
    let table = csv(&a);
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), 13, "{table}");
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name}: {header:?}"));
    let (build, ef, fuel) = (col("build.hvc_ecu"), col("hvc_ecu.equivalence_factor"), col("soc_corrected_fuel_g"));
    let cells: Vec<Vec<&str>> = lines[1..].iter().map(|l| l.split(',').collect()).collect();
    for c in &cells {
        // the parameter is there exactly where the ECMS build runs
        assert_eq!(c[build] == "hvc_ecu_ecms", !c[ef].is_empty(), "{c:?}");
        assert!(c[fuel].parse::<f64>().unwrap() > 0.0, "{c:?}");
    }
    // the swap took effect: each ECMS row ran the ECMS build, and differs
    let runs = a.join("runs");
    let s1 = common::summary(&runs.join("001-seed-2013_udds_hvc_ecu_ecms_equivalence_factor=2"));
    assert!(s1.processes.iter().any(|p| p.build.starts_with("hvc_ecu_ecms")), "{:?}", s1.processes);
    let s0 = common::summary(&runs.join("000-seed-2013_udds_hvc_ecu"));
    assert!(s0.processes.iter().all(|p| !p.build.contains("ecms")));
    assert_ne!(cells[0][fuel], cells[2][fuel], "the ECMS build ran as the rule-based one");
    assert_ne!(cells[1][fuel], cells[2][fuel], "the equivalence factor changed nothing");

    // again: nothing to do
    let t = ok(&sweep(&[f, "--jobs", "2", "--out", a.to_str().unwrap()]));
    assert_eq!(counts(&t), (0, 12), "{t}");

    // killed (SIGKILL, the sweep's own process) after a few runs
    let mut child = launch()
        .args(["sweep", f, "--jobs", "1", "--out", b.to_str().unwrap(), "-q"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while complete(&b) < 4 {
        assert!(t0.elapsed() < Duration::from_secs(120), "no 4 runs complete in 120 s");
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before it was killed");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // its run in progress ends with it (parent-death signal)
    let t0 = Instant::now();
    while !pids_with(b.to_str().unwrap()).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "a run outlived its sweep: {:?}",
            pids_with(b.to_str().unwrap())
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let done = complete(&b);
    assert!(done < 12, "every run finished before the kill");
    let t = ok(&sweep(&[f, "--jobs", "2", "--out", b.to_str().unwrap()]));
    let (ran, skipped) = counts(&t);
    assert_eq!((ran, skipped), (12 - done, done), "{t}");
    ok(&sweep(&["collect", b.to_str().unwrap()]));
    assert_eq!(csv(&b), table, "the resumed sweep's table differs from the uninterrupted one's");
    assert_eq!(std::fs::read(b.join("sweep.parquet")).unwrap(), std::fs::read(a.join("sweep.parquet")).unwrap());
    assert!(a.join("sweep.html").is_file());
    let figures = std::fs::read_dir(a.join("figures")).unwrap().count();
    assert!(figures >= 4 * 4, "{figures} figures");
    assert!(a.join("figures/soc_corrected_mpg-vs-hvc_ecu_equivalence_factor.png").is_file());
}

#[test]
fn list_and_one_row_per_call_as_a_job_array_runs_it() {
    let _g = common::shared();
    let d = scratch("sweep", "index");
    let file = small_sweep(&d);
    let f = file.to_str().unwrap();
    let out = d.join("out");
    let t = ok(&sweep(&[f, "--list"]));
    assert!(t.contains("12 runs"), "{t}");
    assert_eq!(t.lines().count(), 14, "{t}");
    assert!(t.lines().nth(2).unwrap().starts_with("0 "), "{t}");
    let plan: serde_json::Value = serde_json::from_str(&ok(&sweep(&[f, "--list", "--json"]))).unwrap();
    assert_eq!(plan["rows"].as_array().unwrap().len(), 12);
    assert!(!out.exists(), "--list wrote something");

    // the index from the environment: Slurm's, then Kubernetes'
    for (var, i) in [("SLURM_ARRAY_TASK_ID", "3"), ("JOB_COMPLETION_INDEX", "7")] {
        let o = launch().args(["sweep", f, "--out", out.to_str().unwrap()]).env(var, i).output().unwrap();
        let t = ok(&o);
        assert!(t.contains(&format!("run {i} (")), "{t}");
    }
    let mut dirs: Vec<String> = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    dirs.sort();
    assert_eq!(dirs.len(), 2, "{dirs:?}");
    assert!(dirs[0].starts_with("003-") && dirs[1].starts_with("007-"), "{dirs:?}");
    // the same row again is skipped
    let t = ok(&sweep(&[f, "--index", "3", "--out", out.to_str().unwrap()]));
    assert!(t.contains("skipped"), "{t}");
    // collect tabulates the two, says which are missing
    let t = ok(&sweep(&["collect", out.to_str().unwrap()]));
    assert!(t.contains("2 of 12 runs") && t.contains("missing      10"), "{t}");
    assert_eq!(csv(&out).lines().count(), 3);

    for (var, v, want) in [
        ("SLURM_ARRAY_TASK_ID", "x1", "SLURM_ARRAY_TASK_ID=x1"),
        ("JOB_COMPLETION_INDEX", "12", "--index 12: the sweep has 12 runs (0 to 11)"),
    ] {
        let o = launch().args(["sweep", f, "--out", out.to_str().unwrap()]).env(var, v).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains(want), "{}", text(&o));
    }
    let o = sweep(&[f, "--index", "99", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("--index 99: the sweep has 12 runs (0 to 11)"), "{}", text(&o));
}

#[test]
fn bad_sweep_files_exit_2_naming_the_key_and_value_before_any_run() {
    let _g = common::shared();
    let d = scratch("sweep", "bad");
    let cases: &[(&str, &str, &[&str])] = &[
        ("unknown-axis", "wheels = [1, 2]", &["axes.wheels", "unknown axis"]),
        ("empty-axis", "cycle = []", &["axes.cycle", "= []", "empty"]),
        ("soc-out-of-range", "initial_soc_frac = [0.65, 0.99]", &["initial_soc_frac = 0.99", "initial SOC 0.99"]),
        (
            "ef-out-of-range",
            "\"build.hvc_ecu\" = [\"hvc_ecu_ecms\"]\n\"hvc_ecu.equivalence_factor\" = [3.0, 25.0]",
            &["equivalence_factor = 25", "allowed above 0 to 20"],
        ),
        ("unknown-param", "\"mg2_ecu.bogus_gain\" = [1.0]", &["mg2_ecu.bogus_gain = 1", "unknown field `bogus_gain`"]),
        (
            "param-of-another-build",
            "\"build.hvc_ecu\" = [\"hvc_ecu\", \"hvc_ecu_ecms\"]\n\"hvc_ecu.equivalence_factor\" = [3.0]",
            &["run 0", "build.hvc_ecu = hvc_ecu", "unknown field `equivalence_factor`"],
        ),
        ("unknown-unit", "\"gearbox.ratio\" = [1.0]", &["axes.gearbox.ratio", "`gearbox` is not a unit"]),
        (
            "bad-range",
            "initial_soc_frac = { from = 0.7, to = 0.6, step = 0.01 }",
            &["axes.initial_soc_frac", "from 0.7 to 0.6"],
        ),
        (
            "bad-when",
            "cycle = [\"udds\"]\nseed = { count = 2, when = { cycle = \"hwfet\" } }",
            &["axes.seed", "`hwfet` is not a value"],
        ),
        (
            "no-such-vehicle",
            "vehicle = [\"/no/such/vehicle.toml\"]",
            &["vehicle = /no/such/vehicle.toml", "no such file"],
        ),
        (
            "unknown-vehicle-key",
            "\"vehicle.gears.final_drive_ratio\" = [3.3]",
            &["vehicle.gears.final_drive_ratio = 3.3", "its numbers are", "final_driven_teeth"],
        ),
        (
            "vehicle-key-out-of-bounds",
            "\"vehicle.gears.final_driven_teeth\" = [77, 400]",
            &["run 1", "final_driven_teeth = 400", "gears.final_driven_teeth", "400"],
        ),
        ("vehicle-key-not-a-number", "\"vehicle.gears.final_driven_teeth\" = [\"many\"]", &["a number"]),
        (
            "sample-without-seed",
            "cycle = [\"udds\"]\n[sample]\ninitial_soc_frac = { uniform = [0.6, 0.7] }",
            &["sample.initial_soc_frac", "seed"],
        ),
    ];
    for (name, axes, want) in cases {
        let path = sweep_file(&d, &format!("{name}.toml"), &format!("duration_s = 5.0\n[axes]\n{axes}\n"));
        let out = d.join(format!("out-{name}"));
        for args in [vec!["--jobs", "2"], vec!["--list"]] {
            let mut a = vec![path.to_str().unwrap(), "--out", out.to_str().unwrap()];
            a.extend(args);
            let o = sweep(&a);
            let t = text(&o);
            assert_eq!(o.status.code(), Some(2), "{name}: {t}");
            for w in *want {
                assert!(t.contains(w), "{name}: no `{w}` in: {t}");
            }
            assert!(!t.contains("panicked"), "{name}: {t}");
            assert!(!out.join("runs").exists(), "{name}: a run started");
        }
    }
    // zip: axes of one length
    let path = sweep_file(
        &d,
        "zip.toml",
        "combine = \"zip\"\n[axes]\ncycle = [\"udds\", \"hwfet\"]\ninitial_soc_frac = [0.6]\n",
    );
    let o = sweep(&[path.to_str().unwrap(), "--list"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("axes.initial_soc_frac") && text(&o).contains("has 1 values, the first axis 2"),
        "{}",
        text(&o)
    );
}

/// A run that fails while running is reported with its index and message;
/// the others complete; a second call tries only it again. (The network's
/// processes, summaries only.)
#[test]
fn a_failed_run_is_reported_and_the_others_go_on() {
    let _g = common::shared();
    let d = scratch("sweep", "failed");
    let bad = d.join("mg2_ecu_broken");
    std::fs::write(&bad, "#!/bin/sh\necho 'mg2_ecu_broken: cannot start: no calibration' >&2\nexit 3\n").unwrap();
    std::fs::set_permissions(&bad, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let body = format!(
        "in_process = false\nrecord = false\nduration_s = 2.0\n[axes]\n\"build.mg2_ecu\" = [\"mg2_ecu\", \"{}\"]\n",
        bad.display()
    );
    let path = sweep_file(&d, "failing.toml", &body);
    let out = d.join("out");
    let o = sweep(&[path.to_str().unwrap(), "--jobs", "2", "--out", out.to_str().unwrap()]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("failed       1"), "{t}");
    assert!(t.contains("run 1 (001-mg2_ecu_broken)"), "{t}");
    assert!(t.contains("exited with status 3"), "{t}");
    assert_eq!(complete(&out), 1);
    assert!(common::summary(&out.join("runs/000-mg2_ecu")).ticks == 2000);
    // `record = false`: the summary, no record
    assert!(!out.join("runs/000-mg2_ecu/record.mf4").exists());
    let o = sweep(&[path.to_str().unwrap(), "--jobs", "2", "--out", out.to_str().unwrap()]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("ran          0") && t.contains("skipped      1"), "{t}");
}

/// The ECMS build stepped in one process records what its own process
/// records in the network, bit for bit (over the HWFET: a built-in cycle
/// other than the network's reaches the units by its name).
#[test]
fn the_in_process_ecms_hvc_records_what_the_networks_does() {
    let _g = common::shared();
    let d = scratch("sweep", "ecms-identical");
    let ecms = common::unit_binary("hvc_ecu_ecms");
    let swap = format!("hvc_ecu={}", ecms.display());
    let (net, one) = (d.join("net"), d.join("one"));
    for (dir, extra) in [(&net, None), (&one, Some("--in-process"))] {
        // over the HWFET, the engine running (a built-in cycle other than
        // the network's, by its name in the units' run file)
        let mut args = vec![
            "run",
            "networks/udds.toml",
            "--cycle",
            "hwfet",
            "--swap",
            &swap,
            "--duration",
            "60",
            "--raster-ms",
            "1",
            "-q",
        ];
        args.extend(["--out", dir.to_str().unwrap()]);
        args.extend(extra);
        let o = launch().args(&args).output().unwrap();
        assert!(o.status.success(), "{}", text(&o));
    }
    let (x, y) = (
        record::mdf::MdfReader::read(&net.join("record.mf4")).unwrap(),
        record::mdf::MdfReader::read(&one.join("record.mf4")).unwrap(),
    );
    assert_eq!(x.records(), 60_000);
    assert_eq!(x.channels, y.channels);
    assert!(x.data == y.data, "the in-process ECMS record differs from the network's");
    let s = common::summary(&one);
    assert!(s.processes.iter().any(|p| p.build.starts_with("hvc_ecu_ecms")), "{:?}", s.processes);
    // another binary of that name is not this build: refused in one process
    let copy = d.join("hvc_ecu_ecms");
    std::fs::copy(&ecms, &copy).unwrap();
    let other = format!("hvc_ecu={}", copy.display());
    let o = launch()
        .args(["run", "networks/udds.toml", "--in-process", "--swap", &other, "--duration", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("another build"), "{}", text(&o));
}

/// A Python with dask.distributed and pyarrow: `.venv` (`.ci/run` installs
/// them), else installed there now (needs PyPI).
fn python_with_dask() -> PathBuf {
    let py = root().join(".venv/bin/python");
    let has = |py: &Path| {
        Command::new(py)
            .args(["-c", "import dask.distributed, pyarrow, pandas"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    };
    if !has(&py) {
        if !py.exists() {
            let st = Command::new("python3").args(["-m", "venv"]).arg(root().join(".venv")).status().unwrap();
            assert!(st.success());
        }
        let st = Command::new(root().join(".venv/bin/pip"))
            .args(["install", "-q", "dask[distributed]>=2024", "pyarrow>=15", "pandas"])
            .status()
            .unwrap();
        assert!(st.success(), "installing dask into .venv");
    }
    py
}

#[test]
fn the_dask_driver_on_a_local_cluster_collects_the_table_jobs_2_does() {
    let _g = common::shared();
    let py = python_with_dask();
    let d = scratch("sweep", "dask");
    let file = small_sweep(&d);
    let f = file.to_str().unwrap();
    let (jobs, dask) = (d.join("jobs"), d.join("dask"));
    ok(&sweep(&[f, "--jobs", "2", "--out", jobs.to_str().unwrap(), "-q"]));
    ok(&sweep(&["collect", jobs.to_str().unwrap()]));
    let o = Command::new(&py)
        .current_dir(root())
        .args([root().join("contrib/dask_sweep.py").to_str().unwrap(), f, "--local", "2"])
        .args(["--out", dask.to_str().unwrap(), "--launch", env!("CARGO_BIN_EXE_launch")])
        .output()
        .unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("12/12 runs done"), "{t}");
    assert_eq!(csv(&dask), csv(&jobs), "the Dask driver's table differs from --jobs 2's");
    // every run ran once, in a Dask worker's process
    assert_eq!(complete(&dask), 12);
    // the Parquet file, read by pyarrow, is the CSV's table
    let check = r#"
import sys, pandas as pd, pyarrow.parquet as pq
t = pq.read_table(sys.argv[1] + "/sweep.parquet").to_pandas()
c = pd.read_csv(sys.argv[1] + "/sweep.csv")
assert list(t.columns) == list(c.columns), (list(t.columns), list(c.columns))
assert len(t) == 12
pd.testing.assert_frame_equal(t, c, check_dtype=False)
print("parquet == csv", t.shape)
"#;
    let o = Command::new(&py).args(["-c", check, dask.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

/// Monte Carlo: each seed's draws are the run's values (its SOC at tick 0
/// is the drawn one), the same on every call.
#[test]
fn draws_per_seed_reach_the_runs() {
    let _g = common::shared();
    let d = scratch("sweep", "draws");
    let path = sweep_file(
        &d,
        "mc.toml",
        "duration_s = 5.0\nrecord = false\n[axes]\nseed = { count = 4 }\n[sample]\ninitial_soc_frac = { uniform = [0.6, 0.7] }\n\"driver.speed_kp_per_s\" = { normal = [2.0, 0.2] }\n",
    );
    let f = path.to_str().unwrap();
    assert_eq!(ok(&sweep(&[f, "--list", "--json"])), ok(&sweep(&[f, "--list", "--json"])));
    let out = d.join("out");
    ok(&sweep(&[f, "--jobs", "2", "--out", out.to_str().unwrap(), "-q"]));
    ok(&sweep(&["collect", out.to_str().unwrap()]));
    let table = csv(&out);
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (drawn, start) = (col("initial_soc_frac"), col("soc_start_frac"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4);
    for r in &rows {
        let soc: f64 = r[drawn].parse().unwrap();
        assert!((0.6..0.7).contains(&soc), "{r:?}");
        assert_eq!(r[drawn], r[start], "the drawn SOC is not the run's");
    }
    assert_ne!(rows[0][drawn], rows[1][drawn]);
}

/// A vehicle key's values reach the runs: each run's vehicle.toml has the
/// key set (and keeps the base vehicle's name), each run completes, and
/// the collected table has the key's column. The optimum is a row too: its
/// rows are solved, not run, on the row's vehicle and duration, and
/// tabulated beside the strategy's.
#[test]
fn vehicle_keys_reach_the_runs_and_the_optimum_is_a_row() {
    let _g = common::shared();
    let d = scratch("sweep", "vehicle-keys");
    let path = sweep_file(
        &d,
        "fd.toml",
        "duration_s = 60.0\nrecord = false\n[axes]\n\"build.hvc_ecu\" = [\"hvc_ecu\", \"optimum\"]\n\
         \"vehicle.gears.final_driven_teeth\" = { from = 65, to = 89, step = 24 }\n",
    );
    let f = path.to_str().unwrap();
    let out = d.join("out");
    ok(&sweep(&[f, "--jobs", "2", "--out", out.to_str().unwrap(), "-q"]));
    let mut teeth = Vec::new();
    let mut optimum_fuel = Vec::new();
    for e in std::fs::read_dir(out.join("runs")).unwrap() {
        let dir = e.unwrap().path();
        let v = vehicle::Vehicle::load(&dir.join("vehicle.toml")).unwrap();
        assert_eq!(v.name(), "seed-2013", "the base vehicle, one key changed");
        let s = common::summary(&dir);
        assert!(s.distance_km > 0.02, "{}: the car moved", dir.display());
        if dir.to_string_lossy().contains("optimum") {
            let o = common::json(&dir.join("optimum.json"));
            assert_eq!(s.mode, "optimum");
            assert_eq!(o["points"].as_array().unwrap().len(), 60, "the row's 60 s");
            assert_eq!(s.engine_start_count, o["starts"].as_u64().unwrap());
            assert!(s.soc_end_frac >= s.soc_start_frac && s.speed_error_rms_mph == 0.0, "{s:?}");
            optimum_fuel.push((v.spec.gears.final_driven_teeth, s.soc_corrected_fuel_g));
        } else {
            teeth.push(v.spec.gears.final_driven_teeth);
        }
    }
    teeth.sort();
    assert_eq!(teeth, [65, 89]);
    optimum_fuel.sort_by_key(|t| t.0);
    assert!(optimum_fuel.len() == 2 && optimum_fuel[0].1 != optimum_fuel[1].1, "the key reached it: {optimum_fuel:?}");
    ok(&sweep(&["collect", out.to_str().unwrap()]));
    let table = csv(&out);
    assert!(table.lines().next().unwrap().contains("vehicle.gears.final_driven_teeth"), "{table}");
    assert_eq!(table.lines().filter(|l| l.contains(",optimum,")).count(), 2, "{table}");
}

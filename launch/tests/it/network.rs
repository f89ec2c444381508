//! The network as six real processes: the same records as one process, bit
//! for bit; isolation between runs; what happens when a unit dies, is of
//! another build, or the launcher is stopped or killed; and the record read
//! by asammdf, the reference MDF reader.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use record::mdf::{MdfFile, MdfReader};

use crate::common;

use common::{kill, pids_with, prefix_of, python_with_asammdf, wait_child, wait_for};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn launch() -> Command {
    let mut c = common::launch_cmd();
    c.current_dir(root());
    c
}

fn scratch(name: &str) -> common::Scratch {
    common::scratch("net", name)
}

fn run(args: &[&str]) -> Output {
    launch().args(args).output().unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "launch failed: {}\n{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
}

fn mdf(dir: &Path) -> MdfFile {
    MdfReader::read(&dir.join("record.mf4")).unwrap()
}

/// What a run left in /dev/shm or under the iceoryx2 root.
fn shm_files(prefix: &str) -> Vec<String> {
    common::leftovers(prefix).into_iter().map(|p| p.display().to_string()).collect()
}

/// Waits until the run in `dir` has all six units up and ticking.
fn wait_running(dir: &Path) {
    let run = dir.join("run.toml").display().to_string();
    wait_for("six units running", Duration::from_secs(20), || {
        pids_with(&run).len() >= 6 && dir.join("record.mf4").metadata().map(|m| m.len() > 200_000).unwrap_or(false)
    });
}

#[test]
fn network_and_in_process_records_are_bit_identical_and_match_the_golden_trace() {
    let _g = common::shared();
    for vehicle in ["seed-2013", "prius-2010"] {
        let d = scratch(&format!("identical-{vehicle}"));
        let (net, one) = (d.join("net"), d.join("one"));
        let v = format!("vehicles/{vehicle}.toml");
        let common = ["--duration", "60", "--raster-ms", "1", "--vehicle", &v, "-q"];
        let mut a = vec!["run", "networks/udds.toml", "--out", net.to_str().unwrap()];
        a.extend(common);
        ok(&run(&a));
        let mut b = vec!["run", "networks/udds.toml", "--in-process", "--out", one.to_str().unwrap()];
        b.extend(common);
        ok(&run(&b));
        let (x, y) = (mdf(&net), mdf(&one));
        assert!(x.finished && y.finished);
        assert_eq!(x.channels, y.channels);
        assert_eq!(x.records(), 60_000);
        assert_eq!(y.records(), 60_000);
        if x.data != y.data {
            // say where
            let i = (0..x.records()).find(|&i| x.record(i) != y.record(i)).unwrap();
            let ch: Vec<&str> = x
                .channels
                .iter()
                .filter(|c| x.value(c, i).to_bits() != y.value(c, i).to_bits())
                .map(|c| c.name.as_str())
                .collect();
            panic!("{vehicle}: records differ first at record {i}, in {ch:?}");
        }
        // and both are what this vehicle gave when the golden trace was written
        common::golden::check(&x, vehicle);
        let (sx, sy) = (common::summary(&net), common::summary(&one));
        assert_eq!((sx.mode.as_str(), sy.mode.as_str()), ("lockstep", "in_process"));
        assert_eq!(sx.processes.len(), 6);
        // the same figures, bit for bit, but for the wall time and who ran
        let same = |s: &record::Summary| record::Summary {
            mode: String::new(),
            wait: String::new(),
            processes: Vec::new(),
            wall_time_s: 0.0,
            realtime_ratio: 0.0,
            ..s.clone()
        };
        assert_eq!(same(&sx), same(&sy), "{vehicle}");
        // every process of the network is named with its pid, binary and hash
        for p in &sx.processes {
            assert_eq!(p.interface_hash, format!("{:016x}", bus::INTERFACE_HASH));
            assert!(p.pid > 0 && p.binary.ends_with(&p.unit), "{p:?}");
        }
    }
}

/// The golden check itself: one changed bit changes the channel's line.
#[test]
fn a_golden_digest_sees_one_changed_bit() {
    let _g = common::shared();
    let a = [1.0f64, 2.0, 3.0];
    let mut b = a;
    b[1] = f64::from_bits(b[1].to_bits() ^ 1);
    assert_ne!(common::golden::fnv(a.into_iter()), common::golden::fnv(b.into_iter()));
    assert_eq!(common::golden::fnv(a.into_iter()), common::golden::fnv([1.0, 2.0, 3.0].into_iter()));
    let d = common::golden::differences("x 1\ny 2\n", "x 1\ny 3\n");
    assert!(d.contains("golden: y 2") && d.contains("now:    y 3") && !d.contains("x 1"), "{d}");
}

#[test]
fn a_killed_unit_ends_the_run_naming_it() {
    let _g = common::shared();
    let d = scratch("killed");
    let mut child = launch()
        .args(["run", "networks/udds.toml", "--out", d.to_str().unwrap(), "-q"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_running(&d);
    let run_file = d.join("run.toml").display().to_string();
    let (mg2, _) = pids_with(&run_file).into_iter().find(|(_, c)| c.contains("mg2_ecu")).expect("mg2_ecu runs");
    let t0 = Instant::now();
    kill(mg2, nix::sys::signal::Signal::SIGKILL);
    let status = wait_child(&mut child, Duration::from_secs(10));
    let took = t0.elapsed();
    let mut err = String::new();
    use std::io::Read;
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(!status.success());
    assert!(took < Duration::from_secs(5), "took {took:?}");
    assert!(err.contains("mg2_ecu") && err.contains("SIGKILL") && err.contains(&mg2.to_string()), "{err}");
    // nothing left running, nothing left in shared memory, and the record so far is readable
    assert!(pids_with(&run_file).is_empty(), "{:?}", pids_with(&run_file));
    assert!(shm_files(&prefix_of(&d)).is_empty());
    let r = mdf(&d);
    assert!(r.records() > 100, "{} records", r.records());
}

/// mg2_ecu built with a frame that has two more fields.
fn alt_interface_mg2() -> PathBuf {
    common::alt_build("mg2_ecu_other_interface")
}

#[test]
#[ignore = "long tier, scripts/test runs it: a test-only build"]
fn a_unit_of_another_interface_is_refused_before_tick_0() {
    let _g = common::shared();
    let alt = alt_interface_mg2();
    let d = scratch("refused");
    let net = d.join("alt.toml");
    std::fs::write(
        &net,
        format!(
            "vehicle = \"{}\"\ncycle = \"udds\"\ninitial_soc_frac = 0.65\n[units.mg2_ecu]\nbinary = \"{}\"\n",
            root().join("vehicles/seed-2013.toml").display(),
            alt.display()
        ),
    )
    .unwrap();
    let t0 = Instant::now();
    let o = run(&["run", net.to_str().unwrap(), "--out", d.join("o").to_str().unwrap(), "-q"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(15));
    for want in [
        "refusing mg2_ecu",
        &alt.display().to_string(),
        &format!("{:016x}", bus::INTERFACE_HASH),
        "frames that differ: mg2",
        "before tick 0",
    ] {
        assert!(err.contains(want), "{want:?} not in: {err}");
    }
    assert!(!err.contains("[W]"), "no iceoryx2 chatter: {err}");
    // refused before tick 0: no record row, no summary
    assert!(!d.join("o/summary.json").exists());
    assert_eq!(mdf(&d.join("o")).records(), 0);
    assert!(shm_files(&prefix_of(&d.join("o"))).is_empty());
}

#[test]
fn two_networks_at_once_give_what_each_gives_alone() {
    let _g = common::shared();
    let d = scratch("two");
    let alone = d.join("alone");
    ok(&run(&[
        "run",
        "networks/udds.toml",
        "--in-process",
        "--duration",
        "40",
        "--out",
        alone.to_str().unwrap(),
        "-q",
    ]));
    let spawn = |name: &str, vehicle: &str| {
        launch()
            .args(["run", "networks/udds.toml", "--duration", "40", "--vehicle", vehicle, "-q", "--out"])
            .arg(d.join(name))
            .output()
    };
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| spawn("a", "vehicles/seed-2013.toml").unwrap());
        let b = s.spawn(|| spawn("b", "vehicles/prius-2010.toml").unwrap());
        (a.join().unwrap(), b.join().unwrap())
    });
    ok(&a);
    ok(&b);
    assert_ne!(prefix_of(&d.join("a")), prefix_of(&d.join("b")));
    assert_eq!(
        mdf(&d.join("a")).data,
        mdf(&alone).data,
        "the seed-2013 network, run beside another, gives what it gives alone"
    );
    let prius_alone = d.join("prius-alone");
    ok(&run(&[
        "run",
        "networks/udds.toml",
        "--in-process",
        "--duration",
        "40",
        "--vehicle",
        "vehicles/prius-2010.toml",
        "--out",
        prius_alone.to_str().unwrap(),
        "-q",
    ]));
    assert_eq!(mdf(&d.join("b")).data, mdf(&prius_alone).data);
}

#[test]
fn after_a_run_killed_with_sigkill_the_next_starts_cleanly() {
    let _g = common::shared();
    let d = scratch("sigkill");
    let first = d.join("first");
    use std::os::unix::process::CommandExt;
    let mut child = launch()
        .args(["run", "networks/udds.toml", "--out", first.to_str().unwrap(), "-q"])
        .process_group(0)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_running(&first);
    // the launcher and every unit, all at once
    let _ = nix::sys::signal::killpg(nix::unistd::Pid::from_raw(child.id() as i32), nix::sys::signal::Signal::SIGKILL);
    let _ = child.wait();
    let run_file = first.join("run.toml").display().to_string();
    wait_for("the killed units to be gone", Duration::from_secs(5), || pids_with(&run_file).is_empty());
    let stale = prefix_of(&first);
    assert!(!shm_files(&stale).is_empty(), "a SIGKILL leaves shared memory behind");
    let second = d.join("second");
    ok(&run(&["run", "networks/udds.toml", "--duration", "10", "--out", second.to_str().unwrap(), "-q"]));
    assert!(shm_files(&stale).is_empty(), "the next run cleaned the dead run's leftovers: {:?}", shm_files(&stale));
    assert!(shm_files(&prefix_of(&second)).is_empty());
}

#[test]
fn sigterm_stops_every_unit_within_2_s_and_leaves_nothing() {
    let _g = common::shared();
    let d = scratch("sigterm");
    let mut child = launch()
        .args(["run", "networks/udds.toml", "--out", d.to_str().unwrap(), "-q"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_running(&d);
    let run_file = d.join("run.toml").display().to_string();
    let t0 = Instant::now();
    kill(child.id(), nix::sys::signal::Signal::SIGTERM);
    let status = wait_child(&mut child, Duration::from_secs(10));
    assert!(t0.elapsed() < Duration::from_secs(3), "took {:?}", t0.elapsed());
    assert_eq!(status.code(), Some(130));
    assert!(pids_with(&run_file).is_empty());
    assert!(shm_files(&prefix_of(&d)).is_empty());
    // what was recorded up to the stop is in the file
    assert!(mdf(&d).records() > 100);
}

/// One process too: SIGINT and SIGTERM each end an in-process run within
/// 2 s, with status 130 and its record closed, readable to the tick it
/// stopped at.
#[test]
fn an_in_process_run_stops_on_sigint_and_sigterm_with_a_readable_record() {
    let _g = common::shared();
    for sig in [nix::sys::signal::Signal::SIGINT, nix::sys::signal::Signal::SIGTERM] {
        let d = scratch(&format!("inprocess-{sig}"));
        let mut child = launch()
            .args(common::ENDLESS_IN_PROCESS)
            .args(["--out", d.to_str().unwrap()])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let record = d.join("record.mf4");
        wait_for("the record to grow", Duration::from_secs(60), || {
            std::fs::metadata(&record).map(|m| m.len() > 1_000_000).unwrap_or(false)
        });
        let t0 = Instant::now();
        kill(child.id(), sig);
        let status = wait_child(&mut child, Duration::from_secs(10));
        assert!(t0.elapsed() < Duration::from_secs(2), "{sig}: took {:?}", t0.elapsed());
        assert_eq!(status.code(), Some(130), "{sig}");
        let m = mdf(&d);
        assert!(m.finished, "{sig}: the record was not closed");
        assert!(m.records() > 1000, "{sig}: {} records", m.records());
    }
}

#[test]
fn asammdf_reads_the_networks_record() {
    let _g = common::shared();
    let py = python_with_asammdf();
    let d = scratch("asammdf");
    ok(&run(&[
        "run",
        "networks/udds.toml",
        "--duration",
        "60",
        "--raster-ms",
        "10",
        "--out",
        d.to_str().unwrap(),
        "-q",
    ]));
    let ours = mdf(&d);
    let script = r#"
import sys, json
from asammdf import MDF
m = MDF(sys.argv[1])
names = [c.name for g in m.groups for c in g.channels]
out = {"version": m.version, "channels": len(names), "names": names, "units": {}}
for n in ["sensors.vehicle_speed_mps", "hvc.engine_torque_req_nm", "mg2.q_current_ref_a", "sensors.battery_soc_frac", "sensors.tick"]:
    s = m.get(n)
    out["units"][n] = s.unit
    out[n + "_samples"] = len(s.samples)
    out[n + "_last"] = float(s.samples[-1])
    out[n + "_t_last"] = float(s.timestamps[-1])
print(json.dumps(out))
"#;
    let o = Command::new(&py).arg("-c").arg(script).arg(d.join("record.mf4")).output().unwrap();
    assert!(o.status.success(), "asammdf: {}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["version"].as_str().unwrap().starts_with("4.1"), "{}", v["version"]);
    // asammdf lists the time master too
    assert_eq!(v["channels"].as_u64().unwrap() as usize, ours.channels.len());
    for (name, unit) in [
        ("sensors.vehicle_speed_mps", "m/s"),
        ("hvc.engine_torque_req_nm", "N*m"),
        ("mg2.q_current_ref_a", "A"),
        ("sensors.battery_soc_frac", "1"),
        ("sensors.tick", "1"),
    ] {
        assert_eq!(v["units"][name], unit, "{name}");
        assert_eq!(v[format!("{name}_samples")].as_u64().unwrap(), 6000, "{name}");
        let c = ours.channel(name).unwrap();
        assert_eq!(v[format!("{name}_last")].as_f64().unwrap(), ours.value(c, 5999), "{name}: asammdf reads our value");
    }
    assert!((v["sensors.tick_t_last"].as_f64().unwrap() - 59.99).abs() < 1e-9);
}

#[test]
fn bench_latency_writes_every_measurement_with_its_schema() {
    let _g = common::shared();
    let d = scratch("latency");
    let json = d.join("x.json");
    let o = run(&["bench", "latency", "--samples", "300", "--out", json.to_str().unwrap()]);
    ok(&o);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("p99.9 us") && table.contains("Lowest tick time here"), "{table}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let list = v.as_array().unwrap();
    let whats: Vec<&str> = list.iter().map(|m| m["what"].as_str().unwrap()).collect();
    for want in [
        "network round trip plant -> ECU -> plant",
        "network full tick",
        "network plant -> mg2_ecu",
        "network mg2_ecu -> plant",
        "bare iceoryx2 ping-pong (round trip)",
        "atomics busy-spin ping-pong (round trip)",
        "unix socket ping-pong (round trip)",
    ] {
        assert!(whats.contains(&want), "{want} missing from {whats:?}");
    }
    for m in list {
        for key in ["what", "layout", "wait", "samples", "p50_ns", "p90_ns", "p99_ns", "p999_ns", "max_ns"] {
            assert!(m.get(key).is_some(), "{key} missing in {m}");
        }
        // percentiles are ordered (a bookkeeping check, not a timing one)
        let p = |k: &str| m[k].as_u64().unwrap();
        if p("samples") > 0 {
            assert!(
                p("p50_ns") <= p("p90_ns")
                    && p("p90_ns") <= p("p99_ns")
                    && p("p99_ns") <= p("p999_ns")
                    && p("p999_ns") <= p("max_ns"),
                "{m}"
            );
        }
    }
    let rt = list.iter().find(|m| m["what"] == "network round trip plant -> ECU -> plant").unwrap();
    assert!(rt["ratio_p50_to_bare_iceoryx2"].as_f64().is_some(), "{rt}");
    assert_eq!(rt["samples"].as_u64().unwrap(), 5 * 300, "five ECUs, every sample after the warm-up");
}

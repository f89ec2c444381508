//! What a rig meets in daily use, tried with real processes: impossible
//! inputs, a stop by signal in every mode, a second user on the machine.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use record::mdf::MdfReader;

use crate::common;

use common::{kill, leftovers, pids_with, prefix_of, root, scratch, text, wait_child, wait_for};

fn run(args: &[&str]) -> Output {
    common::launch(args)
}

fn launch() -> Command {
    let mut c = common::launch_cmd();
    c.current_dir(root());
    c
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Whether this test can run here (root: CI is); says so when not.
fn as_root(what: &str) -> bool {
    let root = nix::unistd::geteuid().is_root();
    if !root {
        eprintln!("skipped: {what} needs root (CI runs as root)");
    }
    root
}

/// A cycle with an impossible point, or a vehicle with an impossible value:
/// status 2 before tick 0 (no record), the message naming the file and the
/// line or key.
#[test]
fn impossible_cycles_and_vehicles_are_refused_before_tick_0() {
    let _g = common::shared();
    let d = scratch("hard", "bounds");
    let cases = [
        ("time_s,speed_mph\n0,0\n10,20\n20,1e30\n", ":4:", "above 200 km/h"),
        ("time_s,speed_kmh\n0,0\n1,100\n", ":3:", "beyond what a car can do"),
        ("time_s,speed_mph\n0,0\n10,-5\n", ":3:", "negative"),
    ];
    for (i, (csv, place, what)) in cases.iter().enumerate() {
        let cycle = d.join(format!("bad{i}.csv"));
        std::fs::write(&cycle, csv).unwrap();
        let out = d.join(format!("run{i}"));
        let o = run(&["run", "networks/udds.toml", "--cycle", s(&cycle), "--out", s(&out), "-q"]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{t}");
        assert!(t.contains(s(&cycle)) && t.contains(place) && t.contains(what), "{t}");
        assert!(!out.join("record.mf4").exists(), "a record was started: {t}");
    }
    let vehicle = d.join("heavy.toml");
    let text_v = std::fs::read_to_string(root().join("vehicles/prius-2010.toml")).unwrap();
    std::fs::write(&vehicle, text_v.replace("mass_kg = 1531.0", "mass_kg = 1e30")).unwrap();
    let o = run(&["run", "networks/udds.toml", "--vehicle", s(&vehicle), "--in-process", "-q"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("heavy.toml") && t.contains("body.mass_kg") && t.contains("out of range"), "{t}");
}

/// How each mode is started, and when it is far enough in to be stopped.
struct Mode {
    name: &'static str,
    args: Vec<String>,
    /// Where its record is, if it keeps one.
    record: Option<PathBuf>,
    /// How many processes name its directory once it is going.
    procs: usize,
}

fn modes(d: &Path, replay_of: &Path) -> Vec<Mode> {
    let out = |m: &str| d.join(m);
    let strs = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let ecms = common::unit_binary("hvc_ecu_ecms");
    let sweep = d.join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "network = \"{}\"\nin_process = false\n\n[axes]\ninitial_soc_frac = [0.55, 0.6, 0.65]\n",
            root().join("networks/udds.toml").display()
        ),
    )
    .unwrap();
    vec![
        Mode {
            name: "lockstep",
            args: strs(&["run", "networks/udds.toml", "-q", "--out", s(&out("lockstep"))]),
            record: Some(out("lockstep").join("record.mf4")),
            procs: 7,
        },
        Mode {
            name: "realtime",
            args: strs(&["run", "networks/udds-realtime.toml", "-q", "--out", s(&out("realtime"))]),
            record: Some(out("realtime").join("record.mf4")),
            procs: 7,
        },
        Mode {
            name: "in-process",
            args: strs(&common::ENDLESS_IN_PROCESS)
                .into_iter()
                .chain(["--out".into(), s(&out("in-process")).into()])
                .collect(),
            record: Some(out("in-process").join("record.mf4")),
            procs: 1,
        },
        Mode {
            name: "replay",
            args: strs(&["replay", "--unit", "hvc_ecu", s(replay_of), "-q", "--out", s(&out("replay"))]),
            record: None,
            procs: 2,
        },
        Mode {
            name: "compare",
            args: strs(&["compare", "networks/udds.toml", "-q", "--out", s(&out("compare"))])
                .into_iter()
                .chain(["--swap".into(), format!("hvc_ecu={}", ecms.display())])
                .collect(),
            record: None,
            procs: 7,
        },
        Mode {
            name: "sweep",
            args: strs(&["sweep", s(&sweep), "--jobs", "2", "--quiet", "--out", s(&out("sweep"))]),
            record: None,
            procs: 3,
        },
    ]
}

/// Every mode, each signal: the launcher ends within 2 s with status 130,
/// its record (where it keeps one) closed and readable, no process of the
/// run and nothing of it in shared memory left.
#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn every_mode_stops_on_sigint_and_sigterm_within_2_s() {
    let _g = common::alone();
    let d = scratch("hard", "signals");
    // a record of every tick for the replay, long enough to still be replaying when stopped
    let source = d.join("source");
    let o = run(&[
        "run",
        "networks/udds.toml",
        "--in-process",
        "--duration",
        "300",
        "--raster-ms",
        "1",
        "-q",
        "--out",
        s(&source),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let mut took = Vec::new();
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        let sd = d.join(sig.as_str());
        std::fs::create_dir_all(&sd).unwrap();
        for m in modes(&sd, &source.join("record.mf4")) {
            let mut child =
                common::Guard(launch().args(&m.args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap());
            let dir = sd.join(m.name);
            let needle = dir.display().to_string();
            // far enough in: its units (or rows) running, some work done
            wait_for(&format!("{} to start", m.name), Duration::from_secs(60), || {
                if let Some(st) = child.try_wait().unwrap() {
                    let err = std::io::read_to_string(child.stderr.take().unwrap()).unwrap();
                    panic!("{} ended ({st}) before it was going: {err}", m.name);
                }
                pids_with(&needle).len() >= m.procs
            });
            std::thread::sleep(Duration::from_millis(500));
            assert!(child.try_wait().unwrap().is_none(), "{}: ended before the signal", m.name);
            let t0 = Instant::now();
            kill(child.id(), sig);
            let status = wait_child(&mut child, Duration::from_secs(10));
            let elapsed = t0.elapsed();
            let stderr = std::io::read_to_string(child.stderr.take().unwrap()).unwrap();
            took.push(format!("{} {sig}: {:.0} ms", m.name, elapsed.as_secs_f64() * 1e3));
            assert_eq!(status.code(), Some(130), "{} {sig}: {stderr}", m.name);
            assert!(elapsed < Duration::from_secs(2), "{} {sig}: took {elapsed:?}", m.name);
            wait_for("every process of the run to be gone", Duration::from_secs(3), || pids_with(&needle).is_empty());
            if let Some(r) = &m.record {
                let f = MdfReader::read(r).unwrap_or_else(|e| panic!("{} {sig}: {e}", m.name));
                assert!(f.records() > 10, "{} {sig}: {} records", m.name, f.records());
            }
            for run_file in find_named(&dir, "run.toml") {
                let prefix = prefix_of(run_file.parent().unwrap());
                assert!(leftovers(&prefix).is_empty(), "{} {sig}: {:?}", m.name, leftovers(&prefix));
            }
        }
    }
    eprintln!("stopped by signal: {}", took.join(", "));
}

/// Every file called `name` under `dir`.
fn find_named(dir: &Path, name: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().filter_map(|e| e.ok()) {
        let p = e.path();
        if p.is_dir() {
            out.extend(find_named(&p, name));
        } else if e.file_name() == name {
            out.push(p);
        }
    }
    out
}

const OTHER_UID: u32 = 65534;

/// A second user's network at the same time as this one's: each has its
/// own iceoryx2 root (0700) and run file (0600), neither can open the
/// other's shared memory or root, each gives the record it gives alone; a
/// root directory planted for the other user is refused, not followed.
#[test]
#[ignore = "long tier, scripts/test runs it: a second user's networks"]
fn another_users_network_runs_beside_this_ones_and_neither_sees_the_other() {
    let _g = common::shared();
    if !as_root("running a network as another uid") {
        return;
    }
    let d = scratch("hard", "users");
    let theirs = d.join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::os::unix::fs::chown(&theirs, Some(OTHER_UID), Some(OTHER_UID)).unwrap();
    // each user's own default root (not a test's root of its own: that is what is tested)
    let as_other = |args: &[&str]| {
        let mut c = launch();
        c.args(args).uid(OTHER_UID).gid(OTHER_UID).env_remove("XDG_RUNTIME_DIR").env("HOME", s(&theirs));
        c.env_remove(rig::iox_root::ROOT_ENV);
        c
    };
    let their_root = PathBuf::from(format!("/tmp/hev-{OTHER_UID}"));
    let network = ["run", "networks/udds.toml", "--duration", "30", "-q", "--out"];
    // planted: a root at their path that is not theirs
    if !their_root.exists() {
        std::fs::create_dir(&their_root).unwrap();
        std::fs::set_permissions(&their_root, std::fs::Permissions::from_mode(0o700)).unwrap();
        let o = as_other(&[&network[..], &[s(&theirs.join("planted"))]].concat()).output().unwrap();
        std::fs::remove_dir(&their_root).unwrap();
        let t = text(&o);
        assert_eq!(o.status.code(), Some(1), "{t}");
        assert!(t.contains(&format!("{} belongs to uid 0, not to you (uid {OTHER_UID})", their_root.display())), "{t}");
        assert!(!theirs.join("planted/record.mf4").exists());
    }
    let mine = d.join("mine");
    let quiet = |mut c: Command| c.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let mut a = common::Guard(quiet({
        let mut c = launch();
        c.args(network).arg(&mine).env_remove(rig::iox_root::ROOT_ENV);
        c
    }));
    let mut b = common::Guard(quiet({
        let mut c = as_other(&network);
        c.arg(theirs.join("run"));
        c
    }));
    let their_dir = theirs.join("run");
    for dir in [&mine, &their_dir] {
        let needle = dir.join("run.toml").display().to_string();
        wait_for("both networks running", Duration::from_secs(30), || pids_with(&needle).len() >= 6);
    }
    let (my_prefix, their_prefix) = (prefix_of(&mine), prefix_of(&their_dir));
    let leftovers = |prefix: &str| common::leftovers_in(prefix, &rig::iox_root::path());
    let my_shm = leftovers(&my_prefix);
    assert!(!my_shm.is_empty());
    for (dir, prefix, uid) in [(&mine, &my_prefix, 0), (&their_dir, &their_prefix, OTHER_UID)] {
        let run_file = std::fs::metadata(dir.join("run.toml")).unwrap();
        assert_eq!((run_file.uid(), run_file.mode() & 0o777), (uid, 0o600), "{}", dir.display());
        for f in std::fs::read_dir("/dev/shm").unwrap().filter_map(|e| e.ok()) {
            if f.file_name().to_string_lossy().starts_with(prefix.as_str()) {
                let m = f.metadata().unwrap();
                assert_eq!(m.uid(), uid, "{}", f.path().display());
                assert_eq!(m.mode() & 0o077, 0, "{} is open to others: {:o}", f.path().display(), m.mode());
            }
        }
    }
    for (r, uid) in [(rig::iox_root::path(), 0), (their_root.clone(), OTHER_UID)] {
        let m = std::fs::symlink_metadata(&r).unwrap();
        assert_eq!((m.uid(), m.mode() & 0o777), (uid, 0o700), "{}", r.display());
    }
    // the other user can open none of this one's files
    let probe = format!("ls {} && cat {}", rig::iox_root::path().display(), my_shm[0].display());
    let o = Command::new("sh").args(["-c", &probe]).uid(OTHER_UID).gid(OTHER_UID).output().unwrap();
    assert!(!o.status.success(), "the other user reads this one's run: {}", text(&o));
    assert!(text(&o).contains("Permission denied"), "{}", text(&o));
    for (c, dir) in [(&mut *a, &mine), (&mut *b, &their_dir)] {
        let st = wait_child(c, Duration::from_secs(120));
        let err = std::io::read_to_string(c.stderr.take().unwrap()).unwrap();
        assert!(st.success(), "{}: {err}", dir.display());
    }
    let (ra, rb) =
        (MdfReader::read(&mine.join("record.mf4")).unwrap(), MdfReader::read(&their_dir.join("record.mf4")).unwrap());
    assert_eq!(ra.records(), 3000);
    assert!(ra.data == rb.data, "the two users' records differ");
    assert!(leftovers(&my_prefix).is_empty() && leftovers(&their_prefix).is_empty());
    // their root: gone with their last run, or holding nothing of that run
    assert!(std::fs::read_dir(&their_root).map_or(true, |mut d| d.all(|e| {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        !n.starts_with(&their_prefix)
    })));
    let _ = std::fs::remove_dir_all(&their_root);
}

/// Where the blocks of a record are: `##XX` ids, from the start.
fn block_at(b: &[u8], id: &[u8; 4]) -> usize {
    b.windows(4).position(|w| w == id).unwrap_or_else(|| panic!("no {} block", String::from_utf8_lossy(id)))
}

/// Corrupt records given to `replay` and `report`: empty, truncated at
/// several offsets, a block's id or link flipped, another interface's.
/// Each is refused with a message naming the file and what is wrong
/// (status 2 for replay; non-zero for report, with no page left that could
/// pass for the run's); an unfinished record (a killed run's) is reported,
/// saying it is unfinished.
#[test]
fn corrupt_records_are_refused_by_replay_and_report_naming_file_and_fault() {
    let _g = common::shared();
    let d = scratch("hard", "corrupt");
    let good = d.join("good");
    let o = launch()
        .args(["run", "networks/udds.toml", "--in-process", "--duration", "20", "--raster-ms", "1", "-q", "--out"])
        .arg(&good)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let bytes = std::fs::read(good.join("record.mf4")).unwrap();
    let n = bytes.len();
    let mut cases: Vec<(String, Vec<u8>, &str)> = vec![("empty".into(), Vec::new(), "not an MDF 4 file")];
    for at in [7, 63, 100, 700, 5000, n / 3, n / 2, n - 100, n - 1] {
        cases.push((format!("truncated at {at}"), bytes[..at].to_vec(), ""));
    }
    for id in [b"##HD", b"##DG", b"##CG", b"##CN", b"##DT"] {
        let at = block_at(&bytes, id);
        let mut flipped = bytes.clone();
        flipped[at + 2] ^= 0x04;
        cases.push((format!("{} id flipped", String::from_utf8_lossy(id)), flipped, "block"));
        if id != b"##DT" {
            // (a DT block has no links: its 25th byte on is data)
            let mut link = bytes.clone();
            link[at + 24 + 7] ^= 0x80;
            cases.push((format!("{} link flipped", String::from_utf8_lossy(id)), link, "byte"));
        }
    }
    let hash = format!("interface_hash = &quot;{:016x}", bus::INTERFACE_HASH);
    let at = bytes.windows(hash.len()).position(|w| w == hash.as_bytes()).expect("the run context's hash");
    let mut other = bytes.clone();
    other[at + hash.len() - 4..at + hash.len()].copy_from_slice(b"beef");
    cases.push(("another interface".into(), other, "written by a build of interface"));
    for (i, (what, b, why)) in cases.iter().enumerate() {
        let dir = d.join(format!("case{i}"));
        std::fs::create_dir_all(&dir).unwrap();
        let rec = dir.join("record.mf4");
        std::fs::write(&rec, b).unwrap();
        std::fs::copy(good.join("summary.json"), dir.join("summary.json")).unwrap();
        let o = run(&["replay", "--unit", "hvc_ecu", s(&rec), "-q"]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "replay, {what}: {t}");
        assert!(t.contains(s(&rec)) && t.contains(why), "replay, {what}: {t}");
        let o = run(&["report", s(&dir)]);
        let t = text(&o);
        assert!(matches!(o.status.code(), Some(1 | 2)), "report, {what}: {t}");
        assert!(t.contains(s(&rec)) && t.contains(why), "report, {what}: {t}");
        assert!(!dir.join("report.html").exists(), "report, {what}: a page was written");
        eprintln!("{what}: {}", t.trim());
    }
    // a killed run's record: reported, as unfinished
    let dir = d.join("unfinished");
    std::fs::create_dir_all(&dir).unwrap();
    let mut cut = bytes[..n * 2 / 3].to_vec();
    cut[..8].copy_from_slice(b"UnFinMF ");
    std::fs::write(dir.join("record.mf4"), &cut).unwrap();
    std::fs::copy(good.join("summary.json"), dir.join("summary.json")).unwrap();
    std::fs::write(dir.join("report.html"), "an older page").unwrap();
    let o = run(&["report", s(&dir)]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("is unfinished"), "{t}");
    assert!(std::fs::read_to_string(dir.join("report.html")).unwrap().contains("Unfinished record"));
}

/// A full disk while recording (a 3 MB tmpfs in a mount namespace of its
/// own): the run ends with status 1 and a message naming the record, the
/// tick and how much it holds; asammdf reads exactly that much; every unit
/// is stopped and nothing is left in shared memory. Both ways to run.
#[test]
fn a_full_disk_ends_the_run_naming_file_and_tick_and_keeps_what_was_written() {
    let _g = common::shared();
    if !as_root("a tmpfs in a mount namespace") {
        return;
    }
    let d = scratch("hard", "full-disk");
    let py = common::python_with_asammdf();
    for (mode, extra) in [("network", ""), ("in-process", "--in-process")] {
        let small = d.join(format!("small-{mode}"));
        std::fs::create_dir_all(&small).unwrap();
        let kept = d.join(format!("{mode}.mf4"));
        let script = format!(
            "mount -t tmpfs -o size=3m tmpfs {small} && {launch} run networks/udds.toml {extra} -q --out {small}/run; \
             st=$?; cp {small}/run/record.mf4 {kept}; grep iceoryx_prefix {small}/run/run.toml; exit $st",
            small = small.display(),
            launch = env!("CARGO_BIN_EXE_launch"),
            kept = kept.display(),
        );
        let o = Command::new("unshare")
            .args(["--mount", "--propagation", "private", "sh", "-c", &script])
            .current_dir(root())
            .output()
            .unwrap();
        let t = text(&o);
        assert_eq!(o.status.code(), Some(1), "{mode}: {t}");
        let record = format!("{}/run/record.mf4", small.display());
        assert!(t.contains(&record) && t.contains("No space left on device"), "{mode}: {t}");
        let rows: usize = t
            .split("holds its first ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("{mode}: no row count in {t}"));
        assert!(t.contains(&format!("to tick {}", (rows - 1) * 10)), "{mode}: {t}");
        let read = Command::new(&py)
            .args(["-c", "import sys, asammdf; print(len(asammdf.MDF(sys.argv[1]).get('time_s').samples))"])
            .arg(&kept)
            .output()
            .unwrap();
        assert_eq!(String::from_utf8_lossy(&read.stdout).trim(), rows.to_string(), "{mode}: {}", text(&read));
        assert_eq!(MdfReader::read(&kept).unwrap().records(), rows);
        if mode == "network" {
            let prefix = t.split("iceoryx_prefix = \"").nth(1).and_then(|r| r.split('"').next()).unwrap();
            assert!(leftovers(prefix).is_empty(), "{:?}", leftovers(prefix));
            assert!(pids_with(&format!("{}/run/run.toml", small.display())).is_empty());
        }
    }
}

/// Four networks started together on two cores, then 50 short runs back
/// to back with the launcher SIGKILLed at pseudo-random points (some run
/// to the end): every record, finished or cut short, is the solo run's
/// (bit for bit, or its first rows), and after the last run nothing of any
/// of them is left: no process, no file in shared memory or the root.
#[test]
#[ignore = "long tier, scripts/test runs it: the killed runs, on the machine alone"]
fn many_runs_at_once_and_killed_ones_leave_only_what_a_solo_run_gives() {
    let _g = common::alone();
    let d = scratch("hard", "many");
    // at HEV_TEST_SCALE=1: four runs of 60 s at once, then 50 short runs; fewer and shorter at the default
    let (seconds, runs) = (common::scaled(60, 10).to_string(), common::scaled(50, 6) as usize);
    let solo = d.join("solo");
    let o = run(&["run", "networks/udds.toml", "--duration", &seconds, "-q", "--out", s(&solo)]);
    assert!(o.status.success(), "{}", text(&o));
    let reference = MdfReader::read(&solo.join("record.mf4")).unwrap().data;
    let four: Vec<_> = (0..4)
        .map(|i| {
            let out = d.join(format!("four-{i}"));
            let c = launch()
                .args(["run", "networks/udds.toml", "--duration", &seconds, "-q", "--out"])
                .arg(&out)
                .stdout(Stdio::null())
                .spawn();
            (out, common::Guard(c.unwrap()))
        })
        .collect();
    let mut prefixes = vec![prefix_of(&solo)];
    for (out, mut c) in four {
        let st = wait_child(&mut c, Duration::from_secs(300));
        assert!(st.success(), "{}", out.display());
        assert!(MdfReader::read(&out.join("record.mf4")).unwrap().data == reference, "{}", out.display());
        prefixes.push(prefix_of(&out));
    }
    // `runs` in a row, each 2 s simulated; the launcher killed after 0 to 2 times a solo run's
    // wall time (the slowest of three: one quick solo run would leave too few to finish)
    let short = d.join("short-solo");
    let mut t_solo = Duration::ZERO;
    for _ in 0..3 {
        let t0 = Instant::now();
        let o = run(&["run", "networks/udds.toml", "--duration", "2", "-q", "--out", s(&short), "--force"]);
        t_solo = t_solo.max(t0.elapsed());
        assert!(o.status.success(), "{}", text(&o));
    }
    let short_ref = MdfReader::read(&short.join("record.mf4")).unwrap().data;
    let mut lcg: u64 = 0x5eed;
    let (mut killed, mut finished) = (0, 0);
    let needle = d.display().to_string();
    for i in 0..runs {
        lcg = lcg.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let kill_after = t_solo.mul_f64(2.0 * ((lcg >> 33) % 1000) as f64 / 1000.0);
        let out = d.join(format!("run-{i}"));
        if i == runs - 1 {
            // a killed launcher's units end on its death (SIGTERM) a moment
            // later; what their run leaves, a launcher's start clears once
            // they are gone (one still ending may touch its run's files after)
            wait_for("the killed runs' units to end", Duration::from_secs(10), || pids_with(&needle).is_empty());
        }
        let mut c = common::Guard(
            launch()
                .args(["run", "networks/udds.toml", "--duration", "2", "-q", "--out"])
                .arg(&out)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
        let t0 = Instant::now();
        let last = i == runs - 1;
        while !last && t0.elapsed() < kill_after && c.try_wait().unwrap().is_none() {
            std::thread::sleep(Duration::from_millis(5));
        }
        if c.try_wait().unwrap().is_none() && !last {
            kill(c.id(), Signal::SIGKILL);
            killed += 1;
        }
        let st = wait_child(&mut c, Duration::from_secs(120));
        finished += st.success() as usize;
        if let Ok(run_file) = transport::run::RunFile::load(&out.join("run.toml")) {
            prefixes.push(run_file.iceoryx_prefix);
        }
        if let Ok(f) = MdfReader::read(&out.join("record.mf4")) {
            let n = f.data.len();
            assert!(n <= short_ref.len() && f.data[..] == short_ref[..n], "run {i}: not the solo run's rows");
            if st.success() {
                assert!(f.data == short_ref, "run {i}: finished, but not the solo run's record");
            }
        }
    }
    eprintln!(
        "{runs} short runs ({:.0} ms each alone): {killed} killed, {finished} finished",
        t_solo.as_secs_f64() * 1e3
    );
    assert!(
        killed >= runs / 5 && finished >= runs / 10,
        "{killed} killed, {finished} finished: the kill points missed"
    );
    wait_for("every process of every run to be gone", Duration::from_secs(10), || pids_with(&needle).is_empty());
    let left: Vec<_> = prefixes.iter().flat_map(|p| leftovers(p)).collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// A minute in real time at `HEV_TEST_SCALE=1` (`scripts/soak --minutes
/// 1`; 20 s at the default scale, recording every tick so that the
/// recorder's 1 MiB buffer is full within 2 s, not 16): no unit's open file
/// descriptors grow, nor its resident memory beyond the script's slack,
/// between the first sample (30 s in; 8 s at 20 s) and 5 s before the end;
/// the run ends well.
/// (The README's 30 min figures come from the same script.)
#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn a_minute_in_real_time_grows_no_units_memory_or_descriptors() {
    let _g = common::alone();
    let d = scratch("hard", "soak");
    let seconds = common::scaled(60, 20);
    let minutes = (seconds as f64 / 60.0).to_string();
    // the full minute as the hardening asked; shorter, every tick recorded
    let (warmup, raster) = if seconds >= 60 { ("30", "10") } else { ("8", "1") };
    let o = Command::new(root().join("scripts/soak"))
        .args(["--minutes", &minutes, "--warmup-s", warmup, "--raster-ms", raster])
        .args(["--launch", env!("CARGO_BIN_EXE_launch"), "--out"])
        .arg(d.join("run"))
        .arg("--json")
        .arg(d.join("soak.json"))
        .current_dir(root())
        .output()
        .unwrap();
    let t = text(&o);
    eprintln!("{t}");
    assert!(o.status.success(), "{t}");
    let j = common::json(&d.join("soak.json"));
    assert_eq!(j["verdict"], "ok");
    assert_eq!(j["units"].as_array().unwrap().len(), 6, "{t}");
}

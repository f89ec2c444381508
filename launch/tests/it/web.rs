//! The control desk in the browser (`launch run ... --web`, `launch web`),
//! tested in a real one: headless Chromium through its WebDriver
//! (selenium, `launch/tests/web/desk.py`) against a live run, its data
//! checked against the record by asammdf; the calibration a dragged slider
//! made, in the record, the summary and calibration.toml, and the run
//! against an untouched one and a rerun of its calibration.toml; a bad
//! layout refused before the run; off loopback, the token and the Origin
//! (`launch/tests/web/tokens.py`, in a network namespace of the test's own).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use record::mdf::MdfReader;

use crate::common;
use common::{Guard, launch, launch_cmd, scratch, text};

fn script(name: &str) -> PathBuf {
    common::root().join("launch/tests/web").join(name)
}

/// The run the browser watches: 90 s of the HWFET (moving from its first
/// seconds), every tick recorded, the driver's frames held 300 us each so
/// that the lockstep lasts long enough for a browser (lockstep: the
/// numbers are those of a run at full speed).
const RUN: [&str; 10] =
    ["run", "networks/udds.toml", "--cycle", "hwfet", "--duration", "90", "--raster-ms", "1", "-q", "--force"];

/// The page's address, from the launcher's stderr (the rest of which a thread keeps).
fn desk_url(child: &mut std::process::Child) -> (String, std::thread::JoinHandle<String>) {
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        assert!(err.read_line(&mut line).unwrap() > 0, "the launcher ended before its desk: {seen}");
        seen.push_str(&line);
        if let Some(at) = line.find("http://") {
            let url = line[at..].trim().to_string();
            let rest = std::thread::spawn(move || {
                let mut s = String::new();
                let _ = std::io::Read::read_to_string(&mut err, &mut s);
                s
            });
            return (url, rest);
        }
    }
}

fn record_rows(dir: &Path) -> record::mdf::MdfFile {
    MdfReader::read(&dir.join("record.mf4")).unwrap()
}

/// The first record row at which `a` and `b` differ.
fn first_difference(a: &record::mdf::MdfFile, b: &record::mdf::MdfFile) -> Option<usize> {
    assert_eq!((a.records(), a.record_size), (b.records(), b.record_size));
    (0..a.records()).find(|&i| a.record(i) != b.record(i))
}

#[test]
fn a_browser_watches_plots_and_calibrates_a_live_run() {
    let _g = common::shared();
    let d = scratch("web", "live");
    let (a_dir, b_dir, c_dir) = (d.join("a"), d.join("b"), d.join("c"));
    let mut cmd = launch_cmd();
    cmd.args(RUN).args(["--fault", "driver.delay_us=300", "--web", "0", "--out", a_dir.to_str().unwrap()]);
    let mut child = Guard(cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap());
    let (url, stderr) = desk_url(&mut child);
    assert!(url.starts_with("http://127.0.0.1:") && !url.contains("token"), "{url}");
    let out = d.join("desk.json");
    let o = Command::new(crate::foreign::venv_bin("python"))
        .arg(script("desk.py"))
        .args([url.as_str(), a_dir.to_str().unwrap(), out.to_str().unwrap()])
        .output()
        .unwrap();
    let status = common::wait_child(&mut child, Duration::from_secs(300));
    let stderr = stderr.join().unwrap();
    assert!(o.status.success(), "desk.py: {}\nlaunch: {stderr}", text(&o));
    assert!(status.success(), "launch: {stderr}");
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(!Path::new(r["profiles"].as_str().unwrap()).exists(), "the browsers' profiles are removed");
    // the default layout, its speed plotter equal to the record column by column
    let kinds: Vec<&str> = r["kinds"].as_array().unwrap().iter().map(|k| k.as_str().unwrap()).collect();
    for k in ["plotter", "display", "slider", "input", "state"] {
        assert!(kinds.contains(&k), "{kinds:?}");
    }
    assert!(r["columns_compared"].as_u64().unwrap() >= 300, "{r}");
    assert_eq!(r["plot_ticks"][2], r["canvas_width"], "a column a pixel: {r}");
    assert_eq!(r["errors"], serde_json::json!([]), "what the desk did not understand");
    assert_eq!(r["displays_checked"].as_array().unwrap().len(), 3, "{r}");
    let moving = r["displays_checked"][0][3].as_f64().unwrap();
    assert!(moving > 1.0, "the speed shown is a moving car's: {r}");
    // the slider: one event, at the tick the summary names, with the value the page shows
    let (before, after) = (r["slider"]["before"].as_f64().unwrap(), r["slider"]["after"].as_f64().unwrap());
    assert_ne!(before, after, "{r}");
    assert_eq!(r["slider_answer"]["ok"], true, "{r}");
    let applied = r["applied"].as_array().unwrap();
    assert_eq!(applied.len(), 1, "{r}");
    assert_eq!(
        (applied[0]["name"].as_str(), applied[0]["value"].as_f64()),
        (Some("mg1_ecu.speed_bandwidth_radps"), Some(after))
    );
    let tick = applied[0]["tick"].as_u64().unwrap();
    let s = common::summary(&a_dir);
    assert_eq!(s.calibration.len(), 1, "{:?}", s.calibration);
    let e = &s.calibration[0];
    assert_eq!((e.tick, e.unit.as_str(), e.param.as_str(), e.value), (tick, "mg1_ecu", "speed_bandwidth_radps", after));
    let cal_file = std::fs::read_to_string(a_dir.join("calibration.toml")).unwrap();
    assert!(cal_file.contains(&format!("tick = {tick}")), "{cal_file}");
    let a = record_rows(&a_dir);
    let events = a.events.as_ref().expect("the record's calibration group");
    assert_eq!((events.name.as_str(), events.records()), ("calibration", 1));
    // an out-of-range entry: refused on the page with its reason, no event; a bad layout refused on the page
    let refusal = r["refusal"].as_str().unwrap();
    assert!(refusal.contains("= 1000") && refusal.contains("allowed above 0 to 300"), "{refusal}");
    assert_eq!(r["applied_after_refusal"].as_array().unwrap().len(), 1);
    let bad = r["layout_error"].as_str().unwrap();
    assert!(bad.contains("vehicle_speed_mps") && bad.contains("there are: driver.preview_s"), "{bad}");
    assert_eq!(r["kinds_after_bad_layout"], r["kinds"]);
    // a second browser saw the same run; closing the first left it going
    assert_eq!(r["second"]["calibrations"], r["applied"]);
    let c = &r["after_close"];
    assert!(c["tick_later"].as_u64() > c["tick_closed"].as_u64() || c["over"] == true, "{c}");
    let web = s.web.expect("the summary's web");
    assert!(web.sessions_count >= 2 && web.frames_sent > 0, "{web:?}");
    assert_eq!((web.calibrations_count, web.refused_count, web.rows_missed), (1, 1, 0), "{web:?}");
    // after the run, `launch web` plots its record, scrollable, from the same page
    let mut web = launch_cmd();
    web.args(["web", a_dir.to_str().unwrap(), "--web", "0"]);
    let mut server = Guard(web.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap());
    let (url, _rest) = desk_url(&mut server);
    let o = Command::new(crate::foreign::venv_bin("python"))
        .arg(script("desk.py"))
        .args(["--recorded", url.as_str(), a_dir.to_str().unwrap()])
        .output()
        .unwrap();
    common::kill(server.id(), nix::sys::signal::Signal::SIGTERM);
    assert!(common::wait_child(&mut server, Duration::from_secs(20)).success());
    assert!(o.status.success(), "desk.py --recorded: {}", text(&o));
    let rec: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().last().unwrap()).unwrap();
    assert_eq!(rec["range"], serde_json::json!([0, a.records() - 1]), "{rec}");
    assert!(rec["columns_compared"].as_u64().unwrap() >= 300, "{rec}");
    assert_eq!(rec["calibrations"], r["applied"], "{rec}");
    // the run differs from an untouched one from the event's tick on, and its calibration.toml reproduces it
    let b = launch(&[&RUN[..], &["--out", b_dir.to_str().unwrap()]].concat());
    assert!(b.status.success(), "{}", text(&b));
    // (MG1's speed loop holds the engine's speed: it tells once the engine runs)
    let at = first_difference(&a, &record_rows(&b_dir)).expect("the calibration changes the run");
    assert!(at as u64 >= tick, "first difference at row {at}, before the event's tick {tick}");
    let cal = a_dir.join("calibration.toml");
    let c = launch(&[&RUN[..], &["--calibration", cal.to_str().unwrap(), "--out", c_dir.to_str().unwrap()]].concat());
    assert!(c.status.success(), "{}", text(&c));
    assert_eq!(first_difference(&a, &record_rows(&c_dir)), None, "the rerun of calibration.toml");
}

#[test]
fn a_layout_naming_what_does_not_exist_is_refused_before_the_run() {
    let _g = common::shared();
    let d = scratch("web", "layout");
    let layout = d.join("bad.toml");
    std::fs::write(
        &layout,
        "columns = 2\n[[instrument]]\nkind = \"plotter\"\nsignals = [\"sensors.speed\"]\n\
         [[instrument]]\nkind = \"input\"\ncharacteristic = \"mg1_ecu.speed_bandwith_radps\"\n",
    )
    .unwrap();
    let run = d.join("run");
    let o = launch(&[
        "run",
        "networks/udds.toml",
        "--web",
        "0",
        "--layout",
        layout.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("`sensors.speed` is not a field of the sensors frame; it has: tick, vehicle_speed_mps"), "{t}");
    assert!(t.contains("there are: driver.preview_s") && t.contains("mg1_ecu.speed_bandwidth_radps"), "{t}");
    assert!(!run.join("run.toml").exists() && !run.join("record.mf4").exists(), "nothing ran");
    let o = launch(&["run", "networks/udds.toml", "--in-process", "--web", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let o = launch(&["web", d.to_str().unwrap(), "--web", "localhost:port"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn off_loopback_every_request_needs_the_token_and_a_websocket_its_own_origin() {
    let _g = common::shared();
    if !nix::unistd::geteuid().is_root() {
        eprintln!("skipped: a network namespace of its own needs root (CI runs as root)");
        return;
    }
    let d = scratch("web", "token");
    let run = d.join("run");
    let o =
        launch(&["run", "networks/udds.toml", "--in-process", "--duration", "5", "-q", "--out", run.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    // every interface of a network namespace that has only its loopback: reached from nowhere else
    let sh = format!(
        "ip link set lo up && {launch} web {run} --web 0.0.0.0:8765 2> {log} & pid=$!; \
         for i in $(seq 200); do grep -q 'token=' {log} && break; sleep 0.05; done; \
         token=$(grep -o 'token=[0-9a-f]*' {log} | head -1 | cut -d= -f2); \
         {py} {script} 127.0.0.1 8765 \"$token\"; st=$?; kill $pid; wait $pid; exit $st",
        launch = env!("CARGO_BIN_EXE_launch"),
        run = run.display(),
        log = d.join("web.log").display(),
        py = crate::foreign::venv_bin("python").display(),
        script = script("tokens.py").display(),
    );
    let o = Command::new("unshare").args(["--net", "sh", "-c", &sh]).current_dir(common::root()).output().unwrap();
    let log = std::fs::read_to_string(d.join("web.log")).unwrap_or_default();
    assert!(o.status.success(), "{}\n{log}", text(&o));
    let got: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().last().unwrap()).unwrap();
    let want = serde_json::json!({
        "page_without": 401, "page_wrong": 401, "page_with": 200, "layout_bearer": 200,
        "ws_without": 401, "ws_foreign_origin": 403, "ws_own_origin": 101,
    });
    assert_eq!(got, want, "{log}");
    assert!(log.contains("every request needs the token"), "{log}");
}

//! What a new user meets in the first hour (issue 17): the scratch the
//! tests leave, a duration past the cycle, the record's size, a run
//! directory written fresh, a cycle named in upper case, a cycle that
//! starts at speed, a short run's summary, a vehicle file in JSON, the
//! docs true of this repo, an interrupted run reported.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::Duration;

use common::{Guard, kill, root, scratch, summary, text, wait_child, wait_for};

/// `launch` in `cwd`.
fn launch_in(cwd: &Path, args: &[&str]) -> Output {
    common::launch_cmd().current_dir(cwd).args(args).output().unwrap()
}

fn udds() -> String {
    root().join("networks/udds.toml").display().to_string()
}

/// Status 2 and one line saying each of `want`.
fn refused(o: &Output, want: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", text(o));
    assert!(!err.contains("panicked"), "{err}");
    for w in want {
        assert!(err.contains(w), "says {w:?}: {err}");
    }
}

#[test]
fn a_scratch_directory_is_gone_when_its_test_ends_failed_or_not() {
    let _g = common::shared();
    let kept = std::env::var("KEEP_SCRATCH").ok();
    let path = {
        let d = scratch("first", "passes");
        std::fs::write(d.join("record.mf4"), b"x").unwrap();
        d.to_path_buf()
    };
    assert!(!path.exists(), "{} left behind by a test that passed", path.display());
    // a test that fails (its thread panics) leaves nothing either, unless asked
    let failed = std::thread::spawn(|| {
        let d = scratch("first", "fails");
        std::fs::write(d.join("record.mf4"), b"x").unwrap();
        let p = d.to_path_buf();
        std::fs::write(
            std::env::temp_dir().join(format!("launch-first-{}-name", std::process::id())),
            p.to_str().unwrap(),
        )
        .unwrap();
        panic!("a failing test");
    });
    assert!(failed.join().is_err());
    let name = std::env::temp_dir().join(format!("launch-first-{}-name", std::process::id()));
    let p = PathBuf::from(std::fs::read_to_string(&name).unwrap());
    std::fs::remove_file(&name).unwrap();
    assert_eq!(p.exists(), kept.as_deref() == Some("1"), "{}", p.display());
    let _ = std::fs::remove_dir_all(&p);
    assert!(common::keeps_scratch(true, Some("1")));
    assert!(!common::keeps_scratch(true, None) && !common::keeps_scratch(false, Some("1")));
}

#[test]
fn a_duration_past_the_cycles_end_is_refused_unless_its_last_speed_is_held() {
    let _g = common::shared();
    let d = scratch("first", "hold");
    let o = launch_in(&d, &["run", &udds(), "--in-process", "--duration", "1500", "-q"]);
    refused(&o, &["duration 1500 s is past the end of the cycle udds (1369.0 s)", "--hold-end"]);
    assert!(!d.join("out").exists(), "nothing written for a refused run");
    // a 10 s cycle held at its last speed (10 mph) for 2 s more
    std::fs::write(d.join("short.csv"), "time_s,speed_mph\n0,0\n5,10\n10,10\n").unwrap();
    let cycle = d.join("short.csv").display().to_string();
    let args = ["run", &udds(), "--in-process", "--cycle", &cycle, "--duration", "12", "-q", "--out", "held"];
    refused(&launch_in(&d, &args), &["past the end of the cycle short (10.0 s)", "(10.0 mph)"]);
    let o = launch_in(&d, &[&args[..], &["--hold-end"]].concat());
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("12.0 s, ") && text(&o).contains("(the cycle ends at 10.0 s; its last speed held after it)")
    );
    let s = summary(&d.join("held"));
    assert_eq!((s.ticks, s.cycle_held_from_s), (12_000, Some(10.0)));
    // 5 s ramping to 10 mph, 5 s at it, 2 s held: 42.5 m
    assert!(s.distance_km > 0.040 && s.distance_km < 0.045, "{} km", s.distance_km);
}

#[test]
fn a_record_over_the_limit_is_refused_before_anything_starts_and_the_estimate_is_true() {
    let _g = common::shared();
    let d = scratch("first", "size");
    let o = launch_in(&d, &["run", &udds(), "--duration", "1e6", "--hold-end", "-q", "--out", "big"]);
    refused(&o, &["the record would take about 64.0 GB", "above the limit of 2 GB", "--max-record-gb 65"]);
    assert!(!d.join("big").exists());
    let small = ["run", &udds(), "--in-process", "--duration", "100", "--raster-ms", "1", "-q", "--out", "r"];
    refused(&launch_in(&d, &[&small[..], &["--max-record-gb", "0.05"]].concat()), &["about 0.1 GB", "0.05 GB"]);
    let o = launch_in(&d, &[&small[..], &["--max-record-gb", "0.07"]].concat());
    assert!(o.status.success(), "{}", text(&o));
    let written = std::fs::metadata(d.join("r/record.mf4")).unwrap().len() as f64;
    let estimate = rig::spec::record_size_bytes(100_000, 1, false);
    assert!((written / estimate - 1.0).abs() < 0.01, "written {written} B, estimated {estimate} B");
}

#[test]
fn a_run_directory_is_never_a_mix_of_two_runs() {
    let _g = common::shared();
    let d = scratch("first", "fresh");
    let run = |extra: &[&str]| launch_in(&d, &[&["run", &udds(), "--in-process", "-q"][..], extra].concat());
    let o = run(&["--duration", "2", "--report"]);
    assert!(o.status.success(), "{}", text(&o));
    let out = d.join("out/udds-seed-2013");
    assert!(out.join("report.html").exists());
    // the default directory: the earlier run moved aside, whole
    let o = run(&["--duration", "3"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("out/udds-seed-2013 held an earlier run: moved to out/udds-seed-2013.previous"));
    assert!(!out.join("report.html").exists() && !out.join("figures").exists());
    assert_eq!(summary(&out).ticks, 3000);
    let previous = d.join("out/udds-seed-2013.previous");
    assert!(previous.join("report.html").exists() && previous.join("figures").exists());
    assert_eq!(summary(&previous).ticks, 2000);
    // a directory given: refused unless --force, which replaces the run
    assert!(run(&["--duration", "2", "--report", "--out", "mine"]).status.success());
    refused(&run(&["--duration", "3", "--out", "mine"]), &["mine is not empty", "--force"]);
    assert_eq!(summary(&d.join("mine")).ticks, 2000);
    let o = run(&["--duration", "3", "--out", "mine", "--force"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(summary(&d.join("mine")).ticks, 3000);
    assert!(!d.join("mine/report.html").exists() && !d.join("mine/figures").exists());
    // --force removes only what runs write
    std::fs::write(d.join("mine/notes.txt"), "mine").unwrap();
    refused(&run(&["--duration", "3", "--out", "mine", "--force"]), &["also holds notes.txt", "another --out"]);
    assert!(d.join("mine/notes.txt").exists() && d.join("mine/record.mf4").exists());
}

#[test]
fn a_built_in_cycle_named_in_upper_case_runs_as_processes() {
    let _g = common::shared();
    let d = scratch("first", "upper");
    let o = launch_in(&d, &["run", &udds(), "--cycle", "UDDS", "--duration", "2", "-q", "--out", "up"]);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&d.join("up"));
    assert_eq!((s.mode.as_str(), s.cycle.as_str(), s.ticks), ("lockstep", "udds", 2000));
}

#[test]
fn a_cycle_that_starts_at_speed_is_refused_naming_its_first_row() {
    let _g = common::shared();
    let d = scratch("first", "at-speed");
    std::fs::write(d.join("rolling.csv"), "# a rolling start\ntime_s,speed_mph\n0,30\n10,30\n").unwrap();
    let o = launch_in(&d, &["run", &udds(), "--in-process", "--cycle", "rolling.csv", "-q"]);
    refused(&o, &["rolling.csv:3:", "starts at 30.0 mph", "starts at rest"]);
    // within the tolerance of rest it is a cycle like any other
    std::fs::write(d.join("creep.csv"), "time_s,speed_mph\n0,1.5\n10,5\n").unwrap();
    let o = launch_in(&d, &["run", &udds(), "--in-process", "--cycle", "creep.csv", "-q", "--out", "c"]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_short_run_says_why_it_has_no_fuel_economy() {
    let _g = common::shared();
    let d = scratch("first", "short");
    let o = launch_in(&d, &["run", &udds(), "--in-process", "--duration", "10", "-q", "--out", "s"]);
    assert!(o.status.success(), "{}", text(&o));
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(t.contains("udds  10.0 s, 0 m\n"), "{t}");
    assert!(t.contains("(no L/100km or mpg: the vehicle drove 0 m and burnt no fuel)"), "{t}");
    assert!(!t.contains("- mpg") && !t.contains("% of fuel"), "{t}");
    // 60 s: UDDS has started, on the battery: a share of the machines' energy
    let o = launch_in(&d, &["run", &udds(), "--in-process", "--duration", "60", "-q", "--out", "m"]);
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(t.contains("% of the machines' energy (no fuel burnt)"), "{t}");
}

#[test]
fn a_vehicle_file_in_json_is_told_vehicle_files_are_toml() {
    let _g = common::shared();
    let d = scratch("first", "json");
    std::fs::write(d.join("prius.json"), "{\n  \"body\": { \"mass_kg\": 1500 }\n}\n").unwrap();
    let o = launch_in(&d, &["run", &udds(), "--in-process", "--vehicle", "prius.json", "-q"]);
    refused(&o, &["prius.json", "looks like JSON, and these files are TOML"]);
    assert_eq!(String::from_utf8_lossy(&o.stderr).trim_end().lines().count(), 1);
}

/// Options named in a README code span or line that runs `launch`, by
/// command (`bench network`, `run`, ...): each option to the nearest
/// `launch CMD` before it.
fn readme_options(readme: &str) -> Vec<(String, String)> {
    // a code block's lines, and the code spans of the text around them
    let mut spans: Vec<&str> = Vec::new();
    let mut fenced = false;
    for line in readme.lines() {
        if line.starts_with("```") {
            fenced = !fenced;
        } else if fenced {
            spans.push(line);
        } else {
            spans.extend(line.split('`').skip(1).step_by(2));
        }
    }
    let mut out = Vec::new();
    for span in spans {
        for part in span.split("launch ").skip(1) {
            let words: Vec<&str> = part.split_whitespace().collect();
            let Some(cmd) = words.first().filter(|w| {
                w.starts_with(|c: char| c.is_ascii_lowercase()) && w.chars().all(|c| c.is_ascii_lowercase() || c == '-')
            }) else {
                continue;
            };
            let sub = match (*cmd, words.get(1).copied()) {
                ("bench", Some(w @ ("network" | "latency" | "realtime")))
                | ("sweep", Some(w @ "collect"))
                | ("fmu", Some(w @ "export")) => {
                    format!("{cmd} {w}")
                }
                _ => cmd.to_string(),
            };
            for w in &words {
                let opt: String = w.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '-').collect();
                if opt.starts_with("--") && opt.len() > 3 {
                    out.push((sub.clone(), opt));
                }
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

#[test]
fn the_docs_are_true_of_this_repo_and_every_command_says_what_it_is_for() {
    let _g = common::shared();
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let arch = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    // every option the README gives a command is one it takes
    let mut helps = std::collections::BTreeMap::new();
    let options = readme_options(&readme);
    assert!(options.len() > 25, "{options:?}");
    for (cmd, opt) in &options {
        let help = helps.entry(cmd.clone()).or_insert_with(|| {
            let args: Vec<&str> = cmd.split(' ').chain(["--help"]).collect();
            let o = launch_in(&root(), &args);
            assert!(o.status.success(), "launch {cmd} --help: {}", text(&o));
            String::from_utf8_lossy(&o.stdout).into_owned()
        });
        assert!(
            help.contains(&format!("{opt} "))
                || help.contains(&format!("{opt}\n"))
                || help.contains(&format!("{opt}="))
                || help.contains(&format!("{opt} <")),
            "the README gives `launch {cmd} {opt}`, which it does not take"
        );
    }
    // `compare` takes no --realtime, and the README says so rather than "as run"
    assert!(
        !helps
            .entry("compare".into())
            .or_insert_with(|| String::from_utf8_lossy(&launch_in(&root(), &["compare", "--help"]).stdout).into_owned())
            .contains("--realtime")
    );
    assert!(!readme.contains("options as `launch run`"));
    // the latency bench's default sample count, as the README gives it
    let latency = String::from_utf8_lossy(&launch_in(&root(), &["bench", "latency", "--help"]).stdout).into_owned();
    assert!(
        latency.contains("[default: 20000]") && readme.contains("20,000 samples") && !readme.contains("10,000 samples")
    );
    // every command's help says what it is for, in more than a word
    let top = String::from_utf8_lossy(&launch_in(&root(), &["--help"]).stdout).into_owned();
    for cmd in [
        "run", "compare", "replay", "report", "swap", "validate", "optimize", "monitor", "web", "a2l", "dbc",
        "can-log", "sweep", "bench", "agent", "fmu",
    ] {
        let line = top.lines().find(|l| l.trim_start().starts_with(&format!("{cmd} "))).unwrap_or("");
        assert!(line.split_whitespace().count() > 5, "`launch --help` on {cmd}: {line:?}");
    }
    let bench = String::from_utf8_lossy(&launch_in(&root(), &["bench", "--help"]).stdout).into_owned();
    assert!(
        bench.contains("latency") && bench.contains("lateness") && bench.split_whitespace().count() > 40,
        "{bench}"
    );
    // nothing points outside the repository; every relative link is in it
    for (name, doc) in [("README.md", &readme), ("ARCHITECTURE.md", &arch)] {
        // (a network file's `../vehicles/...` stays in it)
        for outside in ["../shared", "../seed", "DESIGN.md", "STYLE.md", "/work/"] {
            assert!(!doc.contains(outside), "{name} points outside the repository: {outside}");
        }
        for link in doc.split("](").skip(1).filter_map(|l| l.split(')').next()) {
            if !link.starts_with("http") && !link.starts_with('#') {
                assert!(root().join(link).exists(), "{name} links to {link}, which is not in the repository");
            }
        }
    }
    // the first screen: what it is, the two commands (the test one is what CI runs), the costs, the platform
    let first = readme.split("\n---\n").next().unwrap();
    assert!(first.lines().count() < 50, "the first screen is {} lines", first.lines().count());
    for w in [
        "cargo build --release && ./target/release/launch run networks/udds.toml",
        "scripts/test",
        "Linux",
        "min",
        "GB",
        "PyPI",
        "crates.io",
    ] {
        assert!(first.contains(w), "the first screen says {w:?}");
    }
    // CI runs the README's test command last, with the long tiers at their full counts
    let ci = std::fs::read_to_string(root().join(".ci/run")).unwrap();
    assert!(
        ci.lines().last().unwrap() == "HEV_TEST_SCALE=1 scripts/test",
        ".ci/run runs the README's test command last"
    );
    // and that command runs every tier: the tests marked long (ignored by a plain `cargo test`) too
    let test = std::fs::read_to_string(root().join("scripts/test")).unwrap();
    assert!(test.contains("--include-ignored"), "scripts/test runs the long tier");
    assert!(readme.contains("How to read it:") && readme.find("How to read it:").unwrap() < 4000);
}

#[test]
fn an_interrupted_run_is_reported_from_its_record_and_says_it_was_cut_short() {
    let _g = common::shared();
    let d = scratch("first", "cut");
    let out = d.join("cut");
    let mut child = Guard(
        common::launch_cmd()
            .current_dir(root())
            .args(["run", &udds(), "-q", "--out", out.to_str().unwrap()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    // a few seconds of the cycle recorded (its rows are written in batches)
    let rec = out.join("record.mf4");
    wait_for("rows in the record", Duration::from_secs(60), || {
        std::fs::metadata(&rec).map(|m| m.len() > 2_000_000).unwrap_or(false)
    });
    kill(child.id(), nix::sys::signal::Signal::SIGINT);
    assert_eq!(wait_child(&mut child, Duration::from_secs(10)).code(), Some(130));
    assert!(!out.join("summary.json").exists(), "an interrupted run writes no summary");
    let o = launch_in(&root(), &["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("was cut short and wrote no summary.json: its summary is recomputed from the record"));
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains("cut short") && page.contains("recomputed from its record"), "{page}");
    assert_eq!(page.matches("<figcaption>").count(), 10, "every figure with its caption, the energy audit left out");
    assert!(out.join("figures/01_speed.png").exists() && !out.join("figures/11_energy.png").exists());

    // what it recomputes is the run's summary, as near as the raster lets it
    let full = d.join("full");
    let o = launch_in(
        &root(),
        &["run", &udds(), "--in-process", "--duration", "600", "-q", "--out", full.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", text(&o));
    let truth = summary(&full);
    std::fs::remove_file(full.join("summary.json")).unwrap();
    let r = report::RunData::load(&full).unwrap().summary;
    let near = |a: f64, b: f64, rel: f64, what: &str| {
        assert!((a - b).abs() <= rel * b.abs().max(1e-9), "{what}: recomputed {a}, the run's {b}")
    };
    // the record's last row is 10 ms before the run's end
    near(r.distance_km, truth.distance_km, 1e-4, "distance");
    near(r.soc_end_frac, truth.soc_end_frac, 1e-4, "SOC end");
    near(r.fuel_g, truth.fuel_g, 0.01, "fuel");
    near(r.time_share.ev_frac, truth.time_share.ev_frac, 0.01, "EV share");
    assert_eq!(r.engine_start_count, truth.engine_start_count);
    let rc = r.recomputed.unwrap();
    assert_eq!((rc.raster_ms, rc.planned_ticks, rc.record_finished), (10, 600_000, true));
}

//! `launch monitor`'s view, drawn headless (ratatui's test backend) from a
//! live run's snapshots: the numbers it shows are the record's at the tick
//! it shows, and watching changes nothing in the run.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Stdio;
use std::time::{Duration, Instant};

use ratatui::Terminal;
use ratatui::backend::TestBackend;
use record::mdf::MdfReader;

use crate::common;

use common::{root, scratch, text};

/// The view's text, line by line (borders trimmed).
fn screen(t: &Terminal<TestBackend>) -> Vec<String> {
    let b = t.backend().buffer();
    (0..b.area.height)
        .map(|y| {
            let l: String = (0..b.area.width).map(|x| b[(x, y)].symbol().to_string()).collect();
            l.trim_matches(|c: char| c == '│' || c.is_whitespace()).to_string()
        })
        .collect()
}

/// The numbers after `label` on the line that starts with it.
fn numbers(lines: &[String], label: &str) -> Vec<f64> {
    let l = lines.iter().find(|l| l.starts_with(label)).unwrap_or_else(|| panic!("no `{label}` line: {lines:#?}"));
    l[label.len()..].split_whitespace().filter_map(|w| w.trim_start_matches('(').parse::<f64>().ok()).collect()
}

#[derive(Debug)]
struct Shown {
    tick: u64,
    speed_mps: f64,
    soc_pct: f64,
    engine_rpm: f64,
    mg2_rpm: f64,
    mg2_nm: f64,
    hvc: String,
}

fn read(lines: &[String]) -> Shown {
    let hvc_line = lines.iter().find(|l| l.starts_with("HVC")).unwrap();
    let hvc = hvc_line["HVC".len()..].trim_start().split("   engine ").next().unwrap().trim().to_string();
    let mg2 = numbers(lines, "MG2");
    Shown {
        tick: numbers(lines, "tick")[0] as u64,
        speed_mps: numbers(lines, "speed")[0],
        soc_pct: numbers(lines, "SOC")[0],
        engine_rpm: numbers(lines, "engine")[0],
        mg2_rpm: mg2[0],
        mg2_nm: mg2[1],
        hvc,
    }
}

#[test]
fn the_view_shows_the_records_numbers_of_a_live_run() {
    let _g = common::shared();
    let s = scratch("monitor", "live");
    let dir = s.join("run");
    let args = ["run", "networks/udds.toml", "--vehicle", "vehicles/prius-2010.toml", "--duration", "40"];
    let child = common::launch_cmd()
        .current_dir(root())
        .args(args)
        .args(["--raster-ms", "1", "-q", "--out", dir.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut watch = monitor::Watch::attach(&dir, Duration::from_secs(30)).unwrap();
    let mut term = Terminal::new(TestBackend::new(100, 40)).unwrap();
    let mut shown: Vec<Shown> = Vec::new();
    let mut events = Vec::new();
    let t0 = Instant::now();
    while !watch.over() && t0.elapsed() < Duration::from_secs(60) {
        let before = watch.latest.map(|s| s.row.sensors.tick);
        watch.poll();
        if watch.latest.map(|s| s.row.sensors.tick) != before {
            let net = watch.network.clone();
            term.draw(|f| monitor::render(f, &net, watch.latest.as_ref())).unwrap();
            let lines = screen(&term);
            shown.push(read(&lines));
            events = lines;
        }
        std::thread::sleep(monitor::REFRESH);
    }
    drop(watch);
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(shown.len() >= 10, "{} views of the run", shown.len());
    let m = MdfReader::read(&dir.join("record.mf4")).unwrap();
    let ch = |n: &str| m.channel(n).unwrap().clone();
    let (v, soc, we, wm, tm, st) = (
        ch("sensors.vehicle_speed_mps"),
        ch("sensors.battery_soc_frac"),
        ch("sensors.engine_speed_radps"),
        ch("sensors.mg2_speed_radps"),
        ch("sensors.mg2_torque_nm"),
        ch("hvc.hvc_state_enum"),
    );
    let rpm = 60.0 / std::f64::consts::TAU;
    for s in &shown {
        let k = s.tick as usize;
        let near = |shown: f64, rec: f64, half_step: f64, what: &str| {
            assert!(
                (shown - rec).abs() <= half_step * 1.0001 + 1e-9,
                "{what} at tick {k}: shown {shown}, recorded {rec}"
            );
        };
        near(s.speed_mps, m.value(&v, k), 0.005, "speed");
        near(s.soc_pct, 100.0 * m.value(&soc, k), 0.05, "SOC");
        near(s.engine_rpm, m.value(&we, k) * rpm, 0.5, "engine speed");
        near(s.mg2_rpm, m.value(&wm, k) * rpm, 0.5, "MG2 speed");
        near(s.mg2_nm, m.value(&tm, k), 0.05, "MG2 torque");
        assert_eq!(s.hvc, transport::monitor::hvc_state_name(m.value(&st, k) as u32), "HVC state at tick {k}");
    }
    // the last view is the run's end, with its events (the engine's start)
    assert_eq!(shown.last().unwrap().tick, 39_999);
    assert!(events.iter().any(|l| l.contains("HVC engine starting")), "{events:#?}");
    assert!(events.iter().any(|l| l.contains("run over")), "{events:#?}");
    // watching changed nothing: the record is the one of the same run in one process
    let base = s.join("base");
    let b = common::launch(
        &[&args[..], &["--raster-ms", "1", "--in-process", "-q", "--out", base.to_str().unwrap()]].concat(),
    );
    assert!(b.status.success(), "{}", text(&b));
    let bm = MdfReader::read(&base.join("record.mf4")).unwrap();
    assert!((0..m.records()).all(|i| m.record(i) == bm.record(i)), "the watched run differs");
}

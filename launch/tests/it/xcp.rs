//! XCP on Ethernet against real processes and the reference client,
//! pyxcp (scripts/xcp_measure.py, in the tests' venv): DAQ of 20 signals
//! delivers every tick in lockstep and 99.9 % in real time, each sample
//! equal to the record; an upload reads what the record has at that tick;
//! a write becomes a calibration event at a tick, an out-of-range one is
//! refused, and the recorded events rerun the run bit for bit; the A2L
//! reads back with `a2lfile`; and 10,000 hostile packets, a second master
//! and a vanished one leave the run as it would have been.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use record::mdf::{MdfFile, MdfReader};

use crate::common;

use common::{launch, root, scratch, text};

/// A port free for UDP and TCP alike (now).
fn free_port() -> u16 {
    loop {
        let u = UdpSocket::bind("127.0.0.1:0").unwrap();
        let port = u.local_addr().unwrap().port();
        if TcpListener::bind(("127.0.0.1", port)).is_ok() {
            return port;
        }
    }
}

/// The network's A2L with the slave at `port`.
fn a2l(dir: &Path, port: u16) -> PathBuf {
    let out = dir.join("udds.a2l");
    let o = launch(&["a2l", "networks/udds.toml", "--xcp", &port.to_string(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    out
}

/// `launch run` of the prius in the background, serving XCP at `port` and
/// holding tick 0 for a master's DAQ.
fn start_run(dir: &Path, port: u16, seconds: u32, extra: &[&str]) -> Child {
    let mut args: Vec<String> =
        ["run", "networks/udds.toml", "--vehicle", "vehicles/prius-2010.toml", "--raster-ms", "1"]
            .iter()
            .map(|s| s.to_string())
            .collect();
    args.extend(["--duration".into(), seconds.to_string(), "--xcp".into(), port.to_string()]);
    args.extend(["--xcp-wait".into(), "60".into(), "-q".into(), "--out".into(), dir.display().to_string()]);
    args.extend(extra.iter().map(|s| s.to_string()));
    common::launch_cmd().current_dir(root()).args(&args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
}

fn finish(child: Child) -> Output {
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "the run failed: {}", text(&o));
    o
}

/// scripts/xcp_measure.py with `args`.
fn measure(args: &[&str]) -> Output {
    Command::new(common::venv_python()).current_dir(root()).arg("scripts/xcp_measure.py").args(args).output().unwrap()
}

fn mdf(dir: &Path) -> MdfFile {
    MdfReader::read(&dir.join("record.mf4")).unwrap()
}

/// 20 record signals, spread over every frame.
fn twenty_signals() -> Vec<String> {
    let names: Vec<String> = record::mdf_channels().into_iter().skip(1).map(|c| c.name).collect();
    let step = names.len() / 20;
    (0..20).map(|i| names[i * step].clone()).collect()
}

/// A CSV's rows (the header first), each value as f64.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let t = std::fs::read_to_string(path).unwrap();
    let mut lines = t.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect()).collect();
    (head, rows)
}

/// Every sample (tick, then `names`) is the record's value at its tick; returns the ticks.
fn check_samples(m: &MdfFile, names: &[String], rows: &[Vec<f64>]) -> Vec<u64> {
    let chans: Vec<_> =
        names.iter().map(|n| m.channel(n).unwrap_or_else(|| panic!("no channel {n}")).clone()).collect();
    rows.iter()
        .map(|r| {
            let k = r[0] as u64;
            for (c, v) in chans.iter().zip(&r[1..]) {
                assert_eq!(m.value(c, k as usize).to_bits(), v.to_bits(), "{} at tick {k}", c.name);
            }
            k
        })
        .collect()
}

#[test]
fn daq_delivers_every_tick_in_lockstep_and_uploads_read_the_record() {
    let _g = common::shared();
    let s = scratch("xcp", "lockstep");
    let port = free_port();
    let a2l = a2l(&s, port);
    let run = start_run(&s.join("run"), port, 60, &[]);
    let signals = twenty_signals().join(",");
    let (out, watch) = (s.join("daq.csv"), s.join("watch.csv"));
    let o = measure(&[
        "--a2l",
        a2l.to_str().unwrap(),
        "--signals",
        &signals,
        "--watch",
        "sensors.tick,sensors.vehicle_speed_mps",
        "--watch-every-s",
        "0.05",
        "--out",
        out.to_str().unwrap(),
        "--watch-out",
        watch.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("GET_ID 'udds'"), "{}", text(&o));
    finish(run);
    let m = mdf(&s.join("run"));
    let (head, rows) = csv(&out);
    let ticks = check_samples(&m, &head[1..], &rows);
    assert_eq!(ticks, (0..60_000).collect::<Vec<u64>>(), "every tick once, in order");
    // the uploads: each (tick, speed) pair is the record's
    let (_, watched) = csv(&watch);
    assert!(watched.len() >= 3, "{} uploads", watched.len());
    let speed = m.channel("sensors.vehicle_speed_mps").unwrap().clone();
    for w in &watched {
        assert_eq!(m.value(&speed, w[0] as usize).to_bits(), w[1].to_bits(), "upload at tick {}", w[0]);
    }
    assert!(watched.iter().any(|w| w[0] > 0.0 && w[1] != 0.0), "uploads while the car moves: {watched:?}");
    let x = common::summary(&s.join("run")).xcp.unwrap();
    assert_eq!((x.sessions_count, x.dtos_count, x.dropped_ticks), (1, 60_000, 0));
}

/// What `launch bench network --xcp` measures within a run: a master's
/// sessions come and go (each one's ticks sampled once, in order: the
/// master checks), and the plant's spans of ticks handed to the slave (a
/// DAQ running or not) and not, in its own clock, cover the run in order,
/// one a session's DAQ, and hold every session's ticks.
#[test]
fn sessions_coming_and_going_fall_in_the_plants_spans_in_order() {
    let _g = common::shared();
    let s = scratch("xcp", "sessions");
    let port = free_port();
    let run = start_run(&s.join("run"), port, 60, &[]);
    let addr = format!("127.0.0.1:{port}");
    let on_off = (Duration::from_millis(100), Duration::from_millis(300));
    let sessions =
        xcp::master::daq_sessions(&addr, &xcp::master::signals(50), on_off, Duration::from_secs(60)).unwrap();
    finish(run);
    let x = common::summary(&s.join("run")).xcp.unwrap();
    assert!(sessions.len() >= 2, "{sessions:?}");
    // the slave counts a session the run's end cut short before its first
    // sample reached the master; the master does not
    let n = sessions.len() as u64;
    assert!(x.sessions_count == n || x.sessions_count == n + 1, "{} sessions, {sessions:?}", x.sessions_count);
    // the DAQ held tick 0: the first span is handed, and the run is all spans, in order
    let spans = &x.spans;
    assert!(spans[0].handed && spans[0].from_tick == 0 && spans[0].from_s == 0.0, "{spans:?}");
    assert_eq!(spans.last().unwrap().to_tick, 60_000);
    for w in spans.windows(2) {
        assert_eq!((w[0].to_tick, w[0].to_s), (w[1].from_tick, w[1].from_s), "{spans:?}");
        assert_ne!((w[0].handed, w[0].daq), (w[1].handed, w[1].daq), "{spans:?}");
        assert!(w[0].from_tick < w[0].to_tick && w[0].from_s <= w[0].to_s, "{spans:?}");
    }
    assert!(spans.iter().all(|p| p.handed || !p.daq), "{spans:?}");
    assert!(spans.iter().any(|p| !p.handed), "the master stayed away: {spans:?}");
    // a DAQ ran in the first span, and in a span a session (the last one's
    // may have started as the run ended, before a sample reached the master)
    assert!(spans[0].daq, "{spans:?}");
    let daqs = spans.iter().filter(|p| p.daq).count();
    assert!(daqs == sessions.len() || daqs == sessions.len() + 1, "{sessions:?} {spans:?}");
    // what the slave sampled, it was handed (the first session from tick 0;
    // a session's first ticks may precede its DAQ span: the slave's thread
    // samples rows the plant handed it a little earlier)
    assert_eq!(sessions[0].first_tick, 0);
    for q in &sessions {
        let (first, last) = (q.first_tick, q.last_tick);
        assert!(spans.iter().all(|p| p.handed || p.to_tick <= first || last < p.from_tick), "{q:?} in {spans:?}");
    }
    let sampled: u64 = sessions.iter().map(|q| q.last_tick - q.first_tick + 1).sum();
    assert_eq!(x.dtos_count, sampled, "one DAQ packet a sampled tick (50 signals: one ODT)");
}

#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn daq_in_real_time_delivers_at_least_999_in_1000_over_udp() {
    let _g = common::alone();
    let s = scratch("xcp", "realtime");
    let port = free_port();
    let a2l = a2l(&s, port);
    let run = start_run(&s.join("run"), port, 8, &["--realtime"]);
    let signals = twenty_signals().join(",");
    let out = s.join("daq.csv");
    let o = measure(&["--a2l", a2l.to_str().unwrap(), "--udp", "--signals", &signals, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    finish(run);
    let m = mdf(&s.join("run"));
    let (head, rows) = csv(&out);
    let ticks = check_samples(&m, &head[1..], &rows);
    let mut unique = ticks.clone();
    unique.dedup();
    assert_eq!(unique.len(), ticks.len(), "a tick sampled twice");
    assert!(ticks.len() >= 7_992, "{} of 8000 ticks sampled", ticks.len());
}

#[test]
fn a_write_is_a_calibration_event_and_the_recorded_events_rerun_the_run() {
    let _g = common::shared();
    let s = scratch("xcp", "calibrate");
    let port = free_port();
    let a2l = a2l(&s, port);
    let dir = s.join("run");
    let run = start_run(&dir, port, 40, &[]);
    let o = measure(&[
        "--a2l",
        a2l.to_str().unwrap(),
        "--signals",
        "mg1.torque_cmd_nm",
        "--set",
        "mg1_ecu.speed_bandwidth_radps=120",
        "--set",
        "mg1_ecu.speed_bandwidth_radps=1000",
        "--set-at-s",
        "5",
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "one write refused: {t}");
    assert!(t.contains("set mg1_ecu.speed_bandwidth_radps = 120.0"), "{t}");
    assert!(t.contains("refused mg1_ecu.speed_bandwidth_radps = 1000.0") && t.contains("OUT_OF_RANGE"), "{t}");
    finish(run);
    let m = mdf(&dir);
    let events = record::calibration_events(&m);
    assert_eq!(events.len(), 1, "{events:?}");
    let (k, name, value) = events[0].clone();
    assert_eq!((name.as_str(), value), ("mg1_ecu.speed_bandwidth_radps", 120.0));
    assert!((5_000..40_000).contains(&k), "applied at tick {k}");
    // against the run without the write: the same up to the event's tick,
    // MG1 differs after it (it holds the engine speed from 22 s on)
    let base = s.join("base");
    let args = ["--vehicle", "vehicles/prius-2010.toml", "--duration", "40", "--raster-ms", "1", "--in-process", "-q"];
    let b = launch(&[&["run", "networks/udds.toml"][..], &args, &["--out", base.to_str().unwrap()]].concat());
    assert!(b.status.success(), "{}", text(&b));
    let bm = mdf(&base);
    let first = (0..m.records()).find(|&i| m.record(i) != bm.record(i)).expect("the write changed nothing");
    assert!(first as u64 >= k, "differs at tick {first}, before the event's {k}");
    let mg1 = m.channel("mg1.torque_cmd_nm").unwrap().clone();
    assert!((k as usize..m.records()).any(|i| m.value(&mg1, i) != bm.value(&mg1, i)));
    // the recorded events, replayed from the file, give the same record bit for bit
    let again = s.join("again");
    let cal = dir.join("calibration.toml");
    let r = launch(
        &[
            &["run", "networks/udds.toml"][..],
            &args,
            &["--calibration", cal.to_str().unwrap(), "--out", again.to_str().unwrap()],
        ]
        .concat(),
    );
    assert!(r.status.success(), "{}", text(&r));
    let am = mdf(&again);
    assert!((0..m.records()).all(|i| m.record(i) == am.record(i)), "the rerun differs");
    assert_eq!(record::calibration_events(&am), events);
}

#[test]
fn the_a2l_reads_back_with_every_field_and_parameter() {
    let _g = common::shared();
    let s = scratch("xcp", "a2l");
    let path = a2l(&s, 5599);
    let (file, log) = a2lfile::load(&path, None, true).unwrap();
    assert!(log.is_empty(), "{log:?}");
    let m = &file.project.module.iter().next().unwrap();
    assert_eq!(a2lfile::A2lObjectName::get_name(*m), "udds");
    for c in record::mdf_channels().iter().skip(1) {
        let meas = m.measurement.get(&c.name).unwrap_or_else(|| panic!("no MEASUREMENT {}", c.name));
        assert_eq!(meas.phys_unit.as_ref().map(|u| u.unit.as_str()), Some(c.unit.as_str()), "{}", c.name);
        assert!(meas.ecu_address.is_some());
    }
    assert_eq!(m.measurement.len(), record::mdf_channels().len() - 1);
    let specs = [
        ("mg1_ecu", mg1_ecu::PARAMS),
        ("mg2_ecu", mg2_ecu::PARAMS),
        ("engine_ecu", engine_ecu::PARAMS),
        ("hvc_ecu", hvc_ecu::PARAMS),
        ("driver", driver::PARAMS),
    ];
    for (unit, params) in specs {
        for p in params {
            let c = m.characteristic.get(&format!("{unit}.{}", p.name)).unwrap_or_else(|| panic!("{unit}.{}", p.name));
            assert_eq!((c.lower_limit, c.upper_limit), (p.min, p.max));
            assert_eq!(c.phys_unit.as_ref().map(|u| u.unit.as_str()), Some(p.unit()));
        }
    }
    assert!(!m.if_data.is_empty() && m.if_data.iter().all(|d| d.ifdata_valid), "the XCP IF_DATA matches its A2ML");
    let text = std::fs::read_to_string(&path).unwrap();
    for want in
        ["XCP_ON_UDP_IP 0x100 5599", "XCP_ON_TCP_IP 0x100 5599", "\"tick_1ms\"", "\"raster_10ms\"", "\"raster_100ms\""]
    {
        assert!(text.contains(want), "{want}");
    }
    assert!(file.check().is_empty(), "{:?}", file.check());
}

/// A deterministic stream of numbers (splitmix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// An XCP on Ethernet frame around `packet` (`len` overrides the LEN field).
fn eth(packet: &[u8], len: Option<u16>) -> Vec<u8> {
    let mut f = len.unwrap_or(packet.len() as u16).to_le_bytes().to_vec();
    f.extend_from_slice(&[0, 0]);
    f.extend_from_slice(packet);
    f
}

/// One hostile datagram: short, wrong lengths, unknown commands, DAQ
/// pointers and allocations out of range, uploads outside any
/// measurement, writes out of range. Never a write of a value a
/// characteristic would take, never DISCONNECT.
fn hostile(r: &mut Rng) -> Vec<u8> {
    let addr = |r: &mut Rng| -> [u8; 4] {
        let base = [0u32, 0x0001_0000, 0x0007_0000, 0x0010_0000, 0x0020_0000, 0xFFFF_FFF0][r.below(6) as usize];
        (base.wrapping_add(r.below(0x2_0000) as u32)).to_le_bytes()
    };
    let w16 = |r: &mut Rng| (r.next() as u16).to_le_bytes();
    let mut p: Vec<u8> = match r.below(14) {
        0 => return (0..r.below(8)).map(|_| r.next() as u8).collect(),
        1 => return eth(&[0xF5, 8], Some(r.next() as u16 | 0x100)),
        2 => return eth(&[0xFD], Some(0)),
        3 => vec![(0xC0 + r.below(0x3E)) as u8, r.next() as u8],
        4 => [&[0xF4, r.next() as u8, 0, 0][..], &addr(r)].concat(),
        5 => [&[0xF6, 0, 0, r.below(3) as u8][..], &addr(r), &[0xF5, r.next() as u8]].concat()[..8].to_vec(),
        6 => [&[0xD5, 0][..], &w16(r)].concat(),
        7 => [&[0xD4, 0][..], &w16(r), &[r.next() as u8]].concat(),
        8 => [&[0xD3, 0][..], &w16(r), &[r.next() as u8, r.next() as u8]].concat(),
        9 => [&[0xE2, 0][..], &w16(r), &[r.next() as u8, r.next() as u8]].concat(),
        10 => [&[0xE1, r.next() as u8, r.next() as u8, 0][..], &addr(r)].concat(),
        11 => [&[0xE0, r.next() as u8][..], &w16(r), &w16(r), &[r.next() as u8, 0]].concat(),
        12 => {
            // a characteristic's write, of a value out of every range
            let bad = [f64::NAN, f64::INFINITY, -1.0, 1e9][r.below(4) as usize];
            let at = 0x0010_0000u32 + 8 * r.below(8) as u32;
            [&[0xED, 8, 0, 0][..], &at.to_le_bytes(), &bad.to_le_bytes()].concat()
        }
        _ => (0..r.below(300)).map(|_| r.next() as u8).filter(|&b| b != 0xFE).collect(),
    };
    if p.first() == Some(&0xFE) {
        p[0] = 0xFD;
    }
    eth(&p, None)
}

/// Sends a command, returns its response (DAQ packets before it are skipped).
fn ask(sock: &UdpSocket, packet: &[u8]) -> Vec<u8> {
    sock.send(&eth(packet, None)).unwrap();
    let mut buf = [0u8; 9000];
    loop {
        let n = sock.recv(&mut buf).unwrap();
        let mut at = 0;
        while at + 4 < n {
            let len = u16::from_le_bytes([buf[at], buf[at + 1]]) as usize;
            let p = &buf[at + 4..(at + 4 + len).min(n)];
            if p.first().is_some_and(|&b| b >= 0xFE) {
                return p.to_vec();
            }
            at += 4 + len;
        }
    }
}

#[test]
#[ignore = "long tier, scripts/test runs it: a network under hostile packets for 20 s"]
fn hostile_packets_a_second_master_and_a_vanished_one_leave_the_run_untouched() {
    let _g = common::shared();
    let s = scratch("xcp", "hostile");
    let port = free_port();
    let dir = s.join("run");
    let run = start_run(&dir, port, 20, &[]);
    let a = UdpSocket::bind("127.0.0.1:0").unwrap();
    a.connect(("127.0.0.1", port)).unwrap();
    a.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let t0 = Instant::now();
    let first = loop {
        a.send(&eth(&[0xFF, 0], None)).unwrap();
        let mut buf = [0u8; 64];
        a.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
        if let Ok(n) = a.recv(&mut buf) {
            break buf[4..n].to_vec();
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "the slave never answered");
    };
    assert_eq!(first[0], 0xFF, "CONNECT: {first:?}");
    a.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    // a second master, by UDP and by TCP: refused while the first has the session
    let b = UdpSocket::bind("127.0.0.1:0").unwrap();
    b.connect(("127.0.0.1", port)).unwrap();
    b.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    assert_eq!(ask(&b, &[0xFF, 0]), [0xFE, 0x25], "ERR_ACCESS_LOCKED");
    let mut c = TcpStream::connect(("127.0.0.1", port)).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    c.write_all(&eth(&[0xFF, 0], None)).unwrap();
    let mut resp = [0u8; 6];
    c.read_exact(&mut resp).unwrap();
    assert_eq!(resp[4..], [0xFE, 0x25]);
    // 10,000 hostile packets, in bursts, every answer drained
    let mut r = Rng(7);
    let drain = |sock: &UdpSocket| {
        sock.set_read_timeout(Some(Duration::from_millis(30))).unwrap();
        let mut buf = [0u8; 9000];
        while sock.recv(&mut buf).is_ok() {}
    };
    for i in 0..10_000 {
        a.send(&hostile(&mut r)).unwrap();
        if i % 50 == 49 {
            drain(&a);
        }
    }
    drain(&a);
    // still the session's master: a DAQ of sensors.tick on the tick starts
    // the run (if the storm has not started one already)
    a.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    assert_eq!(ask(&a, &[0xFD])[0], 0xFF, "GET_STATUS after the storm");
    assert_eq!(ask(&a, &[0xDD, 0]), [0xFF], "stop all");
    assert_eq!(ask(&a, &[0xD6]), [0xFF]);
    assert_eq!(ask(&a, &[0xD5, 0, 1, 0]), [0xFF]);
    assert_eq!(ask(&a, &[0xD4, 0, 0, 0, 1]), [0xFF]);
    assert_eq!(ask(&a, &[0xD3, 0, 0, 0, 0, 1]), [0xFF]);
    assert_eq!(ask(&a, &[0xE2, 0, 0, 0, 0, 0]), [0xFF]);
    assert_eq!(ask(&a, &[0xE1, 0xFF, 8, 0, 0, 0, 1, 0]), [0xFF]);
    assert_eq!(ask(&a, &[0xE0, 0x10, 0, 0, 0, 0, 1, 0]), [0xFF]);
    assert_eq!(ask(&a, &[0xDE, 2, 0, 0])[0], 0xFF);
    assert_eq!(ask(&a, &[0xDD, 1]), [0xFF]);
    // ... and more while it runs, then it vanishes mid-DAQ
    for _ in 0..1000 {
        a.send(&hostile(&mut r)).unwrap();
    }
    drop(a);
    drop(c);
    let o = finish(run);
    assert!(!text(&o).contains("panicked"));
    let x = common::summary(&dir).xcp.unwrap();
    eprintln!("after the storm: {x:?}");
    assert!(x.malformed_count > 100 && x.errors_count > 1000 && x.refused_count >= 2, "{x:?}");
    assert!(record::calibration_events(&mdf(&dir)).is_empty(), "a hostile write was applied");
    // the record is the one without any traffic
    let base = s.join("base");
    let b = launch(&[
        "run",
        "networks/udds.toml",
        "--vehicle",
        "vehicles/prius-2010.toml",
        "--duration",
        "20",
        "--raster-ms",
        "1",
        "--in-process",
        "-q",
        "--out",
        base.to_str().unwrap(),
    ]);
    assert!(b.status.success(), "{}", text(&b));
    let (m, bm) = (mdf(&dir), mdf(&base));
    assert_eq!(m.records(), 20_000);
    assert!((0..m.records()).all(|i| m.record(i) == bm.record(i)), "the traffic changed the run");
}

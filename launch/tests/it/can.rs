//! The network as a CAN bus, checked with the tools engineers use: the DBC
//! by cantools (strictly, no warning), the ASC by python-can, the MDF 4 bus
//! log by asammdf's extract_bus_logging, a BLF by python-can's conversion;
//! every decoded signal against the record (`launch/tests/can/`).

use std::path::Path;
use std::process::Command;

use crate::common::{self, launch, scratch, text};

const TAG: &str = "can";

fn check_logs(args: &[&Path]) {
    let py = common::python_with_asammdf();
    let script = common::root().join("launch/tests/can/check_logs.py");
    let o = Command::new(&py).arg(&script).args(args).output().unwrap();
    assert!(o.status.success(), "check_logs.py {args:?}:\n{}", text(&o));
    eprint!("{}", String::from_utf8_lossy(&o.stdout));
}

/// The lines of an ASC log after its header (the date is when it was written).
fn frames_of(asc: &Path) -> Vec<String> {
    let t = std::fs::read_to_string(asc).unwrap();
    t.lines().skip_while(|l| !l.ends_with("Start of measurement")).map(str::to_string).collect()
}

#[test]
fn a_runs_bus_logs_decode_to_its_record_in_cantools_python_can_and_asammdf() {
    let _g = common::shared();
    let d = scratch(TAG, "logs");
    let p = |n: &str| d.join(n);
    let (asc, mf4, dbc) = (p("run/bus.asc"), p("run/bus.mf4"), p("bus.dbc"));
    let run = p("run");
    // a network of processes, every tick recorded; the logs written by the plant as it goes
    let o = launch(&[
        "run",
        "networks/udds.toml",
        "--duration",
        "20",
        "--raster-ms",
        "1",
        "--can-log",
        asc.to_str().unwrap(),
        "--can-log",
        mf4.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("bus log"), "{}", text(&o));
    let o = launch(&["dbc", "networks/udds.toml", "--out", dbc.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("26 messages"), "{}", text(&o));
    let record = run.join("record.mf4");
    check_logs(&[&dbc, &record, Path::new("--asc"), &asc, Path::new("--mf4"), &mf4]);
    // the same log from the record afterwards, frame for frame
    let again = p("again.asc");
    let o = launch(&["can-log", run.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let (live, after) = (frames_of(&asc), frames_of(&again));
    assert_eq!(live.len(), 20_000 * 26 + 2);
    assert!(live == after, "the log written while the run went differs from the one its record gives");
    // CAN FD: its DBC, both logs, and BLF by python-can's conversion of the ASC
    let (fd_dbc, fd_asc, fd_mf4, fd_blf) = (p("fd.dbc"), p("fd.asc"), p("fd.mf4"), p("fd.blf"));
    let o = launch(&["dbc", "networks/udds.toml", "--fd", "--out", fd_dbc.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let o = launch(&[
        "can-log",
        run.to_str().unwrap(),
        "--fd",
        "--out",
        fd_asc.to_str().unwrap(),
        "--out",
        fd_mf4.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let py = common::python_with_asammdf();
    let o = Command::new(&py).args(["-m", "can.logconvert"]).arg(&fd_asc).arg(&fd_blf).output().unwrap();
    assert!(o.status.success(), "python -m can.logconvert:\n{}", text(&o));
    check_logs(&[
        &fd_dbc,
        &record,
        Path::new("--asc"),
        &fd_asc,
        Path::new("--mf4"),
        &fd_mf4,
        Path::new("--blf"),
        &fd_blf,
    ]);
}

#[test]
fn bad_bus_log_and_dbc_requests_are_refused_with_what_to_do() {
    let _g = common::shared();
    let d = scratch(TAG, "bad");
    let refused = |args: &[&str], says: &str| {
        let o = launch(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(says), "{args:?}: {}", text(&o));
    };
    refused(&["dbc", "networks/no-such.toml"], "no-such.toml");
    let blf = d.join("x.blf");
    refused(
        &["run", "networks/udds.toml", "--in-process", "--duration", "1", "--can-log", blf.to_str().unwrap()],
        "can.logconvert",
    );
    let big = d.join("x.asc");
    refused(
        &[
            "run",
            "networks/udds.toml",
            "--in-process",
            "--can-log",
            big.to_str().unwrap(),
            "--duration",
            "100000",
            "--hold-end",
        ],
        "--max-record-gb",
    );
    let twice = d.join("y.asc");
    let t = twice.to_str().unwrap();
    refused(
        &["run", "networks/udds.toml", "--in-process", "--duration", "1", "--can-log", t, "--can-log", t],
        "given twice",
    );
    refused(&["can-log", d.to_str().unwrap()], "record.mf4");
    assert!(!big.exists() && !twice.exists(), "nothing written before the run");
}

/// `launch run` with `--can-server 0`, its stderr read until it says its port (then drained in a thread).
fn start_with_server(args: &[&str]) -> (std::process::Child, u16, std::thread::JoinHandle<String>) {
    use std::io::BufRead;
    let mut child = common::launch_cmd().args(args).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut said = String::new();
    let port = loop {
        let mut line = String::new();
        assert!(err.read_line(&mut line).unwrap() > 0, "launch ended before its CAN server said its port:\n{said}");
        said.push_str(&line);
        if let Some(rest) = line.split("over socketcand on ").nth(1) {
            let addr = rest.split_whitespace().next().unwrap().trim_end_matches(',');
            break addr.rsplit(':').next().unwrap().parse::<u16>().unwrap();
        }
    };
    let rest = std::thread::spawn(move || {
        let mut s = said;
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    (child, port, rest)
}

fn live_client(port: u16, dbc: &Path, out: &str, extra: &[&str]) -> serde_json::Value {
    let py = common::python_with_asammdf();
    let script = common::root().join("launch/tests/can/live_client.py");
    let o = Command::new(&py).arg(&script).arg(port.to_string()).arg(dbc).arg(out).args(extra).output().unwrap();
    assert!(o.status.success(), "live_client.py:\n{}", text(&o));
    serde_json::from_slice(o.stdout.trim_ascii()).unwrap()
}

#[test]
fn a_live_client_gets_every_ticks_frames_in_order_in_lockstep_and_a_send_without_permission_is_refused() {
    let _g = common::shared();
    let d = scratch(TAG, "live");
    let net = common::network_file(&d, "net.toml", "cycle = \"udds\"\ninitial_soc_frac = 0.65\n");
    let dbc = d.join("net.dbc");
    assert!(launch(&["dbc", net.to_str().unwrap(), "--out", dbc.to_str().unwrap()]).status.success());
    let run = d.join("run");
    let args =
        ["run", net.to_str().unwrap(), "--duration", "5", "--raster-ms", "1", "--can-server", "0", "--can-wait", "30"];
    let mut args = args.to_vec();
    args.extend(["--out", run.to_str().unwrap(), "-q"]);
    let (mut child, port, err) = start_with_server(&args);
    let asc = d.join("live.asc");
    // an hvc_ecu frame the network file does not allow
    let got = live_client(port, &dbc, asc.to_str().unwrap(), &["--refused", "300"]);
    let status = common::wait_child(&mut child, std::time::Duration::from_secs(60));
    let said = err.join().unwrap();
    assert!(status.success(), "{said}");
    assert_eq!(
        (got["first_tick"].as_u64(), got["last_tick"].as_u64(), got["frames"].as_u64()),
        (Some(0), Some(4999), Some(130_000))
    );
    let s = common::summary(&run).can_server.unwrap();
    assert_eq!((s.clients_count, s.frames_sent, s.frames_dropped, s.rows_missed), (1, 130_000, 0, 0));
    assert_eq!((s.refused_count, s.overrides_count), (1, 0));
    assert!(said.contains("does not let be overridden from CAN ([units.hvc_ecu] can_override = true)"), "{said}");
    assert!(!run.join("can_overrides.csv").exists());
    // what the client got decodes to the record
    check_logs(&[&dbc, &run.join("record.mf4"), Path::new("--asc"), &asc]);
}

#[test]
#[ignore = "long tier, the machine alone: real time"]
fn in_real_time_a_client_gets_1000_frames_a_second_an_allowed_override_is_applied_and_recorded_and_hostile_lines_change_nothing()
 {
    use std::io::{Read, Write};
    let _g = common::alone();
    let d = scratch(TAG, "realtime");
    let net = common::network_file(
        &d,
        "net.toml",
        "cycle = \"udds\"\ninitial_soc_frac = 0.65\n[units.driver]\ncan_override = true\n",
    );
    let dbc = d.join("net.dbc");
    assert!(launch(&["dbc", net.to_str().unwrap(), "--out", dbc.to_str().unwrap()]).status.success());
    let run = d.join("run");
    let n = run.to_str().unwrap();
    let (mut child, port, err) = start_with_server(&[
        "run",
        net.to_str().unwrap(),
        "--realtime",
        "--duration",
        "10",
        "--raster-ms",
        "1",
        "--can-server",
        "0",
        "--can-wait",
        "30",
        "--out",
        n,
        "-q",
    ]);
    // beside the client: 10,000 hostile lines on a connection of their own, while the run goes
    let hostile = std::thread::spawn(move || {
        // once the run goes (it starts when the first client receives: the one below)
        std::thread::sleep(std::time::Duration::from_secs(3));
        let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
        let mut hi = [0u8; 6];
        s.read_exact(&mut hi).unwrap();
        assert_eq!(&hi, b"< hi >");
        s.write_all(b"< open can0 >< rawmode >").unwrap();
        let bad: [&[u8]; 10] = [
            b"< send 100 8 00 00 00 00 00 00 00 00 >",
            b"< send 300 8 00 00 00 00 00 00 00 00 >",
            b"< send 7ff 1 00 >",
            b"< send 200 2 00 11 >",
            b"< bcmmode >",
            b"<<<< >>>>",
            b"\x00\xff\xfe garbage",
            b"< send zz 1 00 >",
            b"< send 12345678901 1 00 >",
            b"< open can1 can2 >",
        ];
        let long = format!("< send {} >", "a ".repeat(300));
        for i in 0..10_000usize {
            let line: &[u8] = if i % 11 == 10 { long.as_bytes() } else { bad[i % 11 % 10] };
            if s.write_all(line).and_then(|_| s.write_all(b"\n")).is_err() {
                break;
            }
            if i % 100 == 0 {
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
        }
        // it reads nothing: a client too slow for its frames, whose queue fills and drops
    });
    let got = live_client(port, &dbc, "-", &["--override", "Driver_1:accel_pedal_frac=0.5", "--at-tick", "5000"]);
    let status = common::wait_child(&mut child, std::time::Duration::from_secs(90));
    let said = err.join().unwrap();
    hostile.join().unwrap();
    assert!(status.success(), "{said}");
    assert_eq!(
        (got["first_tick"].as_u64(), got["last_tick"].as_u64(), got["frames"].as_u64()),
        (Some(0), Some(9999), Some(260_000)),
        "{said}"
    );
    let rate = got["per_message_per_s"].as_f64().unwrap();
    assert!((950.0..1050.0).contains(&rate), "{rate} frames a second of each message");
    assert_eq!(got["override_sent"].as_bool(), Some(true));
    let s = common::summary(&run).can_server.unwrap();
    eprintln!("the client: {got}\nthe server: {s:?}");
    assert_eq!((s.clients_count, s.overrides_count), (2, 1), "{s:?}");
    assert!(s.refused_count + s.malformed_count + s.unsupported_count >= 5_000, "{s:?}");
    // the override: in can_overrides.csv, and in the record at its tick
    let csv = std::fs::read_to_string(run.join("can_overrides.csv")).unwrap();
    let line = csv.lines().find(|l| l.contains(",driver.accel_pedal_frac,")).unwrap_or_else(|| panic!("{csv}"));
    let f: Vec<&str> = line.split(',').collect();
    let (tick, value): (usize, f64) = (f[0].parse().unwrap(), f[2].parse().unwrap());
    assert!((value - 0.5).abs() < 1e-9 && f[3] == "0x200", "{line}");
    let rec = record::mdf::MdfReader::read(&run.join("record.mf4")).unwrap();
    let c = rec.channel("driver.accel_pedal_frac").unwrap().clone();
    assert_eq!(rec.value(&c, tick), value, "the record holds the frame as applied, at tick {tick}");
    assert!(tick >= 5000, "{tick}");
}

#[test]
fn a_can_server_port_in_use_is_refused_before_the_run() {
    let _g = common::shared();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let d = scratch(TAG, "port");
    let o = launch(&[
        "run",
        "networks/udds.toml",
        "--duration",
        "1",
        "--can-server",
        &port,
        "--out",
        d.join("run").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("is another server on that port"), "{}", text(&o));
    assert!(!d.join("run/record.mf4").exists());
    let o = launch(&["run", "networks/udds.toml", "--in-process", "--duration", "1", "--can-server", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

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

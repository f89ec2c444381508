//! XCP beyond the loopback is locked by seed and key: on the address
//! `scripts/two-hosts` gives this machine's end of its veth (10.231.0.1, a
//! real interface's), a run refuses to serve XCP without a secret; with
//! one, a master without the key gets ERR_ACCESS_LOCKED for every
//! calibration and DAQ command and a wrong key ends its session, while
//! pyxcp with the key (scripts/xcp_measure.py --secret) unlocks, samples
//! every tick and calibrates, and only its write reaches the run.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::common;
use common::{launch, root, scratch, text, two_hosts};

/// This machine's end of the second host's veth.
const ADDR: &str = "10.231.0.1";

/// The second host's link, without its agent; down when dropped.
struct Link;

impl Link {
    fn up() -> Link {
        let o = two_hosts(&["up", "--no-agent"]);
        assert!(o.status.success(), "{}", text(&o));
        Link
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        let o = two_hosts(&["down"]);
        assert!(o.status.success() || std::thread::panicking(), "{}", text(&o));
    }
}

fn secret(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    p
}

#[test]
#[ignore = "long tier, scripts/test runs it: the second host's link, on the machine alone"]
fn xcp_off_the_loopback_answers_calibration_and_daq_only_to_the_key() {
    let _g = common::alone();
    let _link = Link::up();
    let d = scratch("xcp_lock", "veth");
    let port = std::net::TcpListener::bind((ADDR, 0)).unwrap().local_addr().unwrap().port();
    let at = format!("{ADDR}:{port}");
    let base = ["run", "networks/udds.toml", "--vehicle", "vehicles/prius-2010.toml", "--raster-ms", "1"];
    // no secret: refused before anything starts
    let o = launch(
        &[&base[..], &["--duration", "1", "--xcp", &at, "-q", "--out", d.join("open").to_str().unwrap()]].concat(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("reaches beyond this machine") && text(&o).contains("--xcp-secret"), "{}", text(&o));
    // a secret others can read is refused too
    let key = secret(&d, "xcp.secret", b"a rig's secret of at least sixteen bytes\n");
    let loose = secret(&d, "loose.secret", b"a rig's secret of at least sixteen bytes\n");
    std::fs::set_permissions(&loose, std::os::unix::fs::PermissionsExt::from_mode(0o644)).unwrap();
    let o = launch(&[&base[..], &["--duration", "1", "--xcp", &at, "--xcp-secret", loose.to_str().unwrap()]].concat());
    assert!(!o.status.success() && text(&o).contains("chmod 600"), "{}", text(&o));
    // locked: a run that holds tick 0 for a DAQ
    let a2l = d.join("udds.a2l");
    let o = launch(&["a2l", "networks/udds.toml", "--xcp", &at, "--out", a2l.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let dir = d.join("run");
    let args = [&base[..], &["--duration", "3", "--xcp", &at, "--xcp-secret", key.to_str().unwrap()]].concat();
    let run = common::launch_cmd()
        .current_dir(root())
        .args(args)
        .args(["--xcp-wait", "60", "--out", dir.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let script = root().join("launch/tests/trust/xcp_locked.py");
    let mut raw = String::new();
    for _ in 0..100 {
        let o = Command::new("python3").arg(&script).args([ADDR, &port.to_string()]).output().unwrap();
        raw = String::from_utf8_lossy(&o.stdout).to_string();
        if o.status.code() != Some(2) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    assert!(raw.contains("CONNECT: RES") && raw.contains("protection: 0x05"), "{raw}");
    let mut refused = 0;
    // the lines between the protection status and the upload: one per command
    for line in raw.lines().skip(2).take_while(|l| !l.starts_with("UPLOAD:")) {
        assert!(line.ends_with("ERR 0x25"), "not ERR_ACCESS_LOCKED: {line}\n{raw}");
        refused += 1;
    }
    assert_eq!(refused, 16, "{raw}");
    assert!(raw.contains("UPLOAD: RES") && raw.contains("GET_SEED: RES"), "{raw}");
    assert!(raw.contains("UNLOCK wrong key: ERR 0x25") && raw.contains("after the wrong key: no answer"), "{raw}");
    // pyxcp without the key, then with a wrong one: refused
    let measure = |extra: &[&str]| {
        let mut c = Command::new(common::venv_python());
        c.current_dir(root()).arg("scripts/xcp_measure.py").args(["--a2l", a2l.to_str().unwrap()]);
        c.args(extra).output().unwrap()
    };
    let o = measure(&["--signals", "sensors.vehicle_speed_mps"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("locked: ") && text(&o).contains("ACCESS_LOCKED"), "{}", text(&o));
    let wrong = secret(&d, "wrong.secret", b"somebody else's secret, sixteen+");
    let o = measure(&["--secret", wrong.to_str().unwrap(), "--signals", "sensors.vehicle_speed_mps"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("refused the key"), "{}", text(&o));
    // with the key: every tick, and the one write
    let out = d.join("daq.csv");
    let o = measure(&[
        "--secret",
        key.to_str().unwrap(),
        "--signals",
        "sensors.tick,sensors.vehicle_speed_mps",
        "--set",
        "mg1_ecu.speed_bandwidth_radps=120",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("unlocked calpag, daq by seed and key") || text(&o).contains("unlocked daq, calpag"),
        "{}",
        text(&o)
    );
    let o = run.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let log = std::fs::read_to_string(dir.join("logs/plant.log")).unwrap();
    assert!(
        log.contains("calibration and DAQ locked (seed and key)") && log.contains("a wrong key from the master at"),
        "{log}"
    );
    let rows = std::fs::read_to_string(&out).unwrap().lines().count() - 1;
    assert_eq!(rows, 3000, "every tick sampled once");
    let m = record::mdf::MdfReader::read(&dir.join("record.mf4")).unwrap();
    let events = record::calibration_events(&m);
    assert_eq!(events.len(), 1, "only the unlocked write: {events:?}");
    assert_eq!((events[0].1.as_str(), events[0].2), ("mg1_ecu.speed_bandwidth_radps", 120.0));
}

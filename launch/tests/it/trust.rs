//! Trust across the wire: an agent on TLS lets in only a launcher with a
//! certificate of the rig's CA (scripts/rig-pki), refuses everyone else
//! before reading anything from them, logs who connected, what they asked
//! and what it started, and keeps serving through hostile traffic. On
//! loopback, with an agent and a CA of the test's own (the two-host tests
//! in remote.rs run their link over TLS too).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common;
use common::{network_file, root, scratch, summary, text};

const TAG: &str = "trust";

fn pki(args: &[&str]) {
    let o = Command::new(root().join("scripts/rig-pki")).args(args).output().unwrap();
    assert!(o.status.success(), "rig-pki {args:?}: {}", text(&o));
}

/// The rig's CA in `dir/rig` with the agent's certificate (for 127.0.0.1),
/// the launcher's and an expired one; another CA in `dir/other` with one.
fn make_pki(dir: &Path) -> (PathBuf, PathBuf) {
    let (rig, other) = (dir.join("rig"), dir.join("other"));
    pki(&["ca", rig.to_str().unwrap()]);
    pki(&["cert", rig.to_str().unwrap(), "agent", "--ip", "127.0.0.1"]);
    pki(&["cert", rig.to_str().unwrap(), "launcher"]);
    pki(&["cert", rig.to_str().unwrap(), "old", "--expired"]);
    pki(&["ca", other.to_str().unwrap()]);
    pki(&["cert", other.to_str().unwrap(), "intruder"]);
    (rig, other)
}

/// An agent of the test's own on TLS at 127.0.0.1, its log in a file.
struct TlsAgent {
    child: Child,
    port: u16,
    log: PathBuf,
    work: PathBuf,
}

impl TlsAgent {
    fn start(dir: &Path, rig: &Path) -> TlsAgent {
        let units = dir.join("units");
        std::fs::create_dir_all(&units).unwrap();
        std::fs::copy(common::unit_binary("mg2_ecu"), units.join("mg2_ecu")).unwrap();
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let (log, work) = (dir.join("agent.log"), dir.join("work"));
        let child = common::launch_cmd()
            .args(["agent", "--listen", &format!("tls/127.0.0.1:{port}")])
            .args(["--ca", rig.join("ca.pem").to_str().unwrap()])
            .args(["--cert", rig.join("agent.pem").to_str().unwrap()])
            .args(["--key", rig.join("agent.key").to_str().unwrap()])
            .arg("--units-dir")
            .arg(&units)
            .arg("--work-dir")
            .arg(&work)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        let a = TlsAgent { child, port, log, work };
        let t0 = Instant::now();
        while !a.log().contains("listening on") {
            assert!(t0.elapsed() < Duration::from_secs(10), "the agent did not listen: {}", a.log());
            std::thread::sleep(Duration::from_millis(50));
        }
        a
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The units it has started: their directories in its work dir.
    fn started(&self) -> usize {
        std::fs::read_dir(&self.work).map(|d| d.count()).unwrap_or(0)
    }

    fn alive(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }
}

impl Drop for TlsAgent {
    fn drop(&mut self) {
        common::kill(self.child.id(), nix::sys::signal::Signal::SIGTERM);
        let _ = self.child.wait();
    }
}

/// A lockstep network with mg2_ecu on the agent at `port`, the launcher's
/// side given by `host` (the lines after `endpoint`).
fn net(dir: &Path, name: &str, scheme: &str, port: u16, host: &str) -> PathBuf {
    network_file(
        dir,
        name,
        &format!(
            "cycle = \"udds\"\ninitial_soc_frac = 0.65\nraster_ms = 10\n[hosts.lo]\nendpoint = \"{scheme}/127.0.0.1:{port}\"\n{host}\n\
             [units.mg2_ecu]\nhost = \"lo\"\n"
        ),
    )
}

fn tls_host(pki: &Path, ca: &Path, name: &str) -> String {
    format!(
        "ca = \"{}\"\ncertificate = \"{}\"\nkey = \"{}\"",
        ca.join("ca.pem").display(),
        pki.join(format!("{name}.pem")).display(),
        pki.join(format!("{name}.key")).display()
    )
}

#[test]
#[ignore = "long tier, scripts/test runs it: the remote gateway, on the machine alone"]
fn the_agent_lets_in_only_a_launcher_with_a_certificate_of_the_rigs_ca() {
    let _g = common::alone();
    let d = scratch(TAG, "refused");
    let (rig, other) = make_pki(&d);
    let mut agent = TlsAgent::start(&d, &rig);
    // a certificate of another CA, an expired one, plaintext: the launcher
    // gets no further than the handshake, and nothing starts
    for (i, (what, scheme, host, agent_says)) in [
        ("another CA's certificate", "tls", tls_host(&other, &rig, "intruder"), "UnknownIssuer"),
        ("an expired certificate", "tls", tls_host(&rig, &rig, "old"), "certificate expired"),
        ("plaintext", "tcp", "insecure = true".to_string(), "InvalidContentType"),
    ]
    .into_iter()
    .enumerate()
    {
        let before = agent.log();
        let n = net(&d, &format!("bad-{i}.toml"), scheme, agent.port, &host);
        let out = d.join(format!("o-{i}"));
        let o = common::launch(&["run", n.to_str().unwrap(), "--duration", "1", "-q", "--out", out.to_str().unwrap()]);
        let t = text(&o);
        assert!(!o.status.success(), "{what}: {t}");
        assert!(t.contains("cannot reach host `lo`"), "{what}: {t}");
        if scheme == "tcp" {
            assert!(t.contains("is plaintext (insecure = true)"), "the launcher warns: {t}");
        }
        common::wait_for(&format!("the agent's refusal of {what}"), Duration::from_secs(5), || {
            agent.log()[before.len()..].contains(agent_says)
        });
        let log = agent.log();
        let new = &log[before.len()..];
        assert!(new.contains("refused a TLS client before reading anything from it"), "{what}: {new}");
        assert!(!new.contains("connected:") && !new.contains("asks to start"), "{what}: {new}");
        assert_eq!(agent.started(), 0, "{what}: {new}");
    }
    // no certificate at all: the agent sends nothing back but the refusal
    let before = agent.log();
    let o = Command::new("python3")
        .arg(root().join("launch/tests/trust/hostile.py"))
        .args(["nocert", "127.0.0.1", &agent.port.to_string(), rig.join("ca.pem").to_str().unwrap()])
        .output()
        .unwrap();
    let got = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(got.contains("CERTIFICATE_REQUIRED") || got.contains("closed without a byte"), "{got} {}", text(&o));
    common::wait_for("the agent's refusal of no certificate", Duration::from_secs(5), || {
        agent.log()[before.len()..].contains("peer sent no certificates")
    });
    // the launcher with the rig's certificate gets in, and the agent says who it was
    let n = net(&d, "good.toml", "tls", agent.port, &tls_host(&rig, &rig, "launcher"));
    let out = d.join("good");
    let o = common::launch(&["run", n.to_str().unwrap(), "--duration", "2", "-q", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}\n{}", text(&o), agent.log());
    assert_eq!(summary(&out).ticks, 2000);
    let log = agent.log();
    let who = log.lines().find(|l| l.contains("connected: tls/127.0.0.1:")).expect("who connected");
    assert!(who.contains("certificate CN=launcher"), "{log}");
    assert!(
        log.contains("(certificate CN=launcher") && log.contains("asks to start mg2_ecu (binary `mg2_ecu`"),
        "{log}"
    );
    assert!(log.lines().any(|l| l.contains("started ") && l.contains("mg2_ecu as pid") && l.contains("CN=launcher")));
    assert!(agent.alive());
}

#[test]
#[ignore = "long tier, scripts/test runs it: the remote gateway, on the machine alone"]
fn ten_thousand_hostile_packets_leave_the_agent_serving() {
    let _g = common::alone();
    let d = scratch(TAG, "hostile");
    let (rig, _) = make_pki(&d);
    let mut agent = TlsAgent::start(&d, &rig);
    let mut flood = Command::new("python3")
        .arg(root().join("launch/tests/trust/hostile.py"))
        .args(["flood", "127.0.0.1", &agent.port.to_string()])
        .args([rig.join("ca.pem"), rig.join("launcher.pem"), rig.join("launcher.key")])
        .arg("10000")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let mut counts = String::new();
    BufReader::new(flood.stdout.as_mut().unwrap()).read_line(&mut counts).unwrap();
    let flooded = t0.elapsed();
    let c: serde_json::Value = serde_json::from_str(&counts).unwrap_or_else(|_| panic!("the flood: {counts:?}"));
    assert!(c["packets"].as_u64().unwrap() >= 10_000, "{c}");
    eprintln!("hostile: {c} in {flooded:?}");
    // with its half-open connections still held, a launcher of the rig's gets served
    let n = net(&d, "good.toml", "tls", agent.port, &tls_host(&rig, &rig, "launcher"));
    let out = d.join("good");
    let t1 = Instant::now();
    let o = common::launch(&["run", n.to_str().unwrap(), "--duration", "2", "-q", "--out", out.to_str().unwrap()]);
    eprintln!("served a launcher {:?} after the flood", t1.elapsed());
    assert!(o.status.success(), "{}\n{}", text(&o), agent.log());
    assert_eq!(summary(&out).ticks, 2000);
    flood.stdin.take().unwrap().write_all(b"").unwrap();
    assert!(flood.wait().unwrap().success());
    assert!(agent.alive(), "{}", agent.log());
    let log = agent.log();
    let refused = log.matches("refused a TLS client").count();
    eprintln!("the agent refused {refused} TLS handshakes");
    // each connection that failed its handshake: random bytes, no certificate
    assert!(refused >= 20, "{log}");
    assert!(log.contains("InvalidContentType") && log.contains("peer sent no certificates"), "{log}");
    // the garbage inside valid TLS started nothing: one unit, the launcher's
    assert_eq!(log.matches("asks to start").count(), 1, "{log}");
}

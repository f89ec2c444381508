//! A unit on another host, over zenoh: the second host is the one
//! `scripts/two-hosts` makes on this machine (its own network namespace,
//! reached over a veth pair at addresses the script assigns; its own
//! /dev/shm and iceoryx2 root, so nothing passes through shared memory),
//! with `launch agent` started there by `scripts/two-hosts up`. The tests
//! own the set-up: each brings it up and down, one at a time.
//!
//! The agent's refusals and where it binds are tested on loopback, with an
//! agent of the test's own.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use record::mdf::{MdfFile, MdfReader};
use remote::wire::{Refusal, StartReply, StartRequest, WIRE_VERSION};

use crate::common;
use common::{launch, network_file, root, scratch, summary, text, two_hosts};

const TAG: &str = "remote";

/// The second host, its agent started (the test build's units); down when dropped.
struct Hosts;

impl Hosts {
    fn up() -> Hosts {
        let o = two_hosts(&["up"]);
        assert!(o.status.success(), "{}", text(&o));
        Hosts
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // the link back, whatever the test did to it
        let _ = Command::new("ip").args(["link", "set", "hev-a0", "up"]).status();
        let o = two_hosts(&["down"]);
        assert!(o.status.success() || std::thread::panicking(), "{}", text(&o));
    }
}

fn mdf(dir: &Path) -> MdfFile {
    MdfReader::read(&dir.join("record.mf4")).unwrap()
}

fn signal(m: &MdfFile, name: &str) -> Vec<f64> {
    let c = m.channel(name).unwrap_or_else(|| panic!("no channel {name}")).clone();
    (0..m.records()).map(|i| m.value(&c, i)).collect()
}

/// What the second host has of runs: hev_ files in its /dev/shm and
/// iceoryx2 root, and processes other than its agent.
fn on_second_host() -> String {
    let o = two_hosts(&["run", "find", "/dev/shm", "/tmp/hev-b", "-name", "hev_*"]);
    let mut left = String::from_utf8_lossy(&o.stdout).trim().to_string();
    let pids = Command::new("ip").args(["netns", "pids", "hev-b"]).output().unwrap();
    for pid in String::from_utf8_lossy(&pids.stdout).split_whitespace() {
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if !cmd.contains("agent --listen") && !cmd.is_empty() {
            left.push_str(&format!("\npid {pid}: {cmd}"));
        }
    }
    left.trim().to_string()
}

/// Waits until the second host has nothing of a run left.
fn second_host_clean(within: Duration) -> Result<(), String> {
    let t0 = Instant::now();
    loop {
        let left = on_second_host();
        if left.is_empty() {
            return Ok(());
        }
        if t0.elapsed() > within {
            return Err(left);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn prefix_of(dir: &Path) -> String {
    transport::run::RunFile::load(&dir.join("run.toml")).unwrap().iceoryx_prefix
}

fn link(up: bool) {
    let s = Command::new("ip").args(["link", "set", "hev-a0", if up { "up" } else { "down" }]).status().unwrap();
    assert!(s.success());
}

#[test]
#[ignore = "long tier, scripts/test runs it: a second host"]
fn mg2_ecu_on_the_second_host_gives_the_single_host_record_bit_for_bit() {
    let _g = common::alone();
    let _h = Hosts::up();
    let d = scratch(TAG, "lockstep");
    let (net, one) = (d.join("net"), d.join("one"));
    let common = ["--duration", "20", "--raster-ms", "1", "-q"];
    let mut a = vec!["run", "networks/udds-remote-mg2.toml", "--out", net.to_str().unwrap()];
    a.extend(common);
    let o = launch(&a);
    assert!(o.status.success(), "{}", text(&o));
    let mut b = vec!["run", "networks/udds.toml", "--in-process", "--out", one.to_str().unwrap()];
    b.extend(common);
    let o2 = launch(&b);
    assert!(o2.status.success(), "{}", text(&o2));
    let (x, y) = (mdf(&net), mdf(&one));
    assert!(x.finished && y.finished);
    assert_eq!(x.channels, y.channels);
    assert_eq!(x.records(), 20_000);
    if x.data != y.data {
        let i = (0..x.records()).find(|&i| x.record(i) != y.record(i)).unwrap();
        panic!("the remote run's record differs from the single host's first at record {i}");
    }
    // mg2_ecu really ran there: its stand-in here says where, the agent's log what it started
    let log = std::fs::read_to_string(net.join("logs/mg2_ecu.log")).unwrap();
    assert!(log.contains("started on host `b` (tls/10.231.0.2:7447)"), "{log}");
    // the agent logs the end once it has removed the unit's resources, which
    // may be after the launcher has its exit status and is gone
    let agent = || std::fs::read_to_string("/run/hev-two-hosts/agent.log").unwrap();
    assert!(agent().contains("mg2_ecu as pid"), "{}", agent());
    common::wait_for("the agent's log of mg2_ecu's end", Duration::from_secs(10), || {
        agent().contains("ended (exit status: 0)")
    });
    let s = summary(&net);
    assert_eq!(s.mode, "lockstep");
    // nothing left on either host
    assert!(common::leftovers(&prefix_of(&net)).is_empty(), "{:?}", common::leftovers(&prefix_of(&net)));
    second_host_clean(Duration::from_secs(5)).unwrap();
}

#[test]
#[ignore = "long tier, scripts/test runs it: a second host"]
fn a_remote_build_of_another_interface_is_refused_before_tick_0_and_named() {
    let _g = common::alone();
    let alt = common::alt_build("mg2_ecu_other_interface");
    // into the agent's units dir, under a name of its own
    let units = Path::new(env!("CARGO_BIN_EXE_launch")).parent().unwrap().to_path_buf();
    let name = format!("mg2_ecu-alt-test-{}", std::process::id());
    std::fs::copy(&alt, units.join(&name)).unwrap();
    // removed however the test ends
    struct Copied(PathBuf);
    impl Drop for Copied {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
    let _copied = Copied(units.join(&name));
    let _h = Hosts::up();
    let d = scratch(TAG, "refused");
    let net = realtime_remote(&d, "");
    let body = std::fs::read_to_string(&net)
        .unwrap()
        .replace("host = \"b\"\n", &format!("host = \"b\"\nbinary = \"{name}\"\n"));
    std::fs::write(&net, body).unwrap();
    let out = d.join("o");
    let t0 = Instant::now();
    let o = launch(&["run", net.to_str().unwrap(), "--duration", "5", "-q", "--out", out.to_str().unwrap()]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("refusing mg2_ecu") && t.contains("interface hash") && t.contains(&name), "{t}");
    assert!(t.contains("frames that differ: mg2"), "{t}");
    assert!(t0.elapsed() < Duration::from_secs(20), "{:?}", t0.elapsed());
    assert!(common::leftovers(&prefix_of(&out)).is_empty());
    second_host_clean(Duration::from_secs(5)).unwrap();
}

/// The launcher's side of the link to the second host: the rig's CA and
/// this host's certificate, which `scripts/two-hosts up` makes.
const TWO_HOSTS_PKI: &str = "ca = \"/run/hev-two-hosts/pki/ca.pem\"\ncertificate = \"/run/hev-two-hosts/pki/a.pem\"\n\
                             key = \"/run/hev-two-hosts/pki/a.key\"\n";

/// A real-time network of the seed vehicle on a drive that moves from the
/// first second, mg2_ecu on the second host.
fn realtime_remote(dir: &Path, extra: &str) -> PathBuf {
    std::fs::write(dir.join("drive.csv"), "time_s,speed_mph\n0,0\n0.5,0\n3.5,20\n30,20\n").unwrap();
    let cpus: String = ["plant", "driver", "hvc_ecu", "engine_ecu", "mg1_ecu"]
        .iter()
        .map(|u| format!("[units.{u}]\ncpus = [0]\n"))
        .collect();
    network_file(
        dir,
        "net.toml",
        &format!(
            "cycle = \"drive.csv\"\ninitial_soc_frac = 0.65\nraster_ms = 1\n{extra}\n[wait]\nspin_us = 100\n{cpus}\
             [hosts.b]\nendpoint = \"tls/10.231.0.2:7447\"\n{TWO_HOSTS_PKI}[units.mg2_ecu]\nhost = \"b\"\n"
        ),
    )
}

/// Starts `launch run NET --out OUT ARGS...` in the background.
fn start_run(net: &Path, out: &Path, args: &[&str]) -> Child {
    common::launch_cmd()
        .current_dir(root())
        .args(["run", net.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the run in `out` records.
fn wait_ticking(out: &Path, limit: Duration) {
    let t0 = Instant::now();
    while out.join("record.mf4").metadata().map(|m| m.len() < 400_000).unwrap_or(true) {
        assert!(t0.elapsed() < limit, "the run did not start ticking within {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
#[ignore = "long tier, scripts/test runs it: a second host"]
fn cutting_the_link_in_real_time_loses_mg2_ecu_holds_its_safe_state_and_it_rejoins() {
    let _g = common::alone();
    let _h = Hosts::up();
    let d = scratch(TAG, "cut-realtime");
    let net = realtime_remote(&d, "mode = \"realtime\"");
    let out = d.join("o");
    let child = start_run(&net, &out, &["--duration", "8"]);
    wait_ticking(&out, Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(1500));
    link(false);
    std::thread::sleep(Duration::from_millis(200));
    link(true);
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&out);
    let rt = s.realtime.as_ref().unwrap();
    let ev = |what: &str| -> Vec<u64> {
        rt.events.iter().filter(|e| e.unit == "mg2_ecu" && e.event == what).map(|e| e.tick).collect()
    };
    let (lost, back) = (ev("lost"), ev("rejoined"));
    assert!(!lost.is_empty() && lost.len() == back.len(), "{:?}", rt.events);
    // the cut: about 200 ticks without mg2_ecu (TCP resends within its lease), lost, back
    assert!(rt.units["mg2_ecu"].lost_ticks >= 100, "{:?}", rt.units["mg2_ecu"]);
    let m = mdf(&out);
    let (fresh, cmd, iq) = (signal(&m, "mg2.tick"), signal(&m, "mg2.torque_cmd_nm"), signal(&m, "mg2.q_current_ref_a"));
    let lost_bits = signal(&m, "sensors.net_lost_units_bits");
    for (l, b) in lost.iter().zip(&back) {
        let (l, b) = (*l as usize, *b as usize);
        assert!(b > l);
        // lost after 20 missed deadlines of its own (the plant held its last frame
        // meanwhile; a tick the plant was late or most others missed too is
        // nobody's miss, so more ticks on this VM when it is loaded: 36 seen)
        let last = (0..l).rev().find(|&k| k > 0 && fresh[k] != fresh[k - 1]).unwrap();
        assert!((18..=60).contains(&(l - last)), "lost at tick {l}, its last frame at {last}");
        // the safe state: zero current and torque from the loss to the rejoin, flagged
        for k in l..b {
            assert_eq!((cmd[k], iq[k]), (0.0, 0.0), "tick {k}");
            assert_eq!(lost_bits[k + 1] as u32 & 16, 16, "tick {k}");
        }
        assert_eq!(lost_bits[b + 1] as u32 & 16, 0, "rejoined at {b}");
    }
    // and driving again after the rejoin
    assert!(cmd[m.records() - 1] != 0.0);
    second_host_clean(Duration::from_secs(5)).unwrap();
}

#[test]
#[ignore = "long tier, scripts/test runs it: a second host"]
fn cutting_the_link_in_lockstep_ends_the_run_naming_host_and_unit_and_leaves_nothing() {
    let _g = common::alone();
    let _h = Hosts::up();
    let d = scratch(TAG, "cut-lockstep");
    let net = realtime_remote(&d, "");
    let out = d.join("o");
    let mut child = start_run(&net, &out, &["--duration", "600", "--hold-end"]);
    wait_ticking(&out, Duration::from_secs(20));
    link(false);
    let cut = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(cut.elapsed() < Duration::from_secs(30), "the run went on after the cut");
        std::thread::sleep(Duration::from_millis(50));
    };
    let ended = cut.elapsed();
    link(true);
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert_eq!(status.code(), Some(1), "{t}");
    // within the stall timeout (10 s), naming the host and the unit
    assert!(ended < Duration::from_secs(10), "ended {ended:?} after the cut: {t}");
    assert!(t.contains("mg2_ecu") && t.contains("lost the link to host `b` (tls/10.231.0.2:7447)"), "{t}");
    assert!(common::leftovers(&prefix_of(&out)).is_empty(), "{:?}", common::leftovers(&prefix_of(&out)));
    // the agent stopped the unit when the launcher's side went silent
    second_host_clean(Duration::from_secs(10)).unwrap();
    let agent = std::fs::read_to_string("/run/hev-two-hosts/agent.log").unwrap();
    assert!(agent.contains("stopping mg2_ecu") && agent.contains("its launcher's side of the link is gone"), "{agent}");
}

/// An agent of the test's own on loopback, its units dir `units`.
struct LoopAgent {
    child: Child,
    port: u16,
}

impl LoopAgent {
    fn start(units: &Path, work: &Path) -> LoopAgent {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let child = common::launch_cmd()
            .args(["agent", "--listen", &format!("tcp/127.0.0.1:{port}"), "--insecure", "--units-dir"])
            .arg(units)
            .arg("--work-dir")
            .arg(work)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(t0.elapsed() < Duration::from_secs(10), "the agent did not listen");
            std::thread::sleep(Duration::from_millis(50));
        }
        LoopAgent { child, port }
    }
}

impl Drop for LoopAgent {
    fn drop(&mut self) {
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(self.child.id() as i32),
            nix::sys::signal::Signal::SIGTERM,
        );
        let _ = self.child.wait();
    }
}

/// The inet sockets a process holds: (protocol, local address, state).
fn sockets_of(pid: u32) -> Vec<(String, String, String)> {
    let inodes: Vec<String> = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .filter_map(|l| l.to_string_lossy().strip_prefix("socket:[")?.strip_suffix(']').map(String::from))
        .collect();
    let mut out = Vec::new();
    for proto in ["tcp", "tcp6", "udp", "udp6"] {
        let table = std::fs::read_to_string(format!("/proc/{pid}/net/{proto}")).unwrap_or_default();
        for line in table.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() > 9 && inodes.iter().any(|i| i == f[9]) {
                out.push((proto.to_string(), f[1].to_string(), f[3].to_string()));
            }
        }
    }
    out
}

#[test]
#[ignore = "long tier, scripts/test runs it: the remote gateway, on the machine alone"]
fn the_agent_starts_only_its_units_for_its_network_and_binds_only_where_told() {
    let _g = common::alone();
    let d = scratch(TAG, "agent");
    let units = d.join("units");
    std::fs::create_dir_all(&units).unwrap();
    std::fs::copy(common::unit_binary("mg2_ecu"), units.join("mg2_ecu")).unwrap();
    let outside = d.join("evil");
    std::fs::write(&outside, "#!/bin/sh\ntouch /tmp/evil-ran\n").unwrap();
    std::fs::set_permissions(&outside, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let agent = LoopAgent::start(&units, &d.join("work"));
    // it listens on that address and port, and nowhere else (no scouting, no other port)
    let socks = sockets_of(agent.child.id());
    let port_hex = format!("{:04X}", agent.port);
    let listening: Vec<_> = socks.iter().filter(|(p, _, st)| p.starts_with("tcp") && st == "0A").collect();
    assert_eq!(listening.len(), 1, "{socks:?}");
    assert_eq!(listening[0].1, format!("0100007F:{port_hex}"), "{socks:?}");
    assert!(!socks.iter().any(|(p, _, _)| p.starts_with("udp")), "{socks:?}");

    let ep = format!("tcp/127.0.0.1:{}", agent.port);
    let session = remote::link::client_session("test", &ep, &remote::link::LinkSecurity::Insecure).unwrap();
    let ok = StartRequest {
        wire_version: WIRE_VERSION,
        interface_hash: bus::INTERFACE_HASH,
        prefix: "hev_1_0_test_".into(),
        unit: "mg2_ecu".into(),
        binary: "mg2_ecu".into(),
        args: vec![],
        run_toml: String::new(),
        vehicle_toml: String::new(),
        cycle_csv: None,
        restart: false,
    };
    let refused = |req: StartRequest| -> (Refusal, String) {
        match remote::link::request_start(&session, &req).unwrap() {
            StartReply::Refused { why, message } => (why, message),
            other => panic!("started: {other:?} for {req:?}"),
        }
    };
    for (binary, want) in [
        ("../evil", "is not a file of the units dir"),
        (outside.to_str().unwrap(), "is not a file of the units dir"),
        ("/bin/sh", "is not a file of the units dir"),
        ("sh", "not found in the units dir"),
    ] {
        let (why, msg) = refused(StartRequest { binary: binary.into(), ..ok.clone() });
        assert_eq!(why, Refusal::Input);
        assert!(msg.contains(want), "{binary}: {msg}");
    }
    for unit in ["abs_ecu", "plant", ""] {
        let (why, msg) = refused(StartRequest { unit: unit.into(), ..ok.clone() });
        assert!(why == Refusal::Input && msg.contains("unknown unit"), "{unit}: {msg}");
    }
    let (why, msg) = refused(StartRequest { interface_hash: bus::INTERFACE_HASH ^ 1, ..ok.clone() });
    assert!(why == Refusal::Interface && msg.contains("a launcher of another network"), "{msg}");
    let (why, msg) = refused(StartRequest { wire_version: WIRE_VERSION + 1, ..ok.clone() });
    assert!(why == Refusal::Interface && msg.contains("wire version"), "{msg}");
    // a good request with a broken run file: refused, named, nothing started
    let (_, msg) = refused(ok.clone());
    assert!(msg.contains("the launcher's run file"), "{msg}");
    assert!(!Path::new("/tmp/evil-ran").exists());
    let _ = session.close();
}

#[test]
#[ignore = "long tier, scripts/test runs it: the remote gateway, on the machine alone"]
fn the_agent_refuses_bad_arguments_and_a_network_file_a_remote_binary_path() {
    let _g = common::alone();
    let d = scratch(TAG, "args");
    let work = d.join("work");
    for (args, want) in [
        (vec!["agent", "--listen", "10.0.0.1:7447", "--units-dir", "."], "tls/ADDRESS:PORT"),
        (vec!["agent", "--listen", "tcp/127.0.0.1:7447", "--insecure", "--units-dir", "/no/such/dir"], "/no/such/dir"),
        (vec!["agent", "--listen", "tcp/127.0.0.1:7447", "--units-dir", "."], "or give --insecure"),
        (vec!["agent", "--listen", "tls/127.0.0.1:7447", "--units-dir", "."], "give --ca, --cert and --key"),
    ] {
        let mut args = args.clone();
        args.extend(["--work-dir", work.to_str().unwrap()]);
        let o = launch(&args);
        assert!(!work.exists(), "a refused agent leaves no work dir");
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains(want), "{}", text(&o));
    }
    for (body, want) in [
        ("[units.mg2_ecu]\nhost = \"c\"\n[hosts.b]\nendpoint = \"tls/10.231.0.2:7447\"\n", "no [hosts.c]"),
        (
            "[units.mg2_ecu]\nhost = \"b\"\nbinary = \"../../bin/sh\"\n[hosts.b]\nendpoint = \"tcp/10.231.0.2:7447\"\ninsecure = true\n",
            "its agent's units dir",
        ),
        (
            "[units.plant]\nhost = \"b\"\n[hosts.b]\nendpoint = \"tcp/10.231.0.2:7447\"\ninsecure = true\n",
            "the plant runs on the launcher's host",
        ),
        ("[units.mg2_ecu]\nhost = \"b\"\n[hosts.b]\nendpoint = \"10.231.0.2\"\n", "tls/ADDRESS:PORT"),
        (
            "[units.mg2_ecu]\nhost = \"b\"\n[hosts.b]\nendpoint = \"tcp/10.231.0.2:7447\"\n",
            "is plaintext, which anyone on that network can read and forge",
        ),
        (
            "[units.mg2_ecu]\nhost = \"b\"\n[hosts.b]\nendpoint = \"tls/10.231.0.2:7447\"\nca = \"ca.pem\"\n",
            "give the rig's ca, this side's certificate and its key",
        ),
    ] {
        let net = network_file(&d, "bad.toml", &format!("cycle = \"udds\"\ninitial_soc_frac = 0.65\n{body}"));
        let o =
            launch(&["run", net.to_str().unwrap(), "--duration", "1", "-q", "--out", d.join("o").to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains(want), "{body}: {}", text(&o));
    }
}

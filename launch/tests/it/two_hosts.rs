//! `scripts/two-hosts`: a second host on this machine that is really apart
//! from the first: its own network namespace, reached only over the veth
//! pair the script made (addresses it assigned itself), and its own
//! /dev/shm and iceoryx2 root, so nothing passes through shared memory; up
//! and down are idempotent. (The test owns the set-up: it brings it down
//! at the end.)

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{Read, Write};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use crate::common;

use common::{root, text, two_hosts};

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", text(o));
}

#[test]
#[ignore = "long tier, scripts/test runs it: a second host"]
fn the_second_host_shares_no_memory_and_talks_over_its_veth() {
    let _g = common::alone();
    ok(&two_hosts(&["up", "--no-agent"]));
    ok(&two_hosts(&["up", "--no-agent"]));
    ok(&two_hosts(&["status"]));
    // shared memory and the iceoryx2 root: each side sees only its own
    let here = format!("/dev/shm/hev-two-hosts-test-{}", std::process::id());
    std::fs::write(&here, "a").unwrap();
    let o = two_hosts(&["run", "sh", "-c", "ls -a /dev/shm /tmp/hev-b; touch /dev/shm/hev-from-b"]);
    ok(&o);
    let listing = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(!listing.contains("hev-two-hosts-test"), "the second host sees this one's /dev/shm: {listing}");
    assert!(!std::path::Path::new("/dev/shm/hev-from-b").exists(), "this host sees the second's /dev/shm");
    std::fs::remove_file(&here).unwrap();
    // the network: this host reaches the second only at the address the script gave it
    let mut server = Command::new(root().join("scripts/two-hosts"))
        .args(["run", "python3", "-c"])
        .arg(
            "import socket\ns = socket.socket()\ns.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)\n\
             s.bind(('10.231.0.2', 47611))\ns.listen(1)\nprint('ready', flush=True)\n\
             c, _ = s.accept()\nc.sendall(c.recv(64)[::-1])\nc.close()",
        )
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut ready = [0u8; 6];
    server.stdout.as_mut().unwrap().read_exact(&mut ready).unwrap();
    let mut c = std::net::TcpStream::connect_timeout(&"10.231.0.2:47611".parse().unwrap(), Duration::from_secs(5))
        .expect("the second host over the veth");
    c.write_all(b"hello").unwrap();
    let mut back = String::new();
    c.read_to_string(&mut back).unwrap();
    assert_eq!(back, "olleh");
    assert!(server.wait().unwrap().success());
    assert!(
        std::net::TcpStream::connect_timeout(&"127.0.0.1:47611".parse().unwrap(), Duration::from_millis(300)).is_err(),
        "the second host's port is not on this host's loopback"
    );
    ok(&two_hosts(&["down"]));
    ok(&two_hosts(&["down"]));
    assert_eq!(two_hosts(&["status"]).status.code(), Some(1));
    assert!(!Command::new("ip").args(["link", "show", "hev-a0"]).output().unwrap().status.success());
    assert_eq!(two_hosts(&["run", "true"]).status.code(), Some(2), "run needs it up");
}

//! The remote gateway's two binaries' command lines: help, and bad input
//! refused with a reason and status 2, never a hang (and building this test
//! builds them, next to `launch`, where the launcher and `launch agent`
//! look for them).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn run(bin: &str, args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(bin).args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned() + &String::from_utf8_lossy(&o.stdout))
}

#[test]
fn the_agent_and_the_stand_in_say_what_they_need() {
    let (agent, unit) = (env!("CARGO_BIN_EXE_remote_agent"), env!("CARGO_BIN_EXE_remote_unit"));
    let (c, t) = run(agent, &["--help"]);
    assert!(c == Some(0) && t.contains("--listen") && t.contains("--units-dir"), "{t}");
    let (c, t) = run(agent, &[]);
    assert!(c == Some(2) && t.contains("--listen"), "{t}");
    let (c, t) = run(agent, &["--listen", "10.0.0.1:7447", "--units-dir", "/no/such/dir"]);
    assert!(c == Some(2) && t.contains("/no/such/dir"), "{t}");
    let (c, t) = run(unit, &["--help"]);
    assert!(c == Some(0) && t.contains("--endpoint") && t.contains("ping"), "{t}");
    let (c, t) = run(unit, &["--host", "b"]);
    assert!(c == Some(2) && t.contains("--endpoint"), "{t}");
    let (c, t) = run(unit, &["ping", "--host", "b", "--endpoint", "udp/10.0.0.1:1"]);
    assert!(c == Some(2) && t.contains("tls/ADDRESS:PORT"), "{t}");
    let (c, t) = run(unit, &["ping", "--host", "b", "--endpoint", "tcp/127.0.0.1:9"]);
    assert!(c == Some(2) && t.contains("is plaintext") && t.contains("--insecure"), "{t}");
    let (c, t) = run(agent, &["--listen", "tls/127.0.0.1:7447", "--units-dir", "/tmp"]);
    assert!(c == Some(2) && t.contains("--ca"), "TLS needs its files: {t}");
    let (c, t) = run(unit, &["ping", "--host", "b", "--endpoint", "tcp/127.0.0.1:9", "--insecure", "--cpus", "x"]);
    assert!(c == Some(2) && t.contains("--cpus"), "{t}");
}

//! The baselines that bound the network's latency: a ping-pong on two
//! atomics between two threads (the floor: a cache-line round trip), a
//! bare iceoryx2 ping-pong between two processes with the network's wait
//! strategy, and a Unix datagram socket ping-pong between two processes.

use std::path::Path;
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use transport::port::{Inbox, Outbox};
use transport::run::WaitStrategy;
use transport::service::{Topic, config, listener, node, notifier, notify};
use transport::wait::{Waited, wait_until};
use transport::{Ipc, NetError};

use super::measure::{Layout, WARMUP, warmup};
use crate::failure::Failure;
use crate::supervise::child::{Child, Spawn};

/// Ping-pong on two atomics with busy-spin, between two threads.
pub fn atomics(layout: Layout, samples: usize, budget: Duration) -> Result<Vec<u64>, Failure> {
    atomics_inner(layout, samples, budget).map_err(Failure::Input)
}

fn atomics_inner(layout: Layout, samples: usize, budget: Duration) -> Result<Vec<u64>, String> {
    let (a, b) = layout.ends(&transport::clock::available_cpus()).map_err(|e| e.to_string())?;
    let ping = Arc::new(AtomicU64::new(0));
    let pong = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let (p2, q2, s2) = (Arc::clone(&ping), Arc::clone(&pong), Arc::clone(&stop));
    let peer = std::thread::spawn(move || -> Result<(), String> {
        transport::clock::pin(&b).map_err(|e| e.to_string())?;
        let mut last = 0;
        while !s2.load(Ordering::Relaxed) {
            let v = p2.load(Ordering::Acquire);
            if v != last {
                last = v;
                q2.store(v, Ordering::Release);
            } else {
                std::hint::spin_loop();
            }
        }
        Ok(())
    });
    let me = std::thread::spawn(move || -> Result<Vec<u64>, String> {
        transport::clock::pin(&a).map_err(|e| e.to_string())?;
        let t0 = Instant::now();
        let mut out = Vec::with_capacity(samples);
        'outer: for seq in 1..=(samples + WARMUP) as u64 {
            let start = Instant::now();
            ping.store(seq, Ordering::Release);
            let mut n = 0u32;
            while pong.load(Ordering::Acquire) != seq {
                std::hint::spin_loop();
                n = n.wrapping_add(1);
                if n.is_multiple_of(1024) && t0.elapsed() > budget {
                    break 'outer;
                }
            }
            // the first samples warm up (dropped below)
            out.push(start.elapsed().as_nanos() as u64);
            if t0.elapsed() > budget {
                break;
            }
        }
        stop.store(true, Ordering::Relaxed);
        let w = warmup(out.len(), samples);
        out.drain(..w);
        Ok(out)
    });
    let r = me.join().map_err(|_| "the ping thread panicked".to_string())?;
    peer.join().map_err(|_| "the pong thread panicked".to_string())??;
    r
}

/// Starts `launch bench-peer ARGS --cpus CPUS` and waits for its `ready`.
fn spawn_peer(args: &[String], cpus: &[usize]) -> Result<Child, Failure> {
    let me = std::env::current_exe().context("finding the launcher's own executable")?;
    let cpus = cpus.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(",");
    let mut argv = vec!["bench-peer".to_string()];
    argv.extend(args.iter().cloned());
    argv.extend(["--cpus".to_string(), cpus]);
    let spawn = Spawn {
        name: "the ping-pong peer",
        binary: &me,
        args: argv,
        log: None,
        stdout: Stdio::piped(),
        env: Vec::new(),
    };
    let mut child = Child::spawn(spawn)?;
    let ready = child.stdout_lines().map(|rx| rx.recv_timeout(Duration::from_secs(10)));
    match ready {
        Some(Ok(l)) if l.trim() == "ready" => Ok(child),
        other => {
            child.kill();
            Err(Failure::runtime(format!("the ping-pong peer did not start: {other:?}")))
        }
    }
}

/// The peer ends by itself after the last ping; stopped if it does not.
fn end_peer(mut child: Child) {
    if child.wait_for(Duration::from_secs(2)).is_none() {
        child.kill();
    }
}

const IOX_END: u64 = u64::MAX;
const PING: Topic<u64> = Topic::new("ping", 0, "u64");
const PONG: Topic<u64> = Topic::new("pong", 0, "u64");

/// A bare iceoryx2 ping-pong between this process and a peer process, with
/// a wait strategy.
pub fn iceoryx2(layout: Layout, wait: WaitStrategy, samples: usize, budget: Duration) -> Result<Vec<u64>, Failure> {
    let (a, b) = layout.ends(&transport::clock::available_cpus()).map_err(Failure::input)?;
    let held = crate::iox_root::hold()?;
    let root = held.path().to_path_buf();
    let prefix = crate::supervise::new_run(&root)?;
    let mut args =
        vec!["iox".to_string(), "--prefix".into(), prefix.clone(), "--spin-us".into(), wait.spin_us.to_string()];
    if wait.busy_poll {
        args.push("--busy-poll".into());
    }
    let child = spawn_peer(&args, &b)?;
    let r = std::thread::scope(|s| {
        s.spawn(|| -> Result<Vec<u64>, Failure> {
            transport::clock::pin(&a).map_err(Failure::input)?;
            iox_ping(&prefix, &root, wait, samples, budget)
                .map_err(|e| Failure::runtime(format!("iceoryx2 ping-pong: {e}")))
        })
        .join()
        .unwrap_or_else(|_| Err(Failure::runtime("the ping thread panicked")))
    });
    end_peer(child);
    crate::cleanup::run(&prefix, &root);
    r
}

fn iox_ping(
    prefix: &str,
    root: &Path,
    wait: WaitStrategy,
    samples: usize,
    budget: Duration,
) -> Result<Vec<u64>, NetError> {
    let cfg = config(prefix, root)?;
    let n = node::<Ipc>(&cfg, "ping")?;
    let ping = Outbox::create(&n, &PING)?;
    let pong = Inbox::create(&n, &PONG, 2)?;
    let ping_ev = notifier::<Ipc>(&n, "ping_ev")?;
    let pong_ev = listener::<Ipc>(&n, "pong_ev")?;
    let t0 = Instant::now();
    let mut out = Vec::with_capacity(samples);
    for seq in 1..=(samples + WARMUP) as u64 {
        let start = Instant::now();
        ping.send(seq)?;
        notify(&ping_ev, 1, "ping")?;
        let waited = wait_until(&n, &pong_ev, &wait, Duration::from_secs(10), || {
            let mut got = false;
            while let Some(s) = pong.next()? {
                got |= s == seq;
            }
            Ok(got)
        })?;
        match waited {
            Waited::Ready => {}
            Waited::End => break,
            Waited::Stalled(d) => {
                return Err(NetError::Stalled(format!("no pong {seq} for {:.1} s", d.as_secs_f64())));
            }
        }
        out.push(start.elapsed().as_nanos() as u64);
        if t0.elapsed() > budget {
            break;
        }
    }
    let w = warmup(out.len(), samples);
    out.drain(..w);
    let _ = ping.send(IOX_END);
    let _ = notify(&ping_ev, 1, "ping");
    Ok(out)
}

/// The peer's side of the iceoryx2 ping-pong.
pub fn iox_peer(prefix: &str, wait: WaitStrategy) -> Result<(), NetError> {
    let root = crate::iox_root::path();
    let cfg = config(prefix, &root)?;
    let n = node::<Ipc>(&cfg, "pong")?;
    let ping = Inbox::create(&n, &PING, 2)?;
    let pong = Outbox::create(&n, &PONG)?;
    let ping_ev = listener::<Ipc>(&n, "ping_ev")?;
    let pong_ev = notifier::<Ipc>(&n, "pong_ev")?;
    println!("ready");
    use std::io::Write;
    let _ = std::io::stdout().flush();
    loop {
        let mut last = None;
        let waited = wait_until(&n, &ping_ev, &wait, Duration::from_secs(30), || {
            if let (Some(s), _) = ping.latest()? {
                last = Some(s);
            }
            Ok(last.is_some())
        })?;
        if let Waited::Stalled(d) = waited {
            return Err(NetError::Stalled(format!("no ping for {:.1} s", d.as_secs_f64())));
        }
        match last {
            Some(IOX_END) | None => return Ok(()),
            Some(v) => {
                pong.send(v)?;
                notify(&pong_ev, 1, "pong")?;
            }
        }
    }
}

/// A Unix datagram socket ping-pong between this process and a peer
/// process (blocking receives).
pub fn uds(layout: Layout, samples: usize, budget: Duration) -> Result<Vec<u64>, Failure> {
    use std::os::unix::net::UnixDatagram;
    let (a, b) = layout.ends(&transport::clock::available_cpus()).map_err(Failure::input)?;
    let dir =
        std::env::temp_dir().join(format!("launch-uds-{}-{}", std::process::id(), crate::supervise::run_prefix()));
    std::fs::create_dir_all(&dir).context("creating the socket directory")?;
    let child = spawn_peer(&["uds".into(), "--dir".into(), dir.display().to_string()], &b)?;
    let r = std::thread::scope(|s| {
        s.spawn(|| -> Result<Vec<u64>, Failure> {
            transport::clock::pin(&a).map_err(Failure::input)?;
            let sock = UnixDatagram::bind(dir.join("ping.sock")).context("binding the ping socket")?;
            sock.connect(dir.join("pong.sock")).context("connecting to the peer")?;
            sock.set_read_timeout(Some(Duration::from_secs(10))).context("socket timeout")?;
            let t0 = Instant::now();
            let mut out = Vec::with_capacity(samples);
            let mut buf = [0u8; 8];
            for seq in 1..=(samples + WARMUP) as u64 {
                let start = Instant::now();
                sock.send(&seq.to_le_bytes()).context("sending a ping")?;
                loop {
                    let n = sock.recv(&mut buf).context("receiving a pong")?;
                    if n == 8 && u64::from_le_bytes(buf) == seq {
                        break;
                    }
                }
                out.push(start.elapsed().as_nanos() as u64);
                if t0.elapsed() > budget {
                    break;
                }
            }
            let _ = sock.send(&u64::MAX.to_le_bytes());
            let w = warmup(out.len(), samples);
            out.drain(..w);
            Ok(out)
        })
        .join()
        .unwrap_or_else(|_| Err(Failure::runtime("the ping thread panicked")))
    });
    end_peer(child);
    let _ = std::fs::remove_dir_all(&dir);
    r
}

/// The peer's side of the socket ping-pong.
pub fn uds_peer(dir: &Path) -> anyhow::Result<()> {
    use std::os::unix::net::UnixDatagram;
    let sock = UnixDatagram::bind(dir.join("pong.sock")).context("binding the pong socket")?;
    sock.set_read_timeout(Some(Duration::from_secs(30))).context("socket timeout")?;
    println!("ready");
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let mut buf = [0u8; 8];
    loop {
        let (n, from) = sock.recv_from(&mut buf).context("receiving a ping")?;
        if n == 8 && u64::from_le_bytes(buf) == u64::MAX {
            return Ok(());
        }
        if let Some(p) = from.as_pathname() {
            sock.send_to(&buf[..n], p).context("sending a pong")?;
        }
    }
}

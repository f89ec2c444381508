//! The bare zenoh ping-pong over a remote unit's link, as zenoh's own
//! z_ping and z_pong measure it: the launcher's host puts a ping and waits
//! for the pong (with the network's wait strategy), the agent puts it back
//! from its callback; the same sessions and settings as the gateway's
//! (express, reliable, blocking on congestion), and nothing else: no
//! iceoryx2, no unit. What the remote round
//! trip is compared with (`launch bench latency` on a network with a remote
//! unit).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use transport::run::WaitStrategy;
use zenoh::Wait;
use zenoh::handlers::FifoChannel;
use zenoh::qos::CongestionControl;

use crate::link::{Got, LinkError, client_session, recv};

const PING: &str = "hev/agent/ping";
const PONG: &str = "hev/agent/pong";

/// A ping: who sends it (so two benches at once keep apart) and its number.
fn ping_bytes(id: u64, seq: u64) -> Vec<u8> {
    let mut b = Vec::with_capacity(16);
    b.extend_from_slice(&id.to_le_bytes());
    b.extend_from_slice(&seq.to_le_bytes());
    b
}

fn spin(wait: &WaitStrategy) -> Duration {
    if wait.busy_poll { Duration::from_millis(1) } else { wait.spin() }
}

/// The agent's end: puts every ping back as it came, from the link's
/// callback (as zenoh's own z_pong does), until `stop`.
pub fn pong(session: &zenoh::Session, stop: &AtomicBool) -> Result<(), LinkError> {
    let back = session
        .declare_publisher(PONG)
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| LinkError(e.to_string()))?;
    let _sub = session
        .declare_subscriber(PING)
        .callback(move |s| {
            let _ = back.put(s.payload().clone()).wait();
        })
        .wait()
        .map_err(|e| LinkError(e.to_string()))?;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(())
}

/// Round trips (ns) to the agent of `host` at `endpoint`: `samples` after
/// the warm-up, within `budget` (fewer if it cuts them short).
pub fn ping(
    host: &str,
    endpoint: &str,
    security: &crate::link::LinkSecurity,
    wait: &WaitStrategy,
    samples: usize,
    budget: Duration,
) -> Result<Vec<u64>, LinkError> {
    // (with the network's wait: spinning it is faster here than blocking
    // at SCHED_FIFO as the gateway's threads do, so the stricter baseline)
    let session = client_session(host, endpoint, security)?;
    let pongs =
        session.declare_subscriber(PONG).with(FifoChannel::new(1024)).wait().map_err(|e| LinkError(e.to_string()))?;
    let pings = session
        .declare_publisher(PING)
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| LinkError(e.to_string()))?;
    let id = (std::process::id() as u64) << 32 | (Instant::now().elapsed().subsec_nanos() as u64);
    let (t0, mut out) = (Instant::now(), Vec::with_capacity(samples + rig::latency::WARMUP));
    for seq in 0..(samples + rig::latency::WARMUP) as u64 {
        if t0.elapsed() > budget {
            break;
        }
        let sent = Instant::now();
        pings.put(ping_bytes(id, seq)).wait().map_err(|e| LinkError(e.to_string()))?;
        loop {
            match recv(&pongs, spin(wait), Duration::from_secs(2)) {
                Got::Sample(s) => {
                    let b = s.payload().to_bytes();
                    if *b == ping_bytes(id, seq)[..] {
                        break;
                    }
                }
                Got::Timeout => {
                    return Err(LinkError(format!(
                        "no pong from host `{host}` ({endpoint}) within 2 s: is its agent of this build?"
                    )));
                }
                Got::Closed => return Err(LinkError(format!("the link to host `{host}` closed"))),
            }
        }
        out.push(sent.elapsed().as_nanos() as u64);
    }
    let _ = session.close().wait();
    let skip = rig::latency::warmup(out.len(), samples);
    Ok(out.split_off(skip))
}

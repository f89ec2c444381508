//! The link between the hosts: zenoh sessions with the rig's settings (TCP,
//! no scouting, a 2 s lease), the agent's start request, the keys of a
//! remote unit's channels, and the forwarding threads' waits.

use std::time::{Duration, Instant};

use zenoh::Wait;

use crate::wire;
use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::Sample;

/// Where an agent answers start requests.
pub const START_KEY: &str = "hev/agent/start";
/// How long a link may be silent before either side counts it gone (ms):
/// longer than a short cut (TCP retransmits within it), shorter than the
/// run's stall timeout, so a lockstep run names the lost host first.
pub const LEASE_MS: u64 = 2000;
/// How long a launcher waits for an agent's answer.
pub const START_TIMEOUT: Duration = Duration::from_secs(15);

/// The key of one of a remote unit's channels (`down`, `up`, `launcher`, `unit`).
pub fn key(prefix: &str, unit: &str, what: &str) -> String {
    format!("hev/run/{prefix}/{unit}/{what}")
}

pub use rig::network::check_endpoint;

/// What went wrong on the link, said plainly.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct LinkError(pub String);

impl From<String> for LinkError {
    fn from(s: String) -> LinkError {
        LinkError(s)
    }
}

impl From<wire::WireError> for LinkError {
    fn from(e: wire::WireError) -> LinkError {
        LinkError(e.0)
    }
}

fn base_config(mode: &str) -> Result<zenoh::Config, LinkError> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v).map_err(|e| LinkError(format!("zenoh config {k}: {e}")))
    };
    set(&mut c, "mode", &format!("\"{mode}\""))?;
    // no scouting: nothing listens or sends but on the endpoint given
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "transport/link/tx/lease", &LEASE_MS.to_string())?;
    set(&mut c, "transport/link/tx/keep_alive", "4")?;
    Ok(c)
}

/// The agent's session: a peer that listens on `ep` and nowhere else.
pub fn agent_session(ep: &str) -> Result<zenoh::Session, LinkError> {
    check_endpoint(ep).map_err(|e| LinkError(e.to_string()))?;
    let mut c = base_config("peer")?;
    let cfg = |e: Box<dyn std::error::Error + Send + Sync>| LinkError(format!("zenoh config: {e}"));
    c.insert_json5("listen/endpoints", &format!("[\"{ep}\"]")).map_err(cfg)?;
    c.insert_json5("connect/endpoints", "[]").map_err(cfg)?;
    zenoh::open(c).wait().map_err(|e| LinkError(format!("listening on {ep}: {e}")))
}

/// A launcher's session to one host: a client of the agent at `ep`, which
/// listens nowhere.
pub fn client_session(host: &str, ep: &str) -> Result<zenoh::Session, LinkError> {
    check_endpoint(ep).map_err(|e| LinkError(e.to_string()))?;
    let mut c = base_config("client")?;
    c.insert_json5("connect/endpoints", &format!("[\"{ep}\"]")).map_err(|e| LinkError(format!("zenoh config: {e}")))?;
    zenoh::open(c).wait().map_err(|e| {
        LinkError(format!(
            "cannot reach host `{host}` at {ep}: {e}; is `launch agent --listen {ep}` running there (scripts/two-hosts up starts one)?"
        ))
    })
}

/// Sends a start request to the agent `session` is connected to: its answer.
pub fn request_start(session: &zenoh::Session, req: &wire::StartRequest) -> Result<wire::StartReply, LinkError> {
    let replies = session
        .get(START_KEY)
        .payload(wire::to_bytes(req))
        .timeout(START_TIMEOUT)
        .wait()
        .map_err(|e| LinkError(e.to_string()))?;
    let reply =
        replies.recv().map_err(|_| LinkError(format!("no agent answered within {} s", START_TIMEOUT.as_secs())))?;
    let sample = reply.result().map_err(|e| LinkError(format!("the agent failed: {e:?}")))?;
    Ok(wire::from_bytes(&sample.payload().to_bytes(), "start reply")?)
}

/// The SCHED_FIFO priority of the forwarding threads (a run's own real-time
/// priority, if higher).
pub const GATE_PRIORITY: u8 = 10;

/// Makes the calling forwarding thread (the one that waits on a unit's or
/// the plant's event and puts the frame on the link) SCHED_FIFO and
/// blocking, so a frame to forward does not wait behind the units that
/// share the CPU (measured here: the remote round trip's p50 about 20 %
/// lower). Where the OS does not allow it: normal priority, the network's
/// wait. Returns how the thread waits.
pub fn gate_wait(w: &transport::run::WaitStrategy, rt_priority: Option<u8>) -> transport::run::WaitStrategy {
    match transport::clock::set_fifo_priority(rt_priority.unwrap_or(0).max(GATE_PRIORITY)) {
        Ok(()) => transport::run::WaitStrategy::BLOCK,
        Err(e) => {
            tracing::info!("the link's forwarding thread: {e}");
            *w
        }
    }
}

/// What a wait on a zenoh subscriber gave.
#[derive(Debug)]
pub enum Got {
    Sample(Sample),
    Timeout,
    /// The subscriber is gone (its session closed).
    Closed,
}

/// The next sample: polled (yielding the CPU) for `spin`, then blocking up
/// to `limit` — the network's wait strategy, so the link waits as the units do.
pub fn recv(sub: &FifoChannelHandler<Sample>, spin: Duration, limit: Duration) -> Got {
    let t0 = Instant::now();
    loop {
        match sub.try_recv() {
            Ok(Some(s)) => return Got::Sample(s),
            Ok(None) => {}
            Err(_) => return Got::Closed,
        }
        if t0.elapsed() >= spin {
            break;
        }
        std::thread::yield_now();
    }
    match sub.recv_timeout(limit.saturating_sub(t0.elapsed())) {
        Ok(Some(s)) => Got::Sample(s),
        Ok(None) => Got::Timeout,
        Err(_) => Got::Closed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_tcp_addresses_with_a_port() {
        assert!(check_endpoint("tcp/10.231.0.2:7447").is_ok());
        assert!(check_endpoint("tcp/[::1]:7447").is_ok());
        for bad in ["10.231.0.2:7447", "udp/10.0.0.1:1", "tcp/host-b:7447", "tcp/10.0.0.1", "tcp/10.0.0.1:0"] {
            assert!(check_endpoint(bad).unwrap_err().to_string().contains("tcp/ADDRESS:PORT"), "{bad}");
        }
    }
}

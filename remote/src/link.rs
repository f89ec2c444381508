//! The link between the hosts: zenoh sessions with the rig's settings (TLS
//! 1.3 with both sides' certificates checked against the rig's CA, or
//! plaintext TCP where asked; no scouting, a 2 s lease), the agent's start
//! request, the keys of a remote unit's channels, and the forwarding
//! threads' waits.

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

pub use rig::hosts::{LinkSecurity, TlsFiles, check_endpoint};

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

fn set(c: &mut zenoh::Config, k: &str, v: &str) -> Result<(), LinkError> {
    c.insert_json5(k, v).map_err(|e| LinkError(format!("zenoh config {k}: {e}")))
}

/// A path as a JSON5 string.
fn json_path(p: &std::path::Path) -> String {
    format!("{:?}", p.display().to_string())
}

/// The settings both ends share; for TLS, the rig's CA and mutual
/// authentication, with `side`'s (`listen` or `connect`) certificate and key.
fn base_config(mode: &str, ep: &str, security: &LinkSecurity, side: &str) -> Result<zenoh::Config, LinkError> {
    let (scheme, _) = check_endpoint(ep).map_err(|e| LinkError(e.to_string()))?;
    match (scheme, security) {
        (rig::hosts::Scheme::Tls, LinkSecurity::Tls(_)) | (rig::hosts::Scheme::Tcp, LinkSecurity::Insecure) => {}
        (rig::hosts::Scheme::Tls, LinkSecurity::Insecure) => {
            return Err(LinkError(format!("{ep} is TLS: it needs the rig's CA, a certificate and its key")));
        }
        (rig::hosts::Scheme::Tcp, LinkSecurity::Tls(_)) => {
            return Err(LinkError(format!("{ep} is plaintext TCP: certificates are for tls/ endpoints")));
        }
    }
    let mut c = zenoh::Config::default();
    set(&mut c, "mode", &format!("\"{mode}\""))?;
    // no scouting: nothing listens or sends but on the endpoint given
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "transport/link/tx/lease", &LEASE_MS.to_string())?;
    set(&mut c, "transport/link/tx/keep_alive", "4")?;
    if let LinkSecurity::Tls(f) = security {
        set(&mut c, "transport/link/tls/root_ca_certificate", &json_path(&f.ca))?;
        set(&mut c, &format!("transport/link/tls/{side}_certificate"), &json_path(&f.certificate))?;
        set(&mut c, &format!("transport/link/tls/{side}_private_key"), &json_path(&f.key))?;
        set(&mut c, "transport/link/tls/enable_mtls", "true")?;
        // the agent's certificate names its address (checked on connect)
        set(&mut c, "transport/link/tls/verify_name_on_connect", "true")?;
        // a link ends when a certificate of it expires
        set(&mut c, "transport/link/tls/close_link_on_expiration", "true")?;
    }
    Ok(c)
}

/// The agent's session: a peer that listens on `ep` and nowhere else.
pub fn agent_session(ep: &str, security: &LinkSecurity) -> Result<zenoh::Session, LinkError> {
    let mut c = base_config("peer", ep, security, "listen")?;
    set(&mut c, "listen/endpoints", &format!("[\"{ep}\"]"))?;
    set(&mut c, "connect/endpoints", "[]")?;
    zenoh::open(c).wait().map_err(|e| LinkError(format!("listening on {ep}: {e}")))
}

/// A launcher's session to one host: a client of the agent at `ep`, which
/// listens nowhere.
pub fn client_session(host: &str, ep: &str, security: &LinkSecurity) -> Result<zenoh::Session, LinkError> {
    let mut c = base_config("client", ep, security, "connect")?;
    set(&mut c, "connect/endpoints", &format!("[\"{ep}\"]"))?;
    zenoh::open(c).wait().map_err(|e| {
        let tls = if matches!(security, LinkSecurity::Tls(_)) {
            " with a certificate of the rig's CA, and is its certificate one of that CA, for that address and in date"
        } else {
            ""
        };
        LinkError(format!(
            "cannot reach host `{host}` at {ep}: {e}; is `launch agent --listen {ep}` running there{tls} (scripts/two-hosts up starts one)?"
        ))
    })
}

/// How a binary of the gateway is told the link's security: the rig's CA,
/// its own certificate and key, or `--insecure` for plaintext TCP.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct LinkArgs {
    /// The rig's CA certificate (PEM): only a peer whose certificate it signed is let in.
    #[arg(long, value_name = "FILE")]
    pub ca: Option<std::path::PathBuf>,
    /// This side's certificate (PEM), signed by that CA.
    #[arg(long, value_name = "FILE")]
    pub cert: Option<std::path::PathBuf>,
    /// Its private key (PEM; mode 600).
    #[arg(long, value_name = "FILE")]
    pub key: Option<std::path::PathBuf>,
    /// Plaintext TCP (a tcp/ endpoint): anyone on that network can read and forge frames and start units.
    #[arg(long)]
    pub insecure: bool,
}

impl LinkArgs {
    /// The security these give an endpoint, checked (`what` names it in errors).
    pub fn security(&self, what: &str, ep: &str) -> Result<LinkSecurity, LinkError> {
        rig::hosts::security_of(what, ep, [self.ca.clone(), self.cert.clone(), self.key.clone()], self.insecure)
            .map_err(|e| {
                // the network file's words, as this command line's options
                let e = e
                    .replace("give the rig's ca, this side's certificate and its key", "give --ca, --cert and --key")
                    .replace("or say insecure = true", "or give --insecure")
                    .replace("insecure is", "--insecure is");
                LinkError(e)
            })
    }
}

/// Sends a start request to the agent `session` is connected to: its answer.
pub fn request_start(session: &zenoh::Session, req: &wire::StartRequest) -> Result<wire::StartReply, LinkError> {
    // stamped with this session's id: the agent logs the request with its link
    let replies = session
        .get(START_KEY)
        .source_info(zenoh::sample::SourceInfo::new(session.id(), 0))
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
// a Sample (240 bytes with zenoh's `unstable` source info) is moved once
// per frame; boxing it would allocate once per frame on the 1 kHz path
#[allow(clippy::large_enum_variant)]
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
    fn tls_endpoints_get_the_rigs_ca_and_mutual_authentication_and_tcp_none() {
        let files = TlsFiles { ca: "ca.pem".into(), certificate: "a.pem".into(), key: "a.key".into() };
        let tls = LinkSecurity::Tls(files);
        for (ep, s) in [("tcp/127.0.0.1:7447", &tls), ("tls/127.0.0.1:7447", &LinkSecurity::Insecure)] {
            assert!(base_config("client", ep, s, "connect").is_err(), "{ep}");
        }
        let c = base_config("client", "tls/127.0.0.1:7447", &tls, "connect").unwrap();
        assert_eq!(c.get_json("transport/link/tls/enable_mtls").unwrap(), "true");
        assert_eq!(c.get_json("transport/link/tls/connect_certificate").unwrap(), "\"a.pem\"");
    }
}

//! Who is on the agent's link: every link that opens or closes is logged
//! with the peer's address and the common name of its certificate (over
//! TLS, checked against the rig's CA before zenoh read anything from it),
//! and a start request is logged with the link it came by. A client that
//! fails the TLS handshake (no certificate, another CA's, an expired one,
//! plaintext) never becomes a link: zenoh logs it as a warning with its
//! address and why, and nothing of it is read.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use zenoh::Wait;
use zenoh::sample::SampleKind;
use zenoh::session::{Link, LinkEventsListener, ZenohId};

use crate::link::LinkError;

/// The agent's open links, by the peer's zenoh id; logged as they change.
#[derive(Debug)]
pub struct Peers {
    open: Arc<Mutex<BTreeMap<ZenohId, String>>>,
    _listener: LinkEventsListener<()>,
}

/// A link, said plainly: address, certificate, zenoh id.
fn describe(l: &Link) -> String {
    let cert = match l.auth_identifier() {
        Some(cn) => format!("certificate CN={cn}"),
        None => "no certificate (plaintext)".to_string(),
    };
    format!("{} ({cert}, zenoh id {})", l.dst(), l.zid())
}

impl Peers {
    /// Watches `session`'s links from now on (and those already open).
    pub fn watch(session: &zenoh::Session) -> Result<Peers, LinkError> {
        let open: Arc<Mutex<BTreeMap<ZenohId, String>>> = Arc::default();
        let seen = Arc::clone(&open);
        let listener = session
            .info()
            .link_events_listener()
            .history(true)
            .callback(move |ev| {
                let who = describe(ev.link());
                let Ok(mut open) = seen.lock() else { return };
                match ev.kind() {
                    SampleKind::Put => {
                        tracing::info!("connected: {who}");
                        open.insert(*ev.link().zid(), who);
                    }
                    SampleKind::Delete => {
                        tracing::info!("disconnected: {who}");
                        open.remove(ev.link().zid());
                    }
                }
            })
            .wait()
            .map_err(|e| LinkError(format!("watching the agent's links: {e}")))?;
        Ok(Peers { open, _listener: listener })
    }

    /// Who sent `q`: its link, by the session id the launcher stamps its
    /// request with (one link per launcher's session).
    pub fn who(&self, q: &zenoh::query::Query) -> String {
        let Some(zid) = q.source_info().map(|s| s.source_id().zid()) else {
            return "an unnamed session".to_string();
        };
        match self.open.lock().ok().and_then(|m| m.get(&zid).cloned()) {
            Some(who) => who,
            None => format!("zenoh id {zid} (no link of it open)"),
        }
    }
}

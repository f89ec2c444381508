//! The hosts a network's units may run on (`[hosts.NAME]`), and how the
//! link to each is secured: zenoh over TLS with mutual authentication
//! (each side's certificate signed by the rig's own CA, which
//! `scripts/rig-pki` makes), or plaintext TCP only where the network file
//! says `insecure = true` (warned about at every run).

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// `[hosts.NAME]`: another host, where `launch agent` takes units.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HostEntry {
    /// The agent's zenoh endpoint: `tls/ADDRESS:PORT` (or `tcp/ADDRESS:PORT`
    /// with `insecure = true`).
    pub endpoint: String,
    /// The rig's CA certificate (PEM): only an agent whose certificate it
    /// signed is trusted.
    pub ca: Option<String>,
    /// This side's (the launcher's) certificate (PEM), signed by that CA.
    pub certificate: Option<String>,
    /// Its private key (PEM, readable by the user alone).
    pub key: Option<String>,
    /// Plaintext TCP: anyone on that network can read and forge the frames
    /// and start units. Only with `tcp/`, and warned about.
    #[serde(default)]
    pub insecure: bool,
}

/// How a link between hosts is secured.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkSecurity {
    /// TLS 1.3, both sides' certificates checked against `ca`.
    Tls(TlsFiles),
    /// Plaintext TCP (`insecure = true`, `--insecure`).
    Insecure,
}

/// One side's TLS files: the rig's CA, its own certificate and key (PEM).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    pub ca: PathBuf,
    pub certificate: PathBuf,
    pub key: PathBuf,
}

/// The scheme of an endpoint of ours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    Tcp,
    Tls,
}

/// A zenoh endpoint that is not one of ours.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EndpointError {
    #[error(
        "`{0}` is not a zenoh endpoint of ours, tls/ADDRESS:PORT (e.g. tls/10.231.0.2:7447; tcp/ADDRESS:PORT only with insecure = true)"
    )]
    NotTcp(String),
    #[error("`{0}`: port 0; give the port (tls/ADDRESS:PORT, e.g. tls/10.231.0.2:7447)")]
    PortZero(String),
}

/// Checks a zenoh endpoint of ours: `tls/ADDRESS:PORT` or
/// `tcp/ADDRESS:PORT`, an IP address (no names: an agent binds exactly
/// there, and a certificate names it).
pub fn check_endpoint(ep: &str) -> Result<(Scheme, std::net::SocketAddr), EndpointError> {
    let (scheme, addr) = if let Some(a) = ep.strip_prefix("tls/") {
        (Scheme::Tls, a)
    } else if let Some(a) = ep.strip_prefix("tcp/") {
        (Scheme::Tcp, a)
    } else {
        return Err(EndpointError::NotTcp(ep.into()));
    };
    let a: std::net::SocketAddr = addr.parse().map_err(|_| EndpointError::NotTcp(ep.into()))?;
    if a.port() == 0 {
        return Err(EndpointError::PortZero(ep.into()));
    }
    Ok((scheme, a))
}

/// The files and the scheme agree: `tls/` with all three files (each
/// readable), `tcp/` only when `insecure`. `what` names the place
/// (`[hosts.b]`, `--listen`) in the error.
pub fn security_of(
    what: &str,
    endpoint: &str,
    files: [Option<PathBuf>; 3],
    insecure: bool,
) -> Result<LinkSecurity, String> {
    let (scheme, _) = check_endpoint(endpoint).map_err(|e| format!("{what}: {e}"))?;
    let [ca, certificate, key] = files;
    let any = ca.is_some() || certificate.is_some() || key.is_some();
    match (scheme, insecure) {
        (Scheme::Tcp, true) if !any => Ok(LinkSecurity::Insecure),
        (Scheme::Tcp, true) => Err(format!("{what}: insecure is plaintext TCP: give it no ca, certificate or key")),
        (Scheme::Tcp, false) => Err(format!(
            "{what}: `{endpoint}` is plaintext, which anyone on that network can read and forge: use tls/ with the rig's ca, certificate and key (scripts/rig-pki makes them), or say insecure = true"
        )),
        (Scheme::Tls, true) => Err(format!("{what}: insecure is for tcp/ endpoints; `{endpoint}` is TLS")),
        (Scheme::Tls, false) => {
            let (Some(ca), Some(certificate), Some(key)) = (ca, certificate, key) else {
                return Err(format!(
                    "{what}: `{endpoint}` is TLS: give the rig's ca, this side's certificate and its key (PEM files; scripts/rig-pki makes them)"
                ));
            };
            for (name, p) in [("ca", &ca), ("certificate", &certificate), ("key", &key)] {
                std::fs::File::open(p).map_err(|e| format!("{what}: {name} {}: {e}", p.display()))?;
            }
            check_private(&key).map_err(|e| format!("{what}: key {e}"))?;
            Ok(LinkSecurity::Tls(TlsFiles { ca, certificate, key }))
        }
    }
}

/// A secret's file is the user's alone: no group or other permission (as
/// ssh asks of a private key).
pub fn check_private(p: &Path) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    let m = std::fs::metadata(p).map_err(|e| format!("{}: {e}", p.display()))?;
    let mode = m.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(format!(
            "{}: readable by others (mode {mode:03o}): a secret must be the user's alone; chmod 600 it",
            p.display()
        ));
    }
    Ok(())
}

impl HostEntry {
    /// The link's security, its files relative to the network file's
    /// directory `base`.
    pub fn security(&self, host: &str, base: &Path) -> Result<LinkSecurity, String> {
        let file = |p: &Option<String>| p.as_ref().map(|p| base.join(p));
        security_of(
            &format!("[hosts.{host}]"),
            &self.endpoint,
            [file(&self.ca), file(&self.certificate), file(&self.key)],
            self.insecure,
        )
    }
}

impl LinkSecurity {
    /// The command-line arguments that give it to `remote_unit` or `launch agent`.
    pub fn args(&self) -> Vec<String> {
        match self {
            LinkSecurity::Insecure => vec!["--insecure".into()],
            LinkSecurity::Tls(f) => [("--ca", &f.ca), ("--cert", &f.certificate), ("--key", &f.key)]
                .iter()
                .flat_map(|(k, p)| [k.to_string(), p.display().to_string()])
                .collect(),
        }
    }

    /// The warning a plaintext link gets, `None` for TLS.
    pub fn warning(&self, who: &str, endpoint: &str) -> Option<String> {
        match self {
            LinkSecurity::Insecure => Some(format!(
                "{who} ({endpoint}) is plaintext (insecure = true): anyone on that network can read and forge its frames and ask its agent to start units"
            )),
            LinkSecurity::Tls(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_tls_or_tcp_addresses_with_a_port() {
        assert_eq!(check_endpoint("tls/10.231.0.2:7447").unwrap().0, Scheme::Tls);
        assert_eq!(check_endpoint("tcp/[::1]:7447").unwrap().0, Scheme::Tcp);
        for bad in ["10.231.0.2:7447", "udp/10.0.0.1:1", "tls/host-b:7447", "tcp/10.0.0.1", "tls/10.0.0.1:0"] {
            assert!(check_endpoint(bad).unwrap_err().to_string().contains("tls/ADDRESS:PORT"), "{bad}");
        }
    }

    #[test]
    fn plaintext_needs_insecure_and_tls_needs_its_three_files() {
        let d = std::env::temp_dir().join(format!("hev-hosts-test-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        for f in ["ca.pem", "a.pem", "a.key", "open.key"] {
            std::fs::write(d.join(f), "x").unwrap();
        }
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(d.join("a.key"), std::fs::Permissions::from_mode(0o600)).unwrap();
        std::fs::set_permissions(d.join("open.key"), std::fs::Permissions::from_mode(0o644)).unwrap();
        let files = |names: [Option<&str>; 3]| names.map(|n| n.map(|n| d.join(n)));
        let all = files([Some("ca.pem"), Some("a.pem"), Some("a.key")]);
        assert!(matches!(security_of("w", "tls/10.0.0.1:1", all.clone(), false), Ok(LinkSecurity::Tls(_))));
        assert_eq!(security_of("w", "tcp/10.0.0.1:1", files([None; 3]), true), Ok(LinkSecurity::Insecure));
        for (ep, f, insecure, want) in [
            ("tcp/10.0.0.1:1", files([None; 3]), false, "insecure = true"),
            ("tcp/10.0.0.1:1", all.clone(), true, "give it no ca"),
            ("tls/10.0.0.1:1", all.clone(), true, "insecure is for tcp/"),
            ("tls/10.0.0.1:1", files([Some("ca.pem"), None, Some("a.key")]), false, "give the rig's ca"),
            ("tls/10.0.0.1:1", files([Some("ca.pem"), Some("nope.pem"), Some("a.key")]), false, "nope.pem"),
            ("tls/10.0.0.1:1", files([Some("ca.pem"), Some("a.pem"), Some("open.key")]), false, "chmod 600"),
        ] {
            let e = security_of("[hosts.b]", ep, f, insecure).unwrap_err();
            assert!(e.starts_with("[hosts.b]: ") && e.contains(want), "{e}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }
}

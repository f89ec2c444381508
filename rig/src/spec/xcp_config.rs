//! The run's XCP slave: its address, its wait, and its seed-and-key secret
//! (needed beyond the loopback).

use std::path::{Path, PathBuf};

use transport::run::XcpConfig;

use super::{Overrides, a2l_name};
use crate::failure::Failure;
use crate::network::XcpSection;

/// The XCP slave of the command line and the network file's `[xcp]`; its
/// GET_ID (the A2L's name) is the network file's stem.
pub(super) fn xcp_config(
    network: &Path,
    file: &Option<XcpSection>,
    o: &Overrides,
) -> Result<Option<XcpConfig>, Failure> {
    let address = o.xcp.clone().or_else(|| file.as_ref().map(|x| x.address.clone().unwrap_or_default()));
    let Some(address) = address else {
        for (given, flag) in [(o.xcp_wait_s.is_some(), "--xcp-wait"), (o.xcp_secret.is_some(), "--xcp-secret")] {
            if given {
                return Err(Failure::Input(format!("{flag}: needs --xcp (or [xcp] in the network file)")));
            }
        }
        return Ok(None);
    };
    let address = if address.is_empty() { xcp::DEFAULT_PORT.to_string() } else { address };
    let addr = xcp::parse_address(&address)
        .map_err(|e| Failure::Input(format!("{}: [xcp] address {e}", network.display())))?;
    let wait_s = o.xcp_wait_s.or(file.as_ref().and_then(|x| x.wait_s));
    if let Some(w) = wait_s
        && !(w.is_finite() && w > 0.0)
    {
        return Err(Failure::Input(format!("{}: [xcp] wait_s = {w}: a positive number of seconds", network.display())));
    }
    let secret_file = if o.xcp_address_only { None } else { xcp_secret(network, file, o, addr)? };
    Ok(Some(XcpConfig { address: addr.to_string(), wait_s, id: a2l_name(network), secret_file }))
}

/// XCP's seed-and-key secret (`--xcp-secret`, else `[xcp] secret_file`,
/// relative to the network file), checked: the user's alone, long enough.
/// An address beyond the loopback needs one, or `[xcp] insecure = true`.
fn xcp_secret(
    network: &Path,
    file: &Option<XcpSection>,
    o: &Overrides,
    addr: std::net::SocketAddr,
) -> Result<Option<PathBuf>, Failure> {
    let insecure = file.as_ref().is_some_and(|x| x.insecure);
    let from_file =
        file.as_ref().and_then(|x| x.secret_file.as_ref()).map(|f| network.parent().unwrap_or(Path::new(".")).join(f));
    let secret = o.xcp_secret.clone().or(from_file);
    let Some(path) = secret else {
        if addr.ip().is_loopback() {
            return Ok(None);
        }
        if insecure {
            tracing::warn!(
                "XCP on {addr} is open to anyone who reaches it ([xcp] insecure = true): they can calibrate every unit"
            );
            return Ok(None);
        }
        return Err(Failure::Input(format!(
            "XCP on {addr} reaches beyond this machine: anyone who reaches it could calibrate the units. \
             Lock it with seed and key (--xcp-secret FILE or [xcp] secret_file in {}: a file only you can read, \
             e.g. `head -c 32 /dev/urandom > xcp.secret && chmod 600 xcp.secret`), \
             or leave it open with [xcp] insecure = true",
            network.display()
        )));
    };
    if insecure {
        return Err(Failure::Input(format!(
            "{}: [xcp] insecure = true and a secret ({}): one or the other",
            network.display(),
            path.display()
        )));
    }
    let path = std::path::absolute(&path).unwrap_or(path);
    crate::hosts::check_private(&path).map_err(|e| Failure::Input(format!("XCP's secret {e}")))?;
    xcp::read_secret(&path).map_err(|e| Failure::Input(e.to_string()))?;
    Ok(Some(path))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn section(address: &str) -> Option<XcpSection> {
        Some(XcpSection { address: Some(address.into()), ..XcpSection::default() })
    }

    fn err(r: Result<Option<XcpConfig>, Failure>) -> String {
        match r {
            Err(Failure::Input(e)) => e,
            other => panic!("not refused: {other:?}"),
        }
    }

    #[test]
    fn beyond_the_loopback_xcp_needs_a_secret_of_the_users_own_or_says_insecure() {
        use std::os::unix::fs::PermissionsExt;
        let d = std::env::temp_dir().join(format!("rig-xcp-secret-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let net = d.join("n.toml");
        let (key, loose, short) = (d.join("k"), d.join("loose"), d.join("short"));
        for (p, bytes, mode) in [
            (&key, &b"sixteen bytes or more\n"[..], 0o600),
            (&loose, b"sixteen bytes or more", 0o644),
            (&short, b"short\n", 0o600),
        ] {
            std::fs::write(p, bytes).unwrap();
            std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
        }
        let o = Overrides::default();
        // the loopback: open unless a secret is given
        let c = xcp_config(&net, &section("127.0.0.1:5555"), &o).unwrap().unwrap();
        assert_eq!(c.secret_file, None);
        let c = xcp_config(&net, &Some(XcpSection { secret_file: Some("k".into()), ..section("5555").unwrap() }), &o);
        assert_eq!(c.unwrap().unwrap().secret_file, Some(key.clone()), "relative to the network file");
        // beyond it: refused without one, named how to make one
        let e = err(xcp_config(&net, &section("0.0.0.0:5555"), &o));
        assert!(
            e.contains("reaches beyond this machine") && e.contains("--xcp-secret") && e.contains("insecure"),
            "{e}"
        );
        let open = Some(XcpSection { insecure: true, ..section("0.0.0.0:5555").unwrap() });
        assert_eq!(xcp_config(&net, &open, &o).unwrap().unwrap().secret_file, None);
        let with = |p: &Path| Overrides { xcp_secret: Some(p.to_path_buf()), ..Overrides::default() };
        let c = xcp_config(&net, &section("0.0.0.0:5555"), &with(&key)).unwrap().unwrap();
        assert_eq!(c.secret_file.as_deref(), Some(key.as_path()));
        assert!(err(xcp_config(&net, &open, &with(&key))).contains("one or the other"));
        assert!(err(xcp_config(&net, &section("0.0.0.0:5555"), &with(&loose))).contains("chmod 600"));
        assert!(err(xcp_config(&net, &section("0.0.0.0:5555"), &with(&short))).contains("at least 16"));
        assert!(err(xcp_config(&net, &section("0.0.0.0:5555"), &with(&d.join("none")))).contains("No such file"));
        // the A2L wants the address alone
        let a2l = Overrides { xcp_address_only: true, ..Overrides::default() };
        assert!(xcp_config(&net, &section("0.0.0.0:5555"), &a2l).unwrap().is_some());
        // no XCP: the secret is a mistake
        assert!(err(xcp_config(&net, &None, &with(&key))).contains("--xcp-secret: needs --xcp"));
        std::fs::remove_dir_all(&d).unwrap();
    }
}

//! Leftovers of runs: iceoryx2 resources under a run's prefix in `/dev/shm`
//! and in the tool's iceoryx2 root directory. A run's prefix carries the PID
//! of the launcher that started it, so leftovers of a dead launcher's runs
//! are known to be stale; live runs (another terminal, another test) are
//! never touched.

use std::collections::BTreeSet;
use std::path::Path;

/// Every run prefix starts with this.
pub const PREFIX_TAG: &str = "hev_";
const SHM: &str = "/dev/shm";

/// The run prefix a file name starts with, and the launcher PID in it:
/// `hev_<pid>_<n>_...`.
pub fn parse_prefix(name: &str) -> Option<(String, u32)> {
    let rest = name.strip_prefix(PREFIX_TAG)?;
    let mut parts = rest.splitn(3, '_');
    let pid: u32 = parts.next()?.parse().ok()?;
    let n = parts.next()?;
    if n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((format!("{PREFIX_TAG}{pid}_{n}_"), pid))
}

fn alive(pid: u32) -> bool {
    use nix::errno::Errno;
    match nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), None) {
        Ok(()) => true,
        Err(Errno::ESRCH) => false,
        Err(_) => true, // exists, not ours to signal
    }
}

fn names_in(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default()
}

/// The directories iceoryx2 keeps files of a run in: `/dev/shm`, its root,
/// the root's sub-directories (`nodes`, `services`) and theirs (one per
/// node: the node's tags, named with the run's prefix).
fn resource_dirs(root: &Path) -> Vec<std::path::PathBuf> {
    let mut dirs = vec![Path::new(SHM).to_path_buf(), root.to_path_buf()];
    for d in names_in(root) {
        let p = root.join(&d);
        if p.is_dir() && parse_prefix(&d).is_none() {
            for e in names_in(&p) {
                let q = p.join(&e);
                if q.is_dir() && parse_prefix(&e).is_none() {
                    dirs.push(q);
                }
            }
            dirs.push(p);
        }
    }
    dirs
}

/// Prefixes of runs of this root whose launcher is gone (and whose files
/// are this user's: another user's are theirs to clean, even for root).
/// Found by their node and service files under the root, so that runs of
/// another root (another user's, a test's own) are never touched; their
/// files in `/dev/shm` go with them.
pub fn stale_prefixes(root: &Path) -> BTreeSet<String> {
    use std::os::unix::fs::MetadataExt;
    let uid = nix::unistd::geteuid().as_raw();
    let mut out = BTreeSet::new();
    for d in resource_dirs(root).iter().filter(|d| d.as_path() != Path::new(SHM)) {
        for n in names_in(d) {
            if let Some((prefix, pid)) = parse_prefix(&n)
                && pid != std::process::id()
                && !alive(pid)
                && std::fs::symlink_metadata(d.join(&n)).is_ok_and(|m| m.uid() == uid)
            {
                out.insert(prefix);
            }
        }
    }
    out
}

/// Removes every file (and directory) named with `prefix` in `/dev/shm` and
/// under `root`, and a node's directory emptied so. Returns how many went.
fn remove_named(prefix: &str, root: &Path) -> usize {
    let mut removed = 0;
    for d in &resource_dirs(root) {
        let mut emptied = false;
        for n in names_in(d) {
            if n.starts_with(prefix) {
                let p = d.join(&n);
                let ok =
                    if p.is_dir() { std::fs::remove_dir_all(&p).is_ok() } else { std::fs::remove_file(&p).is_ok() };
                removed += ok as usize;
                emptied |= ok;
            }
        }
        // a node's directory (two levels under the root) that held only this run's files
        let nested = d.parent().and_then(Path::parent) == Some(root);
        if emptied && nested && names_in(d).is_empty() {
            let _ = std::fs::remove_dir(d);
        }
    }
    removed
}

/// Marks `prefix` as a run of `root` from its start to its cleanup (a file
/// named with it in the root), so that a run whose launcher is killed is
/// found stale by [`stale_prefixes`] even when its units, ending on their
/// launcher's death, removed every other file of theirs under the root:
/// the prefix's node registry in `/dev/shm` would be no root's, and stay.
pub fn mark(prefix: &str, root: &Path) -> std::io::Result<()> {
    std::fs::write(root.join(format!("{prefix}run")), b"")
}

/// Cleans one run whose processes have all ended: every file that carries
/// its prefix (shared memory, node and service records, event sockets).
/// Not iceoryx2's own dead-node cleanup: a segment a killed process never
/// finished creating makes it wait forever (iceoryx2 0.10).
pub fn run(prefix: &str, root: &Path) {
    remove_named(prefix, root);
}

/// Cleans the leftovers of every run whose launcher is dead.
pub fn stale_runs(root: &Path) -> usize {
    let stale = stale_prefixes(root);
    for p in &stale {
        run(p, root);
    }
    stale.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_killed_run_with_only_its_mark_under_the_root_is_stale_and_cleaned() {
        let root = std::env::temp_dir().join(format!("cleanup-mark-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        // a launcher PID that is no process's: the kernel's pid_max is at most 2^22
        let prefix = format!("{PREFIX_TAG}{}_{}_", (1u32 << 22) + 7, 12345);
        let shm = Path::new(SHM).join(format!("{prefix}test.global_mgmt"));
        std::fs::write(&shm, b"").unwrap();
        assert!(stale_prefixes(&root).is_empty(), "a file in /dev/shm alone is no root's");
        mark(&prefix, &root).unwrap();
        assert!(stale_prefixes(&root).iter().eq([&prefix]), "{:?}", stale_prefixes(&root));
        assert_eq!(stale_runs(&root), 1);
        assert!(!shm.exists() && names_in(&root).is_empty());
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_runs_files_go_with_the_node_directories_they_emptied() {
        let root = std::env::temp_dir().join(format!("cleanup-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let node = |id: &str| root.join("nodes").join(id);
        for (id, file) in [("1", "hev_7_1_a.service_tag"), ("2", "hev_7_1_b.port_tag"), ("3", "hev_8_2_c.service_tag")]
        {
            std::fs::create_dir_all(node(id)).unwrap();
            std::fs::write(node(id).join(file), b"").unwrap();
        }
        std::fs::write(node("2").join("other"), b"").unwrap();
        std::fs::create_dir_all(root.join("services")).unwrap();
        std::fs::write(root.join("services").join("hev_7_1_x.service"), b"").unwrap();
        assert_eq!(remove_named("hev_7_1_", &root), 3);
        assert!(!node("1").exists(), "emptied: removed");
        assert!(node("2").join("other").exists(), "not emptied: kept");
        assert!(node("3").join("hev_8_2_c.service_tag").exists(), "another run's: kept");
        assert!(root.join("services").exists() && names_in(&root.join("services")).is_empty());
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn prefixes_parse() {
        assert_eq!(parse_prefix("hev_123_45678_iox2_abc.data"), Some(("hev_123_45678_".into(), 123)));
        assert_eq!(parse_prefix("hev_123_7_"), Some(("hev_123_7_".into(), 123)));
        assert_eq!(parse_prefix("iox2_123_1_x"), None);
        assert_eq!(parse_prefix("hev_abc_1_x"), None);
        assert_eq!(parse_prefix("hev_12_x_y"), None);
    }
}

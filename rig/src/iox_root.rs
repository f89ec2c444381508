//! The directory iceoryx2 keeps this tool's node files and event sockets in:
//! one per user, made 0700, and never one somebody else made.
//!
//! `$HEV_IOX_ROOT` when it is set (an absolute path of at most 40 bytes:
//! the tests give each of their runs its own), else `$XDG_RUNTIME_DIR/hev/`
//! when the session has a runtime directory (the user's own, 0700, by the
//! login manager), else `/tmp/hev-<uid>/`. Socket
//! paths have a length limit (108 bytes), so a runtime directory with a
//! long path is passed over for the short one under `/tmp`. A directory
//! found at that path that is not a directory (a symbolic link, a file),
//! belongs to another user, or lets others in is refused with a message: in
//! `/tmp` anybody could have made it first, to read or spoof a run's
//! events.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::failure::Failure;

/// Longest root path taken from `$XDG_RUNTIME_DIR` or `$HEV_IOX_ROOT` (with
/// the run's prefix and iceoryx2's names, an event socket's path must stay
/// under 108 bytes).
pub const MAX_ROOT_BYTES: usize = 40;

/// The variable that names a root of its own (one a test makes for its runs).
pub const ROOT_ENV: &str = "HEV_IOX_ROOT";

/// Where this user's root is (made or not).
pub fn path() -> PathBuf {
    let uid = nix::unistd::geteuid().as_raw();
    let fallback = PathBuf::from(format!("/tmp/hev-{uid}/"));
    if let Some(own) = std::env::var_os(ROOT_ENV).map(PathBuf::from)
        && own.is_absolute()
        && own.as_os_str().len() < MAX_ROOT_BYTES
    {
        let mut s = own.into_os_string();
        s.push("/");
        return PathBuf::from(s);
    }
    let Some(xdg) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from) else {
        return fallback;
    };
    let own =
        std::fs::symlink_metadata(&xdg).map(|m| m.is_dir() && m.uid() == uid && m.mode() & 0o077 == 0).unwrap_or(false);
    let root = xdg.join("hev/");
    if xdg.is_absolute() && own && root.as_os_str().len() <= MAX_ROOT_BYTES { root } else { fallback }
}

/// This user's root, made if missing (0700), checked if there.
pub fn get() -> Result<PathBuf, Failure> {
    let root = path();
    ensure(&root)?;
    Ok(root)
}

/// This user's root, in use for as long as it lives: a shared lock on the
/// directory, which every launcher, replay, benchmark and agent takes
/// before its processes put anything there. The last one out (the one that
/// then gets the lock alone) removes the directories iceoryx2 left empty
/// and the root itself, so nothing of the tool's stays in `/tmp` between
/// runs; one that finds the root removed under it makes it again.
#[derive(Debug)]
pub struct Held {
    lock: nix::fcntl::Flock<std::fs::File>,
    root: PathBuf,
}

impl Held {
    pub fn path(&self) -> &Path {
        &self.root
    }
}

/// Takes this user's root (see [`Held`]).
pub fn hold() -> Result<Held, Failure> {
    hold_at(path())
}

fn hold_at(root: PathBuf) -> Result<Held, Failure> {
    let failed = |what: &str, e: &dyn std::fmt::Display| Failure::runtime(format!("{what} {}: {e}", root.display()));
    loop {
        ensure(&root)?;
        let dir = match std::fs::File::open(&root) {
            Ok(d) => d,
            // removed by the last run out between the two: make it again
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(failed("opening", &e)),
        };
        let lock =
            nix::fcntl::Flock::lock(dir, nix::fcntl::FlockArg::LockShared).map_err(|(_, e)| failed("locking", &e))?;
        // the directory locked is the one at the path, not one removed meanwhile
        let held = lock.metadata().map_err(|e| failed("checking", &e))?;
        match std::fs::symlink_metadata(&root) {
            Ok(m) if m.ino() == held.ino() && m.dev() == held.dev() => return Ok(Held { lock, root }),
            _ => continue,
        }
    }
}

impl Drop for Held {
    fn drop(&mut self) {
        if self.lock.relock(nix::fcntl::FlockArg::LockExclusiveNonblock).is_ok() {
            remove_empty(&self.root);
        }
    }
}

/// Removes `dir` and the directories under it that hold nothing (no file
/// of any kind), deepest first; a directory with a file stays, as does
/// everything above it.
fn remove_empty(dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else { return false };
    let mut empty = true;
    for e in entries.filter_map(|e| e.ok()) {
        let is_dir = e.file_type().map(|t| t.is_dir()).unwrap_or(false);
        empty &= is_dir && remove_empty(&e.path());
    }
    empty && std::fs::remove_dir(dir).is_ok()
}

/// Makes `dir` (0700) or checks the one there: a directory of this user's,
/// closed to others; refused otherwise, with what is wrong and what to do.
pub fn ensure(dir: &Path) -> Result<(), Failure> {
    // without a trailing slash: `lstat("link/")` would follow the link
    let dir: &Path = &dir.components().collect::<PathBuf>();
    let uid = nix::unistd::geteuid().as_raw();
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(Failure::runtime(format!("creating {}: {e}", dir.display()))),
    }
    let m = std::fs::symlink_metadata(dir).map_err(|e| Failure::runtime(format!("checking {}: {e}", dir.display())))?;
    let wrong = if m.file_type().is_symlink() {
        Some("is a symbolic link".to_string())
    } else if !m.is_dir() {
        Some("is not a directory".to_string())
    } else if m.uid() != uid {
        Some(format!("belongs to uid {}, not to you (uid {uid})", m.uid()))
    } else if m.mode() & 0o077 != 0 {
        Some(format!("is open to others (mode {:04o}, not 0700)", m.permissions().mode() & 0o7777))
    } else {
        None
    };
    match wrong {
        None => Ok(()),
        Some(w) => Err(Failure::runtime(format!(
            "{} {w}: refusing to keep this run's iceoryx2 files there (another user could read or spoof its \
             events); remove it if it is yours, or set XDG_RUNTIME_DIR to a directory of your own",
            dir.display()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An empty directory of this test's own under the temporary directory.
    fn base(tag: &str) -> PathBuf {
        let base = std::env::temp_dir().join(format!("iox-root-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(&base).unwrap();
        base
    }

    #[test]
    fn the_last_holder_out_removes_the_root_unless_something_is_in_it() {
        let base = base("held");
        let root = base.join("hev");
        let a = hold_at(root.clone()).unwrap();
        let b = hold_at(root.clone()).unwrap();
        // what iceoryx2 leaves: empty node directories
        std::fs::create_dir_all(root.join("nodes/123")).unwrap();
        std::fs::create_dir_all(root.join("services")).unwrap();
        drop(a);
        assert!(root.join("nodes/123").exists(), "removed while another run holds it");
        drop(b);
        assert!(!root.exists(), "the last one out leaves it");
        // a root with a file in it (a live node of another tool) stays, and so does the file
        let c = hold_at(root.clone()).unwrap();
        std::fs::create_dir_all(root.join("nodes/456")).unwrap();
        std::fs::write(root.join("nodes/456/node"), b"x").unwrap();
        std::fs::create_dir_all(root.join("services")).unwrap();
        drop(c);
        assert!(root.join("nodes/456/node").exists() && !root.join("services").exists());
        // and one taken after the root was removed makes it again
        std::fs::remove_dir_all(&root).unwrap();
        let d = hold_at(root.clone()).unwrap();
        assert!(root.is_dir());
        drop(d);
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn a_root_is_made_0700_and_a_planted_one_is_refused() {
        let base = base("test");
        let fresh = base.join("fresh");
        ensure(&fresh).unwrap();
        assert_eq!(std::fs::metadata(&fresh).unwrap().mode() & 0o777, 0o700);
        ensure(&fresh).unwrap();
        let open = base.join("open");
        std::fs::create_dir(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = ensure(&open).unwrap_err().to_string();
        assert!(e.contains("open to others (mode 0777"), "{e}");
        let link = base.join("link");
        std::os::unix::fs::symlink(&fresh, &link).unwrap();
        let e = ensure(&link).unwrap_err().to_string();
        assert!(e.contains("is a symbolic link"), "{e}");
        let file = base.join("file");
        std::fs::write(&file, b"").unwrap();
        assert!(ensure(&file).unwrap_err().to_string().contains("not a directory"));
        // the path as `get` gives it, with its trailing slash, is not followed either
        let e = ensure(Path::new(&format!("{}/", link.display()))).unwrap_err().to_string();
        assert!(e.contains("is a symbolic link"), "{e}");
        if nix::unistd::geteuid().is_root() {
            let theirs = base.join("theirs");
            std::fs::DirBuilder::new().mode(0o700).create(&theirs).unwrap();
            std::os::unix::fs::chown(&theirs, Some(65534), Some(65534)).unwrap();
            let e = ensure(&theirs).unwrap_err().to_string();
            assert!(e.contains("belongs to uid 65534, not to you (uid 0)"), "{e}");
        }
        let _ = std::fs::remove_dir_all(&base);
    }
}

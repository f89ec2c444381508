//! The directory iceoryx2 keeps this tool's node files and event sockets in:
//! one per user, made 0700, and never one somebody else made.
//!
//! `$XDG_RUNTIME_DIR/hev/` when the session has a runtime directory (the
//! user's own, 0700, by the login manager), else `/tmp/hev-<uid>/`. Socket
//! paths have a length limit (108 bytes), so a runtime directory with a
//! long path is passed over for the short one under `/tmp`. A directory
//! found at that path that is not a directory (a symbolic link, a file),
//! belongs to another user, or lets others in is refused with a message: in
//! `/tmp` anybody could have made it first, to read or spoof a run's
//! events.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::Failure;

/// Longest root path taken from `$XDG_RUNTIME_DIR` (with the run's prefix
/// and iceoryx2's names, an event socket's path must stay under 108 bytes).
const MAX_ROOT_BYTES: usize = 40;

/// Where this user's root is (made or not).
pub fn path() -> PathBuf {
    let uid = nix::unistd::geteuid().as_raw();
    let fallback = PathBuf::from(format!("/tmp/hev-{uid}/"));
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

/// Makes `dir` (0700) or checks the one there: a directory of this user's,
/// closed to others; refused otherwise, with what is wrong and what to do.
pub fn ensure(dir: &Path) -> Result<(), Failure> {
    // without a trailing slash: `lstat("link/")` would follow the link
    let dir: &Path = &dir.components().collect::<PathBuf>();
    let uid = nix::unistd::geteuid().as_raw();
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(crate::Failure::runtime(format!("creating {}: {e}", dir.display()))),
    }
    let m = std::fs::symlink_metadata(dir)
        .map_err(|e| crate::Failure::runtime(format!("checking {}: {e}", dir.display())))?;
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
        Some(w) => Err(crate::Failure::runtime(format!(
            "{} {w}: refusing to keep this run's iceoryx2 files there (another user could read or spoof its \
             events); remove it if it is yours, or set XDG_RUNTIME_DIR to a directory of your own",
            dir.display()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_root_is_made_0700_and_a_planted_one_is_refused() {
        let base = std::env::temp_dir().join(format!("iox-root-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(&base).unwrap();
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

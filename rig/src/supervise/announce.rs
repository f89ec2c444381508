//! The launcher's account of the announcements: it knows which process it
//! started as which unit, so it can say which binary is wrong (the plant
//! checks them too, but knows only what a process says of itself).

use bus::{Announce, INTERFACE_HASH, UnitId, frames_that_differ};

use super::child::Child;
use crate::failure::Failure;

/// A unit's process as the launcher looks after it.
#[derive(Debug)]
pub(crate) struct Unit {
    pub id: UnitId,
    pub proc: Child,
    /// Its announcement checked out.
    pub announced: bool,
    /// Real time: how often it has been started again.
    pub restarts: u32,
    /// Real time: ended and not started again (the plant holds its safe state).
    pub gone: bool,
}

impl Unit {
    pub fn new(id: UnitId, proc: Child) -> Unit {
        Unit { id, proc, announced: false, restarts: 0, gone: false }
    }

    pub fn pid(&self) -> u32 {
        self.proc.pid()
    }
}

/// Refuses a process that announced itself as `claimed` when it was
/// started as `u`.
pub(crate) fn wrong_unit(u: &Unit, pid: u32, a: &Announce, when: &str) -> Failure {
    let as_what = a.unit_id().map(|c| c.name().to_string()).unwrap_or_else(|| format!("unit number {}", a.unit));
    Failure::Input(format!(
        "{} (pid {pid}, {}) announced itself as {as_what} (build {}){when}; the binary given for {} must be a build of {}",
        u.id.name(),
        u.proc.binary().display(),
        a.build(),
        u.id.name(),
        u.id.name()
    ))
}

/// Refuses an announcement of another interface (`when`: " before tick 0",
/// or empty during a run).
pub(crate) fn check_interface(u: &Unit, a: &Announce, when: &str) -> Result<(), Failure> {
    if a.interface_hash == INTERFACE_HASH {
        return Ok(());
    }
    // the process started, or (a remote unit's stand-in, a wrapper) what it started
    let binary = if a.pid == u.pid() { u.proc.binary().display().to_string() } else { a.binary() };
    Err(Failure::Input(format!(
        "refusing {} (pid {}, {binary}, build {}){when}: its interface hash is {:016x}, this network's is {:016x}; {}; rebuild it against this workspace's `bus`",
        u.id.name(),
        a.pid,
        a.build(),
        a.interface_hash,
        INTERFACE_HASH,
        frames_that_differ(a)
    )))
}

/// Matches announcements to the processes the launcher started: each must
/// name the unit it was started as and carry this build's interface hash.
pub(crate) fn check_announcements(units: &mut [Unit], heard: &[Announce]) -> Result<(), Failure> {
    for a in heard {
        // the process itself, or (a wrapper that did not exec) the unit it claims
        let Some(u) = units.iter_mut().skip(1).find(|u| u.pid() == a.pid) else {
            if let Some(u) = a.unit_id().and_then(|c| units.iter_mut().skip(1).find(|u| u.id == c)) {
                check_interface(u, a, " before tick 0")?;
                u.announced = true;
            }
            continue;
        };
        if a.unit_id() != Some(u.id) {
            return Err(wrong_unit(u, u.pid(), a, ""));
        }
        check_interface(u, a, " before tick 0")?;
        u.announced = true;
    }
    Ok(())
}

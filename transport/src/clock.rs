//! The monotonic clock shared by every process on the machine (so
//! timestamps taken in different processes compare), and CPU pinning.
//! Neither ever reaches a controller or the physics.

/// CLOCK_MONOTONIC in nanoseconds (0 if the clock cannot be read).
#[inline]
pub fn monotonic_ns() -> u64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
        Ok(t) => t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64,
        Err(_) => 0,
    }
}

/// Why a thread could not be pinned or given a priority.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ClockError {
    #[error("CPU {cpu}: {detail}")]
    NoSuchCpu { cpu: usize, detail: String },
    #[error("pinning to CPUs {cpus:?}: {detail} (is there such a CPU?)")]
    Pin { cpus: Vec<usize>, detail: String },
    #[error("SCHED_FIFO priority {0}: must be 1 to 99")]
    FifoRange(u8),
    #[error(
        "SCHED_FIFO priority {priority} is not allowed here ({os}; it needs CAP_SYS_NICE, e.g. root, or `ulimit -r` of at least {priority}, which is {rtprio}): running at normal priority"
    )]
    FifoNotAllowed { priority: u8, os: String, rtprio: String },
}

/// Restricts the calling thread (and the threads it starts afterwards) to
/// these CPUs. Empty: no change.
pub fn pin(cpus: &[usize]) -> Result<(), ClockError> {
    if cpus.is_empty() {
        return Ok(());
    }
    let mut set = nix::sched::CpuSet::new();
    for &c in cpus {
        set.set(c).map_err(|e| ClockError::NoSuchCpu { cpu: c, detail: e.to_string() })?;
    }
    nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set)
        .map_err(|e| ClockError::Pin { cpus: cpus.to_vec(), detail: e.to_string() })
}

/// Puts the calling thread (and the threads it starts afterwards) under
/// SCHED_FIFO at `priority` (1..99). `Err` says plainly why not (this
/// needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least `priority`).
#[allow(unsafe_code)]
pub fn set_fifo_priority(priority: u8) -> Result<(), ClockError> {
    if !(1..=99).contains(&priority) {
        return Err(ClockError::FifoRange(priority));
    }
    let param = libc::sched_param { sched_priority: priority as libc::c_int };
    // SAFETY: plain system call on the calling thread with a valid parameter
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes into the struct it is given
    let rtprio = if unsafe { libc::getrlimit(libc::RLIMIT_RTPRIO, &mut limit) } == 0 {
        format!("{}", limit.rlim_cur)
    } else {
        "unknown".into()
    };
    Err(ClockError::FifoNotAllowed { priority, os: e.to_string(), rtprio })
}

/// A unit's SCHED_FIFO priority in a run at `priority`: the plant, which
/// keeps the deadlines, one above the controllers, so its wake-up preempts
/// a controller still running (SCHED_FIFO does not share a CPU between
/// equals).
pub fn priority_of(unit: bus::UnitId, priority: u8) -> u8 {
    if unit == bus::UnitId::Plant { priority.saturating_add(1).min(99) } else { priority }
}

/// Puts the calling thread under SCHED_IDLE: it runs only when nothing
/// else wants the CPU (a process leaving a run, so its teardown does not
/// delay the units that go on). Best effort.
#[allow(unsafe_code)]
pub fn set_idle_priority() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: plain system call on the calling thread with a valid parameter
    let _ = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) };
}

/// The calling thread's scheduling policy is SCHED_FIFO.
#[allow(unsafe_code)]
pub fn is_fifo() -> bool {
    // SAFETY: plain system call
    unsafe { libc::sched_getscheduler(0) == libc::SCHED_FIFO }
}

/// The CPUs this process may run on.
pub fn available_cpus() -> Vec<usize> {
    match nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)) {
        Ok(set) => (0..nix::sched::CpuSet::count()).filter(|&c| set.is_set(c).unwrap_or(false)).collect(),
        Err(_) => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_moves_forward() {
        let a = monotonic_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = monotonic_ns();
        assert!(a > 0 && b >= a + 1_000_000, "{a} {b}");
    }

    #[test]
    fn the_plant_runs_one_level_above_the_controllers_within_fifos_range() {
        assert_eq!(priority_of(bus::UnitId::Plant, 50), 51);
        assert_eq!(priority_of(bus::UnitId::Plant, 99), 99);
        for u in bus::UnitId::CONTROLLERS {
            assert_eq!(priority_of(u, 50), 50, "{u:?}");
        }
    }

    #[test]
    fn pinning_to_what_we_have_works_and_to_nothing_is_a_no_op() {
        let cpus = available_cpus();
        assert!(!cpus.is_empty());
        let t = std::thread::spawn(move || {
            pin(&cpus[..1]).unwrap();
            available_cpus()
        });
        assert_eq!(t.join().unwrap().len(), 1);
        assert!(pin(&[]).is_ok());
        assert!(pin(&[100_000]).is_err());
    }
}

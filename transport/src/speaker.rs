//! Who speaks for a unit in real time: a process started during a run (a
//! restart, a swap) is silent until the launcher's roster names it, and one
//! replaced leaves a little after the hand-over.

use bus::UnitId;

use crate::messages::Roster;

/// What a real-time controller process does with its frame of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Voice {
    /// The roster names it (or names nobody and it was there first): send.
    Speak,
    /// Another process speaks for the unit: step in its shadow, send nothing.
    Silent,
    /// It spoke and has been replaced this long: leave.
    Leave,
}

/// Who speaks for a unit, as one of its processes sees the launcher's
/// [`Roster`]: so exactly one process speaks for a unit on any tick.
#[derive(Debug, Clone, Copy)]
pub struct Speaker {
    unit: UnitId,
    pid: u32,
    /// Started during the run (a restart, a swap): silent until named.
    wait_to_be_named: bool,
    spoke: bool,
}

impl Speaker {
    /// A process replaced in a swap leaves this many ticks after the
    /// hand-over (its teardown away from the new process's first ticks).
    pub const LEAVE_AFTER_TICKS: u64 = 250;

    pub fn new(unit: UnitId, pid: u32, wait_to_be_named: bool) -> Speaker {
        Speaker { unit, pid, wait_to_be_named, spoke: false }
    }

    /// Its voice on tick `k` under roster `r`.
    pub fn voice(&self, r: &Roster, k: u64) -> Voice {
        let i = self.unit.index();
        let named = r.named(i, k);
        if named == self.pid || (named == 0 && !self.wait_to_be_named) {
            return Voice::Speak;
        }
        if self.spoke && k >= r.since_tick[i] + Self::LEAVE_AFTER_TICKS {
            return Voice::Leave;
        }
        Voice::Silent
    }

    /// It sent its frame of a tick.
    pub fn spoke(&mut self) {
        self.spoke = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exactly_one_process_speaks_for_a_unit() {
        let u = UnitId::HvcEcu;
        let i = u.index();
        let mut first = Speaker::new(u, 11, false);
        let mut second = Speaker::new(u, 51, true);
        let mut r = Roster::default();
        // nobody named: the first process speaks, one started during the run waits
        assert_eq!((first.voice(&r, 0), second.voice(&r, 0)), (Voice::Speak, Voice::Silent));
        first.spoke();
        (r.prev_pid[i], r.pid[i], r.since_tick[i]) = (11, 51, 300);
        for k in [299, 300, 549, 550] {
            let (a, b) = (first.voice(&r, k), second.voice(&r, k));
            let want = match k {
                299 => (Voice::Speak, Voice::Silent),
                550 => (Voice::Leave, Voice::Speak),
                _ => (Voice::Silent, Voice::Speak),
            };
            assert_eq!((a, b), want, "tick {k}");
        }
        second.spoke();
        // a process that never spoke does not leave; it stays silent
        let idle = Speaker::new(u, 77, true);
        assert_eq!(idle.voice(&r, 10_000), Voice::Silent);
    }
}

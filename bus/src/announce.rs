//! Who a unit is: its announcement before tick 0 (unit, pid, binary,
//! build, and the layout of the frames it was built with), its check
//! against this build, and the roster that names which process speaks for
//! a unit in real time.

// `ZeroCopySend` is an `unsafe` trait (see `frames`).
#![allow(unsafe_code)]

use crate::frames::zero_copy;
use crate::lockstep::Breach;
use crate::{FRAME_HASHES, FRAME_NAMES, INTERFACE_HASH, UnitId};

/// A unit's announcement before tick 0: who it is, which build, and the
/// layout of the frames it was built with. Not a per-tick frame and not part
/// of the interface hash, so that a unit of another build can still say so;
/// its own layout is versioned in its type name.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Announce {
    /// The unit's [`INTERFACE_HASH`].
    pub interface_hash: u64,
    /// [`FRAME_HASHES`]: one per frame, to tell which one differs.
    pub frame_hashes: [u64; 6],
    pub pid: u32,
    /// [`UnitId`] as its index in [`UnitId::ALL`].
    pub unit: u32,
    pub binary_len: u32,
    pub build_len: u32,
    /// [`Announce::HELLO`] on start; [`Announce::READY`] once every port of
    /// the unit exists (the plant starts tick 0 only when all are ready).
    pub state: u32,
    pub reserved: u32,
    /// The executable's path, UTF-8, truncated to 256 bytes.
    pub binary: [u8; 256],
    /// A free-form build label (crate name and version).
    pub build: [u8; 64],
}
zero_copy!(Announce, "bus::Announce.v2");

impl Announce {
    pub const HELLO: u32 = 0;
    pub const READY: u32 = 1;

    pub fn new(unit: UnitId, pid: u32, binary: &str, build: &str) -> Announce {
        let mut a = Announce {
            interface_hash: INTERFACE_HASH,
            frame_hashes: FRAME_HASHES,
            pid,
            unit: unit.index() as u32,
            binary_len: 0,
            build_len: 0,
            state: Announce::HELLO,
            reserved: 0,
            binary: [0; 256],
            build: [0; 64],
        };
        let b = truncate_utf8(binary, 256);
        a.binary[..b.len()].copy_from_slice(b.as_bytes());
        a.binary_len = b.len() as u32;
        let b = truncate_utf8(build, 64);
        a.build[..b.len()].copy_from_slice(b.as_bytes());
        a.build_len = b.len() as u32;
        a
    }

    pub fn binary(&self) -> String {
        String::from_utf8_lossy(&self.binary[..(self.binary_len as usize).min(256)]).into_owned()
    }

    pub fn build(&self) -> String {
        String::from_utf8_lossy(&self.build[..(self.build_len as usize).min(64)]).into_owned()
    }

    pub fn unit_id(&self) -> Option<UnitId> {
        UnitId::ALL.get(self.unit as usize).copied()
    }
}

pub fn truncate_utf8(s: &str, max: usize) -> &str {
    let mut end = s.len().min(max);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// Which process speaks for each unit, published by the launcher (history
/// 1, so a process that starts late reads the latest). Per unit
/// ([`UnitId::index`]): `pid` from tick `since_tick` on, `prev_pid`
/// before it; a pid of 0 names nobody (whoever runs as the unit speaks). A
/// real-time controller publishes its frame of tick k only when the roster
/// names it for k; one named before and no longer has been replaced and
/// leaves. So a unit changes hands at a tick boundary both sides agree on.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Roster {
    pub since_tick: [u64; 6],
    pub pid: [u32; 6],
    pub prev_pid: [u32; 6],
}
zero_copy!(Roster, "bus::Roster.v1");

impl Roster {
    /// Who speaks for unit `i` on tick `k` (0: nobody named).
    pub fn named(&self, i: usize, k: u64) -> u32 {
        match (self.since_tick.get(i), self.pid.get(i), self.prev_pid.get(i)) {
            (Some(&since), Some(&pid), Some(&prev)) => {
                if k >= since {
                    pid
                } else {
                    prev
                }
            }
            _ => 0,
        }
    }
}

/// Which frames differ between an announcement and this build.
pub fn differing_frames(a: &Announce) -> Vec<&'static str> {
    FRAME_NAMES
        .iter()
        .zip(a.frame_hashes.iter().zip(FRAME_HASHES.iter()))
        .filter(|(_, (x, y))| x != y)
        .map(|(n, _)| *n)
        .collect()
}

/// "frames that differ: mg2", or "the frame layouts differ" when no single
/// frame's hash tells.
pub fn frames_that_differ(a: &Announce) -> String {
    let diff = differing_frames(a);
    if diff.is_empty() {
        "the frame layouts differ".to_string()
    } else {
        format!("frames that differ: {}", diff.join(", "))
    }
}

/// Checks an announcement against this build: `Err` refuses the unit.
pub fn check_announcement(a: &Announce) -> Result<UnitId, Breach> {
    let Some(unit) = a.unit_id() else {
        return Err(Breach::Refused(format!(
            "a process (pid {}, binary {}) announced unit number {}, which this network does not have",
            a.pid,
            a.binary(),
            a.unit
        )));
    };
    if a.interface_hash != INTERFACE_HASH {
        return Err(Breach::Refused(format!(
            "refusing {} (pid {}, binary {}, build {}): its interface hash is {:016x}, this network's is {:016x}; {}",
            unit.name(),
            a.pid,
            a.binary(),
            a.build(),
            a.interface_hash,
            INTERFACE_HASH,
            frames_that_differ(a)
        )));
    }
    Ok(unit)
}

//! Who a unit is: its announcement before tick 0 (unit, pid, binary, build, and the layout of the frames it was built
//! with), and its check against this build.

// `ZeroCopySend` is an `unsafe` trait (see `frames`).
#![allow(unsafe_code)]

use crate::frames::zero_copy;
use crate::lockstep::Breach;
use crate::{FRAME_HASHES, FRAME_NAMES, INTERFACE_HASH, UnitId};

/// A unit's announcement before tick 0: who it is, which build, and the layout of the frames it was built with. Not a
/// per-tick frame and not part of the interface hash, so that a unit of another build can still say so; its own layout
/// is versioned in its type name.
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
    /// [`Announce::HELLO`] on start; [`Announce::READY`] once every port of the unit exists (the plant starts tick 0
    /// only when all are ready).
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
        let (mut binary_bytes, mut build_bytes) = ([0; 256], [0; 64]);
        Announce {
            interface_hash: INTERFACE_HASH,
            frame_hashes: FRAME_HASHES,
            pid,
            unit: unit.index() as u32,
            binary_len: put_str(&mut binary_bytes, binary),
            build_len: put_str(&mut build_bytes, build),
            state: Announce::HELLO,
            reserved: 0,
            binary: binary_bytes,
            build: build_bytes,
        }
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

/// The longest start of `s` of at most `max` bytes that is whole characters.
fn truncate_utf8(s: &str, max: usize) -> &str {
    let mut end = s.len().min(max);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// Copies as much of `s` as fits (whole characters) into `dst`; returns its length.
pub fn put_str(dst: &mut [u8], s: &str) -> u32 {
    let s = truncate_utf8(s, dst.len());
    dst[..s.len()].copy_from_slice(s.as_bytes());
    s.len() as u32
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

/// "frames that differ: mg2", or "the frame layouts differ" when no single frame's hash tells.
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
    let (pid, bin, n, hash) = (a.pid, a.binary(), a.unit, a.interface_hash);
    let Some(unit) = a.unit_id() else {
        let m =
            format!("a process (pid {pid}, binary {bin}) announced unit number {n}, which this network does not have");
        return Err(Breach::Refused(m));
    };
    if hash != INTERFACE_HASH {
        let (name, build, frames) = (unit.name(), a.build(), frames_that_differ(a));
        return Err(Breach::Refused(format!(
            "refusing {name} (pid {pid}, binary {bin}, build {build}): its interface hash is {hash:016x}, this network's is {INTERFACE_HASH:016x}; {frames}"
        )));
    }
    Ok(unit)
}

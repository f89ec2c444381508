//! The transport's own messages between the launcher, the plant, `launch
//! swap` and the watchers: progress, a unit's process gone, swap requests
//! and answers, the roster, the monitor's snapshot. None of them reaches a
//! controller or the tick contract's frames.

// iceoryx2's `ZeroCopySend` derive emits an `unsafe impl`: these are
// `#[repr(C)]` plain data, which is what the trait requires.
#![allow(unsafe_code)]

use bus::{BusFrames, UnitId, put_str};
use iceoryx2::prelude::ZeroCopySend;

/// The plant's progress, published now and then for whoever watches (the
/// launcher's progress bar). Not part of the lockstep.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("bus::Progress.v1")]
pub struct Progress {
    /// Ticks simulated so far.
    pub tick: u64,
    pub ticks_total: u64,
}

/// The launcher tells a real-time plant that a unit's process has ended
/// (liveness from outside: the plant declares it lost at once, without
/// waiting for its misses). Not part of the lockstep.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("bus::UnitDown.v1")]
pub struct UnitDown {
    /// The unit's number ([`UnitId::index`]).
    pub unit: u32,
    pub pid: u32,
    /// Its exit status, or -1 when a signal ended it.
    pub exit_code: i32,
    /// The signal that ended it, or 0.
    pub signal: i32,
}

/// `launch swap`'s request to the launcher of a running real-time session:
/// run `binary` as `unit` instead.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("bus::SwapRequest.v1")]
pub struct SwapRequest {
    pub request_id: u64,
    pub unit: u32,
    pub binary_len: u32,
    /// The binary's absolute path, UTF-8.
    pub binary: [u8; 1024],
}

impl SwapRequest {
    /// `None` when the path does not fit.
    pub fn new(request_id: u64, unit: UnitId, binary: &str) -> Option<SwapRequest> {
        if binary.len() > 1024 {
            return None;
        }
        let mut r =
            SwapRequest { request_id, unit: unit.index() as u32, binary_len: binary.len() as u32, binary: [0; 1024] };
        r.binary[..binary.len()].copy_from_slice(binary.as_bytes());
        Some(r)
    }

    pub fn binary(&self) -> String {
        String::from_utf8_lossy(&self.binary[..(self.binary_len as usize).min(1024)]).into_owned()
    }

    pub fn unit_id(&self) -> Option<UnitId> {
        UnitId::ALL.get(self.unit as usize).copied()
    }
}

/// The launcher's answers to a [`SwapRequest`]: progress lines, then one
/// that is final.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("bus::SwapReply.v1")]
pub struct SwapReply {
    pub request_id: u64,
    /// [`SwapReply::PROGRESS`], [`SwapReply::DONE`] or [`SwapReply::FAILED`].
    pub status: u32,
    pub message_len: u32,
    pub message: [u8; 512],
}

impl SwapReply {
    pub const PROGRESS: u32 = 0;
    pub const DONE: u32 = 1;
    pub const FAILED: u32 = 2;

    pub fn new(request_id: u64, status: u32, message: &str) -> SwapReply {
        let mut bytes = [0; 512];
        SwapReply { request_id, status, message_len: put_str(&mut bytes, message), message: bytes }
    }

    pub fn message(&self) -> String {
        String::from_utf8_lossy(&self.message[..(self.message_len as usize).min(512)]).into_owned()
    }
}

/// Which process speaks for each unit, published by the launcher (history
/// 1, so a process that starts late reads the latest). Per unit
/// ([`UnitId::index`]): `pid` from tick `since_tick` on, `prev_pid`
/// before it; a pid of 0 names nobody (whoever runs as the unit speaks). A
/// real-time controller publishes its frame of tick k only when the roster
/// names it for k; one named before and no longer has been replaced and
/// leaves. So a unit changes hands at a tick boundary both sides agree on.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("bus::Roster.v1")]
pub struct Roster {
    pub since_tick: [u64; 6],
    pub pid: [u32; 6],
    pub prev_pid: [u32; 6],
}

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

/// Events a snapshot holds, and the bytes of each one's text.
pub const EVENTS: usize = 6;
pub const EVENT_TEXT: usize = 96;

/// The latest of a running network.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("transport::MonitorSnapshot.v1")]
pub struct Snapshot {
    /// The frames of the snapshot's tick (`row.sensors.tick`), as recorded.
    pub row: BusFrames,
    pub ticks_total: u64,
    /// Wall time since tick 0.
    pub wall_ns: u64,
    /// Real time: each controller's deadline misses so far (frame order).
    pub misses: [u64; 5],
    /// Real time: the controllers lost now (bit i: frame order).
    pub lost_bits: u32,
    pub realtime_flag: u32,
    /// Each controller's answer on this tick, ns after the bus frame (0: not in).
    pub response_ns: [u32; 5],
    /// Events so far (the newest [`EVENTS`] are in `events`).
    pub events_count: u32,
    /// The latest events, newest first, UTF-8, zero-padded.
    pub events: [[u8; EVENT_TEXT]; EVENTS],
    /// 1 on the run's last snapshot.
    pub final_flag: u32,
    pub reserved: u32,
}

impl Default for Snapshot {
    fn default() -> Snapshot {
        Snapshot {
            row: BusFrames::default(),
            ticks_total: 0,
            wall_ns: 0,
            misses: [0; 5],
            lost_bits: 0,
            realtime_flag: 0,
            response_ns: [0; 5],
            events_count: 0,
            events: [[0; EVENT_TEXT]; EVENTS],
            final_flag: 0,
            reserved: 0,
        }
    }
}

impl Snapshot {
    /// The events it holds, newest first.
    pub fn events(&self) -> Vec<String> {
        let n = (self.events_count as usize).min(EVENTS);
        self.events[..n]
            .iter()
            .map(|e| {
                let end = e.iter().position(|&b| b == 0).unwrap_or(EVENT_TEXT);
                String::from_utf8_lossy(&e[..end]).into_owned()
            })
            .collect()
    }
}

/// Rows a [`Rows`] batch holds.
pub const ROWS: usize = 32;
/// Calibration events a [`Rows`] batch holds (the most a tick applies
/// is [`bus::calibration::MAX_PER_TICK`]; more in a batch are counted).
pub const ROWS_CALIBRATIONS: usize = 16;

/// Every tick's frames, in batches, for a view that plots them at full
/// rate (the browser desk): ticks `first_tick ..first_tick + rows_count`,
/// and the calibration events applied in them. Published by the plant on
/// the `rows` service; a reader too slow for it loses batches (the
/// service overwrites the oldest), never the run's time.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("transport::Rows.v1")]
pub struct Rows {
    pub first_tick: u64,
    pub rows_count: u32,
    /// 1 on the run's last batch.
    pub final_flag: u32,
    /// Events applied in these ticks (the first [`ROWS_CALIBRATIONS`] are in `calibrations`).
    pub calibrations_count: u32,
    pub realtime_flag: u32,
    pub calibrations: [bus::CalEvent; ROWS_CALIBRATIONS],
    pub rows: [BusFrames; ROWS],
}

impl Default for Rows {
    fn default() -> Rows {
        Rows {
            first_tick: 0,
            rows_count: 0,
            final_flag: 0,
            calibrations_count: 0,
            realtime_flag: 0,
            calibrations: [bus::CalEvent::default(); ROWS_CALIBRATIONS],
            rows: [BusFrames::default(); ROWS],
        }
    }
}

impl Rows {
    /// The rows it holds.
    pub fn rows(&self) -> &[BusFrames] {
        &self.rows[..(self.rows_count as usize).min(ROWS)]
    }

    /// The calibration events it holds.
    pub fn calibrations(&self) -> &[bus::CalEvent] {
        &self.calibrations[..(self.calibrations_count as usize).min(ROWS_CALIBRATIONS)]
    }
}

/// A controller's frame fields sent from CAN (`launch run --can-server`, by a unit the network file lets be
/// overridden): the plant sets them in that unit's frame of the next tick it collects, which it records and
/// applies as it came, and hands the override to its observers (the recorder writes `can_overrides.csv`).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("transport::FrameOverride.v1")]
pub struct FrameOverride {
    /// The frame (of [`bus::FRAMES`]: 1 driver to 5 mg2).
    pub frame_index: u32,
    /// The CAN message it came in.
    pub can_id: u32,
    /// Bit i: field i is set (never the tick).
    pub fields_mask: u64,
    pub values: [f64; bus::MAX_FIELDS],
}

impl Default for FrameOverride {
    fn default() -> FrameOverride {
        FrameOverride { frame_index: 0, can_id: 0, fields_mask: 0, values: [0.0; bus::MAX_FIELDS] }
    }
}

//! The XCP protocol layer (ASAM MCD-1 XCP 1.x), pure: a command packet in,
//! its response out, and the DAQ lists sampled on an event into DTO
//! packets. No socket, no clock, no allocation that a packet can make
//! unbounded: every count a master asks for is checked against the fixed
//! limits below first.
//!
//! Byte order Intel, address granularity byte, no block modes, seed and
//! key for calibration and DAQ when the slave has a secret ([`seedkey`]),
//! dynamic DAQ with absolute ODT numbers as packet identifiers and
//! 4-byte timestamps in units of 1 ms (the tick).

/// Largest command or response packet.
pub const MAX_CTO: usize = 255;
/// Largest DAQ packet (fits an Ethernet frame with its UDP header).
pub const MAX_DTO: usize = 1400;
/// DAQ lists a master may allocate.
pub const MAX_DAQ: usize = 32;
/// ODTs in all lists together: their absolute numbers are PIDs 0..=0xFB.
pub const MAX_ODTS: usize = 0xFC;
/// Entries in one ODT, and in all together.
pub const MAX_ENTRIES_PER_ODT: usize = 255;
pub const MAX_ENTRIES: usize = 8192;
/// Largest ODT entry (an f64).
pub const MAX_ENTRY_SIZE: u8 = 8;
/// Bytes of a DAQ timestamp.
pub const TIMESTAMP_SIZE: usize = 4;

/// Command codes (the packet's first byte).
pub mod cmd {
    pub const CONNECT: u8 = 0xFF;
    pub const DISCONNECT: u8 = 0xFE;
    pub const GET_STATUS: u8 = 0xFD;
    pub const SYNCH: u8 = 0xFC;
    pub const GET_COMM_MODE_INFO: u8 = 0xFB;
    pub const GET_ID: u8 = 0xFA;
    pub const GET_SEED: u8 = 0xF8;
    pub const UNLOCK: u8 = 0xF7;
    pub const SET_MTA: u8 = 0xF6;
    pub const UPLOAD: u8 = 0xF5;
    pub const SHORT_UPLOAD: u8 = 0xF4;
    pub const DOWNLOAD: u8 = 0xF0;
    pub const SHORT_DOWNLOAD: u8 = 0xED;
    pub const CLEAR_DAQ_LIST: u8 = 0xE3;
    pub const SET_DAQ_PTR: u8 = 0xE2;
    pub const WRITE_DAQ: u8 = 0xE1;
    pub const SET_DAQ_LIST_MODE: u8 = 0xE0;
    pub const START_STOP_DAQ_LIST: u8 = 0xDE;
    pub const START_STOP_SYNCH: u8 = 0xDD;
    pub const GET_DAQ_CLOCK: u8 = 0xDC;
    pub const GET_DAQ_PROCESSOR_INFO: u8 = 0xDA;
    pub const GET_DAQ_RESOLUTION_INFO: u8 = 0xD9;
    pub const GET_DAQ_EVENT_INFO: u8 = 0xD7;
    pub const FREE_DAQ: u8 = 0xD6;
    pub const ALLOC_DAQ: u8 = 0xD5;
    pub const ALLOC_ODT: u8 = 0xD4;
    pub const ALLOC_ODT_ENTRY: u8 = 0xD3;
}

/// Error codes (a response `0xFE code`).
pub mod err {
    pub const CMD_SYNCH: u8 = 0x00;
    pub const CMD_BUSY: u8 = 0x10;
    pub const DAQ_ACTIVE: u8 = 0x11;
    pub const CMD_UNKNOWN: u8 = 0x20;
    pub const CMD_SYNTAX: u8 = 0x21;
    pub const OUT_OF_RANGE: u8 = 0x22;
    pub const WRITE_PROTECTED: u8 = 0x23;
    pub const ACCESS_LOCKED: u8 = 0x25;
    pub const MODE_NOT_VALID: u8 = 0x27;
    pub const SEQUENCE: u8 = 0x29;
    pub const DAQ_CONFIG: u8 = 0x2A;
    pub const MEMORY_OVERFLOW: u8 = 0x30;
}

/// A positive response's first byte, and an error's.
pub const RES: u8 = 0xFF;
pub const ERR: u8 = 0xFE;

/// What the slave's memory is: measurements to read, characteristics to
/// write (a write is a calibration request, checked here for its range).
pub trait Memory {
    /// `out.len()` bytes at `addr`; `Err(code)` if any is outside what can be read.
    fn read(&self, ext: u8, addr: u32, out: &mut [u8]) -> Result<(), u8>;
    /// Writes `data` at `addr`; `Err(code)` if refused (nothing changes then).
    fn write(&mut self, ext: u8, addr: u32, data: &[u8]) -> Result<(), u8>;
    /// Where the `size` bytes at `addr` are in [`Memory::image`], if they
    /// are part of it: a DAQ entry found there when it is written is
    /// sampled by a copy from the image, not by a `read` each tick.
    fn locate(&self, _ext: u8, _addr: u32, _size: usize) -> Option<usize> {
        None
    }
    /// The bytes [`Memory::locate`] points into, as of the latest tick.
    fn image(&self) -> &[u8] {
        &[]
    }
}

/// An event channel: its name and its cycle in ticks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EventChannel {
    pub name: &'static str,
    /// At most 8 characters (the A2L's EVENT_CHANNEL_SHORT_NAME).
    pub short_name: &'static str,
    pub cycle_ticks: u64,
}

/// The network's event channels: the tick and two rasters.
pub const EVENTS: [EventChannel; 3] = [
    EventChannel { name: "tick_1ms", short_name: "tick_1ms", cycle_ticks: 1 },
    EventChannel { name: "raster_10ms", short_name: "r_10ms", cycle_ticks: 10 },
    EventChannel { name: "raster_100ms", short_name: "r_100ms", cycle_ticks: 100 },
];

mod daq;
pub mod seedkey;

use daq::{DaqList, Phase, Plan};
use seedkey::{Locks, Secret, Unlocked};

/// The slave's state.
#[derive(Debug, Clone)]
pub struct Slave {
    connected: bool,
    mta: (u8, u32),
    lists: Vec<DaqList>,
    /// The running lists, compiled (`None`: again at the next sample).
    plan: Option<Plan>,
    phase: Phase,
    odts: usize,
    entries: usize,
    ptr: Option<(usize, usize, usize)>,
    /// Where GET_ID's and the event names' text is (uploaded via the MTA).
    id_addr: u32,
    id_len: u32,
    event_name_addr: fn(usize) -> u32,
    /// The latest tick (GET_DAQ_CLOCK).
    pub tick: u64,
    /// Seed and key: what is locked in this session.
    locks: Locks,
}

fn u16_at(p: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([p[i], p[i + 1]])
}

fn u32_at(p: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]])
}

/// A command's name and shortest packet.
const COMMANDS: &[(u8, &str, usize)] = &[
    (cmd::CONNECT, "CONNECT", 2),
    (cmd::DISCONNECT, "DISCONNECT", 1),
    (cmd::GET_STATUS, "GET_STATUS", 1),
    (cmd::SYNCH, "SYNCH", 1),
    (cmd::GET_COMM_MODE_INFO, "GET_COMM_MODE_INFO", 1),
    (cmd::GET_ID, "GET_ID", 2),
    (cmd::GET_SEED, "GET_SEED", 3),
    (cmd::UNLOCK, "UNLOCK", 2),
    (cmd::SET_MTA, "SET_MTA", 8),
    (cmd::UPLOAD, "UPLOAD", 2),
    (cmd::SHORT_UPLOAD, "SHORT_UPLOAD", 8),
    (cmd::DOWNLOAD, "DOWNLOAD", 2),
    (cmd::SHORT_DOWNLOAD, "SHORT_DOWNLOAD", 8),
    (cmd::CLEAR_DAQ_LIST, "CLEAR_DAQ_LIST", 4),
    (cmd::SET_DAQ_PTR, "SET_DAQ_PTR", 6),
    (cmd::WRITE_DAQ, "WRITE_DAQ", 8),
    (cmd::SET_DAQ_LIST_MODE, "SET_DAQ_LIST_MODE", 8),
    (cmd::START_STOP_DAQ_LIST, "START_STOP_DAQ_LIST", 4),
    (cmd::START_STOP_SYNCH, "START_STOP_SYNCH", 2),
    (cmd::GET_DAQ_CLOCK, "GET_DAQ_CLOCK", 1),
    (cmd::GET_DAQ_PROCESSOR_INFO, "GET_DAQ_PROCESSOR_INFO", 1),
    (cmd::GET_DAQ_RESOLUTION_INFO, "GET_DAQ_RESOLUTION_INFO", 1),
    (cmd::GET_DAQ_EVENT_INFO, "GET_DAQ_EVENT_INFO", 4),
    (cmd::FREE_DAQ, "FREE_DAQ", 1),
    (cmd::ALLOC_DAQ, "ALLOC_DAQ", 4),
    (cmd::ALLOC_ODT, "ALLOC_ODT", 5),
    (cmd::ALLOC_ODT_ENTRY, "ALLOC_ODT_ENTRY", 6),
];

/// The name of a command code (for logs).
pub fn command_name(code: u8) -> &'static str {
    COMMANDS.iter().find(|c| c.0 == code).map(|c| c.1).unwrap_or("unknown command")
}

type Reply = Result<(), u8>;

impl Slave {
    /// A slave whose GET_ID text (`id_len` bytes) is at `id_addr`, and event
    /// `e`'s name at `event_name_addr(e)`.
    pub fn new(id_addr: u32, id_len: u32, event_name_addr: fn(usize) -> u32) -> Slave {
        Slave {
            connected: false,
            mta: (0, 0),
            lists: Vec::new(),
            plan: None,
            phase: Phase::Free,
            odts: 0,
            entries: 0,
            ptr: None,
            id_addr,
            id_len,
            event_name_addr,
            tick: 0,
            locks: Locks::new(None),
        }
    }

    /// The slave with calibration and DAQ locked in every session until
    /// unlocked by seed and key under `secret` (`None`: open).
    pub fn with_secret(mut self, secret: Option<Secret>) -> Slave {
        self.locks = Locks::new(secret);
        self
    }

    /// The resources locked now (GET_STATUS's protection status).
    pub fn locked(&self) -> u8 {
        self.locks.locked
    }

    pub fn connected(&self) -> bool {
        self.connected
    }

    /// Ends the session (the master is gone): DAQ stops, its lists are freed.
    pub fn reset(&mut self) {
        let locks = self.locks.relocked();
        *self = Slave { tick: self.tick, locks, ..Slave::new(self.id_addr, self.id_len, self.event_name_addr) };
    }

    /// Handles one command packet; the response (if any: a slave that is
    /// not connected ignores all but CONNECT) goes into `out` (cleared first).
    pub fn command(&mut self, p: &[u8], mem: &mut dyn Memory, out: &mut Vec<u8>) {
        out.clear();
        let Some(&code) = p.first() else {
            return;
        };
        if !self.connected && code != cmd::CONNECT {
            return;
        }
        let Some(&(_, _, min_len)) = COMMANDS.iter().find(|c| c.0 == code) else {
            out.extend_from_slice(&[ERR, err::CMD_UNKNOWN]);
            return;
        };
        if p.len() < min_len || p.len() > MAX_CTO {
            out.extend_from_slice(&[ERR, err::CMD_SYNTAX]);
            return;
        }
        if self.locks.locked & seedkey::guarding(code) != 0 {
            out.extend_from_slice(&[ERR, err::ACCESS_LOCKED]);
            return;
        }
        out.push(RES);
        let r = self.dispatch(code, p, mem, out);
        if let Err(e) = r {
            out.clear();
            out.extend_from_slice(&[ERR, e]);
        }
    }

    fn dispatch(&mut self, code: u8, p: &[u8], mem: &mut dyn Memory, out: &mut Vec<u8>) -> Reply {
        match code {
            cmd::CONNECT => self.connect(out),
            cmd::DISCONNECT => {
                self.reset();
                Ok(())
            }
            cmd::GET_STATUS => {
                let running = if self.daq_running() { 0x40 } else { 0 };
                out.extend_from_slice(&[running, self.locks.locked, 0, 0, 0]);
                Ok(())
            }
            cmd::GET_SEED => self.locks.get_seed(p[1], p[2], out),
            cmd::UNLOCK => match self.locks.unlock(p, out)? {
                Unlocked::Yes => Ok(()),
                Unlocked::WrongKey => {
                    // the spec's disconnected state: a new guess needs a new session and seed
                    self.reset();
                    Err(err::ACCESS_LOCKED)
                }
            },
            cmd::SYNCH => Err(err::CMD_SYNCH),
            cmd::GET_COMM_MODE_INFO => {
                out.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0x10]);
                Ok(())
            }
            cmd::GET_ID => {
                // mode 0: the text is uploaded from the MTA
                self.mta = (0, self.id_addr);
                out.extend_from_slice(&[0, 0, 0]);
                out.extend_from_slice(&self.id_len.to_le_bytes());
                Ok(())
            }
            cmd::SET_MTA => {
                self.mta = (p[3], u32_at(p, 4));
                Ok(())
            }
            cmd::UPLOAD => self.upload(p[1] as usize, self.mta, mem, out),
            cmd::SHORT_UPLOAD => self.upload(p[1] as usize, (p[3], u32_at(p, 4)), mem, out),
            cmd::DOWNLOAD => {
                let n = p[1] as usize;
                let data = p.get(2..2 + n).ok_or(err::CMD_SYNTAX)?;
                self.download(self.mta, data, mem)
            }
            cmd::SHORT_DOWNLOAD => {
                let n = p[1] as usize;
                let data = p.get(8..8 + n).ok_or(err::CMD_SYNTAX)?;
                self.download((p[3], u32_at(p, 4)), data, mem)
            }
            _ => self.daq_command(code, p, &*mem, out),
        }
    }

    fn connect(&mut self, out: &mut Vec<u8>) -> Reply {
        if !self.connected {
            self.reset();
        }
        self.connected = true;
        // resources: CAL/PAG and DAQ; Intel byte order, byte granularity,
        // GET_COMM_MODE_INFO available; MAX_CTO, MAX_DTO; versions 1, 1
        out.extend_from_slice(&[0x05, 0x80, MAX_CTO as u8]);
        out.extend_from_slice(&(MAX_DTO as u16).to_le_bytes());
        out.extend_from_slice(&[1, 1]);
        Ok(())
    }

    fn upload(&mut self, n: usize, at: (u8, u32), mem: &dyn Memory, out: &mut Vec<u8>) -> Reply {
        if n == 0 || n > MAX_CTO - 1 {
            return Err(err::OUT_OF_RANGE);
        }
        let start = out.len();
        out.resize(start + n, 0);
        mem.read(at.0, at.1, &mut out[start..])?;
        self.mta = (at.0, at.1.wrapping_add(n as u32));
        Ok(())
    }

    fn download(&mut self, at: (u8, u32), data: &[u8], mem: &mut dyn Memory) -> Reply {
        if data.is_empty() {
            return Err(err::OUT_OF_RANGE);
        }
        mem.write(at.0, at.1, data)?;
        self.mta = (at.0, at.1.wrapping_add(data.len() as u32));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 64 bytes at 0x1000 (their index as value), writable 0x2000..0x2008.
    pub(crate) struct Mem {
        pub(crate) cal: [u8; 8],
    }

    impl Memory for Mem {
        fn read(&self, _ext: u8, addr: u32, out: &mut [u8]) -> Result<(), u8> {
            for (i, b) in out.iter_mut().enumerate() {
                let a = addr as usize + i;
                *b = match a {
                    0x1000..0x1040 => (a - 0x1000) as u8,
                    0x2000..0x2008 => self.cal[a - 0x2000],
                    _ => return Err(err::OUT_OF_RANGE),
                };
            }
            Ok(())
        }

        fn write(&mut self, _ext: u8, addr: u32, data: &[u8]) -> Result<(), u8> {
            if addr != 0x2000 || data.len() != 8 {
                return Err(err::WRITE_PROTECTED);
            }
            self.cal.copy_from_slice(data);
            Ok(())
        }
    }

    pub(crate) fn run(s: &mut Slave, m: &mut Mem, p: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        s.command(p, m, &mut out);
        out
    }

    #[test]
    fn a_session_uploads_downloads_and_samples() {
        let (mut s, mut m) = (Slave::new(0x9000, 3, |e| 0x9100 + e as u32), Mem { cal: [0; 8] });
        assert!(run(&mut s, &mut m, &[cmd::GET_STATUS]).is_empty(), "ignored before CONNECT");
        assert_eq!(run(&mut s, &mut m, &[cmd::CONNECT, 0])[..3], [RES, 0x05, 0x80]);
        assert_eq!(run(&mut s, &mut m, &[cmd::SYNCH]), [ERR, err::CMD_SYNCH]);
        assert_eq!(run(&mut s, &mut m, &[0x01]), [ERR, err::CMD_UNKNOWN]);
        assert_eq!(run(&mut s, &mut m, &[cmd::SET_MTA]), [ERR, err::CMD_SYNTAX]);
        assert_eq!(run(&mut s, &mut m, &[cmd::SET_MTA, 0, 0, 0, 0x04, 0x10, 0, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::UPLOAD, 3]), [RES, 4, 5, 6]);
        assert_eq!(run(&mut s, &mut m, &[cmd::UPLOAD, 2]), [RES, 7, 8], "the MTA moves on");
        assert_eq!(run(&mut s, &mut m, &[cmd::SHORT_UPLOAD, 1, 0, 0, 0x00, 0x50, 0, 0]), [ERR, err::OUT_OF_RANGE]);
        assert_eq!(run(&mut s, &mut m, &[cmd::UPLOAD, 255]), [ERR, err::OUT_OF_RANGE]);
        let mut dl = vec![cmd::SHORT_DOWNLOAD, 8, 0, 0, 0x00, 0x20, 0, 0];
        dl.extend_from_slice(&2.5f64.to_le_bytes());
        assert_eq!(run(&mut s, &mut m, &dl), [RES]);
        assert_eq!(m.cal, 2.5f64.to_le_bytes());
        assert_eq!(run(&mut s, &mut m, &[cmd::DOWNLOAD, 4, 1, 2, 3, 4]), [ERR, err::WRITE_PROTECTED]);
        assert_eq!(run(&mut s, &mut m, &[cmd::DOWNLOAD, 9, 1]), [ERR, err::CMD_SYNTAX]);
        // DAQ: one list, two ODTs, the first with a timestamp
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT, 0, 0, 0, 1]), [ERR, err::SEQUENCE]);
        assert_eq!(run(&mut s, &mut m, &[cmd::FREE_DAQ]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_DAQ, 0, 1, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT, 0, 0, 0, 2]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT_ENTRY, 0, 0, 0, 0, 2]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT_ENTRY, 0, 0, 0, 1, 1]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::SET_DAQ_PTR, 0, 0, 0, 0, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::WRITE_DAQ, 0xFF, 2, 0, 0x00, 0x10, 0, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::WRITE_DAQ, 0xFF, 1, 0, 0x3F, 0x10, 0, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::WRITE_DAQ, 0xFF, 1, 0, 0x3F, 0x10, 0, 0]), [ERR, err::OUT_OF_RANGE]);
        assert_eq!(run(&mut s, &mut m, &[cmd::SET_DAQ_PTR, 0, 0, 0, 1, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::WRITE_DAQ, 0xFF, 8, 0, 0x00, 0x20, 0, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::START_STOP_DAQ_LIST, 2, 0, 0]), [ERR, err::DAQ_CONFIG]);
        assert_eq!(run(&mut s, &mut m, &[cmd::SET_DAQ_LIST_MODE, 0x10, 0, 0, 1, 0, 1, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::START_STOP_DAQ_LIST, 2, 0, 0]), [RES, 0]);
        let mut dtos = Vec::new();
        let mut buf = Vec::new();
        s.sample(10, &m, &mut buf, &mut |d| dtos.push(d.to_vec()));
        assert!(dtos.is_empty(), "selected, not started");
        assert_eq!(run(&mut s, &mut m, &[cmd::START_STOP_SYNCH, 1]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_STATUS])[1], 0x40);
        s.sample(9, &m, &mut buf, &mut |d| dtos.push(d.to_vec()));
        assert!(dtos.is_empty(), "the 10 ms raster");
        s.sample(20, &m, &mut buf, &mut |d| dtos.push(d.to_vec()));
        assert_eq!(dtos[0], [0, 20, 0, 0, 0, 0, 1, 0x3F]);
        assert_eq!(dtos[1][0], 1);
        assert_eq!(dtos[1][1..], 2.5f64.to_le_bytes());
        assert_eq!(run(&mut s, &mut m, &[cmd::FREE_DAQ]), [ERR, err::DAQ_ACTIVE]);
        assert_eq!(run(&mut s, &mut m, &[cmd::DISCONNECT]), [RES]);
        assert!(!s.daq_running() && !s.connected());
    }

    #[test]
    fn huge_counts_are_refused_before_anything_is_allocated() {
        let (mut s, mut m) = (Slave::new(0, 0, |_| 0), Mem { cal: [0; 8] });
        run(&mut s, &mut m, &[cmd::CONNECT, 0]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_DAQ, 0, 0xFF, 0xFF]), [ERR, err::MEMORY_OVERFLOW]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_DAQ, 0, 2, 0]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT, 0, 0, 0, 0xFF]), [ERR, err::MEMORY_OVERFLOW]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT, 0, 5, 0, 1]), [ERR, err::OUT_OF_RANGE]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT, 0, 0, 0, 200]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT, 0, 1, 0, 60]), [ERR, err::MEMORY_OVERFLOW]);
        assert_eq!(run(&mut s, &mut m, &[cmd::ALLOC_ODT_ENTRY, 0, 0, 0, 250, 1]), [ERR, err::OUT_OF_RANGE]);
        assert_eq!(run(&mut s, &mut m, &[cmd::SET_DAQ_PTR, 0, 9, 0, 0, 0]), [ERR, err::OUT_OF_RANGE]);
        assert_eq!(run(&mut s, &mut m, &[cmd::WRITE_DAQ, 0xFF, 1, 0, 0, 0, 0, 0]), [ERR, err::DAQ_CONFIG]);
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_DAQ_EVENT_INFO, 0, 3, 0]), [ERR, err::OUT_OF_RANGE]);
        assert_eq!(run(&mut s, &mut m, &[cmd::SET_DAQ_LIST_MODE, 0x02, 0, 0, 0, 0, 1, 0]), [ERR, err::MODE_NOT_VALID]);
    }
}

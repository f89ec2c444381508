//! A small XCP on TCP master, for `launch bench network --xcp`: it sets up
//! one DAQ list of N frame fields on the 1 ms event and counts the samples
//! until the run ends. (Users bring their own master: CANape, INCA, pyxcp.)

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use crate::memory::{FRAMES, measurement_address};

/// Why the master's DAQ failed.
#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error("connecting to {addr}: {source}")]
    Connect { addr: String, source: std::io::Error },
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("command 0x{command:02X} refused with error 0x{code:02X}")]
    Refused { command: u8, code: u8 },
    #[error("the slave closed the connection")]
    Closed,
    #[error("DAQ sample of tick {got} after tick {after}: a tick missed or twice")]
    OutOfOrder { after: u64, got: u64 },
}

fn frame(packet: &[u8]) -> Vec<u8> {
    let mut f = (packet.len() as u16).to_le_bytes().to_vec();
    f.extend_from_slice(&[0, 0]);
    f.extend_from_slice(packet);
    f
}

/// Bytes a read may take at once (many DTOs: one wake-up of the master each).
const READ_BYTES: usize = 256 * 1024;

/// A connection to a slave, reading its frames.
struct Conn {
    s: TcpStream,
    /// Read bytes are `buf[at..end]` (allocated once, never zeroed again).
    buf: Vec<u8>,
    /// Where the next frame starts in `buf`.
    at: usize,
    end: usize,
}

impl Conn {
    fn new(s: TcpStream) -> Conn {
        Conn { s, buf: vec![0; READ_BYTES], at: 0, end: 0 }
    }

    /// The next frame's packet; `None` at the end of the stream.
    fn packet(&mut self) -> std::io::Result<Option<&[u8]>> {
        loop {
            let rest = &self.buf[self.at..self.end];
            if rest.len() >= 4 {
                let len = u16::from_le_bytes([rest[0], rest[1]]) as usize;
                if rest.len() >= 4 + len {
                    let start = self.at + 4;
                    self.at += 4 + len;
                    return Ok(Some(&self.buf[start..start + len]));
                }
            }
            // keep the partial frame (at most 4 + 65535 bytes), read more after it
            self.buf.copy_within(self.at..self.end, 0);
            self.end -= self.at;
            self.at = 0;
            let got = self.s.read(&mut self.buf[self.end..])?;
            if got == 0 {
                return Ok(None);
            }
            self.end += got;
        }
    }

    /// Sends a command; `Err` unless it is answered positively.
    fn ask(&mut self, packet: &[u8]) -> Result<Vec<u8>, MasterError> {
        self.ask_with(packet, &mut |_| Ok(()))
    }

    /// Sends a command, handing `dto` each DAQ packet that comes before the
    /// answer; `Err` unless it is answered positively.
    fn ask_with(
        &mut self,
        packet: &[u8],
        dto: &mut dyn FnMut(&[u8]) -> Result<(), MasterError>,
    ) -> Result<Vec<u8>, MasterError> {
        self.s.write_all(&frame(packet))?;
        loop {
            match self.packet()? {
                Some(p) if p.first() == Some(&0xFF) => return Ok(p.to_vec()),
                Some(p) if p.first() == Some(&0xFE) => {
                    let code = p.get(1).copied().unwrap_or(0);
                    return Err(MasterError::Refused { command: packet.first().copied().unwrap_or(0), code });
                }
                Some(p) => dto(p)?,
                None => return Err(MasterError::Closed),
            }
        }
    }
}

/// `n` frame fields, spread over every frame (their sizes and addresses).
pub fn signals(n: usize) -> Vec<(u8, u32)> {
    let all: Vec<(u8, u32)> = FRAMES
        .iter()
        .enumerate()
        .flat_map(|(f, (_, fields, _))| fields.iter().map(move |x| (x.ty.size() as u8, measurement_address(f, x))))
        .collect();
    let step = (all.len() / n.max(1)).max(1);
    all.into_iter().step_by(step).take(n).collect()
}

/// The commands, after CONNECT, that set up and start one DAQ list of
/// `signals` (size, address) on the 1 ms event with timestamps: one ODT per
/// 1400 bytes (the first also holds the 4-byte timestamp).
pub fn daq_commands(signals: &[(u8, u32)]) -> Vec<Vec<u8>> {
    let mut odts: Vec<Vec<(u8, u32)>> = vec![Vec::new()];
    let mut used = 5;
    for &sig in signals {
        if used + sig.0 as usize > 1400 {
            odts.push(Vec::new());
            used = 1;
        }
        used += sig.0 as usize;
        if let Some(o) = odts.last_mut() {
            o.push(sig);
        }
    }
    let mut cmds = vec![vec![0xD6], vec![0xD5, 0, 1, 0], vec![0xD4, 0, 0, 0, odts.len() as u8]];
    for (i, o) in odts.iter().enumerate() {
        cmds.push(vec![0xD3, 0, 0, 0, i as u8, o.len() as u8]);
    }
    for (i, o) in odts.iter().enumerate() {
        cmds.push(vec![0xE2, 0, 0, 0, i as u8, 0]);
        for (size, addr) in o {
            cmds.push([&[0xE1, 0xFF, *size, 0][..], &addr.to_le_bytes()].concat());
        }
    }
    cmds.extend([vec![0xE0, 0x10, 0, 0, 0, 0, 1, 0], vec![0xDE, 2, 0, 0], vec![0xDD, 1]]);
    cmds
}

/// A connection to the slave at `addr`: tried every 50 ms until `timeout`
/// from `t0` passes if `retry`, else once.
fn connect(addr: &str, (t0, timeout): (Instant, Duration), retry: bool) -> Result<Conn, MasterError> {
    loop {
        match TcpStream::connect(addr) {
            Ok(s) => {
                let _ = s.set_nodelay(true);
                return Ok(Conn::new(s));
            }
            Err(source) if !retry || t0.elapsed() > timeout => {
                return Err(MasterError::Connect { addr: addr.into(), source });
            }
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

/// CONNECT, then [`daq_commands`] for `signals` (the DAQ started), each
/// DAQ packet that comes before an answer handed to `dto`.
fn start_daq(
    c: &mut Conn,
    signals: &[(u8, u32)],
    dto: &mut dyn FnMut(&[u8]) -> Result<(), MasterError>,
) -> Result<(), MasterError> {
    c.ask(&[0xFF, 0])?;
    for p in daq_commands(signals) {
        c.ask_with(&p, dto)?;
    }
    Ok(())
}

/// Connects to the slave at `addr` (trying for `timeout`), DAQs `signals`
/// on the 1 ms event with timestamps, and counts the samples until the
/// slave closes the connection (the run has ended).
pub fn daq_count(addr: &str, signals: &[(u8, u32)], timeout: Duration) -> Result<u64, MasterError> {
    let mut c = connect(addr, (Instant::now(), timeout), true)?;
    start_daq(&mut c, signals, &mut |_| Ok(()))?;
    let mut samples = 0;
    while let Some(p) = c.packet()? {
        if p.first() == Some(&0) {
            samples += 1;
        }
    }
    Ok(samples)
}

/// One session of [`daq_sessions`]: the ticks its DAQ sampled, every one
/// once and in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Session {
    pub first_tick: u64,
    pub last_tick: u64,
}

/// The sampled ticks of a session so far; `Err` on a tick missed or twice.
#[derive(Default)]
struct Sampled {
    first: Option<u64>,
    last: u64,
}

impl Sampled {
    /// A DAQ packet: the first ODT (PID 0) carries the tick as timestamp.
    fn dto(&mut self, p: &[u8]) -> Result<(), MasterError> {
        let (Some(&0), Some(ts)) = (p.first(), p.get(1..5)) else { return Ok(()) };
        let tick = u32::from_le_bytes([ts[0], ts[1], ts[2], ts[3]]) as u64;
        match self.first {
            None => self.first = Some(tick),
            Some(_) if tick == self.last + 1 => {}
            Some(_) => return Err(MasterError::OutOfOrder { after: self.last, got: tick }),
        }
        self.last = tick;
        Ok(())
    }

    fn session(&self) -> Option<Session> {
        self.first.map(|first_tick| Session { first_tick, last_tick: self.last })
    }
}

/// Sessions in turn with pauses between, until the run ends: connects to
/// the slave at `addr` (the first time trying for `timeout`), DAQs
/// `signals` on the 1 ms event for `on` from its first sample, stops the
/// DAQ and disconnects, stays away for `off`, and again. A run's ticks
/// then fall in spans with a DAQ and spans without, alike in the
/// machine's state (for `launch bench network --xcp`). Every session's
/// samples are checked: each tick once, in order.
pub fn daq_sessions(
    addr: &str,
    signals: &[(u8, u32)],
    (on, off): (Duration, Duration),
    timeout: Duration,
) -> Result<Vec<Session>, MasterError> {
    let t0 = Instant::now();
    let mut sessions = Vec::new();
    loop {
        let mut c = match connect(addr, (t0, timeout), sessions.is_empty()) {
            Ok(c) => c,
            // the run has ended (the slave is gone)
            Err(_) if !sessions.is_empty() => return Ok(sessions),
            Err(e) => return Err(e),
        };
        let mut sampled = Sampled::default();
        let ended = session(&mut c, signals, on, &mut sampled);
        if let Some(s) = sampled.session() {
            sessions.push(s);
        }
        match ended {
            Ok(()) => {}
            // the run ended during the session
            Err(MasterError::Closed) if !sessions.is_empty() => return Ok(sessions),
            Err(MasterError::Io(_)) if !sessions.is_empty() => return Ok(sessions),
            Err(e) => return Err(e),
        }
        drop(c);
        std::thread::sleep(off);
    }
}

/// One session on `c`: CONNECT, the DAQ for `on` from its first sample,
/// then stopped and DISCONNECT; the samples into `sampled`.
fn session(c: &mut Conn, signals: &[(u8, u32)], on: Duration, sampled: &mut Sampled) -> Result<(), MasterError> {
    let mut dto = |p: &[u8]| sampled.dto(p);
    start_daq(c, signals, &mut dto)?;
    let mut started: Option<Instant> = None;
    while started.is_none_or(|t| t.elapsed() < on) {
        let Some(p) = c.packet()? else { return Err(MasterError::Closed) };
        dto(p)?;
        started.get_or_insert_with(Instant::now);
    }
    // START_STOP_SYNCH stop all, DISCONNECT
    c.ask_with(&[0xDD, 0], &mut dto)?;
    c.ask_with(&[0xFE], &mut dto)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dto(pid: u8, tick: u32) -> Vec<u8> {
        [&[pid][..], &tick.to_le_bytes(), &[7, 7]].concat()
    }

    #[test]
    fn a_session_takes_each_tick_once_in_order_and_nothing_else() {
        let mut s = Sampled::default();
        assert_eq!(s.session(), None);
        for k in 40..45 {
            s.dto(&dto(0, k)).unwrap();
            // a second ODT of the same tick carries no timestamp
            s.dto(&dto(1, 99)).unwrap();
        }
        assert_eq!(s.session(), Some(Session { first_tick: 40, last_tick: 44 }));
        // a tick missed, a tick twice
        let mut gap = Sampled::default();
        gap.dto(&dto(0, 1)).unwrap();
        assert!(matches!(gap.dto(&dto(0, 3)), Err(MasterError::OutOfOrder { after: 1, got: 3 })));
        let mut twice = Sampled::default();
        twice.dto(&dto(0, 5)).unwrap();
        assert!(matches!(twice.dto(&dto(0, 5)), Err(MasterError::OutOfOrder { after: 5, got: 5 })));
    }
}

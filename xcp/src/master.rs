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
        self.s.write_all(&frame(packet))?;
        loop {
            match self.packet()? {
                Some(p) if p.first() == Some(&0xFF) => return Ok(p.to_vec()),
                Some(p) if p.first() == Some(&0xFE) => {
                    let code = p.get(1).copied().unwrap_or(0);
                    return Err(MasterError::Refused { command: packet.first().copied().unwrap_or(0), code });
                }
                Some(_) => {}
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

/// Connects to the slave at `addr` (trying for `timeout`), DAQs `signals`
/// on the 1 ms event with timestamps, and counts the samples until the
/// slave closes the connection (the run has ended).
pub fn daq_count(addr: &str, signals: &[(u8, u32)], timeout: Duration) -> Result<u64, MasterError> {
    let t0 = Instant::now();
    let s = loop {
        match TcpStream::connect(addr) {
            Ok(s) => break s,
            Err(source) if t0.elapsed() > timeout => return Err(MasterError::Connect { addr: addr.into(), source }),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    };
    let _ = s.set_nodelay(true);
    let mut c = Conn::new(s);
    c.ask(&[0xFF, 0])?;
    for p in daq_commands(signals) {
        c.ask(&p)?;
    }
    let mut samples = 0;
    while let Some(p) = c.packet()? {
        if p.first() == Some(&0) {
            samples += 1;
        }
    }
    Ok(samples)
}

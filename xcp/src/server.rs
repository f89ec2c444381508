//! The XCP slave's thread: a UDP socket and a TCP listener on one port,
//! the one session (a second master is refused), the plant's rows in, the
//! responses and DAQ packets out, in XCP on Ethernet frames (`LEN`, `CTR`,
//! packet). Several frames share a datagram or a write.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::BusFrames;
use transport::handover::{Taken, Taker};

use crate::memory::NetMemory;
use crate::proto::{ERR, MAX_CTO, RES, Slave, cmd, err};

/// How often the sockets are polled with a master in session and no DAQ
/// running (its commands, uploads say, wait at most this).
const POLL_EVERY: Duration = Duration::from_millis(1);
/// How often while a master is in conversation (it spoke in the last
/// [`CONVERSATION`]) and no DAQ runs: a DAQ's set-up is tens of commands,
/// each sent when the last is answered (60 ms at 1 ms a command).
const POLL_BUSY: Duration = Duration::from_micros(100);
/// A master that spoke this recently is in conversation.
const CONVERSATION: Duration = Duration::from_millis(20);
/// How often with no master in session (a CONNECT or a new TCP connection
/// waits at most this; no rows flow then).
const POLL_IDLE: Duration = Duration::from_millis(10);
/// How often while a DAQ runs and its rows flow (each poll is a wake-up of
/// this thread in the units' time; a master's command waits at most this).
const POLL_DAQ: Duration = Duration::from_millis(10);
/// Bytes of XCP frames per datagram (several DTOs share one).
const DATAGRAM_MAX: usize = 8192;
/// A client that takes no more data for this long is gone.
const WRITE_TIMEOUT: Duration = Duration::from_secs(10);
/// TCP connections at once (one session; the others are told it is taken).
const MAX_CONNECTIONS: usize = 4;
/// A UDP master that has sent nothing this long, with no DAQ running,
/// loses its session to a new CONNECT (UDP has no close).
const UDP_IDLE_TAKEOVER: Duration = Duration::from_secs(30);

/// What the slave did, for the log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct XcpStats {
    pub commands: u64,
    pub errors: u64,
    pub dtos: u64,
    /// Frames or datagrams that were not XCP on Ethernet (dropped).
    pub malformed: u64,
    /// CONNECTs refused because another master has the session.
    pub refused: u64,
    pub sessions: u64,
    /// Calibration or DAQ commands refused while their resource was locked.
    pub locked: u64,
    /// UNLOCKs with a wrong key (each ended its session).
    pub wrong_keys: u64,
}

/// What the plant's side and the thread share.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    /// A master is connected: the plant hands over its rows.
    pub connected: AtomicBool,
    /// A DAQ list has been started (what `--xcp-wait` waits for).
    pub daq_started: AtomicBool,
    /// A DAQ list runs now (the plant's spans say when).
    pub daq_running: AtomicBool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Peer {
    Udp(SocketAddr),
    Tcp(u64),
}

#[derive(Debug)]
struct Conn {
    id: u64,
    stream: TcpStream,
    rbuf: Vec<u8>,
}

pub(crate) struct Worker {
    pub udp: UdpSocket,
    pub tcp: TcpListener,
    conns: Vec<Conn>,
    next_conn: u64,
    pub slave: Slave,
    pub mem: NetMemory,
    owner: Option<Peer>,
    last_heard: Instant,
    /// The last look for new TCP connections.
    accepted: Instant,
    out: Vec<u8>,
    ctr: u16,
    pub shared: Arc<Shared>,
    pub stats: XcpStats,
    scratch: Vec<u8>,
}

impl Worker {
    pub fn new(udp: UdpSocket, tcp: TcpListener, slave: Slave, mem: NetMemory, shared: Arc<Shared>) -> Worker {
        Worker {
            udp,
            tcp,
            conns: Vec::new(),
            next_conn: 0,
            slave,
            mem,
            owner: None,
            last_heard: Instant::now(),
            accepted: Instant::now(),
            out: Vec::new(),
            ctr: 0,
            shared,
            stats: XcpStats::default(),
            scratch: Vec::new(),
        }
    }

    /// Serves until the plant's side closes `rows` (the run is over), then
    /// sends what is left.
    pub fn serve(mut self, rows: Taker<BusFrames>) -> XcpStats {
        let mut polled = Instant::now();
        loop {
            let every = if self.slave.daq_running() {
                POLL_DAQ
            } else if self.owner.is_some() && self.last_heard.elapsed() < CONVERSATION {
                POLL_BUSY
            } else if self.slave.connected() {
                POLL_EVERY
            } else {
                POLL_IDLE
            };
            match rows.take(every.saturating_sub(polled.elapsed())) {
                Taken::Batch(batch) => {
                    self.rows(&batch);
                    rows.give_back(batch);
                    // a few more if they are there, then the commands
                    for _ in 0..8 {
                        let Some(b) = rows.try_take() else { break };
                        self.rows(&b);
                        rows.give_back(b);
                    }
                }
                Taken::Nothing => {}
                Taken::Closed => break,
            }
            // the sockets at most every `every` while rows flow
            if polled.elapsed() >= every {
                self.poll_udp();
                self.poll_tcp();
                polled = Instant::now();
                self.shared.connected.store(self.slave.connected(), Ordering::Release);
                self.shared.daq_running.store(self.slave.daq_running(), Ordering::Release);
            }
            self.flush();
        }
        self.flush();
        self.stats
    }

    /// A batch's rows: sampled by the running DAQ lists; the last one is the
    /// latest, for uploads.
    fn rows(&mut self, batch: &[BusFrames]) {
        if !self.slave.daq_running() {
            if let Some(last) = batch.last() {
                self.mem.set_row(last);
                self.slave.tick = last.sensors.tick;
            }
            return;
        }
        batch.iter().for_each(|r| self.row(r));
    }

    /// A tick's frames, sampled by the running DAQ lists.
    fn row(&mut self, row: &BusFrames) {
        self.mem.set_row(row);
        let (out, ctr, stats) = (&mut self.out, &mut self.ctr, &mut self.stats);
        self.slave.sample(row.sensors.tick, &self.mem, &mut self.scratch, &mut |dto| {
            frame(out, ctr, dto);
            stats.dtos += 1;
        });
        if self.out.len() >= 8 * DATAGRAM_MAX {
            self.flush();
        }
    }

    fn poll_udp(&mut self) {
        let mut buf = [0u8; 2048];
        loop {
            match self.udp.recv_from(&mut buf) {
                Ok((n, from)) => {
                    let mut at = 0;
                    while let Some((p, next)) = next_frame(&buf[..n], at) {
                        self.handle(Peer::Udp(from), p);
                        at = next;
                    }
                    if at != n {
                        self.stats.malformed += 1;
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => return,
                // e.g. a port unreachable of an earlier send: the socket goes on
                Err(_) => return,
            }
        }
    }

    fn poll_tcp(&mut self) {
        // an accept that finds no connection still makes (and drops) a
        // socket's file: new connections at most every POLL_EVERY
        if self.accepted.elapsed() >= POLL_EVERY {
            self.accepted = Instant::now();
            self.accept();
        }
        let mut i = 0;
        while i < self.conns.len() {
            let mut buf = [0u8; 4096];
            let read = self.conns[i].stream.read(&mut buf);
            let alive = match read {
                Ok(0) => false,
                Ok(n) => {
                    self.conns[i].rbuf.extend_from_slice(&buf[..n]);
                    self.tcp_frames(i)
                }
                Err(e) => e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted,
            };
            if alive {
                i += 1;
            } else {
                let c = self.conns.remove(i);
                self.gone(Peer::Tcp(c.id), "closed its connection");
            }
        }
    }

    /// New TCP connections (beyond MAX_CONNECTIONS refused).
    fn accept(&mut self) {
        while let Ok((stream, _)) = self.tcp.accept() {
            if self.conns.len() >= MAX_CONNECTIONS || stream.set_nonblocking(true).is_err() {
                self.stats.refused += 1;
                continue;
            }
            let _ = stream.set_nodelay(true);
            self.next_conn += 1;
            self.conns.push(Conn { id: self.next_conn, stream, rbuf: Vec::new() });
        }
    }

    /// Handles the complete frames of connection `i`; false if its stream
    /// is not XCP on Ethernet (it is closed then).
    fn tcp_frames(&mut self, i: usize) -> bool {
        let id = self.conns[i].id;
        let data = std::mem::take(&mut self.conns[i].rbuf);
        let mut at = 0;
        while let Some((p, next)) = next_frame(&data, at) {
            self.handle(Peer::Tcp(id), p);
            at = next;
        }
        let rest = &data[at..];
        // a frame's header that announces more than a command can be
        if rest.len() >= 4 && !(1..=MAX_CTO).contains(&(u16::from_le_bytes([rest[0], rest[1]]) as usize)) {
            self.stats.malformed += 1;
            return false;
        }
        if let Some(c) = self.conns.iter_mut().find(|c| c.id == id) {
            c.rbuf = rest.to_vec();
        }
        true
    }

    /// The session's master is gone: its DAQ stops, the run goes on.
    fn gone(&mut self, peer: Peer, why: &str) {
        if self.owner == Some(peer) {
            tracing::info!("XCP: the master {why}; its session ends (the run goes on)");
            self.owner = None;
            self.slave.reset();
            self.out.clear();
        }
    }

    fn handle(&mut self, peer: Peer, p: &[u8]) {
        self.stats.commands += 1;
        if let Some(o) = self.owner
            && o != peer
        {
            let idle = self.last_heard.elapsed() >= UDP_IDLE_TAKEOVER && !self.slave.daq_running();
            let udp_owner = matches!(o, Peer::Udp(_));
            if p.first() != Some(&cmd::CONNECT) {
                return;
            }
            if !(udp_owner && idle) {
                self.stats.refused += 1;
                self.stats.errors += 1;
                let mut f = Vec::new();
                frame(&mut f, &mut 0, &[ERR, err::ACCESS_LOCKED]);
                self.send_to(peer, &f);
                return;
            }
            tracing::info!("XCP: the silent master's session is taken over");
            self.slave.reset();
            self.owner = None;
        }
        let mut resp = Vec::new();
        self.slave.command(p, &mut self.mem, &mut resp);
        self.note_locks(peer, p, &resp);
        if self.slave.connected() && self.owner.is_none() {
            self.owner = Some(peer);
            self.stats.sessions += 1;
        }
        self.last_heard = Instant::now();
        if resp.first() == Some(&ERR) {
            self.stats.errors += 1;
        }
        if !resp.is_empty() {
            frame(&mut self.out, &mut self.ctr, &resp);
        }
        self.shared.daq_running.store(self.slave.daq_running(), Ordering::Release);
        if self.slave.daq_running() {
            self.shared.daq_started.store(true, Ordering::Release);
        }
        if !self.slave.connected() && self.owner == Some(peer) {
            // DISCONNECT: its answer goes out, then the session is over
            self.flush();
            self.owner = None;
        }
    }

    /// A master, for the log.
    fn peer_name(&self, p: Peer) -> String {
        match p {
            Peer::Udp(a) => format!("the master at {a} (UDP)"),
            Peer::Tcp(id) => match self.conns.iter().find(|c| c.id == id).and_then(|c| c.stream.peer_addr().ok()) {
                Some(a) => format!("the master at {a} (TCP)"),
                None => format!("the master on TCP connection {id}"),
            },
        }
    }

    /// Seed and key in the log: a resource unlocked, a wrong key (whose
    /// session has ended), the first command refused as locked.
    fn note_locks(&mut self, peer: Peer, p: &[u8], resp: &[u8]) {
        let code = p.first().copied().unwrap_or(0);
        match (code, resp) {
            (cmd::UNLOCK, [RES, left, ..]) => {
                tracing::info!("XCP: {} unlocked by its key (still locked: {left:#04x})", self.peer_name(peer));
            }
            (cmd::UNLOCK, [ERR, err::ACCESS_LOCKED]) => {
                self.stats.wrong_keys += 1;
                tracing::warn!("XCP: a wrong key from {}; its session ends", self.peer_name(peer));
            }
            (_, [ERR, err::ACCESS_LOCKED]) if self.owner == Some(peer) => {
                self.stats.locked += 1;
                if self.stats.locked == 1 {
                    tracing::warn!(
                        "XCP: {} asked {} of a locked resource: refused (unlock it by seed and key)",
                        self.peer_name(peer),
                        crate::proto::command_name(code)
                    );
                }
            }
            _ => {}
        }
    }

    /// Sends the queued frames to the session's master.
    fn flush(&mut self) {
        if self.out.is_empty() {
            return;
        }
        let Some(peer) = self.owner else {
            self.out.clear();
            return;
        };
        let out = std::mem::take(&mut self.out);
        if let Err(e) = self.send_frames(peer, &out) {
            self.gone(peer, &format!("takes no more data ({e})"));
        }
        self.out = out;
        self.out.clear();
    }

    fn send_to(&mut self, peer: Peer, frames: &[u8]) {
        let _ = self.send_frames(peer, frames);
    }

    fn send_frames(&mut self, peer: Peer, frames: &[u8]) -> std::io::Result<()> {
        match peer {
            Peer::Udp(addr) => {
                let mut at = 0;
                while at < frames.len() {
                    let end = datagram_end(frames, at);
                    retry(|| self.udp.send_to(&frames[at..end], addr).map(|_| ()))?;
                    at = end;
                }
                Ok(())
            }
            Peer::Tcp(id) => {
                let Some(c) = self.conns.iter_mut().find(|c| c.id == id) else {
                    return Err(ErrorKind::NotConnected.into());
                };
                let mut at = 0;
                let t0 = Instant::now();
                while at < frames.len() {
                    match c.stream.write(&frames[at..]) {
                        Ok(0) => return Err(ErrorKind::WriteZero.into()),
                        Ok(n) => at += n,
                        Err(e) if e.kind() == ErrorKind::WouldBlock && t0.elapsed() < WRITE_TIMEOUT => {
                            // the master reads slower than DAQ comes: the plant waits (lockstep)
                            std::thread::sleep(Duration::from_micros(50));
                        }
                        Err(e) if e.kind() == ErrorKind::Interrupted => {}
                        Err(e) => return Err(e),
                    }
                }
                Ok(())
            }
        }
    }
}

/// Appends an XCP on Ethernet frame: `LEN`, `CTR`, the packet.
fn frame(out: &mut Vec<u8>, ctr: &mut u16, packet: &[u8]) {
    out.extend_from_slice(&(packet.len() as u16).to_le_bytes());
    out.extend_from_slice(&ctr.to_le_bytes());
    out.extend_from_slice(packet);
    *ctr = ctr.wrapping_add(1);
}

/// The packet of the frame at `at` and where the next starts; `None` when
/// no complete, well-formed frame (1 to MAX_CTO bytes) is there.
fn next_frame(b: &[u8], at: usize) -> Option<(&[u8], usize)> {
    let h = b.get(at..at + 4)?;
    let len = u16::from_le_bytes([h[0], h[1]]) as usize;
    if len == 0 || len > MAX_CTO {
        return None;
    }
    Some((b.get(at + 4..at + 4 + len)?, at + 4 + len))
}

/// Where the datagram that starts at frame `at` ends: whole frames, up to
/// [`DATAGRAM_MAX`] bytes (at least one).
fn datagram_end(frames: &[u8], at: usize) -> usize {
    let mut end = at;
    while end + 4 <= frames.len() {
        let len = 4 + u16::from_le_bytes([frames[end], frames[end + 1]]) as usize;
        if end > at && end + len - at > DATAGRAM_MAX {
            break;
        }
        end = (end + len).min(frames.len());
    }
    end.max((at + 1).min(frames.len()))
}

/// A UDP send that meets a full socket buffer tries again for a moment.
fn retry(mut f: impl FnMut() -> std::io::Result<()>) -> std::io::Result<()> {
    let t0 = Instant::now();
    loop {
        match f() {
            Err(e) if e.kind() == ErrorKind::WouldBlock && t0.elapsed() < WRITE_TIMEOUT => {
                std::thread::sleep(Duration::from_micros(50));
            }
            r => return r,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_split_into_whole_datagrams() {
        let mut out = Vec::new();
        let mut ctr = 0;
        for _ in 0..100 {
            frame(&mut out, &mut ctr, &[0u8; 200]);
        }
        assert_eq!(ctr, 100);
        let mut at = 0;
        let mut n = 0;
        while at < out.len() {
            let end = datagram_end(&out, at);
            assert!(end - at <= DATAGRAM_MAX && (end - at).is_multiple_of(204), "{at}..{end}");
            at = end;
            n += 1;
        }
        assert_eq!(n, 3);
        assert_eq!(next_frame(&out, 0).map(|(p, next)| (p.len(), next)), Some((200, 204)));
        assert_eq!(next_frame(&[0, 0, 0, 0, 1], 0), None);
        assert_eq!(next_frame(&[5, 0, 0, 0, 1], 0), None);
        assert_eq!(next_frame(&[0, 1, 0, 0], 0), None);
    }
}

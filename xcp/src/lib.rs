//! XCP on Ethernet for a running network. The slave lives in the plant's
//! process, where the simulator's measurement service sits: an observer of
//! its loop, it sees every frame of every tick. A master (CANape, INCA,
//! pyxcp) measures any frame field by upload or DAQ, and calibrates a unit
//! parameter by writing it: the write becomes a calibration event the plant
//! applies at the next tick boundary. In lockstep no DAQ sample is dropped
//! (the plant waits for the transmit queue); in real time the plant never
//! waits (a full queue drops rows, and says how many).
//!
//! - [`memory`]: the one address map (frames, characteristics, texts), which
//!   the slave serves, the A2L describes and the master reads;
//! - [`proto`]: the protocol layer, pure and table-driven; `server`: the
//!   slave's thread (UDP and TCP, the one session);
//! - [`a2l`] (feature `a2l`): the network's A2L for masters;
//! - [`master`]: the small master `launch bench network --xcp` measures with.

#[cfg(feature = "a2l")]
pub mod a2l;
pub mod master;
pub mod memory;
pub mod proto;
mod server;
mod spans;

use std::net::{SocketAddr, TcpListener, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::BusFrames;
use bus::calibration::{CalEvent, Characteristic};
use transport::handover::{Depth, Handover, HandoverStats, handover};
use transport::run::XcpConfig;
use transport::{NetError, Observer, Tick};

pub use server::XcpStats;
pub use spans::Span;

use server::{Shared, Worker};
use spans::Spans;

/// The default XCP port (XCP on Ethernet's registered port).
pub const DEFAULT_PORT: u16 = 5555;
/// Calibration writes waiting for their tick boundary (more: ERR_CMD_BUSY).
const CALIBRATIONS_QUEUED: usize = 256;
/// The plant's rows to the slave's thread: about a second of lockstep (so
/// that a slave merely late, its thread at SCHED_IDLE getting the CPU in
/// bursts, never holds the plant), 64 ms of real time.
const ROWS_QUEUE: Depth = Depth::LOCKSTEP_SECOND;

/// The seed-and-key secret in `path`: its bytes, a trailing newline not
/// counted (so `echo`'s or an editor's last line does not change the key).
pub fn read_secret(path: &std::path::Path) -> Result<proto::seedkey::Secret, NetError> {
    let fail = |detail: String| NetError::Setup { what: format!("XCP's secret {}", path.display()), detail };
    let mut bytes = std::fs::read(path).map_err(|e| fail(e.to_string()))?;
    if bytes.last() == Some(&b'\n') {
        bytes.pop();
        if bytes.last() == Some(&b'\r') {
            bytes.pop();
        }
    }
    proto::seedkey::Secret::new(&bytes).map_err(fail)
}

/// An XCP address that is not `[ADDR:]PORT`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}`: expected [ADDR:]PORT, e.g. 5555 (127.0.0.1:5555) or 0.0.0.0:5555 to listen on every interface")]
pub struct BadAddress(pub String);

/// `[ADDR:]PORT` (the address defaults to 127.0.0.1: only this machine).
pub fn parse_address(s: &str) -> Result<SocketAddr, BadAddress> {
    transport::run::listen_address(s).ok_or_else(|| BadAddress(s.trim().to_string()))
}

/// The slave: its thread, and the plant's side of the hand-over (an
/// [`Observer`] of the plant's loop).
pub struct XcpServer {
    shared: Arc<Shared>,
    rows: Handover<BusFrames>,
    spans: Spans,
    worker: Option<JoinHandle<XcpStats>>,
    wait: Option<Duration>,
    local: SocketAddr,
}

impl std::fmt::Debug for XcpServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("XcpServer").field("local", &self.local).finish_non_exhaustive()
    }
}

impl XcpServer {
    /// Binds UDP and TCP on the configured address and starts the thread.
    /// Returns the server and the calibration events its writes become.
    pub fn start(
        cfg: &XcpConfig,
        characteristics: Vec<Characteristic>,
    ) -> Result<(XcpServer, Receiver<CalEvent>), NetError> {
        let addr =
            parse_address(&cfg.address).map_err(|e| NetError::Setup { what: "XCP".into(), detail: e.to_string() })?;
        let bind = |what: &str, e: std::io::Error| NetError::Setup {
            what: format!("XCP on {what} {addr}"),
            detail: format!("{e} (is another run or tool on that port? give another with --xcp)"),
        };
        let udp = UdpSocket::bind(addr).map_err(|e| bind("UDP", e))?;
        let local = udp.local_addr().map_err(|e| bind("UDP", e))?;
        // TCP on the same port (the one UDP got, if it was 0)
        let tcp = TcpListener::bind(local).map_err(|e| bind("TCP", e))?;
        udp.set_nonblocking(true).map_err(|e| bind("UDP", e))?;
        tcp.set_nonblocking(true).map_err(|e| bind("TCP", e))?;
        let (cal_tx, cal_rx) = sync_channel(CALIBRATIONS_QUEUED);
        let mem = memory::NetMemory::new(&cfg.id, characteristics, cal_tx);
        let secret = cfg.secret_file.as_deref().map(read_secret).transpose()?;
        let locked = if secret.is_some() { ", calibration and DAQ locked (seed and key)" } else { "" };
        let slave =
            proto::Slave::new(memory::id_address(), mem.id_len(), memory::event_name_address).with_secret(secret);
        let shared = Arc::new(Shared::default());
        let (rows, taker) = handover::<BusFrames>(ROWS_QUEUE);
        let w = Worker::new(udp, tcp, slave, mem, shared.clone());
        let worker = std::thread::Builder::new()
            .name("xcp".into())
            .spawn(move || {
                // it works in the units' gaps: never ahead of a unit that has a tick to finish
                transport::clock::set_idle_priority();
                w.serve(taker)
            })
            .map_err(|e| NetError::Setup { what: "the XCP thread".into(), detail: e.to_string() })?;
        tracing::info!("XCP on Ethernet at {local} (UDP and TCP), GET_ID `{}`{locked}", cfg.id);
        let wait = cfg.wait_s.map(|s| Duration::from_secs_f64(s.max(0.0)));
        let server = XcpServer { shared, rows, spans: Spans::default(), worker: Some(worker), wait, local };
        Ok((server, cal_rx))
    }

    /// The address bound (the port, if 0 was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Ends the slave: sends what is queued, stops the thread. Returns what
    /// it did, what the plant's side of the hand-over did, and the spans of
    /// ticks it handed over and did not.
    pub fn finish(mut self) -> (XcpStats, HandoverStats, Vec<Span>) {
        let spans = self.spans.end();
        let (stats, h) = self.stop();
        (stats, h, spans)
    }

    fn stop(&mut self) -> (XcpStats, HandoverStats) {
        let h = self.rows.close(true);
        let stats = self.worker.take().and_then(|h| h.join().ok()).unwrap_or_default();
        if h.waits > 0 {
            tracing::info!("XCP: the plant waited for the slave's queue {} times, {:.3} s in all", h.waits, h.waited_s);
        }
        (stats, h)
    }
}

impl Drop for XcpServer {
    fn drop(&mut self) {
        if self.worker.is_some() {
            self.stop();
        }
    }
}

impl Observer for XcpServer {
    fn before_start(&mut self, terminating: &dyn Fn() -> bool) -> Result<(), NetError> {
        let Some(wait) = self.wait else { return Ok(()) };
        tracing::info!("XCP: holding tick 0 until a master starts its DAQ (at most {:.0} s)", wait.as_secs_f64());
        let t0 = Instant::now();
        while !self.shared.daq_started.load(Ordering::Acquire) {
            if terminating() {
                return Err(NetError::Terminated);
            }
            if t0.elapsed() >= wait {
                tracing::warn!("XCP: no master started a DAQ within {:.0} s; the run starts", wait.as_secs_f64());
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        tracing::info!("XCP: DAQ started after {:.2} s; tick 0", t0.elapsed().as_secs_f64());
        Ok(())
    }

    fn tick(&mut self, t: &Tick<'_>) -> Result<(), NetError> {
        let realtime = t.realtime;
        let handed = self.shared.connected.load(Ordering::Acquire) || self.rows.pending() > 0;
        self.spans.tick(t.k, handed, handed && self.shared.daq_running.load(Ordering::Acquire));
        if !handed {
            return Ok(());
        }
        // lockstep: nothing lost (a full queue waits); real time: never waits
        if self.rows.open() && !self.rows.push(*t.row, realtime, !realtime) {
            tracing::warn!("XCP: the slave's thread has stopped; the run goes on without it");
        }
        Ok(())
    }
}

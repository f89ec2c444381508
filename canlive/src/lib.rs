//! The live CAN view of a running network (`launch run --can-server`): a
//! socketcand server in the launcher's process. A thread reads the plant's
//! rows of every tick (the `rows` service the desk reads too) and sends
//! each tick's frames as the DBC's messages (`launch dbc`) to every client
//! in raw mode, stamped with the simulation time; each client has a bounded
//! queue, so a slow one never slows the run: what does not fit is dropped
//! and counted. A client's frame for a controller's message is applied (at
//! the next tick the plant collects, recorded in `can_overrides.csv`) only
//! when the network file says `[units.UNIT] can_override = true`; anything
//! else it sends is refused, counted and logged, and the run goes on.

mod client;

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::UnitId;
use canbus::{Bus, Codec};
use transport::Ipc;
use transport::messages::FrameOverride;
use transport::port::Endpoint;
use transport::run::RunFile;
use transport::service::{OVERRIDE_IN, ROWS};

/// Clients served at once; another is told so and closed.
pub const MAX_CLIENTS: usize = 8;
/// A client's queue, in batches of rows (32 ticks each): 32,768 ticks, half a minute of real time.
pub const QUEUE_BATCHES: usize = 1024;
/// How often the rows are looked for (they wait in their service).
const POLL: Duration = Duration::from_millis(2);

/// What the server is to do.
#[derive(Debug, Clone)]
pub struct Config {
    pub addr: SocketAddr,
    pub bus: Bus,
    /// The units a client may send frames for (`can_override`).
    pub overridable: Vec<UnitId>,
}

/// Why it could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("--can-server {addr}: {err} (is another server on that port? give another: --can-server PORT)")]
    Bind { addr: SocketAddr, err: std::io::Error },
    #[error("--can-server: no thread: {0}")]
    Thread(std::io::Error),
}

/// What it did, counted as it goes.
#[derive(Debug, Default)]
pub struct Stats {
    pub clients: AtomicU64,
    pub frames_sent: AtomicU64,
    pub frames_dropped: AtomicU64,
    pub rows_missed: AtomicU64,
    pub overrides: AtomicU64,
    pub refused: AtomicU64,
    pub malformed: AtomicU64,
    pub unsupported: AtomicU64,
}

impl Stats {
    fn add(c: &AtomicU64, n: u64) {
        c.fetch_add(n, Ordering::Relaxed);
    }
}

/// A client's queue: batches of frame lines, and how many frames each holds.
type Queue = SyncSender<(Arc<Vec<u8>>, u64)>;

/// The clients in raw mode: each a queue of text batches (and its socket, to end it).
#[derive(Debug, Default)]
struct Hub {
    queues: Mutex<Vec<(Queue, TcpStream)>>,
}

impl Hub {
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<(Queue, TcpStream)>> {
        self.queues.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// One batch of `frames` frames to every client; a full queue drops it (counted), a closed one goes.
    fn send(&self, batch: &Arc<Vec<u8>>, frames: u64, stats: &Stats) {
        self.lock().retain(|(q, _)| match q.try_send((batch.clone(), frames)) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                Stats::add(&stats.frames_dropped, frames);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        });
    }
}

/// Shared by the server's threads.
#[derive(Debug)]
struct Shared {
    config: Config,
    stats: Stats,
    hub: Hub,
    stop: AtomicBool,
    /// The run's rows are all in.
    over: AtomicBool,
    /// Writers still sending.
    writers: AtomicU64,
}

/// The running server.
#[derive(Debug)]
pub struct CanServer {
    addr: SocketAddr,
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
}

impl CanServer {
    /// Binds `config.addr` (now: a port in use is an error before the run) and serves the run whose output
    /// directory is `dir` once its `run.toml` is there.
    pub fn start(config: Config, dir: &Path) -> Result<CanServer, StartError> {
        let listener = TcpListener::bind(config.addr).map_err(|err| StartError::Bind { addr: config.addr, err })?;
        let addr = listener.local_addr().map_err(|err| StartError::Bind { addr: config.addr, err })?;
        listener.set_nonblocking(true).map_err(|err| StartError::Bind { addr, err })?;
        let shared = Arc::new(Shared {
            config,
            stats: Stats::default(),
            hub: Hub::default(),
            stop: AtomicBool::new(false),
            over: AtomicBool::new(false),
            writers: AtomicU64::new(0),
        });
        let (tx, rx) = std::sync::mpsc::channel::<FrameOverride>();
        let (s, d) = (shared.clone(), dir.to_path_buf());
        let spawn = |name: &str, f: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new().name(name.into()).spawn(f).map_err(StartError::Thread)
        };
        let source = spawn("can-rows", Box::new(move || source(&d, &s, &rx)))?;
        let s = shared.clone();
        let accept = spawn("can-accept", Box::new(move || accept(&listener, &s, &tx)))?;
        Ok(CanServer { addr, shared, threads: vec![source, accept] })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Ends it once the run is over: what the clients' queues hold goes out (for up to 10 s), then every
    /// connection closes.
    pub fn finish(self) -> Counts {
        // the rows' last batches, then no more
        let t0 = Instant::now();
        while !self.shared.over.load(Ordering::Relaxed) && t0.elapsed() < Duration::from_secs(2) {
            std::thread::sleep(POLL);
        }
        self.shared.stop.store(true, Ordering::Relaxed);
        let counts = self.counts();
        let CanServer { shared, threads, .. } = self;
        for t in threads {
            let _ = t.join();
        }
        let streams: Vec<TcpStream> = shared.hub.lock().drain(..).map(|(_, s)| s).collect();
        let t0 = Instant::now();
        while shared.writers.load(Ordering::Relaxed) > 0 && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(10));
        }
        for s in streams {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
        // sent by the writers as they drained
        Counts { frames_sent: shared.stats.frames_sent.load(Ordering::Relaxed), ..counts }
    }

    /// Waits until a client is in raw mode (receiving), at most `timeout`; whether one is.
    pub fn wait_for_client(&self, timeout: Duration) -> bool {
        let t0 = Instant::now();
        while self.shared.hub.lock().is_empty() {
            if t0.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        true
    }

    /// What it did so far.
    pub fn counts(&self) -> Counts {
        let s = &self.shared.stats;
        let n = |c: &AtomicU64| c.load(Ordering::Relaxed);
        Counts {
            clients: n(&s.clients),
            frames_sent: n(&s.frames_sent),
            frames_dropped: n(&s.frames_dropped),
            rows_missed: n(&s.rows_missed),
            overrides: n(&s.overrides),
            refused: n(&s.refused),
            malformed: n(&s.malformed),
            unsupported: n(&s.unsupported),
        }
    }
}

/// [`Stats`], read once.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub clients: u64,
    pub frames_sent: u64,
    pub frames_dropped: u64,
    pub rows_missed: u64,
    pub overrides: u64,
    pub refused: u64,
    pub malformed: u64,
    pub unsupported: u64,
}

/// Takes connections until stopped.
fn accept(listener: &TcpListener, shared: &Arc<Shared>, overrides: &std::sync::mpsc::Sender<FrameOverride>) {
    let mut clients: Vec<JoinHandle<()>> = Vec::new();
    while !shared.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, peer)) => {
                clients.retain(|c| !c.is_finished());
                if clients.len() >= MAX_CLIENTS {
                    client::refuse(stream, "too many clients");
                    continue;
                }
                Stats::add(&shared.stats.clients, 1);
                let (s, tx) = (shared.clone(), overrides.clone());
                match std::thread::Builder::new()
                    .name("can-client".into())
                    .spawn(move || client::serve(stream, &s, &tx))
                {
                    Ok(h) => clients.push(h),
                    Err(e) => tracing::warn!("the CAN server: no thread for {peer}: {e}"),
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => {
                tracing::warn!("the CAN server: accept: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    for c in clients {
        let _ = c.join();
    }
}

/// The rows of the run in `dir`, as CAN frames to the clients; the clients' overrides to the plant.
fn source(dir: &Path, shared: &Shared, overrides: &Receiver<FrameOverride>) {
    let run_file: PathBuf = dir.join("run.toml");
    while !run_file.exists() {
        if shared.stop.load(Ordering::Relaxed) {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let attached = RunFile::load(&run_file).map_err(|e| e.to_string()).and_then(|run| {
        let name = format!("can_{}", std::process::id());
        let endpoint =
            Endpoint::<Ipc>::open(&run.iceoryx_prefix, &run.iceoryx_root, &name).map_err(|e| e.to_string())?;
        let rows = endpoint.inbox_buffered(&ROWS).map_err(|e| e.to_string())?;
        let to_plant = endpoint.outbox(&OVERRIDE_IN).map_err(|e| e.to_string())?;
        Ok((endpoint, rows, to_plant))
    });
    let (_endpoint, rows, to_plant) = match attached {
        Ok(a) => a,
        Err(e) => {
            tracing::error!("the CAN server could not watch the run: {e}");
            shared.over.store(true, Ordering::Relaxed);
            return;
        }
    };
    let mut codec = Codec::new(shared.config.bus);
    let mut next_tick: Option<u64> = None;
    let mut text = String::with_capacity(64 * 1024);
    loop {
        let stopping = shared.stop.load(Ordering::Relaxed);
        while let Ok(Some(b)) = rows.next() {
            let rows = b.rows();
            if let (Some(next), Some(first)) = (next_tick, rows.first())
                && first.sensors.tick > next
            {
                Stats::add(&shared.stats.rows_missed, first.sensors.tick - next);
            }
            text.clear();
            let mut frames = 0u64;
            for row in rows {
                codec.each(row, |m, data, t| {
                    canbus::socketcand::frame_line(&mut text, m.id, t, data);
                    frames += 1;
                });
            }
            if let Some(last) = rows.last() {
                next_tick = Some(last.sensors.tick + 1);
            }
            if frames > 0 {
                shared.hub.send(&Arc::new(text.as_bytes().to_vec()), frames, &shared.stats);
            }
            if b.final_flag != 0 {
                shared.over.store(true, Ordering::Relaxed);
            }
        }
        while let Ok(o) = overrides.try_recv() {
            if to_plant.send(o).is_err() {
                tracing::warn!("the CAN server: an override could not be sent to the plant");
            }
        }
        if stopping {
            return;
        }
        std::thread::sleep(POLL);
    }
}

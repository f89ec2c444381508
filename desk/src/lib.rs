//! The control desk in the browser (`launch run ... --web`, `launch web
//! RUN_DIR`): a page of instruments from a layout ([`layout`]): time
//! plotters of per-pixel min/max envelopes ([`store`]), displays, sliders
//! and input fields for the units' characteristics, the run's state. Live,
//! it reads what `launch monitor` reads (the plant's snapshots) and every
//! tick's rows, and its calibrations are events the plant applies at the
//! next tick boundary and records, as XCP's writes ([`source`]); after the
//! run, it plots the run's record. It serves HTTP and a WebSocket a page
//! ([`session`]) on plain `std::net` threads ([`http`]): 127.0.0.1 unless
//! an address is given, and off loopback only with the token it makes.

pub mod client;
pub mod http;
pub mod layout;
pub mod session;
pub mod source;
pub mod state;
pub mod store;

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::sync_channel;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use bus::calibration::Characteristic;

pub use layout::{Layout, LayoutError};
use source::{Recorded, lock};
pub use state::{Desk, Mode, Stats};

/// The desk's port unless one is given.
pub const DEFAULT_PORT: u16 = 8765;
/// Pages (and requests) served at once; more are told to wait.
const MAX_CONNECTIONS: usize = 32;
/// The pages' calibrations waiting for the plant.
const CALIBRATIONS_QUEUED: usize = 64;

/// Why a desk could not be served.
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// A bad address, layout or run directory (exit 2).
    #[error("{0}")]
    Input(String),
    #[error("{0}")]
    Runtime(String),
}

/// `[ADDR:]PORT`, the address 127.0.0.1 unless given.
pub fn parse_address(s: &str) -> Result<SocketAddr, String> {
    transport::run::listen_address(s).ok_or_else(|| {
        let s = s.trim();
        format!("`{s}`: expected [ADDR:]PORT, e.g. {DEFAULT_PORT} (127.0.0.1:{DEFAULT_PORT}) or 0.0.0.0:{DEFAULT_PORT} for every interface")
    })
}

/// Reads and checks a layout file (or the shipped one) against `chars`.
pub fn load_layout(path: Option<&Path>, chars: &[Characteristic]) -> Result<Layout, Failure> {
    let Some(p) = path else {
        return Layout::default_for(chars).map_err(|e| Failure::Input(e.to_string()));
    };
    let text = std::fs::read_to_string(p).map_err(|e| Failure::Input(format!("the layout {}: {e}", p.display())))?;
    Layout::parse(&text, &p.display().to_string(), chars).map_err(|e| Failure::Input(e.to_string()))
}

/// A desk being served.
#[derive(Debug)]
pub struct DeskServer {
    local: SocketAddr,
    token: Option<String>,
    desk: Arc<Mutex<Desk>>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl DeskServer {
    /// Binds `address` and serves a desk of the run that starts (or runs)
    /// in `dir`, with `chars` its characteristics; with `then_record`, a
    /// desk that plots the run's record once it is over.
    pub fn live(
        address: SocketAddr,
        layout: Layout,
        chars: Vec<Characteristic>,
        dir: &Path,
        then_record: bool,
    ) -> Result<DeskServer, Failure> {
        let (tx, rx) = sync_channel(CALIBRATIONS_QUEUED);
        let desk = Arc::new(Mutex::new(Desk::new(Mode::Live, layout, chars, Some(tx))));
        let mut server = DeskServer::bind(address, desk)?;
        let feeder = source::feed_live(dir.to_path_buf(), server.desk.clone(), rx, server.stop.clone(), then_record)?;
        server.threads.push(feeder);
        Ok(server)
    }

    /// Binds `address` and serves a desk of the finished run in `dir`.
    pub fn recorded(address: SocketAddr, layout: Option<PathBuf>, dir: &Path) -> Result<DeskServer, Failure> {
        let rec = Recorded::open(dir)?;
        let chars = transport::run::RunFile::load(&dir.join("run.toml")).map(|r| r.characteristics).unwrap_or_default();
        let layout = load_layout(layout.as_deref(), &chars)?;
        let mut desk = Desk::new(Mode::Recorded, layout, chars, None);
        let names = desk.layout.signals();
        rec.fill(&mut desk, &names);
        rec.state(&mut desk);
        desk.recorded = Some(rec);
        DeskServer::bind(address, Arc::new(Mutex::new(desk)))
    }

    fn bind(address: SocketAddr, desk: Arc<Mutex<Desk>>) -> Result<DeskServer, Failure> {
        let listener = TcpListener::bind(address).map_err(|e| {
            Failure::Input(format!(
                "the desk on {address}: {e} (is another desk or tool on that port? give another with --web)"
            ))
        })?;
        let local = listener.local_addr().map_err(|e| Failure::Runtime(e.to_string()))?;
        listener.set_nonblocking(true).map_err(|e| Failure::Runtime(e.to_string()))?;
        let token = if local.ip().is_loopback() { None } else { Some(http::new_token().map_err(Failure::Runtime)?) };
        let stop = Arc::new(AtomicBool::new(false));
        let (d, s, t) = (desk.clone(), stop.clone(), token.clone());
        let accept = std::thread::Builder::new()
            .name("desk-http".into())
            .spawn(move || accept_loop(listener, d, s, t))
            .map_err(|e| Failure::Runtime(format!("the desk's thread: {e}")))?;
        Ok(DeskServer { local, token, desk, stop, threads: vec![accept] })
    }

    /// The address bound (the port, if 0 was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The token every request must carry (off loopback).
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// The page's address, with its token.
    pub fn url(&self) -> String {
        let host = if self.local.ip().is_unspecified() {
            format!("<this host>:{}", self.local.port())
        } else {
            self.local.to_string()
        };
        match &self.token {
            Some(t) => format!("http://{host}/?token={t}"),
            None => format!("http://{host}/"),
        }
    }

    /// What it served so far.
    pub fn stats(&self) -> Stats {
        lock(&self.desk).stats.clone()
    }

    /// Whether the run it watches is over.
    pub fn over(&self) -> bool {
        lock(&self.desk).run.over
    }

    /// Stops serving (every page is closed) and says what it served.
    pub fn stop(mut self) -> Stats {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        self.stats()
    }

    /// The summary's account of it.
    pub fn summary(address: SocketAddr, s: &Stats) -> record::summary::WebSummary {
        record::summary::WebSummary {
            address: address.to_string(),
            sessions_count: s.sessions,
            frames_sent: s.frames_sent,
            frames_dropped: s.frames_dropped,
            rows_missed: s.rows_missed,
            calibrations_count: s.calibrations,
            refused_count: s.refused,
            unauthorized_count: s.unauthorized,
        }
    }
}

impl Drop for DeskServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

fn accept_loop(listener: TcpListener, desk: Arc<Mutex<Desk>>, stop: Arc<AtomicBool>, token: Option<String>) {
    let active = Arc::new(AtomicUsize::new(0));
    let mut pages: Vec<JoinHandle<()>> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((mut s, _)) => {
                let _ = s.set_nonblocking(false);
                if active.load(Ordering::Relaxed) >= MAX_CONNECTIONS {
                    http::text(&mut s, "503 Service Unavailable", "the desk serves 32 pages at once: close one\n");
                    continue;
                }
                active.fetch_add(1, Ordering::Relaxed);
                let (d, st, t, a) = (desk.clone(), stop.clone(), token.clone(), active.clone());
                let spawned = std::thread::Builder::new().name("desk-page".into()).spawn(move || {
                    handle(s, &d, &st, t.as_deref());
                    a.fetch_sub(1, Ordering::Relaxed);
                });
                match spawned {
                    Ok(h) => pages.push(h),
                    Err(_) => {
                        active.fetch_sub(1, Ordering::Relaxed);
                    }
                }
                pages.retain(|h| !h.is_finished());
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => {
                tracing::warn!("the desk: accepting a connection: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    for h in pages {
        let _ = h.join();
    }
}

/// One connection: a file, the layout, or a page's WebSocket.
fn handle(mut s: TcpStream, desk: &Arc<Mutex<Desk>>, stop: &Arc<AtomicBool>, token: Option<&str>) {
    let req = match http::read_request(&mut s) {
        Ok(r) => r,
        Err(e) => return http::text(&mut s, "400 Bad Request", &format!("{e}\n")),
    };
    if let Some(t) = token
        && !req.token().is_some_and(|got| http::same_token(got, t))
    {
        lock(desk).stats.unauthorized += 1;
        let msg = "this desk needs its token: open the address `launch` printed (http://HOST:PORT/?token=...)\n";
        return http::text(&mut s, "401 Unauthorized", msg);
    }
    if req.method != "GET" {
        return http::text(&mut s, "405 Method Not Allowed", "the desk answers GET only\n");
    }
    match req.path.as_str() {
        "/ws" if req.is_upgrade() => {
            if req.foreign_origin() {
                lock(desk).stats.unauthorized += 1;
                return http::text(&mut s, "403 Forbidden", "a WebSocket from a page of another origin\n");
            }
            if let Err(e) = http::accept_upgrade(&mut s, &req) {
                return http::text(&mut s, "400 Bad Request", &format!("{e}\n"));
            }
            session::serve(s, desk.clone(), stop.clone());
        }
        "/" | "/index.html" => http::respond(&mut s, "200 OK", "text/html; charset=utf-8", http::INDEX_HTML.as_bytes()),
        "/desk.js" => http::respond(&mut s, "200 OK", "text/javascript; charset=utf-8", http::DESK_JS.as_bytes()),
        "/desk.css" => http::respond(&mut s, "200 OK", "text/css; charset=utf-8", http::DESK_CSS.as_bytes()),
        "/api/layout" => {
            let body = serde_json::to_vec(&lock(desk).layout).unwrap_or_default();
            http::respond(&mut s, "200 OK", "application/json", &body)
        }
        _ => http::text(&mut s, "404 Not Found", "not a page of the desk: / is\n"),
    }
}

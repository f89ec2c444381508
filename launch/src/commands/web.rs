//! `launch web RUN_DIR`, and the desk of `launch run ... --web`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use rig::Failure;
use rig::spec::RunSpec;

use super::shared::stop_flag;
use crate::cli::WebArgs;

fn failure(e: desk::Failure) -> Failure {
    match e {
        desk::Failure::Input(m) => Failure::Input(m),
        desk::Failure::Runtime(m) => Failure::runtime(m),
    }
}

fn address(s: &str) -> Result<std::net::SocketAddr, Failure> {
    desk::parse_address(s).map_err(Failure::Input)
}

/// Says where the page is (and its token, off loopback).
fn announce(server: &desk::DeskServer, what: &str) {
    eprintln!("launch: the desk of {what}: {}", server.url());
    if server.token().is_some() {
        eprintln!(
            "launch: the desk listens beyond this machine ({}): every request needs the token above",
            server.local_addr()
        );
    }
}

/// The desk of a run about to start in `dir`: its layout checked against
/// the run's characteristics, its port bound, before the run starts.
pub struct RunDesk {
    server: desk::DeskServer,
}

impl RunDesk {
    pub fn start(addr: &str, layout: Option<&Path>, spec: &RunSpec, dir: &Path) -> Result<RunDesk, Failure> {
        let layout = desk::load_layout(layout, &spec.characteristics).map_err(failure)?;
        let server = desk::DeskServer::live(address(addr)?, layout, spec.characteristics.clone(), dir, false)
            .map_err(failure)?;
        announce(&server, "this run");
        Ok(RunDesk { server })
    }

    /// Ends the desk (its pages are closed) and puts what it served into the summary.
    pub fn finish(self, dir: &Path, summary: &mut record::Summary) -> Result<(), Failure> {
        let local = self.server.local_addr();
        let stats = self.server.stop();
        summary.web = Some(desk::DeskServer::summary(local, &stats));
        if stats.frames_dropped > 0 || stats.rows_missed > 0 {
            eprintln!(
                "launch: the desk dropped {} frames to slow pages and missed {} ticks of rows (the record has every tick)",
                stats.frames_dropped, stats.rows_missed
            );
        }
        record::summary::write_json(dir, summary)?;
        Ok(())
    }
}

/// Whether the run in `dir` is going: its run.toml names a launcher that is alive, and it has no summary yet.
fn running(dir: &Path) -> bool {
    let Ok(run) = transport::run::RunFile::load(&dir.join("run.toml")) else { return false };
    let alive = run.launcher_pid.is_some_and(|pid| {
        nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), None::<nix::sys::signal::Signal>).is_ok()
    });
    alive && !dir.join("summary.json").exists()
}

/// Waits for a run to write `dir/run.toml` (a run about to start).
fn wait_for_run(dir: &Path) -> Result<(), Failure> {
    let t0 = Instant::now();
    let stop = stop_flag();
    if !dir.join("run.toml").exists() {
        eprintln!("launch: waiting for a run to start in {} (at most 30 s)", dir.display());
    }
    while !dir.join("run.toml").exists() {
        if stop.load(Ordering::Relaxed) || t0.elapsed() > Duration::from_secs(30) {
            return Err(Failure::Input(format!(
                "{}: no run started there (no run.toml, no record.mf4): give a run's output directory (`launch run --out DIR`)",
                dir.display()
            )));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}

/// `launch web RUN_DIR`: the desk of a running network (then of its
/// record), or of a finished run; until Ctrl-C (or --linger after the end).
pub fn web(a: WebArgs) -> Result<ExitCode, Failure> {
    let dir: PathBuf = a.run.clone();
    if !dir.is_dir() {
        return Err(Failure::Input(format!("{}: no such directory (a run's `launch run --out DIR`)", dir.display())));
    }
    let addr = address(&a.web)?;
    let live = running(&dir) || !dir.join("record.mf4").exists();
    let server = if live {
        wait_for_run(&dir)?;
        let run = transport::run::RunFile::load(&dir.join("run.toml")).map_err(|e| Failure::Input(e.to_string()))?;
        let layout = desk::load_layout(a.layout.as_deref(), &run.characteristics).map_err(failure)?;
        desk::DeskServer::live(addr, layout, run.characteristics, &dir, true).map_err(failure)?
    } else {
        desk::DeskServer::recorded(addr, a.layout.clone(), &dir).map_err(failure)?
    };
    announce(&server, &format!("{} ({})", dir.display(), if live { "running" } else { "finished" }));
    eprintln!("launch: serving until Ctrl-C");
    let stop = stop_flag();
    let mut over_at: Option<Instant> = None;
    while !stop.load(Ordering::Relaxed) {
        if server.over() {
            let t = *over_at.get_or_insert_with(Instant::now);
            if a.linger.is_some_and(|s| t.elapsed().as_secs_f64() >= s) {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let s = server.stop();
    eprintln!(
        "launch: the desk served {} pages, {} frames ({} dropped), {} calibrations ({} refused)",
        s.sessions, s.frames_sent, s.frames_dropped, s.calibrations, s.refused
    );
    Ok(ExitCode::SUCCESS)
}

/// The network as processes with the desk serving a page (a client as a
/// browser is) that plots `n` signals: its summary, and what the page took.
pub fn watched_network(
    spec: &RunSpec,
    out: &rig::spec::Output,
    stop: &std::sync::Arc<std::sync::atomic::AtomicBool>,
    n: usize,
) -> Result<(record::Summary, String), Failure> {
    let layout = desk::client::bench_layout(n).map_err(|e| Failure::runtime(e.to_string()))?;
    let addr = address("127.0.0.1:0")?;
    let server =
        desk::DeskServer::live(addr, layout, spec.characteristics.clone(), &out.dir, false).map_err(failure)?;
    let at = server.local_addr();
    let page_stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let ps = page_stop.clone();
    let page = std::thread::spawn(move || desk::client::watch(at, 1000, &ps));
    let ran = rig::supervise::run_network(spec, out, stop);
    page_stop.store(true, Ordering::Relaxed);
    let taken = page.join().map_err(|_| Failure::runtime("the bench's page panicked"))?;
    let stats = server.stop();
    let summary = ran?;
    let taken = taken.map_err(Failure::runtime)?;
    let line = format!(
        "desk: {} frames ({:.1} MB) to the page, {} dropped, {} ticks of rows missed",
        taken.frames,
        taken.bytes as f64 / 1e6,
        stats.frames_dropped,
        stats.rows_missed
    );
    Ok((summary, line))
}

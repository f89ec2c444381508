//! `launch dbc` and `launch can-log`: the network as a CAN bus.

use std::path::PathBuf;
use std::process::ExitCode;

use canbus::dbc::{Node, resolution_text};
use canbus::{Bus, BusLogs, Layout};
use rig::Failure;
use rig::network::UnitConfig;
use rig::spec::{Overrides, RunSpec};

use crate::cli::{CanLogArgs, DbcArgs};

fn bus_of(fd: bool) -> Bus {
    if fd { Bus::Fd } else { Bus::Classic }
}

/// What runs a unit, for its node's comment.
fn runs(unit: bus::UnitId, c: &UnitConfig) -> String {
    if let Some(r) = &c.remote {
        return format!("{}: {} on host {} ({})", unit.name(), r.binary, r.host, r.endpoint);
    }
    if let Some(f) = &c.foreign {
        return format!("{}: {:?} {}", unit.name(), f.kind, f.path.display());
    }
    match &c.binary {
        Some(b) => format!("{}: the binary {}", unit.name(), b.display()),
        None => format!("{}: this workspace's {}", unit.name(), unit.name()),
    }
}

/// The DBC's nodes: the network's units.
pub fn nodes(spec: &RunSpec) -> Vec<Node> {
    spec.units.iter().map(|(&unit, c)| Node { unit, comment: runs(unit, c) }).collect()
}

/// `launch dbc NETWORK`.
pub fn dbc(a: DbcArgs) -> Result<ExitCode, Failure> {
    let spec = RunSpec::resolve(&a.network, &Overrides::default())?;
    let layout = Layout::new(bus_of(a.fd));
    let stem = a.network.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "network".into());
    let out = a.out.unwrap_or_else(|| PathBuf::from(format!("{stem}{}.dbc", if a.fd { "-fd" } else { "" })));
    let title = format!(
        "{} with {}: every frame as {} messages at 1 kHz, written by launch {} (interface {:016x})",
        a.network.display(),
        spec.vehicle.name(),
        if a.fd { "CAN FD" } else { "CAN" },
        env!("CARGO_PKG_VERSION"),
        bus::INTERFACE_HASH
    );
    let text = canbus::dbc::dbc(&layout, &nodes(&spec), &title);
    std::fs::write(&out, text).map_err(|e| Failure::Input(format!("writing {}: {e}", out.display())))?;
    if a.list {
        for m in &layout.messages {
            println!("0x{:03X} {} ({} bytes, from {})", m.id, m.name, m.len, m.sender().name());
            for s in &m.signals {
                println!("    {:<32} {}", s.name, resolution_text(&s.scaling, s.unit));
            }
        }
    }
    let signals: usize = layout.messages.iter().map(|m| m.signals.len()).sum();
    let kbps = canbus::dbc::bits_per_ms(&layout);
    let load = match layout.bus {
        Bus::Classic if kbps > 1000 => ": more than a 1 Mbit/s CAN bus carries (--fd for CAN FD)",
        _ => "",
    };
    println!(
        "{}: {} messages ({signals} signals) of {}, each every 1 ms: about {kbps} kbit/s before bit stuffing{load}",
        out.display(),
        layout.messages.len(),
        if a.fd { "CAN FD" } else { "CAN" },
    );
    Ok(ExitCode::SUCCESS)
}

/// `launch can-log RUN_DIR`: the bus log of a finished run's record.
pub fn can_log(a: CanLogArgs) -> Result<ExitCode, Failure> {
    let record = a.run.join("record.mf4");
    let f = record::mdf::MdfReader::read(&record).map_err(|e| Failure::Input(e.to_string()))?;
    let ours: Vec<String> = record::mdf_channels().into_iter().map(|c| c.name).collect();
    let theirs: Vec<String> = f.channels.iter().map(|c| c.name.clone()).collect();
    if ours != theirs {
        return Err(Failure::Input(format!(
            "{}: its channels are not this build's frames (a record of another interface); write its log with the build that ran it",
            record.display()
        )));
    }
    let outs = if a.out.is_empty() { vec![a.run.join("can.asc"), a.run.join("can.mf4")] } else { a.out.clone() };
    for p in &outs {
        canbus::LogFormat::of(p).map_err(|e| Failure::Input(e.to_string()))?;
    }
    // the record's own words: its header comment's text
    let said = f.comment.split_once("<TX>").and_then(|(_, r)| r.split_once("</TX>")).map(|(t, _)| t).unwrap_or("");
    let comment =
        format!("from {}: {}", record.display(), said.replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"));
    let mut logs = BusLogs::create(&outs, bus_of(a.fd), &comment).map_err(|e| Failure::Input(e.to_string()))?;
    let mut ticks = Vec::with_capacity(2);
    for i in 0..f.records() {
        let row = record::row_from_bytes(f.record(i))
            .ok_or_else(|| Failure::Input(format!("{}: record {i} is cut short", record.display())))?;
        if ticks.len() < 2 {
            ticks.push(row.sensors.tick);
        }
        logs.write(&row).map_err(|e| Failure::runtime(e.to_string()))?;
    }
    let w = logs.finish().map_err(|e| Failure::runtime(e.to_string()))?;
    for p in &w.files {
        println!("{}: {} ticks, {} CAN frames", p.display(), w.ticks, w.frames_per_file);
    }
    if let [a, b] = ticks[..]
        && b > a + 1
    {
        eprintln!(
            "launch: the record holds every {}th tick (its raster): so does the log; for every tick run with --raster-ms 1, or log while it runs (launch run --can-log)",
            b - a
        );
    }
    if w.saturated > 0 {
        eprintln!(
            "launch: {} values were outside their signal's range and logged as its end (launch dbc --list gives the ranges)",
            w.saturated
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The live CAN view's server, bound now (a port in use is refused before the run).
pub struct Server {
    server: canlive::CanServer,
}

/// `launch run --can-server ADDR`: binds and serves the run that goes into `dir`.
pub fn start_server(
    addr: &str,
    spec: &RunSpec,
    fd: bool,
    dir: &std::path::Path,
    wait_s: Option<f64>,
) -> Result<Server, Failure> {
    let addr: std::net::SocketAddr = addr.parse().map_err(|e| Failure::Input(format!("--can-server {addr}: {e}")))?;
    let overridable = spec.units.iter().filter(|(_, c)| c.can_override).map(|(u, _)| *u).collect();
    let server = canlive::CanServer::start(canlive::Config { addr, bus: bus_of(fd), overridable }, dir)
        .map_err(|e| Failure::Input(e.to_string()))?;
    let at = server.local_addr();
    eprintln!(
        "launch: CAN{} over socketcand on {at}, bus can0 (python-can: can.Bus(interface=\"socketcand\", host=\"{}\", port={}, channel=\"can0\"); launch dbc{} gives the DBC)",
        if fd { " FD" } else { "" },
        at.ip(),
        at.port(),
        if fd { " --fd" } else { "" }
    );
    if let Some(w) = wait_s {
        eprintln!("launch: waiting up to {w} s for a CAN client to receive (--can-wait)");
        if !server.wait_for_client(std::time::Duration::from_secs_f64(w)) {
            return Err(Failure::Input(format!("--can-wait: no CAN client in {w} s; the run did not start")));
        }
    }
    Ok(Server { server })
}

impl Server {
    /// Ends it (its clients get what their queues hold) and says what it did.
    pub fn finish(self) -> record::summary::CanServerSummary {
        let address = self.server.local_addr().to_string();
        let c = self.server.finish();
        if c.frames_dropped > 0 || c.rows_missed > 0 {
            eprintln!(
                "launch: the CAN server dropped {} frames to slow clients and missed {} ticks of rows (the record has every tick)",
                c.frames_dropped, c.rows_missed
            );
        }
        record::summary::CanServerSummary {
            address,
            clients_count: c.clients,
            frames_sent: c.frames_sent,
            frames_dropped: c.frames_dropped,
            rows_missed: c.rows_missed,
            overrides_count: c.overrides,
            refused_count: c.refused,
            malformed_count: c.malformed,
            unsupported_count: c.unsupported,
        }
    }
}

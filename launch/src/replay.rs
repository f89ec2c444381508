//! `launch replay`: one unit alone, in lockstep, fed tick by tick from a
//! record, its outputs compared with the recorded ones.
//!
//! The launcher takes the plant's side of the barrier ([`bus::net::run_plant_with`]
//! with only the replayed unit live): the bus frame of tick `k` is exactly
//! what the unit saw in the recorded run, `Sensors(k)` from record row `k`
//! and every controller frame of `k - 1` from row `k - 1` (its own too: the
//! replay is open loop, so one difference does not feed the next). The
//! unit's frame of `k` is then compared with row `k`'s, field by field.
//!
//! The record carries the run it came from ([`record::context::RunContext`]:
//! vehicle file, cycle, parameters, raster), so a record is all a replay
//! needs. Only a record of every tick (`raster_ms = 1`) can be replayed.

use std::collections::BTreeMap;
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::net::{NetError, NetSettings, PlantSide, run_plant_with};
use bus::run::{RunFile, UnitRun, WaitStrategy};
use bus::{BusFrames, FieldType, Frame, INTERFACE_HASH, Sensors, TICK_S, UnitId};
use iceoryx2::prelude::ipc;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use record::context::RunContext;
use record::mdf::{MdfFile, MdfReader};
use serde::Serialize;

use crate::Failure;
use crate::process::{IOX_ROOT, check_binary, default_binary, describe, run_prefix, tail};

/// How long the unit may take to announce itself, and to answer a tick.
const ANNOUNCE_TIMEOUT_S: f64 = 5.0;
const STALL_TIMEOUT_S: f64 = 2.0;

/// What to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    pub record: PathBuf,
    pub unit: UnitId,
    /// `None`: the workspace's build next to `launch`.
    pub binary: Option<PathBuf>,
    /// 0: bit for bit. Else a float may differ by `tolerance * max(|a|, |b|, 1)`.
    pub tolerance: f64,
    /// Where the unit's run file, inputs and log go (kept); `None`: a
    /// temporary directory, removed afterwards.
    pub out: Option<PathBuf>,
    pub progress: bool,
}

/// One signal that differs.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SignalDiff {
    pub signal: String,
    /// Ticks on which it differs.
    pub ticks: u64,
    pub first_tick: u64,
    /// The largest `|a - b| / max(|a|, |b|, 1)` seen.
    pub max_rel: f64,
}

/// A value at the first divergent tick.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FirstDiff {
    pub signal: String,
    pub recorded: f64,
    pub replayed: f64,
}

/// The outcome of a replay.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    pub record: String,
    pub unit: String,
    pub binary: String,
    pub build: String,
    pub vehicle: String,
    pub cycle: String,
    pub ticks: u64,
    pub tolerance: f64,
    /// The record was not finished (its run did not end normally).
    pub record_unfinished: bool,
    /// Ticks on which at least one signal differs.
    pub differing_ticks: u64,
    /// A real-time record: ticks on which the unit's recorded frame was not
    /// its own of that tick (held, or rewritten by a safe state), not compared.
    pub held_ticks: u64,
    pub first_divergent_tick: Option<u64>,
    pub first: Vec<FirstDiff>,
    pub signals: Vec<SignalDiff>,
    pub wall_time_s: f64,
}

impl ReplayReport {
    pub fn identical(&self) -> bool {
        self.differing_ticks == 0
    }

    /// What `launch replay` prints.
    pub fn text(&self) -> String {
        let mut s = format!(
            "replay {} ({}, build {}) on {}: {} ticks ({:.3} s) of {} over {}, in {:.2} s\n",
            self.unit,
            self.binary,
            self.build,
            self.record,
            self.ticks,
            self.ticks as f64 * TICK_S,
            self.vehicle,
            self.cycle,
            self.wall_time_s
        );
        if self.record_unfinished {
            s.push_str("  (the record is unfinished: its run did not end normally; every row it holds was replayed)\n");
        }
        if self.held_ticks > 0 {
            s.push_str(&format!(
                "  ({} ticks not compared: the real-time record holds the unit's previous frame or a safe state there)\n",
                self.held_ticks
            ));
        }
        if self.identical() {
            if self.tolerance == 0.0 {
                s.push_str(&format!("  identical: every signal of {} on every tick, bit for bit\n", self.unit));
            } else {
                s.push_str(&format!(
                    "  identical within tolerance {:e}: every signal of {} on every tick\n",
                    self.tolerance, self.unit
                ));
            }
            return s;
        }
        let k = self.first_divergent_tick.unwrap_or(0);
        s.push_str(&format!(
            "  differs: first at tick {k} ({:.3} s); {} of {} ticks differ{}\n",
            k as f64 * TICK_S,
            self.differing_ticks,
            self.ticks,
            if self.tolerance > 0.0 { format!(" beyond tolerance {:e}", self.tolerance) } else { String::new() }
        ));
        let w = self.signals.iter().map(|d| d.signal.len()).chain(self.first.iter().map(|d| d.signal.len())).max();
        let w = w.unwrap_or(10);
        s.push_str(&format!("  at tick {k}:\n"));
        for d in &self.first {
            s.push_str(&format!("    {:<w$}  recorded {:<24} replayed {}\n", d.signal, d.recorded, d.replayed));
        }
        s.push_str("  ticks that differ, per signal:\n");
        for d in &self.signals {
            s.push_str(&format!(
                "    {:<w$}  {:>9} ticks  first at tick {:<9} largest relative difference {:.3e}\n",
                d.signal, d.ticks, d.first_tick, d.max_rel
            ));
        }
        s
    }
}

fn input(m: String) -> Failure {
    Failure::Input(m)
}

/// Checks a record and its run context for a replay.
fn open_record(path: &Path) -> Result<(MdfFile, RunContext), Failure> {
    let f = MdfReader::read(path).map_err(|e| {
        let m = e.to_string();
        input(if m.contains(&path.display().to_string()) { m } else { format!("{}: {m}", path.display()) })
    })?;
    let mine = record::mdf_channels();
    if f.channels != mine {
        let first = f
            .channels
            .iter()
            .zip(mine.iter())
            .find(|(a, b)| a != b)
            .map(|(a, b)| format!("its channel `{}` is `{}` here", a.name, b.name))
            .unwrap_or_else(|| format!("it has {} channels, this build {}", f.channels.len(), mine.len()));
        return Err(input(format!(
            "{}: written by a build with other frames ({first}); replay it with the build that wrote it",
            path.display()
        )));
    }
    let Some(text) = f.property(RunContext::PROPERTY) else {
        return Err(input(format!(
            "{}: the record does not say which run it came from (no `{}` in its header); records of this build do: record the run again",
            path.display(),
            RunContext::PROPERTY
        )));
    };
    let ctx = RunContext::from_toml(&text)
        .map_err(|e| input(format!("{}: its `{}` header cannot be read: {e}", path.display(), RunContext::PROPERTY)))?;
    let here = format!("{INTERFACE_HASH:016x}");
    if ctx.interface_hash != here {
        return Err(input(format!(
            "{}: written by a build of interface {}, this one is {here}; replay it with the build that wrote it",
            path.display(),
            ctx.interface_hash
        )));
    }
    if ctx.raster_ms != 1 {
        return Err(input(format!(
            "{}: the record holds every {}th tick (raster {} ms); a replay feeds the unit every tick, so it needs a record at a 1 ms raster: run again with `--raster-ms 1`",
            path.display(),
            ctx.raster_ms,
            ctx.raster_ms
        )));
    }
    if f.records() == 0 {
        return Err(input(format!("{}: the record holds no rows: nothing to replay", path.display())));
    }
    Ok((f, ctx))
}

/// The record as the plant's side of the replay.
struct Source<'a> {
    file: &'a MdfFile,
    k: usize,
}

impl Source<'_> {
    fn row(&self, i: usize) -> BusFrames {
        record::row_from_bytes(self.file.record(i)).unwrap_or_default()
    }
}

impl PlantSide for Source<'_> {
    fn sensors(&self) -> Sensors {
        self.row(self.k).sensors
    }

    fn step(&mut self, _frames: &BusFrames) {
        self.k += 1;
    }

    fn bus_frame(&mut self, row: &mut BusFrames) {
        // Sensors(k) of row k, every controller frame of k - 1 of row k - 1
        let sensors = self.sensors();
        *row = if self.k == 0 { BusFrames::default() } else { self.row(self.k - 1) };
        row.sensors = sensors;
        // the frames applied on k - 1; in a real-time record a held one
        // still carries the tick it was made on
        let prev = self.k.saturating_sub(1) as u64;
        (row.driver.tick, row.hvc.tick, row.engine.tick, row.mg1.tick, row.mg2.tick) = (prev, prev, prev, prev, prev);
    }
}

/// Counts per field of one frame type.
#[derive(Debug, Default)]
struct Tally {
    ticks: Vec<u64>,
    first_at: Vec<u64>,
    max_rel: Vec<f64>,
    differing_ticks: u64,
    first_tick: Option<u64>,
    first: Vec<FirstDiff>,
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1.0)
}

fn compare_frame<F: Frame>(live: &F, rec: &F, k: u64, tol: f64, t: &mut Tally) {
    if t.ticks.is_empty() {
        t.ticks = vec![0; F::FIELDS.len()];
        t.first_at = vec![0; F::FIELDS.len()];
        t.max_rel = vec![0.0; F::FIELDS.len()];
    }
    let mut any = false;
    for (i, field) in F::FIELDS.iter().enumerate() {
        let (a, b) = (rec.value(i), live.value(i));
        let same = match field.ty {
            FieldType::F64 if tol > 0.0 => a.to_bits() == b.to_bits() || rel(a, b) <= tol,
            _ => a.to_bits() == b.to_bits(),
        };
        if same {
            continue;
        }
        any = true;
        if t.ticks[i] == 0 {
            t.first_at[i] = k;
        }
        t.ticks[i] += 1;
        let r = rel(a, b);
        t.max_rel[i] = if r.is_nan() { f64::INFINITY } else { t.max_rel[i].max(r) };
        if t.first_tick.is_none_or(|f| f == k) {
            t.first_tick = Some(k);
            t.first.push(FirstDiff { signal: format!("{}.{}", F::NAME, field.name), recorded: a, replayed: b });
        }
    }
    if any {
        t.differing_ticks += 1;
    }
}

fn signals<F: Frame>(t: &Tally) -> Vec<SignalDiff> {
    F::FIELDS
        .iter()
        .enumerate()
        .filter(|(i, _)| t.ticks.get(*i).is_some_and(|&n| n > 0))
        .map(|(i, f)| SignalDiff {
            signal: format!("{}.{}", F::NAME, f.name),
            ticks: t.ticks[i],
            first_tick: t.first_at[i],
            max_rel: t.max_rel[i],
        })
        .collect()
}

fn compare_unit(unit: UnitId, live: &BusFrames, rec: &BusFrames, k: u64, tol: f64, t: &mut Tally) {
    match unit {
        UnitId::Driver => compare_frame(&live.driver, &rec.driver, k, tol, t),
        UnitId::HvcEcu => compare_frame(&live.hvc, &rec.hvc, k, tol, t),
        UnitId::EngineEcu => compare_frame(&live.engine, &rec.engine, k, tol, t),
        UnitId::Mg1Ecu => compare_frame(&live.mg1, &rec.mg1, k, tol, t),
        UnitId::Mg2Ecu => compare_frame(&live.mg2, &rec.mg2, k, tol, t),
        UnitId::Plant => {}
    }
}

fn unit_signals(unit: UnitId, t: &Tally) -> Vec<SignalDiff> {
    match unit {
        UnitId::Driver => signals::<bus::DriverCmd>(t),
        UnitId::HvcEcu => signals::<bus::HvcCmd>(t),
        UnitId::EngineEcu => signals::<bus::EngineCmd>(t),
        UnitId::Mg1Ecu => signals::<bus::Mg1Cmd>(t),
        UnitId::Mg2Ecu => signals::<bus::Mg2Cmd>(t),
        UnitId::Plant => Vec::new(),
    }
}

/// Stops the unit's process group (the unit and whatever it started).
fn stop(child: &mut Child) {
    let group = Pid::from_raw(-(child.id() as i32));
    let _ = kill(group, Signal::SIGTERM);
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(2) && child.try_wait().ok().flatten().is_none() {
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = kill(group, Signal::SIGKILL);
    let _ = child.wait();
}

/// Replays one unit from a record.
pub fn replay(o: &ReplayOptions) -> Result<ReplayReport, Failure> {
    if o.unit == UnitId::Plant {
        let names: Vec<&str> = UnitId::ALL[1..].iter().map(|u| u.name()).collect();
        return Err(input(format!(
            "the plant is not replayed: a replay takes the plant's side itself, feeding one controller from the record; replay one of {}",
            names.join(", ")
        )));
    }
    if !(o.tolerance.is_finite() && (0.0..1.0).contains(&o.tolerance)) {
        return Err(input(format!("--tolerance {}: a relative tolerance from 0 (bit for bit) below 1", o.tolerance)));
    }
    let (file, ctx) = open_record(&o.record)?;
    let (binary, default) = match &o.binary {
        Some(b) => (b.clone(), false),
        None => (default_binary(o.unit), true),
    };
    check_binary(o.unit, &binary, default)?;
    // the unit's inputs, from the record
    let temp = o.out.is_none();
    let dir =
        o.out.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("launch-replay-{}", std::process::id())));
    std::fs::create_dir_all(&dir).map_err(|e| input(format!("cannot create {}: {e}", dir.display())))?;
    let result = replay_in(o, &file, &ctx, &binary, &dir);
    if temp {
        // what a failure needs (the unit's stderr) is in its message
        let _ = std::fs::remove_dir_all(&dir);
    }
    result
}

fn replay_in(
    o: &ReplayOptions,
    file: &MdfFile,
    ctx: &RunContext,
    binary: &Path,
    dir: &Path,
) -> Result<ReplayReport, Failure> {
    let rt = |m: String| Failure::Runtime(anyhow::anyhow!(m));
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let vehicle_path = abs(&dir.join("vehicle.toml"));
    std::fs::write(&vehicle_path, &ctx.vehicle_toml)
        .map_err(|e| rt(format!("writing {}: {e}", vehicle_path.display())))?;
    let vehicle = vehicle::Vehicle::from_toml_str(&ctx.vehicle_toml, &vehicle_path).map_err(|e| {
        input(format!("{}: its vehicle ({}) cannot be read: {e}", o.record.display(), ctx.vehicle_file))
    })?;
    let cycle = match &ctx.cycle_csv {
        None => "udds".to_string(),
        Some(text) => {
            let p = abs(&dir.join(&ctx.cycle));
            std::fs::write(&p, text).map_err(|e| rt(format!("writing {}: {e}", p.display())))?;
            p.display().to_string()
        }
    };
    let ticks = file.records() as u64;
    for i in [0, file.records() - 1] {
        let t = record::row_from_bytes(file.record(i)).map(|r| r.sensors.tick);
        if t != Some(i as u64) {
            return Err(input(format!(
                "{}: row {i} holds tick {t:?}, not {i}: not a record of every tick from tick 0",
                o.record.display()
            )));
        }
    }
    let root = PathBuf::from(IOX_ROOT);
    crate::cleanup::stale_runs(&root);
    std::fs::create_dir_all(&root).map_err(|e| rt(format!("creating {}: {e}", root.display())))?;
    let prefix = run_prefix();
    let mut units = BTreeMap::new();
    units.insert(
        o.unit.name().to_string(),
        UnitRun {
            binary: abs(binary),
            cpus: Vec::new(),
            params: ctx.params.get(o.unit.name()).cloned().unwrap_or_default(),
            fault: Default::default(),
        },
    );
    let run = RunFile {
        iceoryx_prefix: prefix.clone(),
        iceoryx_root: root.clone(),
        launcher_pid: Some(std::process::id()),
        network: format!("replay of {}", o.record.display()),
        vehicle: vehicle_path,
        cycle,
        initial_soc_frac: ctx.initial_soc_frac,
        ticks,
        out_dir: abs(dir),
        raster_ms: 1,
        record_mdf: false,
        record_csv: false,
        wait: WaitStrategy::spin_then_block(100),
        stall_timeout_s: STALL_TIMEOUT_S,
        announce_timeout_s: ANNOUNCE_TIMEOUT_S,
        latency_probe_ticks: 0,
        max_wall_s: None,
        realtime: false,
        lost_after_misses: bus::run::DEFAULT_LOST_AFTER_MISSES,
        rt_priority: None,
        units,
    };
    let run_file = abs(&dir.join("run.toml"));
    run.save(&run_file).map_err(|e| rt(format!("writing {}: {e}", run_file.display())))?;
    let log = dir.join(format!("{}.log", o.unit.name()));
    let err = File::create(&log).map_err(|e| rt(format!("creating {}: {e}", log.display())))?;
    let mut child = Command::new(binary)
        .process_group(0)
        .arg("--run")
        .arg(&run_file)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .map_err(|e| input(format!("{}: cannot start {}: {e}", o.unit.name(), binary.display())))?;
    let outcome = drive(o, file, ticks, &run, binary, &mut child, &log);
    stop(&mut child);
    crate::cleanup::run(&prefix, &root);
    let (tally, held_ticks, build, wall) = outcome?;
    let cycle_name = ctx.cycle.clone();
    Ok(ReplayReport {
        record: o.record.display().to_string(),
        unit: o.unit.name().to_string(),
        binary: binary.display().to_string(),
        build,
        vehicle: vehicle.name().to_string(),
        cycle: cycle_name,
        ticks,
        tolerance: o.tolerance,
        record_unfinished: !file.finished,
        differing_ticks: tally.differing_ticks,
        held_ticks,
        first_divergent_tick: tally.first_tick,
        signals: unit_signals(o.unit, &tally),
        first: tally.first,
        wall_time_s: wall,
    })
}

/// The plant's side of the replay; on failure, says what the unit did.
fn drive(
    o: &ReplayOptions,
    file: &MdfFile,
    ticks: u64,
    run: &RunFile,
    binary: &Path,
    child: &mut Child,
    log: &Path,
) -> Result<(Tally, u64, String, f64), Failure> {
    let net = NetSettings::from_run(run);
    let mut live = [false; 5];
    live[o.unit.index() - 1] = true;
    let mut source = Source { file, k: 0 };
    let mut tally = Tally::default();
    let mut held = 0u64;
    let bit = 1u32 << (o.unit.index() - 1);
    let bar = crate::run::progress_bar(ticks, o.progress);
    let mut started: Option<Instant> = None;
    let end = run_plant_with::<ipc::Service, _>(
        &mut source,
        &net,
        ticks,
        live,
        || {},
        |row| {
            let k = row.sensors.tick;
            let t0 = *started.get_or_insert_with(Instant::now);
            let rec = record::row_from_bytes(file.record(k as usize))
                .ok_or_else(|| NetError::Protocol(format!("record row {k} is short")))?;
            // Sensors(k + 1) says whether the recorded frame of k was the unit's own:
            // not when it was held, nor when a safe state rewrote it
            let i = k as usize + 1;
            let next = (i < file.records()).then(|| record::row_from_bytes(file.record(i))).flatten();
            let not_its_own = next.is_some_and(|n| {
                let lost = std::array::from_fn(|j| n.sensors.net_lost_units_bits & (1 << j) != 0);
                n.sensors.net_held_units_bits & bit != 0 || plant::safe_state_covers(lost)[o.unit.index() - 1]
            });
            if not_its_own {
                held += 1;
            } else {
                compare_unit(o.unit, row, &rec, k, o.tolerance, &mut tally);
            }
            if k % 4096 == 0 {
                crate::run::update_bar(&bar, k, t0);
            }
            Ok(())
        },
    );
    bar.finish_and_clear();
    let wall = started.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
    match end {
        Ok(end) => {
            let build = end.announcements.first().map(|a| a.build()).unwrap_or_else(|| "unknown".into());
            Ok((tally, held, build, wall))
        }
        Err(e) => {
            // the unit's own account, if it has ended
            let t = Instant::now();
            let mut status = None;
            while t.elapsed() < Duration::from_millis(500) && status.is_none() {
                status = child.try_wait().ok().flatten();
                std::thread::sleep(Duration::from_millis(10));
            }
            let mut msg = match (&e, status) {
                (_, Some(st)) => format!(
                    "{} (pid {}, {}) {} {}",
                    o.unit.name(),
                    child.id(),
                    binary.display(),
                    describe(&st),
                    if source.k == 0 { "before tick 0".to_string() } else { format!("at tick {}", source.k) }
                ),
                (NetError::Stalled(_), None) if source.k == 0 => format!(
                    "{} (pid {}, {}) did not announce itself within {ANNOUNCE_TIMEOUT_S:.1} s of starting (is it a build of this project's {}?)",
                    o.unit.name(),
                    child.id(),
                    binary.display(),
                    o.unit.name()
                ),
                _ => format!("replaying {} ({}): {e}", o.unit.name(), binary.display()),
            };
            let lines = tail(log, 12);
            if !lines.is_empty() {
                msg.push_str(&format!("; last lines of its stderr ({}):", log.display()));
                for l in lines {
                    msg.push_str("\n    ");
                    msg.push_str(&l);
                }
            }
            Err(match e {
                NetError::Refused(_) | NetError::IncompatibleTypes { .. } => Failure::Input(msg),
                NetError::Stalled(_) if source.k == 0 => Failure::Input(msg),
                NetError::Terminated => Failure::Interrupted,
                _ => Failure::Runtime(anyhow::anyhow!(msg)),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_compares_bit_for_bit_or_within_tolerance() {
        let a = bus::DriverCmd { tick: 7, ..Default::default() };
        let mut b = a;
        let mut t = Tally::default();
        compare_frame(&b, &a, 7, 0.0, &mut t);
        assert_eq!(t.differing_ticks, 0);
        let i = bus::DriverCmd::FIELDS.iter().position(|f| f.ty == FieldType::F64).unwrap();
        let name = bus::DriverCmd::FIELDS[i].name;
        // one f64 field a hair off
        let mut values = vec![0.0; bus::DriverCmd::FIELDS.len()];
        a.write_values(&mut values);
        let mut bytes = Vec::new();
        a.write_le_bytes(&mut bytes);
        let off = bus::DriverCmd::FIELDS[i].offset;
        bytes[off..off + 8].copy_from_slice(&1e-12f64.to_le_bytes());
        b = bus::DriverCmd::read_le_bytes(&bytes).unwrap();
        compare_frame(&b, &a, 8, 0.0, &mut t);
        assert_eq!(t.differing_ticks, 1);
        assert_eq!(t.first_tick, Some(8));
        assert_eq!(t.first[0].signal, format!("driver.{name}"));
        let s = signals::<bus::DriverCmd>(&t);
        assert_eq!(s.len(), 1);
        assert_eq!((s[0].ticks, s[0].first_tick), (1, 8));
        // within a tolerance of 1e-9, it is the same
        let mut t = Tally::default();
        compare_frame(&b, &a, 8, 1e-9, &mut t);
        assert_eq!(t.differing_ticks, 0);
    }
}

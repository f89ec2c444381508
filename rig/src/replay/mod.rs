//! `launch replay`: one unit alone, in lockstep, fed tick by tick from a
//! record, its outputs compared with the recorded ones.
//!
//! The launcher takes the plant's side of the barrier ([`transport::run_plant`]
//! with only the replayed unit live): the bus frame of tick `k` is exactly
//! what the unit saw in the recorded run, `Sensors(k)` from record row `k`
//! and every controller frame of `k - 1` from row `k - 1` (its own too: the
//! replay is open loop, so one difference does not feed the next). The
//! unit's frame of `k` is then compared with row `k`'s, field by field.
//!
//! The record carries the run it came from ([`record::context::RunContext`]:
//! vehicle file, cycle, parameters, raster), so a record is all a replay
//! needs. Only a record of every tick (`raster_ms = 1`) can be replayed.
//! The record's calibration events for the unit reach it at their ticks,
//! as they did in the run.

mod compare;
mod report;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus::PerUnit;
use bus::calibration::{CalEvent, Schedule};
use bus::{BusFrames, PlantSide, Sensors, UnitId};
use record::context::RunContext;
use record::mdf::{MdfFile, MdfReader};
use transport::run::{RunFile, WaitStrategy};
use transport::{Ipc, NetError, NetSettings, Observer, PlantRun, Tick, run_plant};

pub use report::{FirstDiff, ReplayReport, SignalDiff};

use self::compare::{Tally, compare_unit, unit_signals};
use crate::builds::{check_binary, default_binary};
use crate::failure::{Failure, abs};
use crate::supervise::child::{Child, Spawn, Start};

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
    if let Some(other) = ctx.other_interface() {
        return Err(input(format!("{}: {other}; replay it with the build that wrote it", path.display())));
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
    let rt = |m: String| Failure::runtime(m);
    let vehicle_path = abs(&dir.join("vehicle.toml"));
    std::fs::write(&vehicle_path, &ctx.vehicle_toml)
        .map_err(|e| rt(format!("writing {}: {e}", vehicle_path.display())))?;
    let vehicle = vehicle::Vehicle::from_toml_str(&ctx.vehicle_toml, &vehicle_path).map_err(|e| {
        input(format!("{}: its vehicle ({}) cannot be read: {e}", o.record.display(), ctx.vehicle_file))
    })?;
    let cycle = match &ctx.cycle_csv {
        None => "udds".to_string(),
        Some(text) => {
            // its name only: a record's header does not choose where files go
            let name = Path::new(&ctx.cycle).file_name().unwrap_or(std::ffi::OsStr::new("cycle.csv"));
            let p = abs(&dir.join(name));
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
    // held until the unit and its files are gone
    let held = crate::iox_root::hold()?;
    let root = held.path().to_path_buf();
    crate::cleanup::stale_runs(&root);
    let prefix = crate::supervise::new_run(&root)?;
    let params = ctx.params.get(o.unit.name()).cloned().unwrap_or_default();
    let mut run = RunFile::new(&prefix, &root, &vehicle_path, &cycle, ctx.initial_soc_frac, ticks, &abs(dir))
        .with_unit(o.unit, &abs(binary), params);
    run.network = format!("replay of {}", o.record.display());
    run.wait = WaitStrategy::spin_then_block(100);
    (run.stall_timeout_s, run.announce_timeout_s) = (STALL_TIMEOUT_S, ANNOUNCE_TIMEOUT_S);
    let run_file = abs(&dir.join("run.toml"));
    run.save(&run_file).map_err(|e| rt(format!("writing {}: {e}", run_file.display())))?;
    let log = dir.join(format!("{}.log", o.unit.name()));
    let mut child = Child::spawn(Spawn::unit(o.unit.name(), binary, &[], &run_file, &log, Start::First))?;
    let outcome = drive(o, file, ticks, &run, &mut child);
    child.stop();
    crate::cleanup::run(&prefix, &root);
    let (tally, held_ticks, build, wall) = outcome?;
    Ok(ReplayReport {
        record: o.record.display().to_string(),
        unit: o.unit.name().to_string(),
        binary: binary.display().to_string(),
        build,
        vehicle: vehicle.name().to_string(),
        cycle: ctx.cycle.clone(),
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

/// Whether the recorded frame of unit `unit` on row `k` was not its own:
/// `Sensors(k + 1)` says whether it was held, or a safe state rewrote it.
fn not_its_own(file: &MdfFile, unit: UnitId, k: u64) -> bool {
    let i = k as usize + 1;
    let next = (i < file.records()).then(|| record::row_from_bytes(file.record(i))).flatten();
    next.is_some_and(|n| {
        let bits = |b: u32| PerUnit::new(std::array::from_fn(|j| b & (1 << j) != 0));
        let (held, lost) = (bits(n.sensors.net_held_units_bits), bits(n.sensors.net_lost_units_bits));
        held[unit] || plant::safe_state_covers(&lost)[unit]
    })
}

/// The replay's observer: each tick's frame of the unit against the record's.
struct Comparing<'a> {
    o: &'a ReplayOptions,
    file: &'a MdfFile,
    tally: Tally,
    /// Ticks whose recorded frame was not the unit's own (held, or a safe state).
    held: u64,
    bar: &'a indicatif::ProgressBar,
    started: Option<Instant>,
}

impl Observer for Comparing<'_> {
    fn tick(&mut self, t: &Tick<'_>) -> Result<(), NetError> {
        let row = t.row;
        let k = row.sensors.tick;
        let t0 = *self.started.get_or_insert_with(Instant::now);
        let rec = record::row_from_bytes(self.file.record(k as usize))
            .ok_or_else(|| NetError::Protocol(format!("record row {k} is short")))?;
        if not_its_own(self.file, self.o.unit, k) {
            self.held += 1;
        } else {
            compare_unit(self.o.unit, row, &rec, k, self.o.tolerance, &mut self.tally);
        }
        if k.is_multiple_of(4096) {
            crate::progress::update(self.bar, k, t0);
        }
        Ok(())
    }
}

/// The plant's side of the replay; on failure, says what the unit did.
fn drive(
    o: &ReplayOptions,
    file: &MdfFile,
    ticks: u64,
    run: &RunFile,
    child: &mut Child,
) -> Result<(Tally, u64, String, f64), Failure> {
    let mut live = PerUnit::<bool>::default();
    live[o.unit] = true;
    let mut source = Source { file, k: 0 };
    let bar = crate::progress::bar(ticks, o.progress);
    let mut cmp = Comparing { o, file, tally: Tally::default(), held: 0, bar: &bar, started: None };
    let mut plant_run = PlantRun::new(ticks);
    plant_run.live = live;
    plant_run.schedule = Schedule::new(recorded_calibration(o, file)?, None);
    plant_run.observers.push(&mut cmp);
    let end = run_plant::<Ipc, _>(&mut source, &NetSettings::from_run(run), plant_run, || {});
    let (tally, held, started) = (cmp.tally, cmp.held, cmp.started);
    bar.finish_and_clear();
    let wall = started.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
    match end {
        Ok(end) => {
            let build = end.announcements.first().map(|a| a.build()).unwrap_or_else(|| "unknown".into());
            Ok((tally, held, build, wall))
        }
        Err(e) => Err(unit_failure(o, e, child, source.k)),
    }
}

/// The record's calibration events for the replayed unit; `Err` if one
/// names a parameter this build of the unit does not have.
fn recorded_calibration(o: &ReplayOptions, file: &MdfFile) -> Result<Vec<CalEvent>, Failure> {
    let specs = inprocess::unit_params(o.unit);
    let mut out = Vec::new();
    for (tick, name, value) in record::calibration_events(file) {
        let Some(param) = name.strip_prefix(&format!("{}.", o.unit.name())) else {
            continue;
        };
        let Some(i) = bus::param_index(specs, param) else {
            return Err(input(format!(
                "{}: calibrates {name} at tick {tick}, which {} of this build does not have",
                o.record.display(),
                o.unit.name()
            )));
        };
        let unit = o.unit.index() as u32;
        out.push(CalEvent { tick, name_hash: bus::name_hash(param), value, unit, param: i as u32 });
    }
    Ok(out)
}

/// What a replay that failed says: the unit's own account, if it has ended.
fn unit_failure(o: &ReplayOptions, e: NetError, child: &mut Child, k: usize) -> Failure {
    let name = o.unit.name();
    let msg = match (&e, child.wait_for(Duration::from_millis(500))) {
        (_, Some(st)) => {
            let when = if k == 0 { "before tick 0".to_string() } else { format!("at tick {k}") };
            child.failure(&st, &when)
        }
        (NetError::Stalled(_), None) if k == 0 => format!(
            "{name} (pid {}, {}) did not announce itself within {ANNOUNCE_TIMEOUT_S:.1} s of starting (is it a build of this project's {name}?){}",
            child.pid(),
            child.binary().display(),
            child.stderr_tail()
        ),
        _ => format!("replaying {name} ({}): {e}{}", child.binary().display(), child.stderr_tail()),
    };
    match e {
        NetError::Refused(_) | NetError::IncompatibleTypes { .. } => Failure::Input(msg),
        NetError::Stalled(_) if k == 0 => Failure::Input(msg),
        NetError::Terminated => Failure::Interrupted,
        _ => Failure::runtime(msg),
    }
}

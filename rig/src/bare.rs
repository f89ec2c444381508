//! The bare tick loop: the same runner, services, frames and wait strategy
//! as the network, with no physics and no control. What it costs is what
//! the transport costs; the benchmark compares the network with it.

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use bus::{BusFrames, Controller, DriverCmd, EngineCmd, HvcCmd, Inputs, Mg1Cmd, Mg2Cmd, PlantSide, Sensors, UnitId};
use serde::{Deserialize, Serialize};
use transport::{Ipc, NetError, NetSettings, Observer, PlantRun, Tick, run_controller, run_plant};
use unit_main::{EXIT_INPUT, exit_code, identity, load_run_from, write_probe};

macro_rules! null {
    ($name:ident, $out:ident, $unit:expr) => {
        #[derive(Debug, Default)]
        struct $name;
        impl Controller for $name {
            type Output = $out;
            const UNIT: UnitId = $unit;
            #[inline]
            fn step(&mut self, i: &Inputs<'_>) -> $out {
                $out { tick: i.sensors.tick, ..Default::default() }
            }
        }
    };
}

null!(NullDriver, DriverCmd, UnitId::Driver);
null!(NullHvc, HvcCmd, UnitId::HvcEcu);
null!(NullEngine, EngineCmd, UnitId::EngineEcu);
null!(NullMg1, Mg1Cmd, UnitId::Mg1Ecu);
null!(NullMg2, Mg2Cmd, UnitId::Mg2Ecu);

#[derive(Debug, Default)]
struct NullPlant {
    s: Sensors,
}

impl PlantSide for NullPlant {
    fn sensors(&self) -> Sensors {
        self.s
    }
    fn step(&mut self, _: &BusFrames) {
        self.s.tick += 1;
    }
}

const BUILD: &str = concat!("launch bare-unit ", env!("CARGO_PKG_VERSION"));

/// What the bare plant writes to `bare.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BareResult {
    pub ticks: u64,
    /// From tick 0 to the end.
    pub wall_time_s: f64,
}

fn controller<C: Controller + Default>(path: &Path) -> ExitCode {
    let run = match load_run_from(C::UNIT, path) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let mut c = C::default();
    match run_controller::<Ipc, C>(&mut c, &NetSettings::from_run(&run), &identity(C::UNIT, BUILD)) {
        Ok(end) => match end.probe.map(|p| write_probe(&run, C::UNIT, &p)) {
            Some(Err(e)) => {
                tracing::error!("{e}");
                ExitCode::from(1)
            }
            _ => ExitCode::SUCCESS,
        },
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// When tick 0's frames were in: the bare loop's wall time starts there.
#[derive(Debug, Default)]
struct FirstTick(Option<Instant>);

impl Observer for FirstTick {
    fn tick(&mut self, _: &Tick<'_>) -> Result<(), NetError> {
        self.0.get_or_insert_with(Instant::now);
        Ok(())
    }
}

fn plant(path: &Path) -> ExitCode {
    let run = match load_run_from(UnitId::Plant, path) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let mut p = NullPlant::default();
    let mut first = FirstTick::default();
    let mut plant_run = PlantRun::new(run.ticks);
    plant_run.observers.push(&mut first);
    let r = run_plant::<Ipc, _>(&mut p, &NetSettings::from_run(&run), plant_run, || {
        println!("ready");
        use std::io::Write;
        let _ = std::io::stdout().flush();
    });
    let wall = first.0.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
    match r {
        Ok(end) => {
            let written =
                end.probe.map(|p| write_probe(&run, UnitId::Plant, &p)).unwrap_or(Ok(())).map_err(|e| e.to_string());
            let written = written.and_then(|()| {
                let json = serde_json::to_string(&BareResult { ticks: run.ticks, wall_time_s: wall })
                    .map_err(|e| e.to_string())?;
                std::fs::write(run.out_dir.join("bare.json"), json + "\n")
                    .map_err(|e| format!("writing bare.json: {e}"))
            });
            match written {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    tracing::error!("{e}");
                    ExitCode::from(1)
                }
            }
        }
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// `launch bare-unit UNIT --run FILE` (the launcher starts these itself).
pub fn main(unit: &str, run: &Path) -> ExitCode {
    match UnitId::from_name(unit) {
        Some(UnitId::Plant) => plant(run),
        Some(UnitId::Driver) => controller::<NullDriver>(run),
        Some(UnitId::HvcEcu) => controller::<NullHvc>(run),
        Some(UnitId::EngineEcu) => controller::<NullEngine>(run),
        Some(UnitId::Mg1Ecu) => controller::<NullMg1>(run),
        Some(UnitId::Mg2Ecu) => controller::<NullMg2>(run),
        None => {
            tracing::error!("bare-unit: unknown unit `{unit}`");
            ExitCode::from(EXIT_INPUT)
        }
    }
}

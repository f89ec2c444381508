//! The bare tick loop: the same runner, services, frames and wait strategy
//! as the network, with no physics and no control. What it costs is what
//! the transport costs; the benchmark compares the network with it.

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use bus::net::{PlantSide, run_controller, run_plant};
use bus::unit::{EXIT_INPUT, exit_code, identity, load_run_from};
use bus::{BusFrames, Controller, DriverCmd, EngineCmd, HvcCmd, Inputs, Mg1Cmd, Mg2Cmd, Sensors, UnitId};
use iceoryx2::prelude::ipc;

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

fn controller<C: Controller + Default>(path: &Path) -> ExitCode {
    let run = match load_run_from(C::UNIT, path) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let mut c = C::default();
    match run_controller::<ipc::Service, C>(&mut c, &bus::net::NetSettings::from_run(&run), &identity(C::UNIT, BUILD)) {
        Ok(end) => {
            if let Some(p) = end.probe
                && let Err(e) = bus::unit::write_probe(&run, C::UNIT, &p)
            {
                eprintln!("bare {}: {e}", C::UNIT.name());
                return ExitCode::from(1);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("bare {}: {e}", C::UNIT.name());
            ExitCode::from(exit_code(&e))
        }
    }
}

fn plant(path: &Path) -> ExitCode {
    let run = match load_run_from(UnitId::Plant, path) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let mut p = NullPlant::default();
    let mut started = None;
    let r = run_plant::<ipc::Service, _>(
        &mut p,
        &bus::net::NetSettings::from_run(&run),
        run.ticks,
        || {
            println!("ready");
            use std::io::Write;
            let _ = std::io::stdout().flush();
        },
        |_| {
            if started.is_none() {
                started = Some(Instant::now());
            }
            Ok(())
        },
    );
    let wall = started.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
    match r {
        Ok(end) => {
            if let Some(p) = end.probe
                && let Err(e) = bus::unit::write_probe(&run, UnitId::Plant, &p)
            {
                eprintln!("bare plant: {e}");
                return ExitCode::from(1);
            }
            let json = format!("{{\"ticks\": {}, \"wall_time_s\": {wall}}}\n", run.ticks);
            match std::fs::write(run.out_dir.join("bare.json"), json) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("bare plant: writing bare.json: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Err(e) => {
            eprintln!("bare plant: {e}");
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
            eprintln!("launch bare-unit: unknown unit `{unit}`");
            ExitCode::from(EXIT_INPUT)
        }
    }
}

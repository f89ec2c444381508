//! The unit host: one binary for every foreign unit. `unit_host --unit
//! UNIT --run RUN.toml` loads the FMU or C library the run file names for
//! the unit, checks it against the contract (status 2 before tick 0 when it
//! cannot be used), and runs it in the network as a Rust unit runs.

use std::path::PathBuf;
use std::process::ExitCode;

use bus::{Announce, DriverCmd, EngineCmd, HvcCmd, Mg1Cmd, Mg2Cmd, UnitId};
use foreign::{CmdFrame, FmuOptions, Hosted};
use transport::run::{ForeignKind, ForeignUnit, RunFile};
use unit_main::{EXIT_INPUT, EXIT_RUNTIME, load_run_from, restarted, run_unit};

/// The unit host's build label (`--version`).
pub const BUILD: &str = concat!("unit_host ", env!("CARGO_PKG_VERSION"));

const USAGE: &str = "usage: unit_host --unit UNIT [--fmu FILE | --library FILE] --run RUN.toml

Hosts a controller from another toolchain as the unit UNIT of a network
(driver, hvc_ecu, engine_ecu, mg1_ecu or mg2_ecu), as `launch run` starts it
for `[units.UNIT] fmu = ...` or `library = ...`: the run file names the FMU
or library and how its variables map to the unit's frames. --fmu or
--library (a live swap, `launch swap`) name another one.";

/// The command line: the unit, the run file, and an FMU or library that
/// stands in for the run file's.
type Args = (UnitId, PathBuf, Option<(ForeignKind, PathBuf)>);

fn args() -> Result<Args, ExitCode> {
    let mut unit = None;
    let mut run = None;
    let mut instead = None;
    let mut it = std::env::args().skip(1);
    let bad = |why: String| {
        eprintln!("unit_host: {why}\n{USAGE}");
        ExitCode::from(EXIT_INPUT)
    };
    while let Some(a) = it.next() {
        match a.as_str() {
            "--help" | "-h" => {
                println!("{USAGE}");
                return Err(ExitCode::SUCCESS);
            }
            "--version" | "-V" => {
                println!("{BUILD}");
                return Err(ExitCode::SUCCESS);
            }
            "--unit" => {
                let name = it.next().ok_or_else(|| bad("--unit needs a unit's name".into()))?;
                let u = UnitId::from_name(&name)
                    .filter(|u| *u != UnitId::Plant)
                    .ok_or_else(|| bad(format!("`{name}` is not a controller")))?;
                unit = Some(u);
            }
            "--run" => run = Some(PathBuf::from(it.next().ok_or_else(|| bad("--run needs a file".into()))?)),
            "--fmu" | "--library" => {
                let kind = if a == "--fmu" { ForeignKind::Fmu } else { ForeignKind::Library };
                let p = it.next().ok_or_else(|| bad(format!("{a} needs a file")))?;
                instead = Some((kind, PathBuf::from(p)));
            }
            other => return Err(bad(format!("unknown argument `{other}`"))),
        }
    }
    match (unit, run) {
        (Some(u), Some(r)) => Ok((u, r, instead)),
        (None, _) => Err(bad("--unit UNIT is required".into())),
        (_, None) => Err(bad("--run RUN.toml is required".into())),
    }
}

/// A step that failed: said, and the process ends (the runner's contract
/// for a unit that cannot go on: the launcher sees it end).
fn fail(why: String) -> ! {
    tracing::error!("{why}");
    std::process::exit(i32::from(EXIT_RUNTIME))
}

/// The `unit_host` binary's `main`.
pub fn unit_host() -> ExitCode {
    let (unit, path, instead) = match args() {
        Ok(a) => a,
        Err(code) => return code,
    };
    let run = match load_run_from(unit, &path) {
        Ok(r) => r,
        Err(code) => return code,
    };
    let f = match (instead, run.foreign(unit)) {
        // the unit's map stays: the network file's, for its FMU
        (Some((kind, p)), given) => ForeignUnit {
            kind,
            path: p,
            fmu_map: given.map(|g| g.fmu_map.clone()).unwrap_or_default(),
            python: given.and_then(|g| g.python.clone()),
        },
        (None, Some(f)) => f.clone(),
        (None, None) => {
            tracing::error!("{}: the run file names no FMU or library for {}", path.display(), unit.name());
            return ExitCode::from(EXIT_INPUT);
        }
    };
    match unit {
        UnitId::Driver => host::<DriverCmd>(&run, &f),
        UnitId::HvcEcu => host::<HvcCmd>(&run, &f),
        UnitId::EngineEcu => host::<EngineCmd>(&run, &f),
        UnitId::Mg1Ecu => host::<Mg1Cmd>(&run, &f),
        UnitId::Mg2Ecu => host::<Mg2Cmd>(&run, &f),
        UnitId::Plant => ExitCode::from(EXIT_INPUT),
    }
}

fn host<O: CmdFrame>(run: &RunFile, f: &ForeignUnit) -> ExitCode {
    let unit = O::UNIT;
    let params = run.params(unit);
    let made = match f.kind {
        ForeignKind::Fmu => {
            let o = FmuOptions {
                map: f.fmu_map.clone(),
                params,
                unpack_dir: run.out_dir.join("fmu").join(format!("{}-{}", unit.name(), std::process::id())),
                python: f.python.clone(),
                restarted: restarted(),
            };
            Hosted::<O>::fmu(&f.path, &o, fail)
        }
        ForeignKind::Library => Hosted::<O>::library(&f.path, &params, fail),
        ForeignKind::Python => {
            tracing::error!("{}: a Python unit runs in its own interpreter, not in the unit host", f.path.display());
            return ExitCode::from(EXIT_INPUT);
        }
    };
    let mut ctl = match made {
        Ok(c) => c,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::from(EXIT_INPUT);
        }
    };
    tracing::info!("{} is {} ({})", unit.name(), f.path.display(), ctl.build());
    let binary = format!("unit_host:{}", f.path.display());
    let identity = Announce::new(unit, std::process::id(), &binary, ctl.build());
    run_unit(run, &mut ctl, &identity)
}

//! Every unit binary's command line: help, bad arguments, bad run files and
//! bad parameters each get their exit status and a one-line reason (and
//! building this test builds the binaries, which the network tests run).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use bus::UnitId;
use transport::run::RunFile;

/// Checks a unit binary's command line the way every unit's own test does:
/// help, missing or bad arguments, a missing or malformed run file, and bad
/// parameters all give their exit status and a one-line reason.
fn check_binary_cli(binary: &std::path::Path, unit: UnitId) -> Result<(), String> {
    use std::process::Command;
    let run = |args: &[&str]| -> Result<(Option<i32>, String), String> {
        let o = Command::new(binary).args(args).output().map_err(|e| format!("running {}: {e}", binary.display()))?;
        Ok((o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned() + &String::from_utf8_lossy(&o.stdout)))
    };
    let expect = |args: &[&str], code: i32, want: &str| -> Result<(), String> {
        let (c, text) = run(args)?;
        if c != Some(code) || !text.contains(want) || text.contains("panicked") {
            return Err(format!("{} {args:?}: expected status {code} and {want:?}, got {c:?}: {text}", unit.name()));
        }
        Ok(())
    };
    expect(&["--help"], 0, "--run RUN.toml")?;
    expect(&[], 2, "--run RUN.toml is required")?;
    expect(&["--bogus"], 2, "unknown argument `--bogus`")?;
    expect(&["--run"], 2, "--run needs a file")?;
    expect(&["--run", "/no/such/run.toml"], 2, "/no/such/run.toml")?;
    let stem = binary.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| unit.name().into());
    let dir = std::env::temp_dir().join(format!("unit-cli-{stem}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "this is = not [a run file").map_err(|e| e.to_string())?;
    expect(&["--run", bad.to_str().unwrap_or("")], 2, "bad.toml")?;
    // a run file whose parameters for this unit are wrong
    let vehicle = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/seed-2013.toml");
    let mut params = toml::Table::new();
    params.insert("no_such_param".into(), toml::Value::Integer(1));
    let prefix = format!("hevcli_{}_", std::process::id());
    let mut rf = RunFile::new(&prefix, &dir, &vehicle, "udds", 0.65, 10, &dir).with_unit(unit, binary, params);
    (rf.launcher_pid, rf.network, rf.stall_timeout_s, rf.announce_timeout_s) = (None, "test".into(), 1.0, 1.0);
    let path = dir.join("run.toml");
    rf.save(&path).map_err(|e| e.to_string())?;
    expect(&["--run", path.to_str().unwrap_or("")], 2, "no_such_param")?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn every_unit_binary_says_what_is_wrong_with_its_command_line_and_input() {
    let bins = [
        (env!("CARGO_BIN_EXE_plant"), UnitId::Plant),
        (env!("CARGO_BIN_EXE_driver"), UnitId::Driver),
        (env!("CARGO_BIN_EXE_hvc_ecu"), UnitId::HvcEcu),
        (env!("CARGO_BIN_EXE_hvc_ecu_ecms"), UnitId::HvcEcu),
        (env!("CARGO_BIN_EXE_hvc_ecu_follow"), UnitId::HvcEcu),
        (env!("CARGO_BIN_EXE_hvc_ecu_adaptive"), UnitId::HvcEcu),
        (env!("CARGO_BIN_EXE_engine_ecu"), UnitId::EngineEcu),
        (env!("CARGO_BIN_EXE_mg1_ecu"), UnitId::Mg1Ecu),
        (env!("CARGO_BIN_EXE_mg2_ecu"), UnitId::Mg2Ecu),
    ];
    for (bin, unit) in bins {
        if let Err(e) = check_binary_cli(std::path::Path::new(bin), unit) {
            panic!("{e}");
        }
    }
}
